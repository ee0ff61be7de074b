//! The whole-body controller: a humanoid on its own legs (floating-base mode).
//!
//! HITTER drives its G1 with one learned whole-body policy that takes the planner's strike
//! state and base target (arXiv 2508.21043). This module is the model-based route that fits a
//! CPU: a balance controller in the style of Hyon, Hale and Cheng's full-body compliant
//! balancing (IEEE T-RO 23(5), 2007): the desired ground reaction is computed from the
//! centre of mass's motion, distributed over the feet in contact, and mapped to leg joint
//! torques by the legs' jacobians transposed with gravity compensation; the centre of pressure
//! is chosen by divergent-component-of-motion (DCM, capture point) feedback (Pratt et al.
//! 2006; Englsberger, Ott and Albu-Schaeffer, IEEE T-RO 31(2), 2015), clipped to the support
//! polygon. Leg posture (pelvis upright at its height, feet flat where they stand) comes from
//! the legs' inverse kinematics ([`leg_ik`]) under joint-space stiffness.
//!
//! The arena's servos take position targets, so a torque `tau` becomes the target
//! `q + (tau + kd qd) / kp` under the joint's own PD gains (the servo's law, `arena::world::
//! servo`), clamped to the joint's range.
//!
//! It observes what an IMU, joint encoders and foot contact switches give: joint angles and
//! velocities, the pelvis orientation and angular velocity, which feet touch the floor. It
//! never reads the pelvis position or velocity from the simulator: the centre of mass is known
//! relative to the feet from the body model ([`body`]), and the base pose the planner needs is
//! leg odometry from where the feet stand.
//!
//! [`WholeBody`] wraps any other controller: the inner one (the planner, a tracker, a policy)
//! sees the estimated base pose as its carriage coordinates and drives the arms and waist;
//! the legs are the whole-body controller's. Pure and deterministic; allocation-free per step.

pub mod body;
pub mod gait;
pub mod leg_ik;

use arena::Controller;
use arena::config::ArenaConfig;
use arena::mocap::MocapSample;
use arena::obs::{Action, Observation};
use arena::robot::RobotModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::PlayerError;
use body::{BodyModel, Kinematics};
use gait::{Footstep, Plan, StepLimits};

/// The whole-body controller's constants. Every field has its source or the measurement that
/// chose it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WbcConfig {
    /// DCM feedback gain `k` (1/s): the centre of pressure is put at
    /// `xi + (k / omega) (xi - xi_ref)`, so the DCM error decays as `exp(-k t)` while the
    /// pressure stays inside the feet (Englsberger et al. 2015, eq. 19, with `k = omega (1 +
    /// k_xi)`'s feedback part). 3 /s: a third of a second, slower than the 20 ms control step
    /// by 15x (chosen).
    pub dcm_gain_per_s: f64,
    /// Stiffness of the hip and knee joints toward their inverse-kinematics angles (N m/rad):
    /// above the 2 x 123 N m/rad that gravity's toppling stiffness asks of two legs
    /// (`../shared/RAPIER-NOTES.md`: m g h / 2 per ankle), with margin (chosen).
    pub leg_kp: f64,
    /// Damping of the hip and knee joints (N m s/rad): about 0.4 of critical for a 2 kg m^2
    /// load at `leg_kp` (chosen).
    pub leg_kd: f64,
    /// Damping of the ankle joints (N m s/rad): the ankles carry the centre-of-pressure torque
    /// and no posture stiffness of their own (Hyon et al. 2007 control the feet by force).
    pub ankle_kd: f64,
    /// Stiffness of the ankles toward a flat foot while the foot carries weight (N m/rad): a
    /// foot that lands on its edge rolls flat (chosen: a tenth of gravity's toppling
    /// stiffness, so the pressure torque still rules).
    pub ankle_flat_kp: f64,
    /// Stiffness of the ankles toward a flat foot while the foot is off the floor or lightly
    /// loaded (N m/rad): the g1 ankle servo's own 60 (at 20 a swing foot pitched by 0.2 rad
    /// and landed on its toe).
    pub ankle_swing_kp: f64,
    /// Distance the centre of pressure keeps from each sole's edges (m): a foot pressed at its
    /// edge starts to roll (chosen: 1.5 cm on the g1's 20 x 8 cm sole).
    pub cop_margin_m: f64,
    /// Pelvis height above the soles (m); `None`: the robot's `carriage_height_m`, so the
    /// planner's arm model (built for the carriage's pelvis height) stays exact.
    pub pelvis_height_m: Option<f64>,
    /// While standing, a DCM this far outside the support polygon starts a capture step
    /// (m): inside it the ankles alone can still bring it back (chosen).
    pub recovery_margin_m: f64,
    /// Fastest change of a foot's share of the weight (1/s): 12.5 /s moves the whole weight
    /// in 80 ms, four control steps (chosen: one-step switches made the feet bounce).
    pub share_rate_per_s: f64,
    /// Fastest the waist's joint targets may move (rad/s); `None`: as the inner controller
    /// sends them. The torso's swing is what topples a standing humanoid (see
    /// docs/results/floating.md).
    pub waist_rate_radps: Option<f64>,
    /// The same for both arms' joints.
    pub arm_rate_radps: Option<f64>,
    /// Whether the controller plans footsteps to the inner player's base targets; off, the
    /// humanoid stands where it is and steps only to catch its DCM (capture steps).
    pub follow_base_target: bool,
    /// The rate limits lift while the ball, coming toward the player, is at most this long
    /// (s) from the pelvis's fore-aft place (its speed from the last two motion-capture
    /// samples), so the stroke itself keeps its speed; `None`: they never lift.
    pub strike_window_s: Option<f64>,
    /// Fastest the waist's joint targets may move inside the strike window (rad/s); `None`:
    /// as the inner controller sends them.
    pub strike_waist_rate_radps: Option<f64>,
    /// The same for both arms' joints.
    pub strike_arm_rate_radps: Option<f64>,
    /// Footstep limits and timing.
    pub steps: StepLimits,
}

