//! `league bench --simulated-workers N`: a real `league serve` process (this binary, on a fresh
//! league file, its scheduler on) driven over real gRPC by N simulated one-core workers,
//! multiplexed over `--connections` HTTP/2 connections, while event watchers and dashboard
//! readers run beside them.
//!
//! Each simulated worker does what a real one does, at a real one's rates: it registers, leases
//! one match, "plays" it for `--match-s` seconds (the one-core wall time of a planner match,
//! measured by `league bench`: 5.7 s) with ±20 % jitter, heartbeating its lease every
//! heartbeat interval meanwhile, reports a result, and leases again (polling every 200 ms while
//! the queue is empty). Its starts are spread over the first match time.
//!
//! Reported: each RPC's count, p50 and p99 latency over the measured window (after a warm-up of
//! one match time), results per second, the leases that expired (all wrongly: every simulated
//! worker heartbeats in time), reports refused, and the coordinator process's CPU and peak
//! resident memory (from /proc).

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use proto::v1::{
    self, league_service_client::LeagueServiceClient, worker_service_client::WorkerServiceClient,
};
use rand::{Rng, SeedableRng};
use serde_json::json;
use tokio::io::AsyncBufReadExt;

use crate::bench::quantile;
use crate::query::admin;

/// One simulated worker's poll interval while the queue is empty (ms), as a real worker's.
pub const POLL_MS: u64 = 200;

/// Scale-test settings (from `league bench`'s arguments).
#[derive(Debug, Clone)]
pub struct ScaleArgs {
    /// Simulated workers.
    pub workers: usize,
    /// HTTP/2 connections they share.
    pub connections: usize,
    /// Wall time of one match on one core (s).
    pub match_s: f64,
    /// Measured window after the warm-up (s).
    pub duration_s: f64,
    /// WatchEvents streams open meanwhile.
    pub watchers: usize,
    /// Dashboard readers, each reading `/api/status` and `/api/ratings` once a second.
    pub dashboard_readers: usize,
    /// Print one JSON object as the last line.
    pub json: bool,
}

/// Latencies (ms) per RPC, and counts of refusals.
#[derive(Debug, Default)]
struct Tally {
    ms: BTreeMap<&'static str, Vec<f64>>,
    errors: BTreeMap<String, u64>,
}

impl Tally {
    fn add(&mut self, rpc: &'static str, since: Instant, measuring: bool) {
        if measuring {
            self.ms
                .entry(rpc)
                .or_default()
                .push(since.elapsed().as_secs_f64() * 1e3);
        }
    }

    fn error(&mut self, rpc: &str, s: &tonic::Status) {
        *self
            .errors
            .entry(format!("{rpc} {:?}", s.code()))
            .or_default() += 1;
    }

    fn merge(&mut self, other: Tally) {
        for (k, mut v) in other.ms {
            self.ms.entry(k).or_default().append(&mut v);
        }
        for (k, n) in other.errors {
            *self.errors.entry(k).or_default() += n;
        }
    }
}

/// CPU seconds (user + system) and resident kB of process `pid`, from /proc.
fn proc_usage(pid: u32) -> (f64, u64) {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // Linux's USER_HZ is 100 on every architecture it runs on.
    let cpu = (ticks(11) + ticks(12)) / 100.0;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0);
    (cpu, rss)
}

struct Shared {
    token: String,
    match_s: f64,
    measure_from: Instant,
    end: Instant,
    stop: AtomicBool,
}

impl Shared {
    fn measuring(&self) -> bool {
        let now = Instant::now();
        now >= self.measure_from && now < self.end
    }
}

/// `m` with the bearer token (a random hex token: always a valid header).
fn tok<T>(token: &str, m: T) -> tonic::Request<T> {
    admin(m, token).expect("a hex token is a valid header value")
}

