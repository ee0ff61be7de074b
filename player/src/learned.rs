//! Learned players: the hierarchical family of HITTER, a policy that adds residual joint and
//! carriage targets to the scripted striker's, so learning starts from the planner's skill;
//! the strike-residual family, which corrects the planner's strike once per incoming ball
//! ([`strike_obs`], [`StrikeAdjust`]); and the flat families, which act alone.
//!
//! - [`hierarchical_obs`]: what the policy sees: the player's flattened observation
//!   (proprioception and the ball as motion capture delivers it), the striker's targets for this
//!   step, and its plan (a strike planned, the blade's strike position, time to strike).
//! - [`ObsNorm`]: running mean and variance of observations (Welford/Chan), frozen in a
//!   checkpoint so inference normalises as training did.
//! - [`Checkpoint`]: the network and its normaliser as safetensors bytes, with the JSON
//!   [`PolicySpec`] in the safetensors metadata; content-addressed by SHA-256 for the league.
//!   Loading checks the hash (when given), the spec, and every tensor's shape, and refuses a
//!   mismatch with the reason.
//! - [`PolicyPlayer`]: a `Controller` running a checkpoint with the Gaussian's mean, or, in a
//!   training match, sampling from it and keeping each step's input, action, log-probability
//!   and value for the learner.

use arena::Controller;
use arena::mocap::MocapSample;
use arena::robot::RobotModel;
use arena::{Action, ArenaConfig, Observation};
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};
use thiserror::Error;
pub use vocab::{FlatPose, PolicyFamily};

use crate::batched::BatchedNet;
use crate::policy::{ActorCritic, ActorCriticConfig};
use crate::striker::{PlannerConfig, StrikeAdjust, Striker};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Longest time to strike the observation carries (s); later strikes read as this.
pub const TAU_OBS_MAX_S: f32 = 2.0;

/// Features the hierarchical policy sees for a robot of `n_joints` joints.
pub fn hierarchical_obs_len(n_joints: usize) -> usize {
    Observation::flat_len(n_joints) + n_joints + 3 + 5
}

/// Actions of the hierarchical policy: a residual per joint and three carriage residuals.
pub fn hierarchical_act_len(n_joints: usize) -> usize {
    n_joints + 3
}

/// Writes the hierarchical observation: the flat observation, the striker's action (joint and
/// carriage targets), and its plan (1 if a strike is planned, the blade's strike position in the
/// own frame, the time to strike clamped to [0, `TAU_OBS_MAX_S`]).
pub fn hierarchical_obs(obs: &Observation, striker: &Striker, base: &Action, out: &mut Vec<f32>) {
    let flat = Observation::flat_len(obs.joint_pos.len());
    out.clear();
    out.resize(flat, 0.0);
    obs.write_flat(&mut out[..flat]);
    out.extend_from_slice(&base.joint_targets);
    out.extend_from_slice(&base.base_target);
    match striker.plan() {
        Some(p) => {
            out.push(1.0);
            out.extend(p.paddle_pos.iter().map(|&x| x as f32));
            out.push(((p.t_strike_s - obs.t_s) as f32).clamp(0.0, TAU_OBS_MAX_S));
        }
        None => out.extend_from_slice(&[0.0; 5]),
    }
}

/// The strike-residual family decides its correction at the first control step of an incoming
/// ball whose planned strike is at most this far ahead (s): late enough for the plan to have
/// settled (the planner's strike-point prediction is 1.02 cm median / 2.21 cm p95 off at 0.3 s
/// before the strike, against 2.79 / 8.79 cm at 0.5 s; docs/results/planner.md), early enough
/// for the approach (`PlannerConfig::approach_s`) to follow the corrected path. A plan first
/// made later is decided at once.
pub const STRIKE_DECIDE_TAU_S: f64 = 0.3;
/// Strike-residual action scales per unit of action (each action clamped to [-1, 1]): blade
/// position (m), blade velocity (m/s), normal yaw and pitch (rad), strike time (s). Chosen to
/// cover the planner's measured errors at the strike (docs/results/planner.md, serves): the
/// strike point's p95 prediction error at 0.3 s (2.2 cm), the outgoing speed ratio's p10-p90
/// (0.90-1.06, about 0.3 m/s at 4 m/s), twice the outgoing yaw and elevation errors' p10-p90
/// (about 2-3 degrees, 0.05 rad), the contact-time error's median (9 ms).
pub const STRIKE_SCALES: [f64; 9] = [0.03, 0.03, 0.03, 0.3, 0.3, 0.3, 0.1, 0.1, 0.01];
/// Actions of the strike-residual family.
pub const STRIKE_ACT_LEN: usize = STRIKE_SCALES.len();
/// Features the strike-residual family sees.
pub const STRIKE_OBS_LEN: usize = 29;

/// The strike-residual family's features when the striker's plan for the current ball is due
/// for a decision (see [`STRIKE_DECIDE_TAU_S`]; None otherwise, or once a correction is set):
/// the planned ball position, incoming velocity and spin at the strike, the blade's planned
/// position, normal and velocity, the landing target, the time to the strike, the hand
/// (1 forehand), the carriage now and its planned target (own frame).
pub fn strike_obs(obs: &Observation, striker: &Striker) -> Option<Vec<f32>> {
    if !obs.in_play || striker.adjust().is_some() {
        return None;
    }
    let p = striker.plan()?;
    let tau = p.t_strike_s - obs.t_s;
    if tau > STRIKE_DECIDE_TAU_S || tau <= 0.0 {
        return None;
    }
    let carriage = [0, 1, 2].map(|i| f64::from(obs.carriage[i]));
    let mut x = Vec::with_capacity(STRIKE_OBS_LEN);
    for v in [
        p.ball_pos,
        p.ball_vel_in,
        p.ball_spin_in,
        p.paddle_pos,
        p.paddle_normal,
        p.paddle_vel,
        p.target,
    ] {
        x.extend(v.iter().map(|&c| c as f32));
    }
    x.push(tau as f32);
    x.push(if p.forehand { 1.0 } else { 0.0 });
    x.extend(carriage.iter().map(|&c| c as f32));
    x.extend(p.base_target.unwrap_or(carriage).iter().map(|&c| c as f32));
    debug_assert_eq!(x.len(), STRIKE_OBS_LEN);
    Some(x)
}