impl Default for WbcConfig {
    fn default() -> Self {
        Self {
            dcm_gain_per_s: 3.0,
            leg_kp: 400.0,
            leg_kd: 12.0,
            ankle_kd: 2.0,
            ankle_flat_kp: 15.0,
            ankle_swing_kp: 60.0,
            cop_margin_m: 0.015,
            pelvis_height_m: None,
            recovery_margin_m: 0.02,
            share_rate_per_s: 12.5,
            waist_rate_radps: None,
            arm_rate_radps: None,
            follow_base_target: true,
            strike_window_s: None,
            strike_waist_rate_radps: None,
            strike_arm_rate_radps: None,
            steps: StepLimits::default(),
        }
    }
}

impl WbcConfig {
    /// The constants floating players play with ([`crate::PlayerSpec::build`], so every
    /// league match and `league eval`): the defaults, except that the humanoid stands where it
    /// is (no footstep plans toward the inner player's base targets; capture steps stay) and
    /// its waist and arms move at most 0.5 and 2 rad/s outside a 0.4 s strike window. Chosen
    /// by `league eval` against the defaults (which step to every base target and leave the
    /// upper body as the player drives it), and checked on serves it was not chosen on:
    /// docs/results/floating.md. `player/wbc/play.toml` holds the same values.
    pub fn for_play() -> Self {
        Self {
            waist_rate_radps: Some(0.5),
            arm_rate_radps: Some(2.0),
            follow_base_target: false,
            strike_window_s: Some(0.4),
            ..Self::default()
        }
    }
}

/// Standard gravity (m/s^2), as the arena's default config has it.
const GRAVITY_MPS2: f64 = 9.81;

/// How long past its planned swing time a foot may stay in the air before it counts as landed
/// anyway (s): two control steps.
const SWING_LATE_S: f64 = 0.04;

/// Largest ratio of a joint's posture stiffness to its servo's own (see `balance`).
const POSTURE_RATIO_MAX: f64 = 1.0;

/// Largest ratio of a joint's damping to its servo's own (see `balance`): the g1's 12 on
/// 5 N m s/rad servos.
const DAMPING_RATIO_MAX: f64 = 2.4;

/// A swing foot touching the floor past this phase of its swing has landed (earlier, it is
/// a scuff at lift-off).
const LAND_PHASE_MIN: f64 = 0.5;

/// A foot lifts only carrying at most this share of the weight.
const LIFT_SHARE_MAX: f64 = 0.15;

/// The weight shift before a step lasts at most this many times its planned time.
const SHIFT_LONGEST: f64 = 3.0;

/// A capture step puts the feet's midpoint this many times as far as the DCM is from it
/// (>1: the feet land beyond the DCM, so the centre of mass comes to rest between them).
const CAPTURE_OVERSHOOT: f64 = 1.2;

/// What the controller estimated at its last step, for tests, tools and the planner.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WbcState {
    /// Centre of mass (own frame, from leg odometry, m).
    pub com_m: [f64; 3],
    /// Its velocity relative to the planted feet (m/s).
    pub com_vel_mps: [f64; 3],
    /// Divergent component of motion (own frame, m, horizontal).
    pub dcm_m: [f64; 2],
    /// The commanded centre of pressure (own frame, m, horizontal).
    pub cop_m: [f64; 2],
    /// Estimated pelvis pose in the own frame (x m, y m, yaw rad), from leg odometry.
    pub base: [f64; 3],
    /// Feet treated as in contact.
    pub support: [bool; 2],
}

/// A foot's place on the floor, from odometry (own frame).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Planted {
    /// The sole centre (m).
    pos: Vector3<f64>,
    /// The sole's yaw (rad).
    yaw: f64,
}

/// Where the gait is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Gait {
    /// Both feet on the floor, no step under way.
    Stand,
    /// Both feet down, the DCM moving from `from` onto the first stance foot (`t_s` in).
    Shift { t_s: f64, from: [f64; 2] },
    /// A foot in the air (`t_s` into the swing), lifted at `from`.
    Swing { t_s: f64, from: [f64; 2] },
    /// Both feet down between two steps (`t_s` since the landing).
    Transfer { t_s: f64 },
}

