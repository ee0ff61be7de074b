//! The coordinator's gRPC edge: `LeagueService` (players and status so far), bearer-token roles,
//! typed errors mapped to canonical status codes, gRPC health and server reflection on the same
//! port.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::time::{SystemTime, UNIX_EPOCH};

use proto::v1::league_service_server::{LeagueService, LeagueServiceServer};
use proto::v1::{self, player_kind::Kind};
use storage::{NewPlayer, PlayerRow, Store, StoreError};
use tokio::net::TcpListener;
use tokio_stream::Stream;
use tonic::{Request, Response, Status};

/// Largest gRPC message the services accept or send (bytes): player and match metadata only;
/// checkpoints travel in chunks.
pub const MESSAGE_BYTES_MAX: usize = 4 * 1024 * 1024;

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
        // Internals stay inside: the log has the details.
        StoreError::Database(e) => {
            tracing::error!(error = %e, "database error");
            Status::internal("an internal database error")
        }
        StoreError::Migrate(e) => {
            tracing::error!(error = %e, "migration error");
            Status::internal("an internal database error")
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
        let Some(value) = req.metadata().get("authorization") else {
            return Err(Status::unauthenticated("missing bearer token"));
        };
        let token = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .ok_or_else(|| Status::unauthenticated("malformed authorization header"))?;
        let held = if token == self.admin {
            Role::Admin
        } else if token == self.worker {
            Role::Worker
        } else if token == self.learner {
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

/// Wall-clock time in Unix milliseconds.
pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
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
            serde_json::json!({"kind": "planner", "skill_noise": p.skill_noise})
        }
        Some(Kind::Policy(p)) => {
            let ok = p.checkpoint_sha256.len() == 64
                && p.checkpoint_sha256
                    .chars()
                    .all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase());
            if !ok {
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
    }
}

/// The LeagueService implementation.
#[derive(Debug, Clone)]
pub struct LeagueApi {
    store: Store,
    tokens: Arc<Tokens>,
    arena_version: String,
}

impl LeagueApi {
    /// Over a store, with tokens, for an arena version.
    pub fn new(store: Store, tokens: Tokens, arena_version: String) -> Self {
        Self {
            store,
            tokens: Arc::new(tokens),
            arena_version,
        }
    }
}

type EventStream = Pin<Box<dyn Stream<Item = Result<v1::LeagueEvent, Status>> + Send>>;

fn not_built(what: &str) -> Status {
    Status::unimplemented(format!("{what} is not built yet"))
}

#[tonic::async_trait]
impl LeagueService for LeagueApi {
    async fn list_players(
        &self,
        req: Request<v1::ListPlayersRequest>,
    ) -> Result<Response<v1::ListPlayersResponse>, Status> {
        let include_retired = req.get_ref().include_retired;
        let players = self.store.list_players().await.map_err(status_of)?;
        let players = players
            .iter()
            .filter(|p| include_retired || !p.retired)
            .map(player_msg)
            .collect();
        Ok(Response::new(v1::ListPlayersResponse {
            players,
            versions: vec![],
        }))
    }

