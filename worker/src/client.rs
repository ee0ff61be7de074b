//! The leasing loop: register, lease as many matches as there are cores, play them in parallel,
//! heartbeat the leases while they run, report each result, and stop cleanly on request.

use std::time::Duration;

use proto::v1::{self, worker_service_client::WorkerServiceClient};
use proto::{authed, stop_signal};
use tonic::Status;
use tonic::transport::Channel;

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
    /// Checkpoint cache folder.
    pub cache_dir: std::path::PathBuf,
    /// The outbox: finished reports on disk until acknowledged ([`crate::outbox`]).
    pub outbox_dir: std::path::PathBuf,
    /// Serve each policy's forward passes batched across the slots (`crate::policy_nets`).
    pub batched_inference: bool,
    /// TLS files for an `https://` coordinator.
    pub tls: proto::ClientTls,
    /// HTTP/2 keepalive: ping interval and ping timeout (ms; defaults
    /// [`proto::KEEPALIVE_INTERVAL_MS`], [`proto::KEEPALIVE_TIMEOUT_MS`]).
    pub keepalive_ms: [u64; 2],
}

/// The worker's command line (the `worker` binary and `league worker`).
#[derive(clap::Args, Debug, Clone)]
pub struct WorkerArgs {
    /// Coordinator URL.
    #[arg(
        long,
        env = "LEAGUE_COORDINATOR",
        default_value = "http://127.0.0.1:50051"
    )]
    pub coordinator: String,
    /// Worker bearer token.
    #[arg(long, env = "LEAGUE_WORKER_TOKEN", hide_env_values = true)]
    pub token: String,
    /// Matches at once (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub slots: u32,
    /// Stop after this many matches (0 = run until stopped).
    #[arg(long, default_value_t = 0)]
    pub max_matches: u64,
    /// Name reported to the coordinator (default: $HOSTNAME).
    #[arg(long)]
    pub name: Option<String>,
    /// Checkpoint cache folder (default: $XDG_CACHE_HOME or ~/.cache, tt-league/checkpoints).
    #[arg(long, env = "LEAGUE_CHECKPOINT_CACHE")]
    pub cache_dir: Option<std::path::PathBuf>,
    /// Outbox folder: each finished match's report is written here before it is sent and
    /// deleted once the coordinator acknowledges it, so no outage or restart loses one
    /// (default: $XDG_STATE_HOME or ~/.local/state, tt-league/outbox/NAME).
    #[arg(long, env = "LEAGUE_WORKER_OUTBOX")]
    pub outbox: Option<std::path::PathBuf>,
    /// TLS files for an `https://` coordinator.
    #[command(flatten)]
    pub tls: proto::ClientTls,
    /// Interval of HTTP/2 pings to the coordinator, also while idle (ms): a connection that
    /// stops answering (half-open, behind a NAT that forgot it) is dropped and dialled again
    /// within this plus --keepalive-timeout-ms.
    #[arg(long, default_value_t = proto::KEEPALIVE_INTERVAL_MS)]
    pub keepalive_interval_ms: u64,
    /// How long a ping may go unanswered before the connection is dropped (ms).
    #[arg(long, default_value_t = proto::KEEPALIVE_TIMEOUT_MS)]
    pub keepalive_timeout_ms: u64,
    /// Serve Prometheus metrics (matches played and failed, per-match wall time) on
    /// `/metrics` at this address, e.g. 127.0.0.1:9101. Off unless set.
    #[arg(long, env = "LEAGUE_WORKER_METRICS")]
    pub metrics: Option<String>,
    /// Batch each policy's forward passes across the slots (one server per checkpoint; the
    /// matches are the same bit for bit). Pays off with many slots per policy: measured 0.96x
    /// with 4 matches on 2 cores (README).
    #[arg(long)]
    pub batched_inference: bool,
}