/// The whole-body controller around an inner controller (see the module doc).
pub struct WholeBody {
    inner: Box<dyn Controller>,
    cfg: WbcConfig,
    model: BodyModel,
    kin: Kinematics,
    /// Scratch for the inverse-kinematics solves.
    kin_ik: Kinematics,
    com_jac: Vec<Vector3<f64>>,
    q: Vec<f64>,
    qd: Vec<f64>,
    q_ik: Vec<f64>,
    tau: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Per joint: the arena servo's kp and kd.
    servo: Vec<(f64, f64)>,
    /// Per joint: which leg it belongs to and whether it is an ankle joint (the last two of
    /// the leg).
    leg_of: Vec<Option<(usize, bool)>>,
    stance: Vec<f64>,
    pelvis_height_m: f64,
    /// The soles' places relative to the pelvis in the stance (pelvis frame, x and y).
    sole_offsets: [[f64; 2]; 2],
    control_dt_s: f64,
    /// The inner controller's view: the observation with the estimated base as carriage.
    inner_obs: Observation,
    planted: [Planted; 2],
    gait: Gait,
    plan: Plan,
    /// The base target the plan was made for.
    plan_target: [f64; 3],
    /// Falls seen in the observation: a change means the arena stood the humanoid back up.
    falls_seen: Option<u32>,
    /// Per joint: the most its target moves per control step (rad; infinite: not limited).
    target_step_max: Vec<f64>,
    /// The same inside the strike window.
    strike_step_max: Vec<f64>,
    /// The joint targets sent at the last step (the rate limits' reference).
    last_targets: Vec<f32>,
    /// The last new motion-capture sample of the ball: capture time (s) and position.
    ball_seen: Option<(f64, [f32; 3])>,
    /// The ball's fore-aft velocity from the last two samples (m/s, own frame).
    ball_vx_mps: f64,
    /// Each foot's share of the weight at the last step.
    share: [f64; 2],
    state: WbcState,
}

impl std::fmt::Debug for WholeBody {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WholeBody")
            .field("cfg", &self.cfg)
            .field("gait", &self.gait)
            .field("state", &self.state)
            .finish()
    }
}

fn yaw_of(r: &UnitQuaternion<f64>) -> f64 {
    let x = r * Vector3::x();
    x.y.atan2(x.x)
}

fn quat(q: [f32; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[3] as f64,
        q[0] as f64,
        q[1] as f64,
        q[2] as f64,
    ))
}

