//! The scripted striker: HITTER's planner executed through joint and carriage targets only.
//!
//! Every control step: feed the motion-capture samples to the estimator, predict the crossing of
//! the hitting plane, plan the strike, then move the carriage so the blade is within reach and
//! solve damped-least-squares IK (carriage, waist, arm and wrist chain) for the blade position
//! and normal along a straight approach timed so the blade moves at the planned velocity at the
//! strike time, blended with a reference swing (joint offsets that vanish at contact).

use arena::Controller;
use arena::config::ArenaConfig;
use arena::kinematics::{IkGoal, PaddleChain};
use arena::mocap::MocapSample;
use arena::obs::{Action, Observation};
use arena::robot::RobotModel;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::estimate::{self, BallEstimator, EstimatorConfig};
use crate::model::{BallModel, BallModelConfig, TableGeometry};
use crate::plan::{PlanConfig, ShotDraw, ShotPolicy, StrikePlan, plan_strike, plan_strike_to};
use crate::predict::{HitPrediction, NoHit, ShortBall, predict_strike};
use crate::swing::Swing;

/// Everything the planner player is configured by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerConfig {
    /// The planner's physical constants (calibrated by `planner calibrate`).
    pub model: BallModelConfig,
    /// Estimator.
    pub estimator: EstimatorConfig,
    /// Strike planning.
    pub plan: PlanConfig,
    /// Skill noise: 0 is the default-strength anchor; 1 adds 3 cm of hit-position, 10 ms of
    /// timing and 10 % of racket-speed error (Gaussian, drawn once per incoming ball).
    pub skill_noise: f64,
    /// How far ahead of the plan the joint targets run, compensating the PD servo's lag (s).
    pub servo_lead_s: f64,
    /// Longest approach before the strike (s): the blade accelerates uniformly from rest to the
    /// planned racket velocity over it.
    pub approach_s: f64,
    /// Longest approach distance (m): fast swings get shorter approaches so they stay in reach.
    pub approach_m_max: f64,
    /// Follow-through after the strike (s).
    pub follow_s: f64,
    /// Weight of the reference swing's joint offsets. 0 by default: the offsets vanish at
    /// contact but the servos still carry part of them there, turning the blade off its plan
    /// (planner-bench, g1, 300 points: serve valid returns 82.9 % at 0 against 75.3 % at 0.3).
    pub swing_blend: f64,
    /// IK iterations per control step (warm-started).
    pub ik_iterations: usize,
    /// IK weight of the blade normal against its position, for chains of 6 or more joints; a
    /// shorter chain cannot place and orient the blade at once (k1's 4-joint arm), so the weight
    /// shrinks to `ik_normal_weight * (joints - 3) / 3 / 4`, favouring the position.
    pub ik_normal_weight: f64,
    /// Solve the carriage target by IK over the whole chain (carriage, waist, arm, wrist) at the
    /// strike pose, warm-started, instead of the reach heuristic (the stance's blade offset
    /// behind the strike point, which sends the carriage across the table to forehand a ball on
    /// the backhand side). On by default: planner-bench, g1, 300 points, second balls returned
    /// validly 70.8 % against 36.2 % with the heuristic.
    pub whole_chain_ik: bool,
    /// Largest carriage yaw the whole-chain IK may use (rad, within the arena's carriage range).
    pub carriage_yaw_rad_max: f64,
    /// Velocity feed-forward through the position servo: each joint's target runs ahead of the
    /// IK reference by `velocity_feedforward * kd / kp * qd_ref`, so the servo's torque
    /// `kp (q_t - q) - kd qd` becomes `kp (q_ref - q) + kd (qd_ref - qd)` and every joint follows
    /// the swing with the same (zero) lag; without it each joint lags by its own `kd / kp`
    /// (g1: 13-25 ms), which turns the blade off its planned normal in a fast swing.
    pub velocity_feedforward: f64,
    /// IK weight of the waist joints (the robot spec's `waist`) against the arm's 1: how much
    /// of a blade motion the IK gives the torso. At 1 the g1's waist roll and pitch take a large
    /// share of each swing and do not follow it (balls missed: waist roll 0.22 rad from its
    /// reference at the strike, the blade 12 cm from where the reference puts it); planner-bench,
    /// g1, EKF, 1,000 points, mean rally at 1: 5.14, 0.5: 6.25, 0.3: 6.40, 0.2: 6.96, 0.15: 6.70;
    /// at 0 (arm only) 0.81 (600 points).
    pub ik_waist_weight: f64,
    /// Where the carriage waits between shots and which side of the ball it takes.
    pub footwork: FootworkConfig,
}

