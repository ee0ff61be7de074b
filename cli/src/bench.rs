//! `league bench`: the coordinator's throughput and latency, and the workers' match rate.
//!
//! 1. Seeds a league file with `--players` players and `--matches-stored` finished matches.
//! 2. Starts a coordinator on it with `league serve`'s storage settings (the scheduler off, so
//!    only the benchmark's matches are queued), queues matches, and has `--reporters`
//!    concurrent simulated workers lease them and report results over loopback: real
//!    ReportResult calls on real leases, each acknowledged after its transaction commits.
//! 3. Times GetRatings (first page of 100) with everything stored; with `--dashboard`, the
//!    dashboard serves during steps 2-3 and each of its JSON reads and pages is timed after.
//! 4. Restarts a coordinator on that file with its scheduler on and times a new worker's first
//!    lease.
//! 5. Starts a fresh league of two default-strength planners and measures the matches per hour
//!    of one worker process using every core, then of two worker processes sharing the cores.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use league::config::LeagueConfig;
use proto::v1::{self, worker_service_client::WorkerServiceClient};
use rand::{Rng, SeedableRng};
use serde_json::json;
use storage::{MatchResult, NewMatch, NewPlayer, Sha256, Store};

use crate::query::{admin, connect};

/// `league bench` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Shorter run (same league sizes), within 60 s.
    #[arg(long)]
    pub quick: bool,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
    /// Players stored.
    #[arg(long, default_value_t = 1_000)]
    pub players: usize,
    /// Finished matches stored.
    #[arg(long, default_value_t = 100_000)]
    pub matches_stored: usize,
    /// Concurrent simulated workers reporting results.
    #[arg(long, default_value_t = 32)]
    pub reporters: usize,
    /// Also serve the web dashboard while results arrive, then time each of its reads
    /// (server time and payload per page, median and p99 of `--page-calls` each).
    #[arg(long)]
    pub dashboard: bool,
    /// Calls per dashboard read timed.
    #[arg(long, default_value_t = 50)]
    pub page_calls: usize,
    /// Serve the results and GetRatings phases over TLS (a certificate for localhost from a CA
    /// the benchmark makes), the clients trusting that CA.
    #[arg(long)]
    pub tls: bool,
    /// Instead of the steps above, the scale test: a `league serve` process driven by this many
    /// simulated one-core workers at real workers' rates (register, lease, heartbeat, report),
    /// with event watchers and dashboard readers beside them; prints each RPC's p50/p99, the
    /// leases wrongly expired, and the coordinator's CPU and memory.
    #[arg(long)]
    pub simulated_workers: Option<usize>,
    /// Scale test: HTTP/2 connections the simulated workers share.
    #[arg(long, default_value_t = 16)]
    pub connections: usize,
    /// Scale test: one match's wall time on one core (s): 5.7, a planner match to 11 as this
    /// command's matches-per-hour step measures it (docs/league.md).
    #[arg(long, default_value_t = 5.7)]
    pub match_s: f64,
    /// Scale test: the measured window after a warm-up of two match times (s).
    #[arg(long, default_value_t = 60.0)]
    pub duration_s: f64,
    /// Scale test: WatchEvents streams open meanwhile.
    #[arg(long, default_value_t = 4)]
    pub watchers: usize,
    /// Scale test: dashboard readers (each reads /api/status and /api/ratings once a second).
    #[arg(long, default_value_t = 2)]
    pub dashboard_readers: usize,
}

struct Durations {
    results: usize,
    ratings_calls: usize,
    worker_window: Duration,
}

impl Durations {
    fn of(quick: bool) -> Self {
        if quick {
            Self {
                results: 3_000,
                ratings_calls: 200,
                worker_window: Duration::from_secs(15),
            }
        } else {
            Self {
                results: 20_000,
                ratings_calls: 1_000,
                worker_window: Duration::from_secs(120),
            }
        }
    }
}

fn progress(msg: &str) {
    eprintln!("[bench] {msg}");
}

