//! `WorkerService`: registration (arena version checked), heartbeats that extend leases, match
//! leases, idempotent results, trajectory upload (bounded, checked, routed to the player's
//! learner) and checkpoint download.

use std::pin::Pin;
use std::sync::Arc;

use proto::v1::worker_service_server::WorkerService;
use proto::v1::{self};
use storage::{LeaseId, MatchId, MatchResult, PlayerId, ReportOutcome, WorkerId};
use tokio_stream::Stream;
use tonic::{Request, Response, Status, Streaming};

use crate::auth::Role;
use crate::clock::now_ms;
use crate::convert::status_of;
use crate::core::League;

/// Checkpoint bytes per streamed chunk.
pub const CHECKPOINT_CHUNK_BYTES: usize = 1024 * 1024;

/// The WorkerService implementation.
#[derive(Debug, Clone)]
pub struct WorkerApi {
    league: Arc<League>,
}

impl WorkerApi {
    /// Tells watchers a match finished and both sides' ratings changed.
    /// Tells the watchers about a finished match and its two ratings, reading only that
    /// match, its two players and their two ratings (spawned after the ack: a watcher never
    /// delays a worker's report).
    async fn announce(league: Arc<League>, match_id: MatchId) {
        use v1::league_event::Event;
        let store = &league.store;
        let Ok(m) = store.get_match(&match_id).await else {
            return;
        };
        let roster = crate::convert::Roster::of(store, &[&m.spec.a.player, &m.spec.b.player])
            .await
            .unwrap_or_default();
        league.emit(Event::MatchFinished(crate::convert::match_msg(&m, &roster)));
        let Ok(rows) = store
            .ratings_of(&[m.spec.a.clone(), m.spec.b.clone()])
            .await
        else {
            return;
        };
        for row in &rows {
            league.emit(Event::RatingChanged(crate::convert::rating_msg(row, None)));
        }
    }

    /// Over the league's state.
    pub fn new(league: Arc<League>) -> Self {
        Self { league }
    }

    /// A worker could not play a match: marked failed at once, with its reason.
    async fn report_failure(
        &self,
        r: &v1::ReportResultRequest,
    ) -> Result<Response<v1::ReportResultResponse>, Status> {
        if r.failure.len() > proto::FAILURE_BYTES_MAX {
            return Err(Status::invalid_argument(format!(
                "a failure reason is at most {} bytes",
                proto::FAILURE_BYTES_MAX
            )));
        }
        let outcome = self
            .league
            .store
            .fail_leased(
                &MatchId::from(&r.match_id),
                &LeaseId::from(&r.lease_id),
                &r.failure,
                now_ms(),
            )
            .await
            .map_err(status_of)?;
        tracing::warn!(match_id = %r.match_id, worker_id = %r.worker_id, reason = %r.failure, "match failed on its worker");
        if outcome == ReportOutcome::Accepted {
            self.league.metrics.matches_failed.inc();
        }
        Ok(Response::new(v1::ReportResultResponse {
            accepted: true,
            duplicate: outcome == ReportOutcome::Duplicate,
        }))
    }

    /// Stores an evaluation job's counts (once, as any result), and tells watchers when the
    /// evaluation it belongs to is complete.
    async fn report_eval(
        &self,
        r: &v1::ReportResultRequest,
        c: &v1::EvalCounts,
    ) -> Result<Response<v1::ReportResultResponse>, Status> {
        if r.arena_version != self.league.arena.version {
            return Err(Status::failed_precondition(
                "result from another arena version",
            ));
        }
        let store = &self.league.store;
        let match_id = MatchId::from(&r.match_id);
        let m = store.get_match(&match_id).await.map_err(status_of)?;
        let storage::Purpose::Evaluation {
            evaluation_id,
            serves,
        } = &m.spec.purpose
        else {
            return Err(Status::invalid_argument(format!(
                "match {} is not an evaluation job",
                r.match_id
            )));
        };
        if r.config_hash != m.spec.config_hash {
            return Err(Status::failed_precondition(
                "counts from another arena config than the job's",
            ));
        }
        crate::evaluations::check_counts(c, *serves)?;
        let ev = r.events.clone().unwrap_or_default();
        let result = MatchResult {
            score: [0, 0],
            winner: 0,
            events: Default::default(),
            events_sha256: crate::convert::sha256_opt_arg("events_sha256", &ev.events_sha256)?,
            sim_duration_s: r.sim_duration_s.max(0.0),
            eval_counts_json: Some(crate::evaluations::counts_to_json(c)),
        };
        let outcome = store
            .report_result(&match_id, &LeaseId::from(&r.lease_id), &result, now_ms())
            .await
            .map_err(status_of)?;
        if outcome == ReportOutcome::Accepted {
            self.league.metrics.eval_jobs_done.inc();
        }
        if outcome == ReportOutcome::Accepted
            && let Ok(e) = store.get_evaluation(evaluation_id).await
            && e.status() != storage::EvaluationStatus::Running
        {
            let msg = crate::evaluations::evaluation_msg(&e);
            tracing::info!(evaluation_id = %msg.evaluation_id, status = %msg.status, serves = msg.serves, "evaluation finished");
            self.league
                .emit(v1::league_event::Event::EvaluationFinished(msg));
        }
        Ok(Response::new(v1::ReportResultResponse {
            accepted: true,
            duplicate: outcome == ReportOutcome::Duplicate,
        }))
    }

