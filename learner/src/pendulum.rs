//! An independent reference for the PPO update: gymnasium's `Pendulum-v1`, written out here,
//! trained by this crate's [`Ppo`] with the hyperparameters, network and sample budget that
//! `learner/tools/sb3_pendulum.py` gives Stable-Baselines3's PPO on gymnasium's own pendulum.
//!
//! The task is the swing-up of a pendulum by a bounded torque (gymnasium 1.x,
//! `gymnasium/envs/classic_control/pendulum.py`): observation `(cos th, sin th, th_dot)`,
//! action a torque in `[-2, 2]`, reward `-(th^2 + 0.1 th_dot^2 + 0.001 u^2)` with `th`
//! wrapped to `[-pi, pi)`, episodes truncated after 200 steps and never terminated.

use std::time::Instant;

use burn::prelude::*;
use player::policy::{ActorCritic, ActorCriticConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::ppo::{Ppo, PpoConfig, Rollout, Transition};
use player::policy::sample_gaussian;

/// Gymnasium's pendulum constants (`PendulumEnv.__init__`, defaults).
pub mod consts {
    /// Largest angular speed (rad/s).
    pub const SPEED_MAX_RADPS: f64 = 8.0;
    /// Largest torque (N m).
    pub const TORQUE_MAX_NM: f64 = 2.0;
    /// Step (s).
    pub const DT_S: f64 = 0.05;
    /// Gravity (m/s^2; gymnasium's default `g=10.0`).
    pub const G_MPS2: f64 = 10.0;
    /// Mass (kg).
    pub const MASS_KG: f64 = 1.0;
    /// Length (m).
    pub const LENGTH_M: f64 = 1.0;
    /// Steps per episode (the registered `max_episode_steps`).
    pub const EPISODE_STEPS: u32 = 200;
}

/// One pendulum.
#[derive(Debug, Clone, PartialEq)]
pub struct Pendulum {
    /// Angle (rad, 0 upright).
    pub th: f64,
    /// Angular speed (rad/s).
    pub th_dot: f64,
    /// Steps taken in this episode.
    pub steps: u32,
}

/// `x` wrapped to `[-pi, pi)` (gymnasium's `angle_normalize`).
pub fn angle_normalize(x: f64) -> f64 {
    use std::f64::consts::PI;
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Pendulum {
    /// A pendulum at a random start: angle uniform in `[-pi, pi]`, speed in `[-1, 1]`
    /// (gymnasium's `reset`).
    pub fn reset(rng: &mut impl Rng) -> Self {
        use std::f64::consts::PI;
        Self {
            th: rng.random_range(-PI..=PI),
            th_dot: rng.random_range(-1.0..=1.0),
            steps: 0,
        }
    }

    /// The observation `(cos th, sin th, th_dot)`.
    pub fn obs(&self) -> [f32; 3] {
        [
            self.th.cos() as f32,
            self.th.sin() as f32,
            self.th_dot as f32,
        ]
    }

    /// One step under torque `u` (clipped to the limit): the reward and whether the episode
    /// was truncated by its step limit.
    pub fn step(&mut self, u: f64) -> (f64, bool) {
        use consts::*;
        let u = u.clamp(-TORQUE_MAX_NM, TORQUE_MAX_NM);
        let th = self.th;
        let cost = angle_normalize(th).powi(2) + 0.1 * self.th_dot.powi(2) + 0.001 * u * u;
        let dd =
            3.0 * G_MPS2 / (2.0 * LENGTH_M) * th.sin() + 3.0 / (MASS_KG * LENGTH_M.powi(2)) * u;
        let th_dot = (self.th_dot + dd * DT_S).clamp(-SPEED_MAX_RADPS, SPEED_MAX_RADPS);
        self.th = th + th_dot * DT_S;
        self.th_dot = th_dot;
        self.steps += 1;
        (-cost, self.steps >= EPISODE_STEPS)
    }
}

/// What a reference run is configured by. The defaults are those `sb3_pendulum.py` gives
/// Stable-Baselines3: the RL Baselines3 Zoo's `Pendulum-v1` PPO (4 environments, 1,024 steps
/// each per rollout, 10 epochs, rate 1e-3, gamma 0.9, lambda 0.95, no entropy bonus, 100,000
/// steps) without its state-dependent exploration, which this PPO does not have; the rest are
/// Stable-Baselines3's PPO defaults (minibatch 1,024 here: 4 per pass; value weight 0.5;
/// gradient norm 0.5; Adam epsilon 1e-5; no value clipping; a fixed rate).
#[derive(Debug, Clone)]
pub struct PendulumRun {
    /// Environments stepped together.
    pub envs: usize,
    /// Steps per environment per rollout.
    pub steps_per_env: usize,
    /// Environment steps in all (a whole number of rollouts, rounded up).
    pub timesteps: u64,
    /// Hidden layers of the actor and of the critic (Stable-Baselines3's `MlpPolicy`: 64, 64).
    pub hidden: Vec<usize>,
    /// The PPO update.
    pub ppo: PpoConfig,
    /// Episodes of the final evaluation (the policy's mean action).
    pub eval_episodes: usize,
}

impl Default for PendulumRun {
    fn default() -> Self {
        let lr = 1e-3;
        Self {
            envs: 4,
            steps_per_env: 1024,
            timesteps: 100_000,
            hidden: vec![64, 64],
            ppo: PpoConfig {
                gamma: 0.9,
                lambda: 0.95,
                clip: 0.2,
                value_clip: None,
                normalize_returns: false,
                value_coef: 0.5,
                entropy_coef: 0.0,
                lr,
                lr_bounds: [lr, lr],
                epochs: 10,
                minibatches: 4,
                max_grad_norm: 0.5,
                adam_epsilon: 1e-5,
                kl_stop: None,
                ..PpoConfig::default()
            },
            eval_episodes: 10,
        }
    }
}

/// One update of a reference run, as `pendulum.jsonl` holds it (the same fields as the
/// Stable-Baselines3 script writes).
#[derive(Debug, Clone, Serialize)]
pub struct PendulumLog {
    /// Who trained it: `"burn"` here, `"sb3"` in the script.
    pub implementation: &'static str,
    /// Seed.
    pub seed: u64,
    /// Update (1-based).
    pub update: usize,
    /// Environment steps so far.
    pub timesteps: u64,
    /// Mean return of the last 100 finished episodes (Stable-Baselines3's `ep_rew_mean`).
    pub ep_return_mean: Option<f64>,
    /// KL of the update.
    pub kl: f32,
    /// Explained variance of the returns by the rollout's values.
    pub explained_variance: f32,
    /// Fraction of samples clipped.
    pub clip_fraction: f32,
    /// Policy standard deviation after the update.
    pub std: f32,
    /// Wall time of the update (s).
    pub wall_s: f64,
}

/// A finished reference run.
#[derive(Debug, Clone, Serialize)]
pub struct PendulumResult {
    /// Who trained it.
    pub implementation: &'static str,
    /// Seed.
    pub seed: u64,
    /// Mean return of the final policy's mean action over the evaluation episodes.
    pub final_return: f64,
    /// Environment steps trained on.
    pub timesteps: u64,
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_to_vec()
        .expect("f32 tensor data")
}

/// Mean return of `model`'s mean action over `episodes` pendulums started from `seed`.
pub fn evaluate(model: &ActorCritic, episodes: usize, seed: u64, device: &Device) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut total = 0.0;
    for _ in 0..episodes {
        let mut p = Pendulum::reset(&mut rng);
        loop {
            let x = Tensor::<2>::from_data(TensorData::new(p.obs().to_vec(), [1, 3]), device);
            let u = values(model.mean(x))[0];
            let (r, done) = p.step(f64::from(u));
            total += r;
            if done {
                break;
            }
        }
    }
    total / episodes.max(1) as f64
}

/// The training environments, their running returns, and the last 100 finished episodes'.
struct Envs {
    envs: Vec<Pendulum>,
    returns: Vec<f64>,
    finished: std::collections::VecDeque<f64>,
}

impl Envs {
    /// Every environment's observation, `[envs x 3]`.
    fn obs(&self) -> Vec<f32> {
        self.envs.iter().flat_map(|p| p.obs()).collect()
    }

    /// Steps every environment; each one's reward, and the final observation of those that
    /// reached the time limit (and were reset).
    fn step(&mut self, act: &[f32], rng: &mut ChaCha8Rng) -> (Vec<f32>, Vec<Option<[f32; 3]>>) {
        let mut next_obs = Vec::with_capacity(self.envs.len());
        let mut rewards = Vec::with_capacity(self.envs.len());
        for (e, p) in self.envs.iter_mut().enumerate() {
            let (r, truncated) = p.step(f64::from(act[e]));
            self.returns[e] += r;
            if truncated {
                next_obs.push(Some(p.obs()));
                self.finished.push_back(self.returns[e]);
                if self.finished.len() > 100 {
                    self.finished.pop_front();
                }
                self.returns[e] = 0.0;
                *p = Pendulum::reset(rng);
            } else {
                next_obs.push(None);
            }
            rewards.push(r as f32);
        }
        (rewards, next_obs)
    }
}

/// The critic's values of the final observations of the environments that timed out (None for
/// the others), so their last step bootstraps from them.
fn timeout_values(
    model: &ActorCritic,
    next_obs: &[Option<[f32; 3]>],
    device: &Device,
) -> Vec<Option<f32>> {
    let finals: Vec<f32> = next_obs.iter().flatten().flatten().copied().collect();
    let final_values = if finals.is_empty() {
        vec![]
    } else {
        let n = finals.len() / 3;
        values(model.value(Tensor::<2>::from_data(
            TensorData::new(finals, [n, 3]),
            device,
        )))
    };
    let mut k = 0;
    next_obs
        .iter()
        .map(|o| {
            o.map(|_| {
                k += 1;
                final_values[k - 1]
            })
        })
        .collect()
}

/// One rollout of `run.steps_per_env` steps of every environment.
fn rollout(
    run: &PendulumRun,
    model: &ActorCritic,
    envs: &mut Envs,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> anyhow::Result<Rollout> {
    let (od, ad) = (3, 1);
    let log_std = values(model.log_std());
    let std = log_std[0].exp();
    let mut rollout = Rollout::new(run.envs, od, ad, log_std.clone());
    for _ in 0..run.steps_per_env {
        let x = envs.obs();
        let input = Tensor::<2>::from_data(TensorData::new(x.clone(), [run.envs, od]), device);
        let mean = values(model.mean(input.clone()));
        let value = values(model.value(input));
        let act = sample_gaussian(&mean, &[std], rng);
        let (rewards, next_obs) = envs.step(&act, rng);
        // The time limit: bootstrap from the final observation's value.
        let timeouts = timeout_values(model, &next_obs, device);
        let transitions: Vec<Transition<'_>> = (0..run.envs)
            .map(|e| Transition {
                done: timeouts[e].is_some(),
                timeout_value: timeouts[e],
                ..Transition::of_env(e, &x, &act, &mean, &log_std, value[e], rewards[e])
            })
            .collect();
        rollout.push_step(&transitions, run.ppo.gamma)?;
    }
    rollout.last_values = values(model.value(Tensor::<2>::from_data(
        TensorData::new(envs.obs(), [run.envs, od]),
        device,
    )));
    Ok(rollout)
}

/// Trains one seed, calling `progress` after every update.
pub fn train(
    run: &PendulumRun,
    seed: u64,
    mut progress: impl FnMut(&PendulumLog),
) -> anyhow::Result<PendulumResult> {
    let device = Device::default().autodiff();
    // The initial weights come from the backend's generator: seeded, a run repeats.
    device.seed(seed);
    let mut model = ActorCriticConfig::new(3, 1)
        .with_hidden(run.hidden.clone())
        .init(&device);
    let mut ppo = Ppo::new(PpoConfig {
        seed,
        ..run.ppo.clone()
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut envs = Envs {
        envs: (0..run.envs).map(|_| Pendulum::reset(&mut rng)).collect(),
        returns: vec![0.0; run.envs],
        finished: Default::default(),
    };
    let per_update = (run.envs * run.steps_per_env) as u64;
    let updates = run.timesteps.div_ceil(per_update) as usize;
    for update in 1..=updates {
        let t0 = Instant::now();
        let r = rollout(run, &model, &mut envs, &mut rng, &device)?;
        let (next, stats) = ppo.update(model, &r, &device)?;
        model = next;
        let f = &envs.finished;
        let ep_return_mean = (!f.is_empty()).then(|| f.iter().sum::<f64>() / f.len() as f64);
        progress(&PendulumLog {
            implementation: "burn",
            seed,
            update,
            timesteps: update as u64 * per_update,
            ep_return_mean,
            kl: stats.kl,
            explained_variance: stats.explained_variance,
            clip_fraction: stats.clip_fraction,
            std: values(model.log_std())[0].exp(),
            wall_s: t0.elapsed().as_secs_f64(),
        });
    }
    Ok(PendulumResult {
        implementation: "burn",
        seed,
        final_return: evaluate(&model, run.eval_episodes, seed ^ EVAL_SEED_SALT, &device),
        timesteps: updates as u64 * per_update,
    })
}

/// The mean of `xs` and the half-width of its 95 % Student-t interval (0 for fewer than two).
pub fn mean_interval95(xs: &[f64]) -> (f64, f64) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, 0.0);
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, 0.0);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    // Two-sided 97.5 % quantiles of Student's t for 1-9 degrees of freedom, then the normal's.
    const T975: [f64; 9] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262,
    ];
    let t = T975.get(n - 2).copied().unwrap_or(1.96);
    (mean, t * (var / n as f64).sqrt())
}

