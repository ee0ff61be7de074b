//! `learner bench-vs-torch`: the same PPO update, with the learner's default configuration, in
//! burn (the backend `Device::default()` picks: Flex, pure Rust, in the default build) and in a
//! small PyTorch script (`learner/bench/ppo_torch.py`) run live with threads equal to the
//! cores. Both see synthetic rollouts of the same shapes; samples per second is rollout samples
//! over the median update time (each update makes `epochs` passes), and
//! `ratio = burn_samples_per_s / torch_samples_per_s`.

use std::time::Instant;

use burn::prelude::*;
use player::policy::{ActorCriticConfig, gaussian_log_prob};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::ppo::{Ppo, PpoConfig, Rollout};

/// What is benchmarked.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchShape {
    /// Observation features.
    pub obs_dim: usize,
    /// Action dimensions.
    pub act_dim: usize,
    /// Hidden layers of actor and critic.
    pub hidden: Vec<usize>,
    /// Environments x steps per update.
    pub envs: usize,
    /// Steps per environment per update.
    pub steps: usize,
    /// PPO hyperparameters (epochs, minibatches, ...).
    pub ppo: PpoConfig,
}

/// A synthetic rollout of `shape` (actions drawn from the model's own Gaussian).
pub fn synthetic_rollout(shape: &BenchShape, seed: u64) -> Rollout {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut normal = || -> f32 { StandardNormal.sample(&mut rng) };
    let n = shape.envs * shape.steps;
    let mut r = Rollout::new(
        shape.envs,
        shape.obs_dim,
        shape.act_dim,
        vec![0.0; shape.act_dim],
    );
    r.obs = (0..n * shape.obs_dim).map(|_| normal()).collect();
    r.means = (0..n * shape.act_dim).map(|_| 0.1 * normal()).collect();
    r.actions = r.means.iter().map(|m| m + normal()).collect();
    let (ad, log_std) = (shape.act_dim, r.log_std.clone());
    r.log_probs = (0..n)
        .map(|i| {
            let span = i * ad..(i + 1) * ad;
            gaussian_log_prob(&r.actions[span.clone()], &r.means[span], &log_std)
        })
        .collect();
    r.values = (0..n).map(|_| normal()).collect();
    r.rewards = (0..n).map(|_| normal()).collect();
    r.dones = (0..n).map(|i| (i / shape.envs) % 10 == 9).collect();
    r.last_values = (0..shape.envs).map(|_| normal()).collect();
    r
}

/// Median seconds of one burn update over `repeats` (after one warm-up update).
pub fn burn_update_s(shape: &BenchShape, repeats: usize) -> Result<Vec<f64>, crate::ppo::PpoError> {
    let device = Device::default().autodiff();
    let mut model = ActorCriticConfig::new(shape.obs_dim, shape.act_dim)
        .with_hidden(shape.hidden.clone())
        .init(&device);
    let mut ppo = Ppo::new(shape.ppo.clone());
    let rollout = synthetic_rollout(shape, 1);
    let mut times = Vec::with_capacity(repeats);
    for k in 0..=repeats {
        let t0 = Instant::now();
        let (next, _) = ppo.update(model, &rollout, &device)?;
        model = next;
        if k > 0 {
            times.push(t0.elapsed().as_secs_f64());
        }
    }
    Ok(times)
}
