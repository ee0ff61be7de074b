//! Statistics for evaluation claims: Wilson score intervals for rates, and the generalized
//! sequential probability ratio test (GSPRT) on paired games as chess-engine testing frameworks
//! run it (fishtest; Van den Bergh, "A practical introduction to the GSPRT"): the log-likelihood
//! ratio of two hypotheses about the expected score of a pair of games, each the multinomial
//! maximum likelihood under its mean constraint.

/// The 0.975 quantile of the standard normal distribution (two-sided 95 %).
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval for `k` successes in `n` trials at normal quantile `z` (Wilson 1927).
/// `n = 0` gives `[0, 1]`.
pub fn wilson(k: u64, n: u64, z: f64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// The expected score of a side `elo` points stronger (logistic Elo).
pub fn score_of_elo(elo: f64) -> f64 {
    1.0 / (1.0 + 10f64.powf(-elo / 400.0))
}

/// The Elo difference of an expected score.
pub fn elo_of_score(s: f64) -> f64 {
    let s = s.clamp(1e-9, 1.0 - 1e-9);
    -400.0 * (1.0 / s - 1.0).log10()
}

/// The pentanomial outcome counts of game pairs: pairs scoring 0, 0.5, 1, 1.5 and 2 points
/// (table tennis has no draws, so only 0, 1 and 2 occur; the general form is kept).
pub type Pentanomial = [u64; 5];

/// Pair scores, per game (0, 0.25, 0.5, 0.75, 1).
const PAIR_SCORE: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

/// The maximum-likelihood distribution over the outcomes with mean score `s`, given the observed
/// frequencies `p` (fishtest's `MLE_expected`): `p_i / (1 + lambda (a_i - s))` with `lambda`
/// solving the mean constraint.
fn mle_with_mean(p: &[f64; 5], s: f64) -> [f64; 5] {
    let d: Vec<f64> = PAIR_SCORE.iter().map(|a| a - s).collect();
    let f = |l: f64| -> f64 {
        p.iter()
            .zip(&d)
            .filter(|(pi, _)| **pi > 0.0)
            .map(|(pi, di)| pi * di / (1.0 + l * di))
            .sum()
    };
    // lambda keeps every 1 + lambda d_i > 0 over the observed outcomes.
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (pi, di) in p.iter().zip(&d) {
        if *pi > 0.0 {
            if *di > 0.0 {
                lo = lo.max(-1.0 / di);
            } else if *di < 0.0 {
                hi = hi.min(-1.0 / di);
            }
        }
    }
    let eps = 1e-12;
    let (mut a, mut b) = (
        if lo.is_finite() { lo + eps } else { -1e6 },
        if hi.is_finite() { hi - eps } else { 1e6 },
    );
    // f is decreasing in lambda: bisection.
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    let l = 0.5 * (a + b);
    let mut q = [0.0; 5];
    for i in 0..5 {
        if p[i] > 0.0 {
            q[i] = p[i] / (1.0 + l * d[i]);
        }
    }
    let total: f64 = q.iter().sum();
    q.map(|x| x / total)
}

/// Counts of 0 are taken as this, as fishtest does, so a run of identical pair outcomes (every
/// pair won) still gives a finite, growing LLR.
pub const LLR_ZERO_COUNT: f64 = 1e-3;

/// The GSPRT log-likelihood ratio of H1 (the first side is `elo1` stronger) against H0 (`elo0`)
/// over paired games; 0 without data.
pub fn llr(pairs: &Pentanomial, elo0: f64, elo1: f64) -> f64 {
    if pairs.iter().sum::<u64>() == 0 {
        return 0.0;
    }
    let counts = pairs.map(|c| if c == 0 { LLR_ZERO_COUNT } else { c as f64 });
    let n: f64 = counts.iter().sum();
    let p = counts.map(|c| c / n);
    let (s0, s1) = (score_of_elo(elo0), score_of_elo(elo1));
    let q0 = mle_with_mean(&p, s0);
    let q1 = mle_with_mean(&p, s1);
    n * (0..5)
        .map(|i| p[i] * (q1[i].ln() - q0[i].ln()))
        .sum::<f64>()
}

/// The SPRT's bounds for error rates `alpha` (false H1) and `beta` (false H0): accept H0 below
/// `ln(beta / (1 - alpha))`, H1 above `ln((1 - beta) / alpha)` (Wald 1945).
pub fn sprt_bounds(alpha: f64, beta: f64) -> [f64; 2] {
    [(beta / (1.0 - alpha)).ln(), ((1.0 - beta) / alpha).ln()]
}

/// Where a sequential test stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SprtState {
    /// Keep playing.
    Continue,
    /// H0 accepted (not `elo1` stronger).
    H0,
    /// H1 accepted.
    H1,
}

/// The decision for an LLR.
pub fn sprt_state(llr: f64, bounds: [f64; 2]) -> SprtState {
    if llr <= bounds[0] {
        SprtState::H0
    } else if llr >= bounds[1] {
        SprtState::H1
    } else {
        SprtState::Continue
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Runs the SPRT on pairs drawn from a player `true_elo` stronger (no draws: each game won
    /// with the Elo probability); returns the decision and the pairs it took.
    fn run(true_elo: f64, elo0: f64, elo1: f64, seed: u64) -> (SprtState, u32) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let p = score_of_elo(true_elo);
        let bounds = sprt_bounds(0.05, 0.05);
        let mut pairs: Pentanomial = [0; 5];
        for n in 1..=20_000 {
            let won = usize::from(rng.random::<f64>() < p) + usize::from(rng.random::<f64>() < p);
            pairs[2 * won] += 1;
            let s = sprt_state(llr(&pairs, elo0, elo1), bounds);
            if s != SprtState::Continue {
                return (s, n);
            }
        }
        (SprtState::Continue, 20_000)
    }

    #[test]
    fn the_sprt_accepts_the_true_hypothesis_at_about_its_error_rates() {
        // 40 independent runs each way: with alpha = beta = 0.05 a wrong decision is rare.
        let h1 = (0..40)
            .filter(|&s| run(60.0, 0.0, 30.0, s).0 == SprtState::H1)
            .count();
        let h0 = (0..40)
            .filter(|&s| run(-30.0, 0.0, 30.0, 100 + s).0 == SprtState::H0)
            .count();
        assert!(h1 >= 36, "H1 accepted in {h1}/40 runs at +60 Elo");
        assert!(h0 >= 36, "H0 accepted in {h0}/40 runs at -30 Elo");
    }

    #[test]
    fn scores_and_elo_round_trip() {
        for e in [-400.0, -50.0, 0.0, 30.0, 400.0] {
            assert!((elo_of_score(score_of_elo(e)) - e).abs() < 1e-9);
        }
        assert_eq!(llr(&[0; 5], 0.0, 10.0), 0.0);
    }
}