/// Footwork: the carriage's ready position between shots and the choice of forehand or
/// backhand per incoming ball.
///
/// Every re-plan estimates, for each hand, the carriage's move to the strike pose as the
/// time a rest-to-rest move at the arena's carriage speed and acceleration limits takes
/// (`RobotConfig::carriage_speed_mps_max`, `carriage_accel_mps2_max`), and how late that move
/// would arrive. The hand whose move is least late (the backhand paying `backhand_penalty_s`
/// more) is played; once chosen, a ball's hand changes only when the other is better by
/// `hand_switch_s`, so a prediction that wavers near the boundary does not flip the arm
/// between two poses. Where the carriage's range makes a ball unreachable either way, the
/// whole-chain IK places the blade as near the plan as the range allows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FootworkConfig {
    /// Carriage `(x, y)` target between shots (m, own frame, from its anchor).
    pub ready_m: [f64; 2],
    /// Play backhands at all. Off by default (see `docs/results/planner.md`, Footwork).
    pub backhand: bool,
    /// In a backhand, the carriage stays at least this far on the forehand side of the
    /// strike point (m, along y), so the whole-chain IK solves a pose with the blade across
    /// the body rather than sliding back to a forehand.
    pub backhand_blade_y_m: f64,
    /// How much later (s) a backhand may arrive than a forehand before the forehand is still
    /// preferred.
    pub backhand_penalty_s: f64,
    /// Hysteresis (s): a ball's hand changes only when the other hand's lateness is this much
    /// smaller.
    pub hand_switch_s: f64,
}

impl Default for FootworkConfig {
    fn default() -> Self {
        Self {
            ready_m: [0.0, 0.0],
            backhand: false,
            backhand_blade_y_m: 0.1,
            backhand_penalty_s: 0.05,
            hand_switch_s: 0.05,
        }
    }
}

/// Which side of the body the blade strikes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    /// The blade on the racket arm's side.
    Forehand,
    /// The blade across the body.
    Backhand,
}

/// Time a rest-to-rest move of `d_m` takes at speed limit `v_max` and acceleration limit `a_max`
/// (s): a triangular profile when the move is too short to reach `v_max`, a trapezoid otherwise.
pub fn move_time_s(d_m: f64, v_max: f64, a_max: f64) -> f64 {
    let d = d_m.abs();
    if d * a_max <= v_max * v_max {
        2.0 * (d / a_max).sqrt()
    } else {
        d / v_max + v_max / a_max
    }
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            model: BallModelConfig::default(),
            estimator: EstimatorConfig::default(),
            plan: PlanConfig::default(),
            skill_noise: 0.0,
            servo_lead_s: 0.0,
            approach_s: 0.2,
            approach_m_max: 0.35,
            follow_s: 0.1,
            swing_blend: 0.0,
            ik_iterations: 8,
            ik_normal_weight: 1.0,
            whole_chain_ik: true,
            carriage_yaw_rad_max: 0.0,
            velocity_feedforward: 1.0,
            ik_waist_weight: 0.2,
            footwork: FootworkConfig::default(),
        }
    }
}

impl PlannerConfig {
    /// The defaults for a robot by name: the g1's ([`Default`]) for every robot but the k1.
    ///
    /// The k1 (kid-size, a 4-joint arm without a wrist, no waist, pelvis at 0.56 m) cannot
    /// reach the g1's strike points: serves struck in the g1's window 0.05-0.2 m behind the end
    /// are at 0.96 m (median), and the k1's IK reference ends 12.6 cm below them with the
    /// carriage at its forward limit; the arm touches the table on 234 of 304 serves and returns
    /// none. Its defaults strike on a fixed plane 0.5 m behind the end (the ball lower: 0.90 m
    /// median), let the carriage yaw up to 0.6 rad to orient the blade the arm cannot, and play
    /// slower returns (flight 0.75-1.3 s) that its short, slow swing can give: planner-bench,
    /// k1, EKF, 304 serves, valid returns 0 % with the g1's defaults, 16.4 % with the plane at
    /// 0.45 m, 22.7 % with the yaw too, 37.8 % with the slower flights
    /// (`docs/results/planner.md`).
    pub fn for_robot(robot: &str) -> Self {
        let mut cfg = Self::default();
        if robot == "k1" {
            cfg.carriage_yaw_rad_max = 0.6;
            cfg.plan.plane_behind_end_m = 0.5;
            cfg.plan.strike_front_behind_end_m = 0.5;
            cfg.plan.flight_time_s = [0.75, 1.3];
        }
        cfg
    }
}