    /// Checks one uploaded chunk against the limits and its match.
    fn check_chunk(
        &self,
        c: &v1::TrajectoryChunk,
        spec: &storage::NewMatch,
    ) -> Result<u64, Status> {
        let limits = &self.league.cfg.limits;
        let steps = c.log_probs.len();
        if steps == 0 || steps > limits.trajectory_chunk_steps_max as usize {
            return Err(Status::invalid_argument(format!(
                "a chunk holds 1 to {} steps, this one {steps}",
                limits.trajectory_chunk_steps_max
            )));
        }
        let consistent = c.obs_dim > 0
            && c.act_dim > 0
            && c.observations.len() == steps * c.obs_dim as usize
            && c.actions.len() == steps * c.act_dim as usize
            && c.rewards.len() == steps
            && c.dones.len() == steps
            && c.values.len() == steps
            && (c.means.is_empty() || c.means.len() == steps * c.act_dim as usize)
            && (c.log_std.is_empty() || c.log_std.len() == c.act_dim as usize)
            && c.signals.len() == steps * c.signals_dim as usize;
        if !consistent {
            return Err(Status::invalid_argument(
                "chunk arrays disagree with its steps, obs_dim, act_dim and signals_dim",
            ));
        }
        let finite = c
            .observations
            .iter()
            .chain(&c.actions)
            .chain(&c.log_probs)
            .chain(&c.rewards)
            .chain(&c.values)
            .chain(&c.means)
            .chain(&c.log_std)
            .chain(&c.signals)
            .chain(&c.bootstrap_value)
            .all(|x| x.is_finite());
        if !finite {
            return Err(Status::invalid_argument(
                "chunk holds NaN or infinite values",
            ));
        }
        let player_id = PlayerId::from(&c.player_id);
        if !spec.trajectories.contains(&player_id) {
            return Err(Status::failed_precondition(format!(
                "match {} does not stream {}'s trajectories",
                spec.match_id, c.player_id
            )));
        }
        let version_ok = [&spec.a, &spec.b]
            .iter()
            .any(|s| s.player == player_id && s.version == c.version);
        if !version_ok {
            return Err(Status::invalid_argument(format!(
                "{} did not play match {} at version {}",
                c.player_id, spec.match_id, c.version
            )));
        }
        Ok(steps as u64)
    }
}

/// Longest hostname a worker may register (bytes): a DNS name's limit (RFC 1035).
pub const HOSTNAME_BYTES_MAX: usize = 253;
/// Longest worker or lease id a request may carry (bytes): the league issues 18-byte ids.
pub const ID_BYTES_MAX: usize = 64;

type ChunkStream = Pin<Box<dyn Stream<Item = Result<v1::CheckpointChunk, Status>> + Send>>;

#[tonic::async_trait]
impl WorkerService for WorkerApi {
    async fn register(
        &self,
        req: Request<v1::RegisterRequest>,
    ) -> Result<Response<v1::RegisterResponse>, Status> {
        self.league.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        if r.arena_version != self.league.arena.version {
            return Err(Status::failed_precondition(format!(
                "worker runs arena '{}', the league runs '{}'",
                r.arena_version, self.league.arena.version
            )));
        }
        if r.cores == 0 || r.hostname.is_empty() {
            return Err(Status::invalid_argument(
                "hostname and cores >= 1 are required",
            ));
        }
        let limits = &self.league.cfg.limits;
        if r.cores > limits.worker_cores_max {
            return Err(Status::invalid_argument(format!(
                "cores {} exceeds limits.worker_cores_max = {}",
                r.cores, limits.worker_cores_max
            )));
        }
        if r.hostname.len() > HOSTNAME_BYTES_MAX {
            return Err(Status::invalid_argument(format!(
                "hostname of {} bytes exceeds {HOSTNAME_BYTES_MAX} bytes",
                r.hostname.len()
            )));
        }
        let worker_id = WorkerId::new(self.league.fresh_id("w", &r.hostname));
        self.league
            .store
            .upsert_worker(&worker_id, &r.hostname, r.cores, &r.arena_version, now_ms())
            .await
            .map_err(status_of)?;
        tracing::info!(%worker_id, hostname = %r.hostname, cores = r.cores, "worker registered");
        Ok(Response::new(v1::RegisterResponse {
            worker_id: worker_id.into_string(),
            heartbeat_interval_ms: self.league.cfg.leases.heartbeat_interval_ms,
            lease_duration_ms: self.league.cfg.leases.lease_duration_ms,
        }))
    }

