//! `learner train`: the local trainer. Vectorised arenas in this process, no league: each arena
//! plays an endless game against the serve machine under a named condition, both humanoids
//! driven by the learning hierarchical policy (two environments per arena, mirrored, so every
//! launch is received by the policy). Per control step: every striker plans and its targets
//! join the observation (arenas in parallel), one batched forward pass samples every
//! environment's residuals, and every arena steps (in parallel). Rewards come from the arena's
//! physics flags and the referee's rally outcomes, never from position zones.
//!
//! After every `steps_per_env` steps PPO updates the policy; each update's statistics go to
//! tracing and one JSON line of `train.jsonl`; a checkpoint is written every `save_every`
//! updates and at the end (`policy.safetensors`, content-hashed).

use std::path::PathBuf;
use std::time::Instant;

use arena::Controller;
use arena::{Action, Arena, ArenaConfig};
use burn::prelude::*;
use player::learned::{
    ActionLimits, BallHistory, Checkpoint, Decision, Family, FlatPose, PREDICTOR_IN, PolicyFamily,
    PolicySpec, predicted_position, sha256_hex,
};
use player::policy::{Mlp, PREDICTOR_HIDDEN, PREDICTOR_OUT, sample_gaussian};
use player::signals::{SignalProbe, touch_error_m};
use player::striker::{PlannerConfig, Striker};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use vocab::ReceivedCounts;

use crate::ppo::{Ppo, PpoConfig, Rollout, Transition};
use crate::predictor::OnlinePredictor;

/// Predictor passes over its pairs after each PPO update.
pub const PREDICTOR_EPOCHS: usize = 2;

pub use crate::reward::{RewardConfig, RewardTerms};

/// The contact-threshold curriculum of the k1_tt report: the shaping threshold tau starts wide
/// and tightens, stage by stage, once the measured hit rate at the current tau is high enough.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Curriculum {
    /// Thresholds (m), widest first (the report: 0.35, 0.25, 0.15, 0.05).
    pub taus_m: Vec<f32>,
    /// Hit rate at the current tau (received serves whose closest blade approach is within it)
    /// that advances to the next stage.
    pub advance_hit_rate: f64,
    /// Received serves a stage must see before it may advance.
    pub serves_min: u64,
    /// Widen the serves with the stages: from the narrowed distribution at the first stage to
    /// the original one at the last, each range interpolated linearly (the k1_tt report's
    /// narrowed serve/reset distributions, widened back).
    pub widen_serves: bool,
    /// The contact event's weight from the last (strict) stage on; None keeps
    /// `rewards.contact_event` throughout (the default: the k1_tt report keeps its weights
    /// over the stages). Chosen as an experiment's knob: once the strict threshold is reached
    /// a touch is no longer the thing to learn, and a lower weight leaves the valid return and
    /// the flight terms to rank the touches.
    pub strict_contact_event: Option<f32>,
}

impl Default for Curriculum {
    fn default() -> Self {
        Self {
            taus_m: vec![0.35, 0.25, 0.15, 0.05],
            advance_hit_rate: 0.8,
            serves_min: 50,
            widen_serves: true,
            strict_contact_event: None,
        }
    }
}

/// Where a run is in its curriculum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CurriculumState {
    /// Stage (index into `taus_m`).
    pub stage: usize,
    /// Received serves seen in this stage.
    pub serves: u64,
    /// Of those, the ones within the stage's tau.
    pub hits: u64,
}

