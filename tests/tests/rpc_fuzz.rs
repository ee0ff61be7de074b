//! Random and mutated messages to every unary RPC of a running coordinator: each gets a status
//! (never a dropped connection or UNKNOWN, what a panicking handler gives), the server stays
//! up and answers, and no stored row changes that the call's token may not change.
//!
//! Each request is a valid message whose encoding was mutated (`arena::fuzz`) and decoded again
//! where protobuf still parses it (otherwise the valid message itself), sent with no token, a
//! garbage token, or the worker's or learner's; AddPlayer is also sent with the admin's (its
//! validation is what is fuzzed; players it adds are new rows). The streaming RPCs get the same:
//! uploads of one to three mutated trajectory chunks of a match under its live lease, mutated
//! publish streams, checkpoint fetches and subscriptions, each bounded in time. `FUZZ_CASES=N`
//! runs N cases per RPC (CI: 300).

mod common;

use arena::fuzz::{Mutator, cases};
use common::{InProcess, no_arena};
use league::config::LeagueConfig;
use prost::Message;
use proto::v1::league_service_client::LeagueServiceClient;
use proto::v1::learner_service_client::LearnerServiceClient;
use proto::v1::worker_service_client::WorkerServiceClient;
use proto::v1::{self, player_kind::Kind};
use rand::{Rng, SeedableRng};
use tonic::Code;

const TOKENS: [&str; 3] = [
    "worker-token-0123456789",
    "learner-token-0123456789",
    "admin-token-0123456789",
];

/// `template`'s encoding mutated and decoded again, or the template if it no longer decodes.
fn mutated<M: Message + Default + Clone>(m: &mut Mutator, template: &M) -> M {
    M::decode(m.mutate(&template.encode_to_vec()).as_slice()).unwrap_or_else(|_| template.clone())
}

/// The call's outcome is a status the server chose: not UNKNOWN (a panic), not a transport
/// failure.
fn chosen(rpc: &str, r: &Result<(), tonic::Status>) {
    if let Err(s) = r {
        let transport = s.code() == Code::Unknown
            || (s.code() == Code::Unavailable && !s.message().contains("store"))
            || s.message().contains("h2 protocol")
            || s.message().contains("transport");
        assert!(!transport, "{rpc}: {s:?}");
    }
}

