//! The server's connection limits under load: one connection holding its most streams makes
//! its next call wait (HTTP/2's SETTINGS_MAX_CONCURRENT_STREAMS, `connection_streams_max`)
//! while other connections are served; hundreds of connections that never speak, and hundreds
//! of calls at once, leave a normal client served.

use std::time::Duration;

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use proto::v1;
use proto::v1::league_service_client::LeagueServiceClient;
use tonic::transport::{Channel, Endpoint};

const STREAMS: u32 = 4;

async fn serve() -> (String, tokio::sync::oneshot::Sender<()>, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(
        db,
        "worker-token-0123456789",
        "learner-token-0123456789",
        "admin-token-0123456789",
    );
    cfg.scheduler.enabled = false;
    cfg.limits.connection_streams_max = STREAMS;
    let arena = ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store, cfg, arena);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(league::server::run(listener, league, async {
        let _ = stopped.await;
    }));
    (url, stop, dir)
}

async fn channel(url: &str) -> Channel {
    Endpoint::from_shared(url.to_string())
        .unwrap()
        .connect()
        .await
        .unwrap()
}

const WAIT: Duration = Duration::from_secs(10);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_connection_at_its_stream_limit_waits_while_others_are_served() {
    let (url, stop, _dir) = serve().await;
    let busy = channel(&url).await;
    let mut held = Vec::new();
    for _ in 0..STREAMS {
        let mut c = LeagueServiceClient::new(busy.clone());
        held.push(c.watch_events(v1::WatchEventsRequest {}).await.unwrap());
    }
    // The busy connection's next call waits for a free stream ...
    let mut c = LeagueServiceClient::new(busy.clone());
    let next = tokio::spawn(async move { c.get_status(v1::GetStatusRequest {}).await });
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(
        !next.is_finished(),
        "a call past the stream limit was served at once"
    );
    // ... while another connection is served.
    let mut other = LeagueServiceClient::new(channel(&url).await);
    tokio::time::timeout(WAIT, other.get_status(v1::GetStatusRequest {}))
        .await
        .expect("another connection is served")
        .unwrap();
    // A stream ends: the waiting call goes through.
    drop(held.pop());
    tokio::time::timeout(WAIT, next)
        .await
        .expect("the waiting call is served once a stream ends")
        .unwrap()
        .unwrap();
    let _ = stop.send(());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn silent_connections_and_a_flood_of_calls_leave_a_client_served() {
    let (url, stop, _dir) = serve().await;
    let addr = url.trim_start_matches("http://").to_string();
    // 300 connections that open and never send a byte.
    let mut silent = Vec::new();
    for _ in 0..300 {
        silent.push(tokio::net::TcpStream::connect(&addr).await.unwrap());
    }
    // 500 calls at once over 10 connections (50 each, past their stream limit).
    let mut flood = Vec::new();
    for k in 0..10 {
        let ch = channel(&url).await;
        let warm = k % 2 == 1;
        if warm {
            // Half the connections make one call first, so the server's SETTINGS (its stream
            // limit) have arrived before the flood.
            let mut c = LeagueServiceClient::new(ch.clone());
            c.get_status(v1::GetStatusRequest {}).await.unwrap();
        }
        for _ in 0..50 {
            let mut c = LeagueServiceClient::new(ch.clone());
            let call =
                tokio::spawn(async move { c.get_ratings(v1::GetRatingsRequest::default()).await });
            flood.push((warm, call));
        }
    }
    let mut me = LeagueServiceClient::new(channel(&url).await);
    tokio::time::timeout(WAIT, me.get_status(v1::GetStatusRequest {}))
        .await
        .expect("a client is served beside the flood and the silent connections")
        .unwrap();
    // Every flooded call is answered: served, or (a call a client opened past the limit
    // before the server's SETTINGS reached it) refused with REFUSED_STREAM, which HTTP/2
    // guarantees was not processed and gRPC reports as UNAVAILABLE, safe to retry.
    let (mut served, mut refused, mut refused_warm) = (0, 0, 0);
    for (warm, f) in flood {
        match tokio::time::timeout(WAIT * 3, f)
            .await
            .expect("every flooded call is answered")
            .unwrap()
        {
            Ok(_) => served += 1,
            Err(s)
                if s.code() == tonic::Code::Unavailable
                    && format!("{s:?}").contains("REFUSED_STREAM") =>
            {
                refused += 1;
                refused_warm += usize::from(warm);
            }
            Err(s) => panic!("a flooded call failed otherwise: {s:?}"),
        }
    }
    eprintln!(
        "flood: {served} of 500 calls served, {refused} refused ({refused_warm} of them on \
         connections that had made a call first)"
    );
    assert!(served >= 10 * STREAMS as usize, "{served} served");
    assert_eq!(refused_warm, 0, "a client that knows the limit keeps to it");
    drop(silent);
    let _ = stop.send(());
}
