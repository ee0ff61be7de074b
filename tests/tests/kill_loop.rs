//! Kill loops: a coordinator SIGKILLed again and again while two workers play (one of them
//! SIGKILLed too, now and then, and started again), each time restarted on its database at the
//! same address. Afterwards, from the database and the workers' logs:
//!
//! - every result a worker was told was stored (its log's `reported` line) is stored once, with
//!   that score;
//! - every version's Elo equals a recomputation from the rated results in the order they were
//!   applied (each history row too), and each side of each rated match has one history row;
//! - no match stays leased once the workers are gone and the leases have run out;
//! - after every restart the league schedules and accepts results again (the time to the first
//!   result after each restart is printed).
//!
//! - no match was played to its end twice (each match id has at most one `played` line in all
//!   the workers' logs): a result finished before a kill reaches the league from its worker's
//!   outbox instead of being played again.
//!
//! `KILL_LOOPS` sets the number of coordinator kills (20 by default; `-- --nocapture` prints the
//! figures).

mod common;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::time::{Duration, Instant};

use common::*;
use proto::v1;
use rand::{Rng, SeedableRng};

const LEASE_MS: u64 = 2_000;

/// `(match id, score)` of every `reported` line in a worker's log.
fn acknowledged(log: &Path) -> Vec<(String, [u32; 2])> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .filter_map(|l| {
            let rest = l.split_once("reported match_id=")?.1;
            let (id, rest) = rest.split_once(' ')?;
            let score = rest.split_once("result=score [")?.1.split_once(']')?.0;
            let (a, b) = score.split_once(", ")?;
            Some((id.to_string(), [a.parse().ok()?, b.parse().ok()?]))
        })
        .collect()
}

async fn matches_done(url: &str) -> Option<u64> {
    let mut c = v1::league_service_client::LeagueServiceClient::connect(url.to_string())
        .await
        .ok()?;
    Some(
        c.get_status(v1::GetStatusRequest {})
            .await
            .ok()?
            .into_inner()
            .matches_done,
    )
}