/// A coordinator on a fresh league file, served in this process.
async fn serve() -> (tempfile::TempDir, InProcess) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(db.clone(), TOKENS[0], TOKENS[1], TOKENS[2]);
    cfg.scheduler.enabled = false;
    let served = InProcess::start(store, cfg, no_arena()).await;
    (dir, served)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_requests_to_every_unary_rpc_get_a_status_and_change_nothing_they_should_not() {
    let (_dir, served) = serve().await;
    let url = served.url();
    let channel = proto::endpoint(&url).unwrap().connect().await.unwrap();
    let mut users = LeagueServiceClient::new(channel.clone());
    let mut workers = WorkerServiceClient::new(channel.clone());
    let mut learners = LearnerServiceClient::new(channel);
    let planner = |name: &str| v1::AddPlayerRequest {
        name: name.into(),
        role: "main".into(),
        kind: Some(v1::PlayerKind {
            kind: Some(Kind::Planner(v1::PlannerParams::default())),
        }),
        checkpoint: vec![],
    };
    for name in ["alpha", "beta"] {
        users
            .add_player(proto::authed(planner(name), TOKENS[2]).unwrap())
            .await
            .unwrap();
    }
    let before = proto::all_players(&mut users, true).await.unwrap();
    let ratings_before = users
        .get_ratings(v1::GetRatingsRequest::default())
        .await
        .unwrap()
        .into_inner();
    let p1 = before.players[0].player_id.clone();

    let mut m = Mutator::new(11);
    let mut pick = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    // A request with a random token choice: none, garbage, worker or learner (never admin).
    macro_rules! call {
        ($client:expr, $rpc:ident, $template:expr) => {{
            let template = $template;
            for _ in 0..cases() {
                let msg = mutated(&mut m, &template);
                let r = match pick.random_range(0..4) {
                    0 => tonic::Request::new(msg),
                    1 => proto::authed(msg, "garbage-token-that-is-long").unwrap(),
                    k => proto::authed(msg, TOKENS[k - 2]).unwrap(),
                };
                let out = $client.$rpc(r).await.map(|_| ());
                chosen(stringify!($rpc), &out);
            }
        }};
    }
    call!(
        users,
        list_players,
        v1::ListPlayersRequest {
            include_retired: true,
            page_size: 10,
            page_token: "3".into()
        }
    );
    call!(
        users,
        get_ratings,
        v1::GetRatingsRequest {
            page_size: 5,
            page_token: "1".into()
        }
    );
    call!(
        users,
        get_match,
        v1::GetMatchRequest {
            match_id: "m-1".into()
        }
    );
    call!(
        users,
        list_matches,
        v1::ListMatchesRequest {
            player_id: p1.clone(),
            page_size: 5,
            page_token: "0".into()
        }
    );
    call!(users, add_player, planner("gamma"));
    call!(
        users,
        retire_player,
        v1::RetirePlayerRequest {
            player_id: p1.clone()
        }
    );
    call!(users, get_status, v1::GetStatusRequest {});
    call!(
        users,
        evaluate,
        v1::EvaluateRequest {
            player_id: p1.clone(),
            version: 1,
            condition: "original".into(),
            serves: 100,
            seed: 3
        }
    );
    call!(
        users,
        get_evaluation,
        v1::GetEvaluationRequest {
            evaluation_id: "e-1".into()
        }
    );
    call!(
        users,
        list_evaluations,
        v1::ListEvaluationsRequest {
            player_id: p1.clone(),
            version: 1,
            page_size: 5,
            ..Default::default()
        }
    );
    call!(users, list_promotions, v1::ListPromotionsRequest::default());
    call!(
        workers,
        register,
        v1::RegisterRequest {
            hostname: "h".into(),
            cores: 2,
            arena_version: "arena-test".into()
        }
    );
    call!(
        workers,
        heartbeat,
        v1::HeartbeatRequest {
            worker_id: "w-1".into(),
            lease_ids: vec!["l-1".into(), "l-2".into()]
        }
    );
    call!(
        workers,
        lease_matches,
        v1::LeaseRequest {
            worker_id: "w-1".into(),
            max_matches: 4
        }
    );
    call!(
        workers,
        report_result,
        v1::ReportResultRequest {
            worker_id: "w-1".into(),
            match_id: "m-1".into(),
            lease_id: "l-1".into(),
            score: vec![11, 4],
            winner: 0,
            sim_duration_s: 12.0,
            arena_version: "arena-test".into(),
            config_hash: "h".into(),
            ..Default::default()
        }
    );
    call!(
        learners,
        attach,
        v1::AttachRequest {
            player_id: p1.clone()
        }
    );
    // The admin's AddPlayer: its validation, fuzzed; every player it adds is a new row.
    for _ in 0..cases() {
        let msg = mutated(&mut m, &planner("delta"));
        let out = users
            .add_player(proto::authed(msg, TOKENS[2]).unwrap())
            .await
            .map(|_| ());
        chosen("add_player (admin)", &out);
    }

    // Still serving, and what existed is as it was.
    assert!(served.is_running(), "the server stopped");
    users.get_status(v1::GetStatusRequest {}).await.unwrap();
    let after = proto::all_players(&mut users, true).await.unwrap();
    for p in &before.players {
        let now = after.players.iter().find(|q| q.player_id == p.player_id);
        assert_eq!(now, Some(p), "a stored player changed");
    }
    let ratings_after = users
        .get_ratings(v1::GetRatingsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert_eq!(ratings_after.ratings, ratings_before.ratings);
    let matches = users
        .list_matches(v1::ListMatchesRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(matches.matches.is_empty(), "{:?}", matches.matches);
    eprintln!(
        "{} cases per RPC over 17 RPCs; players {} before, {} after (the admin's AddPlayer adds)",
        cases(),
        before.players.len(),
        after.players.len()
    );
    served.stop().await;
}

/// A request carrying `msg` with a random token choice: none, garbage, or `tokens[k]`.
fn with_token<T>(pick: &mut impl Rng, msg: T, tokens: &[&str]) -> tonic::Request<T> {
    let k = pick.random_range(0..tokens.len() + 2);
    match k {
        0 => tonic::Request::new(msg),
        1 => proto::authed(msg, "garbage-token-that-is-long").unwrap(),
        k => proto::authed(msg, tokens[k - 2]).unwrap(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_streams_to_every_streaming_rpc_get_a_status_in_time_and_change_nothing() {
    let (dir, served) = serve().await;
    let url = served.url();
    let db = dir.path().join("league.sqlite");
    let channel = proto::endpoint(&url).unwrap().connect().await.unwrap();
    let mut users = LeagueServiceClient::new(channel.clone());
    let mut workers = WorkerServiceClient::new(channel.clone());
    let mut learners = LearnerServiceClient::new(channel);
    let planner = v1::PlayerKind {
        kind: Some(Kind::Planner(v1::PlannerParams::default())),
    };
    let mut ids = Vec::new();
    for name in ["alpha", "beta"] {
        let p = users
            .add_player(
                proto::authed(
                    v1::AddPlayerRequest {
                        name: name.into(),
                        role: "main".into(),
                        kind: Some(planner.clone()),
                        checkpoint: vec![],
                    },
                    TOKENS[2],
                )
                .unwrap(),
            )
            .await
            .unwrap()
            .into_inner();
        ids.push(p.player_id);
    }
    // A training match under a live lease, so uploads reach their checks past the lease.
    let side_store = storage::Store::open(&db).await.unwrap();
    side_store
        .insert_match(
            &storage::NewMatch {
                match_id: "m-1".into(),
                a: storage::PlayerVersion::new(ids[0].clone(), 1),
                b: storage::PlayerVersion::new(ids[1].clone(), 1),
                seed: 1,
                arena_version: "arena-test".into(),
                config_hash: "h".into(),
                config_toml: String::new(),
                code_revision: "test".into(),
                trajectories: vec![ids[0].clone().into()],
                ..Default::default()
            },
            1,
        )
        .await
        .unwrap();
    let reg = workers
        .register(
            proto::authed(
                v1::RegisterRequest {
                    hostname: "h".into(),
                    cores: 1,
                    arena_version: "arena-test".into(),
                },
                TOKENS[0],
            )
            .unwrap(),
        )
        .await
        .unwrap()
        .into_inner();
    let lease = workers
        .lease_matches(
            proto::authed(
                v1::LeaseRequest {
                    worker_id: reg.worker_id.clone(),
                    max_matches: 1,
                },
                TOKENS[0],
            )
            .unwrap(),
        )
        .await
        .unwrap()
        .into_inner();
    let leased = &lease.matches[0];
    let before = proto::all_players(&mut users, true).await.unwrap();

    let (obs, act, sig, steps) = (4usize, 2usize, 3usize, 5usize);
    let chunk = v1::TrajectoryChunk {
        match_id: leased.match_id.clone(),
        player_id: ids[0].clone(),
        version: 1,
        obs_dim: obs as u32,
        act_dim: act as u32,
        observations: vec![0.5; obs * steps],
        actions: vec![0.1; act * steps],
        log_probs: vec![-1.0; steps],
        rewards: vec![0.0; steps],
        dones: vec![false; steps],
        values: vec![0.2; steps],
        means: vec![0.0; act * steps],
        log_std: vec![-1.0; act],
        signals_dim: sig as u32,
        signals: vec![0.0; sig * steps],
        bootstrap_value: Some(0.3),
        lease_id: leased.lease_id.clone(),
    };
    let publish = v1::PublishChunk {
        learner_id: "l-1".into(),
        checkpoint_sha256: "0".repeat(64),
        data: vec![7; 64],
    };
    let limit = std::time::Duration::from_secs(10);
    let mut m = Mutator::new(21);
    let mut pick = rand_chacha::ChaCha8Rng::seed_from_u64(22);
    let mut answered = [0usize; 4];
    let mut upload_outcomes = std::collections::BTreeMap::new();
    for _ in 0..cases() {
        // UploadTrajectories: one to three chunks, mostly with the worker's token.
        let n = pick.random_range(1..4);
        let chunks: Vec<v1::TrajectoryChunk> = (0..n).map(|_| mutated(&mut m, &chunk)).collect();
        let req = with_token(
            &mut pick,
            tokio_stream::iter(chunks),
            &[TOKENS[0], TOKENS[0], TOKENS[1]],
        );
        let out = tokio::time::timeout(limit, workers.upload_trajectories(req))
            .await
            .expect("UploadTrajectories answered in time")
            .map(|_| ());
        chosen("upload_trajectories", &out);
        let why = match &out {
            Ok(()) => "ok".to_string(),
            Err(e) => format!(
                "{:?}: {}",
                e.code(),
                e.message().chars().take(24).collect::<String>()
            ),
        };
        *upload_outcomes.entry(why).or_insert(0usize) += 1;
        answered[0] += 1;
        // PublishVersion: mutated chunks, mostly with the learner's token.
        let chunks: Vec<v1::PublishChunk> = (0..n).map(|_| mutated(&mut m, &publish)).collect();
        let req = with_token(
            &mut pick,
            tokio_stream::iter(chunks),
            &[TOKENS[1], TOKENS[1], TOKENS[0]],
        );
        let out = tokio::time::timeout(limit, learners.publish_version(req))
            .await
            .expect("PublishVersion answered in time")
            .map(|_| ());
        chosen("publish_version", &out);
        answered[1] += 1;
        // FetchCheckpoint: read the stream to its end.
        let msg = mutated(
            &mut m,
            &v1::FetchCheckpointRequest {
                checkpoint_sha256: "0".repeat(64),
            },
        );
        let req = with_token(&mut pick, msg, &[TOKENS[0], TOKENS[1]]);
        let out = tokio::time::timeout(limit, async {
            let mut s = workers.fetch_checkpoint(req).await?.into_inner();
            while s.message().await?.is_some() {}
            Ok::<(), tonic::Status>(())
        })
        .await
        .expect("FetchCheckpoint answered in time");
        chosen("fetch_checkpoint", &out);
        answered[2] += 1;
        // SubscribeTrajectories of a learner that never attached.
        let msg = mutated(
            &mut m,
            &v1::SubscribeRequest {
                learner_id: "l-1".into(),
            },
        );
        let req = with_token(&mut pick, msg, &[TOKENS[1], TOKENS[0]]);
        let out = tokio::time::timeout(limit, learners.subscribe_trajectories(req))
            .await
            .expect("SubscribeTrajectories answered in time")
            .map(|_| ());
        chosen("subscribe_trajectories", &out);
        answered[3] += 1;
    }
    // WatchEvents opened and dropped many times.
    for _ in 0..cases().min(100) {
        let w = users.watch_events(v1::WatchEventsRequest {}).await.unwrap();
        drop(w);
    }

    assert!(served.is_running(), "the server stopped");
    users.get_status(v1::GetStatusRequest {}).await.unwrap();
    let after = proto::all_players(&mut users, true).await.unwrap();
    assert_eq!(after.players, before.players, "a stored player changed");
    assert_eq!(after.versions, before.versions, "a version was published");
    let (status, _) = side_store.match_status(&"m-1".into()).await.unwrap();
    assert_eq!(
        status,
        storage::MatchStatus::Leased,
        "uploads leave the match as it was"
    );
    eprintln!(
        "streaming RPCs: {} uploads, {} publishes, {} checkpoint fetches, {} subscriptions, all \
         answered with a status the server chose",
        answered[0], answered[1], answered[2], answered[3]
    );
    eprintln!("upload outcomes: {upload_outcomes:#?}");
    served.stop().await;
}
