//! Opponent choice by prioritized fictitious self-play (AlphaStar, Vinyals et al. 2019): a
//! learning player meets opponent `j` with probability proportional to `f(p_j)`, where `p_j` is
//! its estimated chance of beating `j` from the current ratings, plus a share of latest-vs-latest
//! self-play.

use rand::Rng;

use crate::ratings::p_win;

/// The weighting `f(p)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weighting {
    /// `(1 - p)^2`: focus on opponents the player loses to (AlphaStar's "hard").
    Hard,
    /// `p (1 - p)`: focus on even opponents (AlphaStar's "variance").
    Variance,
}

impl Weighting {
    /// `f(p)`.
    pub fn f(self, p: f64) -> f64 {
        match self {
            Weighting::Hard => (1.0 - p).powi(2),
            Weighting::Variance => p * (1.0 - p),
        }
    }
}

/// Matchmaking settings for one player role.
#[derive(Debug, Clone, PartialEq)]
pub struct RoleConfig {
    /// PFSP weighting.
    pub weighting: Weighting,
    /// Share of matches played latest-vs-latest (self-play) instead of against the pool.
    pub self_play_share: f64,
}

impl RoleConfig {
    /// AlphaStar's main agents: 35 % self-play, the rest PFSP with the hard weighting.
    pub fn main() -> Self {
        Self {
            weighting: Weighting::Hard,
            self_play_share: 0.35,
        }
    }
    /// Exploiters: PFSP against the pool only, variance weighting.
    pub fn exploiter() -> Self {
        Self {
            weighting: Weighting::Variance,
            self_play_share: 0.0,
        }
    }
}

/// What to play.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    /// Latest version against itself.
    SelfPlay,
    /// The pool opponent at this index.
    Opponent(usize),
}

/// PFSP weights of the pool for a player rated `rating` (normalised; uniform if all are zero).
pub fn weights(rating: f64, pool: &[f64], w: Weighting) -> Vec<f64> {
    let raw: Vec<f64> = pool.iter().map(|&r| w.f(p_win(rating, r))).collect();
    let total: f64 = raw.iter().sum();
    if total > 0.0 {
        raw.iter().map(|x| x / total).collect()
    } else {
        vec![1.0 / pool.len().max(1) as f64; pool.len()]
    }
}

/// Draws a pick for a player rated `rating` against `pool` ratings.
pub fn pick(rating: f64, pool: &[f64], role: &RoleConfig, rng: &mut impl Rng) -> Pick {
    if pool.is_empty() || rng.random::<f64>() < role.self_play_share {
        return Pick::SelfPlay;
    }
    let w = weights(rating, pool, role.weighting);
    let mut u = rng.random::<f64>();
    for (i, wi) in w.iter().enumerate() {
        if u < *wi {
            return Pick::Opponent(i);
        }
        u -= wi;
    }
    Pick::Opponent(pool.len() - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn frequencies_follow_the_hard_weighting() {
        let me = 1100.0;
        let pool = [900.0, 1000.0, 1100.0, 1300.0, 1500.0];
        // Expected frequencies computed here from the ratings, not from `weights`.
        let f: Vec<f64> = pool
            .iter()
            .map(|&r| {
                let p = 1.0 / (1.0 + 10f64.powf((r - me) / 400.0));
                (1.0 - p) * (1.0 - p)
            })
            .collect();
        let total: f64 = f.iter().sum();
        let n = 50_000;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let role = RoleConfig {
            weighting: Weighting::Hard,
            self_play_share: 0.0,
        };
        let mut counts = [0usize; 5];
        for _ in 0..n {
            if let Pick::Opponent(i) = pick(me, &pool, &role, &mut rng) {
                counts[i] += 1;
            }
        }
        let chi2: f64 = counts
            .iter()
            .zip(&f)
            .map(|(&c, &fi)| {
                let e = n as f64 * fi / total;
                (c as f64 - e).powi(2) / e
            })
            .sum();
        // 4 degrees of freedom: the 99.9th percentile of chi-square is 18.47.
        assert!(chi2 < 18.47, "chi2 {chi2}, counts {counts:?}");
    }

    #[test]
    fn self_play_share_is_respected() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let role = RoleConfig::main();
        let n = 20_000;
        let sp = (0..n)
            .filter(|_| pick(1000.0, &[1000.0, 1200.0], &role, &mut rng) == Pick::SelfPlay)
            .count();
        let share = sp as f64 / n as f64;
        assert!((share - 0.35).abs() < 0.015, "{share}");
    }
}
