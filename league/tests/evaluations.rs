//! Evaluations and promotion tests through a real server on 127.0.0.1:0, with the test playing
//! the worker (it reports chosen results, so the league's bookkeeping is what is checked).

use std::collections::BTreeMap;
use std::time::Duration;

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

fn spec(hash: &str) -> ArenaSpec {
    ArenaSpec {
        version: "arena-test".into(),
        config_toml: format!("# {hash}"),
        config_hash: hash.into(),
    }
}

struct Server {
    users: LeagueServiceClient<Channel>,
    worker: WorkerServiceClient<Channel>,
    learner: LearnerServiceClient<Channel>,
    stop: tokio::sync::oneshot::Sender<()>,
    server: tokio::task::JoinHandle<Result<(), Box<dyn std::error::Error + Send + Sync>>>,
    _dir: tempfile::TempDir,
}

async fn start(tune: impl FnOnce(&mut LeagueConfig)) -> Server {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(db, "w", "l", "a");
    tune(&mut cfg);
    let conditions = BTreeMap::from([
        ("original".parse().unwrap(), spec("h-original")),
        ("narrowed".parse().unwrap(), spec("h-narrowed")),
    ]);
    let league = League::with_conditions(store, cfg, spec("h"), conditions);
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
    Server {
        users: LeagueServiceClient::new(ch.clone()),
        worker: WorkerServiceClient::new(ch.clone()),
        learner: LearnerServiceClient::new(ch),
        stop,
        server,
        _dir: dir,
    }
}

async fn add(s: &mut Server, name: &str, kind: Kind) -> v1::Player {
    s.users
        .add_player(authed(
            v1::AddPlayerRequest {
                name: name.into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind { kind: Some(kind) }),
                checkpoint: vec![],
            },
            "a",
        ))
        .await
        .unwrap()
        .into_inner()
}

async fn register(s: &mut Server, cores: u32) -> String {
    s.worker
        .register(authed(
            v1::RegisterRequest {
                hostname: "test".into(),
                cores,
                arena_version: "arena-test".into(),
            },
            "w",
        ))
        .await
        .unwrap()
        .into_inner()
        .worker_id
}

async fn lease(s: &mut Server, worker_id: &str, n: u32) -> Vec<v1::MatchSpec> {
    s.worker
        .lease_matches(authed(
            v1::LeaseRequest {
                worker_id: worker_id.into(),
                max_matches: n,
            },
            "w",
        ))
        .await
        .unwrap()
        .into_inner()
        .matches
}

/// Counts for a job of `serves` serves: one let, and `valid` valid returns.
fn counts(serves: u32, valid: u64) -> v1::EvalCounts {
    let n = u64::from(serves) - 1;
    v1::EvalCounts {
        serves: n,
        lets: 1,
        contact: valid + 1,
        hit_at_0_12: valid + 1,
        hit_at_0_05: valid,
        valid_returns: valid,
        net_cleared: valid,
        landed: valid,
        landing_error_sum_m: 0.25 * valid as f64,
        falls: 0,
        failures: [("missed".to_string(), n - valid)].into(),
    }
}