/// Step along the blade path over which the feed-forward's joint velocity is differenced (s).
pub const FEEDFORWARD_STEP_S: f64 = 0.005;

/// The planner-driven striker (player kind `planner`).
pub struct Striker {
    cfg: PlannerConfig,
    model: BallModel,
    table: TableGeometry,
    estimator: Box<dyn BallEstimator>,
    chain: PaddleChain,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Per joint `kd / kp` (s): the position servo's lag behind a moving target.
    servo_lag_s: Vec<f64>,
    /// IK solution one control step ahead on the blade path (scratch, warm-started).
    q_ahead: Vec<f64>,
    stance: Vec<f32>,
    q: Vec<f64>,
    carriage_x: [f64; 2],
    carriage_y: [f64; 2],
    /// The carriage's speed (m/s) and acceleration (m/s^2) limits.
    carriage_limits: [f64; 2],
    /// The hand chosen for the current incoming ball.
    hand: Option<Hand>,
    /// The hand `q_strike` was last solved for (None from the stance).
    ik_hand: Option<Hand>,
    /// The whole-chain IK solution at the strike pose (joints), warm-started.
    q_strike: Vec<f64>,
    /// Blade position relative to the carriage in the stance (own frame).
    rest_offset: Vector3<f64>,
    half_thickness_m: f64,
    /// The normal weight this robot's chain gets (see `PlannerConfig::ik_normal_weight`).
    normal_weight: f64,
    swings: [(Swing, Vec<Option<usize>>); 2],
    offsets: Vec<f64>,
    rng: ChaCha8Rng,
    /// Skill-noise draw for the current incoming ball: (dx, dy, dz, dt, speed factor).
    noise: Option<[f64; 5]>,
    /// Shot-selection draw for the current incoming ball (placed shots only).
    shot: Option<ShotDraw>,
    plan: Option<StrikePlan>,
    last_hit: Option<HitPrediction>,
    /// The strike plane chosen for the current incoming ball, once locked.
    strike_x: Option<f64>,
    /// Why the latest prediction found nothing to hit, if it did not.
    last_no_hit: Option<NoHit>,
    /// The carriage's measured `(x, y, yaw)` at the latest control step that followed a plan
    /// (what [`Striker::reference_blade`] places the IK reference at).
    base_now: Option<[f64; 3]>,
    /// A learned correction of the current incoming ball's strike (cleared with the plan).
    adjust: Option<StrikeAdjust>,
}

/// A correction of the strike the planner chose for one incoming ball: what the strike-residual
/// policy family decides once per ball (`crate::learned`). The striker applies it to every
/// replanned strike of that ball until the plan ends.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StrikeAdjust {
    /// Added to the blade's strike position (own frame, m).
    pub pos_m: [f64; 3],
    /// Added to the blade's velocity at the strike (own frame, m/s).
    pub vel_mps: [f64; 3],
    /// The blade normal turned about the vertical (yaw) and then about the own frame's y axis
    /// (pitch) by these angles (rad).
    pub normal_rad: [f64; 2],
    /// Added to the strike time (s).
    pub time_s: f64,
}

impl StrikeAdjust {
    /// The plan's strike time, blade position, velocity and normal with the correction applied.
    pub fn apply(&self, plan: &StrikePlan) -> (f64, Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let p = Vector3::from(plan.paddle_pos) + Vector3::from(self.pos_m);
        let v = Vector3::from(plan.paddle_vel) + Vector3::from(self.vel_mps);
        let n = Vector3::from(plan.paddle_normal);
        let [yaw, pitch] = self.normal_rad;
        let (sy, cy) = yaw.sin_cos();
        let n = Vector3::new(cy * n.x - sy * n.y, sy * n.x + cy * n.y, n.z);
        let (sp, cp) = pitch.sin_cos();
        let n = Vector3::new(cp * n.x + sp * n.z, n.y, -sp * n.x + cp * n.z);
        (plan.t_strike_s + self.time_s, p, v, n.normalize())
    }
}