    async fn heartbeat(
        &self,
        req: Request<v1::HeartbeatRequest>,
    ) -> Result<Response<v1::HeartbeatResponse>, Status> {
        self.league.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        let limit = self.league.cfg.limits.heartbeat_leases_max;
        if r.lease_ids.len() > limit {
            return Err(Status::invalid_argument(format!(
                "{} lease ids exceed limits.heartbeat_leases_max = {limit}",
                r.lease_ids.len()
            )));
        }
        if let Some(id) = r
            .lease_ids
            .iter()
            .chain([&r.worker_id])
            .find(|id| id.len() > ID_BYTES_MAX)
        {
            return Err(Status::invalid_argument(format!(
                "an id of {} bytes exceeds {ID_BYTES_MAX} bytes",
                id.len()
            )));
        }
        let now = now_ms();
        let extended = self
            .league
            .store
            .heartbeat(
                &WorkerId::from(&r.worker_id),
                &r.lease_ids.iter().map(LeaseId::from).collect::<Vec<_>>(),
                now + self.league.cfg.leases.lease_duration_ms as i64,
                now,
            )
            .await
            .map_err(status_of)?;
        Ok(Response::new(v1::HeartbeatResponse {
            extended_lease_ids: extended.into_iter().map(String::from).collect(),
        }))
    }

    async fn lease_matches(
        &self,
        req: Request<v1::LeaseRequest>,
    ) -> Result<Response<v1::LeaseResponse>, Status> {
        self.league.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        let leases = &self.league.cfg.leases;
        let now = now_ms();
        let lease_id = LeaseId::new(self.league.fresh_id("l", &r.worker_id));
        let expires = now + leases.lease_duration_ms as i64;
        let n = r.max_matches.clamp(1, leases.matches_per_lease_max);
        // The queue was found empty a moment ago: answer so without the writer (thousands of
        // idle workers polling would otherwise queue a write each), and note the sign of life
        // for the scheduler's next flush.
        if self.league.queue_known_empty(now) {
            self.league.note_seen(&r.worker_id, now);
            return Ok(Response::new(v1::LeaseResponse { matches: vec![] }));
        }
        let store = &self.league.store;
        let rows = store
            // Leasing is a sign of life, as a heartbeat is.
            .lease_seen(
                &WorkerId::from(&r.worker_id),
                &lease_id,
                n,
                expires,
                Some(now),
            )
            .await
            .map_err(status_of)?;
        if rows.is_empty() {
            self.league.queue_found_empty(now);
        }
        let ids: Vec<&PlayerId> = rows
            .iter()
            .flat_map(|m| [&m.spec.a.player, &m.spec.b.player])
            .collect();
        let roster = crate::convert::Roster::of(store, &ids)
            .await
            .map_err(status_of)?;
        let mut matches = Vec::with_capacity(rows.len());
        for m in rows {
            let eval = match &m.spec.purpose {
                storage::Purpose::Evaluation {
                    evaluation_id,
                    serves,
                } => Some(v1::EvalJob {
                    evaluation_id: evaluation_id.to_string(),
                    condition: self
                        .league
                        .conditions
                        .iter()
                        .find(|(_, c)| c.config_hash == m.spec.config_hash)
                        .map(|(name, _)| name.to_string())
                        .unwrap_or_default(),
                    serves: *serves,
                }),
                _ => None,
            };
            let sides = crate::convert::sides_msg(&m, &roster);
            matches.push(v1::MatchSpec {
                match_id: m.spec.match_id.into_string(),
                lease_id: lease_id.to_string(),
                lease_expires_ms: expires,
                sides,
                seed: m.spec.seed,
                arena_config_toml: m.spec.config_toml,
                config_hash: m.spec.config_hash,
                trajectory_player_ids: m.spec.trajectories.into_iter().map(String::from).collect(),
                eval,
            });
        }
        Ok(Response::new(v1::LeaseResponse { matches }))
    }