fn report_eval(
    worker_id: &str,
    m: &v1::MatchSpec,
    c: Option<v1::EvalCounts>,
) -> v1::ReportResultRequest {
    v1::ReportResultRequest {
        worker_id: worker_id.into(),
        match_id: m.match_id.clone(),
        lease_id: m.lease_id.clone(),
        arena_version: "arena-test".into(),
        config_hash: m.config_hash.clone(),
        eval_counts: c,
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn an_evaluation_runs_as_jobs_and_sums_their_counts_once() {
    let mut s = start(|c| c.scheduler.enabled = false).await;
    let p = add(
        &mut s,
        "planner",
        Kind::Planner(v1::PlannerParams {
            skill_noise: 0.0,
            ..Default::default()
        }),
    )
    .await;
    let mut events = s
        .users
        .watch_events(v1::WatchEventsRequest {})
        .await
        .unwrap()
        .into_inner();
    let req = |condition: &str, serves: u32| v1::EvaluateRequest {
        player_id: p.player_id.clone(),
        version: 0,
        condition: condition.into(),
        serves,
        seed: 7,
    };
    // Admin only; unknown conditions, players and versions are refused with their reason.
    let e = s
        .users
        .evaluate(authed(req("original", 120), "w"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::PermissionDenied);
    let e = s
        .users
        .evaluate(authed(req("gentle", 120), "a"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(
        e.message().contains("narrowed, original"),
        "{}",
        e.message()
    );
    let mut bad = req("original", 120);
    bad.version = 9;
    let e = s.users.evaluate(authed(bad, "a")).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let e = s
        .users
        .evaluate(authed(req("original", 200_000), "a"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);

    // 120 serves: jobs of 50, 50 and 20 serves, seeds 7, 8, 9, the condition's config.
    let ev = s
        .users
        .evaluate(authed(req("narrowed", 120), "a"))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        (ev.status.as_str(), ev.jobs_total, ev.version),
        ("running", 3, 1)
    );
    assert_eq!(ev.config_hash, "h-narrowed");
    let w = register(&mut s, 2).await;
    let jobs = lease(&mut s, &w, 8).await;
    assert_eq!(jobs.len(), 3);
    let serves: Vec<u32> = jobs
        .iter()
        .map(|j| j.eval.as_ref().unwrap().serves)
        .collect();
    assert_eq!(serves, [50, 50, 20]);
    assert_eq!(jobs.iter().map(|j| j.seed).collect::<Vec<_>>(), [7, 8, 9]);
    for j in &jobs {
        assert_eq!(j.config_hash, "h-narrowed");
        assert_eq!(j.eval.as_ref().unwrap().condition, "narrowed");
        assert!(
            j.sides
                .iter()
                .all(|x| x.player_id == p.player_id && x.version == 1)
        );
    }
    // A score instead of counts, counts that do not add up to the job's serves, and counts
    // for a match that is not a job are refused; nothing is stored.
    let mut scored = report_eval(&w, &jobs[0], None);
    scored.score = vec![11, 3];
    let e = s
        .worker
        .report_result(authed(scored, "w"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    let e = s
        .worker
        .report_result(authed(report_eval(&w, &jobs[0], Some(counts(49, 10))), "w"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    let mut lying = counts(50, 10);
    lying.valid_returns = 60;
    let e = s
        .worker
        .report_result(authed(report_eval(&w, &jobs[0], Some(lying)), "w"))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);

    // Two jobs reported, the first twice: counted once.
    for (j, valid) in [(&jobs[0], 30), (&jobs[0], 30), (&jobs[1], 20)] {
        s.worker
            .report_result(authed(report_eval(&w, j, Some(counts(50, valid))), "w"))
            .await
            .unwrap();
    }
    let half = s
        .users
        .get_evaluation(v1::GetEvaluationRequest {
            evaluation_id: ev.evaluation_id.clone(),
        })
        .await
        .unwrap()
        .into_inner();
    assert_eq!((half.status.as_str(), half.jobs_done), ("running", 2));
    assert_eq!(half.counts.as_ref().unwrap().valid_returns, 50);
    s.worker
        .report_result(authed(report_eval(&w, &jobs[2], Some(counts(20, 9))), "w"))
        .await
        .unwrap();
    let done = loop {
        if let Some(Event::EvaluationFinished(e)) = events.message().await.unwrap().unwrap().event {
            break e;
        }
    };
    assert_eq!((done.status.as_str(), done.jobs_done), ("done", 3));
    let c = done.counts.as_ref().unwrap();
    assert_eq!((c.serves, c.lets, c.valid_returns), (117, 3, 59));
    assert_eq!(c.failures["missed"], 117 - 59);
    let valid = done
        .rates
        .iter()
        .find(|r| r.metric == "valid_return")
        .unwrap();
    assert!((valid.rate - 59.0 / 117.0).abs() < 1e-12);
    assert!(valid.lo95 < valid.rate && valid.rate < valid.hi95);
    assert!((done.landing_error_m - 0.25).abs() < 1e-12);
    assert!(done.finished_ms >= done.created_ms);

    // Listed per player version; evaluations are neither matches nor ratings.
    let mut users = s.users.clone();
    let mut of_version = async |version: u32| {
        let r = v1::ListEvaluationsRequest {
            player_id: p.player_id.clone(),
            version,
            ..Default::default()
        };
        users
            .list_evaluations(r)
            .await
            .unwrap()
            .into_inner()
            .evaluations
    };
    let listed = of_version(1).await;
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0], done);
    assert!(of_version(2).await.is_empty());
    let ms = s
        .users
        .list_matches(v1::ListMatchesRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(ms.matches.is_empty());
    let rs = s
        .users
        .get_ratings(v1::GetRatingsRequest::default())
        .await
        .unwrap()
        .into_inner();
    assert!(rs.ratings.is_empty());
    let _ = s.stop.send(());
    s.server.await.unwrap().unwrap();
}

/// Publishes checkpoint bytes as the learner's next version.
async fn publish(s: &mut Server, learner_id: &str, bytes: &[u8]) -> v1::PlayerVersion {
    s.learner
        .publish_version(authed(
            tokio_stream::iter([v1::PublishChunk {
                learner_id: learner_id.into(),
                checkpoint_sha256: storage::Sha256::of(bytes).into(),
                data: bytes.to_vec(),
            }]),
            "l",
        ))
        .await
        .unwrap()
        .into_inner()
}

/// Plays the worker until the test decides: every leased game is won by the side whose
/// version `wins` prefers. Returns the decision event.
async fn play_until_decided(
    s: &mut Server,
    w: &str,
    events: &mut tonic::Streaming<v1::LeagueEvent>,
    wins: impl Fn(u32, u32) -> bool,
) -> v1::Promotion {
    for _ in 0..2_000 {
        for m in lease(s, w, 8).await {
            let a_wins = wins(m.sides[0].version, m.sides[1].version);
            let r = v1::ReportResultRequest {
                worker_id: w.into(),
                match_id: m.match_id.clone(),
                lease_id: m.lease_id.clone(),
                score: if a_wins { vec![11, 4] } else { vec![4, 11] },
                winner: u32::from(!a_wins),
                events: Some(v1::EventsSummary {
                    events_sha256: "0".repeat(64),
                    ..Default::default()
                }),
                sim_duration_s: 30.0,
                arena_version: "arena-test".into(),
                config_hash: m.config_hash.clone(),
                eval_counts: None,
                failure: String::new(),
            };
            s.worker.report_result(authed(r, "w")).await.unwrap();
        }
        while let Ok(Ok(Some(ev))) =
            tokio::time::timeout(Duration::from_millis(5), events.message()).await
        {
            if let Some(Event::PromotionDecided(p)) = ev.event {
                return p;
            }
        }
    }
    panic!("no promotion decision");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_published_version_replaces_the_followed_one_only_when_the_sprt_accepts_it() {
    let mut s = start(|c| {
        c.scheduler.tick_ms = 20;
        c.promotion.elo1 = 100.0;
        c.promotion.pairs_max = 60;
    })
    .await;
    let p = add(
        &mut s,
        "student",
        Kind::Planner(v1::PlannerParams {
            skill_noise: 0.0,
            ..Default::default()
        }),
    )
    .await;
    let w = register(&mut s, 4).await;
    let mut events = s
        .users
        .watch_events(v1::WatchEventsRequest {})
        .await
        .unwrap()
        .into_inner();
    let att = s
        .learner
        .attach(authed(
            v1::AttachRequest {
                player_id: p.player_id.clone(),
            },
            "l",
        ))
        .await
        .unwrap()
        .into_inner();
    let player = |s: &mut Server| {
        let mut users = s.users.clone();
        async move {
            users
                .list_players(v1::ListPlayersRequest::default())
                .await
                .unwrap()
                .into_inner()
                .players
                .remove(0)
        }
    };
    // Version 2 is published but the league keeps following version 1 while it is tested.
    let v2 = publish(&mut s, &att.learner_id, b"weights v2").await;
    assert_eq!(v2.version, 2);
    let now = player(&mut s).await;
    assert_eq!((now.current_version, now.latest_version), (1, 2));
    // Version 2 wins every game: H1, and it becomes current.
    let decided = play_until_decided(&mut s, &w, &mut events, |a, b| a > b).await;
    assert_eq!(decided.status, "promoted");
    assert_eq!(
        (decided.candidate_version, decided.incumbent_version),
        (2, 1)
    );
    assert!(decided.llr >= decided.llr_upper);
    assert_eq!(decided.pentanomial[4], u64::from(decided.pairs));
    assert_eq!(player(&mut s).await.current_version, 2);

    // Version 3 loses every game: H0; version 2 stays current, version 3 stays in the pool.
    let v3 = publish(&mut s, &att.learner_id, b"weights v3").await;
    assert_eq!(v3.version, 3);
    let decided = play_until_decided(&mut s, &w, &mut events, |a, b| a < b).await;
    assert_eq!(decided.status, "rejected");
    assert_eq!(
        (decided.candidate_version, decided.incumbent_version),
        (3, 2)
    );
    assert!(decided.llr <= decided.llr_lower);
    assert_eq!(decided.pentanomial[0], u64::from(decided.pairs));
    let now = player(&mut s).await;
    assert_eq!((now.current_version, now.latest_version), (2, 3));
    let tests = s
        .users
        .list_promotions(v1::ListPromotionsRequest {
            player_id: p.player_id.clone(),
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .promotions;
    let st: Vec<&str> = tests.iter().map(|t| t.status.as_str()).collect();
    assert_eq!(st, ["rejected", "promoted"]);
    let _ = s.stop.send(());
    s.server.await.unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread")]
async fn every_version_of_a_policy_plays_the_checkpoint_it_published() {
    let mut s = start(|c| c.scheduler.tick_ms = 20).await;
    let v1_bytes = b"weights v1".to_vec();
    let v1_sha: String = storage::Sha256::of(&v1_bytes).into();
    let p = s
        .users
        .add_player(authed(
            v1::AddPlayerRequest {
                name: "student".into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind {
                    kind: Some(Kind::Policy(v1::PolicyParams {
                        checkpoint_sha256: v1_sha.clone(),
                    })),
                }),
                checkpoint: v1_bytes,
            },
            "a",
        ))
        .await
        .unwrap()
        .into_inner();
    let w = register(&mut s, 4).await;
    let att = s
        .learner
        .attach(authed(
            v1::AttachRequest {
                player_id: p.player_id.clone(),
            },
            "l",
        ))
        .await
        .unwrap()
        .into_inner();
    let v2 = publish(&mut s, &att.learner_id, b"weights v2").await;
    let sha_of = |version: u32| {
        if version == 1 {
            v1_sha.clone()
        } else {
            v2.checkpoint_sha256.clone()
        }
    };
    // The promotion test of version 2 against version 1 plays both: each side's kind names
    // its own version's checkpoint, in the lease and in the match the API lists.
    let mut seen = std::collections::BTreeSet::new();
    for _ in 0..500 {
        for m in lease(&mut s, &w, 8).await {
            for side in &m.sides {
                let Some(Kind::Policy(k)) = side.kind.as_ref().and_then(|k| k.kind.as_ref()) else {
                    panic!("a policy side without a policy kind: {side:?}");
                };
                assert_eq!(k.checkpoint_sha256, sha_of(side.version), "{side:?}");
                seen.insert(side.version);
            }
            let listed = s
                .users
                .get_match(v1::GetMatchRequest {
                    match_id: m.match_id.clone(),
                })
                .await
                .unwrap()
                .into_inner();
            assert_eq!(listed.sides, m.sides);
        }
        if seen.len() == 2 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert_eq!(seen, [1, 2].into(), "both versions were leased");
    let _ = s.stop.send(());
    s.server.await.unwrap().unwrap();
}