impl std::fmt::Debug for Striker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Striker").field("plan", &self.plan).finish()
    }
}

impl Striker {
    /// A striker for a robot in an arena config; `seed` drives its skill noise.
    pub fn new(cfg: PlannerConfig, robot: &RobotModel, arena: &ArenaConfig, seed: u64) -> Self {
        let model = BallModel::new(&cfg.model);
        let table = TableGeometry::from_arena(arena);
        let estimator = estimate::build(&cfg.estimator, model, table.clone());
        let mut chain = PaddleChain::new(robot, robot.spec.carriage_height_m);
        chain.set_joint_weight(&robot.waist, cfg.ik_waist_weight);
        let n_chain = chain.joints.len() as f64;
        let normal_weight = if n_chain >= 6.0 {
            cfg.ik_normal_weight
        } else {
            cfg.ik_normal_weight * ((n_chain - 3.0).max(0.0) / 3.0) / 4.0
        };
        let stance = robot.stance();
        let q: Vec<f64> = stance.iter().map(|&x| x as f64).collect();
        let rest = chain.forward(&q, [0.0; 3]);
        let map = |s: Swing| {
            let idx = s
                .joints
                .iter()
                .map(|n| robot.joints.iter().position(|j| &j.name == n))
                .collect();
            (s, idx)
        };
        Self {
            model,
            table,
            estimator,
            lower: robot.joints.iter().map(|j| j.lower).collect(),
            upper: robot.joints.iter().map(|j| j.upper).collect(),
            servo_lag_s: robot
                .joints
                .iter()
                .map(|j| if j.kp > 0.0 { j.kd / j.kp } else { 0.0 })
                .collect(),
            q_ahead: q.clone(),
            chain,
            stance,
            q_strike: q.clone(),
            q,
            carriage_x: arena.robot.carriage_x_m,
            carriage_y: arena.robot.carriage_y_m,
            carriage_limits: [
                arena.robot.carriage_speed_mps_max,
                arena.robot.carriage_accel_mps2_max,
            ],
            hand: None,
            ik_hand: None,
            rest_offset: rest.pos,
            half_thickness_m: robot.spec.paddle_half_thickness_m,
            normal_weight,
            swings: [map(Swing::forehand()), map(Swing::backhand())],
            offsets: vec![0.0; 8],
            rng: ChaCha8Rng::seed_from_u64(seed),
            noise: None,
            shot: None,
            plan: None,
            last_hit: None,
            strike_x: None,
            last_no_hit: None,
            base_now: None,
            adjust: None,
            cfg,
        }
    }

    /// Corrects the current incoming ball's strike (see [`StrikeAdjust`]); it lasts until the
    /// plan ends (the follow-through is over or the ball is out of play).
    pub fn set_adjust(&mut self, adjust: StrikeAdjust) {
        self.adjust = Some(adjust);
    }

    /// The current ball's strike correction, if one was set.
    pub fn adjust(&self) -> Option<&StrikeAdjust> {
        self.adjust.as_ref()
    }

    /// The current plan, if any.
    pub fn plan(&self) -> Option<&StrikePlan> {
        self.plan.as_ref()
    }
    /// The latest hit prediction, if any.
    pub fn last_prediction(&self) -> Option<&HitPrediction> {
        self.last_hit.as_ref()
    }
    /// Why the latest prediction found nothing to hit (None while it finds a hit).
    pub fn last_no_hit(&self) -> Option<NoHit> {
        self.last_no_hit
    }

    /// Where the latest control step's IK reference puts the blade centre (own frame, m), at the
    /// carriage's measured pose: the reference the joint servos follow, before the velocity
    /// feed-forward and the swing offsets.
    pub fn reference_blade(&self) -> Option<[f64; 3]> {
        self.base_now.map(|base| self.blade_at(&self.q, base))
    }

    /// The latest control step's IK reference angles of the blade chain's joints (robot index,
    /// rad).
    pub fn reference_joints(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.chain.joints.iter().map(|&j| (j, self.q[j]))
    }

