//! Wilson intervals and GSPRT log-likelihood ratios against values computed independently with
//! SciPy (`tests/reference/eval_reference.py`, output committed as `values.json`), and the
//! Bradley-Terry fit against `tests/reference/bt_reference.py` (`bt_values.json`).

use league::stats::{Z95, llr, sprt_bounds, wilson};

fn values() -> serde_json::Value {
    serde_json::from_str(include_str!("reference/values.json")).unwrap()
}

#[test]
fn wilson_intervals_match_scipy() {
    for case in values()["wilson"].as_array().unwrap() {
        let k = case["k"].as_u64().unwrap();
        let n = case["n"].as_u64().unwrap();
        let want = [
            case["ci"][0].as_f64().unwrap(),
            case["ci"][1].as_f64().unwrap(),
        ];
        let got = wilson(k, n, Z95);
        for e in 0..2 {
            assert!(
                (got[e] - want[e]).abs() < 1e-9,
                "{k}/{n}: {got:?} vs {want:?}"
            );
        }
    }
    assert_eq!(wilson(0, 0, Z95), [0.0, 1.0]);
}

#[test]
fn gsprt_llr_matches_a_constrained_multinomial_fit() {
    for case in values()["llr"].as_array().unwrap() {
        let p: Vec<u64> = case["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect();
        let pairs = [p[0], p[1], p[2], p[3], p[4]];
        let (e0, e1) = (
            case["elo0"].as_f64().unwrap(),
            case["elo1"].as_f64().unwrap(),
        );
        let want = case["llr"].as_f64().unwrap();
        let got = llr(&pairs, e0, e1);
        assert!((got - want).abs() < 1e-4, "{pairs:?}: {got} vs {want}");
    }
    let b = values()["bounds"].clone();
    let bounds = sprt_bounds(0.05, 0.05);
    assert!((bounds[0] - b[0].as_f64().unwrap()).abs() < 1e-12);
    assert!((bounds[1] - b[1].as_f64().unwrap()).abs() < 1e-12);
}

/// Bradley-Terry against SciPy (`tests/reference/bt_reference.py`, output committed as
/// `bt_values.json`): the point estimates with the prior, and which sides of each rating the
/// games bound, found there by profile likelihood rather than from the win graph.
#[test]
fn bradley_terry_estimates_and_open_sides_match_scipy() {
    use league::ratings::{BtConfig, bounded, bt_fit, bt_mle};
    let v: serde_json::Value =
        serde_json::from_str(include_str!("reference/bt_values.json")).unwrap();
    let n = v["n"].as_u64().unwrap() as usize;
    let anchor = v["anchor"].as_u64().unwrap() as usize;
    let games: Vec<(usize, usize)> = v["games"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            (
                g[0].as_u64().unwrap() as usize,
                g[1].as_u64().unwrap() as usize,
            )
        })
        .collect();
    let cfg = BtConfig {
        prior_games: v["prior_games"].as_f64().unwrap(),
        bootstrap: 50,
        ..BtConfig::default()
    };
    let elo = bt_mle(n, &games, &cfg, Some(anchor), 1000.0);
    let sides = bounded(n, &games, Some(anchor));
    let fit = bt_fit(n, &games, &cfg, Some(anchor), 1000.0);
    for i in 0..n {
        let want = v["elo"][i].as_f64().unwrap();
        assert!((elo[i] - want).abs() < 0.01, "{i}: {} vs {want}", elo[i]);
        let want: [bool; 2] = [
            v["bounded"][i][0].as_bool().unwrap(),
            v["bounded"][i][1].as_bool().unwrap(),
        ];
        assert_eq!(sides[i], want, "player {i}'s bounded sides");
        assert_eq!(
            [fit.lo95[i].is_some(), fit.hi95[i].is_some()],
            want,
            "player {i}'s interval is open exactly where the games do not bound it"
        );
    }
}
