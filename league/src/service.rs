//! `LeagueService`, the users' gRPC API: players, ratings, matches, status, evaluations,
//! promotions and events. Roles are checked by [`crate::auth`], errors and messages converted
//! by [`crate::convert`]; [`crate::server`] serves it beside the other services.

use std::pin::Pin;
use std::sync::Arc;

use proto::v1::league_service_server::LeagueService;
use proto::v1::{self, player_kind::Kind};
use storage::{MatchId, NewPlayer, PlayerId};
use tokio_stream::Stream;
use tonic::{Request, Response, Status};

use crate::auth::Role;
use crate::clock::now_ms;
use crate::convert::{
    LIST_PAGE, Roster, kind_to_json, match_msg, page_reply, page_request, page_start, player_msg,
    rating_msg, status_of,
};
use crate::core::League;

/// Largest AddPlayer message (bytes): it may carry a checkpoint.
pub const ADD_PLAYER_BYTES_MAX: usize = 64 * 1024 * 1024;

/// Longest player name (bytes).
pub const PLAYER_NAME_BYTES_MAX: usize = 128;

/// The window GetStatus counts finished matches over for `matches_per_minute` (ms).
pub const STATUS_RATE_WINDOW_MS: i64 = 60_000;

/// Events queued per WatchEvents stream between the league's bus and the client (a slower
/// client misses events; the coordinator logs how many).
pub const WATCH_QUEUE_EVENTS: usize = 16;

/// ListMatches page size when the request names none, and the largest page.
pub const MATCHES_PAGE: [u32; 2] = [50, 500];

/// GetRatings page size when the request names none.
pub const RATINGS_PAGE_DEFAULT: u32 = 100;
/// Largest GetRatings page.
pub const RATINGS_PAGE_MAX: u32 = 1000;

/// The LeagueService implementation.
#[derive(Debug, Clone)]
pub struct LeagueApi {
    league: Arc<League>,
}

impl LeagueApi {
    /// Over the league's state.
    pub fn new(league: Arc<League>) -> Self {
        Self { league }
    }
}

type EventStream = Pin<Box<dyn Stream<Item = Result<v1::LeagueEvent, Status>> + Send>>;

#[tonic::async_trait]
impl LeagueService for LeagueApi {
    async fn list_players(
        &self,
        req: Request<v1::ListPlayersRequest>,
    ) -> Result<Response<v1::ListPlayersResponse>, Status> {
        let r = req.into_inner();
        let store = &self.league.store;
        let (offset, size) = page_request(r.page_size, &r.page_token, LIST_PAGE)?;
        let rows = store
            .players_page(r.include_retired, offset, size + 1)
            .await
            .map_err(status_of)?;
        let (shown, next_page_token) = page_reply(rows, offset, size);
        let ids: Vec<&PlayerId> = shown.iter().map(|p| &p.player_id).collect();
        let versions = store
            .versions_of(&ids)
            .await
            .map_err(status_of)?
            .into_iter()
            .map(|v| v1::PlayerVersion {
                player_id: v.player_id.into_string(),
                version: v.version,
                checkpoint_sha256: v
                    .checkpoint_sha256
                    .map(storage::Sha256::into_string)
                    .unwrap_or_default(),
                created_ms: v.created_ms,
            })
            .collect();
        Ok(Response::new(v1::ListPlayersResponse {
            players: shown.iter().map(player_msg).collect(),
            versions,
            next_page_token,
        }))
    }

    async fn get_ratings(
        &self,
        req: Request<v1::GetRatingsRequest>,
    ) -> Result<Response<v1::GetRatingsResponse>, Status> {
        let started = std::time::Instant::now();
        let r = req.into_inner();
        // A malformed token is refused before any work.
        let (offset, size) = page_request(
            r.page_size,
            &r.page_token,
            [RATINGS_PAGE_DEFAULT, RATINGS_PAGE_MAX],
        )?;
        let rows = self.league.store.list_ratings().await.map_err(status_of)?;
        // Bradley-Terry comes from the background fit; it never runs on this path.
        let bt = self
            .league
            .bt
            .read()
            .map_err(|_| Status::internal("ratings cache poisoned"))?;
        let mut all: Vec<v1::Rating> = rows
            .iter()
            .map(|x| {
                let fit = bt.ratings.get(&x.player_version()).copied();
                rating_msg(x, fit)
            })
            .collect();
        // Best first: by the Bradley-Terry fit over the whole log where it covers everyone,
        // else by Elo (a version newer than the last fit).
        if rows
            .iter()
            .all(|x| bt.ratings.contains_key(&x.player_version()))
        {
            all.sort_by(|a, b| b.bt.total_cmp(&a.bt).then(b.elo.total_cmp(&a.elo)));
        }
        // The order comes from the fit, so this page is cut in memory.
        let window = all
            .into_iter()
            .skip(usize::try_from(offset).unwrap_or(usize::MAX))
            .take(size as usize + 1)
            .collect();
        let (ratings, next_page_token) = page_reply(window, offset, size);
        let reply = v1::GetRatingsResponse {
            ratings,
            next_page_token,
            bt_computed_ms: bt.computed_ms,
            bt_matches: bt.matches,
        };
        drop(bt);
        self.league
            .metrics
            .get_ratings_seconds
            .observe(started.elapsed().as_secs_f64());
        Ok(Response::new(reply))
    }

