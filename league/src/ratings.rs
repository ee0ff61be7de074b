//! Ratings: online Elo with a fixed anchor, and a Bradley-Terry maximum-likelihood fit over the
//! whole match log with a weak prior and bootstrap 95 % intervals.
//!
//! Both are on the Elo scale: `P(i beats j) = 1 / (1 + 10^((r_j - r_i) / 400))`.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Elo settings.
#[derive(Debug, Clone, PartialEq)]
pub struct EloConfig {
    /// Update step (FIDE uses 10-40; 16 keeps the online estimate steady over many matches).
    pub k: f64,
    /// Rating of a player's first game, and the anchor's fixed rating.
    pub initial: f64,
}

impl Default for EloConfig {
    fn default() -> Self {
        Self {
            k: 16.0,
            initial: 1000.0,
        }
    }
}

/// Win probability of rating `a` against `b` on the Elo scale.
pub fn p_win(a: f64, b: f64) -> f64 {
    1.0 / (1.0 + 10f64.powf((b - a) / 400.0))
}

/// One result's Elo update: the ratings of A and B, which of them are anchors (they never
/// move), the winner (0 = A), and the K factor, to the new ratings.
pub fn elo_update(cur: [f64; 2], anchors: [bool; 2], winner: u8, k: f64) -> [f64; 2] {
    let (w, l) = (usize::from(winner), 1 - usize::from(winner));
    let delta = k * (1.0 - p_win(cur[w], cur[l]));
    let mut new = cur;
    if !anchors[w] {
        new[w] += delta;
    }
    if !anchors[l] {
        new[l] -= delta;
    }
    new
}

/// One game for the Bradley-Terry fit: indices of winner and loser.
pub type Game = (usize, usize);

/// Bradley-Terry settings.
#[derive(Debug, Clone, PartialEq)]
pub struct BtConfig {
    /// Weak prior: each player (the anchor included) is credited this many virtual wins and
    /// losses against a virtual opponent of strength 1, so a player who never wins still gets a
    /// finite rating (whose open side [`bt_fit`] reports).
    pub prior_games: f64,
    /// Most MM iterations (Hunter 2004) per fit; each stops earlier once converged
    /// ([`BT_TOLERANCE`], [`BT_BOOTSTRAP_TOLERANCE`]).
    pub iterations: usize,
    /// Bootstrap resamples for the intervals.
    pub bootstrap: usize,
    /// Seed of the resampling.
    pub seed: u64,
}

impl Default for BtConfig {
    fn default() -> Self {
        Self {
            prior_games: 1.0,
            iterations: 1_000,
            bootstrap: 200,
            seed: 1,
        }
    }
}

/// A Bradley-Terry fit with 95 % intervals (Elo scale).
#[derive(Debug, Clone, PartialEq)]
pub struct BtFit {
    /// Ratings, one per player. Where the games do not bound a player on a side (see
    /// [`bounded`]) the estimate is the prior's: its `prior_games` virtual wins and losses
    /// against the virtual player of strength 1 that every player, the anchor included, meets.
    pub rating: Vec<f64>,
    /// Lower end of the bootstrap 95 % interval; `None` where the games give no lower bound
    /// (the player never won, or no chain of wins leads from it to the anchor).
    pub lo95: Vec<Option<f64>>,
    /// Upper end; `None` where the games give no upper bound (the player never lost, or no
    /// chain of losses leads from it to the anchor).
    pub hi95: Vec<Option<f64>>,
}

/// One player's fitted rating as the league serves it (Elo scale).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BtRating {
    /// The estimate (the prior's where a side is open; see [`BtFit::rating`]).
    pub rating: f64,
    /// Lower end of the 95 % interval; `None`: open (the games give no lower bound).
    pub lo95: Option<f64>,
    /// Upper end; `None`: open.
    pub hi95: Option<f64>,
}

impl BtFit {
    /// Player `i`'s rating and interval.
    pub fn of(&self, i: usize) -> BtRating {
        BtRating {
            rating: self.rating[i],
            lo95: self.lo95[i],
            hi95: self.hi95[i],
        }
    }
}

