//! Strangers on the network against the real `league serve`, with workers playing: thousands of
//! idle sockets on either port under a 1,024 open-file limit, slow unauthenticated bodies, and
//! abandoned dashboard replays. Each asserts what the coordinator's users see (status answers,
//! leases are kept, memory and CPU stay bounded), not how the limits are built.

mod common;

use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use common::*;
use proto::v1;

/// Short leases, so an outage of a few seconds would expire them.
const LEASES: &str = "[leases]\nlease_duration_ms = 6000\nheartbeat_interval_ms = 2000\n\
                      worker_silent_ms = 6000\n";

/// Raises this process's open-file limit to at least `want` where it may (root may raise the
/// hard limit too), else its soft limit to its hard one (the test opens thousands of sockets).
#[allow(unsafe_code)]
fn raise_own_file_limit(want: u64) {
    // SAFETY: getrlimit/setrlimit read and write the one struct passed.
    unsafe {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim);
        let want = want as libc::rlim_t;
        let raised = libc::rlimit {
            rlim_cur: want.max(lim.rlim_cur),
            rlim_max: want.max(lim.rlim_max),
        };
        if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) != 0 {
            lim.rlim_cur = lim.rlim_max;
            libc::setrlimit(libc::RLIMIT_NOFILE, &lim);
        }
    }
}

/// This process's soft open-file limit.
#[allow(unsafe_code)]
fn own_file_limit() -> u64 {
    // SAFETY: getrlimit writes the one struct passed.
    unsafe {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim);
        #[allow(clippy::unnecessary_cast)]
        let n = lim.rlim_cur as u64;
        n
    }
}

fn grpc_addr(coord: &Coordinator) -> SocketAddr {
    coord
        .url
        .trim_start_matches("http://")
        .parse()
        .expect("the coordinator's address")
}

