//! A coordinator down longer than both a lease's life and the workers' report retry window,
//! with two workers playing through it, one of them killed while its finished result waits in
//! its outbox and started again once the coordinator is back. Afterwards, from the database and
//! the workers' outboxes: no match was played twice (every finished match has one attempt),
//! every result finished during the outage is stored under the lease it was played on, and the
//! outboxes are empty.
//!
//! `OUTAGE_S` sets the outage (15 s in CI; `OUTAGE_S=45` and `OUTAGE_S=300 cargo test --release
//! -p integration-tests --test outage -- --nocapture` give the figures in docs/results/faults.md).

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use common::*;
use prost::Message;
use proto::v1;

/// Leases live 6 s without a heartbeat: far shorter than the outage.
const LEASES: &str = "[leases]\nlease_duration_ms = 6000\nheartbeat_interval_ms = 2000\n\
                      worker_silent_ms = 6000\n";

/// The (match, lease) of every report waiting in an outbox folder.
fn outbox(dir: &Path) -> BTreeMap<String, String> {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().extension().is_some_and(|x| x == "report"))
        .filter_map(|e| {
            let r =
                v1::ReportResultRequest::decode(std::fs::read(e.path()).ok()?.as_slice()).ok()?;
            Some((r.match_id, r.lease_id))
        })
        .collect()
}

/// The league's status; None while the coordinator does not answer the call.
async fn status(url: &str) -> Option<v1::LeagueStatus> {
    Some(
        client(url)
            .await
            .get_status(v1::GetStatusRequest {})
            .await
            .ok()?
            .into_inner(),
    )
}

/// A worker whose outbox is `outbox-NAME` in `dir` (what `Worker::start` gives it).
fn worker(url: &str, name: &str, dir: &Path, run: u32) -> Worker {
    let log = dir.join(format!("{name}-{run}.log"));
    Worker::start(url, name, 1, &[], &log)
}

#[tokio::test(flavor = "multi_thread")]
async fn an_outage_longer_than_leases_and_retries_loses_no_result_and_replays_no_match() {
    let outage_s: u64 = std::env::var("OUTAGE_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(15);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let db = d.join("l.sqlite");
    let arena = arena_config(3);
    let mut coord = Coordinator::start(d, &db, &arena, LEASES);
    let url = coord.url.clone();
    let listen = url.trim_start_matches("http://").to_string();
    let mut c = client(&url).await;
    add(&mut c, "p1", "main", planner(0.0)).await;
    add(&mut c, "p2", "main", planner(0.02)).await;
    let _w1 = worker(&url, "w1", d, 0);
    let mut w2 = worker(&url, "w2", d, 0);
    wait_for(Duration::from_secs(120), "matches under way", || async {
        let s = status(&url).await?;
        (s.matches_done >= 2 && s.leases_active >= 2).then_some(())
    })
    .await;
    // Down while both hold leases.
    coord.kill();
    let down = Instant::now();
    // Wait until w2 has a finished result it cannot report, then kill it mid-report.
    let ob2 = d.join("outbox-w2");
    let waiting = loop {
        let w = outbox(&ob2);
        if !w.is_empty() || down.elapsed() > Duration::from_secs(outage_s.saturating_sub(2)) {
            break w;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    w2.kill();
    let remaining = Duration::from_secs(outage_s).saturating_sub(down.elapsed());
    std::thread::sleep(remaining);
    let waiting_w1 = outbox(&d.join("outbox-w1"));
    eprintln!("outage {outage_s} s: waiting in the outboxes, w1 {waiting_w1:?}, w2 {waiting:?}");
    coord = Coordinator::start_at(d, &db, &arena, LEASES, &listen);
    let _w2 = worker(&url, "w2", d, 1);
    // Play goes on past the outage.
    let back = Instant::now();
    wait_for(
        Duration::from_secs(120),
        "results after the outage",
        || async {
            let s = status(&url).await?;
            (back.elapsed() > Duration::from_secs(8) && s.matches_done >= 6).then_some(())
        },
    )
    .await;
    drop(_w1);
    drop(_w2);
    coord.stop();
    let store = storage::Store::open(&db).await.unwrap();
    let all = store.list_matches(None, None, 10_000).await.unwrap();
    let replayed: Vec<_> = all
        .iter()
        .filter(|m| m.status == storage::MatchStatus::Done && m.attempts > 1)
        .map(|m| (m.spec.match_id.to_string(), m.attempts))
        .collect();
    let done = all
        .iter()
        .filter(|m| m.status == storage::MatchStatus::Done)
        .count();
    let mut lost = Vec::new();
    // Stored, from the one lease it was ever given (the one in the outbox file).
    for m in waiting.keys().chain(waiting_w1.keys()) {
        let row = store.get_match(&m.as_str().into()).await.unwrap();
        if row.status != storage::MatchStatus::Done || row.attempts != 1 {
            lost.push((m.clone(), row.status, row.attempts));
        }
    }
    eprintln!(
        "after a {outage_s} s outage: {done} matches done, played twice {replayed:?}, \
         outbox results not stored {lost:?}"
    );
    assert!(replayed.is_empty(), "matches played twice: {replayed:?}");
    assert!(
        !waiting.is_empty(),
        "w2 finished no match during the outage"
    );
    assert!(lost.is_empty(), "finished results lost: {lost:?}");
    for w in ["w1", "w2"] {
        let left = outbox(&d.join(format!("outbox-{w}")));
        assert!(left.is_empty(), "{w}'s outbox still holds {left:?}");
    }
    store.close().await;
}
