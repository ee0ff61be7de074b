//! The store on real SQLite files in temporary folders.

use storage::{EvaluationStatus, MatchStatus, PlayerRole, PromotionStatus};
use storage::{
    MatchResult, NewMatch, NewPlayer, PlayerVersion, ReportOutcome, Store, StoreError, StoreOptions,
};

fn player(id: &str) -> NewPlayer {
    NewPlayer {
        player_id: id.into(),
        name: format!("{id}-name"),
        role: PlayerRole::Main,
        kind_json: r#"{"kind":"planner"}"#.into(),
        checkpoint_sha256: None,
    }
}

fn new_match(id: &str) -> NewMatch {
    NewMatch {
        match_id: id.into(),
        a: PlayerVersion::new("p1", 1),
        b: PlayerVersion::new("p2", 1),
        seed: 7,
        arena_version: "arena-test".into(),
        config_hash: "abc".into(),
        config_toml: String::new(),
        code_revision: "rev".into(),
        trajectories: vec![],
        ..Default::default()
    }
}

fn result() -> MatchResult {
    MatchResult {
        score: [11, 6],
        winner: 0,
        events: Default::default(),
        events_sha256: Some("e".repeat(64).parse().unwrap()),
        sim_duration_s: 40.0,
        eval_counts_json: None,
    }
}

async fn fresh() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("league.sqlite"))
        .await
        .unwrap();
    store.add_player(&player("p1"), 1).await.unwrap();
    store.add_player(&player("p2"), 2).await.unwrap();
    store
        .upsert_worker(&"w1".into(), "host", 2, "arena-test", 3)
        .await
        .unwrap();
    (dir, store)
}

#[tokio::test]
async fn results_survive_reopening_the_file() {
    let (dir, store) = fresh().await;
    store.insert_match(&new_match("m1"), 10).await.unwrap();
    assert_eq!(
        store
            .lease_matches(&"w1".into(), &"l1".into(), 4, 1_000)
            .await
            .unwrap(),
        ["m1"]
    );
    assert_eq!(
        store
            .report_result(&"m1".into(), &"l1".into(), &result(), 20)
            .await
            .unwrap(),
        ReportOutcome::Accepted
    );
    store.close().await;
    let again = Store::open(&dir.path().join("league.sqlite"))
        .await
        .unwrap();
    assert_eq!(
        again.match_status(&"m1".into()).await.unwrap(),
        (MatchStatus::Done, Some([11, 6]))
    );
    assert_eq!(again.list_players().await.unwrap().len(), 2);
}

#[tokio::test]
async fn duplicate_reports_change_nothing_and_stale_leases_are_refused() {
    let (_dir, store) = fresh().await;
    store.insert_match(&new_match("m1"), 10).await.unwrap();
    store
        .lease_matches(&"w1".into(), &"l1".into(), 1, 1_000)
        .await
        .unwrap();
    assert!(matches!(
        store
            .report_result(&"m1".into(), &"other".into(), &result(), 20)
            .await,
        Err(StoreError::FailedPrecondition(_))
    ));
    assert_eq!(
        store
            .report_result(&"m1".into(), &"l1".into(), &result(), 20)
            .await
            .unwrap(),
        ReportOutcome::Accepted
    );
    let mut changed = result();
    changed.score = [3, 11];
    changed.winner = 1;
    assert_eq!(
        store
            .report_result(&"m1".into(), &"l1".into(), &changed, 30)
            .await
            .unwrap(),
        ReportOutcome::Duplicate
    );
    assert_eq!(
        store.match_status(&"m1".into()).await.unwrap().1,
        Some([11, 6]),
        "first answer kept"
    );
    assert!(matches!(
        store
            .report_result(&"m1".into(), &"l2".into(), &result(), 40)
            .await,
        Err(StoreError::FailedPrecondition(_))
    ));
}

#[tokio::test]
async fn bad_input_is_refused_and_leaves_the_store_intact() {
    let (_dir, store) = fresh().await;
    assert!(matches!(
        store.add_player(&player("p1"), 5).await,
        Err(StoreError::AlreadyExists(_))
    ));
    let mut orphan = new_match("m2");
    orphan.b = PlayerVersion::new("nobody", 1);
    assert!(matches!(
        store.insert_match(&orphan, 5).await,
        Err(StoreError::NotFound(_))
    ));
    store.insert_match(&new_match("m3"), 5).await.unwrap();
    assert!(matches!(
        store.insert_match(&new_match("m3"), 6).await,
        Err(StoreError::AlreadyExists(_))
    ));
    store
        .lease_matches(&"w1".into(), &"l1".into(), 1, 1_000)
        .await
        .unwrap();
    let mut wrong = result();
    wrong.winner = 1; // B did not win 11-6
    assert!(matches!(
        store
            .report_result(&"m3".into(), &"l1".into(), &wrong, 7)
            .await,
        Err(StoreError::InvalidArgument(_))
    ));
    assert_eq!(
        store.match_status(&"m3".into()).await.unwrap().0,
        MatchStatus::Leased
    );
    assert_eq!(store.list_players().await.unwrap().len(), 2);
}