/// The strike correction of an action (each component clamped to [-1, 1], then scaled by
/// [`STRIKE_SCALES`]).
pub fn strike_adjust(action: &[f32]) -> StrikeAdjust {
    let a = |k: usize| {
        f64::from(action.get(k).copied().unwrap_or(0.0).clamp(-1.0, 1.0)) * STRIKE_SCALES[k]
    };
    StrikeAdjust {
        pos_m: [a(0), a(1), a(2)],
        vel_mps: [a(3), a(4), a(5)],
        normal_rad: [a(6), a(7)],
        time_s: a(8),
    }
}

/// Joint target scale of the flat family around the default pose (rad per unit action; TTRL's
/// action scale 0.25, PHYSICS.md).
pub const FLAT_JOINT_SCALE_RAD: f32 = 0.25;
/// Carriage target scale of the flat family around the anchor (m, m, rad per unit action).
pub const FLAT_BASE_SCALE: f32 = 0.3;

/// The flat family's observation: the player's flattened observation alone (the k1_tt report's
/// reactive policy: proprioception and the current ball state).
pub fn flat_obs(obs: &Observation, out: &mut Vec<f32>) {
    out.clear();
    out.resize(Observation::flat_len(obs.joint_pos.len()), 0.0);
    obs.write_flat(out);
}

/// Ball positions in the predictor's history (PHYSICS.md: a history of 5 ball observations).
pub const BALL_HISTORY: usize = 5;
/// Input features of the ball predictor: the latest position and its differences to the
/// `BALL_HISTORY - 1` earlier ones (m, own frame).
pub const PREDICTOR_IN: usize = 3 * BALL_HISTORY;
/// Control steps ahead the predictor looks (10 steps, 0.2 s at 50 Hz: about the time from the
/// bounce on the receiver's half to the strike; chosen).
pub const PREDICT_HORIZON_STEPS: usize = 10;

/// The last [`BALL_HISTORY`] ball positions a player saw during the live rally, one per control
/// step; cleared when the ball is out of play or not yet seen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BallHistory {
    pos: std::collections::VecDeque<[f32; 3]>,
}

impl BallHistory {
    /// Records this step's observation.
    pub fn push(&mut self, obs: &Observation) {
        if !obs.in_play || !obs.ball.visible {
            self.pos.clear();
            return;
        }
        if self.pos.len() == BALL_HISTORY {
            self.pos.pop_front();
        }
        self.pos.push_back(obs.ball.pos);
    }

    /// The latest position, when the ball is in play and seen.
    pub fn latest(&self) -> Option<[f32; 3]> {
        self.pos.back().copied()
    }

    /// The predictor's input (zeros when nothing is seen; a short history repeats its oldest
    /// position).
    pub fn features(&self) -> [f32; PREDICTOR_IN] {
        let mut f = [0.0; PREDICTOR_IN];
        let Some(last) = self.latest() else { return f };
        f[..3].copy_from_slice(&last);
        let n = self.pos.len();
        for k in 1..BALL_HISTORY {
            let earlier = self.pos[n.saturating_sub(1 + k)];
            for i in 0..3 {
                f[3 * k + i] = last[i] - earlier[i];
            }
        }
        f
    }
}

/// The predicted future ball position (own frame) from a predictor output (a displacement):
/// the latest position plus the displacement, or zeros when the ball is not seen.
pub fn predicted_position(history: &BallHistory, displacement: &[f32]) -> [f32; 3] {
    match history.latest() {
        Some(p) => [0, 1, 2].map(|i| p[i] + displacement[i]),
        None => [0.0; 3],
    }
}

/// What a checkpoint is: family, network shape, action scales, the robot it drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicySpec {
    /// What the network drives (stored by name in the checkpoint; an unknown name does not
    /// load).
    pub family: PolicyFamily,
    /// The robot (its name in the arena config).
    pub robot: String,
    /// Observation features.
    pub obs_dim: usize,
    /// Action dimensions.
    pub act_dim: usize,
    /// Hidden layers of actor and critic.
    pub hidden: Vec<usize>,
    /// Joint residual per unit of action (rad). TTRL scales absolute joint targets by 0.25
    /// around the default pose (PHYSICS.md); a residual on the striker's targets needs less.
    pub joint_residual_rad: f32,
    /// Carriage residual per unit of action (m for x and y, rad for yaw).
    pub base_residual: f32,
    /// The pose the flat families' actions are offsets from (their zero action); the stance
    /// for the others and for checkpoints written before the field existed.
    #[serde(default)]
    pub flat_pose: FlatPose,
    /// Each unit action is clamped to `[-action_bound, action_bound]` before it is scaled: 1
    /// for every family by default and for checkpoints written before the field existed. A
    /// flat family may take more (`learner train --action-bound`, at most
    /// [`ACTION_BOUND_MAX`]): at 1 its range around the upright pose (0.25 rad per joint, 0.3
    /// m of carriage) cannot hold the planner's strokes, which return 0.0 % of 200 narrowed
    /// serves clamped to it and 85.5 % clamped to 4 units (`cargo run --release -p worker
    /// --example flat_box -- 200 1 2 4 0`, docs/results/learning.md).
    #[serde(default = "unit_action_bound")]
    pub action_bound: f32,
}

/// The largest [`PolicySpec::action_bound`] a checkpoint may carry: at the flat scales, 2 rad
/// of joint offset, more than the planner's strokes ask for (about 1.1-1.4 rad, `flat_box`).
pub const ACTION_BOUND_MAX: f32 = 8.0;

fn unit_action_bound() -> f32 {
    1.0
}

