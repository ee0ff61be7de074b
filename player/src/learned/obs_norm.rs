//! Running observation statistics, frozen in a checkpoint so inference normalises as
//! training did.

use serde::{Deserialize, Serialize};

/// Running mean and variance of observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsNorm {
    /// Samples seen.
    pub count: f64,
    /// Per-feature mean.
    pub mean: Vec<f64>,
    /// Per-feature variance.
    pub var: Vec<f64>,
}

/// Normalised observations are clipped to this many standard deviations (rsl_rl: 5 to 10).
pub const OBS_CLIP: f32 = 5.0;
/// Added to the variance before dividing (rsl_rl's EmpiricalNormalization: 1e-2), so nearly
/// constant features are not blown up into noise.
pub const OBS_VAR_EPS: f64 = 1e-2;

impl ObsNorm {
    /// No samples yet (identity until updated).
    pub fn new(dim: usize) -> Self {
        Self {
            count: 0.0,
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
        }
    }

    /// Folds in a batch of rows of `dim` features (Chan et al.'s parallel update).
    pub fn update(&mut self, rows: &[f32]) {
        let d = self.mean.len();
        let n = (rows.len() / d.max(1)) as f64;
        if n == 0.0 {
            return;
        }
        let mut bm = vec![0.0; d];
        for r in rows.chunks(d) {
            for (m, &x) in bm.iter_mut().zip(r) {
                *m += f64::from(x) / n;
            }
        }
        let mut bv = vec![0.0; d];
        for r in rows.chunks(d) {
            for ((v, &x), m) in bv.iter_mut().zip(r).zip(&bm) {
                *v += (f64::from(x) - m).powi(2) / n;
            }
        }
        let total = self.count + n;
        for k in 0..d {
            let delta = bm[k] - self.mean[k];
            let m2 = self.var[k] * self.count + bv[k] * n + delta * delta * self.count * n / total;
            self.mean[k] += delta * n / total;
            self.var[k] = m2 / total;
        }
        self.count = total;
    }

    /// Normalises a row in place.
    pub fn apply(&self, row: &mut [f32]) {
        for ((x, m), v) in row.iter_mut().zip(&self.mean).zip(&self.var) {
            let z = (f64::from(*x) - m) / (v + OBS_VAR_EPS).sqrt();
            *x = (z as f32).clamp(-OBS_CLIP, OBS_CLIP);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_statistics_match_the_batch_statistics() {
        let rows: Vec<f32> = (0..40)
            .map(|i| (i as f32 * 0.37).sin() * 3.0 + (i % 2) as f32)
            .collect();
        let mut a = ObsNorm::new(2);
        a.update(&rows[..16]);
        a.update(&rows[16..]);
        let mut b = ObsNorm::new(2);
        b.update(&rows);
        for k in 0..2 {
            assert!((a.mean[k] - b.mean[k]).abs() < 1e-9 && (a.var[k] - b.var[k]).abs() < 1e-9);
        }
        let col: Vec<f64> = rows.iter().step_by(2).map(|&x| f64::from(x)).collect();
        let m = col.iter().sum::<f64>() / 20.0;
        assert!((b.mean[0] - m).abs() < 1e-9);
    }
}