fn bench_config(db: &Path, scheduler: bool) -> LeagueConfig {
    let mut cfg = LeagueConfig::with_tokens(
        db.to_path_buf(),
        "bench-worker",
        "bench-learner",
        "bench-admin",
    );
    cfg.scheduler.enabled = scheduler;
    cfg
}

fn new_match(id: String, a: &str, b: &str, seed: u64, spec: &league::core::ArenaSpec) -> NewMatch {
    NewMatch {
        match_id: id.into(),
        a: storage::PlayerVersion::new(a, 1),
        b: storage::PlayerVersion::new(b, 1),
        seed,
        arena_version: spec.version.clone(),
        config_hash: spec.config_hash.clone(),
        config_toml: String::new(),
        code_revision: "bench".into(),
        trajectories: vec![],
        ..Default::default()
    }
}

async fn seed(db: &Path, a: &BenchArgs, spec: &league::core::ArenaSpec) -> Result<Vec<String>> {
    let store = Store::open(db).await?;
    let ids: Vec<String> = (0..a.players).map(|i| format!("p-{i:05}")).collect();
    for (i, id) in ids.iter().enumerate() {
        let p = NewPlayer {
            player_id: id.into(),
            name: format!("bench-{i:05}"),
            role: if i == 0 {
                storage::PlayerRole::Anchor
            } else {
                storage::PlayerRole::Main
            },
            kind_json: r#"{"kind":"planner","skill_noise":0.0}"#.into(),
            checkpoint_sha256: None,
        };
        store.add_player(&p, i as i64).await?;
    }
    // Results follow hidden strengths 0-600 Elo apart, so the fits have something to find.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let strength: Vec<f64> = (0..a.players)
        .map(|_| rng.random_range(0.0..600.0))
        .collect();
    let mut batch = Vec::with_capacity(10_000);
    for k in 0..a.matches_stored {
        let i = rng.random_range(0..a.players);
        let j = (i + rng.random_range(1..a.players)) % a.players;
        let a_wins = rng.random::<f64>() < league::ratings::p_win(strength[i], strength[j]);
        let result = MatchResult {
            score: if a_wins { [11, 7] } else { [7, 11] },
            winner: u8::from(!a_wins),
            events: Default::default(),
            events_sha256: Some(Sha256::of(&k.to_le_bytes())),
            sim_duration_s: 60.0,
            eval_counts_json: None,
        };
        batch.push((
            new_match(format!("s-{k:07}"), &ids[i], &ids[j], k as u64, spec),
            result,
        ));
        if batch.len() == 10_000 || k + 1 == a.matches_stored {
            let elo_initial = LeagueConfig::default().ratings.elo_initial;
            store.import_results(&batch, elo_initial, k as i64).await?;
            batch.clear();
        }
    }
    store.close().await;
    Ok(ids)
}

fn authed<T>(msg: T) -> Result<tonic::Request<T>> {
    admin(msg, "bench-worker")
}

/// One simulated worker: register, lease, report until the queue is empty; returns reports.
async fn reporter(channel: tonic::transport::Channel, n: usize) -> Result<usize> {
    let mut c = WorkerServiceClient::new(channel);
    let reg = c
        .register(authed(v1::RegisterRequest {
            hostname: format!("bench-{n}"),
            cores: 1,
            arena_version: arena::ARENA_VERSION.into(),
        })?)
        .await?
        .into_inner();
    let mut done = 0;
    loop {
        let lease = c
            .lease_matches(authed(v1::LeaseRequest {
                worker_id: reg.worker_id.clone(),
                max_matches: 16,
            })?)
            .await?
            .into_inner();
        if lease.matches.is_empty() {
            return Ok(done);
        }
        for m in lease.matches {
            c.report_result(authed(simulated_result(&reg.worker_id, m, vec![11, 5], 0))?)
                .await?;
            done += 1;
        }
    }
}