impl WorkerArgs {
    /// The settings these arguments give.
    pub fn config(&self) -> WorkerConfig {
        let slots = if self.slots == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get() as u32)
        } else {
            self.slots
        };
        let hostname = self
            .name
            .clone()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_else(|| "worker".into());
        WorkerConfig {
            coordinator: self.coordinator.clone(),
            token: self.token.clone(),
            slots,
            outbox_dir: self
                .outbox
                .clone()
                .unwrap_or_else(|| crate::outbox::Outbox::default_dir(&hostname)),
            hostname,
            poll_ms: 200,
            max_matches: self.max_matches,
            cache_dir: self
                .cache_dir
                .clone()
                .unwrap_or_else(crate::checkpoints::CheckpointCache::default_dir),
            batched_inference: self.batched_inference,
            tls: self.tls.clone(),
            keepalive_ms: [self.keepalive_interval_ms, self.keepalive_timeout_ms],
        }
    }
}

/// Runs a worker until Ctrl-C or SIGTERM (then it stops leasing and finishes the matches in
/// hand) or until `max_matches` are reported; returns the matches reported.
pub async fn run_until_signal(args: &WorkerArgs) -> Result<u64, Status> {
    if let Some(addr) = &args.metrics {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| Status::invalid_argument(format!("binding metrics on {addr}: {e}")))?;
        tokio::spawn(async move {
            if let Err(e) = crate::metrics::serve(listener).await {
                tracing::error!(error = %e, "worker metrics stopped");
            }
        });
    }
    let (tx, rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        stop_signal().await;
        tracing::info!("stop requested: finishing the matches in hand");
        let _ = tx.send(true);
    });
    run(args.config(), rx).await
}

/// Reconnect backoff bounds (ms).
pub const BACKOFF_MS: [u64; 2] = [200, 5_000];

async fn connect(cfg: &WorkerConfig, stop: &tokio::sync::watch::Receiver<bool>) -> Option<Channel> {
    let mut wait = BACKOFF_MS[0];
    let url = &cfg.coordinator;
    let [ping_ms, timeout_ms] = cfg.keepalive_ms.map(Duration::from_millis);
    let endpoint = match proto::endpoint_with_tls(url, &cfg.tls) {
        Ok(e) => e
            .http2_keep_alive_interval(ping_ms)
            .keep_alive_timeout(timeout_ms),
        Err(e) => {
            tracing::error!(%url, error = %e, "no endpoint for the coordinator");
            return None;
        }
    };
    loop {
        if *stop.borrow() {
            return None;
        }
        match endpoint.connect().await {
            Ok(c) => return Some(c),
            Err(e) => {
                tracing::warn!(error = %e, wait_ms = wait, "coordinator unreachable, retrying");
                tokio::time::sleep(Duration::from_millis(wait)).await;
                wait = (wait * 2).min(BACKOFF_MS[1]);
            }
        }
    }
}

/// Attempts at reporting one result, with backoff, while the coordinator is unreachable or
/// cannot store it (a full disk); after the last the worker registers again, and sends the
/// report from its outbox ([`crate::outbox`]) before leasing anything. A restarted coordinator
/// gives live leases a fresh term, and takes the result of an expired lease whose match is not
/// leased again yet.
pub const REPORT_ATTEMPTS_MAX: u32 = 6;

/// Errors a worker waits out (retrying with backoff) rather than giving up on: the transient
/// ones (the coordinator away, a call cut or timed out), a full disk or quota at the
/// coordinator (RESOURCE_EXHAUSTED), and a failure inside it (INTERNAL, ABORTED): one bad
/// moment of the coordinator's store must not stop the fleet.
fn waits_out(s: &Status) -> bool {
    matches!(
        s.code(),
        tonic::Code::Unavailable
            | tonic::Code::Unknown
            | tonic::Code::Cancelled
            | tonic::Code::DeadlineExceeded
            | tonic::Code::ResourceExhausted
            | tonic::Code::Internal
            | tonic::Code::Aborted
    )
}

/// Errors no retry can mend, after which the worker stops: a refused token or role, a request
/// the coordinator rejects as malformed, a coordinator that does not fit this worker (another
/// arena version: FAILED_PRECONDITION at registration) or does not know the call. Everything
/// else (a coordinator away, restarted on a new database, out of space, failing inside) is
/// retried with backoff, registering again.
fn fatal(s: &Status) -> bool {
    matches!(
        s.code(),
        tonic::Code::Unauthenticated
            | tonic::Code::PermissionDenied
            | tonic::Code::InvalidArgument
            | tonic::Code::FailedPrecondition
            | tonic::Code::Unimplemented
    )
}

