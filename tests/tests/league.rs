//! The league end to end: `league serve` and `league worker` as OS processes on 127.0.0.1 with
//! real SQLite files.

mod common;

use std::time::Duration;

use common::*;
use proto::v1;

#[tokio::test(flavor = "multi_thread")]
async fn two_workers_play_twenty_matches_and_rank_the_planner_above_idle() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let arena = arena_config(3);
    // Workers that report faster than they heartbeat must stay alive: a silent time shorter
    // than the run catches a league that forgets them.
    let leases = "[leases]\nlease_duration_ms = 8000\nheartbeat_interval_ms = 4000\n\
                  worker_silent_ms = 1500\n";
    let mut coord = Coordinator::start(dir.path(), &db, &arena, leases);
    let mut c = client(&coord.url).await;
    let planner = add(&mut c, "planner", "anchor", planner(0.0)).await;
    let idle = add(&mut c, "idle", "main", idle()).await;
    add(&mut c, "tracker", "main", tracker()).await;
    let mut workers: Vec<Worker> = (0..2)
        .map(|i| {
            let log = dir.path().join(format!("worker-{i}.log"));
            Worker::start(&coord.url, &format!("w{i}"), 1, &[], &log)
        })
        .collect();
    wait_for(MINUTES, "20 matches", || {
        let mut c = c.clone();
        async move {
            let s = c
                .get_status(v1::GetStatusRequest {})
                .await
                .ok()?
                .into_inner();
            (s.matches_done >= 20).then_some(())
        }
    })
    .await;
    let status = c
        .get_status(v1::GetStatusRequest {})
        .await
        .unwrap()
        .into_inner();
    assert_eq!(status.workers_alive + status.workers_gone, 2, "{status:?}");
    assert_eq!(status.matches_failed, 0);
    // Both workers played.
    let listed = c
        .list_matches(v1::ListMatchesRequest {
            page_size: 500,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    let done: Vec<&v1::Match> = listed
        .matches
        .iter()
        .filter(|m| m.status == "done")
        .collect();
    let by_worker: std::collections::BTreeSet<&str> =
        done.iter().map(|m| m.worker_id.as_str()).collect();
    assert_eq!(by_worker.len(), 2, "{by_worker:?}");
    // Workers stop cleanly on SIGTERM, finishing what they hold.
    for w in &mut workers {
        assert!(w.stop().success());
    }
    // The leaderboard (Bradley-Terry once the background fit covers the log).
    let ratings = wait_for(Duration::from_secs(30), "a Bradley-Terry fit", || {
        let mut c = c.clone();
        async move {
            let r = c
                .get_ratings(v1::GetRatingsRequest::default())
                .await
                .ok()?
                .into_inner();
            (r.bt_matches >= 20).then_some(r.ratings)
        }
    })
    .await;
    let pos = |id: &str| ratings.iter().position(|r| r.player_id == id).unwrap();
    assert!(
        pos(&planner.player_id) < pos(&idle.player_id),
        "{ratings:?}"
    );
    let p = &ratings[pos(&planner.player_id)];
    let i = &ratings[pos(&idle.player_id)];
    assert_eq!(p.elo, 1000.0, "the anchor's Elo is fixed");
    assert!(p.bt > i.bt && p.elo > i.elo, "{p:?} {i:?}");
    assert!(p.points_won > 0 && i.games > 0);
    // Replay a finished match: the events hash matches the stored one.
    let m = done
        .iter()
        .find(|m| m.sides.iter().any(|s| s.player_id == planner.player_id))
        .unwrap();
    coord.stop();
    let out = std::process::Command::new(league_bin())
        .args(["replay", &m.match_id, "--json", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(last["reproduced"], true, "{last}");
    assert_eq!(
        last["stored_sha256"],
        m.events.as_ref().unwrap().events_sha256.as_str()
    );
    // The same match stored by another arena version is refused with a clear message.
    let store = storage::Store::open(&db).await.unwrap();
    let mut old = store.match_spec(&m.match_id.as_str().into()).await.unwrap();
    old.match_id = "m-older-arena".into();
    old.arena_version = "arena-0.1.0+physics.1".into();
    store.insert_match(&old, 0).await.unwrap();
    store.close().await;
    let out = std::process::Command::new(league_bin())
        .args(["replay", "m-older-arena", "--db"])
        .arg(&db)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("arena-0.1.0+physics.1") && err.contains(arena::ARENA_VERSION),
        "{err}"
    );
}

/// A coordinator with 2 s leases and its scheduler off, two planners, and match `m1` between
/// them queued (first to 5).
async fn one_queued_match(
    dir: &std::path::Path,
) -> (
    Coordinator,
    proto::v1::league_service_client::LeagueServiceClient<tonic::transport::Channel>,
    storage::Store,
    [v1::Player; 2],
) {
    let db = dir.join("league.sqlite");
    let arena = arena_config(5);
    let leases = "[leases]\nlease_duration_ms = 2000\nheartbeat_interval_ms = 500\n\
                  worker_silent_ms = 2000\n[scheduler]\nenabled = false\n";
    let coord = Coordinator::start(dir, &db, &arena, leases);
    let mut c = client(&coord.url).await;
    let a = add(&mut c, "planner-a", "main", planner(0.0)).await;
    let b = add(&mut c, "planner-b", "main", planner(0.5)).await;
    let store = storage::Store::open(&db).await.unwrap();
    store
        .insert_match(&queued("m1", &a.player_id, &b.player_id, 11, &arena), 1)
        .await
        .unwrap();
    (coord, c, store, [a, b])
}

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_workers_match_is_replayed_elsewhere_and_counted_once() {
    let dir = tempfile::tempdir().unwrap();
    let (coord, mut c, store, sides) = one_queued_match(dir.path()).await;
    let mut first = Worker::start(&coord.url, "doomed", 1, &[], &dir.path().join("w1.log"));
    let doomed = match_when(&c, "m1", "leased", MINUTES).await.worker_id;
    tokio::time::sleep(Duration::from_millis(300)).await;
    first.kill();
    let mut second = Worker::start(&coord.url, "rescuer", 1, &[], &dir.path().join("w2.log"));
    let m = match_when(&c, "m1", "done", MINUTES).await;
    assert_eq!(m.attempts, 2, "leased twice: {m:?}");
    assert_ne!(m.worker_id, doomed, "finished by the other worker");
    let status = c
        .get_status(v1::GetStatusRequest {})
        .await
        .unwrap()
        .into_inner();
    assert!(
        status.leases_expired >= 1 && status.workers_gone >= 1,
        "{status:?}"
    );
    played_exactly(&store, &[&sides[0], &sides[1]], 1).await;
    assert!(second.stop().success());
}

#[tokio::test(flavor = "multi_thread")]
async fn a_frozen_workers_late_result_is_refused_and_the_match_counted_once() {
    let dir = tempfile::tempdir().unwrap();
    let (coord, c, store, sides) = one_queued_match(dir.path()).await;
    // The first worker leases the match and is frozen mid-match (SIGSTOP: alive, silent).
    let log1 = dir.path().join("w1.log");
    let first = Worker::start(&coord.url, "frozen", 1, &[], &log1);
    let frozen = match_when(&c, "m1", "leased", MINUTES).await.worker_id;
    signal(first.child.id(), libc::SIGSTOP);
    // Its lease expires; another worker plays the match.
    let mut second = Worker::start(&coord.url, "rescuer", 1, &[], &dir.path().join("w2.log"));
    let m = match_when(&c, "m1", "done", MINUTES).await;
    assert_ne!(m.worker_id, frozen, "finished by the other worker");
    assert!(second.stop().success());
    // Thawed, the first finishes its copy and reports under its dead lease: refused.
    signal(first.child.id(), libc::SIGCONT);
    wait_for(MINUTES, "the frozen worker's late report", || {
        let log1 = log1.clone();
        async move {
            std::fs::read_to_string(&log1)
                .unwrap_or_default()
                .contains("report refused")
                .then_some(())
        }
    })
    .await;
    let after = store.get_match(&"m1".into()).await.unwrap();
    assert_eq!(
        after.score.map(|s| s.to_vec()),
        Some(m.score.clone()),
        "the result stored is the rescuer's"
    );
    played_exactly(&store, &[&sides[0], &sides[1]], 1).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn an_acknowledged_result_survives_killing_the_coordinator() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let arena = arena_config(3);
    let off = "[scheduler]\nenabled = false\n";
    let mut coord = Coordinator::start(dir.path(), &db, &arena, off);
    let mut c = client(&coord.url).await;
    let a = add(&mut c, "planner", "anchor", planner(0.0)).await;
    let b = add(&mut c, "idle", "main", idle()).await;
    {
        let store = storage::Store::open(&db).await.unwrap();
        store
            .insert_match(&queued("m1", &a.player_id, &b.player_id, 5, &arena), 1)
            .await
            .unwrap();
        store.close().await;
    }
    // The worker exits once its one report is acknowledged; then the coordinator dies hard.
    let mut w = Worker::start(
        &coord.url,
        "one-shot",
        1,
        &["--max-matches", "1"],
        &dir.path().join("w.log"),
    );
    let status = tokio::task::spawn_blocking(move || w.child.wait().unwrap())
        .await
        .unwrap();
    assert!(status.success());
    coord.kill();
    let coord = Coordinator::start(dir.path(), &db, &arena, off);
    let mut c = client(&coord.url).await;
    let m = c
        .get_match(v1::GetMatchRequest {
            match_id: "m1".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(m.status, "done");
    assert_eq!(m.score[0], 3, "the planner won: {m:?}");
    let r = c
        .get_ratings(v1::GetRatingsRequest::default())
        .await
        .unwrap()
        .into_inner()
        .ratings;
    let idle = r.iter().find(|x| x.player_id == b.player_id).unwrap();
    assert_eq!((idle.games, idle.losses), (1, 1));
    assert!(idle.elo < 1000.0);
    let store = storage::Store::open(&db).await.unwrap();
    let history = store
        .rating_history(&b.player_id.as_str().into(), 1)
        .await
        .unwrap();
    assert_eq!(history, [("m1".to_string(), idle.elo)]);
}

#[tokio::test(flavor = "multi_thread")]
async fn bad_tokens_and_foreign_workers_are_refused_over_the_wire() {
    use proto::v1::worker_service_client::WorkerServiceClient;
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let coord = Coordinator::start(dir.path(), &db, &arena_config(3), "");
    let ch = tonic::transport::Endpoint::from_shared(coord.url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut w = WorkerServiceClient::new(ch.clone());
    let reg = |v: &str| v1::RegisterRequest {
        hostname: "h".into(),
        cores: 1,
        arena_version: v.into(),
    };
    let none = w.register(reg(arena::ARENA_VERSION)).await.unwrap_err();
    assert_eq!(none.code(), tonic::Code::Unauthenticated);
    let wrong = w
        .register(authed(reg(arena::ARENA_VERSION), "nope"))
        .await
        .unwrap_err();
    assert_eq!(wrong.code(), tonic::Code::Unauthenticated);
    for token in [ADMIN, LEARNER] {
        let role = w
            .register(authed(reg(arena::ARENA_VERSION), token))
            .await
            .unwrap_err();
        assert_eq!(role.code(), tonic::Code::PermissionDenied);
    }
    let other = w
        .register(authed(reg("arena-9.9.9"), WORKER))
        .await
        .unwrap_err();
    assert_eq!(other.code(), tonic::Code::FailedPrecondition);
    assert!(other.message().contains("arena"));
    // A checkpoint whose bytes do not match its hash is refused, and nothing is added.
    let mut c = client(&coord.url).await;
    let bytes = b"weights".to_vec();
    let e = c
        .add_player(authed(
            v1::AddPlayerRequest {
                name: "neural".into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind {
                    kind: Some(v1::player_kind::Kind::Policy(v1::PolicyParams {
                        checkpoint_sha256: storage::Sha256::of(b"other bytes").into(),
                    })),
                }),
                checkpoint: bytes,
            },
            ADMIN,
        ))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    let players = c
        .list_players(v1::ListPlayersRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(players.players.is_empty());
}