    async fn get_match(
        &self,
        req: Request<v1::GetMatchRequest>,
    ) -> Result<Response<v1::Match>, Status> {
        let id = MatchId::from(&req.get_ref().match_id);
        if id.is_empty() {
            return Err(Status::invalid_argument("match_id is required"));
        }
        let m = self.league.store.get_match(&id).await.map_err(status_of)?;
        let roster = Roster::all(&self.league.store).await.map_err(status_of)?;
        Ok(Response::new(match_msg(&m, &roster)))
    }

    async fn list_matches(
        &self,
        req: Request<v1::ListMatchesRequest>,
    ) -> Result<Response<v1::ListMatchesResponse>, Status> {
        let r = req.into_inner();
        let page = match r.page_size {
            0 => MATCHES_PAGE[0],
            n => n.min(MATCHES_PAGE[1]),
        };
        let before = page_start(&r.page_token)?;
        let player = (!r.player_id.is_empty()).then(|| PlayerId::from(&r.player_id));
        let store = &self.league.store;
        let rows = store
            .list_matches(player.as_ref(), before, page)
            .await
            .map_err(status_of)?;
        let roster = Roster::all(store).await.map_err(status_of)?;
        let next_page_token = match rows.last() {
            Some(m) if rows.len() == page as usize => m.cursor.to_string(),
            _ => String::new(),
        };
        Ok(Response::new(v1::ListMatchesResponse {
            matches: rows.iter().map(|m| match_msg(m, &roster)).collect(),
            next_page_token,
        }))
    }

    async fn add_player(
        &self,
        req: Request<v1::AddPlayerRequest>,
    ) -> Result<Response<v1::Player>, Status> {
        self.league.tokens.check(&req, Role::Admin)?;
        let r = req.into_inner();
        if r.name.trim().is_empty() || r.name.len() > PLAYER_NAME_BYTES_MAX {
            return Err(Status::invalid_argument(format!(
                "name must be 1-{PLAYER_NAME_BYTES_MAX} bytes"
            )));
        }
        let kind = r
            .kind
            .ok_or_else(|| Status::invalid_argument("player kind is required"))?;
        let kind_json = kind_to_json(&kind)?;
        let checkpoint_sha256 = match &kind.kind {
            Some(Kind::Policy(p)) => Some(crate::convert::sha256_arg(
                "checkpoint_sha256",
                &p.checkpoint_sha256,
            )?),
            _ => None,
        };
        let store = &self.league.store;
        let now = now_ms();
        match (&checkpoint_sha256, r.checkpoint.is_empty()) {
            (Some(sha), false) => {
                if storage::Sha256::of(&r.checkpoint) != *sha {
                    return Err(Status::invalid_argument(
                        "the checkpoint's bytes do not match checkpoint_sha256",
                    ));
                }
                store
                    .put_checkpoint(&r.checkpoint, now)
                    .await
                    .map_err(status_of)?;
            }
            (None, false) => {
                return Err(Status::invalid_argument(
                    "checkpoint bytes only go with a policy kind",
                ));
            }
            _ => {}
        }
        let role = if r.role.is_empty() {
            storage::PlayerRole::Main
        } else {
            r.role
                .parse()
                .map_err(|e: storage::UnknownName| Status::invalid_argument(e.to_string()))?
        };
        let player_id = PlayerId::new(format!(
            "p-{}",
            storage::Sha256::of(r.name.as_bytes()).short()
        ));
        let new = NewPlayer {
            player_id: player_id.clone(),
            name: r.name,
            role,
            kind_json,
            checkpoint_sha256,
        };
        store.add_player(&new, now).await.map_err(status_of)?;
        tracing::info!(%player_id, name = %new.name, "player added");
        let players = store.list_players().await.map_err(status_of)?;
        let p = players
            .iter()
            .find(|p| p.player_id == player_id)
            .ok_or_else(|| Status::internal("the added player vanished"))?;
        Ok(Response::new(player_msg(p)))
    }