/// One simulated worker until the end; returns its tally.
async fn simulated(ch: tonic::transport::Channel, n: usize, sh: Arc<Shared>) -> Tally {
    let mut t = Tally::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(n as u64);
    let mut c = WorkerServiceClient::new(ch);
    // Starts spread over the first match time.
    tokio::time::sleep(Duration::from_secs_f64(rng.random::<f64>() * sh.match_s)).await;
    let t0 = Instant::now();
    let reg = match c
        .register(tok(
            &sh.token,
            v1::RegisterRequest {
                hostname: format!("sim-{n}"),
                cores: 1,
                arena_version: arena::ARENA_VERSION.into(),
            },
        ))
        .await
    {
        Ok(r) => r.into_inner(),
        Err(e) => {
            t.error("Register", &e);
            return t;
        }
    };
    t.add("Register", t0, sh.measuring());
    let every = Duration::from_millis(reg.heartbeat_interval_ms.max(100) as u64);
    while !sh.stop.load(Ordering::Relaxed) && Instant::now() < sh.end {
        let t0 = Instant::now();
        let lease = match c
            .lease_matches(tok(
                &sh.token,
                v1::LeaseRequest {
                    worker_id: reg.worker_id.clone(),
                    max_matches: 1,
                },
            ))
            .await
        {
            Ok(l) => l.into_inner(),
            Err(e) => {
                t.error("LeaseMatches", &e);
                tokio::time::sleep(Duration::from_millis(POLL_MS)).await;
                continue;
            }
        };
        t.add("LeaseMatches", t0, sh.measuring());
        let Some(m) = lease.matches.into_iter().next() else {
            tokio::time::sleep(Duration::from_millis(POLL_MS)).await;
            continue;
        };
        // Play, heartbeating the lease every interval.
        let play = Duration::from_secs_f64(sh.match_s * rng.random_range(0.8..1.2));
        let done_at = Instant::now() + play;
        loop {
            let left = done_at.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            if left < every {
                tokio::time::sleep(left).await;
                break;
            }
            tokio::time::sleep(every).await;
            let t0 = Instant::now();
            let hb = c
                .heartbeat(tok(
                    &sh.token,
                    v1::HeartbeatRequest {
                        worker_id: reg.worker_id.clone(),
                        lease_ids: vec![m.lease_id.clone()],
                    },
                ))
                .await;
            match hb {
                Ok(_) => t.add("Heartbeat", t0, sh.measuring()),
                Err(e) => t.error("Heartbeat", &e),
            }
        }
        let a: u32 = rng.random_range(0..11);
        let winner = rng.random_range(0..2u32);
        let score = if winner == 0 {
            vec![11, a]
        } else {
            vec![a, 11]
        };
        let t0 = Instant::now();
        let r = c
            .report_result(tok(
                &sh.token,
                crate::bench::simulated_result(&reg.worker_id, m, score, winner),
            ))
            .await;
        match r {
            Ok(_) => t.add("ReportResult", t0, sh.measuring()),
            Err(e) => t.error("ReportResult", &e),
        }
    }
    t
}

/// A WatchEvents stream until the end; returns the events seen.
async fn watcher(url: String, sh: Arc<Shared>) -> u64 {
    let Ok(mut c) = LeagueServiceClient::connect(url).await else {
        return 0;
    };
    let Ok(s) = c.watch_events(v1::WatchEventsRequest {}).await else {
        return 0;
    };
    let mut s = s.into_inner();
    let mut n = 0;
    while Instant::now() < sh.end {
        match tokio::time::timeout(Duration::from_secs(1), s.message()).await {
            Ok(Ok(Some(_))) => n += 1,
            Ok(_) => break,
            Err(_) => {}
        }
    }
    n
}