#[tokio::test]
async fn checkpoints_are_verified_on_read() {
    let (dir, store) = fresh().await;
    let sha = store.put_checkpoint(b"weights", 1).await.unwrap();
    assert_eq!(sha, storage::Sha256::of(b"weights"));
    assert_eq!(store.get_checkpoint(&sha).await.unwrap(), b"weights");
    assert!(matches!(
        store.get_checkpoint(&"0".repeat(64).parse().unwrap()).await,
        Err(StoreError::NotFound(_))
    ));
    let mut neural = player("p9");
    neural.checkpoint_sha256 = Some(sha.clone());
    store.add_player(&neural, 2).await.unwrap();
    store.close().await;
    // Corrupt the stored bytes behind the store's back: reading must refuse them.
    let path = dir.path().join("league.sqlite");
    {
        use sqlx::Connection;
        let mut c = sqlx::SqliteConnection::connect(&format!("sqlite://{}", path.display()))
            .await
            .unwrap();
        sqlx::query("UPDATE checkpoints SET bytes = x'00'")
            .execute(&mut c)
            .await
            .unwrap();
        c.close().await.unwrap();
    }
    let again = Store::open(&path).await.unwrap();
    assert!(matches!(
        again.get_checkpoint(&sha).await,
        Err(StoreError::Corrupt(_))
    ));
}

#[tokio::test]
async fn players_are_paged_by_sql_in_creation_order() {
    let (_dir, store) = fresh().await;
    store.add_player(&player("p3"), 3).await.unwrap();
    store.add_player(&player("p4"), 4).await.unwrap();
    store.retire_player(&"p2".into()).await.unwrap();
    let ids = |rows: &[storage::PlayerRow]| -> Vec<String> {
        rows.iter().map(|p| p.player_id.to_string()).collect()
    };
    assert_eq!(
        ids(&store.players_page(false, 0, 2).await.unwrap()),
        ["p1", "p3"]
    );
    assert_eq!(ids(&store.players_page(false, 2, 2).await.unwrap()), ["p4"]);
    assert_eq!(
        ids(&store.players_page(true, 0, 9).await.unwrap()),
        ["p1", "p2", "p3", "p4"]
    );
    assert!(store.players_page(true, 9, 4).await.unwrap().is_empty());
    let versions = store
        .versions_of(&[&"p3".into(), &"p9".into()])
        .await
        .unwrap();
    assert_eq!(versions.len(), 1);
    assert_eq!(
        (versions[0].player_id.as_str(), versions[0].version),
        ("p3", 1)
    );
}

/// Runs `sql` on the league file behind the store's back.
async fn tamper(path: &std::path::Path, sql: &str) {
    use sqlx::Connection;
    let mut c = sqlx::SqliteConnection::connect(&format!("sqlite://{}", path.display()))
        .await
        .unwrap();
    sqlx::query(sql).execute(&mut c).await.unwrap();
    c.close().await.unwrap();
}

/// Runs `sql` on the closed store at `path`, reopens it, and checks that reading match `id`
/// is a `CorruptColumn` naming that match and `column`.
async fn read_is_corrupt(path: &std::path::Path, sql: &str, id: &str, column: &str) -> Store {
    tamper(path, sql).await;
    let again = Store::open(path).await.unwrap();
    let err = again.get_match(&id.into()).await.unwrap_err();
    assert!(
        matches!(
            &err,
            StoreError::CorruptColumn { table: "match", id: row, column: c, .. }
                if row == id && *c == column
        ),
        "{sql}: {err}"
    );
    again
}

