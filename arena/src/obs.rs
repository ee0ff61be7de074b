//! What players see and what they send: observations, actions and per-step outputs.
//!
//! Everything a player receives is in its own frame: x points toward the opponent, z up, origin
//! at its carriage anchor on the floor. A player written for side A therefore plays side B
//! unchanged.

use crate::mocap::MocapSample;
use crate::referee::{RallyOutcome, Score};

/// One player's action: position targets for every actuated joint (rad, robot order) and the
/// carriage target `(x, y, yaw)` relative to its anchor (own frame; ignored in floating mode).
/// The layout is the same in every mode: in carriage mode, targets for the robot's frozen joints
/// (legs, free arm, head: `RobotSpec::frozen_joints`, flagged false in
/// `Observation::joint_live`) are validated like any other and then ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    /// Joint position targets (rad), one per actuated joint.
    pub joint_targets: Vec<f32>,
    /// Carriage target: x (m, + toward the table), y (m), yaw (rad).
    pub base_target: [f32; 3],
}

impl Action {
    /// Holds `stance` with the carriage at its anchor.
    pub fn hold(stance: &[f32]) -> Self {
        Self {
            joint_targets: stance.to_vec(),
            base_target: [0.0; 3],
        }
    }
}

/// The ball as motion capture last reported it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BallObs {
    /// Latest sample position (own frame, m).
    pub pos: [f32; 3],
    /// Its capture time (s since reset).
    pub t_capture_s: f64,
    /// Time since capture at the observation's time (s): the delay plus up to one control step.
    pub age_s: f32,
    /// False until a sample of the ball in play has arrived.
    pub visible: bool,
}

/// One player's observation (own frame).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Observation {
    /// Simulation time (s since reset).
    pub t_s: f64,
    /// Joint positions (rad), robot order.
    pub joint_pos: Vec<f32>,
    /// Joint velocities (rad/s).
    pub joint_vel: Vec<f32>,
    /// Per joint (robot order): whether it is simulated. A frozen joint (carriage mode's legs,
    /// free arm and head, `RobotSpec::frozen_joints`) reports its stance angle and zero velocity
    /// and ignores its target. Constant over a match; not part of [`Observation::write_flat`].
    pub joint_live: Vec<bool>,
    /// Pelvis position (m).
    pub base_pos: [f32; 3],
    /// Pelvis orientation quaternion (x, y, z, w).
    pub base_quat: [f32; 4],
    /// Pelvis linear velocity (m/s).
    pub base_lin_vel: [f32; 3],
    /// Pelvis angular velocity (rad/s).
    pub base_ang_vel: [f32; 3],
    /// Gravity direction in the pelvis frame (unit vector).
    pub gravity_base: [f32; 3],
    /// Carriage coordinates (x m, y m, yaw rad); zero in floating mode.
    pub carriage: [f32; 3],
    /// Carriage velocities.
    pub carriage_vel: [f32; 3],
    /// Blade centre (m).
    pub paddle_pos: [f32; 3],
    /// Blade face normal (unit).
    pub paddle_normal: [f32; 3],
    /// Blade orientation quaternion (x, y, z, w).
    pub paddle_quat: [f32; 4],
    /// Blade linear velocity (m/s).
    pub paddle_lin_vel: [f32; 3],
    /// Blade angular velocity (rad/s).
    pub paddle_ang_vel: [f32; 3],
    /// The ball through motion capture.
    pub ball: BallObs,
    /// 1 if this player serves the current or next rally.
    pub serving: bool,
    /// 1 if the ball is in play.
    pub in_play: bool,
    /// Floating mode: each foot (left, right; the robot spec's `foot_links`) touches the floor
    /// (what foot force sensors give). Always false in carriage mode. Not part of
    /// [`Observation::write_flat`].
    pub foot_contact: [bool; 2],
    /// Falls of this player so far in the match. After a fall the arena stands the humanoid
    /// back in its stance where it started (between rallies), so a controller that keeps an
    /// estimate of its own pose resets it when this count changes. Not part of
    /// [`Observation::write_flat`].
    pub falls: u32,
}

impl Observation {
    /// Length of [`Observation::write_flat`]'s output for a robot with `n_joints` joints.
    pub fn flat_len(n_joints: usize) -> usize {
        2 * n_joints + 3 + 4 + 3 + 3 + 3 + 3 + 3 + 3 + 3 + 4 + 3 + 3 + 3 + 2 + 2
    }