    async fn get_ratings(
        &self,
        req: Request<v1::GetRatingsRequest>,
    ) -> Result<Response<v1::GetRatingsResponse>, Status> {
        let r = req.into_inner();
        let page = match r.page_size {
            0 => RATINGS_PAGE_DEFAULT,
            n => n.min(RATINGS_PAGE_MAX),
        } as usize;
        let start: usize = if r.page_token.is_empty() {
            0
        } else {
            r.page_token
                .parse()
                .map_err(|_| Status::invalid_argument("malformed page_token"))?
        };
        let rows = self.store.list_ratings().await.map_err(status_of)?;
        // Bradley-Terry over the whole log, computed on request for now (a background fit that
        // GetRatings serves from is the next step).
        let log = self.store.results_log().await.map_err(status_of)?;
        let index = |id: &(String, u32)| {
            rows.iter()
                .position(|x| (&x.player_id, x.version) == (&id.0, id.1))
        };
        let games: Vec<crate::ratings::Game> = log
            .iter()
            .filter_map(|(a, b, w)| {
                let (ia, ib) = (index(a)?, index(b)?);
                Some(if *w == 0 { (ia, ib) } else { (ib, ia) })
            })
            .collect();
        let players = self.store.list_players().await.map_err(status_of)?;
        let anchor = rows.iter().position(|x| {
            players
                .iter()
                .any(|p| p.player_id == x.player_id && p.role == "anchor")
        });
        let fit = crate::ratings::bt_fit(
            rows.len(),
            &games,
            &crate::ratings::BtConfig::default(),
            anchor,
            1000.0,
        );
        let ratings: Vec<v1::Rating> = rows
            .iter()
            .enumerate()
            .skip(start)
            .take(page)
            .map(|(i, x)| v1::Rating {
                player_id: x.player_id.clone(),
                version: x.version,
                name: x.name.clone(),
                elo: x.elo,
                bt: fit.rating[i],
                bt_lo95: fit.lo95[i],
                bt_hi95: fit.hi95[i],
                games: x.record[0],
                wins: x.record[1],
                losses: x.record[2],
                points_won: 0,
                points_lost: 0,
            })
            .collect();
        let next = start + ratings.len();
        Ok(Response::new(v1::GetRatingsResponse {
            ratings,
            next_page_token: if next < rows.len() {
                next.to_string()
            } else {
                String::new()
            },
            bt_computed_ms: now_ms(),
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
        let (status, score) = self.store.match_status(id).await.map_err(status_of)?;
        Ok(Response::new(v1::Match {
            match_id: id.clone(),
            status,
            score: score.map(|s| s.to_vec()).unwrap_or_default(),
            ..Default::default()
        }))
    }

    async fn list_matches(
        &self,
        _req: Request<v1::ListMatchesRequest>,
    ) -> Result<Response<v1::ListMatchesResponse>, Status> {
        Err(not_built("ListMatches"))
    }

    async fn add_player(
        &self,
        req: Request<v1::AddPlayerRequest>,
    ) -> Result<Response<v1::Player>, Status> {
        self.tokens.check(&req, Role::Admin)?;
        let r = req.into_inner();
        if r.name.trim().is_empty() || r.name.len() > 128 {
            return Err(Status::invalid_argument("name must be 1-128 characters"));
        }
        let kind = r
            .kind
            .ok_or_else(|| Status::invalid_argument("player kind is required"))?;
        let kind_json = kind_to_json(&kind)?;
        let checkpoint_sha256 = match &kind.kind {
            Some(Kind::Policy(p)) => Some(p.checkpoint_sha256.clone()),
            _ => None,
        };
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
        let now = now_ms();
        let new = NewPlayer {
            player_id: player_id.clone(),
            name: r.name,
            role,
            kind_json,
            checkpoint_sha256,
        };
        self.store.add_player(&new, now).await.map_err(status_of)?;
        tracing::info!(%player_id, name = %new.name, "player added");
        let players = self.store.list_players().await.map_err(status_of)?;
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
        self.tokens.check(&req, Role::Admin)?;
        let id = req.into_inner().player_id;
        self.store.retire_player(&id).await.map_err(status_of)?;
        let players = self.store.list_players().await.map_err(status_of)?;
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
        Ok(Response::new(v1::LeagueStatus {
            arena_version: self.arena_version.clone(),
            ..Default::default()
        }))
    }

    type WatchEventsStream = EventStream;

    async fn watch_events(
        &self,
        _req: Request<v1::WatchEventsRequest>,
    ) -> Result<Response<Self::WatchEventsStream>, Status> {
        Err(not_built("WatchEvents"))
    }
}

/// Serves the league on `listener` until `shutdown` resolves: LeagueService, gRPC health
/// (reporting SERVING) and server reflection (v1), all on one port.
pub async fn run(
    listener: TcpListener,
    store: Store,
    tokens: Tokens,
    arena_version: String,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let workers = crate::workers::WorkerApi::new(
        store.clone(),
        Arc::new(tokens.clone()),
        arena_version.clone(),
        crate::workers::LeaseConfig::default(),
    );
    let api = LeagueApi::new(store, tokens, arena_version);
    let (reporter, health) = tonic_health::server::health_reporter();
    reporter
        .set_serving::<LeagueServiceServer<LeagueApi>>()
        .await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let league = LeagueServiceServer::new(api)
        .max_decoding_message_size(MESSAGE_BYTES_MAX)
        .max_encoding_message_size(MESSAGE_BYTES_MAX);
    let workers = proto::v1::worker_service_server::WorkerServiceServer::new(workers)
        .max_decoding_message_size(MESSAGE_BYTES_MAX)
        .max_encoding_message_size(MESSAGE_BYTES_MAX);
    tracing::info!(addr = %listener.local_addr()?, "league serving");
    tonic::transport::Server::builder()
        .add_service(health)
        .add_service(reflection)
        .add_service(league)
        .add_service(workers)
        .serve_with_incoming_shutdown(
            tokio_stream::wrappers::TcpListenerStream::new(listener),
            shutdown,
        )
        .await?;
    Ok(())
}