#[tokio::test]
async fn a_damaged_json_column_is_an_error_naming_its_row_not_a_default() {
    let (dir, store) = fresh().await;
    store.insert_match(&new_match("m1"), 10).await.unwrap();
    store.insert_match(&new_match("m2"), 10).await.unwrap();
    store.close().await;
    let path = dir.path().join("league.sqlite");
    let again = read_is_corrupt(
        &path,
        "UPDATE matches SET trajectories = '[0, 1' WHERE match_id = 'm1'",
        "m1",
        "trajectories",
    )
    .await;
    // The undamaged row still reads.
    assert_eq!(
        again.get_match(&"m2".into()).await.unwrap().spec.match_id,
        "m2"
    );
    again.close().await;
    // So does a stored events summary: a damaged one is an error naming the match.
    for damaged in ["{\"rallies\": -3}", "[1, 2", "{\"contacts\": \"x\"}"] {
        let sql = format!(
            "UPDATE matches SET events_json = '{damaged}', events_sha256 = 'e' \
             WHERE match_id = 'm2'"
        );
        read_is_corrupt(&path, &sql, "m2", "events_json")
            .await
            .close()
            .await;
    }
    // And a stored events hash that is not one: an error naming the match and the column.
    read_is_corrupt(
        &path,
        "UPDATE matches SET events_json = '{}', events_sha256 = 'e' WHERE match_id = 'm2'",
        "m2",
        "events_sha256",
    )
    .await
    .close()
    .await;
}

#[tokio::test]
async fn expired_leases_are_requeued_then_failed() {
    let (_dir, store) = fresh().await;
    store.insert_match(&new_match("m1"), 10).await.unwrap();
    store
        .lease_matches(&"w1".into(), &"l1".into(), 1, 100)
        .await
        .unwrap();
    // A heartbeat before expiry extends it; one for a foreign lease extends nothing.
    assert_eq!(
        store
            .heartbeat(&"w1".into(), &["l1".into(), "zz".into()], 200, 50)
            .await
            .unwrap(),
        ["l1"]
    );
    assert_eq!(store.expire_leases(150, 2).await.unwrap(), (0, 0));
    assert_eq!(store.expire_leases(250, 2).await.unwrap(), (1, 0));
    assert_eq!(
        store.match_status(&"m1".into()).await.unwrap().0,
        MatchStatus::Pending
    );
    // Its lease expired but nobody holds the match yet: that lease's late result is taken.
    assert_eq!(
        store
            .report_result(&"m1".into(), &"l1".into(), &result(), 260)
            .await
            .unwrap(),
        ReportOutcome::Accepted
    );
    assert_eq!(
        store.match_status(&"m1".into()).await.unwrap().0,
        MatchStatus::Done
    );
    // Leased again after expiring: the old lease can no longer report.
    store.insert_match(&new_match("m2"), 270).await.unwrap();
    store
        .lease_matches(&"w1".into(), &"l2".into(), 1, 280)
        .await
        .unwrap();
    assert_eq!(store.expire_leases(400, 2).await.unwrap(), (1, 0));
    store
        .lease_matches(&"w1".into(), &"l3".into(), 1, 410)
        .await
        .unwrap();
    assert!(matches!(
        store
            .report_result(&"m2".into(), &"l2".into(), &result(), 420)
            .await,
        Err(StoreError::FailedPrecondition(_))
    ));
    assert_eq!(store.expire_leases(600, 2).await.unwrap(), (0, 1));
    assert_eq!(
        store.match_status(&"m2".into()).await.unwrap().0,
        MatchStatus::Failed
    );
    // A coordinator starting again gives every live lease a fresh term.
    store.insert_match(&new_match("m3"), 700).await.unwrap();
    store
        .lease_matches(&"w1".into(), &"l4".into(), 1, 800)
        .await
        .unwrap();
    assert_eq!(store.extend_leases(5_000).await.unwrap(), 1);
    assert_eq!(store.expire_leases(4_000, 3).await.unwrap(), (0, 0));
    assert_eq!(store.match_spec(&"m1".into()).await.unwrap().seed, 7);
    assert!(matches!(
        store.heartbeat(&"ghost".into(), &[], 1, 1).await,
        Err(StoreError::NotFound(_))
    ));
}