    /// Where joint angles `q` (robot order) put the blade centre with the carriage at `base`
    /// `(x, y, yaw)` (own frame, m), by the planner's kinematic model.
    pub fn blade_at(&self, q: &[f64], base: [f64; 3]) -> [f64; 3] {
        let p = self.chain.forward(q, base).pos;
        [p.x, p.y, p.z]
    }
    /// The estimator's current estimate.
    pub fn estimate(&self) -> Option<estimate::BallEstimate> {
        self.estimator.estimate()
    }
    /// The hitting plane's x (own frame): the back of the strike window.
    pub fn plane_x_m(&self) -> f64 {
        self.table.near_end_x_m - self.cfg.plan.plane_behind_end_m
    }
    /// Where short balls are struck (see [`PlanConfig::short_ball_reach_m`]); None when off.
    pub fn short_ball(&self) -> Option<ShortBall> {
        let p = &self.cfg.plan;
        (p.short_ball_reach_m > 0.0).then_some(ShortBall {
            x_max_m: self.table.near_end_x_m + p.short_ball_reach_m,
            z_min_m: self.table.height_m + p.short_ball_height_m,
        })
    }
    /// The strike window's `[front, back]` planes (own frame x; see
    /// [`PlanConfig::strike_front_behind_end_m`]).
    pub fn strike_window_x_m(&self) -> [f64; 2] {
        let front = self
            .cfg
            .plan
            .strike_front_behind_end_m
            .min(self.cfg.plan.plane_behind_end_m);
        [self.table.near_end_x_m - front, self.plane_x_m()]
    }

    /// Where a hand's stance puts the blade across the table relative to the carriage (m).
    fn hand_reach_y(&self, hand: Hand) -> f64 {
        match hand {
            Hand::Forehand => self.rest_offset.y,
            Hand::Backhand => self.cfg.footwork.backhand_blade_y_m,
        }
    }

    /// The hand for the current ball, blade strike point at `strike_y_m`, carriage at
    /// `carriage_y_m`, `tau_s` before the strike (see [`FootworkConfig`]).
    fn choose_hand(&mut self, strike_y_m: f64, carriage_y_m: f64, tau_s: f64) -> Hand {
        let fw = &self.cfg.footwork;
        if !fw.backhand {
            return Hand::Forehand;
        }
        let [v, a] = self.carriage_limits;
        let [lo, hi] = self.carriage_y;
        // Lateness of the move, plus what the range leaves short, at the carriage's speed.
        let late = |hand: Hand| {
            let y = strike_y_m - self.hand_reach_y(hand);
            let reachable = y.clamp(lo, hi);
            (move_time_s(reachable - carriage_y_m, v, a) - tau_s).max(0.0)
                + (y - reachable).abs() / v
        };
        let fore = late(Hand::Forehand);
        let back = late(Hand::Backhand) + fw.backhand_penalty_s;
        let hand = match self.hand {
            None if back < fore => Hand::Backhand,
            None => Hand::Forehand,
            Some(Hand::Forehand) if back + fw.hand_switch_s < fore => Hand::Backhand,
            Some(Hand::Backhand) if fore + fw.hand_switch_s < back => Hand::Forehand,
            Some(h) => h,
        };
        if self.ik_hand.is_some_and(|h| h != hand) {
            // The other hand's pose is far from this one's: start its IK from the stance.
            for (q, &s) in self.q_strike.iter_mut().zip(&self.stance) {
                *q = s as f64;
            }
        }
        self.hand = Some(hand);
        self.ik_hand = Some(hand);
        hand
    }

