//! The worker's checkpoint cache against a real coordinator on 127.0.0.1:0.

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use proto::v1::worker_service_client::WorkerServiceClient;
use storage::Store;
use worker::checkpoints::CheckpointCache;

#[tokio::test(flavor = "multi_thread")]
async fn checkpoints_are_fetched_once_verified_and_refetched_when_corrupt() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = Store::open(&db).await.unwrap();
    let bytes: Vec<u8> = (0..3_000_000u32).map(|i| (i % 251) as u8).collect();
    let sha = store.put_checkpoint(&bytes, 1).await.unwrap().into_string();
    let mut cfg = LeagueConfig::with_tokens(db, "w", "l", "a");
    cfg.scheduler.enabled = false;
    let spec = ArenaSpec {
        version: arena::ARENA_VERSION.into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store.clone(), cfg, spec);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(league::server::run(listener, league, async {
        let _ = rx.await;
    }));
    let mut client = WorkerServiceClient::connect(url).await.unwrap();
    let cache = CheckpointCache::new(dir.path().join("cache"));
    // Several 1 MiB chunks, reassembled and verified.
    assert_eq!(cache.fetch(&mut client, "w", &sha).await.unwrap(), bytes);
    assert_eq!(cache.local(&sha).unwrap(), bytes);
    // Served from the folder: a wrong token would fail if it went to the coordinator.
    assert_eq!(cache.fetch(&mut client, "bad", &sha).await.unwrap(), bytes);
    // A corrupt cached file is dropped and fetched again.
    std::fs::write(dir.path().join("cache").join(&sha), b"garbage").unwrap();
    assert!(cache.local(&sha).is_none());
    assert_eq!(cache.fetch(&mut client, "w", &sha).await.unwrap(), bytes);
    // Bad requests.
    let e = cache
        .fetch(&mut client, "w", "not-a-hash")
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    let e = cache
        .fetch(&mut client, "w", &"0".repeat(64))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let other = storage::Sha256::of(b"other").into_string();
    let e = cache.fetch(&mut client, "a", &other).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::PermissionDenied);
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}