/// Mixed into a run's seed for its evaluation pendulums, so they are not its training starts.
pub const EVAL_SEED_SALT: u64 = 0xe7a1;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_follows_gymnasiums_equations() {
        // From th = 1 rad, th_dot = 0.5 rad/s under u = 1.5 N m, by hand:
        // cost = 1 + 0.1 * 0.25 + 0.001 * 2.25 = 1.02725;
        // th_dot' = 0.5 + (15 sin 1 + 3 * 1.5) * 0.05 = 0.5 + (12.62206 + 4.5) * 0.05.
        let mut p = Pendulum {
            th: 1.0,
            th_dot: 0.5,
            steps: 0,
        };
        let (r, done) = p.step(1.5);
        assert!((r + 1.02725).abs() < 1e-12, "{r}");
        let th_dot = 0.5 + (15.0 * 1f64.sin() + 4.5) * 0.05;
        assert!((p.th_dot - th_dot).abs() < 1e-12);
        assert!((p.th - (1.0 + th_dot * 0.05)).abs() < 1e-12);
        assert!(!done);
        // The torque and the speed are clipped; the angle is wrapped in the cost only.
        let mut q = Pendulum {
            th: 7.0,
            th_dot: 7.9,
            steps: 199,
        };
        let (r, done) = q.step(50.0);
        let wrapped = 7.0 - 2.0 * std::f64::consts::PI;
        let cost = wrapped * wrapped + 0.1 * 7.9 * 7.9 + 0.001 * 4.0;
        assert!((r + cost).abs() < 1e-12);
        assert_eq!(q.th_dot, consts::SPEED_MAX_RADPS);
        assert!(done, "the 200th step ends the episode");
        assert!((angle_normalize(std::f64::consts::PI) + std::f64::consts::PI).abs() < 1e-12);
    }
}
