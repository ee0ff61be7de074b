//! The scheduler's opponent choice against frequencies computed here from the stored ratings.

use league::config::LeagueConfig;
use league::core::{ArenaSpec, League};
use rand::SeedableRng;
use storage::{MatchResult, NewMatch, NewPlayer, Store};

#[tokio::test(flavor = "multi_thread")]
async fn scheduled_opponents_follow_pfsp_hard_weights_and_seats_are_balanced() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(&dir.path().join("league.sqlite"))
        .await
        .unwrap();
    let names = ["p0", "p1", "p2", "p3"];
    for n in names {
        let p = NewPlayer {
            player_id: n.into(),
            name: n.into(),
            role: storage::PlayerRole::Main,
            kind_json: r#"{"kind":"idle"}"#.into(),
            checkpoint_sha256: None,
        };
        store.add_player(&p, 1).await.unwrap();
    }
    store
        .upsert_worker(&"w".into(), "h", 1, "v", 1)
        .await
        .unwrap();
    // Set the ratings through rated results: p0 1100, p1 900, then p2 1300, p3 1000.
    let target = [[1100.0, 900.0], [1300.0, 1000.0]];
    for (k, (a, b)) in [("p0", "p1"), ("p2", "p3")].into_iter().enumerate() {
        let id: storage::MatchId = format!("set{k}").into();
        let m = NewMatch {
            match_id: id.clone(),
            a: storage::PlayerVersion::new(a, 1),
            b: storage::PlayerVersion::new(b, 1),
            seed: 1,
            arena_version: "v".into(),
            config_hash: "h".into(),
            config_toml: String::new(),
            code_revision: "r".into(),
            trajectories: vec![],
            ..Default::default()
        };
        store.insert_match(&m, 2).await.unwrap();
        let lease: storage::LeaseId = format!("l{k}").into();
        store
            .lease_matches(&"w".into(), &lease, 1, 1_000_000)
            .await
            .unwrap();
        let r = MatchResult {
            score: [3, 1],
            winner: 0,
            events: Default::default(),
            events_sha256: Some("0".repeat(64).parse().unwrap()),
            sim_duration_s: 1.0,
            eval_counts_json: None,
        };
        let t = target[k];
        store
            .report_result_rated(&id, &lease, &r, 3, 1000.0, move |_, _, _| t)
            .await
            .unwrap();
    }
    let elo = [1100.0, 900.0, 1300.0, 1000.0];
    let cfg = LeagueConfig::with_tokens(dir.path().join("league.sqlite"), "w", "l", "a");
    let arena = ArenaSpec {
        version: "v".into(),
        config_toml: String::new(),
        config_hash: "h".into(),
    };
    let league = League::new(store, cfg, arena);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut counts = [[0usize; 4]; 4];
    let mut seat_a = [0usize; 4];
    let index = |id: &str| names.iter().position(|n| *n == id).unwrap();
    for _ in 0..40 {
        for m in league::scheduler::plan(&league, &mut rng, 500)
            .await
            .unwrap()
        {
            let (a, b) = (index(m.a.player.as_str()), index(m.b.player.as_str()));
            assert_ne!(a, b, "no self-play without a learner");
            assert!(m.trajectories.is_empty());
            counts[a][b] += 1;
            seat_a[a] += 1;
        }
    }
    // Each match is a focal player (drawn uniformly) and its opponent; the focal is not
    // recorded, so test pair frequencies: P({i, j}) = (w_i(j) + w_j(i)) / 4, with w_i(j) focal
    // i's normalised (1 - p_ij)^2 weight, computed here from the ratings.
    let f = |i: usize, j: usize| {
        let p = 1.0 / (1.0 + 10f64.powf((elo[j] - elo[i]) / 400.0));
        (1.0 - p) * (1.0 - p)
    };
    let w = |i: usize, j: usize| {
        let total: f64 = (0..4).filter(|&k| k != i).map(|k| f(i, k)).sum();
        f(i, j) / total
    };
    let n: usize = counts.iter().flatten().sum();
    let chi2: f64 = (0..4)
        .flat_map(|i| ((i + 1)..4).map(move |j| (i, j)))
        .map(|(i, j)| {
            let observed = (counts[i][j] + counts[j][i]) as f64;
            let expected = n as f64 * (w(i, j) + w(j, i)) / 4.0;
            (observed - expected).powi(2) / expected
        })
        .sum();
    // 6 pairs, 5 degrees of freedom: the 99.9th percentile of chi-square is 20.52.
    assert!(chi2 < 20.52, "chi2 {chi2}, counts {counts:?}");
    // Seats: each player sits on side A about half of the time it plays.
    for i in 0..4 {
        let played: usize = (0..4).map(|j| counts[i][j] + counts[j][i]).sum();
        let share = seat_a[i] as f64 / played as f64;
        assert!((share - 0.5).abs() < 0.03, "player {i} on side A {share}");
    }
}
