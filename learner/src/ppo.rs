//! Proximal policy optimisation (Schulman et al. 2017), readable top to bottom:
//!
//! 1. [`Rollout`]: `steps x envs` transitions, index `t * envs + e`, each checked finite as it
//!    is pushed (the NaN guard: a non-finite observation, action or reward is refused with the
//!    step and environment, and nothing of it is stored).
//! 2. [`gae`]: generalised advantage estimation with `gamma` and `lambda`; a step cut by a time
//!    limit (not a terminal state) is bootstrapped: its reward gains `gamma * V(s_final)` and the
//!    trace stops there, as rsl_rl does.
//! 3. [`Ppo::update`]: advantages normalised over the whole batch, then `epochs x minibatches`
//!    passes over the shuffled rollout, each minimising the clipped surrogate, plus `value_coef`
//!    times the clipped value loss, minus `entropy_coef` times the entropy; the gradient is
//!    clipped by its global norm over all parameters (PyTorch's `clip_grad_norm_`) and applied
//!    with Adam at a rate held fixed through the update. After every epoch the KL divergence of
//!    the current policy from the rollout's is measured over the whole batch (an optional early
//!    stop ends the update when it passes `kl_stop` times the target, as Stable-Baselines3
//!    does); the KL at the end of the update sets the next update's rate (down by 1.5 above
//!    twice the target, up by 1.5 below half of it).
//!
//! Every hyperparameter is a field of [`PpoConfig`] with its source.

use burn::module::{ModuleVisitor, Param};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use player::learned::{ObsNorm, ValueNorm};
use player::policy::ActorCritic;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

/// PPO hyperparameters. Defaults are TTRL's (PHYSICS.md, "PPO") where it gives them, else
/// rsl_rl's, the PPO implementation TTRL trains with.
#[derive(Debug, Clone, PartialEq)]
pub struct PpoConfig {
    /// Discount (TTRL: 0.95).
    pub gamma: f32,
    /// GAE lambda (TTRL: 0.95).
    pub lambda: f32,
    /// Surrogate clip range epsilon (rsl_rl: 0.2).
    pub clip: f32,
    /// Value clip range around the proximal critic's values (the critic as the update starts,
    /// on every sample), in the critic's units (normalised returns with `normalize_returns`;
    /// rsl_rl: 0.2, `use_clipped_value_loss`, around the rollout's values, which are the same
    /// on-policy); None turns the clipping off (Stable-Baselines3's default). Clipping around
    /// the rollout's values would hold a league learner's critic within the clip of whichever
    /// version drew its samples, versions old.
    pub value_clip: Option<f32>,
    /// The critic predicts returns normalised by their running mean and standard deviation
    /// (over every return the learner has seen), de-normalised for GAE through the
    /// checkpoint's [`ValueNorm`]: event rewards of 100-150 would otherwise leave a clipped
    /// value loss unable to follow them.
    pub normalize_returns: bool,
    /// Weight of the value loss (rsl_rl: 1.0).
    pub value_coef: f32,
    /// Weight of the entropy bonus (TTRL: 0.006).
    pub entropy_coef: f32,
    /// Initial learning rate (TTRL: 1e-3, adaptive).
    pub lr: f64,
    /// KL target of the adaptive learning rate (TTRL: 0.01).
    pub kl_target: f32,
    /// Learning-rate bounds of the adaptation (rsl_rl: 1e-5, 1e-2).
    pub lr_bounds: [f64; 2],
    /// Passes over each rollout (rsl_rl: 5).
    pub epochs: usize,
    /// Minibatches per pass (rsl_rl: 4).
    pub minibatches: usize,
    /// Clip of the gradient's global norm over all parameters (rsl_rl: 1.0, with PyTorch's
    /// `clip_grad_norm_`).
    pub max_grad_norm: f32,
    /// Adam's epsilon (PyTorch's and rsl_rl's 1e-8; burn's default 1e-5 damps the small
    /// gradients of the actor's 1 %-scale output layer).
    pub adam_epsilon: f32,
    /// Decoupled PPO (Hilton et al. 2021): the clipped ratio is taken against the proximal
    /// policy, the one the update starts from, and each sample is weighted by its importance
    /// weight from the behaviour policy that drew it, truncated at this value (IMPALA's
    /// `rho_bar` 1.0). On-policy data has weights of 1, so this is plain PPO there.
    pub behaviour_weight_max: f32,
    /// End the update's remaining epochs once the whole-batch KL passes this multiple of
    /// `kl_target` (Stable-Baselines3's `target_kl` stops at 1.5 times its value); None runs
    /// every epoch.
    pub kl_stop: Option<f32>,
    /// Seed of the minibatch shuffles.
    pub seed: u64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.95,
            lambda: 0.95,
            clip: 0.2,
            value_clip: Some(0.2),
            normalize_returns: true,
            value_coef: 1.0,
            entropy_coef: 0.006,
            lr: 1e-3,
            kl_target: 0.01,
            lr_bounds: [1e-5, 1e-2],
            epochs: 5,
            minibatches: 4,
            max_grad_norm: 1.0,
            adam_epsilon: 1e-8,
            behaviour_weight_max: 1.0,
            kl_stop: None,
            seed: 0,
        }
    }
}

