//! The coordinator's gRPC edge: `LeagueService` (players, ratings, matches, status, events),
//! bearer-token roles, typed errors mapped to canonical status codes, and [`run`], which serves
//! every service with gRPC health and server reflection on one port.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use proto::v1::league_service_server::{LeagueService, LeagueServiceServer};
use proto::v1::{self, player_kind::Kind};
use storage::{MatchRow, NewPlayer, PlayerRow, RatingRow, StoreError};
use tokio::net::TcpListener;
use tokio_stream::{Stream, StreamExt};
use tonic::{Request, Response, Status};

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

/// The league's own error at the edge.
pub fn status_of(e: StoreError) -> Status {
    match e {
        StoreError::NotFound(m) => Status::not_found(format!("{m} not found")),
        StoreError::AlreadyExists(m) => Status::already_exists(format!("{m} already exists")),
        StoreError::FailedPrecondition(m) => Status::failed_precondition(m),
        StoreError::InvalidArgument(m) => Status::invalid_argument(m),
        StoreError::Corrupt(m) => Status::data_loss(format!("checkpoint {m} failed verification")),
        e @ StoreError::CorruptColumn { .. } => Status::data_loss(e.to_string()),
        // Internals stay inside: the log has the details.
        StoreError::Database(e) => {
            tracing::error!(error = %e, "database error");
            Status::internal("an internal database error")
        }
        StoreError::Migrate(e) => {
            tracing::error!(error = %e, "migration error");
            Status::internal("an internal database error")
        }
        StoreError::Batch(e) => {
            tracing::error!(error = %e, "result batch failed");
            Status::unavailable("the result could not be stored; report it again")
        }
    }
}

/// Bearer tokens per role.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tokens {
    /// Workers.
    pub worker: String,
    /// Learners.
    pub learner: String,
    /// Administrators (league writes).
    pub admin: String,
}

/// Roles a token can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A worker.
    Worker,
    /// A learner.
    Learner,
    /// An administrator.
    Admin,
}

impl Tokens {
    /// Checks the request's `authorization: Bearer <token>` for `role`: none or unknown is
    /// UNAUTHENTICATED, another role's token is PERMISSION_DENIED.
    pub fn check<T>(&self, req: &Request<T>, role: Role) -> Result<(), Status> {
        self.check_headers(req.metadata().as_ref(), role)
    }

    /// [`Tokens::check`] on a call's HTTP headers (what [`crate::gate`] reads before the body).
    pub fn check_headers(&self, headers: &http::HeaderMap, role: Role) -> Result<(), Status> {
        let Some(value) = headers.get("authorization") else {
            return Err(Status::unauthenticated("missing bearer token"));
        };
        let token = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .ok_or_else(|| Status::unauthenticated("malformed authorization header"))?;
        // Every token is compared, each in time independent of where the bytes differ.
        let (admin, worker, learner) = (
            ct_eq(token, &self.admin),
            ct_eq(token, &self.worker),
            ct_eq(token, &self.learner),
        );
        let held = if admin {
            Role::Admin
        } else if worker {
            Role::Worker
        } else if learner {
            Role::Learner
        } else {
            return Err(Status::unauthenticated("unknown token"));
        };
        if held == role {
            Ok(())
        } else {
            Err(Status::permission_denied(format!(
                "a {held:?} token cannot do this"
            )))
        }
    }
}

/// Whether `a` equals `b`, in time that depends on their lengths only, not on where they
/// differ (a token check that stops at the first wrong byte tells an attacker how many are
/// right).
pub fn ct_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut diff = u8::from(a.len() != b.len());
    for (x, y) in a.iter().zip(b) {
        diff |= x ^ y;
    }
    std::hint::black_box(diff) == 0
}

/// The league's time in Unix milliseconds: the wall clock read once, at the process's first
/// call, plus the monotonic time since ([`MonotonicClock`]). Lease deadlines, heartbeats and
/// expiry all read it, so a step of the system clock while the coordinator runs (NTP, an
/// operator) neither expires every lease at once nor keeps dead ones alive. A restart re-reads
/// the wall clock: a step across a restart moves the deadlines stored before it once.
pub fn now_ms() -> i64 {
    static CLOCK: std::sync::OnceLock<MonotonicClock> = std::sync::OnceLock::new();
    CLOCK.get_or_init(MonotonicClock::start).now_ms()
}