    fn replan(&mut self) {
        let Some(est) = self.estimator.estimate() else {
            self.last_hit = None;
            return;
        };
        let window = self
            .strike_x
            .map_or_else(|| self.strike_window_x_m(), |x| [x, x]);
        let short = self.short_ball();
        match predict_strike(&est, &self.model, &self.table, window, short, true) {
            Ok(mut hit) => {
                self.last_no_hit = None;
                if self.strike_x.is_none() && hit.t_hit_s - est.t_s <= self.cfg.plan.strike_lock_s {
                    self.strike_x = Some(hit.pos[0]);
                }
                if self.cfg.skill_noise > 0.0 {
                    let s = self.cfg.skill_noise;
                    let noise = *self.noise.get_or_insert_with(|| {
                        let mut n = || -> f64 { StandardNormal.sample(&mut self.rng) };
                        [
                            0.03 * s * n(),
                            0.03 * s * n(),
                            0.03 * s * n(),
                            0.01 * s * n(),
                            0.1 * s * n(),
                        ]
                    });
                    for (x, n) in hit.pos.iter_mut().zip(noise) {
                        *x += n;
                    }
                    hit.t_hit_s += noise[3];
                }
                self.last_hit = Some(hit);
                let plan_cfg = &self.cfg.plan;
                if plan_cfg.shots.policy == ShotPolicy::Placed && self.shot.is_none() {
                    let mut u = || -> f64 { self.rng.random::<f64>() };
                    self.shot = Some(ShotDraw {
                        depth: u(),
                        side: u(),
                        arc: u(),
                    });
                }
                let (target, margin) =
                    plan_cfg.shot_target(&self.table, self.model.radius_m, &hit, self.shot);
                let ht = self.half_thickness_m;
                // A placed shot the limits refuse falls back to the centre target.
                let planned =
                    plan_strike_to(&hit, &self.model, &self.table, plan_cfg, ht, target, margin)
                        .or_else(|| {
                            self.shot.and_then(|_| {
                                plan_strike(&hit, &self.model, &self.table, plan_cfg, ht)
                            })
                        });
                if let Some(mut plan) = planned {
                    if let Some(n) = self.noise {
                        plan.paddle_vel = plan.paddle_vel.map(|v| v * (1.0 + n[4]));
                    }
                    self.plan = Some(plan);
                }
            }
            Err(why) => {
                self.last_hit = None;
                self.last_no_hit = Some(why);
                // Keep an existing plan through its follow-through; drop it afterwards.
            }
        }
    }
}

/// The strike the striker executes this step: the plan with its correction, if any.
#[derive(Debug, Clone, Copy)]
struct Strike {
    /// Time to the strike (s).
    tau_s: f64,
    /// Blade position, velocity and normal at the strike (own frame).
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    normal: Vector3<f64>,
}

impl Striker {
    /// The action between balls: the stance, the carriage at its ready position.
    fn ready_action(&self) -> Action {
        let mut action = Action::hold(&self.stance);
        let ready = self.cfg.footwork.ready_m;
        action.base_target = [
            ready[0].clamp(self.carriage_x[0], self.carriage_x[1]) as f32,
            ready[1].clamp(self.carriage_y[0], self.carriage_y[1]) as f32,
            0.0,
        ];
        action
    }

    /// Forgets the current ball, its plan and the IK warm starts (the ball is out of play).
    fn reset_ball(&mut self) {
        self.estimator.reset();
        self.plan = None;
        self.noise = None;
        self.shot = None;
        self.hand = None;
        self.strike_x = None;
        self.last_hit = None;
        self.base_now = None;
        for (q, &s) in self.q.iter_mut().zip(&self.stance) {
            *q = s as f64;
        }
        self.q_strike.clone_from(&self.q);
        self.ik_hand = None;
        self.adjust = None;
    }

    /// Ends the current plan after its follow-through.
    fn end_plan(&mut self) {
        self.plan = None;
        self.noise = None;
        self.shot = None;
        self.hand = None;
        self.strike_x = None;
        self.adjust = None;
    }

    /// The strike of `plan` at time `t_s`, with the current correction (without one the plan
    /// is used as it is, bit for bit: stored matches replay).
    fn strike_of(&self, plan: &StrikePlan, t_s: f64) -> Strike {
        let (t_strike_s, pos, vel, normal) = match &self.adjust {
            Some(a) => a.apply(plan),
            None => (
                plan.t_strike_s,
                Vector3::from(plan.paddle_pos),
                Vector3::from(plan.paddle_vel),
                Vector3::from(plan.paddle_normal),
            ),
        };
        Strike {
            tau_s: t_strike_s - t_s,
            pos,
            vel,
            normal,
        }
    }