/// Why a rollout step or an update was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PpoError {
    /// A value of a step is NaN or infinite.
    #[error("non-finite {what} at step {step}, environment {env}")]
    NonFinite {
        /// observation, action, reward, value, log-probability or mean.
        what: &'static str,
        /// Step index.
        step: usize,
        /// Environment index.
        env: usize,
    },
    /// Arrays of the wrong size.
    #[error("{0}")]
    Shape(String),
    /// The update produced a non-finite loss (nothing was applied).
    #[error("the update's loss became non-finite at epoch {epoch}, minibatch {minibatch}")]
    Diverged {
        /// Epoch.
        epoch: usize,
        /// Minibatch.
        minibatch: usize,
    },
}

/// One environment's transition, as the rollout stores it.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// Observation the action was taken in.
    pub obs: &'a [f32],
    /// The sampled action.
    pub action: &'a [f32],
    /// The policy's mean action (for the KL of the update).
    pub mean: &'a [f32],
    /// Log-probability of the action under the acting policy.
    pub log_prob: f32,
    /// The critic's value of `obs`.
    pub value: f32,
    /// Reward received.
    pub reward: f32,
    /// The episode ended after this step (terminal or time limit).
    pub done: bool,
    /// It ended by the time limit: the value of the final observation, to bootstrap with.
    pub timeout_value: Option<f32>,
}

impl<'a> Transition<'a> {
    /// Environment `e`'s transition out of one step's flat arrays (`obs`, `actions` and `means`
    /// hold every environment's row in order; the action size is `log_std`'s), with its
    /// log-probability under the Gaussian of `means` and `log_std`. Not done, no timeout value.
    pub fn of_env(
        e: usize,
        obs: &'a [f32],
        actions: &'a [f32],
        means: &'a [f32],
        log_std: &[f32],
        value: f32,
        reward: f32,
    ) -> Self {
        let ad = log_std.len();
        let od = obs.len() / (actions.len() / ad.max(1)).max(1);
        let (action, mean) = (&actions[e * ad..(e + 1) * ad], &means[e * ad..(e + 1) * ad]);
        Self {
            obs: &obs[e * od..(e + 1) * od],
            action,
            mean,
            log_prob: player::policy::gaussian_log_prob(action, mean, log_std),
            value,
            reward,
            done: false,
            timeout_value: None,
        }
    }
}

/// `steps x envs` transitions (index `t * envs + e`).
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    /// Parallel environments.
    pub envs: usize,
    /// Observation and action sizes.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Observations.
    pub obs: Vec<f32>,
    /// Actions.
    pub actions: Vec<f32>,
    /// Acting policy's means.
    pub means: Vec<f32>,
    /// Acting policy's log standard deviation (the same for every step).
    pub log_std: Vec<f32>,
    /// Log-probabilities.
    pub log_probs: Vec<f32>,
    /// Values.
    pub values: Vec<f32>,
    /// Rewards, with timeouts already bootstrapped.
    pub rewards: Vec<f32>,
    /// Episode ends.
    pub dones: Vec<bool>,
    /// Values of the observation after the last step, per environment.
    pub last_values: Vec<f32>,
}