impl PolicySpec {
    /// The hierarchical family for a robot with `n_joints` joints.
    pub fn hierarchical(robot: &str, n_joints: usize, hidden: Vec<usize>) -> Self {
        Self {
            family: PolicyFamily::Hierarchical,
            robot: robot.into(),
            obs_dim: hierarchical_obs_len(n_joints),
            act_dim: hierarchical_act_len(n_joints),
            hidden,
            joint_residual_rad: 0.1,
            base_residual: 0.1,
            flat_pose: FlatPose::Stance,
            action_bound: 1.0,
        }
    }

    /// The strike-residual family: one correction of the striker's strike per incoming ball
    /// (scales [`STRIKE_SCALES`]; the joint and carriage residual fields are unused, 0).
    pub fn strike_residual(robot: &str, hidden: Vec<usize>) -> Self {
        Self {
            family: PolicyFamily::StrikeResidual,
            robot: robot.into(),
            obs_dim: STRIKE_OBS_LEN,
            act_dim: STRIKE_ACT_LEN,
            hidden,
            joint_residual_rad: 0.0,
            base_residual: 0.0,
            flat_pose: FlatPose::Stance,
            action_bound: 1.0,
        }
    }

    /// The flat reactive family for a robot with `n_joints` joints.
    pub fn flat_reactive(robot: &str, n_joints: usize, hidden: Vec<usize>) -> Self {
        Self {
            family: PolicyFamily::FlatReactive,
            robot: robot.into(),
            obs_dim: Observation::flat_len(n_joints),
            act_dim: n_joints + 3,
            hidden,
            joint_residual_rad: FLAT_JOINT_SCALE_RAD,
            base_residual: FLAT_BASE_SCALE,
            flat_pose: FlatPose::Stance,
            action_bound: 1.0,
        }
    }

    /// The flat predictive family: the flat observation plus the ball predictor's future
    /// ball position.
    pub fn flat_predictive(robot: &str, n_joints: usize, hidden: Vec<usize>) -> Self {
        Self {
            family: PolicyFamily::FlatPredictive,
            obs_dim: Observation::flat_len(n_joints) + 3,
            ..Self::flat_reactive(robot, n_joints, hidden)
        }
    }

    /// This spec with its flat actions offset from `pose` (the flat families; the others
    /// keep the stance).
    pub fn with_flat_pose(mut self, pose: FlatPose) -> Self {
        if !self.uses_striker() {
            self.flat_pose = pose;
        }
        self
    }

    /// This spec with its flat actions clamped to `[-bound, bound]` units (the flat families;
    /// the others keep 1). Refused unless `bound` is finite and within 1..=[`ACTION_BOUND_MAX`].
    pub fn with_action_bound(mut self, bound: f32) -> Result<Self, CheckpointError> {
        check_action_bound(bound)?;
        if !self.uses_striker() {
            self.action_bound = bound;
        }
        Ok(self)
    }

    /// The joint targets of this policy's zero action on `robot` in `arena`: the flat pose
    /// for the flat families, the stance (the striker's fallback) for the others.
    pub fn zero_pose(&self, robot: &RobotModel, arena: &ArenaConfig) -> Vec<f32> {
        match self.flat_pose {
            FlatPose::Upright if !self.uses_striker() => {
                arena::scripted::upright_pose(robot, arena)
            }
            _ => robot.stance(),
        }
    }

    /// Whether the policy observes the ball predictor's output.
    pub fn predictive(&self) -> bool {
        self.family == PolicyFamily::FlatPredictive
    }

    /// The spec of `family`.
    pub fn for_family(
        family: PolicyFamily,
        robot: &str,
        n_joints: usize,
        hidden: Vec<usize>,
    ) -> Self {
        match family {
            PolicyFamily::Hierarchical => Self::hierarchical(robot, n_joints, hidden),
            PolicyFamily::StrikeResidual => Self::strike_residual(robot, hidden),
            PolicyFamily::FlatReactive => Self::flat_reactive(robot, n_joints, hidden),
            PolicyFamily::FlatPredictive => Self::flat_predictive(robot, n_joints, hidden),
        }
    }

    /// Whether the policy adds per-step residuals to the scripted striker's targets.
    pub fn hierarchical_family(&self) -> bool {
        self.family == PolicyFamily::Hierarchical
    }

    /// Whether the policy corrects the scripted striker's strike once per ball.
    pub fn strike_family(&self) -> bool {
        self.family.per_ball()
    }

    /// Whether the policy plays through the scripted striker.
    pub fn uses_striker(&self) -> bool {
        self.family.uses_striker()
    }

    /// The (observation, action) sizes of this family on a robot of `n_joints` joints.
    pub fn dims_for(&self, n_joints: usize) -> (usize, usize) {
        let s = Self::for_family(self.family, &self.robot, n_joints, vec![]);
        (s.obs_dim, s.act_dim)
    }

    /// The network config.
    pub fn net(&self) -> ActorCriticConfig {
        ActorCriticConfig::new(self.obs_dim, self.act_dim)
            .with_hidden(self.hidden.clone())
            .with_predictor_in(if self.predictive() { PREDICTOR_IN } else { 0 })
    }
}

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

/// Why a checkpoint was refused.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// The bytes do not hash to what was asked for.
    #[error("checkpoint bytes hash to {actual}, expected {expected}")]
    Hash {
        /// Expected SHA-256.
        expected: String,
        /// Actual SHA-256.
        actual: String,
    },
    /// Not a safetensors file with this project's metadata.
    #[error("not a policy checkpoint: {0}")]
    Format(String),
    /// The spec does not fit the network or the robot.
    #[error("checkpoint does not fit: {0}")]
    Mismatch(String),
}

/// Initial log standard deviation of a fresh policy's Gaussian (std 0.37 in action units:
/// 0.037 rad of residual noise per joint for the hierarchical family; chosen below rsl_rl's
/// std 1.0 so a fresh residual policy still plays like the planner while it explores).
pub const INIT_LOG_STD: f64 = -1.0;

/// A policy and its observation normaliser.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// What it is.
    pub spec: PolicySpec,
    /// Observation statistics.
    pub norm: ObsNorm,
    /// The scale of the critic's output: its head predicts normalised returns.
    pub value_norm: ValueNorm,
    /// The network.
    pub model: ActorCritic,
}

