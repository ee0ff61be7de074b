//! Training the strike-residual family: one decision per incoming ball, a correction of the
//! planner's strike (`player::learned::strike_obs`, `player::StrikeAdjust`), rewarded by the
//! referee's valid-return event of that ball.
//!
//! Each update plays fresh arenas against the serve machine of a condition, as `league eval`
//! does (both sides are the exploring policy, so every launch is received by it). A received
//! serve whose player decided a correction is one sample: its normalised features, the sampled
//! action, the Gaussian's mean and log-probability, the critic's value, and the reward. Every
//! sample ends its episode (a contextual bandit), so the advantage is the reward less the
//! critic's value, and the update is this crate's PPO ([`crate::ppo`]). Only the receiver's
//! first decision of a rally (the one for the serve) is a sample: lets, the serving side's
//! decisions on a returned ball, and the decisions of a rally that goes on give none.
//!
//! Seeds: update `u`'s arena `i` has seed `TRAIN_SEED_BASE * (seed + 1) + u * arenas + i`; an
//! evaluation seed below `TRAIN_SEED_BASE` (e.g. `league eval --seed 777000`) never meets a
//! training serve.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use arena::Controller;
use arena::{Arena, ArenaConfig, RallyResult};
use burn::prelude::*;
use player::learned::{Checkpoint, ObsNorm, PolicyPlayer, PolicySpec, PolicyStep, sha256_hex};
use rayon::prelude::*;
use vocab::ReceivedCounts;

use crate::ppo::{Batch, Ppo, PpoConfig, Segment};
use crate::reward::RewardTerms;
use crate::train::{RolloutSummary, UpdateLog};

/// Training arena seeds start at multiples of this (see the module doc).
pub const TRAIN_SEED_BASE: u64 = 1_000_000_000;
/// Simulated time an arena may take for its serves before the rollout gives up (s): far
/// above a serve's 2-3 s.
pub const ARENA_SIM_S_MAX: f64 = 3_600.0;

/// `learner train --family strike-residual` settings.
#[derive(Debug, Clone)]
pub struct StrikeTrainConfig {
    /// Arenas played in parallel per update.
    pub arenas: usize,
    /// Serves (lets included) each arena plays per update.
    pub serves_per_arena: u32,
    /// Updates to run.
    pub updates: usize,
    /// Hidden layers of actor and critic.
    pub hidden: Vec<usize>,
    /// The condition's arena (`Conditions::for_evaluation`): what `league eval` plays.
    pub arena: ArenaConfig,
    /// Initial log standard deviation of the policy's Gaussian.
    pub init_log_std: f64,
    /// PPO (gamma and lambda do not matter: every sample ends its episode).
    pub ppo: PpoConfig,
    /// Rewards: only `strike_valid_return` is paid.
    pub rewards: crate::reward::RewardConfig,
    /// Seed of arenas, network initialisation and action noise.
    pub seed: u64,
    /// Output folder (train.jsonl, policy.safetensors).
    pub out: PathBuf,
    /// Write a checkpoint every this many updates (0: only at the end).
    pub save_every: usize,
}

/// One decision (what the exploring player did, raw features included) and its reward.
#[derive(Debug, Clone)]
struct Sample {
    step: PolicyStep,
    reward: f32,
}

/// One arena's samples and received-serve counts.
#[derive(Debug, Default)]
struct ArenaRollout {
    samples: Vec<Sample>,
    counts: ReceivedCounts,
    /// The raw features of every decision either side made, rally balls included.
    every_decision: Vec<Vec<f32>>,
}

/// How a rollout plays: the arena, serves per arena, and the reward of a valid return.
#[derive(Debug, Clone, Copy)]
struct Play<'a> {
    arena: &'a ArenaConfig,
    serves: u32,
    valid_reward: f32,
}