fn finite(xs: &[f32]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

impl Rollout {
    /// An empty rollout for `envs` environments, acting with `log_std`.
    pub fn new(envs: usize, obs_dim: usize, act_dim: usize, log_std: Vec<f32>) -> Self {
        Self {
            envs,
            obs_dim,
            act_dim,
            log_std,
            ..Self::default()
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.log_probs.len()
    }

    /// No transitions stored.
    pub fn is_empty(&self) -> bool {
        self.log_probs.is_empty()
    }

    /// Appends one step of every environment (in environment order), or refuses it whole.
    pub fn push_step(&mut self, step: &[Transition<'_>], gamma: f32) -> Result<(), PpoError> {
        if step.len() != self.envs {
            return Err(PpoError::Shape(format!(
                "a step holds {} environments, the rollout {}",
                step.len(),
                self.envs
            )));
        }
        let t = self.len() / self.envs.max(1);
        for (env, s) in step.iter().enumerate() {
            if s.obs.len() != self.obs_dim
                || s.action.len() != self.act_dim
                || s.mean.len() != self.act_dim
            {
                return Err(PpoError::Shape(format!(
                    "environment {env}: obs {} / action {} / mean {}, expected {} / {}",
                    s.obs.len(),
                    s.action.len(),
                    s.mean.len(),
                    self.obs_dim,
                    self.act_dim
                )));
            }
            let checks: [(&'static str, bool); 6] = [
                ("observation", finite(s.obs)),
                ("action", finite(s.action)),
                ("mean", finite(s.mean)),
                ("log-probability", s.log_prob.is_finite()),
                (
                    "value",
                    s.value.is_finite() && s.timeout_value.is_none_or(f32::is_finite),
                ),
                ("reward", s.reward.is_finite()),
            ];
            if let Some((what, _)) = checks.iter().find(|(_, ok)| !ok) {
                return Err(PpoError::NonFinite { what, step: t, env });
            }
        }
        for s in step {
            self.obs.extend_from_slice(s.obs);
            self.actions.extend_from_slice(s.action);
            self.means.extend_from_slice(s.mean);
            self.log_probs.push(s.log_prob);
            self.values.push(s.value);
            self.rewards
                .push(s.reward + s.timeout_value.map_or(0.0, |v| gamma * v));
            self.dones.push(s.done);
        }
        Ok(())
    }
}

/// Samples ready for an update: what the acting policy saw and did, with advantages and
/// returns already computed. Built from a [`Rollout`] ([`Rollout::batch`]) or, in league
/// training, from trajectory segments of several policy versions ([`Batch::push_segment`]);
/// each sample keeps the log standard deviation it was drawn with.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Observation size.
    pub obs_dim: usize,
    /// Action size.
    pub act_dim: usize,
    /// Observations `[n x obs_dim]`.
    pub obs: Vec<f32>,
    /// Sampled actions `[n x act_dim]`.
    pub actions: Vec<f32>,
    /// The acting policy's means `[n x act_dim]`.
    pub means: Vec<f32>,
    /// The acting policy's log standard deviations `[n x act_dim]`.
    pub log_stds: Vec<f32>,
    /// Log-probabilities of the actions under the acting policy.
    pub log_probs: Vec<f32>,
    /// The acting critic's values.
    pub values: Vec<f32>,
    /// GAE advantages.
    pub advantages: Vec<f32>,
    /// Returns (advantage plus value).
    pub returns: Vec<f32>,
}

/// One trajectory segment of a single environment, in step order.
#[derive(Debug, Clone, Copy)]
pub struct Segment<'a> {
    /// Observations `[steps x obs_dim]`.
    pub obs: &'a [f32],
    /// Sampled actions `[steps x act_dim]`.
    pub actions: &'a [f32],
    /// Means `[steps x act_dim]`.
    pub means: &'a [f32],
    /// The acting policy's log standard deviation `[act_dim]`.
    pub log_std: &'a [f32],
    /// Log-probabilities.
    pub log_probs: &'a [f32],
    /// Values.
    pub values: &'a [f32],
    /// Rewards.
    pub rewards: &'a [f32],
    /// Episode ends.
    pub dones: &'a [bool],
    /// Value of the observation after the last step (ignored when the last step is an end).
    pub last_value: f32,
}

impl Batch {
    /// An empty batch.
    pub fn new(obs_dim: usize, act_dim: usize) -> Self {
        Self {
            obs_dim,
            act_dim,
            ..Self::default()
        }
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.log_probs.len()
    }

    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.log_probs.is_empty()
    }

    /// Appends a segment with its GAE advantages and returns, or refuses it whole when its
    /// arrays disagree in size or hold a non-finite value.
    pub fn push_segment(
        &mut self,
        s: &Segment<'_>,
        gamma: f32,
        lambda: f32,
    ) -> Result<(), PpoError> {
        let (od, ad, n) = (self.obs_dim, self.act_dim, s.log_probs.len());
        let sized = s.obs.len() == n * od
            && s.actions.len() == n * ad
            && s.means.len() == n * ad
            && s.log_std.len() == ad
            && s.values.len() == n
            && s.rewards.len() == n
            && s.dones.len() == n;
        if !sized {
            return Err(PpoError::Shape(format!(
                "a segment of {n} steps disagrees with obs {od} / act {ad}"
            )));
        }
        let checks: [(&'static str, &[f32]); 7] = [
            ("observation", s.obs),
            ("action", s.actions),
            ("mean", s.means),
            ("log-probability", s.log_probs),
            ("value", s.values),
            ("reward", s.rewards),
            ("log-std", s.log_std),
        ];
        for (what, xs) in checks {
            if let Some(i) = xs.iter().position(|x| !x.is_finite()) {
                let step = i / (xs.len() / n.max(1)).max(1);
                return Err(PpoError::NonFinite { what, step, env: 0 });
            }
        }
        if !s.last_value.is_finite() {
            return Err(PpoError::NonFinite {
                what: "bootstrap value",
                step: n,
                env: 0,
            });
        }
        let last = if s.dones.last().copied().unwrap_or(true) {
            0.0
        } else {
            s.last_value
        };
        let (adv, ret) = gae(s.rewards, s.values, s.dones, &[last], gamma, lambda);
        self.obs.extend_from_slice(s.obs);
        self.actions.extend_from_slice(s.actions);
        self.means.extend_from_slice(s.means);
        for _ in 0..n {
            self.log_stds.extend_from_slice(s.log_std);
        }
        self.log_probs.extend_from_slice(s.log_probs);
        self.values.extend_from_slice(s.values);
        self.advantages.extend(adv);
        self.returns.extend(ret);
        Ok(())
    }
}

impl Rollout {
    /// The rollout as a batch, with GAE(`gamma`, `lambda`) advantages.
    pub fn batch(&self, gamma: f32, lambda: f32) -> Batch {
        let (advantages, returns) = gae(
            &self.rewards,
            &self.values,
            &self.dones,
            &self.last_values,
            gamma,
            lambda,
        );
        Batch {
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            obs: self.obs.clone(),
            actions: self.actions.clone(),
            means: self.means.clone(),
            log_stds: self.log_std.repeat(self.len()),
            log_probs: self.log_probs.clone(),
            values: self.values.clone(),
            advantages,
            returns,
        }
    }
}

/// Advantages and returns of `rewards` (index `t * envs + e`) by GAE: with
/// `delta_t = r_t + gamma * V(s_{t+1}) * (1 - done_t) - V(s_t)`,
/// `A_t = delta_t + gamma * lambda * (1 - done_t) * A_{t+1}`, and `return_t = A_t + V(s_t)`;
/// `last_values` are `V(s_T)` per environment.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    dones: &[bool],
    last_values: &[f32],
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let envs = last_values.len();
    let steps = rewards.len() / envs.max(1);
    let mut adv = vec![0.0; rewards.len()];
    for (e, &last) in last_values.iter().enumerate() {
        let (mut next_value, mut next_adv) = (last, 0.0);
        for t in (0..steps).rev() {
            let i = t * envs + e;
            let live = if dones[i] { 0.0 } else { 1.0 };
            let delta = rewards[i] + gamma * next_value * live - values[i];
            next_adv = delta + gamma * lambda * live * next_adv;
            adv[i] = next_adv;
            next_value = values[i];
        }
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// The clipped surrogate objective of one sample (to maximise):
/// `min(r * A, clip(r, 1 - eps, 1 + eps) * A)` with `r` the probability ratio. The reference
/// of [`clipped_surrogate_t`], which the update uses.
pub fn clipped_surrogate(ratio: f32, advantage: f32, eps: f32) -> f32 {
    (ratio * advantage).min(ratio.clamp(1.0 - eps, 1.0 + eps) * advantage)
}

/// [`clipped_surrogate`] per element of a batch.
pub fn clipped_surrogate_t<const D: usize>(
    ratio: Tensor<D>,
    advantage: Tensor<D>,
    eps: f32,
) -> Tensor<D> {
    (ratio.clone() * advantage.clone()).min_pair(ratio.clamp(1.0 - eps, 1.0 + eps) * advantage)
}

/// What one update did: losses averaged over its minibatches, KL measured over the whole batch.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    /// Surrogate loss (negated objective).
    pub policy_loss: f32,
    /// Clipped value loss.
    pub value_loss: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// KL divergence of the policy at the end of the update from the rollout's policy, over
    /// the whole batch.
    pub kl: f32,
    /// The largest of the per-epoch KLs (the same measure).
    pub kl_max: f32,
    /// Fraction of samples whose ratio left `[1 - clip, 1 + clip]`.
    pub clip_fraction: f32,
    /// Learning rate the update's steps used.
    pub lr_used: f64,
    /// Learning rate the next update will use.
    pub lr: f64,
    /// Epochs run (fewer than configured after an early stop).
    pub epochs: usize,
    /// Mean global gradient norm before clipping.
    pub grad_norm: f32,
    /// The critic's scale after the update: the checkpoint's value normaliser from now on.
    pub value_norm: ValueNorm,
    /// Explained variance of the returns by the rollout's values.
    pub explained_variance: f32,
    /// Samples in the rollout.
    pub samples: usize,
}

/// The learner's optimiser state.
pub struct Ppo {
    /// Hyperparameters.
    pub cfg: PpoConfig,
    /// Current learning rate.
    pub lr: f64,
    /// Running statistics of the returns (one feature).
    returns: ObsNorm,
    optim: ModuleOptimizer,
    rng: ChaCha8Rng,
}

impl std::fmt::Debug for Ppo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ppo")
            .field("cfg", &self.cfg)
            .field("lr", &self.lr)
            .finish_non_exhaustive()
    }
}