#[tokio::test]
async fn ratings_change_once_per_accepted_result_and_keep_history() {
    let (dir, store) = fresh().await;
    store.insert_match(&new_match("m1"), 10).await.unwrap();
    store
        .lease_matches(&"w1".into(), &"l1".into(), 1, 1_000)
        .await
        .unwrap();
    let elo = |r: [f64; 2], _anchors: [bool; 2], w: u8| {
        let d = if w == 0 { 8.0 } else { -8.0 };
        [r[0] + d, r[1] - d]
    };
    let out = store
        .report_result_rated(&"m1".into(), &"l1".into(), &result(), 20, 1000.0, elo)
        .await
        .unwrap();
    assert_eq!(out, ReportOutcome::Accepted);
    let again = store
        .report_result_rated(&"m1".into(), &"l1".into(), &result(), 30, 1000.0, elo)
        .await
        .unwrap();
    assert_eq!(again, ReportOutcome::Duplicate);
    assert_eq!(
        store.rating(&"p1".into(), 1).await.unwrap(),
        Some((1008.0, [1, 1, 0]))
    );
    assert_eq!(
        store.rating(&"p2".into(), 1).await.unwrap(),
        Some((992.0, [1, 0, 1]))
    );
    store.close().await;
    let reopened = Store::open(&dir.path().join("league.sqlite"))
        .await
        .unwrap();
    assert_eq!(
        reopened.rating_history(&"p1".into(), 1).await.unwrap(),
        [("m1".to_string(), 1008.0)]
    );
}

#[tokio::test]
async fn matches_are_listed_newest_first_with_results_and_points() {
    let (_dir, store) = fresh().await;
    let mut ms: Vec<NewMatch> = (0..5).map(|i| new_match(&format!("m{i}"))).collect();
    ms[4].a = PlayerVersion::new("p2", 1);
    ms[4].b = PlayerVersion::new("p1", 1);
    ms[3].trajectories = vec!["p1".into()];
    store.insert_matches(&ms, 10).await.unwrap();
    // One bad match refuses the whole batch.
    let mut bad = new_match("m9");
    bad.a = PlayerVersion::new("nobody", 1);
    assert!(
        store
            .insert_matches(&[new_match("m8"), bad], 11)
            .await
            .is_err()
    );
    assert!(matches!(
        store.get_match(&"m8".into()).await,
        Err(StoreError::NotFound(_))
    ));
    assert_eq!(store.training_in_flight(&"p1".into()).await.unwrap(), 1);
    assert_eq!(store.training_in_flight(&"p2".into()).await.unwrap(), 0);
    let leased = store
        .lease_matches(&"w1".into(), &"l1".into(), 1, 1_000)
        .await
        .unwrap();
    assert_eq!(leased, ["m0"]);
    store
        .report_result_rated(
            &"m0".into(),
            &"l1".into(),
            &result(),
            20,
            1000.0,
            |r, _, _| r,
        )
        .await
        .unwrap();
    let row = store.get_match(&"m0".into()).await.unwrap();
    assert_eq!(row.status, MatchStatus::Done);
    assert_eq!(row.score, Some([11, 6]));
    assert_eq!(row.winner, Some(0));
    assert_eq!(row.worker_id, Some("w1".into()));
    assert_eq!(row.attempts, 1);
    assert_eq!(row.finished_ms, Some(20));
    let ratings = store.list_ratings().await.unwrap();
    let p2 = ratings.iter().find(|r| r.player_id == "p2").unwrap();
    assert_eq!(p2.points, [6, 11]);
    // Paging: newest first, two at a time, then the player filter.
    let page1 = store.list_matches(None, None, 2).await.unwrap();
    let ids: Vec<_> = page1.iter().map(|m| m.spec.match_id.as_str()).collect();
    assert_eq!(ids, ["m4", "m3"]);
    let page2 = store
        .list_matches(None, Some(page1[1].cursor), 10)
        .await
        .unwrap();
    assert_eq!(page2.len(), 3);
    assert_eq!(page2[0].spec.match_id, "m2");
    let mut ghost = player("p3");
    ghost.name = "ghost".into();
    store.add_player(&ghost, 30).await.unwrap();
    assert!(
        store
            .list_matches(Some(&"p3".into()), None, 10)
            .await
            .unwrap()
            .is_empty()
    );
    assert_eq!(
        store
            .list_matches(Some(&"p1".into()), None, 10)
            .await
            .unwrap()
            .len(),
        5
    );
}