impl Curriculum {
    /// The serve distribution of `stage`: narrowed at stage 0, the original at the last.
    pub fn serves_at(&self, stage: usize) -> arena::config::ServeConfig {
        let (from, to) = (
            arena::config::ServeConfig::narrowed(),
            arena::config::ServeConfig::default(),
        );
        let f = stage as f64 / (self.taus_m.len().max(2) - 1) as f64;
        let f = f.clamp(0.0, 1.0);
        let lerp = |a: [f64; 2], b: [f64; 2]| [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
        arena::config::ServeConfig {
            vx_mps: lerp(from.vx_mps, to.vx_mps),
            vy_mps: lerp(from.vy_mps, to.vy_mps),
            vz_mps: lerp(from.vz_mps, to.vz_mps),
            ..to
        }
    }

    /// The rewards of `stage`: `base` with the stage's threshold and, from the last stage on,
    /// the strict contact event weight when one is set.
    pub fn rewards_at(&self, stage: usize, base: &RewardConfig) -> RewardConfig {
        let mut rw = base.clone();
        if let Some(&tau) = self.taus_m.get(stage).or(self.taus_m.last()) {
            rw.contact_tau_m = tau;
        }
        if let Some(w) = self.strict_contact_event
            && stage + 1 >= self.taus_m.len()
        {
            rw.contact_event = w;
        }
        rw
    }
}

impl CurriculumState {
    /// Counts an update's received serves and hits; returns the next stage's tau when the stage
    /// advances (the counts then start again).
    pub fn observe(&mut self, c: &Curriculum, serves: u64, hits: u64) -> Option<f32> {
        self.serves += serves;
        self.hits += hits;
        let rate = self.hits as f64 / self.serves.max(1) as f64;
        if self.stage + 1 < c.taus_m.len()
            && self.serves >= c.serves_min
            && rate >= c.advance_hit_rate
        {
            self.stage += 1;
            (self.serves, self.hits) = (0, 0);
            return Some(c.taus_m[self.stage]);
        }
        None
    }
}

/// `learner train` settings.
#[derive(Debug, Clone)]
pub struct TrainConfig {
    /// A per-step family: hierarchical, flat-reactive or flat-predictive.
    pub family: PolicyFamily,
    /// The contact-threshold curriculum (the k1_tt report's, for the flat family); None: the
    /// fixed `rewards.contact_tau_m`.
    pub curriculum: Option<Curriculum>,
    /// Arenas stepped in parallel (two environments each).
    pub arenas: usize,
    /// Control steps per environment per update (TTRL: 24).
    pub steps_per_env: usize,
    /// Updates to run.
    pub updates: usize,
    /// Hidden layers (TTRL: [512, 512, 128]).
    pub hidden: Vec<usize>,
    /// Serve condition (`arena::conditions` names; the curriculum's start is "narrowed").
    pub arena: ArenaConfig,
    /// Rewards.
    pub rewards: RewardConfig,
    /// The pose a flat policy's actions are offsets from (stance by default; ignored by the
    /// hierarchical family).
    pub flat_pose: FlatPose,
    /// The flat policy's unit-action bound (`PolicySpec::action_bound`; 1 keeps TTRL's
    /// 0.25 rad around the pose as the whole range; ignored by the hierarchical family).
    pub action_bound: f32,
    /// Predictive touchpoint shaping: pay `rewards.future_touchpoint` on the blade's offset
    /// from the ball predictor's future ball position (a predictor is trained for it even when
    /// the policy does not observe it).
    pub predictive_shaping: bool,
    /// Initial log standard deviation of the policy's Gaussian
    /// (`player::learned::INIT_LOG_STD` by default).
    pub init_log_std: f64,
    /// PPO.
    pub ppo: PpoConfig,
    /// Seed of arenas and action noise.
    pub seed: u64,
    /// Output folder (train.jsonl, policy.safetensors).
    pub out: PathBuf,
    /// Write a checkpoint every this many updates (0: only at the end).
    pub save_every: usize,
}

/// One update's line of `train.jsonl`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct UpdateLog {
    /// Update index (from 1).
    pub update: usize,
    /// Environment steps so far.
    pub env_steps: u64,
    /// Mean reward per step.
    pub mean_reward: f32,
    /// Mean of each term per step.
    pub terms: RewardTerms,
    /// Rallies received by the policy during the rollout, and its contacts and valid returns.
    pub rallies: u64,
    /// Contacts on received serves.
    pub contacts: u64,
    /// Valid returns of received serves.
    pub valid_returns: u64,
    /// Received serves whose closest blade approach was within the current contact tau.
    pub hits_at_tau: u64,
    /// The contact shaping threshold of this update (m).
    pub contact_tau_m: f32,
    /// Curriculum stage (from 0).
    pub stage: usize,
    /// KL of the policy at the end of the update from the rollout's, over the whole batch.
    pub kl: f32,
    /// The largest per-epoch KL of the update (same measure).
    #[serde(default)]
    pub kl_max: f32,
    /// Epochs the update ran (fewer after a KL early stop).
    #[serde(default)]
    pub epochs: usize,
    /// Learning rate the update's steps used.
    #[serde(default)]
    pub lr_used: f64,
    /// Fraction of clipped ratios.
    pub clip_fraction: f32,
    /// Explained variance of the returns.
    pub explained_variance: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// Learning rate of the next update.
    pub lr: f64,
    /// Rollout samples per second of wall time (rollout and update).
    pub samples_per_s: f64,
    /// Seconds of the rollout and of the update.
    pub rollout_s: f64,
    /// Update seconds.
    pub update_s: f64,
    /// The ball predictor's mean squared error (m^2) over its last fitting pass, when the run
    /// has one.
    #[serde(default)]
    pub predictor_mse: Option<f32>,
}