fn tensor2(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

fn tensor1(data: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = data.len();
    Tensor::from_data(TensorData::new(data, [n]), device)
}

fn gather(src: &[f32], idx: &[usize], width: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(idx.len() * width);
    for &i in idx {
        out.extend_from_slice(&src[i * width..(i + 1) * width]);
    }
    out
}

impl Ppo {
    /// A fresh optimiser.
    pub fn new(cfg: PpoConfig) -> Self {
        let optim = AdamConfig::new().with_epsilon(cfg.adam_epsilon).init();
        Self {
            lr: cfg.lr,
            returns: ObsNorm::new(1),
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            cfg,
            optim,
        }
    }

    /// The critic's scale: the running mean and standard deviation of the returns seen (the
    /// identity before any, or without `normalize_returns`).
    pub fn value_norm(&self) -> ValueNorm {
        let r = &self.returns;
        if !self.cfg.normalize_returns || r.count < 2.0 {
            return ValueNorm::default();
        }
        ValueNorm {
            mean: r.mean[0] as f32,
            std: (r.var[0].sqrt() as f32).max(VALUE_STD_MIN),
        }
    }

    /// Starts the running return statistics from a checkpoint's scale, as if from `count`
    /// returns (a learner resuming a checkpoint).
    pub fn resume_value_norm(&mut self, v: ValueNorm, count: f64) {
        self.returns = ObsNorm {
            count,
            mean: vec![f64::from(v.mean)],
            var: vec![f64::from(v.std).powi(2)],
        };
    }

    /// One PPO update of `model` (on an autodiff device) from `rollout`; returns the new
    /// model and what the update did. A non-finite loss stops the update before it is applied.
    pub fn update(
        &mut self,
        model: ActorCritic,
        rollout: &Rollout,
        device: &Device,
    ) -> Result<(ActorCritic, UpdateStats), PpoError> {
        if rollout.is_empty() || rollout.last_values.len() != rollout.envs {
            return Err(PpoError::Shape(
                "an update needs transitions and one last value per environment".into(),
            ));
        }
        self.update_batch(
            model,
            &rollout.batch(self.cfg.gamma, self.cfg.lambda),
            device,
        )
    }

    /// One PPO update from a prepared batch (advantages computed), as decoupled PPO: the
    /// proximal policy is `model` as the update starts (its means recomputed on the batch),
    /// the clipped ratio is against it, each sample is weighted by
    /// `min(pi_prox / pi_behaviour, behaviour_weight_max)` (samples drawn by an older policy
    /// version), and the KL schedule measures the update's own movement from the proximal
    /// policy.
    pub fn update_batch(
        &mut self,
        mut model: ActorCritic,
        batch: &Batch,
        device: &Device,
    ) -> Result<(ActorCritic, UpdateStats), PpoError> {
        let c = self.cfg.clone();
        let n = batch.len();
        if n == 0 {
            return Err(PpoError::Shape("an update needs samples".into()));
        }
        let explained_variance = explained_variance(&batch.returns, &batch.values);
        // The critic's units: the running return statistics including this batch.
        if c.normalize_returns {
            self.returns.update(&batch.returns);
        }
        let vn = self.value_norm();
        let to_units =
            |x: &[f32]| -> Vec<f32> { x.iter().map(|v| (v - vn.mean) / vn.std).collect() };
        let targets = Targets {
            // The proximal policy: the model as the update starts, on every sample.
            prox: proximal(&model, batch, c.behaviour_weight_max, device),
            returns: to_units(&batch.returns),
            old_values: critic_on(&model, batch, device),
            advantages: standardised(&batch.advantages),
        };
        let mb = (n / c.minibatches.max(1)).max(1);
        let mut order: Vec<usize> = (0..n).collect();
        let mut stats = UpdateStats {
            samples: n,
            explained_variance,
            value_norm: vn,
            lr_used: self.lr,
            ..UpdateStats::default()
        };
        let mut batches = 0.0f32;
        for epoch in 0..c.epochs {
            order.shuffle(&mut self.rng);
            for (minibatch, idx) in order.chunks(mb).enumerate() {
                model = self
                    .minibatch_step(model, batch, &targets, idx, &mut stats, device)
                    .ok_or(PpoError::Diverged { epoch, minibatch })?;
                batches += 1.0;
            }
            stats.epochs = epoch + 1;
            let kl = batch_kl(&model, batch, &targets.prox, device);
            stats.kl = kl;
            stats.kl_max = stats.kl_max.max(kl);
            if c.kl_stop.is_some_and(|k| kl > k * c.kl_target) {
                break;
            }
        }
        stats.policy_loss /= batches;
        stats.value_loss /= batches;
        stats.entropy /= batches;
        stats.clip_fraction /= batches;
        stats.grad_norm /= batches;
        self.adapt_rate(stats.kl);
        stats.lr = self.lr;
        Ok((model, stats))
    }

    /// One gradient step on the minibatch `idx`: the clipped surrogate weighted by the
    /// behaviour weights, the (optionally clipped) value loss in the critic's units, the
    /// entropy bonus; the gradient clipped by its global norm. Adds the step's losses to
    /// `stats`; a non-finite loss is refused before the step (None).
    fn minibatch_step(
        &mut self,
        model: ActorCritic,
        batch: &Batch,
        t: &Targets,
        idx: &[usize],
        stats: &mut UpdateStats,
        device: &Device,
    ) -> Option<ActorCritic> {
        let c = &self.cfg;
        let (od, ad, b) = (batch.obs_dim, batch.act_dim, idx.len());
        let obs = tensor2(gather(&batch.obs, idx, od), b, od, device);
        let act = tensor2(gather(&batch.actions, idx, ad), b, ad, device);
        let pick = |v: &[f32]| tensor1(idx.iter().map(|&i| v[i]).collect(), device);
        let old_logp = pick(&t.prox.log_probs);
        let weight = pick(&t.prox.weights);
        let old_v = pick(&t.old_values);
        let ret_b = pick(&t.returns);
        let adv_b = pick(&t.advantages);

        let mean = model.mean(obs.clone());
        let logp = model.log_prob(mean, act);
        let ratio = (logp - old_logp).exp();
        let surrogate = clipped_surrogate_t(ratio.clone(), adv_b, c.clip);
        let policy_loss = (surrogate * weight).mean().neg();
        let v = model.value(obs);
        let value_loss = match c.value_clip {
            Some(clip) => {
                let v_clipped = old_v.clone() + (v.clone() - old_v).clamp(-clip, clip);
                (v - ret_b.clone())
                    .powi_scalar(2)
                    .max_pair((v_clipped - ret_b).powi_scalar(2))
                    .mean()
            }
            None => (v - ret_b).powi_scalar(2).mean(),
        };
        let entropy = model.entropy();
        let loss = policy_loss.clone() + value_loss.clone().mul_scalar(c.value_coef)
            - entropy.clone().mul_scalar(c.entropy_coef);
        let loss_value: f32 = loss.clone().into_scalar();
        if !loss_value.is_finite() {
            return None;
        }
        let clipped: f32 = (ratio.detach() - 1.0)
            .abs()
            .greater_elem(c.clip)
            .float()
            .mean()
            .into_scalar();
        let mut grads = GradientsParams::from_grads(loss.backward(), &model);
        stats.grad_norm += clip_global_norm(&model, &mut grads, c.max_grad_norm);
        let model = self.optim.step(self.lr, model, grads);
        stats.policy_loss += policy_loss.into_scalar::<f32>();
        stats.value_loss += value_loss.into_scalar::<f32>();
        stats.entropy += entropy.into_scalar::<f32>();
        stats.clip_fraction += clipped;
        Some(model)
    }

    /// The adaptive rate (rsl_rl's factors and band), from the update's own KL over the whole
    /// batch, for the next update.
    fn adapt_rate(&mut self, kl: f32) {
        let c = &self.cfg;
        if kl > 2.0 * c.kl_target {
            self.lr = (self.lr / 1.5).max(c.lr_bounds[0]);
        } else if kl < 0.5 * c.kl_target {
            self.lr = (self.lr * 1.5).min(c.lr_bounds[1]);
        }
    }
}

/// What an update fits its minibatches to: the proximal policy, the returns and the proximal
/// critic's values in the critic's units, and the standardised advantages.
struct Targets {
    prox: Proximal,
    returns: Vec<f32>,
    old_values: Vec<f32>,
    advantages: Vec<f32>,
}

/// `1 - mean((R - V)^2) / Var(R)` (0 when the returns do not vary).
fn explained_variance(returns: &[f32], values: &[f32]) -> f32 {
    let n = returns.len().max(1) as f32;
    let mean = returns.iter().sum::<f32>() / n;
    let var_ret = returns.iter().map(|r| (r - mean).powi(2)).sum::<f32>() / n;
    let var_err = returns
        .iter()
        .zip(values)
        .map(|(r, v)| (r - v).powi(2))
        .sum::<f32>()
        / n;
    if var_ret > 0.0 {
        1.0 - var_err / var_ret
    } else {
        0.0
    }
}

/// Values standardised over the whole batch (mean 0, standard deviation 1).
fn standardised(x: &[f32]) -> Vec<f32> {
    let n = x.len().max(1) as f32;
    let m = x.iter().sum::<f32>() / n;
    let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f32>() / n).sqrt();
    x.iter().map(|v| (v - m) / (sd + 1e-8)).collect()
}