/// Plays `play.serves` serves of one arena with the exploring policy on both sides.
fn play_arena(play: Play<'_>, ckpt: &Checkpoint, seed: u64) -> anyhow::Result<ArenaRollout> {
    let (cfg, serves, valid_reward) = (play.arena, play.serves, play.valid_reward);
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let robot = arena.robot().clone();
    let build = |k: u64| -> anyhow::Result<PolicyPlayer> {
        Ok(PolicyPlayer::new(ckpt.clone(), &robot, cfg, 2 * seed + k)?
            .exploring(seed.wrapping_mul(31).wrapping_add(k)))
    };
    let mut players = [build(0)?, build(1)?];
    let mut pending: [Option<PolicyStep>; 2] = [None, None];
    let mut out = ArenaRollout::default();
    let mut played = 0u32;
    while played < serves {
        anyhow::ensure!(
            !arena.output().done && arena.time_s() <= ARENA_SIM_S_MAX,
            "arena {seed} ended before its {serves} serves"
        );
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        // A side's first decision of a rally: the receiver's is the one for the serve (a
        // rally goes on after the return; later decisions earn no sample).
        for (p, player) in pending.iter_mut().zip(&players) {
            if let Some(step) = player.last_step() {
                out.every_decision.push(step.raw.clone());
            }
            if p.is_none() {
                *p = player.last_step().cloned();
            }
        }
        let step = arena.step(&a)?;
        for r in &step.rallies {
            if played >= serves {
                break;
            }
            played += 1;
            let receiver = r.server.other().index();
            let decided = pending[receiver].take();
            pending[r.server.index()] = None;
            if let RallyResult::Let { .. } = r.result {
                continue;
            }
            out.counts.serves += 1;
            out.counts.contacts += u64::from(r.receiver_contact);
            out.counts.valid_returns += u64::from(r.receiver_valid_return);
            if let Some(step) = decided {
                let reward = if r.receiver_valid_return {
                    valid_reward
                } else {
                    0.0
                };
                out.samples.push(Sample { step, reward });
            }
        }
    }
    Ok(out)
}

/// Plays `arenas` arenas in parallel, with seeds from `base` on.
fn rollout(
    play: Play<'_>,
    ckpt: &Checkpoint,
    base: u64,
    arenas: usize,
) -> anyhow::Result<ArenaRollout> {
    let parts: Vec<anyhow::Result<ArenaRollout>> = (0..arenas)
        .into_par_iter()
        .map(|i| play_arena(play, ckpt, base + i as u64))
        .collect();
    let mut all = ArenaRollout::default();
    for p in parts {
        let p = p?;
        all.samples.extend(p.samples);
        all.counts += p.counts;
        all.every_decision.extend(p.every_decision);
    }
    Ok(all)
}

/// The first arena seed of update `update` (see the module doc).
fn update_seed(cfg: &StrikeTrainConfig, update: usize) -> u64 {
    TRAIN_SEED_BASE
        .wrapping_mul(cfg.seed + 1)
        .wrapping_add((update * cfg.arenas) as u64)
}

/// Which decisions a fresh policy's observation normaliser is fitted to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NormFit {
    /// The receiver's decision on each serve (what `learner train` samples and `league eval`
    /// measures).
    Serves,
    /// Every decision of both sides, rally balls included (what league training samples:
    /// a returned ball's spin and speed lie outside a serve's, and would be clipped).
    EveryBall,
}

/// A fresh strike-residual policy for `arena`'s robot whose observation normaliser is fitted
/// to the decisions `fit` names in `arenas` x `serves` serves of its own play (the policy's
/// initial corrections are near 0, so these are the planner's plans), with arena seeds from
/// `seed_base` on. The normaliser is meant to stay fixed from then on, so every version
/// normalises alike.
pub fn fresh_strike_checkpoint(
    arena: &ArenaConfig,
    (hidden, init_log_std): (Vec<usize>, f64),
    (arenas, serves): (usize, u32),
    fit: NormFit,
    seed_base: u64,
    device: &Device,
) -> anyhow::Result<Checkpoint> {
    let spec = PolicySpec::strike_residual(&arena.robot.name, hidden);
    let mut ckpt = Checkpoint::init_with(spec.clone(), init_log_std, device);
    let play = Play {
        arena,
        serves,
        valid_reward: 0.0,
    };
    let played =
        rollout(play, &inference_copy(&ckpt)?, seed_base, arenas).context("normaliser rollout")?;
    let rows: Vec<&Vec<f32>> = match fit {
        NormFit::Serves => played.samples.iter().map(|s| &s.step.raw).collect(),
        NormFit::EveryBall => played.every_decision.iter().collect(),
    };
    anyhow::ensure!(
        !rows.is_empty(),
        "the normaliser rollout made no decision: no serve reached the striker's plan"
    );
    let mut norm = ObsNorm::new(spec.obs_dim);
    for r in &rows {
        norm.update(r);
    }
    ckpt.norm = norm;
    tracing::info!(
        decisions = rows.len(),
        ?fit,
        "observation normaliser fitted and frozen"
    );
    Ok(ckpt)
}