/// `league status` as a user runs it: whether it answered, and how long it took (killed after
/// 10 s).
fn league_status(url: &str) -> (bool, Duration) {
    let t0 = Instant::now();
    let mut child = std::process::Command::new(league_bin())
        .args(["status", "--coordinator", url, "--json"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return (s.success(), t0.elapsed());
        }
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            let _ = child.wait();
            return (false, t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

async fn league_state(url: &str) -> v1::LeagueStatus {
    client(url)
        .await
        .get_status(v1::GetStatusRequest::default())
        .await
        .unwrap()
        .into_inner()
}

/// Two planners and two one-slot workers playing first-to-3 matches.
async fn playing(dir: &std::path::Path, coord: &Coordinator) -> (Worker, Worker) {
    let mut c = client(&coord.url).await;
    add(&mut c, "p1", "main", planner(0.0)).await;
    add(&mut c, "p2", "main", planner(0.02)).await;
    let w1 = Worker::start(&coord.url, "w1", 1, &[], &dir.join("w1.log"));
    let w2 = Worker::start(&coord.url, "w2", 1, &[], &dir.join("w2.log"));
    wait_for(Duration::from_secs(120), "a finished match", || async {
        (league_state(&coord.url).await.matches_done >= 2).then_some(())
    })
    .await;
    (w1, w2)
}

/// Opens up to `n` sockets to `addr` that never send a byte.
fn idle_sockets(addr: SocketAddr, n: usize) -> Vec<TcpStream> {
    (0..n)
        .filter_map(|_| TcpStream::connect_timeout(&addr, Duration::from_millis(200)).ok())
        .collect()
}

/// `HOSTILE_SOCKETS` idle sockets (1,500) against a coordinator under an open-file limit of
/// `HOSTILE_NOFILE` (1,024); `HOSTILE_SOCKETS=20000 HOSTILE_NOFILE=65536` is the large run
/// (as root, which may raise hard limits).
#[tokio::test(flavor = "multi_thread")]
async fn idle_sockets_on_either_port_leave_status_answering_and_workers_their_leases() {
    let env = |k: &str, d: u64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let (sockets, nofile) = (env("HOSTILE_SOCKETS", 1_500), env("HOSTILE_NOFILE", 1_024));
    raise_own_file_limit(sockets + 1_000);
    assert!(
        own_file_limit() >= sockets + 500,
        "this test opens {sockets} sockets"
    );
    let dir = tempfile::tempdir().unwrap();
    let coord = Coordinator::start_with_file_limit(
        dir.path(),
        &dir.path().join("l.sqlite"),
        &arena_config(3),
        LEASES,
        nofile,
    );
    let (_w1, _w2) = playing(dir.path(), &coord).await;
    let before = league_state(&coord.url).await;
    let pid = coord.child.id();
    let http: SocketAddr = coord.http.clone().unwrap().parse().unwrap();
    for (port, addr) in [("gRPC", grpc_addr(&coord)), ("HTTP", http)] {
        let t0 = Instant::now();
        let socks = idle_sockets(addr, sockets as usize);
        let (_, _, cpu0) = proc_usage(pid);
        let c0 = Instant::now();
        let mut slowest = Duration::ZERO;
        // Held longer than a lease lives without a heartbeat.
        while c0.elapsed() < Duration::from_secs(9) {
            let (ok, took) = league_status(&coord.url);
            assert!(ok, "{port}: league status did not answer within 10 s");
            slowest = slowest.max(took);
            let (code, _) = http_get(&coord.http.clone().unwrap(), "/healthz", None);
            assert_eq!(code, 200, "{port}: the dashboard's /healthz");
            std::thread::sleep(Duration::from_millis(1_500));
        }
        let (rss_kb, threads, cpu1) = proc_usage(pid);
        let cpu = (cpu1 - cpu0) / c0.elapsed().as_secs_f64();
        eprintln!(
            "{port}: {} idle sockets opened in {:.1} s; league status slowest {} ms; \
             coordinator CPU {:.0} % of a core, {} MB resident, {threads} threads",
            socks.len(),
            (c0 - t0).as_secs_f64(),
            slowest.as_millis(),
            cpu * 100.0,
            rss_kb / 1_024
        );
        // A spinning accept loop takes a whole core.
        assert!(
            cpu < 0.9,
            "{port}: the coordinator spun at {:.0} %",
            cpu * 100.0
        );
        drop(socks);
    }
    let after = league_state(&coord.url).await;
    assert_eq!(
        after.leases_expired, before.leases_expired,
        "leases expired under the flood"
    );
    assert_eq!(after.workers_gone, 0, "workers were marked gone");
    assert!(after.matches_done > before.matches_done, "play went on");
}

/// One GetRatings call without a token whose body announces a 4 MB message and sends it at
/// 100 kB/s until `until`; returns the call's gRPC status code, if it got one.
async fn slow_body_call(url: String, until: Instant) -> Option<i32> {
    use bytes::Bytes;
    use http_body::Frame;
    use http_body_util::BodyExt;
    use tonic::client::GrpcService;
    let mut ch = tonic::transport::Endpoint::from_shared(url.clone())
        .ok()?
        .connect()
        .await
        .ok()?;
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<Frame<Bytes>, tonic::Status>>(1);
    tokio::spawn(async move {
        let mut prefix = vec![0u8];
        prefix.extend((4_000_000u32).to_be_bytes());
        if tx.send(Ok(Frame::data(Bytes::from(prefix)))).await.is_err() {
            return;
        }
        while Instant::now() < until {
            tokio::time::sleep(Duration::from_millis(100)).await;
            let chunk = Bytes::from(vec![0u8; 10_000]);
            if tx.send(Ok(Frame::data(chunk))).await.is_err() {
                return;
            }
        }
    });
    let body = tonic::body::Body::new(http_body_util::StreamBody::new(
        tokio_stream::wrappers::ReceiverStream::new(rx),
    ));
    let req = http::Request::builder()
        .method("POST")
        .uri(format!("{url}/tt.league.v1.LeagueService/GetRatings"))
        .header("content-type", "application/grpc")
        .header("te", "trailers")
        .body(body)
        .ok()?;
    std::future::poll_fn(|cx| ch.poll_ready(cx)).await.ok()?;
    let resp = ch.call(req).await.ok()?;
    let code = |h: &http::HeaderMap| {
        h.get("grpc-status")
            .and_then(|v| v.to_str().ok()?.parse::<i32>().ok())
    };
    if let Some(c) = code(resp.headers()) {
        return Some(c);
    }
    let collected = resp.into_body().collect().await.ok()?;
    collected.trailers().and_then(code)
}

#[tokio::test(flavor = "multi_thread")]
async fn slow_unauthenticated_bodies_hold_no_memory_and_play_goes_on() {
    raise_own_file_limit(4_000);
    let dir = tempfile::tempdir().unwrap();
    let coord = Coordinator::start(
        dir.path(),
        &dir.path().join("l.sqlite"),
        &arena_config(3),
        LEASES,
    );
    let (_w1, _w2) = playing(dir.path(), &coord).await;
    let before = league_state(&coord.url).await;
    let pid = coord.child.id();
    let until = Instant::now() + Duration::from_secs(20);
    let calls: Vec<_> = (0..250)
        .map(|_| tokio::spawn(slow_body_call(coord.url.clone(), until)))
        .collect();
    let mut peak_kb = 0;
    while Instant::now() < until {
        peak_kb = peak_kb.max(proc_usage(pid).0);
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    let mut codes = std::collections::BTreeMap::new();
    for c in calls {
        *codes.entry(c.await.unwrap()).or_insert(0) += 1;
    }
    let after = league_state(&coord.url).await;
    eprintln!(
        "250 slow 4 MB bodies: peak resident {} MB; calls ended {codes:?}; matches {} -> {}",
        peak_kb / 1_024,
        before.matches_done,
        after.matches_done
    );
    assert!(
        peak_kb < 300 * 1_024,
        "peak resident {} MB",
        peak_kb / 1_024
    );
    // RESOURCE_EXHAUSTED (8): refused past the limit for calls without a token.
    assert!(codes.get(&Some(8)).copied().unwrap_or(0) > 0, "{codes:?}");
    assert!(after.matches_done > before.matches_done, "play went on");
    assert_eq!(after.leases_expired, before.leases_expired);
}

#[tokio::test(flavor = "multi_thread")]
async fn abandoned_replays_run_one_simulation_and_leave_the_coordinator_idle() {
    let dir = tempfile::tempdir().unwrap();
    let coord = Coordinator::start_with_dashboard(
        dir.path(),
        &dir.path().join("l.sqlite"),
        &arena_config(11),
        "",
    );
    let web = coord.http.clone().unwrap();
    let mut c = client(&coord.url).await;
    add(&mut c, "p1", "main", planner(0.0)).await;
    add(&mut c, "p2", "main", planner(0.02)).await;
    let mut w = Worker::start(&coord.url, "w1", 1, &[], &dir.path().join("w1.log"));
    let done = wait_for(Duration::from_secs(300), "a finished match", || async {
        let (_, body) = http_get(&web, "/api/matches?page_size=10", None);
        let v: serde_json::Value = serde_json::from_str(&body).ok()?;
        v["matches"]
            .as_array()?
            .iter()
            .find(|m| m["status"] == "done")
            .and_then(|m| m["match_id"].as_str().map(str::to_string))
    })
    .await;
    w.stop();
    let pid = coord.child.id();
    let path = format!("/api/matches/{done}/replay");
    // 200 requests, 8 at a time, each client hanging up after 0.3 s.
    let t0 = Instant::now();
    let mut peak_threads = 0;
    let mut statuses = std::collections::BTreeMap::new();
    for _ in 0..25 {
        let batch: Vec<_> = (0..8)
            .map(|_| {
                let (web, path) = (web.clone(), path.clone());
                std::thread::spawn(move || {
                    use std::io::{Read, Write};
                    let mut s = TcpStream::connect(&web).unwrap();
                    s.set_read_timeout(Some(Duration::from_millis(300)))
                        .unwrap();
                    let _ = write!(s, "GET {path} HTTP/1.1\r\nHost: {web}\r\n\r\n");
                    let mut head = [0u8; 12];
                    match s.read_exact(&mut head) {
                        Ok(()) => String::from_utf8_lossy(&head[9..12]).to_string(),
                        Err(_) => "hung up".to_string(),
                    }
                })
            })
            .collect();
        for b in batch {
            *statuses.entry(b.join().unwrap()).or_insert(0) += 1;
        }
        peak_threads = peak_threads.max(proc_usage(pid).1);
    }
    // The one simulation finishes and is cached.
    wait_for(Duration::from_secs(120), "the cached replay", || async {
        (http_get(&web, &path, None).0 == 200).then_some(())
    })
    .await;
    let settled = Instant::now();
    let (_, _, cpu0) = proc_usage(pid);
    std::thread::sleep(Duration::from_secs(3));
    let (rss_kb, threads, cpu1) = proc_usage(pid);
    let cpu = (cpu1 - cpu0) / settled.elapsed().as_secs_f64();
    eprintln!(
        "200 abandoned replays in {:.1} s: {statuses:?}; peak {peak_threads} threads; \
         afterwards CPU {:.0} % of a core, {threads} threads, {} MB resident",
        (settled - t0).as_secs_f64(),
        cpu * 100.0,
        rss_kb / 1_024
    );
    assert!(
        cpu < 0.25,
        "still busy after the replay was cached: {:.0} %",
        cpu * 100.0
    );
    assert!(
        statuses.get("429").copied().unwrap_or(0) > 0,
        "a second replay while one simulates is refused: {statuses:?}"
    );
}