/// Which sides of each player's rating the games bound, without the prior: `[below,
/// above]`. The maximum-likelihood Bradley-Terry rating of `i` relative to the anchor is
/// bounded above exactly when a chain "the anchor beat j1, j1 beat j2, ..., jk beat i"
/// exists (else the players no such chain reaches never lost to the rest, and the
/// likelihood grows without end as they all move up together), and bounded below when a
/// chain of wins leads from `i` to the anchor (Zermelo 1929; Ford 1957; Hunter 2004,
/// assumption 1, is the same condition for every player at once). With no anchor the
/// ratings are relative to their mean, and a side is bounded when the chains reach `i`
/// from every player (above) or every player from `i` (below).
pub fn bounded(n: usize, games: &[Game], anchor: Option<usize>) -> Vec<[bool; 2]> {
    // beat[w] holds the players w beat; lost[l] the players l lost to.
    let mut beat = vec![Vec::new(); n];
    let mut lost = vec![Vec::new(); n];
    for &(w, l) in games {
        if w < n && l < n && w != l {
            beat[w].push(l);
            lost[l].push(w);
        }
    }
    // One edge per pair: a long log repeats them, and each search walks every edge.
    for list in beat.iter_mut().chain(lost.iter_mut()) {
        list.sort_unstable();
        list.dedup();
    }
    let reach = |from: usize, edges: &[Vec<usize>]| {
        let mut seen = vec![false; n];
        let mut stack = vec![from];
        seen[from] = true;
        while let Some(v) = stack.pop() {
            for &u in &edges[v] {
                if !seen[u] {
                    seen[u] = true;
                    stack.push(u);
                }
            }
        }
        seen
    };
    match anchor {
        Some(a) if a < n => {
            // Above: reached from the anchor along "beat"; below: the anchor reached from i,
            // that is, i reached from the anchor along "lost to".
            let above = reach(a, &beat);
            let below = reach(a, &lost);
            (0..n).map(|i| [below[i], above[i]]).collect()
        }
        _ => {
            let mut out = vec![[true; 2]; n];
            for v in 0..n {
                let down = reach(v, &beat);
                let up = reach(v, &lost);
                for i in 0..n {
                    // v beats its way down to i: i bounded above by v; v reached from i
                    // by i's wins: i bounded below by v.
                    out[i][1] &= down[i];
                    out[i][0] &= up[i];
                }
            }
            out
        }
    }
}

/// Relative change of every strength below which the MM iteration of the fit has converged.
pub const BT_TOLERANCE: f64 = 1e-9;
/// The same for each bootstrap resample, which starts from the fit and only needs to move by
/// the resample's difference (1e-6 is under 0.001 Elo per step).
pub const BT_BOOTSTRAP_TOLERANCE: f64 = 1e-6;
/// Most MM iterations of one bootstrap resample.
pub const BT_BOOTSTRAP_ITERATIONS: usize = 100;

/// Hunter's MM iteration from `gamma`: `wins[i]` (prior included), `pairs` (i, j, games).
fn mm(
    wins: &[f64],
    pairs: &[(usize, usize, f64)],
    prior: f64,
    iterations: usize,
    tolerance: f64,
    gamma: &mut [f64],
) {
    let n = wins.len();
    let mut denom = vec![0.0; n];
    for _ in 0..iterations {
        denom.iter_mut().for_each(|d| *d = 0.0);
        for &(i, j, c) in pairs {
            let s = c / (gamma[i] + gamma[j]);
            denom[i] += s;
            denom[j] += s;
        }
        // The prior: virtual wins and losses (prior_games of each) against strength 1.
        let mut change = 0.0f64;
        for i in 0..n {
            denom[i] += 2.0 * prior / (gamma[i] + 1.0);
            let g = wins[i] / denom[i];
            change = change.max((g / gamma[i] - 1.0).abs());
            gamma[i] = g;
        }
        if change < tolerance {
            break;
        }
    }
}

/// Games as counts: directed (winner, loser, wins) and, for each, its undirected pair's index.
struct Tally {
    directed: Vec<(usize, usize, f64, usize)>,
    pairs: Vec<(usize, usize, f64)>,
}

fn tally(n: usize, games: &[Game]) -> Tally {
    let mut directed: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for &(w, l) in games {
        if w < n && l < n && w != l {
            *directed.entry((w, l)).or_default() += 1.0;
        }
    }
    let mut index: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut pairs = Vec::new();
    let directed = directed
        .into_iter()
        .map(|((w, l), c)| {
            let key = (w.min(l), w.max(l));
            let k = *index.entry(key).or_insert_with(|| {
                pairs.push((key.0, key.1, 0.0));
                pairs.len() - 1
            });
            pairs[k].2 += c;
            (w, l, c, k)
        })
        .collect();
    Tally { directed, pairs }
}