/// Runs until `stop` turns true (then finishes the matches in hand) or `max_matches` are done,
/// reconnecting and registering again with backoff whenever the coordinator goes away. Returns
/// the matches reported.
pub async fn run(
    cfg: WorkerConfig,
    stop: tokio::sync::watch::Receiver<bool>,
) -> Result<u64, Status> {
    let outbox = crate::outbox::Outbox::open(&cfg.outbox_dir).map_err(|e| {
        Status::failed_precondition(format!("the outbox {}: {e}", cfg.outbox_dir.display()))
    })?;
    let waiting = outbox.pending().len();
    if waiting > 0 {
        tracing::info!(reports = waiting, dir = %outbox.dir().display(), "finished reports in the outbox; sending them first");
    }
    let mut done = 0u64;
    let mut wait = BACKOFF_MS[0];
    loop {
        let Some(channel) = connect(&cfg, &stop).await else {
            break;
        };
        let before = done;
        let client = WorkerServiceClient::new(channel);
        match session(&cfg, &stop, &outbox, client, &mut done).await {
            Ok(()) => break,
            Err(e) if fatal(&e) => return Err(e),
            Err(e) => {
                if done > before {
                    wait = BACKOFF_MS[0];
                }
                tracing::warn!(error = %e, wait_ms = wait, "lost the coordinator; registering again");
                tokio::time::sleep(Duration::from_millis(wait)).await;
                wait = (wait * 2).min(BACKOFF_MS[1]);
            }
        }
    }
    tracing::info!(matches = done, "worker stopping");
    Ok(done)
}