    /// Flattens to f32, in this order: joint_pos, joint_vel, base_pos, base_quat, base_lin_vel,
    /// base_ang_vel, gravity_base, carriage, carriage_vel, paddle_pos, paddle_normal,
    /// paddle_quat, paddle_lin_vel, paddle_ang_vel, ball.pos, ball.age_s, ball.visible,
    /// serving, in_play. `out` must hold [`Observation::flat_len`] values.
    pub fn write_flat(&self, out: &mut [f32]) {
        let mut i = 0;
        let mut put = |vals: &[f32]| {
            out[i..i + vals.len()].copy_from_slice(vals);
            i += vals.len();
        };
        put(&self.joint_pos);
        put(&self.joint_vel);
        put(&self.base_pos);
        put(&self.base_quat);
        put(&self.base_lin_vel);
        put(&self.base_ang_vel);
        put(&self.gravity_base);
        put(&self.carriage);
        put(&self.carriage_vel);
        put(&self.paddle_pos);
        put(&self.paddle_normal);
        put(&self.paddle_quat);
        put(&self.paddle_lin_vel);
        put(&self.paddle_ang_vel);
        put(&self.ball.pos);
        put(&[self.ball.age_s, f32::from(u8::from(self.ball.visible))]);
        put(&[
            f32::from(u8::from(self.serving)),
            f32::from(u8::from(self.in_play)),
        ]);
    }
}

/// Per-player flags for one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepFlags {
    /// A real paddle-ball collision started during this step.
    pub contact: bool,
    /// A valid return of this player completed during this step.
    pub valid_return: bool,
    /// Ball surface to blade distance at the end of the step (m; 0 when touching).
    pub paddle_ball_dist_m: f32,
    /// Smallest such distance over the step's physics substeps (m).
    pub min_paddle_ball_dist_m: f32,
    /// This player's humanoid fell during this step (floating mode).
    pub fell: bool,
}

/// Ground truth at one physics step, for tools, calibration and benchmarks. Players never see
/// it: a controller receives only its observation and motion-capture samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthSample {
    /// Physics step index (matches `Event::step`).
    pub step: u64,
    /// Time at the end of the step (s).
    pub t_s: f64,
    /// Ball position, velocity and spin (world frame) at the end of the step.
    pub ball: [[f64; 3]; 3],
    /// The ball is parked (not in play).
    pub parked: bool,
    /// Per player: blade centre, blade normal and blade velocity (world frame).
    pub paddle: [[[f32; 3]; 3]; 2],
}

/// What one control step produced. Buffers are reused between steps.
#[derive(Debug, Clone, Default)]
pub struct StepOutput {
    /// Observations of A and B.
    pub obs: [Observation; 2],
    /// Motion-capture samples delivered during this step, per player (own frame).
    pub mocap: [Vec<MocapSample>; 2],
    /// Events during this step (world frame, sides named).
    pub events: Vec<crate::referee::Event>,
    /// Per-player flags.
    pub flags: [StepFlags; 2],
    /// Rallies that ended during this step.
    pub rallies: Vec<RallyOutcome>,
    /// Ground truth after every physics step of this control step (not for players).
    pub truth: Vec<TruthSample>,
    /// The score after this step.
    pub score: Score,
    /// The match is over.
    pub done: bool,
}

impl StepOutput {
    /// Empty buffers sized so a step never grows them.
    pub(crate) fn with_capacity(n_joints: usize) -> Self {
        let obs = || Observation {
            joint_pos: Vec::with_capacity(n_joints),
            joint_vel: Vec::with_capacity(n_joints),
            ..Observation::default()
        };
        let samples = || Vec::with_capacity(crate::mocap::SAMPLES_PER_CONTROL_STEP_MAX);
        Self {
            obs: [obs(), obs()],
            mocap: [samples(), samples()],
            events: Vec::with_capacity(EVENTS_PER_STEP_MAX),
            flags: [StepFlags::default(); 2],
            rallies: Vec::with_capacity(RALLIES_PER_STEP_MAX),
            truth: Vec::new(),
            score: Score::default(),
            done: false,
        }
    }
}

/// Most events one control step records (a rally produces a handful per physics step at most).
pub const EVENTS_PER_STEP_MAX: usize = 256;
/// Most rallies that can end in one control step.
pub const RALLIES_PER_STEP_MAX: usize = 16;