/// What a rollout gathered, for its update's [`UpdateLog`].
#[derive(Debug, Clone)]
pub struct RolloutSummary {
    /// Update index (from 1).
    pub update: usize,
    /// Environment steps so far.
    pub env_steps: u64,
    /// Mean of each reward term per sample.
    pub terms: RewardTerms,
    /// What happened to the received serves.
    pub counts: ReceivedCounts,
    /// The contact shaping threshold (m).
    pub contact_tau_m: f32,
    /// Curriculum stage.
    pub stage: usize,
    /// Samples in the update.
    pub samples: f32,
    /// Seconds of the rollout and of the update.
    pub rollout_s: f64,
    /// Update seconds.
    pub update_s: f64,
    /// The ball predictor's mean squared error, when the run has one.
    pub predictor_mse: Option<f32>,
}

impl UpdateLog {
    /// The log line of an update from what its rollout gathered and what the update did.
    pub fn new(r: RolloutSummary, s: &crate::ppo::UpdateStats) -> Self {
        Self {
            update: r.update,
            env_steps: r.env_steps,
            mean_reward: r.terms.total(),
            terms: r.terms,
            rallies: r.counts.serves,
            contacts: r.counts.contacts,
            valid_returns: r.counts.valid_returns,
            hits_at_tau: r.counts.hits_at_tau,
            contact_tau_m: r.contact_tau_m,
            stage: r.stage,
            kl: s.kl,
            kl_max: s.kl_max,
            epochs: s.epochs,
            lr_used: s.lr_used,
            clip_fraction: s.clip_fraction,
            explained_variance: s.explained_variance,
            entropy: s.entropy,
            lr: s.lr,
            samples_per_s: f64::from(r.samples) / (r.rollout_s + r.update_s),
            rollout_s: r.rollout_s,
            update_s: r.update_s,
            predictor_mse: r.predictor_mse,
        }
    }
}

/// One environment's step: its reward and terms, whether a rally ended, and the received
/// serves' (rallies, contacts, valid returns, hits at the contact tau) that ended in it.
#[derive(Debug, Clone, Copy, Default)]
struct EnvStep {
    reward: f32,
    terms: RewardTerms,
    done: bool,
    counts: ReceivedCounts,
}

/// A tensor's values (empty if it cannot be read as f32).
fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.detach().into_data().try_to_vec().unwrap_or_default()
}

struct Slot {
    arena: Arena,
    /// The policy's family: what it observes and how its action applies.
    family: &'static dyn Family,
    /// The scripted strikers of the families that use one.
    strikers: Option<[Striker; 2]>,
    /// The zero action of the families without one ([`PolicySpec::zero_pose`]).
    stance: Vec<f32>,
    base: [Action; 2],
    raw: [Vec<f32>; 2],
    prev: [Vec<f32>; 2],
    /// Each side's ball history (the predictor's input).
    history: [BallHistory; 2],
}

impl Slot {
    fn plan(&mut self) {
        let o = self.arena.output();
        for k in 0..2 {
            self.history[k].push(&o.obs[k]);
            let striker = self.strikers.as_mut().map(|s| &mut s[k]);
            self.base[k] = match striker {
                Some(s) => s.act(&o.obs[k], &o.mocap[k]),
                None => Action::hold(&self.stance),
            };
            let striker = self.strikers.as_ref().map(|s| &s[k]);
            self.family
                .observe(&o.obs[k], striker, &self.base[k], &mut self.raw[k]);
        }
    }