/// Smallest standard deviation the critic's scale takes (return units).
pub const VALUE_STD_MIN: f32 = 1e-2;

/// Samples per forward pass when the KL is measured over a whole batch.
pub const KL_CHUNK_SAMPLES: usize = 4096;

/// The proximal policy of an update on every sample of a batch, and each sample's truncated
/// importance weight from the policy that drew it.
#[derive(Debug, Clone, PartialEq)]
pub struct Proximal {
    /// Means `[n x act_dim]`.
    pub means: Vec<f32>,
    /// Log standard deviation `[act_dim]` (the same for every sample).
    pub log_std: Vec<f32>,
    /// Log-probabilities of the batch's actions.
    pub log_probs: Vec<f32>,
    /// `min(pi_prox(a|s) / pi_behaviour(a|s), weight_max)`.
    pub weights: Vec<f32>,
}

/// `f` of `model` on every sample of `batch`, in forward passes of [`KL_CHUNK_SAMPLES`]
/// samples, concatenated.
fn on_batch<const D: usize>(
    batch: &Batch,
    device: &Device,
    f: impl Fn(Tensor<2>) -> Tensor<D>,
) -> Vec<f32> {
    let (od, n) = (batch.obs_dim, batch.len());
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(KL_CHUNK_SAMPLES) {
        let end = (start + KL_CHUNK_SAMPLES).min(n);
        let obs = tensor2(
            batch.obs[start * od..end * od].to_vec(),
            end - start,
            od,
            device,
        );
        let y = f(obs).detach().into_data().try_to_vec::<f32>();
        out.extend(y.unwrap_or_default());
    }
    out
}

