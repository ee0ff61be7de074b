//! A coordinator whose disk fills while a worker process plays: writes that need space fail as
//! on a full disk (SQLite's page cap, the same `SQLITE_FULL`), health turns NOT_SERVING, the
//! worker's results are refused with RESOURCE_EXHAUSTED, and the worker keeps retrying them
//! and registering again with backoff instead of exiting (before, an INTERNAL from the store
//! ended the worker). Once space is freed the coordinator serves again by itself, the worker's
//! results are accepted, and every match is stored exactly once.

mod common;

use std::time::{Duration, Instant};

use common::*;
use league::config::LeagueConfig;
use proto::v1::league_service_client::LeagueServiceClient;
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

const MATCHES: usize = 30;

async fn health(h: &HealthClient<tonic::transport::Channel>) -> ServingStatus {
    h.clone()
        .check(HealthCheckRequest {
            service: "tt.league.v1.WorkerService".into(),
        })
        .await
        .map(|r| r.into_inner().status())
        .unwrap_or(ServingStatus::Unknown)
}

async fn matches_done(c: &LeagueServiceClient<tonic::transport::Channel>) -> u64 {
    c.clone()
        .get_status(proto::v1::GetStatusRequest {})
        .await
        .map(|r| r.into_inner().matches_done)
        .unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_full_disk_stalls_the_league_and_a_worker_rides_it_out() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let arena = arena_config(1);
    let store = storage::Store::open(&db).await.unwrap();
    let mut cfg = LeagueConfig::with_tokens(&db, WORKER, LEARNER, ADMIN);
    cfg.scheduler.enabled = false;
    cfg.leases.lease_duration_ms = 2_000;
    cfg.leases.heartbeat_interval_ms = 500;
    cfg.leases.worker_silent_ms = 2_000;
    cfg.leases.attempts_max = 20;
    let served = InProcess::start(store.clone(), cfg, league_cli::spec_of(&arena)).await;
    let url = served.url();
    let mut c = client(&url).await;
    let h = HealthClient::new(
        tonic::transport::Endpoint::from_shared(url.clone())
            .unwrap()
            .connect()
            .await
            .unwrap(),
    );
    let a = add(&mut c, "planner-a", "main", planner(0.0)).await;
    let b = add(&mut c, "planner-b", "main", planner(0.5)).await;
    for i in 0..MATCHES {
        store
            .insert_match(
                &queued(
                    &format!("m{i}"),
                    &a.player_id,
                    &b.player_id,
                    20 + i as u64,
                    &arena,
                ),
                1,
            )
            .await
            .unwrap();
    }
    let log = dir.path().join("worker.log");
    let mut worker = Worker::start(&url, "on-a-full-disk", 1, &[], &log);
    match_when(&c, "m0", "done", MINUTES).await;

    // The disk fills: a cap of one page is raised by SQLite to the file's size today
    // (`max_page_count` is never below it), and filler rows take the free space left: long
    // ones until one does not fit, then short ones.
    store.set_page_count_max(Some(1)).await.unwrap();
    let mut filled = 0;
    for pad in [100, 0] {
        loop {
            assert!(filled < 20_000, "the cap never filled");
            let r = c
                .add_player(authed(
                    proto::v1::AddPlayerRequest {
                        name: format!("f{filled}{}", "x".repeat(pad)),
                        role: "main".into(),
                        kind: Some(planner(0.0)),
                        checkpoint: vec![],
                    },
                    ADMIN,
                ))
                .await;
            if let Err(e) = r {
                assert_ne!(e.code(), tonic::Code::InvalidArgument, "{e:?}");
                break;
            }
            filled += 1;
        }
    }
    let full_at = Instant::now();
    wait_for(MINUTES, "health NOT_SERVING", || {
        let h = h.clone();
        async move { (health(&h).await == ServingStatus::NotServing).then_some(()) }
    })
    .await;
    // Full until the worker has given up on a result (RESOURCE_EXHAUSTED after every retry)
    // and registered again, twice: it keeps trying.
    loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if text.contains("database is full") && text.matches("registering again").count() >= 2 {
            break;
        }
        assert!(
            worker.child.try_wait().unwrap().is_none(),
            "the worker exited on the full disk; see {}",
            log.display()
        );
        assert!(
            full_at.elapsed() < MINUTES,
            "the worker never registered again"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tokio::time::sleep(Duration::from_secs(2)).await;
    assert!(
        worker.child.try_wait().unwrap().is_none(),
        "the worker exited on a full disk; see {}",
        log.display()
    );
    let done_when_full = matches_done(&c).await;
    assert!(
        done_when_full < MATCHES as u64,
        "every match was stored on the full disk"
    );

    // Space is freed: the coordinator serves again by itself and the worker's results land.
    store.set_page_count_max(None).await.unwrap();
    let freed = Instant::now();
    wait_for(MINUTES, "health SERVING", || {
        let h = h.clone();
        async move { (health(&h).await == ServingStatus::Serving).then_some(()) }
    })
    .await;
    let serving_after = freed.elapsed();
    wait_for(MINUTES, "a result after space was freed", || {
        let c = c.clone();
        async move { (matches_done(&c).await > done_when_full).then_some(()) }
    })
    .await;
    let result_after = freed.elapsed();
    for i in 0..MATCHES {
        match_when(&c, &format!("m{i}"), "done", MINUTES).await;
    }
    assert!(
        worker.child.try_wait().unwrap().is_none(),
        "the worker exited; see {}",
        log.display()
    );
    played_exactly(&store, &[&a, &b], MATCHES as u32).await;
    println!(
        "full for {:.1} s ({filled} filler rows); after space was freed: health SERVING in {} ms, \
         the next result in {} ms; {MATCHES} matches stored once, the worker alive",
        (freed - full_at).as_secs_f64(),
        serving_after.as_millis(),
        result_after.as_millis()
    );
    assert!(worker.stop().success());
    served.stop().await;
}