    /// Side `k`'s action for the policy's `action` (policy units).
    fn action(
        &mut self,
        k: usize,
        action: &[f32],
        spec: &PolicySpec,
        limits: &ActionLimits,
    ) -> Action {
        let striker = self.strikers.as_mut().map(|s| &mut s[k]);
        self.family
            .to_action(&self.base[k], action, spec, limits, striker)
    }
}

/// `n` arenas under `arena`, each planned for its first step.
fn make_slots(
    spec: &PolicySpec,
    robot: &arena::robot::RobotModel,
    arena: &ArenaConfig,
    n: usize,
    seed: u64,
) -> Result<Vec<Slot>, arena::ArenaError> {
    let zero = spec.zero_pose(robot, arena);
    (0..n)
        .map(|i| {
            let seed = seed.wrapping_add(i as u64 * 7_919);
            let family = spec.kind();
            let strikers = family.uses_striker().then(|| {
                [0, 1].map(|k| Striker::new(PlannerConfig::default(), robot, arena, seed * 2 + k))
            });
            let mut s = Slot {
                arena: Arena::new(arena.clone(), seed)?,
                family,
                strikers,
                base: [0, 1].map(|_| Action::hold(&zero)),
                stance: zero.clone(),
                raw: [Vec::new(), Vec::new()],
                prev: [vec![0.0; spec.act_dim], vec![0.0; spec.act_dim]],
                history: Default::default(),
            };
            s.plan();
            Ok(s)
        })
        .collect()
}

/// A fresh checkpoint of `family` whose observation normaliser is fitted to `steps` control
/// steps of `arenas` arenas played with zero actions (the scripted striker for the
/// hierarchical family, the stance for the flat one): what league training starts from when
/// no locally trained checkpoint is given (league training keeps the normaliser frozen).
pub fn fresh_checkpoint(
    family: PolicyFamily,
    hidden: Vec<usize>,
    arena: &ArenaConfig,
    arenas: usize,
    steps: usize,
    seed: u64,
) -> anyhow::Result<Checkpoint> {
    let robot = Arena::new(arena.clone(), seed)?.robot().clone();
    let spec = PolicySpec::for_family(family, &arena.robot.name, robot.num_joints(), hidden);
    let mut ckpt = Checkpoint::init(spec.clone(), &Device::default());
    let mut slots = make_slots(&spec, &robot, arena, arenas, seed)?;
    for _ in 0..steps {
        let raw: Vec<f32> = slots
            .iter()
            .flat_map(|s| s.raw.iter().flatten().copied())
            .collect();
        ckpt.norm.update(&raw);
        slots
            .par_iter_mut()
            .try_for_each(|s| -> Result<(), arena::ArenaError> {
                let a = s.base.clone();
                s.arena.step(&a)?;
                s.plan();
                Ok(())
            })?;
    }
    Ok(ckpt)
}

/// Mixed into a run's seed for its exploration noise, so it is not the arenas' stream.
pub const ACTION_NOISE_SEED_SALT: u64 = 0x5eed;

/// Mixed into a run's seed for the online ball predictor's minibatches.
pub const PREDICTOR_SEED_SALT: u64 = 0x9e3d;

/// The per-step families' environments during a run: the arenas and what every rollout step
/// needs to observe, act and reward them.
struct Envs<'a> {
    cfg: &'a TrainConfig,
    spec: PolicySpec,
    slots: Vec<Slot>,
    limits: ActionLimits,
    probe: SignalProbe,
    device: Device,
    /// The online ball predictor, when the family observes it or the shaping rewards it.
    predictor: Option<OnlinePredictor>,
}

/// What one rollout gathered besides its transitions.
struct Gathered {
    rollout: Rollout,
    terms: RewardTerms,
    counts: ReceivedCounts,
}