/// `model`'s means on every sample of `batch` and its log standard deviation.
fn policy_on(model: &ActorCritic, batch: &Batch, device: &Device) -> (Vec<f32>, Vec<f32>) {
    let log_std = model
        .log_std()
        .detach()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap_or_default();
    (on_batch(batch, device, |obs| model.mean(obs)), log_std)
}

/// `model`'s critic on every sample of `batch`, in its own units.
fn critic_on(model: &ActorCritic, batch: &Batch, device: &Device) -> Vec<f32> {
    on_batch(batch, device, |obs| model.value(obs))
}

/// `model`'s policy on every sample of `batch`, with the importance weights from the
/// behaviour policies truncated at `weight_max`.
pub fn proximal(model: &ActorCritic, batch: &Batch, weight_max: f32, device: &Device) -> Proximal {
    let (ad, n) = (batch.act_dim, batch.len());
    let (means, log_std) = policy_on(model, batch, device);
    let log_probs: Vec<f32> = (0..n)
        .map(|i| {
            player::policy::gaussian_log_prob(
                &batch.actions[i * ad..(i + 1) * ad],
                &means[i * ad..(i + 1) * ad],
                &log_std,
            )
        })
        .collect();
    let weights = log_probs
        .iter()
        .zip(&batch.log_probs)
        .map(|(p, b)| (p - b).exp().min(weight_max))
        .collect();
    Proximal {
        means,
        log_std,
        log_probs,
        weights,
    }
}

/// `KL(prox || model)` of the diagonal Gaussians, averaged over every sample of `batch`.
fn batch_kl(model: &ActorCritic, batch: &Batch, prox: &Proximal, device: &Device) -> f32 {
    let ad = batch.act_dim;
    let (means, log_std) = policy_on(model, batch, device);
    let var: Vec<f32> = log_std.iter().map(|l| (2.0 * l).exp()).collect();
    let prox_var: Vec<f32> = prox.log_std.iter().map(|l| (2.0 * l).exp()).collect();
    let total: f64 = means
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let j = i % ad;
            let d = prox.means[i] - m;
            (log_std[j] - prox.log_std[j] + (prox_var[j] + d * d) / (2.0 * var[j]) - 0.5) as f64
        })
        .sum();
    (total / batch.len().max(1) as f64) as f32
}

