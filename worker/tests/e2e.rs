//! A coordinator on 127.0.0.1:0 with a real SQLite file, and a worker as an OS process.

use std::time::Duration;

use arena::ArenaConfig;
use arena::config::MatchFormat;
use common::{Coordinator, queued};
use storage::{NewPlayer, Store};

mod common;

/// Stores main players by id (also their name) and kind JSON.
async fn add_players(store: &Store, players: &[(&str, &str)]) {
    for (id, kind) in players {
        let p = NewPlayer {
            player_id: (*id).into(),
            name: (*id).into(),
            role: storage::PlayerRole::Main,
            kind_json: (*kind).into(),
            checkpoint_sha256: None,
        };
        store.add_player(&p, 1).await.unwrap();
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_worker_process_plays_and_reports_queued_matches() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = Store::open(&db).await.unwrap();
    add_players(
        &store,
        &[
            ("planner", r#"{"kind":"planner","skill_noise":0.0}"#),
            ("idle", r#"{"kind":"idle"}"#),
        ],
    )
    .await;
    let mut cfg = ArenaConfig::default();
    cfg.rules.format = MatchFormat::FirstTo { points: 3 };
    for (i, (a, b)) in [("planner", "idle"), ("idle", "planner")]
        .into_iter()
        .enumerate()
    {
        let m = queued(&format!("m{i}"), a, b, 100 + i as u64, &cfg);
        store.insert_match(&m, 2 + i as i64).await.unwrap();
    }
    // The test queues its own two matches (the scheduler is off).
    let coord = Coordinator::start(&store, &db, &cfg).await;
    let url = coord.url.clone();

    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_worker"))
        .args([
            "--coordinator",
            &url,
            "--token",
            "w",
            "--slots",
            "2",
            "--max-matches",
            "2",
        ])
        .env("LEAGUE_WORKER_OUTBOX", db.with_extension("outbox"))
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let status = tokio::time::timeout(Duration::from_secs(240), child.wait())
        .await
        .expect("worker finished")
        .unwrap();
    assert!(status.success());
    for (id, planner_side) in [("m0", 0), ("m1", 1)] {
        let (status, score) = store.match_status(&(*id).into()).await.unwrap();
        assert_eq!(status, storage::MatchStatus::Done, "{id}");
        let score = score.unwrap();
        assert_eq!(
            score[planner_side], 3,
            "the planner beats idle in {id}: {score:?}"
        );
    }
    // Elo moved once per match: the planner won both.
    let (elo, record) = store.rating(&"planner".into(), 1).await.unwrap().unwrap();
    assert_eq!(record, [2, 2, 0]);
    assert!(elo > 1000.0, "planner Elo {elo}");
    assert_eq!(
        store.rating_history(&"idle".into(), 1).await.unwrap().len(),
        2
    );
    // GetRatings ranks the planner above idle, by Elo and by Bradley-Terry.
    let mut client = proto::v1::league_service_client::LeagueServiceClient::connect(url.clone())
        .await
        .unwrap();
    // The Bradley-Terry fit runs in the background: wait until it covers both matches.
    let mut ratings = vec![];
    for _ in 0..100 {
        let r = client
            .get_ratings(proto::v1::GetRatingsRequest::default())
            .await
            .unwrap()
            .into_inner();
        ratings = r.ratings;
        if r.bt_matches == 2 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(ratings.len(), 2);
    assert_eq!(ratings[0].player_id, "planner");
    assert!(ratings[0].bt > ratings[1].bt, "{ratings:?}");
    // Two games, both the planner's: nothing bounds how much better it is (and how much worse
    // idle is), so its interval is open above and idle's below.
    assert!(ratings.iter().all(|r| r.bt_fitted), "{ratings:?}");
    assert_eq!(ratings[0].bt_hi95, None, "the planner never lost");
    assert_eq!(ratings[1].bt_lo95, None, "idle never won");
    coord.stop().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_match_the_worker_cannot_build_is_reported_failed_at_once_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = Store::open(&db).await.unwrap();
    // A stored kind no worker can build (negative skill noise: written past the league's
    // validation, as a damaged or foreign row would be). The league's decoding refuses it (and
    // logs it), so the side reaches the worker without a kind.
    add_players(
        &store,
        &[
            ("broken", r#"{"kind":"planner","skill_noise":-1.0}"#),
            ("idle", r#"{"kind":"idle"}"#),
        ],
    )
    .await;
    let cfg = ArenaConfig::default();
    store
        .insert_match(&queued("bad", "broken", "idle", 7, &cfg), 2)
        .await
        .unwrap();
    let coord = Coordinator::start(&store, &db, &cfg).await;
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_worker"))
        .args(["--coordinator", &coord.url, "--token", "w", "--slots", "1"])
        .env("LEAGUE_WORKER_OUTBOX", db.with_extension("outbox"))
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    // Failed on its first lease (attempts 1), not after its lease expired attempts_max times.
    let mut m = store.get_match(&"bad".into()).await.unwrap();
    for _ in 0..300 {
        if m.status == storage::MatchStatus::Failed {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
        m = store.get_match(&"bad".into()).await.unwrap();
    }
    let _ = child.kill().await;
    assert_eq!(m.status, storage::MatchStatus::Failed);
    assert_eq!(m.attempts, 1);
    let why = m.failure.unwrap_or_default();
    assert!(
        why.starts_with("worker: invalid match spec") && why.contains("no player kind"),
        "{why}"
    );
    coord.stop().await;
}