/// The samples as a PPO batch: one-step episodes, so advantage = reward - value.
fn batch_of(samples: &[Sample], spec: &PolicySpec, log_std: &[f32]) -> anyhow::Result<Batch> {
    let mut b = Batch::new(spec.obs_dim, spec.act_dim);
    for Sample { step: s, reward } in samples {
        b.push_segment(
            &Segment {
                obs: &s.obs,
                actions: &s.action,
                means: &s.mean,
                log_std,
                log_probs: &[s.log_prob],
                values: &[s.value],
                rewards: &[*reward],
                dones: &[true],
                last_value: 0.0,
            },
            0.0,
            0.0,
        )?;
    }
    Ok(b)
}

/// A copy of `ckpt` on the inference device (rollouts run there, in parallel).
fn inference_copy(ckpt: &Checkpoint) -> anyhow::Result<Checkpoint> {
    Ok(Checkpoint::from_bytes(
        &ckpt.to_bytes()?,
        None,
        &Device::default(),
    )?)
}

/// Trains; returns the final checkpoint's bytes. Before the first update one rollout of the
/// fresh policy fits the observation normaliser, which then stays fixed (so every update's
/// samples are normalised alike, and the checkpoint normalises as training did).
pub fn train_strike(
    cfg: &StrikeTrainConfig,
    mut progress: impl FnMut(&UpdateLog),
) -> anyhow::Result<Vec<u8>> {
    std::fs::create_dir_all(&cfg.out)?;
    let device = Device::default().autodiff();
    device.seed(cfg.seed);
    let mut ckpt = fresh_strike_checkpoint(
        &cfg.arena,
        (cfg.hidden.clone(), cfg.init_log_std),
        (cfg.arenas, cfg.serves_per_arena),
        NormFit::Serves,
        update_seed(cfg, 0),
        &device,
    )?;
    let spec = ckpt.spec.clone();
    let play = Play {
        arena: &cfg.arena,
        serves: cfg.serves_per_arena,
        valid_reward: cfg.rewards.strike_valid_return,
    };
    let mut ppo = Ppo::new(cfg.ppo.clone());
    let mut log = crate::tensorboard::RunLog::create(&cfg.out, "train")?;
    let mut env_steps = 0u64;
    for update in 1..=cfg.updates {
        let t0 = Instant::now();
        let r = rollout(
            play,
            &inference_copy(&ckpt)?,
            update_seed(cfg, update),
            cfg.arenas,
        )?;
        let rollout_s = t0.elapsed().as_secs_f64();
        anyhow::ensure!(
            !r.samples.is_empty(),
            "update {update}'s rollout made no decision"
        );
        let log_std: Vec<f32> = ckpt
            .model
            .log_std()
            .into_data()
            .try_to_vec()
            .unwrap_or_default();
        let batch = batch_of(&r.samples, &spec, &log_std)?;
        let t1 = Instant::now();
        let (model, stats) = ppo.update_batch(ckpt.model.clone(), &batch, &device)?;
        ckpt.model = model;
        ckpt.value_norm = stats.value_norm;
        let update_s = t1.elapsed().as_secs_f64();
        env_steps += r.samples.len() as u64;
        let samples = r.samples.len() as f32;
        let mut line = UpdateLog::new(
            RolloutSummary {
                update,
                env_steps,
                terms: RewardTerms::default(),
                counts: r.counts,
                contact_tau_m: 0.0,
                stage: 0,
                samples,
                rollout_s,
                update_s,
                predictor_mse: None,
            },
            &stats,
        );
        line.mean_reward = r.samples.iter().map(|s| s.reward).sum::<f32>() / samples;
        log.write(&line)?;
        progress(&line);
        if cfg.save_every > 0 && update % cfg.save_every == 0 {
            crate::train::save(&ckpt, &cfg.out, update)?;
        }
    }
    let bytes = crate::train::save(&ckpt, &cfg.out, cfg.updates)?;
    tracing::info!(sha256 = %sha256_hex(&bytes), "strike-residual policy written");
    Ok(bytes)
}