/// The critic's output scale: the head predicts `(return - mean) / std`, so [`Checkpoint::value`]
/// is `mean + std * head` (running return statistics kept by the learner; identity for a
/// checkpoint saved without them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValueNorm {
    /// Mean of the returns.
    pub mean: f32,
    /// Their standard deviation.
    pub std: f32,
}

impl Default for ValueNorm {
    fn default() -> Self {
        Self {
            mean: 0.0,
            std: 1.0,
        }
    }
}

/// SHA-256 of bytes, lowercase hex ([`vocab::Sha256::of`]'s text).
pub fn sha256_hex(bytes: &[u8]) -> String {
    vocab::Sha256::of(bytes).into()
}

pub use vocab::hex;

/// The metadata of a safetensors file (its JSON header's `__metadata__`).
fn metadata(bytes: &[u8]) -> Result<serde_json::Map<String, serde_json::Value>, CheckpointError> {
    let len = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as usize)
        .ok_or_else(|| CheckpointError::Format("shorter than a safetensors header".into()))?;
    let header = bytes
        .get(8..8usize.saturating_add(len))
        .ok_or_else(|| CheckpointError::Format("truncated safetensors header".into()))?;
    let v: serde_json::Value = serde_json::from_slice(header)
        .map_err(|e| CheckpointError::Format(format!("header is not JSON: {e}")))?;
    v.get("__metadata__")
        .and_then(|m| m.as_object())
        .cloned()
        .ok_or_else(|| CheckpointError::Format("no metadata".into()))
}

impl Checkpoint {
    /// A fresh policy (small final-layer outputs are not forced: residuals start as the
    /// network's initial outputs times the residual scales).
    pub fn init(spec: PolicySpec, device: &Device) -> Self {
        Self::init_with(spec, INIT_LOG_STD, device)
    }

    /// A fresh policy whose Gaussian starts at `init_log_std`.
    pub fn init_with(spec: PolicySpec, init_log_std: f64, device: &Device) -> Self {
        let model = spec
            .net()
            .with_init_log_std(init_log_std)
            .with_actor_out_scale(0.01)
            .init(device);
        Self {
            norm: ObsNorm::new(spec.obs_dim),
            value_norm: ValueNorm::default(),
            spec,
            model,
        }
    }

    /// State values in return units, `[batch]`: the critic's head de-normalised.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        self.model
            .value(obs)
            .mul_scalar(self.value_norm.std)
            .add_scalar(self.value_norm.mean)
    }

    /// The safetensors bytes, with the spec and normaliser as metadata.
    pub fn to_bytes(&self) -> Result<Vec<u8>, CheckpointError> {
        let spec = serde_json::to_string(&self.spec)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let norm = serde_json::to_string(&self.norm)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let value_norm = serde_json::to_string(&self.value_norm)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let mut store = SafetensorsStore::from_bytes(None)
            .metadata("tt_policy_spec", spec)
            .metadata("tt_obs_norm", norm)
            .metadata("tt_value_norm", value_norm);
        self.model
            .save_into(&mut store)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        store
            .get_bytes()
            .map_err(|e| CheckpointError::Format(e.to_string()))
    }

    /// Loads bytes, checking their SHA-256 when `sha256` is given, the spec, and every tensor.
    pub fn from_bytes(
        bytes: &[u8],
        sha256: Option<&str>,
        device: &Device,
    ) -> Result<Self, CheckpointError> {
        if let Some(expected) = sha256 {
            let actual = sha256_hex(bytes);
            if actual != expected {
                return Err(CheckpointError::Hash {
                    expected: expected.into(),
                    actual,
                });
            }
        }
        let meta = metadata(bytes)?;
        let field = |k: &str| {
            meta.get(k)
                .and_then(|v| v.as_str())
                .ok_or_else(|| CheckpointError::Format(format!("metadata lacks {k}")))
        };
        let spec: PolicySpec = serde_json::from_str(field("tt_policy_spec")?)
            .map_err(|e| CheckpointError::Format(format!("policy spec: {e}")))?;
        let norm: ObsNorm = serde_json::from_str(field("tt_obs_norm")?)
            .map_err(|e| CheckpointError::Format(format!("observation normaliser: {e}")))?;
        // Absent in checkpoints saved before the critic was normalised: the identity.
        check_action_bound(spec.action_bound)?;
        let value_norm: ValueNorm = match meta.get("tt_value_norm").and_then(|v| v.as_str()) {
            Some(s) => serde_json::from_str(s)
                .map_err(|e| CheckpointError::Format(format!("value normaliser: {e}")))?,
            None => ValueNorm::default(),
        };
        if !(value_norm.mean.is_finite() && value_norm.std.is_finite() && value_norm.std > 0.0) {
            return Err(CheckpointError::Format(format!(
                "value normaliser {value_norm:?} is not finite and positive"
            )));
        }
        if !(norm.count.is_finite()
            && norm.mean.iter().all(|m| m.is_finite())
            && norm.var.iter().all(|v| v.is_finite() && *v >= 0.0))
        {
            return Err(CheckpointError::Format(
                "observation normaliser is not finite (or has a negative variance)".into(),
            ));
        }
        if norm.mean.len() != spec.obs_dim || norm.var.len() != spec.obs_dim {
            return Err(CheckpointError::Mismatch(format!(
                "normaliser of {} features for a {}-feature policy",
                norm.mean.len(),
                spec.obs_dim
            )));
        }
        let mut model = spec.net().init(device);
        let mut store = SafetensorsStore::from_bytes(Some(bytes.to_vec()));
        let applied = model
            .load_from(&mut store)
            .map_err(|e| CheckpointError::Mismatch(e.to_string()))?;
        if !applied.missing.is_empty() || !applied.errors.is_empty() || !applied.unused.is_empty() {
            return Err(CheckpointError::Mismatch(format!(
                "tensors missing {:?}, unused {:?}, errors {:?}",
                applied.missing, applied.unused, applied.errors
            )));
        }
        // A non-finite weight anywhere reaches the outputs of a zero input (NaN * 0 is NaN).
        let finite = |t: Tensor<2>| {
            t.into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .is_ok_and(|v| v.iter().all(|x| x.is_finite()))
        };
        let zero = Tensor::<2>::zeros([1, spec.obs_dim], device);
        let mut outputs = vec![
            model.mean(zero.clone()),
            model.value(zero).unsqueeze_dim(1),
            model.log_std().unsqueeze_dim(0),
        ];
        if let Some(p) = model.predictor() {
            outputs.push(p.forward(Tensor::<2>::zeros([1, p.input_dim()], device)));
        }
        if !outputs.into_iter().all(finite) {
            return Err(CheckpointError::Format(
                "the network has non-finite weights".into(),
            ));
        }
        Ok(Self {
            spec,
            norm,
            value_norm,
            model,
        })
    }
}

