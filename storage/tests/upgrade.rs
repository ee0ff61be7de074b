//! A league file made by an older schema opens with today's store: the missing migrations run
//! and nothing stored before is lost.

use std::path::Path;
use storage::MatchStatus;

use sqlx::sqlite::{SqliteConnectOptions, SqlitePoolOptions};

/// The migrations up to and including `last` (by file name), copied into `dir`.
fn migrations_until(dir: &Path, last: &str) {
    let src = manifest_dir().join("migrations");
    let mut names: Vec<String> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    std::fs::create_dir_all(dir).unwrap();
    for n in names.into_iter().filter(|n| n.as_str() <= last) {
        std::fs::copy(src.join(&n), dir.join(&n)).unwrap();
    }
}

#[tokio::test]
async fn a_league_of_the_first_schemas_upgrades_and_keeps_its_rows() {
    let tmp = tempfile::tempdir().unwrap();
    let db = tmp.path().join("league.sqlite");
    // The league as the third migration left it, with a player, a version, a finished match and
    // its ratings written in that schema's columns.
    let old = tmp.path().join("old");
    migrations_until(&old, "0003_queue_order.sql");
    let pool = SqlitePoolOptions::new()
        .max_connections(1)
        .connect_with(
            SqliteConnectOptions::new()
                .filename(&db)
                .create_if_missing(true),
        )
        .await
        .unwrap();
    sqlx::migrate::Migrator::new(old.as_path())
        .await
        .unwrap()
        .run(&pool)
        .await
        .unwrap();
    for sql in [
        "INSERT INTO players (player_id, name, role, kind_json, created_ms) \
         VALUES ('p-old', 'veteran', 'anchor', '{\"kind\":\"planner\",\"skill_noise\":0.0}', 1)",
        "INSERT INTO versions (player_id, version, created_ms) VALUES ('p-old', 1, 1)",
        "INSERT INTO ratings (player_id, version, elo, games, wins, losses, points_won, \
         points_lost) VALUES ('p-old', 1, 1012.5, 3, 2, 1, 30, 21)",
        "INSERT INTO matches (match_id, player_a, version_a, player_b, version_b, seed, \
         arena_version, config_hash, config_toml, code_revision, status, score_a, score_b, \
         winner, events_json, events_sha256, created_ms, finished_ms) VALUES ('m-old', 'p-old', \
         1, 'p-old', 1, 7, 'arena-old', 'h', '', 'r', 'done', 11, 9, 0, '{}', \
         'eeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeeee', 2, 3)",
        "INSERT INTO matches (match_id, player_a, version_a, player_b, version_b, seed, \
         arena_version, config_hash, config_toml, code_revision, status, created_ms) VALUES \
         ('m-queued', 'p-old', 1, 'p-old', 1, 8, 'arena-old', 'h', '', 'r', 'pending', 4)",
    ] {
        sqlx::query(sql).execute(&pool).await.unwrap();
    }
    pool.close().await;

    // Today's store migrates it and reads every row back.
    let store = storage::Store::open(&db).await.unwrap();
    let players = store.list_players().await.unwrap();
    assert_eq!(players.len(), 1);
    assert_eq!(
        (players[0].player_id.as_str(), players[0].name.as_str()),
        ("p-old", "veteran")
    );
    let ratings = store.list_ratings().await.unwrap();
    assert_eq!(ratings.len(), 1);
    assert_eq!(ratings[0].elo, 1012.5);
    let done = store.get_match(&"m-old".into()).await.unwrap();
    assert_eq!((done.status.as_str(), done.score), ("done", Some([11, 9])));
    let queued = store.get_match(&"m-queued".into()).await.unwrap();
    assert_eq!(queued.status, MatchStatus::Pending);
    // The newer tables work: evaluations and promotions list (empty), the write probe writes.
    assert!(store.list_evaluations(None, None).await.unwrap().is_empty());
    assert!(store.list_promotions(None, None).await.unwrap().is_empty());
    store.probe_write().await.unwrap();
    store.close().await;
    // And a second open finds nothing left to migrate.
    let again = storage::Store::open(&db).await.unwrap();
    assert_eq!(again.list_players().await.unwrap().len(), 1);
    again.close().await;
}

/// This package's folder: where `cargo test` runs the test from (its `CARGO_MANIFEST_DIR` at run
/// time), else where it was compiled (a test binary can outlive a moved checkout).
fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| env!("CARGO_MANIFEST_DIR").into())
}
