//! Random and mutated messages to every unary RPC of a running coordinator: each gets a status
//! (never a dropped connection or UNKNOWN, what a panicking handler gives), the server stays
//! up and answers, and no stored row changes that the call's token may not change.
//!
//! Each request is a valid message whose encoding was mutated (`arena::fuzz`) and decoded again
//! where protobuf still parses it (otherwise the valid message itself), sent with no token, a
//! garbage token, or the worker's or learner's; AddPlayer is also sent with the admin's (its
//! validation is what is fuzzed; players it adds are new rows). `FUZZ_CASES=N` runs N cases
//! per RPC (CI: 300).

use arena::fuzz::{Mutator, cases};
use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_requests_to_every_unary_rpc_get_a_status_and_change_nothing_they_should_not() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(db.clone(), TOKENS[0], TOKENS[1], TOKENS[2]);
    cfg.scheduler.enabled = false;
    let arena = ArenaSpec {
        version: "arena-test".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store, cfg, arena);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(league::server::run(listener, league, async {
        let _ = stopped.await;
    }));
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
    assert!(!server.is_finished(), "the server stopped");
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
    let _ = stop.send(());
    server.await.unwrap().unwrap();
}