/// A `Controller` running a checkpoint: on top of the scripted striker (hierarchical) or
/// around the default pose (flat).
pub struct PolicyPlayer {
    striker: Option<Striker>,
    /// The strike-residual family: one decision per ball instead of a residual per step (the
    /// spec's family, read once rather than on every step).
    per_ball: bool,
    /// The zero action's joint targets ([`PolicySpec::zero_pose`]).
    stance: Vec<f32>,
    ckpt: Checkpoint,
    device: Device,
    limits: ActionLimits,
    /// Set when the player explores (a training match).
    explore: Option<Exploration>,
    /// The ball history of a predictive policy.
    history: BallHistory,
    /// The batched server this player's forward passes go to (None: its own network).
    net: Option<BatchedNet>,
    last: Option<PolicyStep>,
}

/// An exploring player's noise source and its Gaussian's scale.
struct Exploration {
    rng: ChaCha8Rng,
    log_std: Vec<f32>,
    std: Vec<f32>,
}

/// What an exploring policy did at its last step, as a learner needs it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolicyStep {
    /// The network's input (normalised observation).
    pub obs: Vec<f32>,
    /// The observation before normalisation (the strike-residual family, whose learner fits
    /// the normaliser from it; empty for the per-step families).
    pub raw: Vec<f32>,
    /// The sampled action (policy units, before clamping and scaling).
    pub action: Vec<f32>,
    /// The Gaussian's mean.
    pub mean: Vec<f32>,
    /// Log-probability of `action`.
    pub log_prob: f32,
    /// The critic's value of `obs`.
    pub value: f32,
}

impl std::fmt::Debug for PolicyPlayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyPlayer")
            .field("spec", &self.ckpt.spec)
            .finish_non_exhaustive()
    }
}

impl PolicyPlayer {
    /// A player for `robot` in `arena` running `ckpt` (refused if it was trained for another
    /// robot shape); it acts with the Gaussian's mean.
    pub fn new(
        ckpt: Checkpoint,
        robot: &RobotModel,
        arena: &ArenaConfig,
        seed: u64,
    ) -> Result<Self, CheckpointError> {
        let n = robot.num_joints();
        if ckpt.spec.dims_for(n) != (ckpt.spec.obs_dim, ckpt.spec.act_dim) {
            return Err(CheckpointError::Mismatch(format!(
                "a {} policy of {} observations and {} actions cannot drive a {n}-joint robot",
                ckpt.spec.family, ckpt.spec.obs_dim, ckpt.spec.act_dim
            )));
        }
        Ok(Self {
            striker: ckpt
                .spec
                .uses_striker()
                .then(|| Striker::new(PlannerConfig::default(), robot, arena, seed)),
            per_ball: ckpt.spec.strike_family(),
            stance: ckpt.spec.zero_pose(robot, arena),
            device: ckpt.model.log_std().device(),
            ckpt,
            limits: ActionLimits::of(robot, arena),
            explore: None,
            history: BallHistory::default(),
            net: None,
            last: None,
        })
    }

    /// This player samples its actions from the Gaussian (seeded by `seed`) and keeps what
    /// it did at each step ([`PolicyPlayer::last_step`]), as a training match needs.
    pub fn exploring(mut self, seed: u64) -> Self {
        let log_std = self.log_std();
        self.explore = Some(Exploration {
            rng: ChaCha8Rng::seed_from_u64(seed),
            std: log_std.iter().map(|l| l.exp()).collect(),
            log_std,
        });
        self
    }

    /// The policy's log standard deviation per action.
    pub fn log_std(&self) -> Vec<f32> {
        self.ckpt
            .model
            .log_std()
            .into_data()
            .try_to_vec()
            .unwrap_or_default()
    }

    /// This player's forward passes go to `net` (a worker's batched server of the same
    /// checkpoint) instead of its own copy of the network.
    pub fn served_by(mut self, net: BatchedNet) -> Self {
        self.net = Some(net);
        self
    }

    /// The mean action and (when `value`) the critic's value of a normalised input; None
    /// for a non-finite or missized output.
    fn forward(&self, x: Vec<f32>, value: bool) -> Option<(Vec<f32>, f32)> {
        let (mean, v) = match &self.net {
            Some(net) => net.forward(x, value)?,
            None => {
                let input = Tensor::<2>::from_data(
                    TensorData::new(x, [1, self.ckpt.spec.obs_dim]),
                    &self.device,
                );
                let read =
                    |t: Tensor<2>| -> Vec<f32> { t.into_data().try_to_vec().unwrap_or_default() };
                let v = if value {
                    read(self.ckpt.value(input.clone()).unsqueeze_dim(1))
                        .first()
                        .copied()?
                } else {
                    0.0
                };
                (read(self.ckpt.model.mean(input)), v)
            }
        };
        (mean.len() == self.ckpt.spec.act_dim
            && mean.iter().all(|m| m.is_finite())
            && v.is_finite())
        .then_some((mean, v))
    }

    /// The checkpoint's spec.
    pub fn spec(&self) -> &PolicySpec {
        &self.ckpt.spec
    }

    /// What the last `act` did, when exploring (None after a step the policy did not drive:
    /// a non-finite observation or output falls back to the striker's or the stance's action).
    pub fn last_step(&self) -> Option<&PolicyStep> {
        self.last.as_ref()
    }
}