impl Tally {
    fn wins(&self, n: usize, prior: f64, counts: impl Iterator<Item = f64>) -> Vec<f64> {
        let mut wins = vec![prior; n];
        for (&(w, _, _, _), c) in self.directed.iter().zip(counts) {
            wins[w] += c;
        }
        wins
    }
}

fn to_elo(gamma: &[f64], anchor: Option<usize>, anchor_rating: f64) -> Vec<f64> {
    let n = gamma.len();
    let elo: Vec<f64> = gamma.iter().map(|g| 400.0 * g.log10()).collect();
    let shift = match anchor {
        Some(a) if a < n => anchor_rating - elo[a],
        _ => anchor_rating - elo.iter().sum::<f64>() / n.max(1) as f64,
    };
    elo.iter().map(|r| r + shift).collect()
}

/// Maximum-likelihood strengths by Hunter's MM algorithm (2004), with the prior as games
/// against a virtual player of strength 1; returned on the Elo scale with `anchor` (if any) at
/// `anchor_rating`, else with the mean at `anchor_rating`.
pub fn bt_mle(
    n: usize,
    games: &[Game],
    cfg: &BtConfig,
    anchor: Option<usize>,
    anchor_rating: f64,
) -> Vec<f64> {
    let (_, gamma) = mle(n, games, cfg);
    to_elo(&gamma, anchor, anchor_rating)
}

/// The tally of the games and the fitted strengths.
fn mle(n: usize, games: &[Game], cfg: &BtConfig) -> (Tally, Vec<f64>) {
    let t = tally(n, games);
    let wins = t.wins(n, cfg.prior_games, t.directed.iter().map(|d| d.2));
    let mut gamma = vec![1.0f64; n];
    mm(
        &wins,
        &t.pairs,
        cfg.prior_games,
        cfg.iterations,
        BT_TOLERANCE,
        &mut gamma,
    );
    (t, gamma)
}