impl Envs<'_> {
    /// Environments (two per arena).
    fn len(&self) -> usize {
        2 * self.slots.len()
    }

    /// Every environment's predicted ball position (own frame), with a predictor.
    fn predict(&self) -> Option<Vec<[f32; 3]>> {
        let p = self.predictor.as_ref()?;
        let hs: Vec<&BallHistory> = self.slots.iter().flat_map(|s| s.history.iter()).collect();
        let d = p.predict(&hs, &self.device);
        Some(
            hs.iter()
                .enumerate()
                .map(|(e, h)| predicted_position(h, &d[3 * e..3 * e + 3]))
                .collect(),
        )
    }

    /// Every environment's observation (planned at the end of the previous step), raw.
    fn gather(&self, pred: &Option<Vec<[f32; 3]>>) -> Vec<f32> {
        let mut x = Vec::with_capacity(self.len() * self.spec.obs_dim);
        let predictive = self.spec.kind().predictive();
        for (e, raw) in self.slots.iter().flat_map(|s| s.raw.iter()).enumerate() {
            x.extend_from_slice(raw);
            if predictive && let Some(p) = pred {
                x.extend_from_slice(&p[e]);
            }
        }
        x
    }

    /// Steps every arena (in parallel) with the sampled actions; each environment's reward,
    /// terms, rally end and received-serve counts.
    fn step(
        &mut self,
        act: &[f32],
        rw: &RewardConfig,
        pred: &Option<Vec<[f32; 3]>>,
    ) -> anyhow::Result<Vec<EnvStep>> {
        let (spec, limits, probe) = (&self.spec, &self.limits, &self.probe);
        let ad = spec.act_dim;
        let dt = self.cfg.arena.physics.control_dt_s() as f32;
        let shaping = self.cfg.predictive_shaping;
        let results: Vec<anyhow::Result<[EnvStep; 2]>> = self
            .slots
            .par_iter_mut()
            .enumerate()
            .map(|(i, s)| {
                let a = [0, 1].map(|k| {
                    let r = &act[(2 * i + k) * ad..(2 * i + k + 1) * ad];
                    s.action(k, r, spec, limits)
                });
                let out = s.arena.step(&a)?;
                let mut res = [EnvStep::default(); 2];
                for k in 0..2 {
                    let r = &act[(2 * i + k) * ad..(2 * i + k + 1) * ad];
                    let sig = probe.signals(out, k, &a[k]);
                    let future = pred
                        .as_ref()
                        .filter(|_| shaping && s.history[k].latest().is_some())
                        .map(|p| touch_error_m(out.obs[k].paddle_pos, p[2 * i + k]));
                    let t = rw.terms(&sig, r, &s.prev[k], dt, future);
                    if !t.total().is_finite() {
                        // The rollout refuses the step and the run stops; say what made it.
                        tracing::error!(arena = i, side = k, terms = ?t, signals = ?sig, "non-finite reward");
                    }
                    s.prev[k].copy_from_slice(r);
                    res[k] = EnvStep {
                        reward: t.total(),
                        terms: t,
                        done: sig.rally_end,
                        counts: sig.received_counts(rw.contact_tau_m),
                    };
                }
                s.plan();
                Ok(res)
            })
            .collect();
        let mut flat = Vec::with_capacity(self.len());
        for r in results {
            flat.extend(r?);
        }
        if let Some(p) = &mut self.predictor {
            for (i, s) in self.slots.iter().enumerate() {
                for k in 0..2 {
                    p.observe(2 * i + k, &s.history[k], flat[2 * i + k].done);
                }
            }
        }
        Ok(flat)
    }

    /// One rollout of `steps_per_env` steps of every environment with `ckpt` (its normaliser
    /// updated on the way), bootstrapped from the value of the observation after the last step.
    fn rollout(
        &mut self,
        ckpt: &mut Checkpoint,
        rw: &RewardConfig,
        rng: &mut ChaCha8Rng,
    ) -> anyhow::Result<Gathered> {
        let (envs, od, ad) = (self.len(), self.spec.obs_dim, self.spec.act_dim);
        let log_std: Vec<f32> = values(ckpt.model.log_std());
        let std: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
        let mut g = Gathered {
            rollout: Rollout::new(envs, od, ad, log_std.clone()),
            terms: RewardTerms::default(),
            counts: ReceivedCounts::default(),
        };
        for _ in 0..self.cfg.steps_per_env {
            let pred = self.predict();
            let raw = self.gather(&pred);
            ckpt.norm.update(&raw);
            let x = normalised(ckpt, raw);
            let input =
                Tensor::<2>::from_data(TensorData::new(x.clone(), [envs, od]), &self.device);
            let mean: Vec<f32> = values(ckpt.model.mean(input.clone()));
            let value: Vec<f32> = values(ckpt.value(input));
            let act = sample_gaussian(&mean, &std, rng);
            let flat = self.step(&act, rw, &pred)?;
            let mut step = Vec::with_capacity(envs);
            for (e, st) in flat.iter().enumerate() {
                g.terms.add(&st.terms);
                g.counts += st.counts;
                step.push(Transition {
                    done: st.done,
                    ..Transition::of_env(e, &x, &act, &mean, &log_std, value[e], st.reward)
                });
            }
            g.rollout.push_step(&step, self.cfg.ppo.gamma)?;
        }
        let pred = self.predict();
        let x = normalised(ckpt, self.gather(&pred));
        let input = Tensor::<2>::from_data(TensorData::new(x, [envs, od]), &self.device);
        g.rollout.last_values = values(ckpt.value(input));
        Ok(g)
    }

    /// Fits the ball predictor after an update (and gives it to a predictive policy); its
    /// mean squared error, when the run has one.
    fn fit_predictor(&mut self, ckpt: &mut Checkpoint) -> Option<f32> {
        let p = self.predictor.as_mut()?;
        let mse = p.fit(PREDICTOR_EPOCHS, &self.device);
        if self.spec.kind().predictive() {
            ckpt.model.set_predictor(p.model.clone());
        }
        mse
    }
}