/// Unix time from one reading of the wall clock and the monotonic clock since.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    wall_ms: i64,
    at: std::time::Instant,
}

impl MonotonicClock {
    /// Anchored at the wall clock now.
    pub fn start() -> Self {
        let wall_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_millis() as i64)
            .unwrap_or(0);
        Self::anchored(wall_ms, std::time::Instant::now())
    }

    /// Anchored at `wall_ms` at the instant `at`.
    pub fn anchored(wall_ms: i64, at: std::time::Instant) -> Self {
        Self { wall_ms, at }
    }

    /// The anchor plus the monotonic milliseconds since it (never decreasing).
    pub fn now_ms(&self) -> i64 {
        self.wall_ms + self.at.elapsed().as_millis() as i64
    }
}

/// The stored JSON of a player kind (the league never interprets it beyond this).
pub fn kind_to_json(kind: &v1::PlayerKind) -> Result<String, Status> {
    let v = match kind.kind.as_ref() {
        Some(Kind::Idle(_)) => serde_json::json!({"kind": "idle"}),
        Some(Kind::Tracker(_)) => serde_json::json!({"kind": "tracker"}),
        Some(Kind::Planner(p)) => {
            if !(p.skill_noise.is_finite() && p.skill_noise >= 0.0) {
                return Err(Status::invalid_argument("planner skill_noise must be >= 0"));
            }
            match v1::ShotPolicy::try_from(p.shots) {
                // The centre policy's JSON is the one stored before shot policies existed.
                Ok(v1::ShotPolicy::Centre) => {
                    serde_json::json!({"kind": "planner", "skill_noise": p.skill_noise})
                }
                Ok(v1::ShotPolicy::Placed) => serde_json::json!(
                    {"kind": "planner", "skill_noise": p.skill_noise, "shots": "placed"}
                ),
                Err(_) => return Err(Status::invalid_argument("unknown planner shot policy")),
            }
        }
        Some(Kind::Policy(p)) => {
            if !proto::is_sha256_hex(&p.checkpoint_sha256) {
                return Err(Status::invalid_argument(
                    "checkpoint_sha256 must be 64 lowercase hex digits",
                ));
            }
            serde_json::json!({"kind": "policy", "checkpoint_sha256": p.checkpoint_sha256})
        }
        None => return Err(Status::invalid_argument("player kind is required")),
    };
    Ok(v.to_string())
}

/// The player kind of stored JSON.
pub fn kind_from_json(s: &str) -> Option<v1::PlayerKind> {
    let v: serde_json::Value = serde_json::from_str(s).ok()?;
    let kind = match v.get("kind")?.as_str()? {
        "idle" => Kind::Idle(v1::Empty {}),
        "tracker" => Kind::Tracker(v1::Empty {}),
        "planner" => Kind::Planner(v1::PlannerParams {
            skill_noise: v.get("skill_noise").and_then(|x| x.as_f64()).unwrap_or(0.0),
            shots: match v.get("shots").and_then(|x| x.as_str()) {
                None | Some("centre") => v1::ShotPolicy::Centre,
                Some("placed") => v1::ShotPolicy::Placed,
                Some(_) => return None,
            } as i32,
        }),
        "policy" => Kind::Policy(v1::PolicyParams {
            checkpoint_sha256: v.get("checkpoint_sha256")?.as_str()?.to_string(),
        }),
        _ => return None,
    };
    Some(v1::PlayerKind { kind: Some(kind) })
}

fn player_msg(p: &PlayerRow) -> v1::Player {
    v1::Player {
        player_id: p.player_id.clone(),
        name: p.name.clone(),
        role: p.role.clone(),
        kind: kind_from_json(&p.kind_json),
        current_version: p.current_version,
        retired: p.retired,
        created_ms: p.created_ms,
        latest_version: p.latest_version,
    }
}

