//! A learner whose network goes silent (a half-open connection: no FIN, no RST, nothing) is
//! found dead by the coordinator's HTTP/2 keepalive, its subscription ends, and a new learner
//! can attach to its player. Without keepalive the player stayed taken forever.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use proto::v1::league_service_client::LeagueServiceClient;
use proto::v1::learner_service_client::LearnerServiceClient;
use proto::v1::{self, player_kind::Kind};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tonic::Request;
use tonic::transport::{Channel, Endpoint};

fn authed<T>(msg: T, token: &str) -> Request<T> {
    let mut r = Request::new(msg);
    r.metadata_mut()
        .insert("authorization", format!("Bearer {token}").parse().unwrap());
    r
}

/// Relays bytes one way until `frozen`, then holds both sockets open and silent.
async fn relay(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    frozen: Arc<AtomicBool>,
) {
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        let n = tokio::select! {
            r = from.read(&mut buf) => match r { Ok(0) | Err(_) => break, Ok(n) => n },
            () = tokio::time::sleep(Duration::from_millis(20)) => 0,
        };
        if frozen.load(Ordering::SeqCst) {
            // Silent: keep the halves alive, read and write nothing.
            let _keep = (from, to);
            std::future::pending::<()>().await;
            return;
        }
        if n > 0 && to.write_all(&buf[..n]).await.is_err() {
            break;
        }
    }
}

/// A TCP proxy to `server` for one connection, which goes silent when `frozen` is set.
async fn proxy(server: std::net::SocketAddr, frozen: Arc<AtomicBool>) -> String {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    tokio::spawn(async move {
        let (client, _) = listener.accept().await.unwrap();
        let upstream = TcpStream::connect(server).await.unwrap();
        let (cr, cw) = client.into_split();
        let (ur, uw) = upstream.into_split();
        tokio::spawn(relay(cr, uw, Arc::clone(&frozen)));
        tokio::spawn(relay(ur, cw, frozen));
    });
    url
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
    let arena = ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store, cfg, arena);
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(league::server::run(listener, league, async {
        let _ = rx.await;
    }));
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
    let frozen = Arc::new(AtomicBool::new(false));
    let via = Endpoint::from_shared(proxy(addr, Arc::clone(&frozen)).await)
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
    frozen.store(true, Ordering::SeqCst);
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
    let _ = stop.send(());
    let _ = server.await;
}