/// The ranges an action must stay in: joint limits and the carriage's x, y and yaw ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionLimits {
    /// Lower joint limits (rad).
    pub lower: Vec<f32>,
    /// Upper joint limits (rad).
    pub upper: Vec<f32>,
    /// Carriage target ranges: x, y (m) and yaw (rad).
    pub base: [[f32; 2]; 3],
}

impl ActionLimits {
    /// The limits of `robot` in `arena`.
    pub fn of(robot: &RobotModel, arena: &ArenaConfig) -> Self {
        let rc = &arena.robot;
        let r = |v: [f64; 2]| [v[0] as f32, v[1] as f32];
        Self {
            lower: robot.joints.iter().map(|j| j.lower as f32).collect(),
            upper: robot.joints.iter().map(|j| j.upper as f32).collect(),
            base: [
                r(rc.carriage_x_m),
                r(rc.carriage_y_m),
                r(rc.carriage_yaw_rad),
            ],
        }
    }
}

/// Whether `bound` is a unit-action bound a spec may carry.
fn check_action_bound(bound: f32) -> Result<(), CheckpointError> {
    if (1.0..=ACTION_BOUND_MAX).contains(&bound) {
        Ok(())
    } else {
        Err(CheckpointError::Format(format!(
            "action bound {bound} is not within 1..={ACTION_BOUND_MAX}"
        )))
    }
}

/// Adds scaled residuals (each clamped to the spec's `[-action_bound, action_bound]` first)
/// to a base action, keeping every target within its range.
pub fn apply_residual(
    base: &Action,
    residual: &[f32],
    spec: &PolicySpec,
    limits: &ActionLimits,
) -> Action {
    let n = base.joint_targets.len();
    let mut a = base.clone();
    for (k, (t, r)) in a.joint_targets.iter_mut().zip(residual).enumerate() {
        let r = r.clamp(-spec.action_bound, spec.action_bound) * spec.joint_residual_rad;
        *t = (*t + r).clamp(limits.lower[k], limits.upper[k]);
    }
    for ((t, r), range) in a
        .base_target
        .iter_mut()
        .zip(&residual[n..])
        .zip(limits.base)
    {
        let r = r.clamp(-spec.action_bound, spec.action_bound) * spec.base_residual;
        *t = (*t + r).clamp(range[0], range[1]);
    }
    a
}

impl PolicyPlayer {
    /// The strike-residual family's step: the striker acts; when its plan is due for a
    /// decision, the policy's correction (the mean, or a sample when exploring) is set on it
    /// and takes effect from the next step. Only decision steps leave a [`PolicyStep`].
    fn act_strike(&mut self, obs: &Observation, mocap: &[MocapSample]) -> Action {
        self.last = None;
        let Some(s) = self.striker.as_mut() else {
            return Action::hold(&self.stance);
        };
        let base = s.act(obs, mocap);
        let Some(raw) = strike_obs(obs, s) else {
            return base;
        };
        let mut x = raw.clone();
        self.ckpt.norm.apply(&mut x);
        if x.iter().any(|v| !v.is_finite()) {
            return base;
        }
        let exploring = self.explore.is_some();
        let Some((mean, value)) = self.forward(x.clone(), exploring) else {
            return base;
        };
        let action = match &mut self.explore {
            None => mean.clone(),
            Some(e) => mean
                .iter()
                .zip(&e.std)
                .map(|(m, s)| {
                    let z: f32 = StandardNormal.sample(&mut e.rng);
                    m + s * z
                })
                .collect(),
        };
        if let Some(s) = self.striker.as_mut() {
            s.set_adjust(strike_adjust(&action));
        }
        if let Some(e) = &self.explore {
            self.last = Some(PolicyStep {
                log_prob: crate::policy::gaussian_log_prob(&action, &mean, &e.log_std),
                obs: x,
                raw,
                action,
                mean,
                value,
            });
        }
        base
    }
}