#[tokio::test]
async fn status_counts_workers_queue_and_expired_leases() {
    let (_dir, store) = fresh().await;
    store
        .upsert_worker(&"w2".into(), "host2", 4, "arena-test", 500)
        .await
        .unwrap();
    store
        .insert_matches(&[new_match("a"), new_match("b")], 10)
        .await
        .unwrap();
    store
        .lease_matches(&"w1".into(), &"l1".into(), 1, 100)
        .await
        .unwrap();
    let s = store.status(0).await.unwrap();
    assert_eq!(
        (s.workers_alive, s.cores_alive, s.pending, s.leased),
        (2, 6, 1, 1)
    );
    store.expire_leases(200, 3).await.unwrap();
    // w1 was last seen at 3: silent since before 400, so gone.
    assert_eq!(store.mark_gone_workers(400).await.unwrap(), 1);
    let s = store.status(0).await.unwrap();
    assert_eq!(
        (
            s.workers_alive,
            s.workers_gone,
            s.cores_alive,
            s.pending,
            s.leases_expired
        ),
        (1, 1, 4, 2, 1)
    );
    // A heartbeat brings a gone worker back.
    store
        .heartbeat(&"w1".into(), &[], 1_000, 600)
        .await
        .unwrap();
    assert_eq!(store.status(0).await.unwrap().workers_alive, 2);
}

#[tokio::test]
async fn published_versions_become_current_and_keep_the_old_ones() {
    let (_dir, store) = fresh().await;
    let sha = store.put_checkpoint(b"v2 weights", 5).await.unwrap();
    assert_eq!(
        store
            .publish_version(&"p1".into(), &sha, 6, None)
            .await
            .unwrap(),
        (2, None)
    );
    assert!(matches!(
        store
            .publish_version(&"p1".into(), &"1".repeat(64).parse().unwrap(), 7, None)
            .await,
        Err(StoreError::NotFound(_))
    ));
    assert!(matches!(
        store.publish_version(&"nobody".into(), &sha, 7, None).await,
        Err(StoreError::NotFound(_))
    ));
    let p1 = store
        .list_players()
        .await
        .unwrap()
        .into_iter()
        .find(|p| p.player_id == "p1")
        .unwrap();
    assert_eq!(p1.current_version, 2);
    let versions: Vec<_> = store
        .list_versions()
        .await
        .unwrap()
        .into_iter()
        .filter(|v| v.player_id == "p1")
        .map(|v| (v.version, v.checkpoint_sha256))
        .collect();
    assert_eq!(versions, [(1, None), (2, Some(sha))]);
}

/// Imports match "i1" (`new_match`) and `second`, both with `result()`.
async fn import_with_i1(store: &Store, second: NewMatch) {
    store
        .import_results(
            &[(new_match("i1"), result()), (second, result())],
            1000.0,
            50,
        )
        .await
        .unwrap();
}

#[tokio::test]
async fn a_training_match_counts_in_records_but_not_in_the_rating_log() {
    let (_dir, store) = fresh().await;
    let mut training = new_match("t1");
    training.trajectories = vec!["p1".into()];
    import_with_i1(&store, training).await;
    let rows = store.list_ratings().await.unwrap();
    let p1 = rows.iter().find(|r| r.player_id == "p1").unwrap();
    assert_eq!(p1.record[0], 2, "both matches are in the record");
    assert_eq!(
        store.results_log().await.unwrap().len(),
        1,
        "the exploring side's match is not in the log the fit reads"
    );
}

