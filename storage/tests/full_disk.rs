//! A full disk (SQLite's page cap, the same SQLITE_FULL a full file system gives) fails writes
//! cleanly, loses nothing committed, and the store writes again as soon as space is freed.

use storage::{NewMatch, NewPlayer, Store, StoreError, StoreOptions};

fn player(id: &str) -> NewPlayer {
    NewPlayer {
        player_id: id.into(),
        name: format!("{id}-name"),
        role: "main".into(),
        kind_json: r#"{"kind":"planner"}"#.into(),
        checkpoint_sha256: None,
    }
}

fn new_match(id: &str) -> NewMatch {
    NewMatch {
        match_id: id.into(),
        a: ("p1".into(), 1),
        b: ("p2".into(), 1),
        seed: 7,
        arena_version: "arena-test".into(),
        config_hash: "abc".into(),
        // Bulk, so the cap is reached in a few dozen inserts.
        config_toml: "x".repeat(3000),
        code_revision: "rev".into(),
        trajectories: vec![],
        ..Default::default()
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_full_disk_fails_writes_and_the_store_recovers_when_space_is_freed() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    let store = Store::open(&db).await.unwrap();
    store.add_player(&player("p1"), 1).await.unwrap();
    store.add_player(&player("p2"), 1).await.unwrap();
    store.close().await;

    let pages: u32 = 64;
    let store = Store::open_with(
        &db,
        StoreOptions {
            page_count_max: Some(pages),
        },
    )
    .await
    .unwrap();
    store.probe_write().await.unwrap();
    let mut stored = 0;
    let full = loop {
        assert!(stored < 10_000, "the page cap never filled");
        match store
            .insert_match(&new_match(&format!("m{stored}")), 2)
            .await
        {
            Ok(()) => stored += 1,
            Err(e) => break e,
        }
    };
    assert!(matches!(full, StoreError::Database(_)), "{full}");
    assert!(full.to_string().contains("full"), "{full}");
    assert!(stored > 0);
    // Full: every write fails the same clear way, the probe included, and nothing is lost.
    for k in 0..3 {
        let e = store
            .insert_match(&new_match(&format!("again{k}")), 3)
            .await
            .unwrap_err();
        assert!(
            e.to_string().contains("full"),
            "write {k} after the disk filled: {e}"
        );
    }
    assert!(store.probe_write().await.is_err());
    let count = store.status(0).await.unwrap().pending;
    assert_eq!(count, stored, "a failed write lost or added rows");

    // Space freed: the next write succeeds, on the same store, without a restart.
    store.set_page_count_max(None).await.unwrap();
    store.probe_write().await.unwrap();
    store.insert_match(&new_match("after"), 4).await.unwrap();
    assert_eq!(store.status(0).await.unwrap().pending, stored + 1);
    store.close().await;

    // And the file is sound: reopened without a cap, every committed match is there.
    let store = Store::open(&db).await.unwrap();
    assert_eq!(store.status(0).await.unwrap().pending, stored + 1);
    store.probe_write().await.unwrap();
}
