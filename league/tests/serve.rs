//! The coordinator as a real server on 127.0.0.1:0 with a real SQLite file.

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use league::server;
use proto::v1::league_service_client::LeagueServiceClient;
use proto::v1::{self, player_kind::Kind};
use tokio::sync::oneshot;
use tonic::Request;
use tonic::metadata::MetadataValue;

/// A league config with the test tokens; the scheduler off, so each test queues its own matches.
fn config(db: &std::path::Path) -> LeagueConfig {
    let mut cfg = LeagueConfig::with_tokens(db.to_path_buf(), "w-token", "l-token", "a-token");
    cfg.scheduler.enabled = false;
    cfg
}

fn arena() -> ArenaSpec {
    ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    }
}

async fn start() -> (
    tempfile::TempDir,
    String,
    oneshot::Sender<()>,
    tokio::task::JoinHandle<()>,
) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let (url, tx, h) = serve(store, &db).await;
    (dir, url, tx, h)
}

/// Serves a league on `store` (its file `db`) on 127.0.0.1:0 until the sender fires.
async fn serve(
    store: storage::Store,
    db: &std::path::Path,
) -> (String, oneshot::Sender<()>, tokio::task::JoinHandle<()>) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (tx, rx) = oneshot::channel::<()>();
    let league = League::new(store, config(db), arena());
    let h = tokio::spawn(async move {
        server::run(listener, league, async {
            let _ = rx.await;
        })
        .await
        .unwrap();
    });
    (url, tx, h)
}

/// A channel to the server at `url`.
async fn connect(url: impl Into<String>) -> tonic::transport::Channel {
    tonic::transport::Endpoint::from_shared(url.into())
        .unwrap()
        .connect()
        .await
        .unwrap()
}

fn with_token<T>(msg: T, token: Option<&str>) -> Request<T> {
    let mut r = Request::new(msg);
    if let Some(t) = token {
        r.metadata_mut().insert(
            "authorization",
            MetadataValue::try_from(format!("Bearer {t}")).unwrap(),
        );
    }
    r
}

fn planner(name: &str) -> v1::AddPlayerRequest {
    v1::AddPlayerRequest {
        name: name.into(),
        role: "anchor".into(),
        kind: Some(v1::PlayerKind {
            kind: Some(Kind::Planner(v1::PlannerParams {
                skill_noise: 0.0,
                ..Default::default()
            })),
        }),
        checkpoint: vec![],
    }
}

/// [`planner`] with skill noise and a shot policy (by its wire value).
fn planner_with(name: &str, skill_noise: f64, shots: i32) -> v1::AddPlayerRequest {
    v1::AddPlayerRequest {
        kind: Some(v1::PlayerKind {
            kind: Some(Kind::Planner(v1::PlannerParams { skill_noise, shots })),
        }),
        ..planner(name)
    }
}