/// The protobuf of a stored match; `players` gives the sides' kinds.
pub fn match_msg(m: &MatchRow, players: &[PlayerRow]) -> v1::Match {
    let side = |(p, v): &(String, u32)| v1::MatchSide {
        player_id: p.clone(),
        version: *v,
        kind: players
            .iter()
            .find(|x| &x.player_id == p)
            .and_then(|x| kind_from_json(&x.kind_json)),
    };
    let ev: serde_json::Value = m
        .events_json
        .as_deref()
        .and_then(|j| serde_json::from_str(j).ok())
        .unwrap_or_default();
    let u32s = |k: &str| -> Vec<u32> {
        ev.get(k)
            .and_then(|x| x.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_u64())
                    .map(|x| x as u32)
                    .collect()
            })
            .unwrap_or_default()
    };
    let events = m.events_sha256.as_ref().map(|sha| v1::EventsSummary {
        rallies: ev.get("rallies").and_then(|x| x.as_u64()).unwrap_or(0) as u32,
        lets: ev.get("lets").and_then(|x| x.as_u64()).unwrap_or(0) as u32,
        contacts: u32s("contacts"),
        valid_returns: u32s("valid_returns"),
        events_sha256: sha.clone(),
    });
    v1::Match {
        match_id: m.spec.match_id.clone(),
        sides: vec![side(&m.spec.a), side(&m.spec.b)],
        seed: m.spec.seed,
        arena_version: m.spec.arena_version.clone(),
        config_hash: m.spec.config_hash.clone(),
        status: m.status.clone(),
        score: m.score.map(|s| s.to_vec()).unwrap_or_default(),
        winner: m.winner.unwrap_or(0) as u32,
        events,
        sim_duration_s: m.sim_duration_s.unwrap_or(0.0),
        worker_id: m.worker_id.clone().unwrap_or_default(),
        attempts: m.attempts,
        failure: m.failure.clone().unwrap_or_default(),
        created_ms: m.created_ms,
        finished_ms: m.finished_ms.unwrap_or(0),
        trajectory_player_ids: m.spec.trajectories.clone(),
        code_revision: m.spec.code_revision.clone(),
    }
}

/// The protobuf of a rating row with its Bradley-Terry fit (zeros until one covers it).
pub fn rating_msg(x: &RatingRow, bt: Option<(f64, f64, f64)>) -> v1::Rating {
    let (bt, lo, hi) = bt.unwrap_or((0.0, 0.0, 0.0));
    v1::Rating {
        player_id: x.player_id.clone(),
        version: x.version,
        name: x.name.clone(),
        elo: x.elo,
        bt,
        bt_lo95: lo,
        bt_hi95: hi,
        games: x.record[0],
        wins: x.record[1],
        losses: x.record[2],
        points_won: x.points[0],
        points_lost: x.points[1],
    }
}

/// ListPlayers, ListEvaluations and ListPromotions page size when the request names none, and
/// the largest page.
pub const LIST_PAGE: [u32; 2] = [500, 1000];

/// One page of `items` (in their order) from the offset in `token`, of `size` items (0: `sizes[0]`,
/// at most `sizes[1]`), with the next page's token (empty on the last page).
fn page_of<T>(
    items: Vec<T>,
    size: u32,
    token: &str,
    sizes: [u32; 2],
) -> Result<(Vec<T>, String), Status> {
    let size = match size {
        0 => sizes[0],
        n => n.min(sizes[1]),
    } as usize;
    let start = page_start(token)?.unwrap_or(0).max(0) as usize;
    let total = items.len();
    let page: Vec<T> = items.into_iter().skip(start).take(size).collect();
    let next = start + page.len();
    let token = if next < total {
        next.to_string()
    } else {
        String::new()
    };
    Ok((page, token))
}