#[tokio::test(flavor = "multi_thread")]
async fn results_and_ratings_survive_a_coordinator_killed_again_and_again() {
    let kills: usize = std::env::var("KILL_LOOPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let arena = arena_config(3);
    let addr = free_addr();
    let extra = format!(
        "[leases]\nlease_duration_ms = {LEASE_MS}\nheartbeat_interval_ms = 500\n\
         worker_silent_ms = 2000\n[scheduler]\ntick_ms = 100\n"
    );
    let mut coord = Coordinator::start_at(dir.path(), &db, &arena, &extra, &addr);
    let url = coord.url.clone();
    let mut c = client(&url).await;
    add(&mut c, "planner", "anchor", planner(0.0)).await;
    add(&mut c, "planner-noisy", "main", planner(0.5)).await;
    add(&mut c, "idle", "main", idle()).await;
    add(&mut c, "tracker", "main", tracker()).await;
    let log = |name: &str, n: usize| dir.path().join(format!("{name}-{n}.log"));
    let mut logs = vec![log("a", 0), log("b", 0)];
    let mut a = Worker::start(&url, "a", 1, &[], &logs[0]);
    let mut b = Worker::start(&url, "b", 1, &[], &logs[1]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let mut recoveries = Vec::new();
    let started = Instant::now();
    for k in 0..kills {
        // Kill mid-play: the writer may be inside a group commit.
        tokio::time::sleep(Duration::from_millis(rng.random_range(300..1_500))).await;
        coord.kill();
        if rng.random_bool(0.3) {
            a.kill();
            logs.push(log("a", k + 1));
            a = Worker::start(&url, "a", 1, &[], logs.last().unwrap());
        }
        let before = {
            let store = storage::Store::open(&db).await.unwrap();
            let s = store.status(0).await.unwrap();
            store.close().await;
            s.done
        };
        let t = Instant::now();
        coord = Coordinator::start_at(dir.path(), &db, &arena, &extra, &addr);
        wait_for(
            Duration::from_secs(120),
            "a result after the restart",
            || {
                let url = url.clone();
                async move { (matches_done(&url).await? > before).then_some(()) }
            },
        )
        .await;
        recoveries.push(t.elapsed().as_secs_f64());
    }
    // Quiet: the workers finish what they hold and leave; then the leases they may have left
    // behind (a killed worker's) run out.
    a.stop();
    b.stop();
    let mut c = client(&url).await;
    tokio::time::sleep(Duration::from_millis(2 * LEASE_MS + 500)).await;
    let status = c
        .get_status(v1::GetStatusRequest {})
        .await
        .unwrap()
        .into_inner();
    coord.stop();

    let store = storage::Store::open(&db).await.unwrap();
    // No match stays leased.
    assert_eq!(status.leases_active, 0, "{status:?}");
    // Every acknowledged result is stored, with its score.
    let mut acked = 0;
    for l in &logs {
        for (id, score) in acknowledged(l) {
            let (st, stored) = store.match_status(&id.as_str().into()).await.unwrap();
            assert_eq!((st.as_str(), stored), ("done", Some(score)), "{id}");
            acked += 1;
        }
    }
    // No match was played to its end twice.
    let mut played: BTreeMap<String, usize> = BTreeMap::new();
    for l in &logs {
        let text = std::fs::read_to_string(l).unwrap_or_default();
        for line in text
            .lines()
            .filter(|l| l.contains("played; the report is in the outbox"))
        {
            if let Some(id) = line
                .split_once("match_id=")
                .and_then(|(_, r)| r.split_whitespace().next())
            {
                *played.entry(id.to_string()).or_default() += 1;
            }
        }
    }
    let twice: Vec<_> = played.iter().filter(|(_, n)| **n > 1).collect();
    assert!(!played.is_empty(), "no played lines in the logs");
    assert!(
        twice.is_empty(),
        "matches played to their end twice: {twice:?}"
    );
    // Elo from the rated results in the order they were applied.
    let rated = store.rated_results().await.unwrap();
    let players = store.list_players().await.unwrap();
    let anchor: HashMap<&str, bool> = players
        .iter()
        .map(|p| (p.player_id.as_str(), p.role == storage::PlayerRole::Anchor))
        .collect();
    let mut elo: BTreeMap<storage::PlayerVersion, f64> = BTreeMap::new();
    let k = league::config::LeagueConfig::default().ratings.elo_k;
    let mut history_rows = 0;
    for r in &rated {
        let cur = [
            *elo.entry(r.a.clone()).or_insert(1000.0),
            *elo.entry(r.b.clone()).or_insert(1000.0),
        ];
        let anchors = [anchor[r.a.player.as_str()], anchor[r.b.player.as_str()]];
        let new = league::ratings::elo_update(cur, anchors, r.winner, k);
        elo.insert(r.a.clone(), new[0]);
        elo.insert(r.b.clone(), new[1]);
        assert_eq!(
            r.elo_after.len(),
            2,
            "{}: one history row per side",
            r.match_id
        );
        for (got, want) in r.elo_after.iter().zip(new) {
            assert!((got - want).abs() < 1e-6, "{}: {got} vs {want}", r.match_id);
        }
        history_rows += 2;
    }
    let ratings = store.list_ratings().await.unwrap();
    let mut games = 0;
    for r in &ratings {
        let want = elo.get(&r.player_version()).copied().unwrap_or(1000.0);
        assert!(
            (r.elo - want).abs() < 1e-6,
            "{} v{}: {} vs {want}",
            r.name,
            r.version,
            r.elo
        );
        games += r.record[0];
    }
    assert_eq!(
        games as usize,
        2 * rated.len(),
        "each rated match counted once per side"
    );
    let done = store.status(0).await.unwrap().done;
    recoveries.sort_by(|x, y| x.total_cmp(y));
    let median = recoveries.get(recoveries.len() / 2).copied().unwrap_or(0.0);
    eprintln!(
        "kill loop: {kills} coordinator kills in {:.0} s, {} worker restarts; {done} matches done, \
         {acked} acknowledged results all stored once, {} played to the end, none twice, {} rated \
         ({history_rows} history rows) and every Elo recomputed; first result after a restart: median {median:.2} s, max {:.2} s",
        started.elapsed().as_secs_f64(),
        logs.len() - 2,
        played.len(),
        rated.len(),
        recoveries.last().copied().unwrap_or(0.0),
    );
    assert!(acked > 0 && rated.len() as u64 <= done);
}