/// The `q` quantile of sorted values (NaN for none).
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// The result a simulated worker reports for leased match `m`: `score` (winner first to 11),
/// a stand-in events summary and 50 simulated seconds.
pub(crate) fn simulated_result(
    worker_id: &str,
    m: v1::MatchSpec,
    score: Vec<u32>,
    winner: u32,
) -> v1::ReportResultRequest {
    v1::ReportResultRequest {
        worker_id: worker_id.to_string(),
        match_id: m.match_id,
        lease_id: m.lease_id,
        score,
        winner,
        events: Some(v1::EventsSummary {
            rallies: 16,
            events_sha256: "0".repeat(64),
            ..Default::default()
        }),
        sim_duration_s: 50.0,
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: m.config_hash,
        ..Default::default()
    }
}

/// A plain HTTP/1.1 GET of `path` from `addr` (host:port): the status code, the body
/// (chunked bodies decoded) and the bytes read off the socket in all.
pub fn http_get(
    addr: &str,
    path: &str,
    token: Option<&str>,
) -> std::io::Result<(u16, String, usize)> {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(60)))?;
    let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\n{auth}Connection: close\r\n\r\n"
    )?;
    let mut raw = Vec::new();
    s.read_to_end(&mut raw)?;
    let text = String::from_utf8_lossy(&raw).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let code = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    if !head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        return Ok((code, body.to_string(), raw.len()));
    }
    let (mut rest, mut out) = (body, String::new());
    while let Some((size, tail)) = rest.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || tail.len() < n {
            break;
        }
        out.push_str(&tail[..n]);
        rest = tail[n..].trim_start_matches("\r\n");
    }
    Ok((code, out, raw.len()))
}

/// One dashboard read's timing: median and p99 (ms) over the calls, and its payload.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PageTiming {
    /// The path read.
    pub path: String,
    /// Median time to the whole response (ms).
    pub ms_p50: f64,
    /// 99th percentile (ms).
    pub ms_p99: f64,
    /// Response bytes (headers and body).
    pub bytes: usize,
}

/// Times `calls` GETs of each path in `paths` from the dashboard at `addr`.
fn time_pages(addr: &str, paths: &[String], calls: usize) -> Result<Vec<PageTiming>> {
    let mut out = Vec::new();
    for path in paths {
        let mut lat = Vec::with_capacity(calls);
        let mut bytes = 0;
        for _ in 0..calls.max(1) {
            let t = Instant::now();
            let (code, _, n) = http_get(addr, path, None)?;
            lat.push(t.elapsed().as_secs_f64() * 1e3);
            anyhow::ensure!(code == 200, "GET {path}: HTTP {code}");
            bytes = n;
        }
        lat.sort_by(|x, y| x.total_cmp(y));
        out.push(PageTiming {
            path: path.clone(),
            ms_p50: quantile(&lat, 0.5),
            ms_p99: quantile(&lat, 0.99),
            bytes,
        });
    }
    Ok(out)
}

/// A channel to the coordinator at `url`, trusting `ca_pem` for `https://` (the benchmark's
/// own CA).
async fn bench_channel(url: &str, ca_pem: Option<&str>) -> Result<tonic::transport::Channel> {
    Ok(proto::endpoint_with_ca(url, ca_pem.map(str::as_bytes))?
        .connect()
        .await?)
}

/// A CA and a certificate for `localhost` it signed, written as `cert.pem` and `key.pem` into
/// `dir`: the CA's PEM and the two paths.
fn bench_certificates(dir: &Path) -> Result<(String, std::path::PathBuf, std::path::PathBuf)> {
    let (ca, cert, key) = ca_and_leaf("localhost")?;
    let (c, k) = (dir.join("cert.pem"), dir.join("key.pem"));
    std::fs::write(&c, cert)?;
    std::fs::write(&k, key)?;
    Ok((ca, c, k))
}

/// A new CA and a certificate for `name` it signed: (CA PEM, certificate PEM, key PEM). For
/// benchmarks and tests; a league's real certificates come from its own CA.
pub fn ca_and_leaf(name: &str) -> Result<(String, String, String)> {
    let ca_key = rcgen::KeyPair::generate()?;
    let mut ca_params = rcgen::CertificateParams::new(Vec::<String>::new())?;
    ca_params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
    let ca = ca_params.self_signed(&ca_key)?;
    let issuer = rcgen::Issuer::new(ca_params, ca_key);
    let key = rcgen::KeyPair::generate()?;
    let cert = rcgen::CertificateParams::new(vec![name.to_string()])?.signed_by(&key, &issuer)?;
    Ok((ca.pem(), cert.pem(), key.serialize_pem()))
}

