//! A learned player through the league: its checkpoint is stored by the coordinator, fetched
//! and cached by a worker process, loaded (hash, spec and shapes checked) and played.

use std::time::Duration;

use arena::ArenaConfig;
use arena::config::MatchFormat;
use burn::prelude::Device;
use common::{Coordinator, queued};
use player::learned::{Checkpoint, PolicySpec};
use storage::{NewPlayer, Store};

mod common;

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_fetches_a_policy_checkpoint_and_plays_it() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = Store::open(&db).await.unwrap();
    let mut cfg = ArenaConfig::default();
    cfg.rules.format = MatchFormat::FirstTo { points: 2 };
    // A fresh hierarchical policy for this robot: its residuals start near 0, so it plays
    // like the planner it sits on.
    let n = arena::Arena::new(cfg.clone(), 1)
        .unwrap()
        .robot()
        .num_joints();
    let spec = PolicySpec::hierarchical(&cfg.robot.name, n, vec![16, 16]);
    let bytes = Checkpoint::init(spec, &Device::default())
        .to_bytes()
        .unwrap();
    let sha = store.put_checkpoint(&bytes, 1).await.unwrap();
    for (id, kind, ckpt) in [
        (
            "student",
            format!(r#"{{"kind":"policy","checkpoint_sha256":"{sha}"}}"#),
            Some(sha.clone()),
        ),
        ("idle", r#"{"kind":"idle"}"#.to_string(), None),
    ] {
        let p = NewPlayer {
            player_id: id.into(),
            name: id.into(),
            role: storage::PlayerRole::Main,
            kind_json: kind,
            checkpoint_sha256: ckpt,
        };
        store.add_player(&p, 1).await.unwrap();
    }
    store
        .insert_match(&queued("m0", "student", "idle", 5, &cfg), 2)
        .await
        .unwrap();
    let coord = Coordinator::start(&store, &db, &cfg).await;
    let url = coord.url.clone();
    let cache = dir.path().join("cache");
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_worker"))
        .args(["--coordinator", &url, "--token", "w", "--slots", "1"])
        .args(["--max-matches", "1", "--cache-dir"])
        .arg(&cache)
        .env("LEAGUE_WORKER_OUTBOX", dir.path().join("outbox"))
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let status = tokio::time::timeout(Duration::from_secs(240), child.wait())
        .await
        .expect("worker finished")
        .unwrap();
    assert!(status.success());
    let (status, score) = store.match_status(&"m0".into()).await.unwrap();
    assert_eq!(status, storage::MatchStatus::Done);
    assert_eq!(score.unwrap()[0], 2, "the policy beats idle: {score:?}");
    assert_eq!(std::fs::read(cache.join(sha.as_str())).unwrap(), bytes);
    coord.stop().await;
}