    async fn retire_player(
        &self,
        req: Request<v1::RetirePlayerRequest>,
    ) -> Result<Response<v1::Player>, Status> {
        self.league.tokens.check(&req, Role::Admin)?;
        let id = PlayerId::from(req.into_inner().player_id);
        let store = &self.league.store;
        store.retire_player(&id).await.map_err(status_of)?;
        tracing::info!(player_id = %id, "player retired");
        let players = store.list_players().await.map_err(status_of)?;
        let p = players
            .iter()
            .find(|p| p.player_id == id)
            .ok_or_else(|| Status::not_found(id.to_string()))?;
        Ok(Response::new(player_msg(p)))
    }

    async fn get_status(
        &self,
        _req: Request<v1::GetStatusRequest>,
    ) -> Result<Response<v1::LeagueStatus>, Status> {
        let st = self
            .league
            .store
            .status(now_ms() - STATUS_RATE_WINDOW_MS)
            .await
            .map_err(status_of)?;
        Ok(Response::new(v1::LeagueStatus {
            workers_alive: st.workers_alive as u32,
            workers_gone: st.workers_gone as u32,
            queue_depth: st.pending as u32,
            leases_active: st.leased as u32,
            leases_expired: st.leases_expired,
            matches_per_minute: st.done_since as f64,
            matches_done: st.done,
            arena_version: self.league.arena.version.clone(),
            matches_failed: st.failed,
            cores_alive: st.cores_alive as u32,
            config_hash: self.league.arena.config_hash.clone(),
        }))
    }

    type WatchEventsStream = EventStream;

    async fn watch_events(
        &self,
        _req: Request<v1::WatchEventsRequest>,
    ) -> Result<Response<Self::WatchEventsStream>, Status> {
        let mut bus = self.league.events.subscribe();
        let mut closing = self.league.closing.subscribe();
        let (tx, rx) = tokio::sync::mpsc::channel(WATCH_QUEUE_EVENTS);
        // Forward until the watcher leaves or the server shuts down.
        tokio::spawn(async move {
            loop {
                let ev = tokio::select! {
                    _ = closing.wait_for(|c| *c) => break,
                    ev = bus.recv() => ev,
                };
                match ev {
                    Ok(ev) => {
                        if tx.send(Ok(ev)).await.is_err() {
                            break;
                        }
                    }
                    // A watcher too slow for the buffer misses events.
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(n)) => {
                        tracing::warn!(missed = n, "a league event watcher lagged");
                    }
                    Err(tokio::sync::broadcast::error::RecvError::Closed) => break,
                }
            }
        });
        Ok(Response::new(Box::pin(
            tokio_stream::wrappers::ReceiverStream::new(rx),
        )))
    }

    async fn evaluate(
        &self,
        req: Request<v1::EvaluateRequest>,
    ) -> Result<Response<v1::Evaluation>, Status> {
        self.league.tokens.check(&req, Role::Admin)?;
        let e = crate::evaluations::start(&self.league, req.into_inner()).await?;
        Ok(Response::new(e))
    }

    async fn get_evaluation(
        &self,
        req: Request<v1::GetEvaluationRequest>,
    ) -> Result<Response<v1::Evaluation>, Status> {
        let row = self
            .league
            .store
            .get_evaluation(&req.into_inner().evaluation_id.into())
            .await
            .map_err(status_of)?;
        Ok(Response::new(crate::evaluations::evaluation_msg(&row)))
    }

    async fn list_evaluations(
        &self,
        req: Request<v1::ListEvaluationsRequest>,
    ) -> Result<Response<v1::ListEvaluationsResponse>, Status> {
        let r = req.into_inner();
        let (offset, size) = page_request(r.page_size, &r.page_token, LIST_PAGE)?;
        let rows = self
            .league
            .store
            .evaluations_page(
                Some(PlayerId::from(&r.player_id))
                    .filter(|p| !p.is_empty())
                    .as_ref(),
                Some(r.version).filter(|v| *v > 0),
                offset,
                size + 1,
            )
            .await
            .map_err(status_of)?;
        let (rows, next_page_token) = page_reply(rows, offset, size);
        Ok(Response::new(v1::ListEvaluationsResponse {
            evaluations: rows
                .iter()
                .map(crate::evaluations::evaluation_msg)
                .collect(),
            next_page_token,
        }))
    }

    async fn list_promotions(
        &self,
        req: Request<v1::ListPromotionsRequest>,
    ) -> Result<Response<v1::ListPromotionsResponse>, Status> {
        let r = req.into_inner();
        let (offset, size) = page_request(r.page_size, &r.page_token, LIST_PAGE)?;
        let player = Some(PlayerId::from(&r.player_id)).filter(|p| !p.is_empty());
        let rows = self
            .league
            .store
            .promotions_page(player.as_ref(), None, offset, size + 1)
            .await
            .map_err(status_of)?;
        let (rows, next_page_token) = page_reply(rows, offset, size);
        Ok(Response::new(v1::ListPromotionsResponse {
            promotions: rows.iter().map(crate::promotion::promotion_msg).collect(),
            next_page_token,
        }))
    }
}