/// A coordinator on `cfg` (and its dashboard, when `dashboard`): its gRPC URL (`https://` when
/// `cfg` has TLS, its clients trusting `ca_pem`), the dashboard's address, the stop switch and
/// the server task.
async fn start(
    cfg: LeagueConfig,
    spec: league::core::ArenaSpec,
    dashboard: bool,
    ca_pem: Option<&str>,
) -> Result<(
    String,
    Option<String>,
    tokio::sync::oneshot::Sender<()>,
    tokio::task::JoinHandle<Result<()>>,
)> {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
    let url = if cfg.tls.enabled() {
        format!("https://localhost:{}", listener.local_addr()?.port())
    } else {
        format!("http://{}", listener.local_addr()?)
    };
    let http = if dashboard {
        Some(tokio::net::TcpListener::bind("127.0.0.1:0").await?)
    } else {
        None
    };
    let http_addr = http
        .as_ref()
        .map(|l| l.local_addr().map(|a| a.to_string()))
        .transpose()?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let h = tokio::spawn(crate::serve::serve_on(
        listener,
        http,
        cfg,
        spec,
        Default::default(),
        async {
            let _ = rx.await;
        },
    ));
    // Ready once the league answers (the store is open and the first fit done).
    for _ in 0..1_200 {
        if let Ok(ch) = bench_channel(&url, ca_pem).await
            && v1::league_service_client::LeagueServiceClient::new(ch)
                .get_status(v1::GetStatusRequest {})
                .await
                .is_ok()
        {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    Ok((url, http_addr, tx, h))
}

/// Restarts a coordinator on `db` with its scheduler on, as after a crash: seconds until it
/// answers, and until a worker that registers then leases its first match.
async fn restart_to_first_lease(db: &Path, spec: &league::core::ArenaSpec) -> Result<(f64, f64)> {
    let t = Instant::now();
    let (url, _, stop, server) = start(bench_config(db, true), spec.clone(), false, None).await?;
    let up = t.elapsed().as_secs_f64();
    let mut c = WorkerServiceClient::new(
        tonic::transport::Endpoint::from_shared(url)?
            .connect()
            .await?,
    );
    let reg = c
        .register(authed(v1::RegisterRequest {
            hostname: "bench-restart".into(),
            cores: 1,
            arena_version: arena::ARENA_VERSION.into(),
        })?)
        .await?
        .into_inner();
    let leased = loop {
        let lease = c
            .lease_matches(authed(v1::LeaseRequest {
                worker_id: reg.worker_id.clone(),
                max_matches: 1,
            })?)
            .await?
            .into_inner();
        if !lease.matches.is_empty() {
            break t.elapsed().as_secs_f64();
        }
        anyhow::ensure!(
            t.elapsed().as_secs() < 60,
            "no match leased within 60 s of a restart"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let _ = stop.send(());
    server.await??;
    Ok((up, leased))
}

/// Matches per hour of `processes` worker processes with `slots` each over `window`.
async fn worker_rate(
    dir: &Path,
    tag: &str,
    processes: u32,
    slots: u32,
    window: Duration,
) -> Result<(f64, u64)> {
    let db = dir.join(format!("rate-{tag}.sqlite"));
    let spec = crate::arena_spec(None)?;
    let (url, _, stop, server) = start(bench_config(&db, true), spec, false, None).await?;
    let mut c = connect(&url).await?;
    for (name, role) in [("planner", "anchor"), ("planner-b", "main")] {
        c.add_player(admin(
            v1::AddPlayerRequest {
                name: name.into(),
                role: role.into(),
                kind: Some(crate::query::parse_kind("planner")?),
                checkpoint: vec![],
            },
            "bench-admin",
        )?)
        .await?;
    }
    let exe = std::env::current_exe()?;
    let started = Instant::now();
    let mut children = Vec::new();
    for i in 0..processes {
        children.push(
            tokio::process::Command::new(&exe)
                .args(["worker", "--coordinator", &url, "--token", "bench-worker"])
                .args([
                    "--slots",
                    &slots.to_string(),
                    "--name",
                    &format!("bench-{i}"),
                ])
                .arg("--outbox")
                .arg(db.with_extension(format!("outbox-{i}")))
                .env("RUST_LOG", "warn")
                .stdout(std::process::Stdio::null())
                .kill_on_drop(true)
                .spawn()
                .context("starting a worker process")?,
        );
    }
    tokio::time::sleep(window).await;
    let done = c
        .get_status(v1::GetStatusRequest {})
        .await?
        .into_inner()
        .matches_done;
    let elapsed = started.elapsed().as_secs_f64();
    for ch in &mut children {
        let _ = ch.kill().await;
    }
    let _ = stop.send(());
    server.await??;
    Ok((done as f64 / elapsed * 3600.0, done))
}

/// Runs the benchmark.
pub async fn run(a: &BenchArgs) -> Result<()> {
    if let Some(workers) = a.simulated_workers {
        return crate::scale::run(&crate::scale::ScaleArgs {
            workers,
            connections: a.connections,
            match_s: a.match_s,
            duration_s: if a.quick { 20.0 } else { a.duration_s },
            watchers: a.watchers,
            dashboard_readers: a.dashboard_readers,
            json: a.json,
        })
        .await;
    }
    let d = Durations::of(a.quick);
    let dir = tempfile::tempdir()?;
    let db = dir.path().join("bench.sqlite");
    let spec = crate::arena_spec(None)?;
    let t = Instant::now();
    progress(&format!(
        "seeding {} players and {} finished matches",
        a.players, a.matches_stored
    ));
    let ids = seed(&db, a, &spec).await?;
    let seed_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut cfg = bench_config(&db, false);
    let ca = if a.tls {
        let (ca, cert, key) = bench_certificates(dir.path())?;
        cfg.tls.cert_pem = cert;
        cfg.tls.key_pem = key;
        Some(ca)
    } else {
        None
    };
    let ca = ca.as_deref();
    let (url, web, stop, server) = start(cfg, spec.clone(), a.dashboard, ca).await?;
    let start_s = t.elapsed().as_secs_f64();
    progress(&format!(
        "coordinator up in {start_s:.2} s; reporting {} results from {} workers",
        d.results, a.reporters
    ));
    let mut c0 =
        v1::league_service_client::LeagueServiceClient::new(bench_channel(&url, ca).await?);
    let fit_wait_s = wait_for_fit(&mut c0, a.matches_stored).await?;
    queue_results(&db, &ids, &spec, d.results).await?;
    let (reported, results_s) = report_results(&url, ca, a.reporters).await?;
    let results_per_s = reported as f64 / results_s;
    progress(&format!(
        "{reported} results in {results_s:.2} s: {results_per_s:.0}/s"
    ));
    let mut c = v1::league_service_client::LeagueServiceClient::new(bench_channel(&url, ca).await?)
        .max_decoding_message_size(64 * 1024 * 1024);
    let (p50, p99) = ratings_latency(&mut c, d.ratings_calls).await?;
    progress(&format!("GetRatings median {p50:.2} ms, p99 {p99:.2} ms"));
    let pages = match &web {
        Some(addr) => time_dashboard(&mut c, addr, &ids, a.page_calls).await?,
        None => vec![],
    };
    let _ = stop.send(());
    server.await??;
    let (restart_up_s, restart_lease_s) = restart_to_first_lease(&db, &spec).await?;
    progress(&format!(
        "restarted on the stored league: answering after {restart_up_s:.2} s, first lease after {restart_lease_s:.2} s"
    ));
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get() as u32);
    progress(&format!(
        "planner vs planner: one worker process x {cores} slots for {} s",
        d.worker_window.as_secs()
    ));
    let (one, one_n) = worker_rate(dir.path(), "one", 1, cores, d.worker_window).await?;
    let half = (cores / 2).max(1);
    progress(&format!(
        "planner vs planner: two worker processes x {half} slots for {} s",
        d.worker_window.as_secs()
    ));
    let (two, two_n) = worker_rate(dir.path(), "two", 2, half, d.worker_window).await?;
    print_report(
        a,
        &d,
        &Measured {
            stored: a.matches_stored + reported,
            seed_s,
            start_s,
            fit_wait_s,
            restart_up_s,
            restart_lease_s,
            reported,
            results_per_s,
            ratings_ms: [p50, p99],
            pages,
            cores,
            half,
            one_worker: (one, one_n),
            two_workers: (two, two_n),
        },
    );
    Ok(())
}

/// Waits (at most 120 s) until the background Bradley-Terry fit over the stored log has landed,
/// as in a league that has been running (afterwards it refits at most a fifth of one core);
/// the seconds waited.
async fn wait_for_fit(c: &mut crate::query::Client, matches_stored: usize) -> Result<f64> {
    let t = Instant::now();
    loop {
        let r = c
            .get_ratings(v1::GetRatingsRequest::default())
            .await?
            .into_inner();
        if r.bt_matches as usize >= matches_stored || t.elapsed().as_secs() > 120 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let fit_wait_s = t.elapsed().as_secs_f64();
    progress(&format!(
        "Bradley-Terry fit over the stored log landed after {fit_wait_s:.1} s"
    ));
    Ok(fit_wait_s)
}

/// Queues `n` matches between random pairs of `ids` for the reporters to report.
async fn queue_results(
    db: &Path,
    ids: &[String],
    spec: &league::core::ArenaSpec,
    n: usize,
) -> Result<()> {
    let queue = Store::open(db).await?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let ms: Vec<NewMatch> = (0..n)
        .map(|k| {
            let i = rng.random_range(0..ids.len());
            let j = (i + rng.random_range(1..ids.len())) % ids.len();
            new_match(format!("q-{k:07}"), &ids[i], &ids[j], k as u64, spec)
        })
        .collect();
    queue.insert_matches(&ms, 0).await?;
    queue.close().await;
    Ok(())
}

/// Reports the queued results from `reporters` simulated workers at once, one connection each
/// (as separate worker processes would have); the results accepted and the seconds taken.
async fn report_results(url: &str, ca: Option<&str>, reporters: usize) -> Result<(usize, f64)> {
    let mut channels = Vec::with_capacity(reporters);
    for _ in 0..reporters {
        channels.push(bench_channel(url, ca).await?);
    }
    let t = Instant::now();
    let tasks: Vec<_> = channels
        .into_iter()
        .enumerate()
        .map(|(n, ch)| tokio::spawn(reporter(ch, n)))
        .collect();
    let mut reported = 0;
    for task in tasks {
        reported += task.await??;
    }
    Ok((reported, t.elapsed().as_secs_f64()))
}

/// The median and 99th percentile of `calls` GetRatings calls (ms).
async fn ratings_latency(c: &mut crate::query::Client, calls: usize) -> Result<(f64, f64)> {
    let mut lat = Vec::with_capacity(calls);
    for _ in 0..calls {
        let t = Instant::now();
        let r = c.get_ratings(v1::GetRatingsRequest::default()).await?;
        lat.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(r);
    }
    lat.sort_by(|x, y| x.total_cmp(y));
    Ok((quantile(&lat, 0.5), quantile(&lat, 0.99)))
}

/// Times every dashboard read `calls` times against the dashboard at `addr`.
async fn time_dashboard(
    c: &mut crate::query::Client,
    addr: &str,
    ids: &[String],
    calls: usize,
) -> Result<Vec<PageTiming>> {
    let m = c
        .list_matches(v1::ListMatchesRequest::default())
        .await?
        .into_inner()
        .matches;
    let match_id = m.first().map(|m| m.match_id.clone()).unwrap_or_default();
    let paths: Vec<String> = [
        "/".to_string(),
        "/app.js".into(),
        "/api/status".into(),
        "/api/ratings".into(),
        "/api/players".into(),
        format!("/api/players/{}", ids[1]),
        "/api/matches".into(),
        format!("/api/matches/{match_id}"),
        "/api/evaluations".into(),
        "/api/promotions".into(),
        "/api/workers".into(),
        "/metrics".into(),
    ]
    .into();
    progress(&format!(
        "timing {} dashboard reads x {calls} calls",
        paths.len()
    ));
    let addr = addr.to_string();
    tokio::task::spawn_blocking(move || time_pages(&addr, &paths, calls)).await?
}

/// What one benchmark run measured.
#[derive(Debug)]
struct Measured {
    stored: usize,
    seed_s: f64,
    start_s: f64,
    fit_wait_s: f64,
    restart_up_s: f64,
    restart_lease_s: f64,
    reported: usize,
    results_per_s: f64,
    ratings_ms: [f64; 2],
    pages: Vec<PageTiming>,
    cores: u32,
    half: u32,
    /// Matches per hour and matches in the window.
    one_worker: (f64, u64),
    two_workers: (f64, u64),
}

/// Prints the benchmark's report (and one JSON line with `--json`).
fn print_report(a: &BenchArgs, d: &Durations, m: &Measured) {
    let [p50, p99] = m.ratings_ms;
    let ((one, one_n), (two, two_n)) = (m.one_worker, m.two_workers);
    let (cores, half) = (m.cores, m.half);
    println!("league bench ({})", if a.quick { "quick" } else { "full" });
    println!(
        "  stored: {} players, {} matches (seeded in {:.1} s)",
        a.players, m.stored, m.seed_s
    );
    println!(
        "  coordinator start: {:.2} s; first Bradley-Terry fit over the stored log served after {:.1} s",
        m.start_s, m.fit_wait_s
    );
    println!(
        "  restart on the stored league (scheduler on): answering after {:.2} s, a new worker's first lease after {:.2} s",
        m.restart_up_s, m.restart_lease_s
    );
    println!(
        "  transport: {}",
        if a.tls {
            "TLS (rustls; a certificate from the benchmark's CA)"
        } else {
            "plaintext"
        }
    );
    println!(
        "  results accepted/s: {:.0}  ({} ReportResult calls from {} concurrent workers, each acknowledged after commit)",
        m.results_per_s, m.reported, a.reporters
    );
    println!(
        "  GetRatings latency: median {p50:.2} ms, p99 {p99:.2} ms ({} calls, page of 100)",
        d.ratings_calls
    );
    if !m.pages.is_empty() {
        println!(
            "  dashboard reads (server, loopback; {} calls each):",
            a.page_calls
        );
        for p in &m.pages {
            println!(
                "    {:32} median {:7.2} ms  p99 {:7.2} ms  {:>9} bytes",
                p.path, p.ms_p50, p.ms_p99, p.bytes
            );
        }
    }
    println!(
        "  planner vs planner, one worker process ({cores} slots): {one:.0} matches/hour ({one_n} in the window)"
    );
    println!(
        "  two worker processes sharing the cores ({half} slots each): {two:.0} matches/hour ({two_n}); ratio {:.2}",
        two / one.max(1e-9)
    );
    if a.json {
        println!(
            "{}",
            json!({
                "quick": a.quick, "players": a.players, "matches_stored": m.stored,
                "results_per_s": m.results_per_s, "results_reported": m.reported,
                "reporters": a.reporters, "ratings_ms_p50": p50, "ratings_ms_p99": p99,
                "ratings_calls": d.ratings_calls, "startup_s": m.start_s, "bt_fit_wait_s": m.fit_wait_s,
                "matches_per_hour_one_worker": one, "one_worker_slots": cores,
                "matches_per_hour_two_workers": two, "two_worker_slots_each": half,
                "scaling_two_workers": two / one.max(1e-9),
                "worker_window_s": d.worker_window.as_secs(),
                "dashboard": a.dashboard, "dashboard_reads": m.pages, "tls": a.tls,
                "restart_answering_s": m.restart_up_s, "restart_first_lease_s": m.restart_lease_s,
            })
        );
    }
}
