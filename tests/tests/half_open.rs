//! Half-open connections (no FIN, no RST, no bytes, as when a NAT or firewall forgets the flow),
//! made by a proxy in the middle that forwards every connection until it is told to freeze;
//! from then on the connections it holds stay open and silent, and connections made after
//! that are forwarded again (the path has healed for new flows).
//!
//! - A worker whose connection to the coordinator goes silent mid-match finds it dead by its
//!   HTTP/2 keepalive, dials again, and carries on: the match is stored once and the worker
//!   plays on. Without keepalive its calls would hang until their 60 s timeout
//!   (`proto::CALL_TIMEOUT_MS`).
//! - A learner whose network goes silent is found dead by the coordinator's keepalive, its
//!   subscription ends, and a new learner can attach to its player (without keepalive the
//!   player stayed taken forever).

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use common::*;
use league::config::LeagueConfig;
use proto::v1::league_service_client::LeagueServiceClient;
use proto::v1::learner_service_client::LearnerServiceClient;
use proto::v1::{self, player_kind::Kind};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tonic::transport::{Channel, Endpoint};

/// Relays one direction until its connection is frozen, then keeps both halves open, silent.
async fn relay(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    frozen: Arc<AtomicBool>,
) {
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        let n = tokio::select! {
            r = from.read(&mut buf) => match r { Ok(0) | Err(_) => return, Ok(n) => n },
            () = tokio::time::sleep(Duration::from_millis(20)) => 0,
        };
        if frozen.load(Ordering::SeqCst) {
            let _keep = (from, to);
            std::future::pending::<()>().await;
            return;
        }
        if n > 0 && to.write_all(&buf[..n]).await.is_err() {
            return;
        }
    }
}

/// A TCP proxy to `server`. `freeze()` silences every connection open at that moment;
/// `accepted()` counts connections made through it.
struct Proxy {
    url: String,
    live: Arc<std::sync::Mutex<Vec<Arc<AtomicBool>>>>,
    accepted: Arc<AtomicUsize>,
}

impl Proxy {
    async fn start(server: &str) -> Self {
        let server = server.trim_start_matches("http://").to_string();
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        let live = Arc::new(std::sync::Mutex::new(Vec::<Arc<AtomicBool>>::new()));
        let accepted = Arc::new(AtomicUsize::new(0));
        let (l, a) = (Arc::clone(&live), Arc::clone(&accepted));
        tokio::spawn(async move {
            while let Ok((client, _)) = listener.accept().await {
                let Ok(upstream) = TcpStream::connect(&server).await else {
                    continue;
                };
                a.fetch_add(1, Ordering::SeqCst);
                let frozen = Arc::new(AtomicBool::new(false));
                l.lock().unwrap().push(Arc::clone(&frozen));
                let (cr, cw) = client.into_split();
                let (ur, uw) = upstream.into_split();
                tokio::spawn(relay(cr, uw, Arc::clone(&frozen)));
                tokio::spawn(relay(ur, cw, frozen));
            }
        });
        Self {
            url,
            live,
            accepted,
        }
    }

    fn freeze(&self) {
        for f in self.live.lock().unwrap().iter() {
            f.store(true, Ordering::SeqCst);
        }
    }

    fn accepted(&self) -> usize {
        self.accepted.load(Ordering::SeqCst)
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_behind_a_silent_connection_dials_again_and_its_match_is_counted_once() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let arena = arena_config(5);
    let leases = "[leases]\nlease_duration_ms = 2000\nheartbeat_interval_ms = 500\n\
                  worker_silent_ms = 2000\n[scheduler]\nenabled = false\n";
    let coord = Coordinator::start(dir.path(), &db, &arena, leases);
    let mut c = client(&coord.url).await;
    let a = add(&mut c, "planner-a", "main", planner(0.0)).await;
    let b = add(&mut c, "planner-b", "main", planner(0.5)).await;
    let store = storage::Store::open(&db).await.unwrap();
    for (i, id) in ["m1", "m2"].into_iter().enumerate() {
        store
            .insert_match(
                &queued(id, &a.player_id, &b.player_id, 11 + i as u64, &arena),
                1,
            )
            .await
            .unwrap();
    }
    let proxy = Proxy::start(&coord.url).await;
    let log = dir.path().join("worker.log");
    let mut worker = Worker::start(
        &proxy.url,
        "behind-nat",
        1,
        &[
            "--keepalive-interval-ms",
            "300",
            "--keepalive-timeout-ms",
            "300",
        ],
        &log,
    );
    // Mid-match, every connection the worker has goes silent.
    match_when(&c, "m1", "leased", MINUTES).await;
    let before = proxy.accepted();
    proxy.freeze();
    let frozen_at = Instant::now();
    let redialled = wait_for(MINUTES, "the worker to dial again", || {
        let n = proxy.accepted();
        async move { (n > before).then(|| frozen_at.elapsed()) }
    })
    .await;
    assert!(
        redialled < Duration::from_secs(30),
        "the worker dialled again only after {redialled:?}: its keepalive (300 ms pings, 300 ms \
         timeout) did not find the silent connection"
    );
    // Both matches are played through the new connection and stored once; the worker lives.
    match_when(&c, "m1", "done", MINUTES).await;
    match_when(&c, "m2", "done", MINUTES).await;
    assert!(
        worker.child.try_wait().unwrap().is_none(),
        "the worker exited; see {}",
        log.display()
    );
    played_exactly(&store, &[&a, &b], 2).await;
    println!(
        "silent connection found and dialled again after {:.2} s",
        redialled.as_secs_f64()
    );
    assert!(worker.stop().success());
}

#[tokio::test(flavor = "multi_thread")]
async fn a_silent_learner_is_dropped_by_keepalive_and_its_player_freed() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(db, "w", "l", "a");
    cfg.scheduler.enabled = false;
    cfg.limits.keepalive_interval_ms = 200;
    cfg.limits.keepalive_timeout_ms = 200;
    let served = InProcess::start(store, cfg, no_arena()).await;
    let addr = served.addr;
    let direct: Channel = Endpoint::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    let p = LeagueServiceClient::new(direct.clone())
        .add_player(authed(
            v1::AddPlayerRequest {
                name: "student".into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind {
                    kind: Some(Kind::Planner(v1::PlannerParams::default())),
                }),
                checkpoint: vec![],
            },
            "a",
        ))
        .await
        .unwrap()
        .into_inner();
    let attach = || {
        authed(
            v1::AttachRequest {
                player_id: p.player_id.clone(),
            },
            "l",
        )
    };
    // The first learner attaches and subscribes through the proxy (no keepalive of its own).
    let proxy = Proxy::start(&format!("http://{addr}")).await;
    let via = Endpoint::from_shared(proxy.url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut first = LearnerServiceClient::new(via);
    let id = first
        .attach(attach())
        .await
        .unwrap()
        .into_inner()
        .learner_id;
    let _stream = first
        .subscribe_trajectories(authed(v1::SubscribeRequest { learner_id: id }, "l"))
        .await
        .unwrap()
        .into_inner();
    let mut second = LearnerServiceClient::new(direct);
    let busy = second.attach(attach()).await.unwrap_err();
    assert_eq!(busy.code(), tonic::Code::FailedPrecondition, "{busy:?}");
    // Its network goes silent: within a few keepalive rounds the player is free again.
    proxy.freeze();
    let t = Instant::now();
    loop {
        match second.attach(attach()).await {
            Ok(_) => break,
            Err(e) => assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{e:?}"),
        }
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "the silent learner still holds its player"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    served.stop().await;
}
