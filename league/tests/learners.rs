//! LearnerService and trajectory upload through a real server on 127.0.0.1:0.

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use proto::v1::league_service_client::LeagueServiceClient;
use proto::v1::learner_service_client::LearnerServiceClient;
use proto::v1::worker_service_client::WorkerServiceClient;
use proto::v1::{self, league_event::Event, player_kind::Kind};
use tonic::Request;
use tonic::transport::Channel;

fn authed<T>(msg: T, token: &str) -> Request<T> {
    let mut r = Request::new(msg);
    r.metadata_mut()
        .insert("authorization", format!("Bearer {token}").parse().unwrap());
    r
}

fn chunk(match_id: &str, player: &str, steps: usize, lease: &str) -> v1::TrajectoryChunk {
    v1::TrajectoryChunk {
        lease_id: lease.into(),
        match_id: match_id.into(),
        player_id: player.into(),
        version: 1,
        obs_dim: 3,
        act_dim: 2,
        observations: vec![0.5; steps * 3],
        actions: vec![0.1; steps * 2],
        log_probs: vec![-1.0; steps],
        rewards: vec![0.0; steps],
        dones: vec![false; steps],
        values: vec![0.0; steps],
        means: vec![0.1; steps * 2],
        log_std: vec![-1.0; 2],
        signals_dim: 4,
        signals: vec![0.0; steps * 4],
        bootstrap_value: None,
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn trajectories_reach_the_attached_learner_and_versions_publish() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(db, "w", "l", "a");
    cfg.scheduler.enabled = false;
    cfg.limits.learner_queue_chunks = 4;
    // Promotion off: a published version becomes current at once (tests/promotion covers on).
    cfg.promotion.enabled = false;
    let arena = ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store.clone(), cfg, arena);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(league::server::run(listener, league, async {
        let _ = rx.await;
    }));
    let ch: Channel = tonic::transport::Endpoint::from_shared(url)
        .unwrap()
        .connect()
        .await
        .unwrap();
    let mut users = LeagueServiceClient::new(ch.clone());
    let mut learner = LearnerServiceClient::new(ch.clone());
    let mut worker = WorkerServiceClient::new(ch.clone());
    let mut events = users
        .watch_events(v1::WatchEventsRequest {})
        .await
        .unwrap()
        .into_inner();
    let p = users
        .add_player(authed(
            v1::AddPlayerRequest {
                name: "student".into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind {
                    kind: Some(Kind::Planner(v1::PlannerParams {
                        skill_noise: 0.0,
                        ..Default::default()
                    })),
                }),
                checkpoint: vec![],
            },
            "a",
        ))
        .await
        .unwrap()
        .into_inner();
    // A training match that streams the student's trajectories, and one that does not.
    for (id, traj) in [("t1", vec![p.player_id.as_str().into()]), ("t2", vec![])] {
        store
            .insert_match(
                &storage::NewMatch {
                    match_id: id.into(),
                    a: storage::PlayerVersion::new(p.player_id.clone(), 1),
                    b: storage::PlayerVersion::new(p.player_id.clone(), 1),
                    seed: 1,
                    arena_version: "arena-test".into(),
                    config_hash: "h".into(),
                    config_toml: String::new(),
                    code_revision: "r".into(),
                    trajectories: traj,
                    ..Default::default()
                },
                1,
            )
            .await
            .unwrap();
    }
    // A worker leases both; its chunks name that lease.
    let reg = worker
        .register(authed(
            v1::RegisterRequest {
                hostname: "h".into(),
                cores: 2,
                arena_version: "arena-test".into(),
            },
            "w",
        ))
        .await
        .unwrap()
        .into_inner();
    let leased = worker
        .lease_matches(authed(
            v1::LeaseRequest {
                worker_id: reg.worker_id.clone(),
                max_matches: 2,
            },
            "w",
        ))
        .await
        .unwrap()
        .into_inner()
        .matches;
    assert_eq!(leased.len(), 2);
    let lease = leased[0].lease_id.clone();
    assert!(leased.iter().all(|m| m.lease_id == lease));
    // Roles: a worker token cannot attach; a learner token cannot upload.
    let denied = learner
        .attach(authed(
            v1::AttachRequest {
                player_id: p.player_id.clone(),
            },
            "w",
        ))
        .await
        .unwrap_err();
    assert_eq!(denied.code(), tonic::Code::PermissionDenied);
    let denied = worker
        .upload_trajectories(authed(
            tokio_stream::iter([chunk("t1", &p.player_id, 2, &lease)]),
            "l",
        ))
        .await
        .unwrap_err();
    assert_eq!(denied.code(), tonic::Code::PermissionDenied);
    // No learner yet: uploads are refused, not queued.
    let none = worker
        .upload_trajectories(authed(
            tokio_stream::iter([chunk("t1", &p.player_id, 2, &lease)]),
            "w",
        ))
        .await
        .unwrap_err();
    assert_eq!(none.code(), tonic::Code::FailedPrecondition);
    let att = learner
        .attach(authed(
            v1::AttachRequest {
                player_id: p.player_id.clone(),
            },
            "l",
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(att.current_version, 1);
    let mut sub = learner
        .subscribe_trajectories(authed(
            v1::SubscribeRequest {
                learner_id: att.learner_id.clone(),
            },
            "l",
        ))
        .await
        .unwrap()
        .into_inner();
    // A second subscription to the same learner is refused.
    let twice = learner
        .subscribe_trajectories(authed(
            v1::SubscribeRequest {
                learner_id: att.learner_id.clone(),
            },
            "l",
        ))
        .await
        .unwrap_err();
    assert_eq!(twice.code(), tonic::Code::FailedPrecondition);
    let ok = worker
        .upload_trajectories(authed(
            tokio_stream::iter([
                chunk("t1", &p.player_id, 5, &lease),
                chunk("t1", &p.player_id, 7, &lease),
            ]),
            "w",
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(ok.steps_accepted, 12);
    let got = sub.message().await.unwrap().unwrap();
    assert_eq!((got.match_id.as_str(), got.log_probs.len()), ("t1", 5));
    assert_eq!(sub.message().await.unwrap().unwrap().log_probs.len(), 7);
    // Bad chunks: inconsistent arrays (actions, signals, log-std), NaN or infinite values, a match that does not stream this player, and
    // a message over the 4 MiB limit.
    let mut bad = chunk("t1", &p.player_id, 3, &lease);
    bad.actions.pop();
    let mut nan = chunk("t1", &p.player_id, 3, &lease);
    nan.rewards[1] = f32::NAN;
    let mut short_signals = chunk("t1", &p.player_id, 3, &lease);
    short_signals.signals.pop();
    let mut nan_signal = chunk("t1", &p.player_id, 3, &lease);
    nan_signal.signals[5] = f32::INFINITY;
    let mut bad_log_std = chunk("t1", &p.player_id, 3, &lease);
    bad_log_std.log_std.push(0.0);
    let mut nan_bootstrap = chunk("t1", &p.player_id, 3, &lease);
    nan_bootstrap.bootstrap_value = Some(f32::NAN);
    for (c, code) in [
        (nan_bootstrap, tonic::Code::InvalidArgument),
        (bad, tonic::Code::InvalidArgument),
        (nan, tonic::Code::InvalidArgument),
        (short_signals, tonic::Code::InvalidArgument),
        (nan_signal, tonic::Code::InvalidArgument),
        (bad_log_std, tonic::Code::InvalidArgument),
        (
            chunk("t2", &p.player_id, 3, &lease),
            tonic::Code::FailedPrecondition,
        ),
        (
            chunk("nope", &p.player_id, 3, &lease),
            tonic::Code::NotFound,
        ),
        // A lease that is not the match's live one (expired and handed on, or never).
        (
            chunk("t1", &p.player_id, 3, "stale-lease"),
            tonic::Code::FailedPrecondition,
        ),
    ] {
        let e = worker
            .upload_trajectories(authed(tokio_stream::iter([c]), "w"))
            .await
            .unwrap_err();
        assert_eq!(e.code(), code, "{e:?}");
    }
    let mut huge = chunk("t1", &p.player_id, 4_000, &lease);
    huge.observations = vec![0.0; 4_000 * 300];
    huge.obs_dim = 300;
    let e = worker
        .upload_trajectories(authed(tokio_stream::iter([huge]), "w"))
        .await
        .unwrap_err();
    assert!(
        matches!(
            e.code(),
            tonic::Code::ResourceExhausted | tonic::Code::OutOfRange
        ),
        "{e:?}"
    );
    // A full queue (4 chunks) refuses more instead of growing.
    let five: Vec<_> = (0..5)
        .map(|_| chunk("t1", &p.player_id, 1, &lease))
        .collect();
    let full = worker
        .upload_trajectories(authed(tokio_stream::iter(five), "w"))
        .await
        .unwrap_err();
    assert_eq!(full.code(), tonic::Code::ResourceExhausted);

    // Publishing: bytes that do not match their hash are refused; good ones become version 2.
    let bytes = b"policy weights v2".to_vec();
    let sha: String = storage::Sha256::of(&bytes).into();
    let wrong = learner
        .publish_version(authed(
            tokio_stream::iter([v1::PublishChunk {
                learner_id: att.learner_id.clone(),
                checkpoint_sha256: sha.clone(),
                data: b"tampered".to_vec(),
            }]),
            "l",
        ))
        .await
        .unwrap_err();
    assert_eq!(wrong.code(), tonic::Code::InvalidArgument);
    let v = learner
        .publish_version(authed(
            tokio_stream::iter([
                v1::PublishChunk {
                    learner_id: att.learner_id.clone(),
                    checkpoint_sha256: sha.clone(),
                    data: bytes[..6].to_vec(),
                },
                v1::PublishChunk {
                    data: bytes[6..].to_vec(),
                    ..Default::default()
                },
            ]),
            "l",
        ))
        .await
        .unwrap()
        .into_inner();
    assert_eq!((v.version, v.checkpoint_sha256.as_str()), (2, sha.as_str()));
    let listed = users
        .list_players(v1::ListPlayersRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(listed.players[0].current_version, 2);
    assert_eq!(
        listed.versions.len(),
        2,
        "version 1 stays as a frozen snapshot"
    );
    assert_eq!(
        store.get_checkpoint(&sha.parse().unwrap()).await.unwrap(),
        bytes
    );
    // Watchers heard of it.
    loop {
        let ev = events.message().await.unwrap().unwrap();
        if let Some(Event::VersionPublished(pv)) = ev.event {
            assert_eq!(pv.version, 2);
            break;
        }
    }
    // The learner going away detaches it: uploads are refused again.
    drop(sub);
    let mut detached = false;
    for _ in 0..50 {
        let r = worker
            .upload_trajectories(authed(
                tokio_stream::iter([chunk("t1", &p.player_id, 1, &lease)]),
                "w",
            ))
            .await;
        if matches!(&r, Err(e) if e.code() == tonic::Code::FailedPrecondition) {
            detached = true;
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    assert!(detached, "a learner that disconnected is detached");
    stop.send(()).unwrap();
    server.await.unwrap().unwrap();
}