    async fn report_result(
        &self,
        req: Request<v1::ReportResultRequest>,
    ) -> Result<Response<v1::ReportResultResponse>, Status> {
        self.league.tokens.check(&req, Role::Worker)?;
        let r = req.into_inner();
        if !r.failure.is_empty() {
            return self.report_failure(&r).await;
        }
        if let Some(c) = &r.eval_counts {
            return self.report_eval(&r, c).await;
        }
        if r.score.len() != 2 || r.winner > 1 {
            return Err(Status::invalid_argument(
                "score needs two entries and winner 0 or 1",
            ));
        }
        if r.arena_version != self.league.arena.version {
            return Err(Status::failed_precondition(
                "result from another arena version",
            ));
        }
        if !(r.sim_duration_s.is_finite() && r.sim_duration_s >= 0.0) {
            return Err(Status::invalid_argument("sim_duration_s must be >= 0"));
        }
        let match_id = MatchId::from(&r.match_id);
        let ev = r.events.unwrap_or_default();
        if [&ev.contacts, &ev.valid_returns, &ev.falls]
            .iter()
            .any(|v| v.len() > 2)
        {
            return Err(Status::invalid_argument(
                "events: contacts, valid_returns and falls hold one count per side (at most 2)",
            ));
        }
        let result = MatchResult {
            score: [r.score[0], r.score[1]],
            winner: r.winner as u8,
            events: (&ev).into(),
            events_sha256: crate::convert::sha256_opt_arg("events_sha256", &ev.events_sha256)?,
            sim_duration_s: r.sim_duration_s,
            eval_counts_json: None,
        };
        // Elo changes once, in the result's own transaction; anchors stay fixed.
        let k = self.league.cfg.ratings.elo_k;
        let rate = move |cur, anchors, w| crate::ratings::elo_update(cur, anchors, w, k);
        let store = &self.league.store;
        // Acknowledged only after the store's transaction has committed.
        let arrived = std::time::Instant::now();
        let outcome = store
            .report_result_rated(
                &match_id,
                &LeaseId::from(&r.lease_id),
                &result,
                now_ms(),
                self.league.cfg.ratings.elo_initial,
                rate,
            )
            .await
            .map_err(status_of)?;
        self.league
            .metrics
            .result_commit_seconds
            .observe(arrived.elapsed().as_secs_f64());
        if outcome == ReportOutcome::Accepted {
            self.league.metrics.matches_done.inc();
            self.league.results_arrived.notify_one();
            if self.league.events.receiver_count() > 0 {
                tokio::spawn(Self::announce(Arc::clone(&self.league), match_id));
            }
        }
        Ok(Response::new(v1::ReportResultResponse {
            accepted: true,
            duplicate: outcome == ReportOutcome::Duplicate,
        }))
    }

    async fn upload_trajectories(
        &self,
        req: Request<Streaming<v1::TrajectoryChunk>>,
    ) -> Result<Response<v1::UploadTrajectoriesResponse>, Status> {
        self.league.tokens.check(&req, Role::Worker)?;
        let mut stream = req.into_inner();
        let max_chunks = self.league.cfg.limits.upload_chunks_max;
        let (mut chunks, mut steps) = (0u32, 0u64);
        let mut spec: Option<(storage::NewMatch, String)> = None;
        while let Some(c) = stream.message().await? {
            chunks += 1;
            if chunks > max_chunks {
                return Err(Status::resource_exhausted(format!(
                    "an upload holds at most {max_chunks} chunks"
                )));
            }
            if spec
                .as_ref()
                .is_none_or(|(s, _)| s.match_id != c.match_id.as_str())
            {
                let match_id = MatchId::from(&c.match_id);
                let store = &self.league.store;
                let s = store.match_spec(&match_id).await.map_err(status_of)?;
                if !store
                    .lease_live(&match_id, &LeaseId::from(&c.lease_id))
                    .await
                    .map_err(status_of)?
                {
                    return Err(Status::failed_precondition(format!(
                        "lease '{}' of match {} is not live (expired, reported or handed on): \
                         its trajectories are refused",
                        c.lease_id, c.match_id
                    )));
                }
                spec = Some((s, c.lease_id.clone()));
            }
            let Some((s, lease_id)) = spec.as_ref() else {
                continue;
            };
            if *lease_id != c.lease_id {
                return Err(Status::invalid_argument(
                    "the chunks of one match name different leases",
                ));
            }
            steps += self.check_chunk(&c, s)?;
            let delivered = self.league.learners.deliver(c);
            let m = &self.league.metrics;
            match &delivered {
                Ok(()) => m.learner_chunks_delivered.inc(),
                Err(_) => m.learner_chunks_refused.inc(),
            };
            delivered?;
        }
        Ok(Response::new(v1::UploadTrajectoriesResponse {
            steps_accepted: steps,
        }))
    }

    type FetchCheckpointStream = ChunkStream;

    async fn fetch_checkpoint(
        &self,
        req: Request<v1::FetchCheckpointRequest>,
    ) -> Result<Response<Self::FetchCheckpointStream>, Status> {
        self.league.tokens.check(&req, Role::Worker)?;
        let sha =
            crate::convert::sha256_arg("checkpoint_sha256", &req.into_inner().checkpoint_sha256)?;
        let bytes = self
            .league
            .store
            .get_checkpoint(&sha)
            .await
            .map_err(status_of)?;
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