    /// The carriage target for a strike with `hand`: the rest blade position behind the strike
    /// point (the reach heuristic; for a backhand, `backhand_blade_y_m` to the forehand side of
    /// it), or, with `whole_chain_ik`, IK over the whole chain (carriage, waist, arm, wrist) at
    /// the strike pose started from it; a backhand keeps the carriage on the forehand side.
    /// Recorded in the plan.
    fn carriage_target(&mut self, strike: &Strike, hand: Hand) -> [f64; 3] {
        let p_hit = strike.pos;
        let [y_lo, mut y_hi] = self.carriage_y;
        if hand == Hand::Backhand {
            y_hi = (p_hit.y - self.cfg.footwork.backhand_blade_y_m).clamp(y_lo, y_hi);
        }
        let mut base = [
            (p_hit.x - self.rest_offset.x).clamp(self.carriage_x[0], self.carriage_x[1]),
            (p_hit.y - self.hand_reach_y(hand)).clamp(y_lo, y_hi),
            0.0,
        ];
        if self.cfg.whole_chain_ik {
            let yaw = self.cfg.carriage_yaw_rad_max.max(0.0);
            let goal = IkGoal::facing(
                p_hit,
                strike.normal,
                self.normal_weight,
                self.cfg.ik_iterations,
            );
            self.chain.solve_with_base(
                &mut self.q_strike,
                &mut base,
                [
                    [self.carriage_x[0], y_lo, -yaw],
                    [self.carriage_x[1], y_hi, yaw],
                ],
                &goal,
                &self.lower,
                &self.upper,
            );
        }
        if let Some(p) = self.plan.as_mut() {
            p.base_target = Some(base);
            p.forehand = hand == Hand::Forehand;
        }
        base
    }

    /// Joint targets that move the blade along its path: along the racket velocity through the
    /// strike point, accelerating uniformly from rest over the approach (so the servo can
    /// follow) and decelerating after it; IK from the carriage's measured pose, plus the
    /// velocity feedforward. Returns the servo-led time to the strike (s).
    fn track_blade(&mut self, strike: &Strike, base_now: [f64; 3], action: &mut Action) -> f64 {
        let (p_hit, v_r, normal) = (strike.pos, strike.vel, strike.normal);
        let speed = v_r.norm().max(1e-6);
        let approach = self
            .cfg
            .approach_s
            .min(2.0 * self.cfg.approach_m_max / speed);
        let lead_tau = strike.tau_s - self.cfg.servo_lead_s;
        let follow_s = self.cfg.follow_s;
        let path = |lead_tau: f64| {
            if lead_tau >= approach {
                p_hit - v_r * (approach / 2.0)
            } else if lead_tau >= 0.0 {
                p_hit - v_r * lead_tau + v_r * (lead_tau * lead_tau / (2.0 * approach))
            } else {
                let u = (-lead_tau).min(follow_s);
                p_hit + v_r * u - v_r * (u * u / (2.0 * follow_s))
            }
        };
        let (chain, lower, upper) = (&self.chain, &self.lower, &self.upper);
        let (weight, iterations) = (self.normal_weight, self.cfg.ik_iterations);
        let solve = |q: &mut [f64], target: Vector3<f64>| {
            let goal = IkGoal::facing(target, normal, weight, iterations);
            chain.solve(q, base_now, &goal, lower, upper);
        };
        solve(&mut self.q, path(lead_tau));
        self.base_now = Some(base_now);
        for &j in &self.chain.joints {
            action.joint_targets[j] = self.q[j] as f32;
        }
        if self.cfg.velocity_feedforward > 0.0 {
            // The reference's joint velocity: the IK solution one step ahead on the path.
            let h = FEEDFORWARD_STEP_S;
            self.q_ahead.clone_from(&self.q);
            solve(&mut self.q_ahead, path(lead_tau - h));
            for &j in &self.chain.joints {
                let qd = (self.q_ahead[j] - self.q[j]) / h;
                let q = self.q[j] + self.cfg.velocity_feedforward * self.servo_lag_s[j] * qd;
                action.joint_targets[j] = q.clamp(self.lower[j], self.upper[j]) as f32;
            }
        }
        lead_tau
    }

    /// Adds the hand's reference swing offsets, timed on the servo-led clock `lead_tau`.
    fn add_swing(&mut self, hand: Hand, lead_tau: f64, action: &mut Action) {
        let (swing, idx) = &self.swings[usize::from(hand == Hand::Backhand)];
        let phase = swing.contact_phase - lead_tau / swing.duration_s;
        self.offsets.resize(swing.joints.len(), 0.0);
        swing.offsets_at(phase, &mut self.offsets);
        for (o, j) in self.offsets.iter().zip(idx) {
            if let Some(j) = *j {
                let q = action.joint_targets[j] as f64 + self.cfg.swing_blend * o;
                action.joint_targets[j] = q.clamp(self.lower[j], self.upper[j]) as f32;
            }
        }
    }
}