fn page_start(token: &str) -> Result<Option<i64>, Status> {
    if token.is_empty() {
        return Ok(None);
    }
    token
        .parse()
        .map(Some)
        .map_err(|_| Status::invalid_argument("malformed page_token"))
}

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
        let players = store.list_players().await.map_err(status_of)?;
        let shown: Vec<&PlayerRow> = players
            .iter()
            .filter(|p| r.include_retired || !p.retired)
            .collect();
        let (shown, next_page_token) = page_of(shown, r.page_size, &r.page_token, LIST_PAGE)?;
        let versions = store
            .list_versions()
            .await
            .map_err(status_of)?
            .into_iter()
            .filter(|v| shown.iter().any(|p| p.player_id == v.player_id))
            .map(|v| v1::PlayerVersion {
                player_id: v.player_id,
                version: v.version,
                checkpoint_sha256: v.checkpoint_sha256.unwrap_or_default(),
                created_ms: v.created_ms,
            })
            .collect();
        Ok(Response::new(v1::ListPlayersResponse {
            players: shown.into_iter().map(player_msg).collect(),
            versions,
            next_page_token,
        }))
    }

    async fn get_ratings(
        &self,
        req: Request<v1::GetRatingsRequest>,
    ) -> Result<Response<v1::GetRatingsResponse>, Status> {
        let r = req.into_inner();
        // A malformed token is refused before any work.
        page_start(&r.page_token)?;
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
                let fit = bt.ratings.get(&(x.player_id.clone(), x.version)).copied();
                rating_msg(x, fit)
            })
            .collect();
        // Best first: by the Bradley-Terry fit over the whole log where it covers everyone,
        // else by Elo (a version newer than the last fit).
        if rows
            .iter()
            .all(|x| bt.ratings.contains_key(&(x.player_id.clone(), x.version)))
        {
            all.sort_by(|a, b| b.bt.total_cmp(&a.bt).then(b.elo.total_cmp(&a.elo)));
        }
        let (ratings, next_page_token) = page_of(
            all,
            r.page_size,
            &r.page_token,
            [RATINGS_PAGE_DEFAULT, RATINGS_PAGE_MAX],
        )?;
        Ok(Response::new(v1::GetRatingsResponse {
            ratings,
            next_page_token,
            bt_computed_ms: bt.computed_ms,
            bt_matches: bt.matches,
        }))
    }

    async fn get_match(
        &self,
        req: Request<v1::GetMatchRequest>,
    ) -> Result<Response<v1::Match>, Status> {
        let id = &req.get_ref().match_id;
        if id.is_empty() {
            return Err(Status::invalid_argument("match_id is required"));
        }
        let m = self.league.store.get_match(id).await.map_err(status_of)?;
        let players = self.league.store.list_players().await.map_err(status_of)?;
        Ok(Response::new(match_msg(&m, &players)))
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
        let player = (!r.player_id.is_empty()).then_some(r.player_id.as_str());
        let store = &self.league.store;
        let rows = store
            .list_matches(player, before, page)
            .await
            .map_err(status_of)?;
        let players = store.list_players().await.map_err(status_of)?;
        let next_page_token = match rows.last() {
            Some(m) if rows.len() == page as usize => m.cursor.to_string(),
            _ => String::new(),
        };
        Ok(Response::new(v1::ListMatchesResponse {
            matches: rows.iter().map(|m| match_msg(m, &players)).collect(),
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
            Some(Kind::Policy(p)) => Some(p.checkpoint_sha256.clone()),
            _ => None,
        };
        let store = &self.league.store;
        let now = now_ms();
        match (&checkpoint_sha256, r.checkpoint.is_empty()) {
            (Some(sha), false) => {
                if &storage::sha256_hex(&r.checkpoint) != sha {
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
            "main".to_string()
        } else {
            r.role
        };
        let player_id = format!(
            "p-{}",
            storage::sha256_hex(r.name.as_bytes())
                .get(..12)
                .unwrap_or("")
        );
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
        let id = req.into_inner().player_id;
        let store = &self.league.store;
        store.retire_player(&id).await.map_err(status_of)?;
        tracing::info!(player_id = %id, "player retired");
        let players = store.list_players().await.map_err(status_of)?;
        let p = players
            .iter()
            .find(|p| p.player_id == id)
            .ok_or_else(|| Status::not_found(id.clone()))?;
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
            .get_evaluation(&req.into_inner().evaluation_id)
            .await
            .map_err(status_of)?;
        Ok(Response::new(crate::evaluations::evaluation_msg(&row)))
    }

    async fn list_evaluations(
        &self,
        req: Request<v1::ListEvaluationsRequest>,
    ) -> Result<Response<v1::ListEvaluationsResponse>, Status> {
        let r = req.into_inner();
        let rows = self
            .league
            .store
            .list_evaluations(
                Some(r.player_id.as_str()).filter(|p| !p.is_empty()),
                Some(r.version).filter(|v| *v > 0),
            )
            .await
            .map_err(status_of)?;
        let (rows, next_page_token) = page_of(rows, r.page_size, &r.page_token, LIST_PAGE)?;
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
        let rows = self
            .league
            .store
            .list_promotions(Some(r.player_id.as_str()).filter(|p| !p.is_empty()), None)
            .await
            .map_err(status_of)?;
        let (rows, next_page_token) = page_of(rows, r.page_size, &r.page_token, LIST_PAGE)?;
        Ok(Response::new(v1::ListPromotionsResponse {
            promotions: rows.iter().map(crate::promotion::promotion_msg).collect(),
            next_page_token,
        }))
    }
}

/// How often the store's write probe runs while it can write (ms).
pub const WRITE_PROBE_HEALTHY_MS: u64 = 1_000;
/// How often it runs while it cannot (ms): how soon health returns after space is freed.
pub const WRITE_PROBE_FAILING_MS: u64 = 250;

/// Sets the health of the server as a whole (`""`) and of each of its services.
async fn set_health(
    reporter: &tonic_health::server::HealthReporter,
    status: tonic_health::ServingStatus,
) {
    use proto::v1::learner_service_server::LearnerServiceServer;
    use proto::v1::worker_service_server::WorkerServiceServer;
    use tonic::server::NamedService;
    reporter.set_service_status("", status).await;
    for name in [
        <LeagueServiceServer<LeagueApi> as NamedService>::NAME,
        <WorkerServiceServer<crate::workers::WorkerApi> as NamedService>::NAME,
        <LearnerServiceServer<crate::learners::LearnerApi> as NamedService>::NAME,
    ] {
        reporter.set_service_status(name, status).await;
    }
}

/// Keeps gRPC health in step with whether the store can write ([`storage::Store::probe_write`]):
/// every service, and the server as a whole (`""`), is NOT_SERVING while the probe fails (a
/// full disk, an I/O error) and SERVING again from the first probe that succeeds.
async fn write_health(league: Arc<League>, reporter: tonic_health::server::HealthReporter) {
    use tonic_health::ServingStatus;
    let mut serving = true;
    loop {
        let probe = league.store.probe_write().await;
        let ok = probe.is_ok();
        match probe {
            Err(e) if serving => {
                tracing::error!(error = %e, "the store cannot write; health is NOT_SERVING until it can")
            }
            Ok(()) if !serving => tracing::info!("the store writes again; health is SERVING"),
            _ => {}
        }
        serving = ok;
        let status = if ok {
            ServingStatus::Serving
        } else {
            ServingStatus::NotServing
        };
        set_health(&reporter, status).await;
        let wait = if ok {
            WRITE_PROBE_HEALTHY_MS
        } else {
            WRITE_PROBE_FAILING_MS
        };
        tokio::time::sleep(Duration::from_millis(wait)).await;
    }
}

/// Serves the league on `listener` until `shutdown` resolves: LeagueService, WorkerService and
/// LearnerService with their message limits, gRPC health (SERVING while the store can write) and server
/// reflection (v1), all on one port; and, beside them, the scheduler and the background
/// Bradley-Terry fit.
pub async fn run(
    listener: TcpListener,
    league: Arc<League>,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    use proto::v1::learner_service_server::LearnerServiceServer;
    use proto::v1::worker_service_server::WorkerServiceServer;
    let limit = league.cfg.limits.message_bytes_max;
    let (reporter, health) = tonic_health::server::health_reporter();
    set_health(&reporter, tonic_health::ServingStatus::Serving).await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let users = LeagueServiceServer::new(LeagueApi::new(Arc::clone(&league)))
        .max_decoding_message_size(ADD_PLAYER_BYTES_MAX.max(limit))
        .max_encoding_message_size(limit);
    let workers = WorkerServiceServer::new(crate::workers::WorkerApi::new(Arc::clone(&league)))
        .max_decoding_message_size(limit)
        .max_encoding_message_size(limit);
    let learners = LearnerServiceServer::new(crate::learners::LearnerApi::new(Arc::clone(&league)))
        .max_decoding_message_size(limit)
        .max_encoding_message_size(limit);
    // A first fit in the background, so GetRatings serves Bradley-Terry for a league restarted
    // on its file (until it lands, GetRatings orders by Elo and bt_computed_ms is 0).
    league.results_arrived.notify_one();
    let scheduler = tokio::spawn(crate::scheduler::run(Arc::clone(&league)));
    let fitter = tokio::spawn(Arc::clone(&league).bt_loop());
    let prober = tokio::spawn(write_health(Arc::clone(&league), reporter));
    tracing::info!(
        addr = %listener.local_addr()?,
        arena_version = %league.arena.version,
        config_hash = %league.arena.config_hash,
        "league serving"
    );
    let closer = Arc::clone(&league);
    let shutdown = async move {
        shutdown.await;
        closer.close_streams();
    };
    let limits = &league.cfg.limits;
    let ms = std::time::Duration::from_millis;
    let mut builder = tonic::transport::Server::builder();
    let tls = &league.cfg.tls;
    if tls.enabled() {
        let read = |p: &std::path::Path| {
            std::fs::read(p).map_err(|e| format!("reading {}: {e}", p.display()))
        };
        let identity =
            tonic::transport::Identity::from_pem(read(&tls.cert_pem)?, read(&tls.key_pem)?);
        builder =
            builder.tls_config(tonic::transport::ServerTlsConfig::new().identity(identity))?;
        tracing::info!(cert = %tls.cert_pem.display(), "TLS on");
    }
    let served = builder
        .max_concurrent_streams(limits.connection_streams_max)
        .concurrency_limit_per_connection(limits.connection_calls_max)
        .timeout(ms(limits.call_timeout_ms))
        .http2_keepalive_interval(Some(ms(limits.keepalive_interval_ms)))
        .http2_keepalive_timeout(Some(ms(limits.keepalive_timeout_ms)))
        .layer(crate::gate::GateLayer::new(
            Arc::new(league.tokens.clone()),
            limit,
        ))
        .add_service(health)
        .add_service(reflection)
        .add_service(users)
        .add_service(workers)
        .add_service(learners)
        .serve_with_incoming_shutdown(
            // Small replies must not wait for the client's delayed ACK (Nagle): no delay.
            tokio_stream::wrappers::TcpListenerStream::new(listener).map(|s| {
                if let Ok(s) = &s
                    && let Err(e) = s.set_nodelay(true)
                {
                    tracing::warn!(error = %e, "TCP_NODELAY not set");
                }
                s
            }),
            shutdown,
        )
        .await;
    scheduler.abort();
    fitter.abort();
    prober.abort();
    league.store.close().await;
    served?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{MonotonicClock, ct_eq};

    #[test]
    fn the_clock_advances_with_the_monotonic_clock_only() {
        // Anchored at a wall time far from today's: what it reads after is that anchor plus the
        // elapsed monotonic time, whatever the system clock says meanwhile.
        let start = std::time::Instant::now();
        let c = MonotonicClock::anchored(1_000, start);
        std::thread::sleep(std::time::Duration::from_millis(20));
        let (t, elapsed) = (c.now_ms(), start.elapsed().as_millis() as i64);
        assert!(
            (1_020..=1_000 + elapsed).contains(&t),
            "{t} after {elapsed} ms"
        );
        let mut last = t;
        for _ in 0..1000 {
            let now = c.now_ms();
            assert!(now >= last);
            last = now;
        }
        // The process clock starts at the wall clock.
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis() as i64;
        assert!((super::now_ms() - wall).abs() < 60_000);
    }

    #[test]
    fn constant_time_equality_is_equality() {
        assert!(ct_eq("0123456789abcdef", "0123456789abcdef"));
        assert!(!ct_eq("0123456789abcdef", "0123456789abcdeF"));
        assert!(!ct_eq("0123456789abcdef", "0123456789abcde"));
        assert!(!ct_eq("", "x"));
        assert!(ct_eq("", ""));
    }
}