/// One registration's lifetime: send the outbox, then lease, play, heartbeat, upload, report.
async fn session(
    cfg: &WorkerConfig,
    stop: &tokio::sync::watch::Receiver<bool>,
    outbox: &crate::outbox::Outbox,
    mut client: WorkerServiceClient<Channel>,
    done: &mut u64,
) -> Result<(), Status> {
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
    tracing::info!(worker_id = %reg.worker_id, slots = cfg.slots, "registered");
    drain(&mut client, cfg, outbox, &reg.worker_id, done).await?;
    while !*stop.borrow() && (cfg.max_matches == 0 || *done < cfg.max_matches) {
        let want = if cfg.max_matches == 0 {
            cfg.slots
        } else {
            cfg.slots.min((cfg.max_matches - *done) as u32)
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
        let cache = fetch_checkpoints(&mut client, cfg, &lease.matches).await;
        // One batched server per policy for this round's arenas, when asked for.
        let nets = if cfg.batched_inference {
            crate::policy_nets(&lease.matches, &cache)
        } else {
            crate::PolicyNets::new()
        };
        let tasks: Vec<_> = lease
            .matches
            .into_iter()
            .map(|spec| {
                let (cache, nets) = (cache.clone(), nets.clone());
                let ids = (spec.match_id.clone(), spec.lease_id.clone());
                (
                    ids,
                    tokio::task::spawn_blocking(move || (play(&spec, &cache, &nets), spec)),
                )
            })
            .collect();
        drop(nets);
        // Heartbeat while the matches run.
        let (hb_stop_tx, hb) = heartbeat(client.clone(), cfg, &reg, lease_ids);
        let mut lost: Option<Status> = None;
        for ((match_id, lease_id), t) in tasks {
            let ids = (match_id.as_str(), lease_id.as_str());
            let joined = t.await;
            if let Some(e) =
                settle(&mut client, cfg, outbox, &reg.worker_id, ids, joined, done).await
            {
                lost = Some(e);
            }
        }
        let _ = hb_stop_tx.send(());
        let _ = hb.await;
        if let Some(e) = lost {
            return Err(e);
        }
    }
    Ok(())
}

/// Reports what became of one leased match: its result, or its failure when it panicked or
/// cannot be played on any worker (a match that failed here only, such as one whose checkpoint
/// could not be fetched, is left for its lease to expire). Counts a stored result in `done`;
/// returns an error the next registration waits out, if one came.
async fn settle(
    client: &mut WorkerServiceClient<Channel>,
    cfg: &WorkerConfig,
    outbox: &crate::outbox::Outbox,
    worker_id: &str,
    (match_id, lease_id): (&str, &str),
    joined: Result<(Result<Played, crate::PlayError>, v1::MatchSpec), tokio::task::JoinError>,
    done: &mut u64,
) -> Option<Status> {
    // One match's panic is that match's failure, not the round's: the others still report,
    // and the league is told, so it marks the match failed rather than replaying a
    // deterministic panic on every worker.
    let (outcome, spec) = match joined {
        Ok(done) => done,
        Err(e) => {
            let why = match e.try_into_panic() {
                Ok(p) => format!("the match panicked: {}", panic_text(p.as_ref())),
                Err(e) => format!("the match task ended: {e}"),
            };
            tracing::error!(%match_id, reason = %why, "match failed");
            crate::metrics::METRICS.matches_failed.inc();
            let r = fail_report(worker_id, match_id, lease_id, &why);
            return report_failure(client, &cfg.token, r).await;
        }
    };
    match outcome {
        Ok(played) => match report_played(client, cfg, outbox, worker_id, &spec, played).await {
            Ok(true) => {
                *done += 1;
                None
            }
            Ok(false) => None,
            Err(e) => Some(e),
        },
        // Deterministic: the league marks it failed. A checkpoint that could not be
        // fetched: the lease expires and the match goes back to the queue.
        Err(e) if e.is_deterministic() => {
            tracing::warn!(match_id = %spec.match_id, error = %e, "match could not be played; reported failed");
            let r = fail_report(worker_id, &spec.match_id, &spec.lease_id, &e.to_string());
            report_failure(client, &cfg.token, r).await
        }
        Err(e) => {
            tracing::warn!(match_id = %spec.match_id, error = %e, "match could not be played; its lease will expire");
            None
        }
    }
}

/// Fetches the leased matches' neural players' checkpoints, once per hash, into the cache (a
/// failed fetch is logged: that match fails to build and its lease expires).
async fn fetch_checkpoints(
    client: &mut WorkerServiceClient<Channel>,
    cfg: &WorkerConfig,
    matches: &[v1::MatchSpec],
) -> crate::checkpoints::CheckpointCache {
    let cache = crate::checkpoints::CheckpointCache::new(&cfg.cache_dir);
    for side in matches.iter().flat_map(|m| &m.sides) {
        if let Some(v1::player_kind::Kind::Policy(p)) =
            side.kind.as_ref().and_then(|k| k.kind.as_ref())
            && let Err(e) = cache.fetch(client, &cfg.token, &p.checkpoint_sha256).await
        {
            tracing::warn!(sha = %p.checkpoint_sha256, error = %e, "checkpoint fetch failed");
        }
    }
    cache
}

/// Heartbeats the leases every `reg.heartbeat_interval_ms` (at least 100 ms) until told to stop
/// through the returned sender; a failed heartbeat is logged and the next one tried.
fn heartbeat(
    mut client: WorkerServiceClient<Channel>,
    cfg: &WorkerConfig,
    reg: &v1::RegisterResponse,
    lease_ids: Vec<String>,
) -> (
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<()>,
) {
    let (stop_tx, mut stop) = tokio::sync::oneshot::channel::<()>();
    let (worker_id, token) = (reg.worker_id.clone(), cfg.token.clone());
    let every = Duration::from_millis(reg.heartbeat_interval_ms.max(100) as u64);
    let task = tokio::spawn(async move {
        loop {
            tokio::select! {
                _ = &mut stop => break,
                _ = tokio::time::sleep(every) => {
                    let req = v1::HeartbeatRequest { worker_id: worker_id.clone(), lease_ids: lease_ids.clone() };
                    if let Ok(r) = authed(req, &token)
                        && let Err(e) = client.heartbeat(r).await
                    {
                        tracing::warn!(error = %e, "heartbeat failed");
                    }
                }
            }
        }
    });
    (stop_tx, task)
}

/// Sends the outbox's reports (each under this registration's worker id): an acknowledged or
/// refused one is deleted; a failure to wait out ends the session with the rest kept.
async fn drain(
    client: &mut WorkerServiceClient<Channel>,
    cfg: &WorkerConfig,
    outbox: &crate::outbox::Outbox,
    worker_id: &str,
    done: &mut u64,
) -> Result<(), Status> {
    for entry in outbox.pending() {
        let mut req = entry.report;
        req.worker_id = worker_id.to_string();
        let match_id = req.match_id.clone();
        match report(client, &cfg.token, req).await {
            Ok(()) => {
                outbox.remove(&entry.path);
                *done += 1;
                tracing::info!(%match_id, "reported from the outbox");
            }
            Err(e) if waits_out(&e) || fatal_for_reports(&e) => return Err(e),
            Err(e) => {
                outbox.remove(&entry.path);
                tracing::warn!(%match_id, error = %e, "the coordinator no longer takes this report (its match was leased again); deleted");
            }
        }
    }
    Ok(())
}

/// Refusals that say nothing about the report itself (a wrong token or role): it is kept.
fn fatal_for_reports(s: &Status) -> bool {
    matches!(
        s.code(),
        tonic::Code::Unauthenticated | tonic::Code::PermissionDenied
    )
}

/// Uploads a played match's trajectory chunks and reports its result (or an evaluation job's
/// counts), through the outbox: true when it was stored, false when the league refused it
/// (logged); `Err` only for a failure the next registration waits out (the session ends, and
/// the report stays in the outbox for the next registration to send).
async fn report_played(
    client: &mut WorkerServiceClient<Channel>,
    cfg: &WorkerConfig,
    outbox: &crate::outbox::Outbox,
    worker_id: &str,
    spec: &v1::MatchSpec,
    played: Played,
) -> Result<bool, Status> {
    let mut req = v1::ReportResultRequest {
        worker_id: worker_id.to_string(),
        match_id: spec.match_id.clone(),
        lease_id: spec.lease_id.clone(),
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: spec.config_hash.clone(),
        ..Default::default()
    };
    let what = match played {
        Played::Match(o, chunks) => {
            if !chunks.is_empty() {
                upload(client, &cfg.token, &spec.match_id, &spec.lease_id, chunks).await;
            }
            let what = format!("score {:?}", o.score);
            req.score = o.score.to_vec();
            req.winner = o.winner;
            req.events = Some(o.events);
            req.sim_duration_s = o.sim_duration_s;
            req.config_hash = o.config_hash;
            what
        }
        Played::Eval(c) => {
            req.eval_counts = Some(c.to_proto());
            format!("evaluation job: {} valid of {} serves", c.valid, c.serves)
        }
    };
    let stored = match outbox.put(&req) {
        Ok(p) => {
            tracing::info!(match_id = %spec.match_id, "played; the report is in the outbox");
            Some(p)
        }
        Err(e) => {
            tracing::error!(match_id = %spec.match_id, error = %e, dir = %outbox.dir().display(), "could not write the report to the outbox; sending it anyway");
            None
        }
    };
    let forget = |p: &Option<std::path::PathBuf>| {
        if let Some(p) = p {
            outbox.remove(p);
        }
    };
    match report(client, &cfg.token, req).await {
        Ok(()) => {
            forget(&stored);
            tracing::info!(match_id = %spec.match_id, result = %what, "reported");
            Ok(true)
        }
        Err(e) if waits_out(&e) || fatal_for_reports(&e) => {
            tracing::warn!(match_id = %spec.match_id, error = %e, "report kept in the outbox for the next registration");
            Err(e)
        }
        Err(e) => {
            forget(&stored);
            tracing::warn!(match_id = %spec.match_id, error = %e, "report refused");
            Ok(false)
        }
    }
}

/// A report that a match could not be played, with its reason cut to
/// [`proto::FAILURE_BYTES_MAX`].
fn fail_report(
    worker_id: &str,
    match_id: &str,
    lease_id: &str,
    why: &str,
) -> v1::ReportResultRequest {
    let mut end = why.len().min(proto::FAILURE_BYTES_MAX);
    while !why.is_char_boundary(end) {
        end -= 1;
    }
    v1::ReportResultRequest {
        worker_id: worker_id.into(),
        match_id: match_id.into(),
        lease_id: lease_id.into(),
        arena_version: arena::ARENA_VERSION.into(),
        failure: why[..end].to_string(),
        ..Default::default()
    }
}

/// Reports a match as failed; returns the error if the coordinator was unreachable (the round's
/// caller reconnects), logs a refusal.
async fn report_failure(
    client: &mut WorkerServiceClient<Channel>,
    token: &str,
    req: v1::ReportResultRequest,
) -> Option<Status> {
    let match_id = req.match_id.clone();
    match report(client, token, req).await {
        Ok(()) => None,
        Err(e) if waits_out(&e) => Some(e),
        Err(e) => {
            tracing::warn!(%match_id, error = %e, "failure report refused");
            None
        }
    }
}

/// A panic's message, where it is text.
fn panic_text(p: &(dyn std::any::Any + Send)) -> &str {
    p.downcast_ref::<&str>()
        .copied()
        .or_else(|| p.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)")
}

/// What a leased spec turned into.
enum Played {
    /// A match, with the trajectories it recorded.
    Match(crate::MatchOutcome, Vec<v1::TrajectoryChunk>),
    /// An evaluation job's counts.
    Eval(crate::eval::Counts),
}

fn play(
    spec: &v1::MatchSpec,
    cache: &crate::checkpoints::CheckpointCache,
    nets: &crate::PolicyNets,
) -> Result<Played, crate::PlayError> {
    let m = &*crate::metrics::METRICS;
    // Counted down on every way out, a panic included.
    struct InPlay;
    impl Drop for InPlay {
        fn drop(&mut self) {
            crate::metrics::METRICS.in_play.dec();
        }
    }
    m.in_play.inc();
    let _in_play = InPlay;
    let started = std::time::Instant::now();
    let played = if spec.eval.is_some() {
        crate::eval::play_job(spec, cache).map(Played::Eval)
    } else {
        crate::play_match_served(spec, cache, nets).map(|(o, chunks)| Played::Match(o, chunks))
    };
    m.match_wall_seconds
        .observe(started.elapsed().as_secs_f64());
    match &played {
        Ok(Played::Match(o, _)) => {
            m.matches_played.inc();
            m.sim_seconds.inc_by(o.sim_duration_s);
        }
        Ok(Played::Eval(_)) => {
            m.eval_jobs.inc();
        }
        Err(_) => {
            m.matches_failed.inc();
        }
    }
    played
}

/// Reports a result, retrying with backoff while the coordinator is unreachable or cannot store
/// it ([`waits_out`]).
async fn report(
    client: &mut WorkerServiceClient<Channel>,
    token: &str,
    req: v1::ReportResultRequest,
) -> Result<(), Status> {
    let mut wait = BACKOFF_MS[0];
    let mut attempt = 1;
    loop {
        match client.report_result(authed(req.clone(), token)?).await {
            Ok(_) => return Ok(()),
            Err(e) if waits_out(&e) && attempt < REPORT_ATTEMPTS_MAX => {
                tracing::warn!(match_id = %req.match_id, error = %e, wait_ms = wait, "report failed; retrying");
                tokio::time::sleep(Duration::from_millis(wait)).await;
                wait = (wait * 2).min(BACKOFF_MS[1]);
                attempt += 1;
            }
            Err(e) => return Err(e),
        }
    }
}

/// Streams a match's trajectory chunks under the lease it was played on; a refusal (no learner, or one that is behind) drops
/// them: the match's result is reported either way.
async fn upload(
    client: &mut WorkerServiceClient<Channel>,
    token: &str,
    match_id: &str,
    lease_id: &str,
    mut chunks: Vec<v1::TrajectoryChunk>,
) {
    for c in &mut chunks {
        c.lease_id = lease_id.to_string();
    }
    let n = chunks.len();
    let req = match authed(tokio_stream::iter(chunks), token) {
        Ok(r) => r,
        Err(e) => {
            tracing::warn!(error = %e, "trajectory upload not sent");
            return;
        }
    };
    match client.upload_trajectories(req).await {
        Ok(r) => {
            tracing::debug!(%match_id, chunks = n, steps = r.into_inner().steps_accepted, "trajectories uploaded")
        }
        Err(e) => tracing::warn!(%match_id, error = %e, "trajectories dropped"),
    }
}

#[cfg(test)]
mod tests {
    use clap::{Args, Command};

    #[test]
    fn help_never_shows_the_token_from_the_environment() {
        let cmd = super::WorkerArgs::augment_args(Command::new("worker"));
        let token = cmd
            .get_arguments()
            .find(|a| a.get_id() == "token")
            .expect("a --token argument");
        assert!(token.is_hide_env_values_set());
    }
}