fn v3(v: [f32; 3]) -> Vector3<f64> {
    Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

/// What the sensors and the body model say this step (own-frame axes unless named).
struct Sensed {
    /// Pelvis orientation.
    r_b: UnitQuaternion<f64>,
    /// Gravity in the pelvis frame (m/s^2).
    g_b: Vector3<f64>,
    /// Centre of mass, pelvis frame.
    c_b: Vector3<f64>,
    /// Its velocity relative to the pelvis, pelvis frame.
    v_c_b: Vector3<f64>,
    /// Sole poses, pelvis frame.
    soles: [Isometry3<f64>; 2],
    /// Sole velocities relative to the pelvis, pelvis frame.
    sole_vel: [Vector3<f64>; 2],
    /// Pelvis angular velocity.
    omega: Vector3<f64>,
}

impl WholeBody {
    /// The controller for `robot` in `arena`, around `inner`.
    pub fn new(
        inner: Box<dyn Controller>,
        cfg: WbcConfig,
        robot: &RobotModel,
        arena: &ArenaConfig,
    ) -> Result<Self, PlayerError> {
        let model = BodyModel::new(robot)?;
        let n = robot.num_joints();
        let mut leg_of = vec![None; n];
        for (f, leg) in model.legs.iter().enumerate() {
            if leg.len() != 6 {
                return Err(PlayerError::Config(format!(
                    "leg {f} has {} joints; the whole-body controller needs 6",
                    leg.len()
                )));
            }
            for (k, &j) in leg.iter().enumerate() {
                leg_of[j] = Some((f, k >= 4));
            }
        }
        let (lower, upper) = robot.joint_limits();
        let slack = 1e-4;
        let stance: Vec<f64> = robot.stance().iter().map(|&x| x as f64).collect();
        let mut kin = model.kinematics();
        model.forward(&stance, &mut kin);
        let sole_offsets = [0, 1].map(|f| {
            let p = model.sole_pose(&kin, f).translation.vector;
            [p.x, p.y]
        });
        let mut wbc = Self {
            inner,
            pelvis_height_m: cfg.pelvis_height_m.unwrap_or(robot.spec.carriage_height_m),
            cfg,
            kin_ik: model.kinematics(),
            kin,
            com_jac: vec![Vector3::zeros(); n],
            q: stance.clone(),
            qd: vec![0.0; n],
            q_ik: stance.clone(),
            tau: vec![0.0; n],
            lower: lower.iter().map(|l| l + slack).collect(),
            upper: upper.iter().map(|u| u - slack).collect(),
            servo: robot.joints.iter().map(|j| (j.kp, j.kd)).collect(),
            leg_of,
            stance,
            sole_offsets,
            control_dt_s: arena.physics.control_dt_s(),
            inner_obs: Observation::default(),
            planted: [Planted {
                pos: Vector3::zeros(),
                yaw: 0.0,
            }; 2],
            gait: Gait::Stand,
            plan: Plan::default(),
            plan_target: [0.0; 3],
            falls_seen: None,
            target_step_max: Vec::new(),
            strike_step_max: Vec::new(),
            last_targets: vec![0.0; n],
            ball_seen: None,
            ball_vx_mps: 0.0,
            share: [0.5; 2],
            state: WbcState::default(),
            model,
        };
        let dt = wbc.control_dt_s;
        let steps_max = |waist: Option<f64>, arm: Option<f64>| -> Vec<f64> {
            (0..n)
                .map(|j| {
                    let rate = if robot.waist.contains(&j) {
                        waist
                    } else if robot.right_arm.contains(&j) || robot.left_arm.contains(&j) {
                        arm
                    } else {
                        None
                    };
                    rate.map_or(f64::INFINITY, |r| r * dt)
                })
                .collect()
        };
        wbc.target_step_max = steps_max(wbc.cfg.waist_rate_radps, wbc.cfg.arm_rate_radps);
        wbc.strike_step_max = steps_max(
            wbc.cfg.strike_waist_rate_radps,
            wbc.cfg.strike_arm_rate_radps,
        );
        wbc.reset_odometry();
        Ok(wbc)
    }

    /// The estimates of the last step.
    pub fn state(&self) -> &WbcState {
        &self.state
    }

    /// The feet where the stance puts them with the pelvis above the own frame's origin,
    /// upright: where the arena starts a floating humanoid and stands it back up.
    fn reset_odometry(&mut self) {
        self.model.forward(&self.stance, &mut self.kin);
        for f in 0..2 {
            let sole = self.model.sole_pose(&self.kin, f);
            self.planted[f] = Planted {
                pos: Vector3::new(sole.translation.x, sole.translation.y, 0.0),
                yaw: yaw_of(&sole.rotation),
            };
        }
        self.gait = Gait::Stand;
        self.share = [0.5; 2];
        for (t, &s) in self.last_targets.iter_mut().zip(&self.stance) {
            *t = s as f32;
        }
        self.plan_target = [0.0; 3];
        self.plan = Plan::default();
        self.state.base = [0.0; 3];
    }

    fn sense(&mut self, obs: &Observation) -> Sensed {
        for (k, (&p, &v)) in obs.joint_pos.iter().zip(&obs.joint_vel).enumerate() {
            self.q[k] = p as f64;
            self.qd[k] = v as f64;
        }
        self.model.forward(&self.q, &mut self.kin);
        self.model.com_jacobian(&self.kin, &mut self.com_jac);
        let mut v_c_b = Vector3::zeros();
        for (col, &qd) in self.com_jac.iter().zip(&self.qd) {
            v_c_b += col * qd;
        }
        let soles = [0, 1].map(|f| self.model.sole_pose(&self.kin, f));
        let sole_vel = [0, 1].map(|f| {
            let p = soles[f].translation.vector;
            let mut v = Vector3::zeros();
            for &j in &self.model.legs[f] {
                let (a, o) = self.kin.axes[j];
                v += a.cross(&(p - o)) * self.qd[j];
            }
            v
        });
        Sensed {
            r_b: quat(obs.base_quat),
            g_b: v3(obs.gravity_base) * GRAVITY_MPS2,
            c_b: self.model.com(&self.kin),
            v_c_b,
            soles,
            sole_vel,
            omega: v3(obs.base_ang_vel),
        }
    }

    /// The foot in the air during a swing.
    fn swing_foot(&self) -> Option<usize> {
        match self.gait {
            Gait::Swing { .. } => self.plan.remaining().first().map(|s| s.foot),
            _ => None,
        }
    }

    /// One control step of the legs, written into `action`'s leg targets; `target` is the
    /// inner controller's base target (own frame x, y, yaw of the pelvis).
    fn balance(&mut self, obs: &Observation, target: [f64; 3], action: &mut Action) {
        let s = self.sense(obs);
        let swing = self.swing_foot();
        let support: [bool; 2] = match swing {
            Some(f) => [f != 0, f != 1],
            None => [true, true],
        };
        // Leg odometry reads the feet that the gait plants and that touch the floor (a
        // planted foot rocking on its edge or bouncing off is no reference); when neither
        // touches, the planted ones.
        let touching = [0, 1].map(|f| support[f] && obs.foot_contact[f]);
        let odo = if touching.iter().any(|&t| t) {
            touching
        } else {
            support
        };
        // Each foot's weight in the estimates: its share of the load at the last step (a
        // loaded foot is the one that does not slip or rock), with a floor so that a foot
        // taking load counts from the start.
        let mut w_odo = [0, 1].map(|f| if odo[f] { self.share[f].max(0.1) } else { 0.0 });
        let w_sum = w_odo[0] + w_odo[1];
        w_odo = w_odo.map(|w| w / w_sum);
        // Leg odometry: the pelvis (own frame) from the planted soles under it.
        let mut pelvis = Vector3::zeros();
        for f in 0..2 {
            if odo[f] {
                pelvis += (self.planted[f].pos - s.r_b * s.soles[f].translation.vector) * w_odo[f];
            }
        }
        let yaw = yaw_of(&s.r_b);
        self.state.base = [pelvis.x, pelvis.y, yaw];
        // The centre of mass and its velocity relative to the planted soles (own frame).
        let c_w = pelvis + s.r_b * s.c_b;
        let mut v_c = Vector3::zeros();
        for f in 0..2 {
            if odo[f] {
                let p_w = s.r_b * s.soles[f].translation.vector;
                v_c += (s.r_b * (s.v_c_b - s.sole_vel[f]) + s.omega.cross(&(s.r_b * s.c_b - p_w)))
                    * w_odo[f];
            }
        }
        let z_c = c_w.z.max(0.1);
        let w0 = (GRAVITY_MPS2 / z_c).sqrt();
        let xi = [c_w.x + v_c.x / w0, c_w.y + v_c.y / w0];
        self.update_gait(target, xi, w0, obs, &s);
        let swing = self.swing_foot();
        let support: [bool; 2] = match swing {
            Some(f) => [f != 0, f != 1],
            None => [true, true],
        };
        let (xi_ref, cmp_ref) = self.dcm_target(w0);
        let k = 1.0 + self.cfg.dcm_gain_per_s / w0;
        let mut p = [
            cmp_ref[0] + k * (xi[0] - xi_ref[0]),
            cmp_ref[1] + k * (xi[1] - xi_ref[1]),
        ];
        let (lo, hi) = self.support_box(support);
        for a in 0..2 {
            p[a] = p[a].clamp(lo[a], hi[a]);
        }
        // Force shares along the line between the soles, and each foot's centre of pressure.
        let centres = [0, 1].map(|f| self.planted[f].pos);
        let p_v = Vector3::new(p[0], p[1], 0.0);
        let mut share = [0.0; 2];
        let mut cops = [Vector3::zeros(); 2];
        if support[0] && support[1] {
            let d = centres[1] - centres[0];
            let t = ((p_v - centres[0]).dot(&d) / d.norm_squared().max(1e-9)).clamp(0.0, 1.0);
            share = [1.0 - t, t];
            let resid = p_v - (centres[0] + d * t);
            for f in 0..2 {
                cops[f] = self.clip_to_sole(f, centres[f] + resid);
            }
        } else {
            let f = usize::from(support[1]);
            share[f] = 1.0;
            cops[f] = self.clip_to_sole(f, p_v);
        }
        // The weight moves between the feet at a bounded rate (a foot that lands takes its
        // load over `share_rate`'s time, not in one control step), except that a foot in the
        // air carries nothing at once.
        let rate = self.cfg.share_rate_per_s * self.control_dt_s;
        for f in 0..2 {
            share[f] = if support[f] {
                self.share[f] + (share[f] - self.share[f]).clamp(-rate, rate)
            } else {
                0.0
            };
        }
        let total = share[0] + share[1];
        if total > 0.0 {
            share = share.map(|x| x / total);
        }
        self.share = share;
        // Contact forces to leg torques: each foot's ground force points from its pressure
        // centre at the centre of mass (no moment about it) and carries its share of the
        // weight; its torque on each leg joint is the jacobian transposed.
        let weight = self.model.total_mass() * GRAVITY_MPS2;
        self.tau.fill(0.0);
        let r_inv = s.r_b.inverse();
        for f in 0..2 {
            if share[f] == 0.0 {
                continue;
            }
            let line = c_w - cops[f];
            let force_b = r_inv * (line * (share[f] * weight / line.z.max(0.1)));
            let cop_b = r_inv * (cops[f] - pelvis);
            for &j in &self.model.legs[f] {
                let (a, o) = self.kin.axes[j];
                self.tau[j] -= a.cross(&(cop_b - o)).dot(&force_b);
            }
        }
        // Posture: the legs' inverse kinematics for the pelvis upright at its height above
        // the floor where it is horizontally, the stance feet flat where they stand and the
        // swing foot on its path.
        self.q_ik.copy_from_slice(&self.q);
        let pelvis_des = Isometry3::from_parts(
            Translation3::new(pelvis.x, pelvis.y, self.pelvis_height_m),
            UnitQuaternion::from_euler_angles(0.0, 0.0, self.plan_yaw(yaw)),
        );
        // The swing foot follows its path in the world whatever the pelvis's tilt: its leg
        // is solved from the pelvis as it is (odometry position, IMU orientation).
        let pelvis_now = Isometry3::from_parts(Translation3::from(pelvis), s.r_b);
        for (f, &planted) in support.iter().enumerate() {
            let (pos, yaw_f) = self.foot_target(f);
            let foot_w = Isometry3::from_parts(
                Translation3::from(pos),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_f),
            );
            let from = if planted { &pelvis_des } else { &pelvis_now };
            let target = from.inverse() * foot_w;
            leg_ik::solve(
                &self.model,
                &mut self.kin_ik,
                f,
                &target,
                &mut self.q_ik,
                &self.lower,
                &self.upper,
            );
        }
        for (j, leg) in self.leg_of.iter().enumerate() {
            let Some((f, ankle)) = *leg else {
                continue;
            };
            // Feed-forward: the contact-force torque less gravity on the leg's own links below
            // this joint, and damping.
            let (kd_pd, kp_pd) = if ankle {
                // Toward a flat foot: softly while it carries weight (the pressure torque
                // rules then), stiffly in the air so it lands flat.
                let kp = if !support[f] || share[f] < 0.05 {
                    self.cfg.ankle_swing_kp
                } else {
                    self.cfg.ankle_flat_kp
                };
                (self.cfg.ankle_kd, kp)
            } else {
                (self.cfg.leg_kd, self.cfg.leg_kp)
            };
            // The servo holds a target for a whole control step: a posture stiffness above
            // the servo's own would overshoot the inverse-kinematics angle every step (at
            // twice the servo's gain the light swing leg oscillated), so it is capped there;
            // damping added through the held target lags by up to a step, and is capped too
            // (the k1's legs, light against their 2.5 N m s/rad servos, hopped off the floor
            // under the g1's 12 and stood at 6).
            let (kp, kd) = self.servo[j];
            let kd_pd = kd_pd.min(DAMPING_RATIO_MAX * kd);
            let tau =
                self.tau[j] - self.model.gravity_torque(&self.kin, j, &s.g_b) - kd_pd * self.qd[j];
            let ratio = (kp_pd / kp).min(POSTURE_RATIO_MAX);
            let q_target =
                self.q[j] + (tau + kd * self.qd[j]) / kp + ratio * (self.q_ik[j] - self.q[j]);
            action.joint_targets[j] = q_target.clamp(self.lower[j], self.upper[j]) as f32;
        }
        self.state.com_m = [c_w.x, c_w.y, c_w.z];
        self.state.com_vel_mps = [v_c.x, v_c.y, v_c.z];
        self.state.dcm_m = xi;
        self.state.cop_m = p;
        self.state.support = support;
    }

    /// The pelvis yaw to hold: the plan's while stepping, else the current one.
    fn plan_yaw(&self, yaw: f64) -> f64 {
        match self.gait {
            Gait::Stand => yaw,
            _ => self.plan_target[2],
        }
    }

    /// Where foot `f`'s sole should be now (own frame) and its yaw.
    fn foot_target(&self, f: usize) -> (Vector3<f64>, f64) {
        let planted = self.planted[f];
        if let (Gait::Swing { t_s, from }, Some(step)) = (self.gait, self.plan.remaining().first())
            && step.foot == f
        {
            let phase = t_s / self.cfg.steps.swing_s;
            let p = gait::swing_point(from, step.pos, phase, self.cfg.steps.lift_m);
            // Past mid-swing the sole aims below the floor, down to the touchdown depth, so
            // it meets the floor however the pelvis height is off.
            let sink = self.cfg.steps.touchdown_depth_m * ((phase - 0.5) * 2.0).clamp(0.0, 1.0);
            let yaw = planted.yaw + (step.yaw - planted.yaw) * phase.clamp(0.0, 1.0);
            return (Vector3::new(p[0], p[1], p[2] - sink), yaw);
        }
        (planted.pos, planted.yaw)
    }

    /// The DCM at rest between the final feet of the plan (own frame).
    fn plan_end(&self) -> [f64; 2] {
        let mut feet = [0, 1].map(|f| [self.planted[f].pos.x, self.planted[f].pos.y]);
        for s in self.plan.remaining() {
            feet[s.foot] = s.pos;
        }
        [
            (feet[0][0] + feet[1][0]) / 2.0,
            (feet[0][1] + feet[1][1]) / 2.0,
        ]
    }

    /// The stance sole of the current or next step (own frame).
    fn plan_stance(&self) -> [f64; 2] {
        let f = self.plan.remaining().first().map_or(0, |s| 1 - s.foot);
        [self.planted[f].pos.x, self.planted[f].pos.y]
    }

    /// Starts, advances and ends steps.
    fn update_gait(
        &mut self,
        target: [f64; 3],
        xi: [f64; 2],
        w0: f64,
        obs: &Observation,
        s: &Sensed,
    ) {
        let dt = self.control_dt_s;
        match self.gait {
            Gait::Stand => {
                // A plan starts when the target moves by more than `replan_m` from the last
                // plan's, or the base has strayed from it by more than `settle_m` (the base
                // estimate wanders by centimetres after steps; re-planning for that would step
                // for ever).
                let base = self.state.base;
                let dist = |a: [f64; 3], b: [f64; 3]| {
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
                };
                let far = self.cfg.follow_base_target
                    && (dist(target, self.plan_target) > self.cfg.steps.replan_m
                        || dist(target, base) > self.cfg.steps.settle_m);
                let recovery = self.capture_target(xi);
                let goal = recovery.unwrap_or(target);
                if far || recovery.is_some() {
                    let feet = [0, 1].map(|f| [self.planted[f].pos.x, self.planted[f].pos.y]);
                    self.plan =
                        gait::plan_footsteps(feet, self.sole_offsets, goal, &self.cfg.steps);
                    self.plan_target = goal;
                    if !self.plan.is_done() {
                        self.gait = Gait::Shift { t_s: 0.0, from: xi };
                    }
                }
            }
            Gait::Shift { t_s, from } => {
                let t_s = t_s + dt;
                self.gait = if self.ready_to_lift(t_s, self.cfg.steps.shift_s, xi, w0) {
                    self.lift()
                } else {
                    Gait::Shift { t_s, from }
                };
            }
            Gait::Swing { t_s, from } => {
                let t_s = t_s + dt;
                let Some(step) = self.plan.remaining().first().copied() else {
                    self.gait = Gait::Stand;
                    return;
                };
                let landed =
                    obs.foot_contact[step.foot] && t_s >= LAND_PHASE_MIN * self.cfg.steps.swing_s;
                if landed || t_s >= self.cfg.steps.swing_s + SWING_LATE_S {
                    self.land(step, s);
                    self.plan.advance();
                    self.gait = if self.plan.is_done() {
                        Gait::Stand
                    } else {
                        Gait::Transfer { t_s: 0.0 }
                    };
                } else {
                    self.gait = Gait::Swing { t_s, from };
                }
            }
            Gait::Transfer { t_s } => {
                let t_s = t_s + dt;
                self.gait = if self.ready_to_lift(t_s, self.cfg.steps.transfer_s, xi, w0) {
                    self.lift()
                } else {
                    Gait::Transfer { t_s }
                };
            }
        }
    }

    /// The DCM where the next step needs it when its foot lifts (the reference's start).
    fn step_start(&self, w0: f64) -> [f64; 2] {
        gait::dcm_start(
            self.plan.remaining(),
            self.plan_stance(),
            self.plan_end(),
            w0,
            self.cfg.steps.swing_s,
        )
    }

    /// Whether the next step's foot lifts, `t_s` into a double-support phase planned to last
    /// at least `min_s`: once the foot carries little enough of the weight and the DCM `xi`
    /// is where the step needs it, or once the phase has taken its longest.
    fn ready_to_lift(&self, t_s: f64, min_s: f64, xi: [f64; 2], w0: f64) -> bool {
        let start = self.step_start(w0);
        let err = ((xi[0] - start[0]).powi(2) + (xi[1] - start[1]).powi(2)).sqrt();
        let unloaded = self
            .plan
            .remaining()
            .first()
            .is_some_and(|s| self.share[s.foot] <= LIFT_SHARE_MAX);
        (t_s >= min_s && err <= self.cfg.steps.lift_dcm_error_m && unloaded)
            || t_s >= SHIFT_LONGEST * self.cfg.steps.shift_s
    }

    /// Lifts the next step's foot.
    fn lift(&self) -> Gait {
        match self.plan.remaining().first() {
            Some(s) => {
                let p = self.planted[s.foot].pos;
                Gait::Swing {
                    t_s: 0.0,
                    from: [p.x, p.y],
                }
            }
            None => Gait::Stand,
        }
    }

    /// A step's foot landed: it is planted where the body model puts it under the pelvis
    /// estimate (the floor's height), at the step's yaw.
    fn land(&mut self, step: Footstep, s: &Sensed) {
        let f = step.foot;
        let base = self.state.base;
        let p = Vector3::new(base[0], base[1], 0.0) + s.r_b * s.soles[f].translation.vector;
        self.planted[f] = Planted {
            pos: Vector3::new(p.x, p.y, 0.0),
            yaw: step.yaw,
        };
    }

    /// While standing: a base target that catches the DCM when it has left the support
    /// polygon by more than the recovery margin (a capture step), else None.
    fn capture_target(&self, xi: [f64; 2]) -> Option<[f64; 3]> {
        let (lo, hi) = self.support_box([true, true]);
        let m = self.cfg.recovery_margin_m;
        let out = (0..2).any(|a| xi[a] < lo[a] - m || xi[a] > hi[a] + m);
        if !out {
            return None;
        }
        let mid = self.plan_end();
        let base = self.state.base;
        // Put the feet's midpoint where the DCM is, the base moved by the same amount.
        Some([
            base[0] + (xi[0] - mid[0]) * CAPTURE_OVERSHOOT,
            base[1] + (xi[1] - mid[1]) * CAPTURE_OVERSHOOT,
            base[2],
        ])
    }

    /// The DCM reference and reference centre of pressure for the gait's phase (own frame).
    fn dcm_target(&self, w0: f64) -> ([f64; 2], [f64; 2]) {
        let end = self.plan_end();
        match self.gait {
            Gait::Stand => (end, end),
            Gait::Shift { t_s, from } => {
                let start = self.step_start(w0);
                let a = (t_s / self.cfg.steps.shift_s).clamp(0.0, 1.0);
                let rate = 1.0 / self.cfg.steps.shift_s;
                let xi_ref = [
                    from[0] + a * (start[0] - from[0]),
                    from[1] + a * (start[1] - from[1]),
                ];
                let cmp = [
                    xi_ref[0] - rate * (start[0] - from[0]) / w0,
                    xi_ref[1] - rate * (start[1] - from[1]) / w0,
                ];
                (xi_ref, cmp)
            }
            Gait::Transfer { .. } => {
                let start = self.step_start(w0);
                (start, start)
            }
            Gait::Swing { t_s, .. } => gait::dcm_reference(
                self.plan.remaining(),
                self.plan_stance(),
                end,
                t_s,
                w0,
                self.cfg.steps.swing_s,
            ),
        }
    }

    /// The support polygon's bounding box (own frame), shrunk by the margin: the planted
    /// soles of the feet in `support`, each a flat rectangle at its yaw.
    fn support_box(&self, support: [bool; 2]) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let m = self.cfg.cop_margin_m;
        for (f, _) in support.iter().enumerate().filter(|(_, s)| **s) {
            let [hx, hy] = self.model.soles[f].half_size;
            let (sn, cs) = self.planted[f].yaw.sin_cos();
            let c = self.planted[f].pos;
            for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
                let (x, y) = (sx * (hx - m), sy * (hy - m));
                let corner = [c.x + cs * x - sn * y, c.y + sn * x + cs * y];
                for a in 0..2 {
                    lo[a] = lo[a].min(corner[a]);
                    hi[a] = hi[a].max(corner[a]);
                }
            }
        }
        (lo, hi)
    }

    /// A point (own frame) clipped into planted sole `f`'s rectangle less the margin, on the
    /// floor.
    fn clip_to_sole(&self, f: usize, p: Vector3<f64>) -> Vector3<f64> {
        let [hx, hy] = self.model.soles[f].half_size;
        let m = self.cfg.cop_margin_m;
        let (sn, cs) = self.planted[f].yaw.sin_cos();
        let c = self.planted[f].pos;
        let d = p - c;
        let (lx, ly) = (cs * d.x + sn * d.y, -sn * d.x + cs * d.y);
        let (lx, ly) = (lx.clamp(-(hx - m), hx - m), ly.clamp(-(hy - m), hy - m));
        Vector3::new(c.x + cs * lx - sn * ly, c.y + sn * lx + cs * ly, 0.0)
    }

    /// Whether the ball is inside the strike window (`strike_window_s`): coming toward the
    /// player and due at the pelvis's fore-aft place within the window.
    fn striking(&mut self, obs: &Observation) -> bool {
        let Some(window) = self.cfg.strike_window_s else {
            return false;
        };
        let b = &obs.ball;
        if !b.visible {
            self.ball_seen = None;
            return false;
        }
        match self.ball_seen {
            Some((t, p)) if b.t_capture_s > t => {
                self.ball_vx_mps = f64::from(b.pos[0] - p[0]) / (b.t_capture_s - t);
                self.ball_seen = Some((b.t_capture_s, b.pos));
            }
            Some(_) => {}
            None => {
                self.ball_seen = Some((b.t_capture_s, b.pos));
                self.ball_vx_mps = 0.0;
            }
        }
        // Fore-aft distance to the pelvis (its odometry estimate): the blade meets the ball
        // ahead of it, so the window is counted to the pelvis's plane, and ends once the
        // ball has passed it.
        let gap = f64::from(b.pos[0]) - self.state.base[0];
        self.ball_vx_mps < 0.0 && gap > 0.0 && gap / -self.ball_vx_mps <= window
    }
}

impl Controller for WholeBody {
    fn act(&mut self, obs: &Observation, mocap: &[MocapSample]) -> Action {
        if self.falls_seen != Some(obs.falls) {
            if self.falls_seen.is_some() {
                self.reset_odometry();
            }
            self.falls_seen = Some(obs.falls);
        }
        self.inner_obs.clone_from(obs);
        self.inner_obs.carriage = [
            self.state.base[0] as f32,
            self.state.base[1] as f32,
            self.state.base[2] as f32,
        ];
        let mut action = self.inner.act(&self.inner_obs, mocap);
        let limits = if self.striking(obs) {
            &self.strike_step_max
        } else {
            &self.target_step_max
        };
        for ((t, last), &max) in action
            .joint_targets
            .iter_mut()
            .zip(&mut self.last_targets)
            .zip(limits)
        {
            if max.is_finite() {
                let max = max as f32;
                *t = *last + (*t - *last).clamp(-max, max);
            }
            *last = *t;
        }
        let target = action.base_target.map(|x| x as f64);
        self.balance(obs, target, &mut action);
        action
    }
}