#[tokio::test]
async fn imported_results_count_in_records_and_the_log() {
    let (_dir, store) = fresh().await;
    let mut second = new_match("i2");
    second.a = PlayerVersion::new("p2", 1);
    second.b = PlayerVersion::new("p1", 1);
    import_with_i1(&store, second).await;
    let rows = store.list_ratings().await.unwrap();
    let p1 = rows.iter().find(|r| r.player_id == "p1").unwrap();
    assert_eq!((p1.record, p1.points), ([2, 1, 1], [17, 17]));
    assert_eq!(store.results_log().await.unwrap().len(), 2);
    assert_eq!(
        store.get_match(&"i2".into()).await.unwrap().status,
        MatchStatus::Done
    );
    assert_eq!(store.status(0).await.unwrap().done, 2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn concurrent_reports_are_stored_once_each_in_order() {
    let (_dir, store) = fresh().await;
    let ms: Vec<NewMatch> = (0..60).map(|i| new_match(&format!("c{i}"))).collect();
    store.insert_matches(&ms, 10).await.unwrap();
    store
        .lease_matches(&"w1".into(), &"l1".into(), 60, 1_000)
        .await
        .unwrap();
    // Zero-sum updates that depend on the current ratings: applied in any batched order, the
    // sum stays 2000 only if every update saw the one before it.
    let rate = |r: [f64; 2], _: [bool; 2], w: u8| {
        let d = 0.01 * (r[1 - usize::from(w)] - r[usize::from(w)]) + 8.0;
        let mut n = r;
        n[usize::from(w)] += d;
        n[1 - usize::from(w)] -= d;
        n
    };
    let mut tasks = Vec::new();
    for i in 0..60 {
        let s = store.clone();
        tasks.push(tokio::spawn(async move {
            let id = format!("c{}", i % 60).into();
            s.report_result_rated(&id, &"l1".into(), &result(), 20 + i, 1000.0, rate)
                .await
        }));
    }
    // Duplicates and a foreign lease, racing the first reports.
    for i in 0..10 {
        let s = store.clone();
        tasks.push(tokio::spawn(async move {
            s.report_result_rated(
                &format!("c{i}").into(),
                &"l1".into(),
                &result(),
                90,
                1000.0,
                rate,
            )
            .await
        }));
    }
    let foreign = store
        .report_result(&"c59".into(), &"l9".into(), &result(), 95)
        .await;
    assert!(matches!(foreign, Err(StoreError::FailedPrecondition(_))));
    let mut outcomes = Vec::new();
    for t in tasks {
        outcomes.push(t.await.unwrap().unwrap());
    }
    let accepted = outcomes
        .iter()
        .filter(|o| **o == ReportOutcome::Accepted)
        .count();
    assert_eq!(accepted, 60, "each match accepted exactly once");
    let (e1, r1) = store.rating(&"p1".into(), 1).await.unwrap().unwrap();
    let (e2, r2) = store.rating(&"p2".into(), 1).await.unwrap().unwrap();
    assert_eq!((r1, r2), ([60, 60, 0], [60, 0, 60]));
    assert!((e1 + e2 - 2000.0).abs() < 1e-6, "{e1} + {e2}");
    let history = store.rating_history(&"p1".into(), 1).await.unwrap();
    assert_eq!(history.len(), 60);
    // History is in the order the updates were applied: p1 only ever wins, so it only rises.
    assert!(history.windows(2).all(|w| w[1].1 > w[0].1));
    assert_eq!(history.last().unwrap().1, e1);
    // The dashboard's history: every point in full, or thinned evenly keeping both ends.
    let full = store
        .player_rating_history(&"p1".into(), 1000)
        .await
        .unwrap();
    assert_eq!(full.len(), 60);
    assert!(
        full.iter()
            .zip(&history)
            .all(|(p, h)| p.match_id == h.0.as_str() && p.elo == h.1)
    );
    let thin = store.player_rating_history(&"p1".into(), 7).await.unwrap();
    assert_eq!(thin.len(), 7);
    assert_eq!((thin[0].elo, thin[6].elo), (history[0].1, e1));
    // In the order applied (each report's own time may arrive out of order).
    assert!(thin.windows(2).all(|w| w[1].elo > w[0].elo), "{thin:?}");
    assert_eq!(
        store.player_rating_history(&"p1".into(), 1).await.unwrap()[0].elo,
        e1
    );
}

#[tokio::test]
async fn leasing_marks_the_worker_seen_and_needs_registration() {
    let (_dir, store) = fresh().await;
    store.insert_match(&new_match("m1"), 10).await.unwrap();
    assert_eq!(store.mark_gone_workers(100).await.unwrap(), 1);
    assert!(matches!(
        store
            .lease_seen(&"ghost".into(), &"l0".into(), 1, 1_000, Some(150))
            .await,
        Err(StoreError::NotFound(_))
    ));
    // An idle lease (nothing queued would do too) brings the worker back.
    let rows = store
        .lease_seen(&"w1".into(), &"l1".into(), 1, 1_000, Some(200))
        .await
        .unwrap();
    assert_eq!(rows.len(), 1);
    let s = store.status(0).await.unwrap();
    assert_eq!((s.workers_alive, s.workers_gone), (1, 0));
    let workers = store.list_workers().await.unwrap();
    assert_eq!(workers.len(), 1);
    let w = &workers[0];
    assert_eq!(
        (
            w.worker_id.as_str(),
            w.hostname.as_str(),
            w.cores,
            w.last_seen_ms,
            w.gone
        ),
        ("w1", "host", 2, 200, false)
    );
    assert_eq!(
        store.mark_gone_workers(150).await.unwrap(),
        0,
        "seen at 200"
    );
    assert_eq!(
        store
            .lease_seen(&"w1".into(), &"l2".into(), 1, 1_000, Some(300))
            .await
            .unwrap()
            .len(),
        0
    );
}

fn test_params(id: &str) -> storage::evals::PromotionTest {
    storage::evals::PromotionTest {
        promotion_id: id.into(),
        elo0: 0.0,
        elo1: 30.0,
        alpha: 0.05,
        beta: 0.05,
        pairs_max: 10,
    }
}

#[tokio::test]
async fn a_newer_publication_supersedes_a_running_test_and_drops_its_queued_games() {
    let (_dir, store) = fresh().await;
    let v2 = store.put_checkpoint(b"v2", 5).await.unwrap();
    let v3 = store.put_checkpoint(b"v3", 5).await.unwrap();
    let (version, test) = store
        .publish_version(&"p1".into(), &v2, 6, Some(&test_params("t2")))
        .await
        .unwrap();
    assert_eq!((version, test), (2, Some("t2".into())));
    let p1 = |ps: Vec<storage::PlayerRow>| ps.into_iter().find(|p| p.player_id == "p1").unwrap();
    let p = p1(store.list_players().await.unwrap());
    assert_eq!((p.current_version, p.latest_version), (1, 2));
    let running = store
        .list_promotions(Some(&"p1".into()), Some(PromotionStatus::Testing))
        .await
        .unwrap();
    assert_eq!(running.len(), 1);
    let game = |id: &str, a: u32, b: u32| NewMatch {
        match_id: id.into(),
        a: PlayerVersion::new("p1", a),
        b: PlayerVersion::new("p1", b),
        purpose: storage::Purpose::Promotion {
            promotion_id: "t2".into(),
            pair: 0,
        },
        ..new_match(id)
    };
    assert!(
        store
            .queue_promotion_games(&"t2".into(), &[game("g0a", 2, 1), game("g0b", 1, 2)], 1, 7)
            .await
            .unwrap()
    );
    // One game leased and played, the other still queued when version 3 arrives.
    store
        .upsert_worker(&"w".into(), "h", 1, "arena-test", 7)
        .await
        .unwrap();
    assert_eq!(
        store
            .lease_matches(&"w".into(), &"l".into(), 1, 100)
            .await
            .unwrap(),
        ["g0a"]
    );
    store
        .report_result(&"g0a".into(), &"l".into(), &result(), 8)
        .await
        .unwrap();
    let (games, in_flight) = store.promotion_games(&running[0]).await.unwrap();
    assert_eq!((games.len(), in_flight), (1, 1));
    assert!(games[0].candidate_won);
    let (version, _) = store
        .publish_version(&"p1".into(), &v3, 9, Some(&test_params("t3")))
        .await
        .unwrap();
    assert_eq!(version, 3);
    let all = store
        .list_promotions(Some(&"p1".into()), None)
        .await
        .unwrap();
    let st: Vec<(&str, &str)> = all
        .iter()
        .map(|t| (t.test.promotion_id.as_str(), t.status.as_str()))
        .collect();
    assert_eq!(st, [("t3", "testing"), ("t2", "superseded")]);
    assert!(matches!(
        store.get_match(&"g0b".into()).await,
        Err(StoreError::NotFound(_))
    ));
    assert_eq!(
        store.get_match(&"g0a".into()).await.unwrap().status,
        MatchStatus::Done
    );
    // The superseded test takes no games and no decision; the running one promotes version 3.
    assert!(
        !store
            .queue_promotion_games(&"t2".into(), &[], 2, 10)
            .await
            .unwrap()
    );
    assert!(
        !store
            .update_promotion(
                &running[0],
                3.0,
                1,
                [0, 0, 0, 0, 1],
                Some(PromotionStatus::Promoted),
                10
            )
            .await
            .unwrap()
    );
    assert_eq!(p1(store.list_players().await.unwrap()).current_version, 1);
    let t3 = &all[0];
    assert!(
        store
            .update_promotion(
                t3,
                3.1,
                5,
                [0, 0, 0, 0, 5],
                Some(PromotionStatus::Promoted),
                11
            )
            .await
            .unwrap()
    );
    let p = p1(store.list_players().await.unwrap());
    assert_eq!((p.current_version, p.latest_version), (3, 3));
    let t3 = &store
        .list_promotions(Some(&"p1".into()), None)
        .await
        .unwrap()[0];
    assert_eq!(
        (t3.status.as_str(), t3.pairs, t3.pentanomial),
        ("promoted", 5, [0, 0, 0, 0, 5])
    );
    assert_eq!(t3.finished_ms, Some(11));
}

#[tokio::test]
async fn evaluation_jobs_report_counts_once_and_never_touch_ratings() {
    let (_dir, store) = fresh().await;
    let e = storage::evals::NewEvaluation {
        evaluation_id: "e1".into(),
        player: PlayerVersion::new("p1", 1),
        condition: "original".parse().unwrap(),
        serves: 70,
        seed: 3,
        arena_version: "arena-test".into(),
        config_hash: "abc".into(),
    };
    let job = |k: u32, serves: u32| NewMatch {
        a: PlayerVersion::new("p1", 1),
        b: PlayerVersion::new("p1", 1),
        seed: 3 + u64::from(k),
        purpose: storage::Purpose::Evaluation {
            evaluation_id: "e1".into(),
            serves,
        },
        ..new_match(&format!("e1-{k}"))
    };
    store
        .insert_evaluation(&e, &[job(0, 50), job(1, 20)], 5)
        .await
        .unwrap();
    // An evaluation of an unknown version is refused and stores nothing.
    let ghost = storage::evals::NewEvaluation {
        evaluation_id: "e2".into(),
        player: PlayerVersion::new("p1", 9),
        ..e.clone()
    };
    assert!(matches!(
        store.insert_evaluation(&ghost, &[job(9, 10)], 5).await,
        Err(StoreError::NotFound(_))
    ));
    store
        .upsert_worker(&"w".into(), "h", 1, "arena-test", 5)
        .await
        .unwrap();
    assert_eq!(
        store
            .lease_matches(&"w".into(), &"l".into(), 5, 100)
            .await
            .unwrap()
            .len(),
        2
    );
    let counted = |valid: u32| MatchResult {
        eval_counts_json: Some(format!("{{\"serves\": 50, \"valid_returns\": {valid}}}")),
        ..result()
    };
    // A score without counts is refused for a job, counts are refused for a match.
    assert!(matches!(
        store
            .report_result(&"e1-0".into(), &"l".into(), &result(), 6)
            .await,
        Err(StoreError::InvalidArgument(_))
    ));
    assert_eq!(
        store
            .report_result(&"e1-0".into(), &"l".into(), &counted(30), 6)
            .await
            .unwrap(),
        ReportOutcome::Accepted
    );
    assert_eq!(
        store
            .report_result(&"e1-0".into(), &"l".into(), &counted(31), 7)
            .await
            .unwrap(),
        ReportOutcome::Duplicate
    );
    let row = store.get_evaluation(&"e1".into()).await.unwrap();
    assert_eq!(
        (row.status(), row.jobs_done, row.job_counts.len()),
        (EvaluationStatus::Running, 1, 1)
    );
    assert_eq!(row.job_counts[0]["valid_returns"], 30);
    store
        .report_result(&"e1-1".into(), &"l".into(), &counted(10), 8)
        .await
        .unwrap();
    let row = store.get_evaluation(&"e1".into()).await.unwrap();
    assert_eq!(
        (row.status(), row.finished_ms),
        (EvaluationStatus::Done, Some(8))
    );
    assert!(store.list_ratings().await.unwrap().is_empty());
    assert!(store.results_log().await.unwrap().is_empty());
    assert!(store.list_matches(None, None, 10).await.unwrap().is_empty());
    assert_eq!(
        store
            .list_evaluations(Some(&"p1".into()), Some(1))
            .await
            .unwrap()
            .len(),
        1
    );
    assert!(
        store
            .list_evaluations(Some(&"p2".into()), None)
            .await
            .unwrap()
            .is_empty()
    );
    let m = NewMatch {
        match_id: "m1".into(),
        ..new_match("m1")
    };
    store.insert_match(&m, 9).await.unwrap();
    store
        .lease_matches(&"w".into(), &"l2".into(), 1, 100)
        .await
        .unwrap();
    assert!(matches!(
        store
            .report_result(&"m1".into(), &"l2".into(), &counted(1), 10)
            .await,
        Err(StoreError::InvalidArgument(_))
    ));
}

/// A match with bulk, so a page cap fills in a few dozen inserts.
fn bulky(id: &str) -> NewMatch {
    NewMatch {
        config_toml: "x".repeat(3000),
        ..new_match(id)
    }
}

/// A full disk (SQLite's page cap, the same SQLITE_FULL a full file system gives) fails writes
/// cleanly, loses nothing committed, and the store writes again as soon as space is freed.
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
            .insert_match(&bulky(&format!("again{k}")), 3)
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
    store.insert_match(&bulky("after"), 4).await.unwrap();
    assert_eq!(store.status(0).await.unwrap().pending, stored + 1);
    store.close().await;

    // And the file is sound: reopened without a cap, every committed match is there.
    let store = Store::open(&db).await.unwrap();
    assert_eq!(store.status(0).await.unwrap().pending, stored + 1);
    store.probe_write().await.unwrap();
}
