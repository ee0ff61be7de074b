//! The leasing loop: register, lease as many matches as there are cores, play them in parallel,
//! heartbeat the leases while they run, report each result, and stop cleanly on request.

use std::time::Duration;

use proto::v1::{self, worker_service_client::WorkerServiceClient};
use tonic::metadata::MetadataValue;
use tonic::transport::{Channel, Endpoint};
use tonic::{Request, Status};

use crate::play_match;

/// Worker settings.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    /// Coordinator URL (`http://HOST:PORT`).
    pub coordinator: String,
    /// The worker bearer token.
    pub token: String,
    /// Matches played at once (default: the cores).
    pub slots: u32,
    /// Hostname reported at registration.
    pub hostname: String,
    /// Idle wait when the queue is empty (ms).
    pub poll_ms: u64,
    /// Stop after this many matches (0 = never).
    pub max_matches: u64,
}

/// Reconnect backoff bounds (ms).
pub const BACKOFF_MS: [u64; 2] = [200, 5_000];

fn authed<T>(msg: T, token: &str) -> Result<Request<T>, Status> {
    let mut r = Request::new(msg);
    let v = MetadataValue::try_from(format!("Bearer {token}"))
        .map_err(|_| Status::invalid_argument("token is not a valid header value"))?;
    r.metadata_mut().insert("authorization", v);
    Ok(r)
}

async fn connect(url: &str, stop: &tokio::sync::watch::Receiver<bool>) -> Option<Channel> {
    let mut wait = BACKOFF_MS[0];
    loop {
        if *stop.borrow() {
            return None;
        }
        match Endpoint::from_shared(url.to_string()).ok()?.connect().await {
            Ok(c) => return Some(c),
            Err(e) => {
                tracing::warn!(error = %e, wait_ms = wait, "coordinator unreachable, retrying");
                tokio::time::sleep(Duration::from_millis(wait)).await;
                wait = (wait * 2).min(BACKOFF_MS[1]);
            }
        }
    }
}

/// Runs until `stop` turns true (then finishes the matches in hand) or `max_matches` are done.
/// Returns the matches reported.
pub async fn run(
    cfg: WorkerConfig,
    stop: tokio::sync::watch::Receiver<bool>,
) -> Result<u64, Status> {
    let Some(channel) = connect(&cfg.coordinator, &stop).await else {
        return Ok(0);
    };
    let mut client = WorkerServiceClient::new(channel);
    let reg = client
        .register(authed(
            v1::RegisterRequest {
                hostname: cfg.hostname.clone(),
                cores: cfg.slots.max(1),
                arena_version: arena::ARENA_VERSION.into(),
            },
            &cfg.token,
        )?)
        .await?
        .into_inner();
    tracing::info!(worker_id = %reg.worker_id, "registered");
    let mut done = 0u64;
    while !*stop.borrow() && (cfg.max_matches == 0 || done < cfg.max_matches) {
        let want = if cfg.max_matches == 0 {
            cfg.slots
        } else {
            cfg.slots.min((cfg.max_matches - done) as u32)
        };
        let lease = client
            .lease_matches(authed(
                v1::LeaseRequest {
                    worker_id: reg.worker_id.clone(),
                    max_matches: want,
                },
                &cfg.token,
            )?)
            .await?
            .into_inner();
        if lease.matches.is_empty() {
            tokio::time::sleep(Duration::from_millis(cfg.poll_ms)).await;
            continue;
        }
        let lease_ids: Vec<String> = lease.matches.iter().map(|m| m.lease_id.clone()).collect();
        let tasks: Vec<_> = lease
            .matches
            .into_iter()
            .map(|spec| tokio::task::spawn_blocking(move || (play_match(&spec), spec)))
            .collect();
        // Heartbeat while the matches run.
        let mut hb_client = client.clone();
        let (hb_stop_tx, mut hb_stop) = tokio::sync::oneshot::channel::<()>();
        let hb = {
            let (worker_id, token) = (reg.worker_id.clone(), cfg.token.clone());
            let every = Duration::from_millis(reg.heartbeat_interval_ms.max(100) as u64);
            tokio::spawn(async move {
                loop {
                    tokio::select! {
                        _ = &mut hb_stop => break,
                        _ = tokio::time::sleep(every) => {
                            let req = v1::HeartbeatRequest { worker_id: worker_id.clone(), lease_ids: lease_ids.clone() };
                            if let Ok(r) = authed(req, &token)
                                && let Err(e) = hb_client.heartbeat(r).await
                            {
                                tracing::warn!(error = %e, "heartbeat failed");
                            }
                        }
                    }
                }
            })
        };
        for t in tasks {
            let (outcome, spec) = t
                .await
                .map_err(|e| Status::internal(format!("match task: {e}")))?;
            match outcome {
                Ok(o) => {
                    let r = client
                        .report_result(authed(
                            v1::ReportResultRequest {
                                worker_id: reg.worker_id.clone(),
                                match_id: spec.match_id.clone(),
                                lease_id: spec.lease_id.clone(),
                                score: o.score.to_vec(),
                                winner: o.winner,
                                events: Some(o.events),
                                sim_duration_s: o.sim_duration_s,
                                arena_version: o.arena_version,
                                config_hash: o.config_hash,
                            },
                            &cfg.token,
                        )?)
                        .await;
                    match r {
                        Ok(_) => done += 1,
                        Err(e) => {
                            tracing::warn!(match_id = %spec.match_id, error = %e, "report refused")
                        }
                    }
                }
                // The lease expires and the match goes back to the queue.
                Err(e) => {
                    tracing::warn!(match_id = %spec.match_id, error = %e, "match could not be played")
                }
            }
        }
        let _ = hb_stop_tx.send(());
        let _ = hb.await;
    }
    tracing::info!(matches = done, "worker stopping");
    Ok(done)
}
