//! `WorkerService`: registration (arena version checked), heartbeats that extend leases, match
//! leases, idempotent results and checkpoint download. Trajectory upload comes with the learner.

use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use proto::v1::worker_service_server::WorkerService;
use proto::v1::{self};
use storage::{MatchResult, ReportOutcome, Store};
use tokio_stream::Stream;
use tonic::{Request, Response, Status, Streaming};

use crate::service::{Role, Tokens, now_ms, status_of};

/// Lease timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LeaseConfig {
    /// How long a lease lives without a heartbeat (ms).
    pub lease_duration_ms: u32,
    /// How often workers should heartbeat (ms): a third of the lease, so two can be lost.
    pub heartbeat_interval_ms: u32,
    /// Leases per match before it is marked failed.
    pub attempts_max: u32,
    /// Most matches one lease call hands out.
    pub matches_per_lease_max: u32,
}

impl Default for LeaseConfig {
    fn default() -> Self {
        Self {
            lease_duration_ms: 30_000,
            heartbeat_interval_ms: 10_000,
            attempts_max: 3,
            matches_per_lease_max: 64,
        }
    }
}

/// Checkpoint bytes per streamed chunk.
pub const CHECKPOINT_CHUNK_BYTES: usize = 1024 * 1024;

/// The WorkerService implementation.
#[derive(Debug, Clone)]
pub struct WorkerApi {
    store: Store,
    tokens: Arc<Tokens>,
    arena_version: String,
    leases: LeaseConfig,
    counter: Arc<AtomicU64>,
}

impl WorkerApi {
    /// Over a store.
    pub fn new(
        store: Store,
        tokens: Arc<Tokens>,
        arena_version: String,
        leases: LeaseConfig,
    ) -> Self {
        Self {
            store,
            tokens,
            arena_version,
            leases,
            counter: Arc::new(AtomicU64::new(0)),
        }
    }

    fn fresh_id(&self, prefix: &str, salt: &str) -> String {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let h = storage::sha256_hex(format!("{salt}/{}/{n}", now_ms()).as_bytes());
        format!("{prefix}-{}", &h[..16])
    }
}

type ChunkStream = Pin<Box<dyn Stream<Item = Result<v1::CheckpointChunk, Status>> + Send>>;

#[tonic::async_trait]
impl WorkerService for WorkerApi {
    async fn register(
        &self,
        req: Request<v1::RegisterRequest>,
    ) -> Result<Response<v1::RegisterResponse>, Status> {
        self.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        if r.arena_version != self.arena_version {
            return Err(Status::failed_precondition(format!(
                "worker runs arena '{}', the league runs '{}'",
                r.arena_version, self.arena_version
            )));
        }
        if r.cores == 0 || r.hostname.is_empty() {
            return Err(Status::invalid_argument(
                "hostname and cores >= 1 are required",
            ));
        }
        let worker_id = self.fresh_id("w", &r.hostname);
        self.store
            .upsert_worker(&worker_id, &r.hostname, r.cores, &r.arena_version, now_ms())
            .await
            .map_err(status_of)?;
        tracing::info!(%worker_id, hostname = %r.hostname, cores = r.cores, "worker registered");
        Ok(Response::new(v1::RegisterResponse {
            worker_id,
            heartbeat_interval_ms: self.leases.heartbeat_interval_ms,
            lease_duration_ms: self.leases.lease_duration_ms,
        }))
    }

    async fn heartbeat(
        &self,
        req: Request<v1::HeartbeatRequest>,
    ) -> Result<Response<v1::HeartbeatResponse>, Status> {
        self.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        let now = now_ms();
        let extended = self
            .store
            .heartbeat(
                &r.worker_id,
                &r.lease_ids,
                now + self.leases.lease_duration_ms as i64,
                now,
            )
            .await
            .map_err(status_of)?;
        Ok(Response::new(v1::HeartbeatResponse {
            extended_lease_ids: extended,
        }))
    }