/// Rows of observation features normalised by the checkpoint's statistics.
fn normalised(ckpt: &Checkpoint, mut x: Vec<f32>) -> Vec<f32> {
    for row in x.chunks_mut(ckpt.spec.obs_dim) {
        ckpt.norm.apply(row);
    }
    x
}

/// Trains; returns the final checkpoint's bytes.
pub fn train(cfg: &TrainConfig, mut progress: impl FnMut(&UpdateLog)) -> anyhow::Result<Vec<u8>> {
    std::fs::create_dir_all(&cfg.out)?;
    let device = Device::default().autodiff();
    // The initial weights come from the backend's generator: seeded, a run repeats.
    device.seed(cfg.seed);
    let robot = Arena::new(cfg.arena.clone(), cfg.seed)?.robot().clone();
    let n = robot.num_joints();
    anyhow::ensure!(
        player::learned::family::of(cfg.family).decision() == Decision::PerStep,
        "the {} family decides once per ball: it trains with learner::strike, not per-step PPO",
        cfg.family
    );
    let spec = PolicySpec::for_family(cfg.family, &cfg.arena.robot.name, n, cfg.hidden.clone())
        .with_flat_pose(cfg.flat_pose)
        .with_action_bound(cfg.action_bound)?;
    let mut ckpt = Checkpoint::init_with(spec.clone(), cfg.init_log_std, &device);
    let mut arena_cfg = cfg.arena.clone();
    if let Some(c) = &cfg.curriculum
        && c.widen_serves
    {
        arena_cfg.serve = c.serves_at(0);
    }
    let predictor = (spec.kind().predictive() || cfg.predictive_shaping).then(|| {
        let m =
            ckpt.model.predictor().cloned().unwrap_or_else(|| {
                Mlp::new(PREDICTOR_IN, &PREDICTOR_HIDDEN, PREDICTOR_OUT, &device)
            });
        OnlinePredictor::new(m, 2 * cfg.arenas, cfg.seed ^ PREDICTOR_SEED_SALT)
    });
    let mut envs = Envs {
        cfg,
        slots: make_slots(&spec, &robot, &arena_cfg, cfg.arenas, cfg.seed)?,
        limits: ActionLimits::of(&robot, &cfg.arena),
        probe: SignalProbe::new(&robot, &cfg.arena),
        spec,
        device: device.clone(),
        predictor,
    };
    let mut ppo = Ppo::new(cfg.ppo.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ ACTION_NOISE_SEED_SALT);
    let mut log = crate::tensorboard::RunLog::create(&cfg.out, "train")?;
    let mut curriculum = CurriculumState::default();
    let mut rw = match &cfg.curriculum {
        Some(c) => c.rewards_at(0, &cfg.rewards),
        None => cfg.rewards.clone(),
    };
    let mut env_steps = 0u64;
    for update in 1..=cfg.updates {
        let t0 = Instant::now();
        let tau_now = rw.contact_tau_m;
        let g = envs.rollout(&mut ckpt, &rw, &mut rng)?;
        env_steps += g.rollout.len() as u64;
        let rollout_s = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let (model, stats) = ppo.update(ckpt.model.clone(), &g.rollout, &device)?;
        ckpt.model = model;
        ckpt.value_norm = stats.value_norm;
        let predictor_mse = envs.fit_predictor(&mut ckpt);
        let update_s = t1.elapsed().as_secs_f64();
        let samples = g.rollout.len() as f32;
        let line = UpdateLog::new(
            RolloutSummary {
                update,
                env_steps,
                terms: g.terms.mean_over(samples),
                counts: g.counts,
                contact_tau_m: tau_now,
                stage: curriculum.stage,
                samples,
                rollout_s,
                update_s,
                predictor_mse,
            },
            &stats,
        );
        log.write(&line)?;
        if let Some(c) = &cfg.curriculum
            && let Some(tau) = curriculum.observe(c, g.counts.serves, g.counts.hits_at_tau)
        {
            rw = c.rewards_at(curriculum.stage, &cfg.rewards);
            if c.widen_serves {
                // New serves need new arenas; the next rollout starts from fresh ones.
                arena_cfg.serve = c.serves_at(curriculum.stage);
                envs.slots = make_slots(
                    &envs.spec,
                    &robot,
                    &arena_cfg,
                    cfg.arenas,
                    cfg.seed + update as u64,
                )?;
                envs.predictor = envs.predictor.map(|p| p.reset_pending());
            }
            tracing::info!(stage = curriculum.stage, tau_m = tau, contact_event = rw.contact_event, serve_vx_mps = ?arena_cfg.serve.vx_mps, "curriculum advanced");
        }
        progress(&line);
        if cfg.save_every > 0 && update % cfg.save_every == 0 {
            save(&ckpt, &cfg.out, update)?;
        }
    }
    save(&ckpt, &cfg.out, cfg.updates)
}

