//! A restarted coordinator schedules at once: its match ids and seeds are not the ones it drew
//! before the restart.

use std::collections::HashSet;

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use storage::{NewPlayer, Store};

async fn league_on(db: &std::path::Path) -> std::sync::Arc<League> {
    let store = Store::open(db).await.unwrap();
    let cfg = LeagueConfig::with_tokens(db.to_path_buf(), "w", "l", "a");
    let arena = ArenaSpec {
        version: "v".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    League::new(store, cfg, arena)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_restarted_scheduler_issues_new_ids_and_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let league = league_on(&db).await;
    for n in ["p0", "p1", "p2"] {
        let p = NewPlayer {
            player_id: n.into(),
            name: n.into(),
            role: storage::PlayerRole::Main,
            kind_json: r#"{"kind":"idle"}"#.into(),
            checkpoint_sha256: None,
        };
        league.store.add_player(&p, 1).await.unwrap();
    }
    league
        .store
        .upsert_worker(&"w".into(), "h", 4, "v", 1)
        .await
        .unwrap();
    let seed = league.cfg.scheduler.seed;
    let mut before = Vec::new();
    let mut rng = league::scheduler::scheduler_rng(seed, 0);
    for m in league::scheduler::plan(&league, &mut rng, 50)
        .await
        .unwrap()
    {
        league.store.insert_match(&m, 2).await.unwrap();
        before.push(m);
    }
    assert_eq!(before.len(), 50);
    league.store.close().await;
    drop(league);

    // The restart: a new process on the same file, its scheduler seeded as `scheduler::run` does.
    let league = league_on(&db).await;
    let c = league.store.status(0).await.unwrap();
    let stored = c.pending + c.leased + c.done + c.failed;
    assert_eq!(stored, 50);
    let mut rng = league::scheduler::scheduler_rng(seed, stored);
    let after = league::scheduler::plan(&league, &mut rng, 50)
        .await
        .unwrap();
    assert_eq!(after.len(), 50);
    for m in &after {
        league
            .store
            .insert_match(m, 3)
            .await
            .unwrap_or_else(|e| panic!("{}: {e}", m.match_id));
    }
    let ids: HashSet<&str> = before.iter().map(|m| m.match_id.as_str()).collect();
    assert!(after.iter().all(|m| !ids.contains(m.match_id.as_str())));
    let seeds: HashSet<u64> = before.iter().map(|m| m.seed).collect();
    let repeated = after.iter().filter(|m| seeds.contains(&m.seed)).count();
    assert_eq!(repeated, 0, "match seeds drawn again after the restart");
    // A fresh store still starts from the config's seed: a league run from scratch reproduces.
    let mut a = league::scheduler::scheduler_rng(seed, 0);
    let mut b = league::scheduler::scheduler_rng(seed, 0);
    assert_eq!(
        rand::Rng::random::<u64>(&mut a),
        rand::Rng::random::<u64>(&mut b)
    );
}