/// Scales every gradient so their global norm is at most `max_norm` (PyTorch's
/// `clip_grad_norm_`); returns the norm before clipping.
fn clip_global_norm(model: &ActorCritic, grads: &mut GradientsParams, max_norm: f32) -> f32 {
    struct SumSquares<'a> {
        grads: &'a GradientsParams,
        total: f64,
    }
    impl ModuleVisitor for SumSquares<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.get::<D>(param.id) {
                self.total += g.powi_scalar(2).sum().into_scalar::<f32>() as f64;
            }
        }
    }
    struct Scale<'a> {
        grads: &'a mut GradientsParams,
        by: f32,
    }
    impl ModuleVisitor for Scale<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.grads.remove::<D>(param.id) {
                self.grads.register(param.id, g.mul_scalar(self.by));
            }
        }
    }
    let mut sum = SumSquares { grads, total: 0.0 };
    model.visit(&mut sum);
    let norm = sum.total.sqrt() as f32;
    if norm.is_finite() && norm > max_norm {
        model.visit(&mut Scale {
            grads,
            by: max_norm / (norm + 1e-6),
        });
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_are_clipped_by_their_global_norm_keeping_their_direction() {
        use player::policy::ActorCriticConfig;
        let device = Device::default().autodiff();
        let model = ActorCriticConfig::new(6, 2)
            .with_hidden(vec![16])
            .init(&device);
        let obs = tensor2((0..24).map(|i| i as f32 / 10.0).collect(), 4, 6, &device);
        let loss = (model.value(obs.clone()).sum() + model.mean(obs).sum()).mul_scalar(1000.0);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let mut clipped = GradientsParams::from_grads(
            {
                let obs = tensor2((0..24).map(|i| i as f32 / 10.0).collect(), 4, 6, &device);
                (model.value(obs.clone()).sum() + model.mean(obs).sum())
                    .mul_scalar(1000.0)
                    .backward()
            },
            &model,
        );
        let before = clip_global_norm(&model, &mut clipped, 1.0);
        assert!(before > 10.0, "{before}");
        let mut again = clipped;
        let after = clip_global_norm(&model, &mut again, f32::MAX);
        assert!(
            (after - 1.0).abs() < 1e-3,
            "global norm after clipping {after}"
        );
        // Every tensor scaled by the same factor.
        struct Ratios<'a> {
            a: &'a GradientsParams,
            b: &'a GradientsParams,
            out: Vec<f32>,
        }
        impl ModuleVisitor for Ratios<'_> {
            fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
                if let (Some(a), Some(b)) = (self.a.get::<D>(p.id), self.b.get::<D>(p.id)) {
                    let na: f32 = a.powi_scalar(2).sum().sqrt().into_scalar();
                    let nb: f32 = b.powi_scalar(2).sum().sqrt().into_scalar();
                    if na > 1e-3 {
                        self.out.push(nb / na);
                    }
                }
            }
        }
        let mut r = Ratios {
            a: &grads,
            b: &again,
            out: vec![],
        };
        model.visit(&mut r);
        assert!(r.out.len() > 2);
        for x in &r.out {
            assert!((x - 1.0 / before).abs() < 1e-3 / before, "{:?}", r.out);
        }
    }

    #[test]
    fn decoupled_weights_are_the_truncated_ratio_of_the_proximal_to_the_behaviour_policy() {
        use player::policy::{ActorCriticConfig, gaussian_log_prob};
        let device = Device::default();
        let model = ActorCriticConfig::new(3, 2)
            .with_hidden(vec![8])
            .with_init_log_std(-0.5)
            .init(&device);
        let obs: Vec<f32> = vec![0.1, -0.2, 0.3, 0.5, 0.0, -0.4, -0.3, 0.2, 0.1];
        let actions: Vec<f32> = vec![0.2, -0.1, 0.0, 0.3, -0.4, 0.1];
        let x = tensor2(obs.clone(), 3, 3, &device);
        let means: Vec<f32> = model.mean(x).into_data().try_to_vec().unwrap();
        let log_std = vec![-0.5f32; 2];
        let prox: Vec<f32> = (0..3)
            .map(|i| {
                gaussian_log_prob(
                    &actions[2 * i..2 * i + 2],
                    &means[2 * i..2 * i + 2],
                    &log_std,
                )
            })
            .collect();
        // Behaviour: the same policy, twice as likely, a quarter as likely.
        let ln2 = std::f32::consts::LN_2;
        let behaviour = vec![prox[0], prox[1] + ln2, prox[2] - 2.0 * ln2];
        let batch = Batch {
            obs_dim: 3,
            act_dim: 2,
            obs,
            actions,
            means: means.clone(),
            log_stds: log_std.repeat(3),
            log_probs: behaviour,
            values: vec![0.0; 3],
            advantages: vec![0.0; 3],
            returns: vec![0.0; 3],
        };
        for (cap, want) in [(1.0, [1.0, 0.5, 1.0]), (2.0, [1.0, 0.5, 2.0])] {
            let p = proximal(&model, &batch, cap, &device);
            for k in 0..3 {
                assert!((p.log_probs[k] - prox[k]).abs() < 1e-4, "{:?}", p.log_probs);
                assert!(
                    (p.weights[k] - want[k]).abs() < 1e-3,
                    "cap {cap}: {:?}",
                    p.weights
                );
            }
            assert_eq!(p.means.len(), 6);
        }
    }

    #[test]
    fn gae_matches_values_computed_by_hand() {
        // One environment, three steps, gamma 0.9, lambda 0.8, no episode end:
        // delta2 = 1 + 0.9*4 - 3 = 1.6;        A2 = 1.6
        // delta1 = 0 + 0.9*3 - 2 = 0.7;        A1 = 0.7 + 0.72*1.6 = 1.852
        // delta0 = 2 + 0.9*2 - 1 = 2.8;        A0 = 2.8 + 0.72*1.852 = 4.13344
        let (adv, ret) = gae(
            &[2.0, 0.0, 1.0],
            &[1.0, 2.0, 3.0],
            &[false; 3],
            &[4.0],
            0.9,
            0.8,
        );
        let want = [4.13344, 1.852, 1.6];
        for (a, w) in adv.iter().zip(want) {
            assert!((a - w).abs() < 1e-5, "{adv:?}");
        }
        assert!((ret[0] - 5.13344).abs() < 1e-5);
        // An episode end after step 1 cuts the trace: A1 = 0 - 2 = -2, A0 = 2.8 + 0.72*(-2).
        let (adv, _) = gae(
            &[2.0, 0.0, 1.0],
            &[1.0, 2.0, 3.0],
            &[false, true, false],
            &[4.0],
            0.9,
            0.8,
        );
        assert!((adv[1] + 2.0).abs() < 1e-6 && (adv[0] - (2.8 - 1.44)).abs() < 1e-5);
        // Two environments interleave (index t * envs + e) without mixing.
        let (two, _) = gae(
            &[2.0, 5.0, 0.0, 5.0, 1.0, 5.0],
            &[1.0, 0.0, 2.0, 0.0, 3.0, 0.0],
            &[false; 6],
            &[4.0, 0.0],
            0.9,
            0.8,
        );
        assert!((two[0] - 4.13344).abs() < 1e-5 && (two[4] - 1.6).abs() < 1e-5);
    }

    #[test]
    fn a_timeout_is_bootstrapped_with_the_final_value_and_a_terminal_is_not() {
        let t = |timeout_value, done| Transition {
            obs: &[0.0],
            action: &[0.0],
            mean: &[0.0],
            log_prob: 0.0,
            value: 1.0,
            reward: 1.0,
            done,
            timeout_value,
        };
        let mut r = Rollout::new(2, 1, 1, vec![0.0]);
        r.push_step(&[t(Some(10.0), true), t(None, true)], 0.9)
            .unwrap();
        assert_eq!(r.rewards, [1.0 + 0.9 * 10.0, 1.0]);
        r.last_values = vec![100.0, 100.0];
        let (adv, _) = gae(&r.rewards, &r.values, &r.dones, &r.last_values, 0.9, 0.95);
        // Neither sees the next episode's value; the cut one sees its own final value.
        assert!(
            (adv[0] - 9.0).abs() < 1e-5 && adv[1].abs() < 1e-6,
            "{adv:?}"
        );
    }

    #[test]
    fn the_surrogate_is_clipped_only_where_it_would_gain() {
        // Positive advantage: gains beyond 1 + eps are cut, losses are not.
        assert_eq!(clipped_surrogate(1.5, 2.0, 0.2), 1.2 * 2.0);
        assert_eq!(clipped_surrogate(0.5, 2.0, 0.2), 0.5 * 2.0);
        // Negative advantage: the ratio is held at 1 - eps from below, never above.
        assert_eq!(clipped_surrogate(0.5, -2.0, 0.2), 0.8 * -2.0);
        assert_eq!(clipped_surrogate(1.5, -2.0, 0.2), 1.5 * -2.0);
        assert_eq!(clipped_surrogate(1.1, 3.0, 0.2), 1.1 * 3.0);
        // The batch form the update uses agrees with it everywhere on a grid.
        let (mut ratios, mut advs) = (vec![], vec![]);
        for i in 0..21 {
            for j in 0..9 {
                ratios.push(0.5 + 0.05 * i as f32);
                advs.push(-2.0 + 0.5 * j as f32);
            }
        }
        let device = Device::default();
        let got = clipped_surrogate_t(
            tensor1(ratios.clone(), &device),
            tensor1(advs.clone(), &device),
            0.2,
        )
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
        for ((r, a), g) in ratios.iter().zip(&advs).zip(got) {
            assert!(
                (g - clipped_surrogate(*r, *a, 0.2)).abs() < 1e-6,
                "{r} {a}: {g}"
            );
        }
    }

    #[test]
    fn non_finite_steps_are_refused_whole() {
        let mut r = Rollout::new(2, 2, 1, vec![0.0]);
        let good = Transition {
            obs: &[0.0, 1.0],
            action: &[0.5],
            mean: &[0.4],
            log_prob: -1.0,
            value: 0.0,
            reward: 0.0,
            done: false,
            timeout_value: None,
        };
        let bad = Transition {
            reward: f32::NAN,
            ..good
        };
        assert_eq!(
            r.push_step(&[good, bad], 0.95),
            Err(PpoError::NonFinite {
                what: "reward",
                step: 0,
                env: 1
            })
        );
        assert!(r.is_empty());
        let nan_obs = Transition {
            obs: &[f32::INFINITY, 0.0],
            ..good
        };
        assert!(matches!(
            r.push_step(&[nan_obs, good], 0.95),
            Err(PpoError::NonFinite {
                what: "observation",
                env: 0,
                ..
            })
        ));
        assert!(matches!(
            r.push_step(&[good], 0.95),
            Err(PpoError::Shape(_))
        ));
        r.push_step(&[good, good], 0.95).unwrap();
        assert_eq!(r.len(), 2);
    }
}