impl Controller for Striker {
    fn act(&mut self, obs: &Observation, mocap: &[MocapSample]) -> Action {
        let mut action = self.ready_action();
        if !obs.in_play {
            self.reset_ball();
            return action;
        }
        for s in mocap {
            self.estimator.push(s.t_s, s.pos);
        }
        let base_now = [
            obs.carriage[0] as f64,
            obs.carriage[1] as f64,
            obs.carriage[2] as f64,
        ];
        self.replan();
        let Some(plan) = self.plan else {
            return action;
        };
        let strike = self.strike_of(&plan, obs.t_s);
        if strike.tau_s < -self.cfg.follow_s {
            self.end_plan();
            return action;
        }
        let hand = self.choose_hand(strike.pos.y, base_now[1], strike.tau_s);
        let base = self.carriage_target(&strike, hand);
        action.base_target = [base[0] as f32, base[1] as f32, base[2] as f32];
        let lead_tau = self.track_blade(&strike, base_now, &mut action);
        self.add_swing(hand, lead_tau, &mut action);
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arena::Arena;

    fn striker(footwork: FootworkConfig) -> Striker {
        let cfg = ArenaConfig::default();
        let arena = Arena::new(cfg.clone(), 1).unwrap();
        let planner = PlannerConfig {
            footwork,
            ..PlannerConfig::default()
        };
        Striker::new(planner, arena.robot(), &cfg, 0)
    }

    #[test]
    fn carriage_moves_are_triangular_then_trapezoidal() {
        // At 1.9 m/s and 4.7 m/s^2 the speed limit is reached on moves over 1.9^2/4.7 m.
        let (v, a) = (1.9, 4.7);
        assert!((move_time_s(0.47, v, a) - 2.0 * 0.1f64.sqrt()).abs() < 1e-12);
        assert!((move_time_s(-1.9, v, a) - (1.0 + v / a)).abs() < 1e-12);
        let knee = v * v / a;
        assert!((move_time_s(knee, v, a) - 2.0 * v / a).abs() < 1e-12);
        assert_eq!(move_time_s(0.0, v, a), 0.0);
    }

    #[test]
    fn the_hand_follows_what_arrives_and_changes_only_past_the_hysteresis() {
        let wide = 0.4;
        // Off: always a forehand.
        let mut s = striker(FootworkConfig::default());
        assert_eq!(s.choose_hand(wide, 0.0, 0.3), Hand::Forehand);
        // On: a ball the forehand's carriage cannot reach in time goes to the backhand; a
        // centre ball with time to spare stays on the forehand.
        let on = FootworkConfig {
            backhand: true,
            hand_switch_s: 10.0,
            ..FootworkConfig::default()
        };
        let mut s = striker(on.clone());
        assert!(s.rest_offset.y < 0.0, "the g1's blade rests on its -y side");
        assert_eq!(s.choose_hand(wide, 0.0, 0.3), Hand::Backhand);
        assert_eq!(s.choose_hand(wide, 0.0, 0.3), Hand::Backhand);
        // With a large hysteresis the hand holds when the ball moves to the centre with time
        // for a forehand ...
        assert_eq!(s.choose_hand(0.0, 0.0, 1.0), Hand::Backhand);
        // ... and with none it changes.
        let mut s = striker(FootworkConfig {
            hand_switch_s: 0.0,
            ..on.clone()
        });
        assert_eq!(s.choose_hand(wide, 0.0, 0.3), Hand::Backhand);
        assert_eq!(s.choose_hand(0.0, 0.0, 1.0), Hand::Forehand);
        let mut s = striker(on);
        assert_eq!(s.choose_hand(0.0, 0.0, 1.0), Hand::Forehand);
    }

    #[test]
    fn between_shots_the_carriage_waits_at_the_ready_position() {
        let mut s = striker(FootworkConfig {
            ready_m: [-0.1, 0.2],
            ..FootworkConfig::default()
        });
        let cfg = ArenaConfig::default();
        let arena = Arena::new(cfg, 1).unwrap();
        let obs = arena.output().obs[0].clone();
        assert_eq!(s.act(&obs, &[]).base_target, [-0.1, 0.2, 0.0]);
        // A ready position outside the carriage's range is clamped into it.
        let mut s = striker(FootworkConfig {
            ready_m: [0.0, 5.0],
            ..FootworkConfig::default()
        });
        let y_max = ArenaConfig::default().robot.carriage_y_m[1] as f32;
        assert_eq!(s.act(&obs, &[]).base_target, [0.0, y_max, 0.0]);
    }
}