/// The fit and its bootstrap 95 % intervals. Resampling the games with replacement is done as
/// the Poisson bootstrap (Hanley & MacGibbon 2006): each (winner, loser) count `c` is redrawn as
/// Poisson(c), which matches resampling for large logs and costs one draw per pair instead of one
/// per game. Each resample's iteration starts from the fit, so it converges in a few steps.
pub fn bt_fit(
    n: usize,
    games: &[Game],
    cfg: &BtConfig,
    anchor: Option<usize>,
    anchor_rating: f64,
) -> BtFit {
    use rand_distr::{Distribution, Poisson};
    let (t, mle) = mle(n, games, cfg);
    let rating = to_elo(&mle, anchor, anchor_rating);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let dists: Vec<Option<Poisson<f64>>> =
        t.directed.iter().map(|d| Poisson::new(d.2).ok()).collect();
    let mut samples: Vec<Vec<f64>> = vec![Vec::with_capacity(cfg.bootstrap); n];
    let mut counts = vec![0.0; t.directed.len()];
    let mut pairs = t.pairs.clone();
    for _ in 0..cfg.bootstrap {
        for (c, d) in counts.iter_mut().zip(&dists) {
            *c = d.as_ref().map_or(0.0, |d| d.sample(&mut rng));
        }
        pairs.iter_mut().for_each(|p| p.2 = 0.0);
        for (d, c) in t.directed.iter().zip(&counts) {
            pairs[d.3].2 += c;
        }
        let w = t.wins(n, cfg.prior_games, counts.iter().copied());
        let mut gamma = mle.clone();
        mm(
            &w,
            &pairs,
            cfg.prior_games,
            BT_BOOTSTRAP_ITERATIONS.min(cfg.iterations),
            BT_BOOTSTRAP_TOLERANCE,
            &mut gamma,
        );
        for (s, v) in samples
            .iter_mut()
            .zip(to_elo(&gamma, anchor, anchor_rating))
        {
            s.push(v);
        }
    }
    let q = |v: &mut Vec<f64>, f: f64| {
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        v[((v.len() - 1) as f64 * f).round() as usize]
    };
    let mut lo95 = Vec::with_capacity(n);
    let mut hi95 = Vec::with_capacity(n);
    // Each resample's iteration stops within its tolerance of its optimum, so a resample equal
    // to the data can land a hair beside the fit: the interval is widened to hold the fit itself.
    // A side the games do not bound is open: the bootstrap's quantile there is the prior's.
    let sides = bounded(n, games, anchor);
    for ((s, r), [below, above]) in samples.iter_mut().zip(&rating).zip(sides) {
        lo95.push(below.then(|| q(s, 0.025).min(*r)));
        hi95.push(above.then(|| q(s, 0.975).max(*r)));
    }
    BtFit { rating, lo95, hi95 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn elo_moves_both_players_by_the_same_amount_and_never_the_anchor() {
        let k = EloConfig::default().k;
        let [a, b] = elo_update([1000.0, 1000.0], [false, false], 0, k);
        // Equal ratings: the winner gains k/2.
        assert!((a - 1008.0).abs() < 1e-9);
        assert!((b - 992.0).abs() < 1e-9);
        let [a2, anchor] = elo_update([a, 1000.0], [false, true], 0, k);
        let [anchor2, _] = elo_update([anchor, b], [true, false], 0, k);
        assert!(a2 > a);
        assert_eq!(anchor2, 1000.0);
    }

    #[test]
    fn bradley_terry_recovers_known_strengths() {
        // Three players 0, 200 and 400 Elo apart: simulate many games, fit, compare.
        let truth = [1000.0, 1200.0, 1400.0];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut games = vec![];
        for _ in 0..6000 {
            let i = rng.random_range(0..3);
            let j = (i + rng.random_range(1..3)) % 3;
            if rng.random::<f64>() < p_win(truth[i], truth[j]) {
                games.push((i, j));
            } else {
                games.push((j, i));
            }
        }
        let cfg = BtConfig {
            bootstrap: 50,
            ..BtConfig::default()
        };
        let fit = bt_fit(3, &games, &cfg, Some(0), 1000.0);
        for (k, &t) in truth.iter().enumerate() {
            assert!(
                (fit.rating[k] - t).abs() < 25.0,
                "{k}: {} vs {t}",
                fit.rating[k]
            );
            let (lo, hi) = (fit.lo95[k].unwrap(), fit.hi95[k].unwrap());
            assert!(lo <= fit.rating[k] && fit.rating[k] <= hi);
        }
        assert!(
            fit.lo95[2].unwrap() > fit.hi95[1].unwrap(),
            "400 vs 200 is resolved"
        );
    }

    #[test]
    fn a_player_who_never_wins_gets_a_finite_rating() {
        let games: Vec<Game> = (0..50).map(|_| (0, 1)).collect();
        let r = bt_mle(2, &games, &BtConfig::default(), Some(0), 1000.0);
        assert!(r[1].is_finite() && r[1] < 700.0, "{r:?}");
    }

    #[test]
    fn a_player_who_never_wins_or_never_loses_has_an_open_interval_on_that_side() {
        // 0 the anchor; 1 and 0 trade wins; 2 only loses; 3 only wins; 4 and 5 play only
        // each other (both directions), cut off from the anchor.
        let mut games: Vec<Game> = vec![(0, 1), (1, 0), (0, 1)];
        games.extend([(0, 2), (1, 2), (3, 0), (3, 1), (4, 5), (5, 4)]);
        let sides = bounded(6, &games, Some(0));
        assert_eq!(
            sides,
            vec![
                [true, true],
                [true, true],
                [false, true],
                [true, false],
                [false, false],
                [false, false]
            ]
        );
        let fit = bt_fit(6, &games, &BtConfig::default(), Some(0), 1000.0);
        for (k, [below, above]) in sides.iter().enumerate() {
            assert_eq!(fit.lo95[k].is_some(), *below, "{k}");
            assert_eq!(fit.hi95[k].is_some(), *above, "{k}");
        }
        // A chain reaches further: 6 lost only to 2, who lost to the anchor: bounded above.
        games.push((2, 6));
        assert_eq!(bounded(7, &games, Some(0))[6], [false, true]);
        // With no anchor, the ratings are relative to the mean: only a strongly connected
        // league is bounded: here 3 never lost, so everyone else can sink against it, and 2
        // never won, so it can sink against everyone; every chain of wins reaches 2 (its upper
        // side is bounded) and 3's wins reach everyone (its lower side is).
        let sides = bounded(4, &[(0, 1), (1, 0), (0, 2), (3, 0)], None);
        assert_eq!(
            sides,
            vec![[false, false], [false, false], [false, true], [true, false]]
        );
        let sides = bounded(3, &[(0, 1), (1, 2), (2, 0)], None);
        assert_eq!(sides, vec![[true; 2]; 3]);
    }
}