/// Writes a checkpoint as `policy-UPDATE.safetensors` and `policy.safetensors`; its bytes.
pub(crate) fn save(
    ckpt: &Checkpoint,
    out: &std::path::Path,
    update: usize,
) -> anyhow::Result<Vec<u8>> {
    let bytes = ckpt.to_bytes()?;
    std::fs::write(out.join(format!("policy-{update:05}.safetensors")), &bytes)?;
    std::fs::write(out.join("policy.safetensors"), &bytes)?;
    tracing::info!(update, sha256 = %sha256_hex(&bytes), "checkpoint written");
    Ok(bytes)
}

/// Updates in the moving average of the learning-curve plot.
pub const PLOT_SMOOTHING_UPDATES: usize = 20;

/// The learning curves as a PNG, each a moving average over [`PLOT_SMOOTHING_UPDATES`]
/// updates: mean reward per step (blue, scaled from its lowest to its highest value) and the
/// valid-return rate of received serves (red, 0 to 100 %, grid every 25 %), per update.
pub fn plot(lines: &[UpdateLog], path: &std::path::Path) -> anyhow::Result<()> {
    use image::{Rgb, RgbImage};
    let (w, h, pad) = (640u32, 360u32, 30u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for tick in 0..=4u32 {
        let y = h - pad - tick * (h - 2 * pad) / 4;
        for x in pad..w - pad {
            img.put_pixel(x, y, Rgb([220, 220, 220]));
        }
        player::bench::text(
            &mut img,
            &format!("{}", tick * 25),
            2,
            y.saturating_sub(4),
            Rgb([200, 40, 40]),
        );
    }
    let k = PLOT_SMOOTHING_UPDATES;
    let smooth = |v: Vec<f64>, weights: Vec<f64>| -> Vec<f64> {
        (0..v.len())
            .map(|i| {
                let lo = i.saturating_sub(k - 1);
                let ws: f64 = weights[lo..=i].iter().sum();
                v[lo..=i]
                    .iter()
                    .zip(&weights[lo..=i])
                    .map(|(a, b)| a * b)
                    .sum::<f64>()
                    / ws.max(1e-9)
            })
            .collect()
    };
    let reward = smooth(
        lines.iter().map(|l| f64::from(l.mean_reward)).collect(),
        vec![1.0; lines.len()],
    );
    // Valid returns over rallies, pooled over the window.
    let valid = smooth(
        lines
            .iter()
            .map(|l| l.valid_returns as f64 / l.rallies.max(1) as f64)
            .collect(),
        lines.iter().map(|l| l.rallies as f64).collect(),
    );
    let (lo, hi) = reward
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &r| {
            (a.min(r), b.max(r))
        });
    let span = (hi - lo).max(1e-9);
    let n = lines.len().max(2);
    let x_of = |i: usize| f64::from(pad) + i as f64 * f64::from(w - 2 * pad) / (n - 1) as f64;
    let y_of = |v: f64| f64::from(h - pad) - v.clamp(0.0, 1.0) * f64::from(h - 2 * pad);
    let scaled: Vec<f64> = reward.iter().map(|r| (r - lo) / span).collect();
    for (colour, ys) in [(Rgb([40, 90, 200]), &scaled), (Rgb([200, 40, 40]), &valid)] {
        for i in 1..ys.len() {
            let (x0, y0, x1, y1) = (x_of(i - 1), y_of(ys[i - 1]), x_of(i), y_of(ys[i]));
            // Two pixels thick.
            for dy in [0.0, 1.0] {
                let (a, b) = ((x0 as f32, (y0 + dy) as f32), (x1 as f32, (y1 + dy) as f32));
                arena::tools::render::line(&mut img, a, b, colour);
            }
        }
    }
    img.save(path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curriculum_advances_on_the_measured_hit_rate_and_stops_at_its_last_stage() {
        let c = Curriculum::default();
        let mut st = CurriculumState::default();
        // Too few serves, however good: no advance.
        assert_eq!(st.observe(&c, 30, 30), None);
        // 50 serves, 40 hits (80 %): advance to 0.25 m, counts restart.
        assert_eq!(st.observe(&c, 20, 10), Some(0.25));
        assert_eq!((st.stage, st.serves, st.hits), (1, 0, 0));
        // Below the rate: stays, however many serves.
        assert_eq!(st.observe(&c, 500, 300), None);
        assert_eq!(st.stage, 1);
        assert_eq!(st.observe(&c, 1_000, 1_000), Some(0.15));
        assert_eq!(st.observe(&c, 100, 100), Some(0.05));
        assert_eq!(st.observe(&c, 100, 100), None);
        assert_eq!(st.stage, 3);
    }

    #[test]
    fn a_strict_contact_event_applies_from_the_last_stage_only() {
        let base = RewardConfig::default();
        let kept = Curriculum::default();
        let lowered = Curriculum {
            strict_contact_event: Some(0.0),
            ..Curriculum::default()
        };
        for stage in 0..4 {
            let (k, l) = (
                kept.rewards_at(stage, &base),
                lowered.rewards_at(stage, &base),
            );
            assert_eq!(k.contact_tau_m, kept.taus_m[stage]);
            assert_eq!(k.contact_event, base.contact_event);
            // Only the contact event differs, and only at the strict stage.
            let want = if stage == 3 { 0.0 } else { base.contact_event };
            assert_eq!(l.contact_event, want, "stage {stage}");
            assert_eq!(
                RewardConfig {
                    contact_event: 0.0,
                    ..l
                },
                RewardConfig {
                    contact_event: 0.0,
                    ..k
                }
            );
        }
        // Past the last stage it stays strict.
        assert_eq!(lowered.rewards_at(9, &base).contact_tau_m, 0.05);
        assert_eq!(lowered.rewards_at(9, &base).contact_event, 0.0);
    }
}