/// A dashboard reader until the end: the latencies (ms) of its reads in the window.
fn dashboard_reader(addr: String, sh: Arc<Shared>) -> Vec<f64> {
    let mut ms = Vec::new();
    while Instant::now() < sh.end {
        for path in ["/api/status", "/api/ratings"] {
            let t0 = Instant::now();
            let ok = crate::bench::http_get(&addr, path, None).is_ok_and(|r| r.0 == 200);
            if ok && sh.measuring() {
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    ms
}

/// Runs the scale test.
pub async fn run(a: &ScaleArgs) -> Result<()> {
    if a.workers == 0 || a.connections == 0 {
        bail!("--simulated-workers and --connections must be > 0");
    }
    let dir = tempfile::tempdir()?;
    let (wt, lt, at) = (
        crate::random_token(),
        crate::random_token(),
        crate::random_token(),
    );
    let cfg = dir.path().join("league.toml");
    std::fs::write(
        &cfg,
        format!(
            "[tokens]\nworker = \"{wt}\"\nlearner = \"{lt}\"\nadmin = \"{at}\"\n\
             [promotion]\nenabled = false\n"
        ),
    )?;
    let exe = std::env::current_exe().context("this binary's path")?;
    let mut child = tokio::process::Command::new(&exe)
        .arg("serve")
        .arg("--config")
        .arg(&cfg)
        .arg("--db")
        .arg(dir.path().join("scale.sqlite"))
        .args(["--listen", "127.0.0.1:0", "--http", "127.0.0.1:0"])
        .env_remove("LEAGUE_WORKER_TOKEN")
        .env_remove("LEAGUE_LEARNER_TOKEN")
        .env_remove("LEAGUE_ADMIN_TOKEN")
        .env_remove("LEAGUE_DASHBOARD_TOKEN")
        .env("RUST_LOG", "warn")
        .stdout(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .context("starting league serve")?;
    let pid = child.id().context("the coordinator's pid")?;
    let mut lines = tokio::io::BufReader::new(child.stdout.take().context("stdout")?).lines();
    let (mut grpc, mut http) = (None, None);
    while grpc.is_none() || http.is_none() {
        let Some(l) = lines.next_line().await? else {
            bail!("league serve exited before it listened");
        };
        if let Some(x) = l.strip_prefix("league listening on ") {
            grpc = Some(format!("http://{}", x.trim()));
        }
        if let Some(x) = l.strip_prefix("dashboard on http://") {
            http = Some(x.trim().trim_end_matches('/').to_string());
        }
    }
    let (url, web) = (grpc.unwrap_or_default(), http.unwrap_or_default());
    let mut lc = crate::query::connect(&url).await?;
    for i in 0..16 {
        lc.add_player(admin(
            v1::AddPlayerRequest {
                name: format!("planner-{i}"),
                kind: Some(v1::PlayerKind {
                    kind: Some(v1::player_kind::Kind::Planner(v1::PlannerParams {
                        skill_noise: 0.01 * f64::from(i),
                        ..Default::default()
                    })),
                }),
                ..Default::default()
            },
            &at,
        )?)
        .await?;
    }
    let warm = Duration::from_secs_f64(a.match_s * 2.0);
    let now = Instant::now();
    let sh = Arc::new(Shared {
        token: wt,
        match_s: a.match_s,
        measure_from: now + warm,
        end: now + warm + Duration::from_secs_f64(a.duration_s),
        stop: AtomicBool::new(false),
    });
    eprintln!(
        "[bench] {} simulated workers over {} connections, {} s matches; warm-up {:.0} s, then {:.0} s measured",
        a.workers,
        a.connections,
        a.match_s,
        warm.as_secs_f64(),
        a.duration_s
    );
    let mut channels = Vec::new();
    for _ in 0..a.connections {
        channels.push(
            proto::endpoint_with_tls(&url, &proto::ClientTls::default())?
                .connect()
                .await?,
        );
    }
    let workers: Vec<_> = (0..a.workers)
        .map(|n| {
            tokio::spawn(simulated(
                channels[n % channels.len()].clone(),
                n,
                Arc::clone(&sh),
            ))
        })
        .collect();
    let watchers: Vec<_> = (0..a.watchers)
        .map(|_| tokio::spawn(watcher(url.clone(), Arc::clone(&sh))))
        .collect();
    let readers: Vec<_> = (0..a.dashboard_readers)
        .map(|_| {
            let (w, s) = (web.clone(), Arc::clone(&sh));
            std::thread::spawn(move || dashboard_reader(w, s))
        })
        .collect();
    tokio::time::sleep_until(sh.measure_from.into()).await;
    let before = lc.get_status(v1::GetStatusRequest {}).await?.into_inner();
    let (cpu0, _) = proc_usage(pid);
    let t0 = Instant::now();
    let mut peak_rss = 0;
    while Instant::now() < sh.end {
        peak_rss = peak_rss.max(proc_usage(pid).1);
        tokio::time::sleep(Duration::from_secs(1)).await;
        let left = sh.end.saturating_duration_since(Instant::now()).as_secs();
        if left.is_multiple_of(10) {
            eprintln!("[bench] {left} s left");
        }
    }
    let (cpu1, _) = proc_usage(pid);
    let window = t0.elapsed().as_secs_f64();
    let after = lc.get_status(v1::GetStatusRequest {}).await?.into_inner();
    sh.stop.store(true, Ordering::Relaxed);
    let mut tally = Tally::default();
    for w in workers {
        tally.merge(w.await?);
    }
    let mut events = 0;
    for w in watchers {
        events += w.await?;
    }
    let mut dash: Vec<f64> = readers
        .into_iter()
        .flat_map(|r| r.join().unwrap_or_default())
        .collect();
    dash.sort_by(f64::total_cmp);
    let _ = child.kill().await;
    let results = after.matches_done.saturating_sub(before.matches_done);
    let expired = after.leases_expired.saturating_sub(before.leases_expired);
    let cpu = (cpu1 - cpu0) / window;
    let mut rows = Vec::new();
    println!(
        "{} simulated workers over {} connections ({} s matches), {:.0} s measured:",
        a.workers, a.connections, a.match_s, window
    );
    println!("| RPC | calls | p50 ms | p99 ms |\n|---|---|---|---|");
    for (rpc, ms) in tally.ms.iter_mut() {
        ms.sort_by(f64::total_cmp);
        let (p50, p99) = (quantile(ms, 0.5), quantile(ms, 0.99));
        println!("| {rpc} | {} | {p50:.1} | {p99:.1} |", ms.len());
        rows.push(json!({"rpc": rpc, "calls": ms.len(), "p50_ms": p50, "p99_ms": p99}));
    }
    let (d50, d99) = (quantile(&dash, 0.5), quantile(&dash, 0.99));
    println!("| dashboard reads | {} | {d50:.1} | {d99:.1} |", dash.len());
    println!(
        "results {:.0}/s; leases expired {expired} (each one wrongly); refusals {:?}; \
         {events} events watched; coordinator CPU {:.0} % of a core, peak resident {} MB",
        results as f64 / window,
        tally.errors,
        cpu * 100.0,
        peak_rss / 1024
    );
    if a.json {
        println!(
            "{}",
            json!({
                "simulated_workers": a.workers,
                "connections": a.connections,
                "match_s": a.match_s,
                "window_s": window,
                "rpcs": rows,
                "dashboard_reads": {"calls": dash.len(), "p50_ms": d50, "p99_ms": d99},
                "results_per_s": results as f64 / window,
                "leases_expired": expired,
                "errors": tally.errors,
                "events_watched": events,
                "coordinator_cpu_cores": cpu,
                "coordinator_peak_rss_mb": peak_rss / 1024,
            })
        );
    }
    Ok(())
}