#[tokio::test]
async fn health_reflection_tokens_and_players() {
    let (_dir, url, stop, handle) = start().await;
    let channel = tonic::transport::Endpoint::from_shared(url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();

    // Health reports SERVING for the league service.
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel.clone());
    let h = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "tt.league.v1.LeagueService".into(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        h.status(),
        tonic_health::pb::health_check_response::ServingStatus::Serving
    );

    // Reflection lists the services.
    use tonic_reflection::pb::v1::server_reflection_client::ServerReflectionClient;
    use tonic_reflection::pb::v1::server_reflection_request::MessageRequest;
    use tonic_reflection::pb::v1::server_reflection_response::MessageResponse;
    let mut refl = ServerReflectionClient::new(channel.clone());
    let req = tonic_reflection::pb::v1::ServerReflectionRequest {
        host: String::new(),
        message_request: Some(MessageRequest::ListServices(String::new())),
    };
    let mut stream = refl
        .server_reflection_info(tokio_stream::iter([req]))
        .await
        .unwrap()
        .into_inner();
    let resp = stream.message().await.unwrap().unwrap();
    let Some(MessageResponse::ListServicesResponse(list)) = resp.message_response else {
        panic!("no list")
    };
    let names: Vec<String> = list.service.into_iter().map(|s| s.name).collect();
    for s in [
        "tt.league.v1.LeagueService",
        "tt.league.v1.WorkerService",
        "tt.league.v1.LearnerService",
        "grpc.health.v1.Health",
    ] {
        assert!(names.iter().any(|n| n == s), "{s} not in {names:?}");
    }

    // Writes need the admin token: none and wrong are UNAUTHENTICATED, wrong role PERMISSION_DENIED.
    let mut c = LeagueServiceClient::new(channel);
    let mut codes = vec![];
    for t in [None, Some("nope"), Some("w-token")] {
        codes.push(
            c.add_player(with_token(planner("anchor"), t))
                .await
                .unwrap_err()
                .code(),
        );
    }
    assert_eq!(
        codes,
        [
            tonic::Code::Unauthenticated,
            tonic::Code::Unauthenticated,
            tonic::Code::PermissionDenied
        ]
    );
    let p = c
        .add_player(with_token(planner("anchor"), Some("a-token")))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(p.name, "anchor");
    assert_eq!(p.current_version, 1);
    // Bad input: a duplicate, a missing kind, a negative skill noise. Nothing stored changes.
    let dup = c
        .add_player(with_token(planner("anchor"), Some("a-token")))
        .await
        .unwrap_err();
    assert_eq!(dup.code(), tonic::Code::AlreadyExists);
    let mut no_kind = planner("x");
    no_kind.kind = None;
    assert_eq!(
        c.add_player(with_token(no_kind, Some("a-token")))
            .await
            .unwrap_err()
            .code(),
        tonic::Code::InvalidArgument
    );
    // Negative skill noise, an unknown shot policy.
    for bad in [planner_with("y", -1.0, 0), planner_with("z", 0.0, 7)] {
        let e = c
            .add_player(with_token(bad, Some("a-token")))
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    }
    // A placed-shot planner is stored and listed as one.
    let placed = planner_with("placed", 0.25, v1::ShotPolicy::Placed as i32);
    c.add_player(with_token(placed.clone(), Some("a-token")))
        .await
        .unwrap();
    let listed = c
        .list_players(v1::ListPlayersRequest {
            include_retired: true,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.players.len(), 2);
    let kind_of = |name: &str| {
        listed
            .players
            .iter()
            .find(|x| x.name == name)
            .and_then(|x| x.kind.clone())
    };
    assert_eq!(kind_of(&p.name), p.kind);
    assert_eq!(kind_of("placed"), placed.kind);
    // Pages of one: the two players in order, then no token; a malformed token is refused.
    let page = |token: &str| v1::ListPlayersRequest {
        include_retired: true,
        page_size: 1,
        page_token: token.into(),
    };
    let first = c.list_players(page("")).await.unwrap().into_inner();
    assert_eq!(first.players.len(), 1);
    assert!(!first.next_page_token.is_empty());
    let second = c
        .list_players(page(&first.next_page_token))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(second.players.len(), 1);
    assert!(second.next_page_token.is_empty());
    let mut names = vec![
        first.players[0].name.clone(),
        second.players[0].name.clone(),
    ];
    names.sort();
    let mut want = vec!["placed".to_string(), p.name.clone()];
    want.sort();
    assert_eq!(names, want);
    for v in first.versions.iter().chain(&second.versions) {
        let owner = if first.versions.contains(v) {
            &first
        } else {
            &second
        };
        assert_eq!(
            owner.players[0].player_id, v.player_id,
            "a version of its page's player"
        );
    }
    let bad = c.list_players(page("x")).await.unwrap_err();
    assert_eq!(bad.code(), tonic::Code::InvalidArgument);
    // Unknown match: NOT_FOUND; a malformed page token: INVALID_ARGUMENT.
    let m = c
        .get_match(v1::GetMatchRequest {
            match_id: "nope".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(m.code(), tonic::Code::NotFound);
    let none = c
        .list_matches(v1::ListMatchesRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(none.matches.is_empty() && none.next_page_token.is_empty());
    let r = c
        .list_matches(v1::ListMatchesRequest {
            page_token: "later".into(),
            ..Default::default()
        })
        .await
        .unwrap_err();
    assert_eq!(r.code(), tonic::Code::InvalidArgument);
    let bad = c
        .get_ratings(v1::GetRatingsRequest {
            page_size: 0,
            page_token: "x".into(),
        })
        .await
        .unwrap_err();
    assert_eq!(bad.code(), tonic::Code::InvalidArgument);
    // Nothing rated yet: an empty first page.
    let empty = c
        .get_ratings(v1::GetRatingsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(empty.ratings.is_empty() && empty.next_page_token.is_empty());

    stop.send(()).unwrap();
    handle.await.unwrap();
}

#[tokio::test]
async fn workers_register_lease_and_report_once() {
    use proto::v1::worker_service_client::WorkerServiceClient;
    let (dir, url, stop, handle) = start().await;
    let channel = connect(url).await;
    let mut league = LeagueServiceClient::new(channel.clone());
    let a = league
        .add_player(with_token(planner("a"), Some("a-token")))
        .await
        .unwrap()
        .into_inner();
    let b = league
        .add_player(with_token(planner("b"), Some("a-token")))
        .await
        .unwrap()
        .into_inner();
    // Queue one match straight into the store (the scheduler is off in these tests).
    let store = storage::Store::open(&dir.path().join("league.sqlite"))
        .await
        .unwrap();
    let queue = |match_id: &str, seed: u64| storage::NewMatch {
        match_id: match_id.into(),
        a: storage::PlayerVersion::new(a.player_id.clone(), 1),
        b: storage::PlayerVersion::new(b.player_id.clone(), 1),
        seed,
        arena_version: "arena-test".into(),
        config_hash: "h".into(),
        code_revision: "r".into(),
        ..Default::default()
    };
    store.insert_match(&queue("m1", 9), 1).await.unwrap();

    let mut w = WorkerServiceClient::new(channel);
    let reg = |v: &str| v1::RegisterRequest {
        hostname: "host".into(),
        cores: 2,
        arena_version: v.into(),
    };
    let wrong = w
        .register(with_token(reg("arena-other"), Some("w-token")))
        .await
        .unwrap_err();
    assert_eq!(wrong.code(), tonic::Code::FailedPrecondition);
    let denied = w
        .register(with_token(reg("arena-test"), Some("a-token")))
        .await
        .unwrap_err();
    assert_eq!(denied.code(), tonic::Code::PermissionDenied);
    let id = w
        .register(with_token(reg("arena-test"), Some("w-token")))
        .await
        .unwrap()
        .into_inner()
        .worker_id;

    let lease_req = || {
        with_token(
            v1::LeaseRequest {
                worker_id: id.clone(),
                max_matches: 4,
            },
            Some("w-token"),
        )
    };
    let lease = w.lease_matches(lease_req()).await.unwrap().into_inner();
    assert_eq!(lease.matches.len(), 1);
    let spec = &lease.matches[0];
    assert_eq!(spec.seed, 9);
    assert_eq!(
        spec.sides[0].kind, a.kind,
        "the worker learns each side's kind"
    );
    let hb = w
        .heartbeat(with_token(
            v1::HeartbeatRequest {
                worker_id: id.clone(),
                lease_ids: vec![spec.lease_id.clone()],
            },
            Some("w-token"),
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(hb.extended_lease_ids, std::slice::from_ref(&spec.lease_id));

    let report = |lease: &str, score: [u32; 2], winner: u32| v1::ReportResultRequest {
        worker_id: id.clone(),
        match_id: "m1".into(),
        lease_id: lease.into(),
        score: score.to_vec(),
        winner,
        events: None,
        sim_duration_s: 30.0,
        arena_version: "arena-test".into(),
        config_hash: "h".into(),
        eval_counts: None,
        failure: String::new(),
    };
    let first = w
        .report_result(with_token(
            report(&spec.lease_id, [11, 4], 0),
            Some("w-token"),
        ))
        .await
        .unwrap()
        .into_inner();
    assert!(first.accepted && !first.duplicate);
    let again = w
        .report_result(with_token(
            report(&spec.lease_id, [2, 11], 1),
            Some("w-token"),
        ))
        .await
        .unwrap()
        .into_inner();
    assert!(
        again.accepted && again.duplicate,
        "the same match and lease returns the first answer"
    );
    let stale = w
        .report_result(with_token(report("l-foreign", [11, 4], 0), Some("w-token")))
        .await
        .unwrap_err();
    assert_eq!(stale.code(), tonic::Code::FailedPrecondition);
    let bad = w
        .report_result(with_token(
            report(&spec.lease_id, [11, 4], 1),
            Some("w-token"),
        ))
        .await
        .unwrap_err();
    assert_eq!(
        bad.code(),
        tonic::Code::InvalidArgument,
        "a winner that contradicts the score"
    );
    let mut malformed = report(&spec.lease_id, [2, 11], 1);
    malformed.events = Some(v1::EventsSummary {
        events_sha256: "not-a-hash".into(),
        ..Default::default()
    });
    let e = w
        .report_result(with_token(malformed, Some("w-token")))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    assert!(e.message().contains("events_sha256"), "{e:?}");
    assert_eq!(
        store.match_status(&"m1".into()).await.unwrap(),
        (storage::MatchStatus::Done, Some([11, 4]))
    );
    // Both players are anchors here: their ratings stay at 1000, and the game is counted once.
    assert_eq!(
        store.rating(&a.player_id.as_str().into(), 1).await.unwrap(),
        Some((1000.0, [1, 1, 0]))
    );
    assert_eq!(
        store.rating(&b.player_id.as_str().into(), 1).await.unwrap(),
        Some((1000.0, [1, 0, 1]))
    );

    // A match its worker cannot play is failed at once with the worker's reason, under its live
    // lease only, once.
    store.insert_match(&queue("m2", 10), 2).await.unwrap();
    let lease2 = w.lease_matches(lease_req()).await.unwrap().into_inner();
    assert_eq!(lease2.matches.len(), 1);
    let fail = |lease: &str, why: String| v1::ReportResultRequest {
        worker_id: id.clone(),
        match_id: "m2".into(),
        lease_id: lease.into(),
        failure: why,
        ..Default::default()
    };
    let l2 = lease2.matches[0].lease_id.clone();
    let e = w
        .report_result(with_token(fail(&l2, "x".repeat(1025)), Some("w-token")))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    let e = w
        .report_result(with_token(
            fail("l-foreign", "boom".into()),
            Some("w-token"),
        ))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{e:?}");
    let first = w
        .report_result(with_token(
            fail(&l2, "the match panicked: boom".into()),
            Some("w-token"),
        ))
        .await
        .unwrap()
        .into_inner();
    assert!(first.accepted && !first.duplicate);
    let again = w
        .report_result(with_token(fail(&l2, "boom".into()), Some("w-token")))
        .await
        .unwrap()
        .into_inner();
    assert!(again.accepted && again.duplicate);
    let m2 = store.get_match(&"m2".into()).await.unwrap();
    assert_eq!(
        (m2.status.as_str(), m2.failure.as_deref()),
        ("failed", Some("worker: the match panicked: boom"))
    );
    // A failure report cannot undo a result either.
    let e = w
        .report_result(with_token(
            v1::ReportResultRequest {
                match_id: "m1".into(),
                ..fail(&spec.lease_id, "late".into())
            },
            Some("w-token"),
        ))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{e:?}");
    assert_eq!(
        store.match_status(&"m1".into()).await.unwrap().0,
        storage::MatchStatus::Done
    );

    // Checkpoints stream back verified; an unknown hash is NOT_FOUND.
    let sha = store
        .put_checkpoint(&vec![7u8; 3 * 1024 * 1024 + 5], 2)
        .await
        .unwrap()
        .into_string();
    let mut s = w
        .fetch_checkpoint(with_token(
            v1::FetchCheckpointRequest {
                checkpoint_sha256: sha.clone(),
            },
            Some("w-token"),
        ))
        .await
        .unwrap()
        .into_inner();
    let mut got = vec![];
    while let Some(c) = s.message().await.unwrap() {
        got.extend_from_slice(&c.data);
    }
    assert_eq!(storage::Sha256::of(&got), *sha.as_str());
    let missing = w
        .fetch_checkpoint(with_token(
            v1::FetchCheckpointRequest {
                checkpoint_sha256: "0".repeat(64),
            },
            Some("w-token"),
        ))
        .await
        .unwrap_err();
    assert_eq!(missing.code(), tonic::Code::NotFound);

    stop.send(()).unwrap();
    handle.await.unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_full_disk_turns_health_not_serving_until_space_is_freed() {
    use tonic_health::pb::health_check_response::ServingStatus;
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open_with(
        &db,
        storage::StoreOptions {
            page_count_max: Some(64),
        },
    )
    .await
    .unwrap();
    let (url, stop, handle) = serve(store.clone(), &db).await;
    let channel = tonic::transport::Endpoint::from_shared(url.clone())
        .unwrap()
        .connect()
        .await
        .unwrap();
    let health = tonic_health::pb::health_client::HealthClient::new(channel.clone());
    let status = |mut h: tonic_health::pb::health_client::HealthClient<_>| async move {
        h.check(tonic_health::pb::HealthCheckRequest {
            service: "tt.league.v1.WorkerService".into(),
        })
        .await
        .unwrap()
        .into_inner()
        .status()
    };
    let wait_for = |want: ServingStatus| {
        let h = health.clone();
        async move {
            let t0 = std::time::Instant::now();
            while status(h.clone()).await != want {
                assert!(t0.elapsed().as_secs() < 20, "health never became {want:?}");
                tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            }
            t0.elapsed()
        }
    };
    wait_for(ServingStatus::Serving).await;
    // Fill the quota with players (each write its own transaction) until a write fails.
    let mut c = LeagueServiceClient::new(channel);
    let mut k = 0;
    loop {
        assert!(k < 10_000, "the quota never filled");
        let mut req = planner(&format!("filler-{k:05}-{}", "x".repeat(100)));
        req.role = "main".into();
        match c.add_player(with_token(req, Some("a-token"))).await {
            Ok(_) => k += 1,
            Err(s) => {
                assert_ne!(s.code(), tonic::Code::InvalidArgument, "{s:?}");
                break;
            }
        }
    }
    assert!(k > 0);
    wait_for(ServingStatus::NotServing).await;
    // Space freed: health returns by itself and writes succeed again.
    store.set_page_count_max(None).await.unwrap();
    let back = wait_for(ServingStatus::Serving).await;
    eprintln!(
        "health SERVING {} ms after space was freed",
        back.as_millis()
    );
    c.add_player(with_token(
        planner("after-the-disk-filled"),
        Some("a-token"),
    ))
    .await
    .unwrap();
    let listed = c
        .list_players(with_token(
            v1::ListPlayersRequest::default(),
            Some("a-token"),
        ))
        .await
        .unwrap()
        .into_inner()
        .players
        .len();
    assert_eq!(listed, k + 1, "a failed write lost or added a player");
    let _ = stop.send(());
    handle.await.unwrap();
}

#[tokio::test]
async fn absurd_worker_sizes_are_refused_before_any_work_with_the_limit_named() {
    use proto::v1::worker_service_client::WorkerServiceClient;
    let (dir, url, stop, handle) = start().await;
    let channel = connect(url).await;
    let mut w = WorkerServiceClient::new(channel);
    let reg = |hostname: String, cores: u32| v1::RegisterRequest {
        hostname,
        cores,
        arena_version: "arena-test".into(),
    };
    let refused = |s: tonic::Status, what: &str| {
        assert_eq!(s.code(), tonic::Code::InvalidArgument, "{s:?}");
        assert!(s.message().contains(what), "{s:?}");
    };
    let e = w
        .register(with_token(reg("h".into(), u32::MAX), Some("w-token")))
        .await
        .unwrap_err();
    refused(e, "worker_cores_max = 1024");
    let e = w
        .register(with_token(reg("h".repeat(300), 2), Some("w-token")))
        .await
        .unwrap_err();
    refused(e, "253 bytes");
    let ok = w
        .register(with_token(reg("h".into(), 1024), Some("w-token")))
        .await
        .unwrap()
        .into_inner();
    let beat = |ids: Vec<String>, worker_id: String| v1::HeartbeatRequest {
        worker_id,
        lease_ids: ids,
    };
    let many: Vec<String> = (0..1025).map(|k| format!("l-{k}")).collect();
    let e = w
        .heartbeat(with_token(
            beat(many, ok.worker_id.clone()),
            Some("w-token"),
        ))
        .await
        .unwrap_err();
    refused(e, "heartbeat_leases_max = 1024");
    let e = w
        .heartbeat(with_token(
            beat(vec!["l".repeat(65)], ok.worker_id.clone()),
            Some("w-token"),
        ))
        .await
        .unwrap_err();
    refused(e, "64 bytes");
    w.heartbeat(with_token(
        beat(vec!["l-unknown".into()], ok.worker_id.clone()),
        Some("w-token"),
    ))
    .await
    .unwrap();
    // Only the one worker within the limits was stored.
    let store = storage::Store::open(&dir.path().join("league.sqlite"))
        .await
        .unwrap();
    let c = store.status(0).await.unwrap();
    assert_eq!((c.workers_alive, c.cores_alive), (1, 1024));
    let _ = stop.send(());
    handle.await.unwrap();
}

#[tokio::test]
async fn tokens_are_checked_before_bodies_and_open_calls_are_held_to_the_message_limit() {
    use proto::v1::learner_service_client::LearnerServiceClient;
    let (_dir, url, stop, handle) = start().await;
    let channel = connect(url).await;
    let mut c = LeagueServiceClient::new(channel.clone())
        .max_encoding_message_size(usize::MAX)
        .max_decoding_message_size(64 * 1024 * 1024);
    // 8 MiB of checkpoint without a token, or with another role's: refused by the token alone.
    let big = v1::AddPlayerRequest {
        checkpoint: vec![7u8; 8 * 1024 * 1024],
        ..planner("big")
    };
    let e = c
        .add_player(with_token(big.clone(), None))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::Unauthenticated, "{e:?}");
    let e = c
        .add_player(with_token(big.clone(), Some("w-token")))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::PermissionDenied, "{e:?}");
    // The admin's 8 MiB request is decoded (and refused for what it says: a planner takes no
    // checkpoint, or is stored); it never meets the 4 MiB limit of open calls.
    match c.add_player(with_token(big, Some("a-token"))).await {
        Ok(_) => {}
        Err(e) => assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}"),
    }
    // A read needs no token but may send no more than the message limit (4 MiB): a 5 MiB page
    // token never reaches the handler, which would have answered INVALID_ARGUMENT.
    let e = c
        .get_ratings(v1::GetRatingsRequest {
            page_size: 10,
            page_token: "x".repeat(5 * 1024 * 1024),
        })
        .await
        .unwrap_err();
    assert_ne!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    assert_ne!(e.code(), tonic::Code::Ok, "{e:?}");
    let e = c
        .get_ratings(v1::GetRatingsRequest {
            page_size: 10,
            page_token: "x".repeat(1024),
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
    // A learner's call without a token is refused at the gate as at the handler.
    let mut l = LearnerServiceClient::new(channel);
    let e = l.attach(v1::AttachRequest::default()).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::Unauthenticated, "{e:?}");
    // The server still serves.
    c.get_ratings(v1::GetRatingsRequest::default())
        .await
        .unwrap();
    let _ = stop.send(());
    handle.await.unwrap();
}
