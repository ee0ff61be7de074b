//! The online ball predictor of the flat predictive family (the k1_tt report's predictor
//! runner): an MLP ([64, 64], ELU) from a player's short ball history
//! ([`player::learned::BallHistory`]) to the ball's displacement [`PREDICT_HORIZON_STEPS`]
//! control steps later, trained by mean-squared-error regression beside the policy on the
//! labels the rollouts themselves produce (the position the player observed that many steps
//! later in the same live rally). Its gradients are its own: PPO's loss never reaches it.

use std::collections::VecDeque;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use player::learned::{BallHistory, PREDICT_HORIZON_STEPS, PREDICTOR_IN};
use player::policy::{Mlp, PREDICTOR_OUT};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// Labelled pairs kept for training (the newest).
pub const PREDICTOR_PAIRS_MAX: usize = 20_000;
/// Predictor learning rate (Adam; chosen).
pub const PREDICTOR_LR: f64 = 1e-3;
/// Minibatch size of a predictor epoch.
pub const PREDICTOR_BATCH: usize = 512;

/// The predictor, its optimiser, and the pairs waiting for their labels.
pub struct OnlinePredictor {
    /// The network (on the autodiff device).
    pub model: Mlp,
    optim: ModuleOptimizer,
    /// Per environment: (features, position) of the last steps, oldest first.
    pending: Vec<VecDeque<([f32; PREDICTOR_IN], [f32; 3])>>,
    pairs: VecDeque<([f32; PREDICTOR_IN], [f32; PREDICTOR_OUT])>,
    rng: ChaCha8Rng,
}

impl std::fmt::Debug for OnlinePredictor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnlinePredictor")
            .field("pairs", &self.pairs.len())
            .finish_non_exhaustive()
    }
}

fn rows(data: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
    let n = data.len() / cols;
    Tensor::from_data(TensorData::new(data, [n, cols]), device)
}

impl OnlinePredictor {
    /// Starts from `model` for `envs` environments.
    pub fn new(model: Mlp, envs: usize, seed: u64) -> Self {
        Self {
            model,
            optim: AdamConfig::new().init(),
            pending: vec![VecDeque::new(); envs],
            pairs: VecDeque::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Displacements predicted for every environment's history, `[envs x 3]`.
    pub fn predict(&self, histories: &[&BallHistory], device: &Device) -> Vec<f32> {
        let f: Vec<f32> = histories.iter().flat_map(|h| h.features()).collect();
        self.model
            .forward(rows(f, PREDICTOR_IN, device))
            .detach()
            .into_data()
            .try_to_vec()
            .unwrap_or_else(|_| vec![0.0; 3 * histories.len()])
    }

    /// Records environment `env`'s history after a step; a rally end (or the ball out of
    /// sight) drops what waits, since its future is another rally's.
    pub fn observe(&mut self, env: usize, history: &BallHistory, rally_end: bool) {
        let q = &mut self.pending[env];
        match history.latest() {
            Some(pos) if !rally_end => {
                q.push_back((history.features(), pos));
                if q.len() > PREDICT_HORIZON_STEPS
                    && let Some((f, then)) = q.pop_front()
                {
                    self.pairs
                        .push_back((f, [0, 1, 2].map(|i| pos[i] - then[i])));
                    if self.pairs.len() > PREDICTOR_PAIRS_MAX {
                        self.pairs.pop_front();
                    }
                }
            }
            _ => q.clear(),
        }
    }

    /// Drops every pair waiting for its label (the arenas were replaced).
    pub fn reset_pending(mut self) -> Self {
        for q in &mut self.pending {
            q.clear();
        }
        self
    }

    /// Labelled pairs held.
    pub fn pairs(&self) -> usize {
        self.pairs.len()
    }

    /// `epochs` passes of Adam over the held pairs; returns the mean squared error of the
    /// last pass (m^2, before its steps), or None with no pairs.
    pub fn fit(&mut self, epochs: usize, device: &Device) -> Option<f32> {
        if self.pairs.is_empty() {
            return None;
        }
        let mut order: Vec<usize> = (0..self.pairs.len()).collect();
        let mut last = None;
        for _ in 0..epochs {
            order.shuffle(&mut self.rng);
            let (mut sum, mut n) = (0.0f32, 0usize);
            for idx in order.chunks(PREDICTOR_BATCH) {
                let x: Vec<f32> = idx.iter().flat_map(|&i| self.pairs[i].0).collect();
                let y: Vec<f32> = idx.iter().flat_map(|&i| self.pairs[i].1).collect();
                let err = self.model.forward(rows(x, PREDICTOR_IN, device))
                    - rows(y, PREDICTOR_OUT, device);
                let loss = err.powi_scalar(2).mean();
                let l: f32 = loss.clone().into_scalar();
                if !l.is_finite() {
                    return None;
                }
                sum += l * idx.len() as f32;
                n += idx.len();
                let grads = GradientsParams::from_grads(loss.backward(), &self.model);
                self.model = self.optim.step(PREDICTOR_LR, self.model.clone(), grads);
            }
            last = Some(sum / n.max(1) as f32);
        }
        last
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arena::Observation;

    #[test]
    fn the_predictor_learns_a_constant_velocity_flight() {
        let device = Device::default().autodiff();
        let mut p = OnlinePredictor::new(Mlp::new(PREDICTOR_IN, &[64, 64], 3, &device), 1, 1);
        // Balls flying at 5 m/s along -x from random starts, 50 Hz: in 10 steps they move
        // 1.0 m; rallies of 30 steps.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for rally in 0..60 {
            let mut h = BallHistory::default();
            let y0 = rand::Rng::random_range(&mut rng, -0.5f32..0.5);
            for t in 0..30 {
                let mut o = Observation {
                    in_play: true,
                    ..Observation::default()
                };
                o.ball.visible = true;
                o.ball.pos = [2.0 - 0.1 * t as f32, y0, 1.0 + 0.01 * rally as f32];
                h.push(&o);
                p.observe(0, &h, t == 29);
            }
        }
        assert_eq!(p.pairs(), 60 * (29 - PREDICT_HORIZON_STEPS));
        let before = p.fit(1, &device).unwrap();
        let after = p.fit(30, &device).unwrap();
        assert!(after < 0.05 * before, "mse {before} -> {after}");
        assert!(after < 0.01, "mse {after} m^2");
    }
}