impl Controller for PolicyPlayer {
    fn act(&mut self, obs: &Observation, mocap: &[MocapSample]) -> Action {
        if self.per_ball {
            return self.act_strike(obs, mocap);
        }
        let mut x = Vec::new();
        let base = match &mut self.striker {
            Some(s) => {
                let base = s.act(obs, mocap);
                hierarchical_obs(obs, s, &base, &mut x);
                base
            }
            None => {
                flat_obs(obs, &mut x);
                Action::hold(&self.stance)
            }
        };
        if let Some(p) = self.ckpt.model.predictor() {
            self.history.push(obs);
            let f = self.history.features();
            let input = Tensor::<2>::from_data(
                TensorData::new(f.to_vec(), [1, PREDICTOR_IN]),
                &self.device,
            );
            let d: Vec<f32> = p
                .forward(input)
                .into_data()
                .try_to_vec()
                .unwrap_or_default();
            if d.len() != 3 {
                return base;
            }
            x.extend_from_slice(&predicted_position(&self.history, &d));
        }
        self.ckpt.norm.apply(&mut x);
        if x.iter().any(|v| !v.is_finite()) {
            // A non-finite observation gets the striker's own action, never a NaN target.
            return base;
        }
        let exploring = self.explore.is_some();
        self.last = None;
        let x_copy = if exploring { x.clone() } else { Vec::new() };
        let Some((mean, value)) = self.forward(x, exploring) else {
            return base;
        };
        let Some(e) = &mut self.explore else {
            return apply_residual(&base, &mean, &self.ckpt.spec, &self.limits);
        };
        let action: Vec<f32> = mean
            .iter()
            .zip(&e.std)
            .map(|(m, s)| {
                let z: f32 = StandardNormal.sample(&mut e.rng);
                m + s * z
            })
            .collect();
        let a = apply_residual(&base, &action, &self.ckpt.spec, &self.limits);
        self.last = Some(PolicyStep {
            log_prob: crate::policy::gaussian_log_prob(&action, &mean, &e.log_std),
            obs: x_copy,
            raw: Vec::new(),
            action,
            mean,
            value,
        });
        a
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

    #[test]
    fn a_spec_without_a_flat_pose_reads_as_the_stance_and_only_flat_families_take_another() {
        let flat = PolicySpec::flat_reactive("g1", 4, vec![8]);
        let mut json = serde_json::to_value(&flat).unwrap();
        json.as_object_mut().unwrap().remove("flat_pose");
        let old: PolicySpec = serde_json::from_value(json).unwrap();
        assert_eq!(
            old.flat_pose,
            FlatPose::Stance,
            "a spec written before the field"
        );
        assert_eq!(
            flat.clone().with_flat_pose(FlatPose::Upright).flat_pose,
            FlatPose::Upright
        );
        let h = PolicySpec::hierarchical("g1", 4, vec![8]).with_flat_pose(FlatPose::Upright);
        assert_eq!(
            h.flat_pose,
            FlatPose::Stance,
            "the striker families keep the stance"
        );
        let mut bad = serde_json::to_value(&flat).unwrap();
        bad["flat_pose"] = "sideways".into();
        assert!(serde_json::from_value::<PolicySpec>(bad).is_err());
    }

    #[test]
    fn the_action_bound_defaults_to_one_clamps_flat_actions_and_is_refused_outside_its_range() {
        let flat = PolicySpec::flat_reactive("g1", 2, vec![8]);
        let mut json = serde_json::to_value(&flat).unwrap();
        json.as_object_mut().unwrap().remove("action_bound");
        let old: PolicySpec = serde_json::from_value(json).unwrap();
        assert_eq!(old.action_bound, 1.0, "a spec written before the field");
        let wide = flat.clone().with_action_bound(4.0).unwrap();
        assert_eq!(wide.action_bound, 4.0);
        let h = PolicySpec::hierarchical("g1", 2, vec![8]).with_action_bound(4.0);
        assert_eq!(h.unwrap().action_bound, 1.0, "the striker families keep 1");
        for bad in [0.5, 8.5, f32::NAN, f32::INFINITY] {
            assert!(flat.clone().with_action_bound(bad).is_err(), "{bad}");
        }
        let limits = ActionLimits {
            lower: vec![-10.0; 2],
            upper: vec![10.0; 2],
            base: [[-5.0, 5.0]; 3],
        };
        let base = Action::hold(&[0.0, 0.0]);
        let joint0 = |spec: &PolicySpec, a: f32| {
            apply_residual(&base, &[a, 0.0, a, 0.0, 0.0], spec, &limits)
        };
        let s = FLAT_JOINT_SCALE_RAD;
        assert!((joint0(&flat, 3.0).joint_targets[0] - s).abs() < 1e-6);
        assert!((joint0(&wide, 3.0).joint_targets[0] - 3.0 * s).abs() < 1e-6);
        assert!((joint0(&wide, 10.0).joint_targets[0] - 4.0 * s).abs() < 1e-6);
        assert!((joint0(&wide, -10.0).base_target[0] + 4.0 * FLAT_BASE_SCALE).abs() < 1e-6);
        // A checkpoint carrying an absurd bound does not load.
        let device = Device::default();
        let mut spec = flat.clone();
        spec.action_bound = 100.0;
        let bytes = Checkpoint::init(spec, &device).to_bytes().unwrap();
        let err = Checkpoint::from_bytes(&bytes, None, &device).unwrap_err();
        assert!(err.to_string().contains("action bound"), "{err}");
    }

    #[test]
    fn checkpoints_round_trip_and_refuse_tampering() {
        let device = Device::default();
        let spec = PolicySpec::hierarchical("g1", 4, vec![8, 8]);
        let mut ckpt = Checkpoint::init(spec.clone(), &device);
        ckpt.norm.update(&vec![0.5; spec.obs_dim * 3]);
        let bytes = ckpt.to_bytes().unwrap();
        let sha = sha256_hex(&bytes);
        let back = Checkpoint::from_bytes(&bytes, Some(&sha), &device).unwrap();
        assert_eq!(
            (back.spec.clone(), back.norm.clone()),
            (spec.clone(), ckpt.norm.clone())
        );
        let x = Tensor::<2>::ones([2, spec.obs_dim], &device);
        let a: Vec<f32> = ckpt.model.mean(x.clone()).into_data().try_to_vec().unwrap();
        let b: Vec<f32> = back.model.mean(x.clone()).into_data().try_to_vec().unwrap();
        assert_eq!(a, b);
        // The critic's scale travels with it: values in return units.
        assert_eq!(back.value_norm, ValueNorm::default(), "identity by default");
        ckpt.value_norm = ValueNorm {
            mean: 120.0,
            std: 35.0,
        };
        let scaled = Checkpoint::from_bytes(&ckpt.to_bytes().unwrap(), None, &device).unwrap();
        assert_eq!(scaled.value_norm, ckpt.value_norm);
        let head: Vec<f32> = ckpt
            .model
            .value(x.clone())
            .into_data()
            .try_to_vec()
            .unwrap();
        let v: Vec<f32> = scaled.value(x).into_data().try_to_vec().unwrap();
        for (h, v) in head.iter().zip(&v) {
            assert!((120.0 + 35.0 * h - v).abs() < 1e-3, "{h} -> {v}");
        }
        ckpt.value_norm.std = -1.0;
        assert!(matches!(
            Checkpoint::from_bytes(&ckpt.to_bytes().unwrap(), None, &device),
            Err(CheckpointError::Format(_))
        ));
        ckpt.value_norm = ValueNorm::default();
        // Wrong hash, flipped bytes, garbage and another shape are refused.
        assert!(matches!(
            Checkpoint::from_bytes(&bytes, Some(&"0".repeat(64)), &device),
            Err(CheckpointError::Hash { .. })
        ));
        assert!(matches!(
            Checkpoint::from_bytes(b"not a checkpoint", None, &device),
            Err(CheckpointError::Format(_))
        ));
        let other = Checkpoint::init(PolicySpec::hierarchical("g1", 4, vec![8, 16]), &device)
            .to_bytes()
            .unwrap();
        // The spec claims [8, 8] but the tensors are [8, 16]: a shape mismatch (the edit keeps
        // the header's length).
        let at = other
            .windows(6)
            .position(|w| w == b"[8,16]")
            .expect("hidden in the spec");
        let mut forged = other.clone();
        forged[at..at + 6].copy_from_slice(b"[8, 8]");
        assert!(matches!(
            Checkpoint::from_bytes(&forged, None, &device),
            Err(CheckpointError::Mismatch(_))
        ));
    }

    #[test]
    fn a_strike_policy_decides_once_per_received_ball_and_its_correction_moves_the_strike() {
        use arena::{Arena, RallyResult};
        let device = Device::default();
        // Seeded weights: the same corrections, so the same rallies, on every run.
        device.seed(5);
        let cfg = arena::conditions::Conditions::builtin()
            .for_evaluation(&ArenaConfig::default(), "original")
            .unwrap();
        let mut arena = Arena::new(cfg.clone(), 5).unwrap();
        let robot = arena.robot().clone();
        let ckpt = Checkpoint::init(PolicySpec::strike_residual("g1", vec![8]), &device);
        let mut players = [0, 1].map(|k| {
            PolicyPlayer::new(ckpt.clone(), &robot, &cfg, k)
                .unwrap()
                .exploring(k)
        });
        let (mut decisions, mut serves, mut rallies) = ([0u32; 2], 0, 0);
        let mut this_rally = [0u32; 2];
        while rallies < 4 {
            let o = arena.output();
            let a = [0, 1].map(|k| players[k].act(&o.obs[k], &o.mocap[k]));
            for k in 0..2 {
                if let Some(step) = players[k].last_step() {
                    decisions[k] += 1;
                    this_rally[k] += 1;
                    // The decision is due: a strike planned within the window, not yet made.
                    let s = players[k].striker.as_ref().unwrap();
                    let adjust = s.adjust().expect("the correction is set on the striker");
                    assert_eq!(*adjust, strike_adjust(&step.action));
                    let tau = s.plan().unwrap().t_strike_s - o.obs[k].t_s;
                    assert!(tau > 0.0 && tau <= STRIKE_DECIDE_TAU_S, "tau {tau}");
                    assert_eq!(
                        (step.obs.len(), step.raw.len()),
                        (STRIKE_OBS_LEN, STRIKE_OBS_LEN)
                    );
                    assert_eq!(step.action.len(), STRIKE_ACT_LEN);
                    assert!(step.log_prob.is_finite() && step.value.is_finite());
                }
            }
            let out = arena.step(&a).unwrap();
            for r in &out.rallies {
                rallies += 1;
                if !matches!(r.result, RallyResult::Let { .. }) {
                    serves += 1;
                }
                // One decision per incoming ball: the receiver decides for the serve, and
                // each side again for every ball the other side struck toward it.
                let (receiver, server) = (r.server.other().index(), r.server.index());
                assert!(
                    this_rally[receiver] <= r.contacts[server] + 1,
                    "{this_rally:?}, {r:?}"
                );
                assert!(
                    this_rally[server] <= r.contacts[receiver],
                    "{this_rally:?}, {r:?}"
                );
                this_rally = [0; 2];
            }
        }
        let total = decisions[0] + decisions[1];
        assert!(serves > 0 && total > 0, "{decisions:?} for {serves} serves");
    }

    #[test]
    fn a_strike_correction_turns_the_normal_and_clamps_its_action() {
        use crate::plan::StrikePlan;
        let plan = StrikePlan {
            t_strike_s: 1.0,
            ball_pos: [0.0; 3],
            ball_vel_in: [0.0; 3],
            ball_spin_in: [0.0; 3],
            ball_vel_out: [0.0; 3],
            ball_vel_cmd: [0.0; 3],
            paddle_pos: [-1.5, 0.1, 1.0],
            paddle_normal: [1.0, 0.0, 0.0],
            paddle_vel: [3.0, 0.0, 1.0],
            forehand: true,
            target: [0.0; 3],
            base_target: None,
        };
        let a = strike_adjust(&[1.0, -2.0, 0.0, 0.5, 0.0, 0.0, 1.0, 0.0, -1.0]);
        assert_eq!(
            a.pos_m,
            [0.03, -0.03, 0.0],
            "each action clamped to [-1, 1]"
        );
        let (t, p, v, n) = a.apply(&plan);
        assert!((t - 0.99).abs() < 1e-12);
        assert!((p - nalgebra::Vector3::new(-1.47, 0.07, 1.0)).norm() < 1e-12);
        assert!((v - nalgebra::Vector3::new(3.15, 0.0, 1.0)).norm() < 1e-12);
        // 0.1 rad of yaw turns the +x normal toward +y.
        assert!((n - nalgebra::Vector3::new(0.1f64.cos(), 0.1f64.sin(), 0.0)).norm() < 1e-12);
        let pitch = strike_adjust(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let (_, _, _, n) = pitch.apply(&plan);
        assert!(
            (n.norm() - 1.0).abs() < 1e-12 && n.z < 0.0 && n.y == 0.0,
            "{n:?}"
        );
    }

    #[test]
    fn a_checkpoint_with_a_non_finite_weight_or_statistic_is_refused() {
        let device = Device::default();
        let ckpt = Checkpoint::init(PolicySpec::hierarchical("g1", 4, vec![8, 16]), &device);
        let bytes = ckpt.to_bytes().unwrap();
        assert!(Checkpoint::from_bytes(&bytes, None, &device).is_ok());
        // The file ends with a tensor's last f32: make it NaN, then infinite.
        for bits in [f32::NAN.to_le_bytes(), f32::INFINITY.to_le_bytes()] {
            let mut bad = bytes.clone();
            let n = bad.len();
            bad[n - 4..].copy_from_slice(&bits);
            assert!(matches!(
                Checkpoint::from_bytes(&bad, None, &device),
                Err(CheckpointError::Format(m)) if m.contains("non-finite")
            ));
        }
        let mut neg = ckpt.clone();
        neg.norm.var[0] = -1.0;
        assert!(matches!(
            Checkpoint::from_bytes(&neg.to_bytes().unwrap(), None, &device),
            Err(CheckpointError::Format(_))
        ));
    }
}