    async fn lease_matches(
        &self,
        req: Request<v1::LeaseRequest>,
    ) -> Result<Response<v1::LeaseResponse>, Status> {
        self.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        let now = now_ms();
        // Expired leases go back to the queue before new ones are handed out.
        self.store
            .expire_leases(now, self.leases.attempts_max)
            .await
            .map_err(status_of)?;
        let lease_id = self.fresh_id("l", &r.worker_id);
        let expires = now + self.leases.lease_duration_ms as i64;
        let n = r.max_matches.clamp(1, self.leases.matches_per_lease_max);
        let ids = self
            .store
            .lease_matches(&r.worker_id, &lease_id, n, expires)
            .await
            .map_err(status_of)?;
        let mut matches = Vec::with_capacity(ids.len());
        let players = if ids.is_empty() {
            vec![]
        } else {
            self.store.list_players().await.map_err(status_of)?
        };
        let kind_of = |id: &str| {
            players
                .iter()
                .find(|p| p.player_id == id)
                .and_then(|p| crate::service::kind_from_json(&p.kind_json))
        };
        for id in ids {
            let m = self.store.match_spec(&id).await.map_err(status_of)?;
            let side = |(p, v): (String, u32)| v1::MatchSide {
                kind: kind_of(&p),
                player_id: p,
                version: v,
            };
            matches.push(v1::MatchSpec {
                match_id: m.match_id,
                lease_id: lease_id.clone(),
                lease_expires_ms: expires,
                sides: vec![side(m.a), side(m.b)],
                seed: m.seed,
                arena_config_toml: m.config_toml,
                config_hash: m.config_hash,
                trajectory_player_ids: vec![],
            });
        }
        Ok(Response::new(v1::LeaseResponse { matches }))
    }

    async fn report_result(
        &self,
        req: Request<v1::ReportResultRequest>,
    ) -> Result<Response<v1::ReportResultResponse>, Status> {
        self.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        if r.score.len() != 2 || r.winner > 1 {
            return Err(Status::invalid_argument(
                "score needs two entries and winner 0 or 1",
            ));
        }
        if r.arena_version != self.arena_version {
            return Err(Status::failed_precondition(
                "result from another arena version",
            ));
        }
        let ev = r.events.unwrap_or_default();
        let result = MatchResult {
            score: [r.score[0], r.score[1]],
            winner: r.winner as u8,
            events_json: serde_json::json!({
                "rallies": ev.rallies, "lets": ev.lets,
                "contacts": ev.contacts, "valid_returns": ev.valid_returns,
            })
            .to_string(),
            events_sha256: ev.events_sha256,
            sim_duration_s: r.sim_duration_s,
        };
        // Elo changes once, in the result's own transaction; anchors (role "anchor") stay fixed.
        let spec = self
            .store
            .match_spec(&r.match_id)
            .await
            .map_err(status_of)?;
        let players = self.store.list_players().await.map_err(status_of)?;
        let anchor = |id: &str| {
            players
                .iter()
                .any(|p| p.player_id == id && p.role == "anchor")
        };
        let fixed = [anchor(&spec.a.0), anchor(&spec.b.0)];
        let elo = crate::ratings::EloConfig::default();
        let k = elo.k;
        let rate = move |cur: [f64; 2], w: u8| {
            let (w, l) = (usize::from(w), 1 - usize::from(w));
            let delta = k * (1.0 - crate::ratings::p_win(cur[w], cur[l]));
            let mut new = cur;
            if !fixed[w] {
                new[w] += delta;
            }
            if !fixed[l] {
                new[l] -= delta;
            }
            new
        };
        // Acknowledged only after the store's transaction has committed.
        let outcome = self
            .store
            .report_result_rated(
                &r.match_id,
                &r.lease_id,
                &result,
                now_ms(),
                elo.initial,
                rate,
            )
            .await
            .map_err(status_of)?;
        Ok(Response::new(v1::ReportResultResponse {
            accepted: true,
            duplicate: outcome == ReportOutcome::Duplicate,
        }))
    }

    async fn upload_trajectories(
        &self,
        req: Request<Streaming<v1::TrajectoryChunk>>,
    ) -> Result<Response<v1::UploadTrajectoriesResponse>, Status> {
        self.tokens.check(&req, Role::Worker)?;
        Err(Status::unimplemented("UploadTrajectories is not built yet"))
    }

    type FetchCheckpointStream = ChunkStream;

    async fn fetch_checkpoint(
        &self,
        req: Request<v1::FetchCheckpointRequest>,
    ) -> Result<Response<Self::FetchCheckpointStream>, Status> {
        self.tokens.check(&req, Role::Worker)?;
        let sha = req.into_inner().checkpoint_sha256;
        let bytes = self.store.get_checkpoint(&sha).await.map_err(status_of)?;
        let total = bytes.len() as u64;
        let chunks: Vec<Result<v1::CheckpointChunk, Status>> = bytes
            .chunks(CHECKPOINT_CHUNK_BYTES)
            .enumerate()
            .map(|(i, c)| {
                Ok(v1::CheckpointChunk {
                    data: c.to_vec(),
                    total_bytes: if i == 0 { total } else { 0 },
                })
            })
            .collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }
}
