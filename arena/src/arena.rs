//! The arena: one match between two humanoids, stepped at the control rate.
//!
//! Per physics step: the serve machine launches when the referee says so; the carriages follow
//! their bang-bang references; the ball's flight (drag, Magnus) is integrated by RK4 and handed to
//! rapier as the step's velocity, so rapier's collision detection, CCD and contact solver see the
//! right motion; after the step, rapier's contact pairs with a non-zero impulse become touches
//! for the referee; the table bounce follows [`BounceModel`]; joint velocity limits are enforced;
//! motion capture samples the ball.

use std::sync::Arc;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::ball::{BounceModel, FlightModel, V3};
use crate::config::{ArenaConfig, BaseMode};
use crate::error::ArenaError;
use crate::mocap::Mocap;
use crate::obs::{Action, BallObs, StepFlags, StepOutput};
use crate::referee::{RallyOutcome, Referee, Touch};
use crate::robot::RobotModel;
use crate::world::{BALL_PARK, Servo, Side, Surface, World};

/// The arena's version, recorded with every match: matches from different versions are never
/// compared or replayed against each other. A build with `enhanced-determinism` (cross-platform
/// bit-identical physics) says so in its version, so the league never mixes the two.
#[cfg(not(feature = "enhanced-determinism"))]
pub const ARENA_VERSION: &str = concat!("arena-", env!("CARGO_PKG_VERSION"), "+physics.2");
/// The arena's version (see the build without `enhanced-determinism`).
#[cfg(feature = "enhanced-determinism")]
pub const ARENA_VERSION: &str = concat!(
    "arena-",
    env!("CARGO_PKG_VERSION"),
    "+physics.2+enhanced-determinism"
);

/// Tolerance on joint targets beyond the URDF limits (rad): rounding slack only.
pub const JOINT_TARGET_SLACK_RAD: f32 = 1e-3;

/// Whether this build uses rapier's cross-platform `enhanced-determinism`.
pub const ENHANCED_DETERMINISM: bool = cfg!(feature = "enhanced-determinism");

#[derive(Debug, Clone, Copy, Default)]
struct AxisRef {
    pos: f64,
    vel: f64,
}

impl AxisRef {
    /// Time-optimal bang-bang toward `target` under speed and acceleration limits.
    fn advance(&mut self, target: f64, v_max: f64, a_max: f64, dt: f64) {
        let d = target - self.pos;
        let v_des = d.signum() * (2.0 * a_max * d.abs()).sqrt().min(v_max);
        self.vel += (v_des - self.vel).clamp(-a_max * dt, a_max * dt);
        self.pos += self.vel * dt;
        if (target - self.pos).abs() < 1e-5 && self.vel.abs() <= a_max * dt {
            self.pos = target;
            self.vel = 0.0;
        }
    }
}

/// The ball's true state (world frame, f64).
#[derive(Debug, Clone, Copy)]
struct BallState {
    p: V3,
    v: V3,
    w: V3,
    parked: bool,
}

/// Surfaces tracked for contact starts, indexed by [`surface_slot`].
const SLOTS: usize = 7;

/// The slot of each surface whose contacts with the ball the arena tracks (the index of a
/// step's `touching` and of `in_contact`); None for the others. The one mapping: a `match`, so
/// the arena step pays no search for it.
const fn surface_slot(s: Surface) -> Option<usize> {
    Some(match s {
        Surface::Table => 0,
        Surface::Net => 1,
        Surface::Floor => 2,
        Surface::Paddle(Side::A) => 3,
        Surface::Paddle(Side::B) => 4,
        Surface::Body(Side::A) => 5,
        Surface::Body(Side::B) => 6,
        Surface::TableSensor | Surface::Ball => return None,
    })
}

/// The table's slot.
const TABLE_SLOT: usize = match surface_slot(Surface::Table) {
    Some(slot) => slot,
    None => panic!("the table has a slot"),
};

/// The order in which contacts that start in the same physics step reach the referee: the
/// paddles, the bodies, the net, the table, the floor. The first that ends the rally decides
/// it; the order is fixed so a match replays identically.
const TOUCH_ORDER: [Surface; SLOTS] = [
    Surface::Paddle(Side::A),
    Surface::Paddle(Side::B),
    Surface::Body(Side::A),
    Surface::Body(Side::B),
    Surface::Net,
    Surface::Table,
    Surface::Floor,
];

/// Deterministic RNG streams of an arena: each one is a pure function of the seed.
mod stream {
    pub const NOISE: u64 = 1;
    pub const DELAY: u64 = 2;
    pub const SERVE: u64 = 3;
}

fn rng_for(seed: u64, stream: u64, index: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&stream.to_le_bytes());
    key[16..24].copy_from_slice(&index.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Where an arena's time goes, summed over the steps taken with profiling on
/// ([`Arena::set_profiling`]), in seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PhaseTimes {
    /// Rapier's pipeline step.
    pub rapier_s: f64,
    /// The arena's own forces and hooks: serve launch, ball flight, carriage references, servo
    /// rest points, the ball's velocity handed to rapier, limits after the step.
    pub forces_s: f64,
    /// Contacts to touches, the referee, the table sensor, paddle distances, ground truth.
    pub referee_s: f64,
    /// Motion capture: sampling, delay and delivery in each player's frame.
    pub mocap_s: f64,
    /// Validating actions, setting targets and writing observations.
    pub observe_s: f64,
}

impl PhaseTimes {
    /// The sum of the phases.
    pub fn total_s(&self) -> f64 {
        self.rapier_s + self.forces_s + self.referee_s + self.mocap_s + self.observe_s
    }
}

#[derive(Debug, Clone, Copy)]
enum Phase {
    Rapier,
    Forces,
    Referee,
    Mocap,
    Observe,
}

#[derive(Debug)]
struct Profiler {
    last: std::time::Instant,
    times: PhaseTimes,
}

impl Profiler {
    /// Charges the time since the last lap to `phase`.
    fn lap(&mut self, phase: Phase) {
        let now = std::time::Instant::now();
        let s = (now - self.last).as_secs_f64();
        self.last = now;
        let t = &mut self.times;
        *match phase {
            Phase::Rapier => &mut t.rapier_s,
            Phase::Forces => &mut t.forces_s,
            Phase::Referee => &mut t.referee_s,
            Phase::Mocap => &mut t.mocap_s,
            Phase::Observe => &mut t.observe_s,
        } += s;
    }
}

/// One table-tennis match.
#[derive(Debug)]
pub struct Arena {
    cfg: ArenaConfig,
    robot: Arc<RobotModel>,
    seed: u64,
    /// The rapier world (public so tools can read poses; mutate only through the arena).
    pub world: World,
    flight: FlightModel,
    bounce: BounceModel,
    ball: BallState,
    referee: Referee,
    mocap: Mocap,
    noise_rng: ChaCha8Rng,
    t_s: f64,
    step_index: u64,
    carriage_ref: [[AxisRef; 3]; 2],
    base_target: [[f64; 3]; 2],
    in_contact: [bool; SLOTS],
    table_contact_s: f64,
    on_table: [bool; 2],
    /// Per side: fallen and not yet stood back up (floating mode).
    fallen: [bool; 2],
    /// Per side: falls so far this match.
    falls: [u32; 2],
    /// Per side: each foot (left, right) on the floor after the last physics step.
    feet_on_floor: [[bool; 2]; 2],
    /// The robot's stance (robot order), where a fallen humanoid is stood back up.
    stance: Vec<f32>,
    /// Per side: a push on the pelvis under way (world-frame force, N) and when it ends (s).
    pushes: [Option<([f32; 3], f64)>; 2],
    last_sample: [Option<crate::mocap::MocapSample>; 2],
    output: StepOutput,
    config_hash: String,
    /// Each joint's PD law (robot order), for the spring servo.
    servos: Vec<Servo>,
    profiler: Option<Profiler>,
}

impl Arena {
    /// A new match. `seed` decides the serves, the noise and the delay; nothing else is random.
    pub fn new(cfg: ArenaConfig, seed: u64) -> Result<Self, ArenaError> {
        cfg.validate()?;
        let robot = Arc::new(RobotModel::load(&cfg.robot.name)?);
        Self::with_robot(cfg, robot, seed)
    }

    /// A new match with an already loaded robot (batches share one).
    pub fn with_robot(
        cfg: ArenaConfig,
        robot: Arc<RobotModel>,
        seed: u64,
    ) -> Result<Self, ArenaError> {
        cfg.validate()?;
        let world = World::build(&cfg, &robot)?;
        let n = robot.num_joints();
        let flight = FlightModel::from_config(&cfg.ball, cfg.physics.gravity_mps2);
        let bounce = BounceModel::table(&cfg.table, &cfg.ball);
        let mut delay_rng = rng_for(seed, stream::DELAY, 0);
        let mocap = Mocap::new(&cfg.mocap, &mut delay_rng);
        let referee = Referee::new(
            cfg.rules.clone(),
            if seed.is_multiple_of(2) {
                Side::A
            } else {
                Side::B
            },
            cfg.serve.first_delay_s,
            cfg.serve.interval_s,
        );
        let config_hash = cfg.hash();
        let park = [BALL_PARK.x as f64, BALL_PARK.y as f64, BALL_PARK.z as f64];
        let mut arena = Self {
            stance: robot.stance(),
            robot,
            seed,
            world,
            flight,
            bounce,
            ball: BallState {
                p: park,
                v: [0.0; 3],
                w: [0.0; 3],
                parked: true,
            },
            referee,
            mocap,
            noise_rng: rng_for(seed, stream::NOISE, 0),
            t_s: 0.0,
            step_index: 0,
            carriage_ref: [[AxisRef::default(); 3]; 2],
            base_target: [[0.0; 3]; 2],
            in_contact: [false; SLOTS],
            table_contact_s: 0.0,
            on_table: [false; 2],
            fallen: [false; 2],
            falls: [0; 2],
            feet_on_floor: [[false; 2]; 2],
            pushes: [None; 2],
            last_sample: [None; 2],
            output: {
                let mut o = StepOutput::with_capacity(n);
                o.truth.reserve_exact(cfg.physics.substeps as usize);
                o
            },
            config_hash,
            servos: Vec::new(),
            profiler: None,
            cfg,
        };
        arena.servos = arena
            .robot
            .joints
            .iter()
            .map(|j| Servo {
                kp: j.kp as f32,
                kd: j.kd as f32,
                effort: j.effort as f32,
            })
            .collect();
        let live = arena.robot.live_joints(&arena.cfg.robot);
        for o in &mut arena.output.obs {
            o.joint_live.clone_from(&live);
        }
        arena.write_observations();
        Ok(arena)
    }

    /// Restarts the match from scratch with a new seed (the world is rebuilt, so the state after
    /// `reset(s)` equals that of `Arena::new(cfg, s)`).
    pub fn reset(&mut self, seed: u64) -> Result<(), ArenaError> {
        *self = Self::with_robot(self.cfg.clone(), self.robot.clone(), seed)?;
        Ok(())
    }

    /// The config.
    pub fn config(&self) -> &ArenaConfig {
        &self.cfg
    }
    /// The robot both players drive.
    pub fn robot(&self) -> &Arc<RobotModel> {
        &self.robot
    }
    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Hash of the effective config (see [`ArenaConfig::hash`]).
    pub fn config_hash(&self) -> &str {
        &self.config_hash
    }
    /// Simulation time (s).
    pub fn time_s(&self) -> f64 {
        self.t_s
    }
    /// Physics steps taken.
    pub fn physics_steps(&self) -> u64 {
        self.step_index
    }
    /// Turns phase timing on (from now, counting from zero) or off.
    pub fn set_profiling(&mut self, on: bool) {
        self.profiler = on.then(|| Profiler {
            last: std::time::Instant::now(),
            times: PhaseTimes::default(),
        });
    }

    /// Time per phase since profiling was turned on (zero when it is off).
    pub fn phase_times(&self) -> PhaseTimes {
        self.profiler.as_ref().map(|p| p.times).unwrap_or_default()
    }

    fn lap(&mut self, phase: Phase) {
        if let Some(p) = &mut self.profiler {
            p.lap(phase);
        }
    }

    /// Simulated degrees of freedom per humanoid (carriage included; frozen joints excluded).
    pub fn live_dofs(&self) -> usize {
        self.world.humanoids[0].live_dofs
    }

    /// The latest output (observations of the initial state before the first step).
    pub fn output(&self) -> &StepOutput {
        &self.output
    }
    /// The referee (score, server, whose turn).
    pub fn referee(&self) -> &Referee {
        &self.referee
    }
    /// The ball's true position, velocity and spin (world frame) and whether it is parked.
    pub fn ball_truth(&self) -> ([f64; 3], [f64; 3], [f64; 3], bool) {
        (self.ball.p, self.ball.v, self.ball.w, self.ball.parked)
    }

    /// Puts the ball at a state of the caller's choosing (world frame), for scripted scenarios
    /// and physics tests. Ignored while the ball is not in play.
    pub fn set_ball_state(&mut self, p: [f64; 3], v: [f64; 3], w: [f64; 3]) {
        if self.ball.parked {
            return;
        }
        self.ball.p = p;
        self.ball.v = v;
        self.ball.w = w;
        let rb = &mut self.world.bodies[self.world.ball_body];
        rb.set_translation(Vector::new(p[0] as f32, p[1] as f32, p[2] as f32), true);
        rb.set_linvel(Vector::new(v[0] as f32, v[1] as f32, v[2] as f32), true);
        rb.set_angvel(Vector::new(w[0] as f32, w[1] as f32, w[2] as f32), true);
    }

    /// Pushes humanoid `side`'s pelvis with `force_n` (world frame, N) for the next
    /// `duration_s` seconds of simulation: a disturbance for balance tests and benchmarks
    /// (the iCub protocol of arXiv 1909.10403 is 150 N for 0.05 s). A push replaces one under
    /// way; non-finite values are ignored.
    pub fn push_pelvis(&mut self, side: Side, force_n: [f64; 3], duration_s: f64) {
        if force_n.iter().chain([&duration_s]).all(|v| v.is_finite()) && duration_s > 0.0 {
            self.pushes[side.index()] =
                Some((force_n.map(|f| f as f32), self.t_s + duration_s - 1e-9));
        }
    }

    /// Applies the pushes under way for the coming physics step, and ends those whose time
    /// is over.
    fn apply_pushes(&mut self) {
        for side in Side::BOTH {
            let i = side.index();
            let Some((f, until_s)) = self.pushes[i] else {
                continue;
            };
            let rb = &mut self.world.bodies[self.world.humanoids[i].base_body];
            rb.reset_forces(false);
            if self.t_s < until_s {
                rb.add_force(Vector::new(f[0], f[1], f[2]), true);
            } else {
                self.pushes[i] = None;
            }
        }
    }

    /// Checks an action without applying it.
    pub fn validate_action(&self, player: usize, a: &Action) -> Result<(), ArenaError> {
        let n = self.robot.num_joints();
        if a.joint_targets.len() != n {
            return Err(ArenaError::ActionShape {
                player,
                expected: n,
                got: a.joint_targets.len(),
            });
        }
        for (j, (&q, info)) in a.joint_targets.iter().zip(&self.robot.joints).enumerate() {
            if !q.is_finite() {
                return Err(ArenaError::ActionNotFinite {
                    player,
                    what: format!("joint_targets[{j}] ({})", info.name),
                    value: q,
                });
            }
            let (lo, hi) = (info.lower as f32, info.upper as f32);
            if q < lo - JOINT_TARGET_SLACK_RAD || q > hi + JOINT_TARGET_SLACK_RAD {
                return Err(ArenaError::ActionOutOfRange {
                    player,
                    what: format!("joint_targets[{j}] ({})", info.name),
                    value: q,
                    lo,
                    hi,
                });
            }
        }
        let rc = &self.cfg.robot;
        for (k, (name, range)) in [
            ("x", rc.carriage_x_m),
            ("y", rc.carriage_y_m),
            ("yaw", rc.carriage_yaw_rad),
        ]
        .into_iter()
        .enumerate()
        {
            let v = a.base_target[k];
            if !v.is_finite() {
                return Err(ArenaError::ActionNotFinite {
                    player,
                    what: format!("base_target.{name}"),
                    value: v,
                });
            }
            if (v as f64) < range[0] - 1e-6 || (v as f64) > range[1] + 1e-6 {
                return Err(ArenaError::ActionOutOfRange {
                    player,
                    what: format!("base_target.{name}"),
                    value: v,
                    lo: range[0] as f32,
                    hi: range[1] as f32,
                });
            }
        }
        Ok(())
    }

    /// One control step: applies both actions for `substeps` physics steps. Invalid actions are
    /// rejected before anything changes.
    pub fn step(&mut self, actions: &[Action; 2]) -> Result<&StepOutput, ArenaError> {
        self.step_probed(actions, &mut |_| {})
    }

    /// [`Arena::step`], calling `probe(true)` when the arena starts handing state to rapier (motor
    /// targets, the ball's velocity, the step itself) and `probe(false)` when it is done, so a
    /// caller can tell the arena's own work from rapier's (allocation counting, profiling).
    pub fn step_probed(
        &mut self,
        actions: &[Action; 2],
        probe: &mut dyn FnMut(bool),
    ) -> Result<&StepOutput, ArenaError> {
        if self.referee.is_over() {
            return Err(ArenaError::MatchOver);
        }
        if let Some(p) = &mut self.profiler {
            p.last = std::time::Instant::now();
        }
        for (p, a) in actions.iter().enumerate() {
            self.validate_action(p, a)?;
        }
        probe(true);
        self.apply_joint_targets(actions);
        probe(false);
        self.output.events.clear();
        self.output.rallies.clear();
        self.output.truth.clear();
        for m in &mut self.output.mocap {
            m.clear();
        }
        self.output.flags = [StepFlags {
            min_paddle_ball_dist_m: f32::INFINITY,
            ..StepFlags::default()
        }; 2];
        for _ in 0..self.cfg.physics.substeps {
            self.physics_step(probe);
            if self.referee.is_over() {
                break;
            }
        }
        self.lap(Phase::Observe);
        self.deliver_mocap();
        self.lap(Phase::Mocap);
        self.write_observations();
        self.lap(Phase::Observe);
        Ok(&self.output)
    }

    fn apply_joint_targets(&mut self, actions: &[Action; 2]) {
        for side in Side::BOTH {
            self.world.refresh_servo_inertia(side);
            let a = &actions[side.index()];
            for k in 0..3 {
                self.base_target[side.index()][k] = a.base_target[k] as f64;
            }
            for (k, info) in self.robot.joints.iter().enumerate() {
                let q = a.joint_targets[k].clamp(info.lower as f32, info.upper as f32);
                self.world
                    .set_joint_target(side, k, q, info.kp as f32, info.kd as f32);
            }
        }
    }

    fn launch_serve(&mut self, server: Side) {
        let s = &self.cfg.serve;
        let t = &self.cfg.table;
        let mut rng = rng_for(self.seed, stream::SERVE, self.referee.serve_index() as u64);
        let vx = rng.random_range(s.vx_mps[0]..=s.vx_mps[1]);
        let vy = rng.random_range(s.vy_mps[0]..=s.vy_mps[1]);
        let vz = rng.random_range(s.vz_mps[0]..=s.vz_mps[1]);
        let y0 = if s.launch_y_m > 0.0 {
            rng.random_range(-s.launch_y_m..=s.launch_y_m)
        } else {
            0.0
        };
        let mut spin = [0.0; 3];
        if s.spin_radps > 0.0 {
            for w in &mut spin {
                *w = rng.random_range(-s.spin_radps..=s.spin_radps);
            }
        }
        // TTRL's layout: the server at +x launching toward the receiver at -x, vy in that frame.
        // A serve from A is the same launch rotated by 180 degrees about z.
        let x0 = t.half_length_m() + s.launch_behind_end_m;
        let z0 = t.height_m + s.launch_height_m;
        let m = if server == Side::B { 1.0 } else { -1.0 };
        let p = [m * x0, m * y0, z0];
        let v = [-m * vx, m * vy, vz];
        let w = [m * spin[0], m * spin[1], spin[2]];
        self.ball.parked = false;
        self.set_ball_state(p, v, w);
        self.in_contact = [false; SLOTS];
        self.table_contact_s = 0.0;
    }

    fn park_ball(&mut self) {
        self.ball.parked = true;
        self.ball.p = [BALL_PARK.x as f64, BALL_PARK.y as f64, BALL_PARK.z as f64];
        self.ball.v = [0.0; 3];
        self.ball.w = [0.0; 3];
        let rb = &mut self.world.bodies[self.world.ball_body];
        rb.set_translation(BALL_PARK, true);
        rb.set_linvel(Vector::ZERO, true);
        rb.set_angvel(Vector::ZERO, true);
    }

    fn physics_step(&mut self, probe: &mut dyn FnMut(bool)) {
        self.lap(Phase::Observe);
        let dt = self.cfg.physics.dt_s;
        let t0 = self.t_s;
        let launched = self.poll_serve(t0, probe);
        let (p0, v0) = (self.ball.p, self.ball.v);
        let v1 = self.step_bodies(dt, probe);
        self.t_s = t0 + dt;
        self.step_index += 1;
        let t = self.t_s;
        let touching = self.ball_contacts();
        let p_after = self.settle_ball(&touching, v0, v1);
        // The half of a bounce is the side of the contact point.
        let table_side = Side::of_x(p_after[0]);
        let in_play = self.referee.in_play() && !launched;
        let mut ended = if in_play {
            self.referee_touches(&touching, table_side, dt, t)
        } else {
            None
        };
        self.in_contact = touching;
        if ended.is_none() {
            ended = self.humanoids_on_table(t);
        }
        if let Some(fall) = self.detect_falls(t) {
            ended.get_or_insert(fall);
        }
        self.measure_paddles();
        if ended.is_none() {
            ended = self
                .referee
                .poll_timeout(t, self.step_index, &mut self.output.events);
        }
        let visible = !self.ball.parked && !launched;
        self.lap(Phase::Referee);
        self.mocap
            .capture(t0, t, p0, self.ball.p, visible, &mut self.noise_rng);
        self.lap(Phase::Mocap);
        self.record_truth();
        if let Some(outcome) = ended {
            if self.output.rallies.len() < self.output.rallies.capacity() {
                self.output.rallies.push(outcome);
            }
            probe(true);
            self.park_ball();
            probe(false);
        }
        self.stand_fallen();
    }

    /// Floating mode: a humanoid any link of which other than its feet touches the floor, or
    /// whose pelvis is under the robot spec's `fall_pelvis_height_m`, has fallen. The referee
    /// records each fall once (during play the fallen side loses the rally); the outcome if a
    /// fall ended the rally. Also records which feet are on the floor, for the observations.
    fn detect_falls(&mut self, t: f64) -> Option<RallyOutcome> {
        if self.cfg.robot.base_mode != BaseMode::Floating {
            return None;
        }
        let contacts = self.world.floor_contacts();
        let fall_height = self.robot.spec.fall_pelvis_height_m as f32;
        let mut ended = None;
        for side in Side::BOTH {
            let i = side.index();
            self.feet_on_floor[i] = contacts[i].feet;
            if self.fallen[i] {
                continue;
            }
            if contacts[i].other_link || self.world.pelvis_height_m(side) < fall_height {
                self.fallen[i] = true;
                self.falls[i] += 1;
                self.output.flags[i].fell = true;
                let out = self.referee.touch(
                    Touch::Fall(side),
                    t,
                    self.step_index,
                    &mut self.output.events,
                );
                if ended.is_none() {
                    ended = out;
                }
            }
        }
        ended
    }

    /// Stands a fallen humanoid back in its stance where it started, once the ball is out of
    /// play (at once when its fall ended the rally), so it meets the next serve on its feet.
    fn stand_fallen(&mut self) {
        if self.referee.in_play() {
            return;
        }
        for side in Side::BOTH {
            if std::mem::take(&mut self.fallen[side.index()]) {
                self.world.stand_up(side, &self.stance);
            }
        }
    }

    /// Launches a serve if the referee calls for one at `t0`; whether it did.
    fn poll_serve(&mut self, t0: f64, probe: &mut dyn FnMut(bool)) -> bool {
        let Some(server) = self
            .referee
            .poll_launch(t0, self.step_index, &mut self.output.events)
        else {
            return false;
        };
        probe(true);
        self.launch_serve(server);
        probe(false);
        true
    }

    /// One step of the bodies: the ball's RK4 flight handed to rapier as the chord velocity,
    /// the carriages and joint servos driven, rapier's step, the servo corrections and joint
    /// limits. Returns the ball's RK4 velocity at the step's end (what it keeps if nothing
    /// touched it).
    fn step_bodies(&mut self, dt: f64, probe: &mut dyn FnMut(bool)) -> V3 {
        let p0 = self.ball.p;
        let v0 = self.ball.v;
        let (p1, v1) = if self.ball.parked {
            (p0, [0.0; 3])
        } else {
            self.flight.rk4(p0, v0, self.ball.w, dt)
        };
        // From here to the end of rapier's step, every call is into rapier (body and joint
        // writes, then the step itself).
        probe(true);
        self.apply_pushes();
        self.drive_carriages(dt);
        for side in Side::BOTH {
            self.world.drive_joint_springs(side, &self.servos);
        }
        {
            let rb = &mut self.world.bodies[self.world.ball_body];
            let chord = [
                (p1[0] - p0[0]) / dt,
                (p1[1] - p0[1]) / dt,
                (p1[2] - p0[2]) / dt,
            ];
            rb.set_linvel(
                Vector::new(chord[0] as f32, chord[1] as f32, chord[2] as f32),
                false,
            );
            let w = self.ball.w;
            rb.set_angvel(Vector::new(w[0] as f32, w[1] as f32, w[2] as f32), false);
        }

        self.lap(Phase::Forces);
        self.world.step_physics();
        self.lap(Phase::Rapier);
        for side in Side::BOTH {
            self.world.correct_servo_forces(side, &self.servos);
            self.world.enforce_limits(side, &self.robot.joints);
        }
        probe(false);
        self.lap(Phase::Forces);
        v1
    }

    /// The ball's contacts with a non-zero impulse this step, by slot.
    fn ball_contacts(&self) -> [bool; SLOTS] {
        let mut touching = [false; SLOTS];
        let ball_c = self.world.ball_collider;
        for pair in self.world.narrow_phase.contact_pairs_with(ball_c) {
            if pair.total_impulse_magnitude() <= 0.0 {
                continue;
            }
            let other = if pair.collider1 == ball_c {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(co) = self.world.colliders.get(other) else {
                continue;
            };
            if let Some(slot) = Surface::from_code(co.user_data).and_then(surface_slot) {
                touching[slot] = true;
            }
        }
        touching
    }

    /// The ball's state after the step: rapier's where it touched something (the table's
    /// first step of contact replaced by the bounce model applied to `v0`, the velocity before
    /// the step), the RK4 flight's `v1` otherwise. Returns the ball body's position.
    fn settle_ball(&mut self, touching: &[bool; SLOTS], v0: V3, v1: V3) -> V3 {
        let rb = &self.world.bodies[self.world.ball_body];
        let pos = rb.translation();
        let p_after = [pos.x as f64, pos.y as f64, pos.z as f64];
        if !self.ball.parked {
            if touching.iter().any(|&b| b) {
                let lv = rb.linvel();
                let av = rb.angvel();
                self.ball.v = [lv.x as f64, lv.y as f64, lv.z as f64];
                self.ball.w = [av.x as f64, av.y as f64, av.z as f64];
                if touching[TABLE_SLOT] && !self.in_contact[TABLE_SLOT] {
                    let (v, w) = self.bounce.apply(v0, self.ball.w);
                    self.ball.v = v;
                    self.ball.w = w;
                }
            } else {
                self.ball.v = v1;
            }
            self.ball.p = p_after;
        }
        p_after
    }

    /// Contacts that started this step become touches for the referee, in [`TOUCH_ORDER`]
    /// (a ball resting on the table for `rules.rolling_as_bounce_s` counts as a bounce too);
    /// the outcome if one ended the rally.
    fn referee_touches(
        &mut self,
        touching: &[bool; SLOTS],
        table_side: Side,
        dt: f64,
        t: f64,
    ) -> Option<RallyOutcome> {
        if touching[TABLE_SLOT] {
            self.table_contact_s += dt;
        } else {
            self.table_contact_s = 0.0;
        }
        let rolling = self.table_contact_s >= self.cfg.rules.rolling_as_bounce_s;
        for surface in TOUCH_ORDER {
            let slot = surface_slot(surface).expect("every touch surface has a slot");
            let started = touching[slot] && !self.in_contact[slot];
            let touch = match surface {
                Surface::Table if started || rolling => {
                    if rolling {
                        self.table_contact_s = 0.0;
                    }
                    Touch::Table(table_side)
                }
                Surface::Net if started => Touch::Net,
                Surface::Floor if started => Touch::Floor,
                Surface::Paddle(p) if started => Touch::Paddle(p),
                Surface::Body(p) if started => Touch::Body(p),
                _ => continue,
            };
            if let Touch::Paddle(p) = touch {
                self.output.flags[p.index()].contact = true;
            }
            let n_before = self.output.events.len();
            let out = self
                .referee
                .touch(touch, t, self.step_index, &mut self.output.events);
            self.mark_valid_returns(n_before);
            if out.is_some() {
                return out;
            }
        }
        None
    }

    /// A humanoid that starts touching the table's sensor while the ball is in play; the
    /// outcome if that ended the rally.
    fn humanoids_on_table(&mut self, t: f64) -> Option<RallyOutcome> {
        let mut on_table = [false; 2];
        for (c1, c2, hit) in self
            .world
            .narrow_phase
            .intersection_pairs_with(self.world.table_sensor)
        {
            if !hit {
                continue;
            }
            let other = if c1 == self.world.table_sensor {
                c2
            } else {
                c1
            };
            if let Some(Surface::Body(p)) = self
                .world
                .colliders
                .get(other)
                .and_then(|c| Surface::from_code(c.user_data))
            {
                on_table[p.index()] = true;
            }
        }
        let mut ended = None;
        for side in Side::BOTH {
            let i = side.index();
            if on_table[i] && !self.on_table[i] && self.referee.in_play() && ended.is_none() {
                ended = self.referee.touch(
                    Touch::HumanoidOnTable(side),
                    t,
                    self.step_index,
                    &mut self.output.events,
                );
            }
        }
        self.on_table = on_table;
        ended
    }

    /// Each paddle's distance to the ball (hit@tau), and the serve receiver's closest approach.
    fn measure_paddles(&mut self) {
        for side in Side::BOTH {
            let d = self.paddle_ball_distance(side);
            let f = &mut self.output.flags[side.index()];
            f.paddle_ball_dist_m = d;
            f.min_paddle_ball_dist_m = f.min_paddle_ball_dist_m.min(d);
            if self.referee.receiving_serve() && side == self.referee.striker() {
                self.referee.observe_receiver_distance(d);
            }
        }
    }

    fn record_truth(&mut self) {
        if self.output.truth.len() == self.output.truth.capacity() {
            return;
        }
        let mut paddle = [[[0.0f32; 3]; 3]; 2];
        for side in Side::BOTH {
            let (pose, v, _) = self.world.humanoids[side.index()].blade_state(&self.world.bodies);
            paddle[side.index()] = [
                pose.translation.to_array(),
                (pose.rotation * Vector::X).to_array(),
                v.to_array(),
            ];
        }
        self.output.truth.push(crate::obs::TruthSample {
            step: self.step_index,
            t_s: self.t_s,
            ball: [self.ball.p, self.ball.v, self.ball.w],
            parked: self.ball.parked,
            paddle,
        });
    }

    fn mark_valid_returns(&mut self, from: usize) {
        for e in &self.output.events[from..] {
            if let crate::referee::EventKind::ValidReturn { player } = e.kind {
                self.output.flags[player.index()].valid_return = true;
            }
        }
    }

    fn drive_carriages(&mut self, dt: f64) {
        if self.cfg.robot.base_mode != BaseMode::Carriage {
            return;
        }
        let rc = &self.cfg.robot;
        let limits = [
            (rc.carriage_speed_mps_max, rc.carriage_accel_mps2_max),
            (rc.carriage_speed_mps_max, rc.carriage_accel_mps2_max),
            (
                rc.carriage_yaw_rate_radps_max,
                rc.carriage_yaw_accel_radps2_max,
            ),
        ];
        for side in Side::BOTH {
            let i = side.index();
            if self.world.humanoids[i].carriage.is_none() {
                continue;
            }
            for (k, &(v_max, a_max)) in limits.iter().enumerate() {
                self.carriage_ref[i][k].advance(self.base_target[i][k], v_max, a_max, dt);
            }
            let refs = self.carriage_ref[i];
            self.world
                .drive_carriage(side, refs.map(|r| r.pos as f32), refs.map(|r| r.vel as f32));
        }
    }

    /// Ball surface to blade distance (m, 0 when touching): the blade is a disc of the robot's
    /// paddle radius and half thickness, normal along the paddle link's +x.
    pub fn paddle_ball_distance(&self, side: Side) -> f32 {
        if self.ball.parked {
            return f32::INFINITY;
        }
        let h = &self.world.humanoids[side.index()];
        let pose = h.blade_pose(&self.world.bodies);
        let b = self.world.bodies[self.world.ball_body].translation();
        let local = pose.inverse_transform_point(b);
        let spec = &self.robot.spec;
        let radial = (local.y * local.y + local.z * local.z).sqrt();
        let dr = (radial - spec.paddle_radius_m as f32).max(0.0);
        let dx = (local.x.abs() - spec.paddle_half_thickness_m as f32).max(0.0);
        ((dr * dr + dx * dx).sqrt() - self.cfg.ball.radius_m as f32).max(0.0)
    }

    fn deliver_mocap(&mut self) {
        // Deliver into A's buffer, then copy to B's, transforming each into its own frame.
        let t = self.t_s;
        let [a, b] = &mut self.output.mocap;
        self.mocap.deliver(t, a);
        b.extend_from_slice(a);
        for side in Side::BOTH {
            let frame_inv = self.world.humanoids[side.index()].frame.inverse();
            for s in &mut self.output.mocap[side.index()] {
                let p = frame_inv.transform_point(Vector::new(s.pos[0], s.pos[1], s.pos[2]));
                s.pos = [p.x, p.y, p.z];
            }
            if let Some(last) = self.output.mocap[side.index()].last() {
                self.last_sample[side.index()] = Some(*last);
            }
        }
        if self.ball.parked {
            self.last_sample = [None; 2];
        }
    }

    fn write_observations(&mut self) {
        let t = self.t_s;
        let in_play = self.referee.in_play();
        let server = self.referee.server();
        for side in Side::BOTH {
            let i = side.index();
            let h = &self.world.humanoids[i];
            let inv = h.frame.inverse();
            let mb = &self.world.multibody_joints[h.multibody];
            let gv = mb.generalized_velocity();
            let o = &mut self.output.obs[i];
            o.t_s = t;
            o.joint_pos.clear();
            o.joint_vel.clear();
            for k in 0..h.joints.len() {
                let (q, qd) = self.world.joint_state(side, k);
                o.joint_pos.push(q);
                o.joint_vel.push(qd);
            }
            let base = &self.world.bodies[h.base_body];
            let bp = inv * *base.position();
            o.base_pos = bp.translation.to_array();
            o.base_quat = bp.rotation.to_array();
            o.base_lin_vel = (inv.rotation * base.linvel()).to_array();
            o.base_ang_vel = (inv.rotation * base.angvel()).to_array();
            o.gravity_base =
                (base.position().rotation.inverse() * Vector::new(0.0, 0.0, -1.0)).to_array();
            if let Some((link_id, dof)) = h.carriage {
                let c = mb
                    .link(link_id)
                    .map(|l| l.joint().coords())
                    .unwrap_or_default();
                o.carriage = [c[0], c[1], c[5]];
                let v = |k: usize| gv.get(dof + k).copied().unwrap_or(0.0);
                o.carriage_vel = [v(0), v(1), v(2)];
            }
            let (blade, blade_v, blade_w) = h.blade_state(&self.world.bodies);
            let pp = inv * blade;
            o.paddle_pos = pp.translation.to_array();
            o.paddle_quat = pp.rotation.to_array();
            o.paddle_normal = (pp.rotation * Vector::X).to_array();
            o.paddle_lin_vel = (inv.rotation * blade_v).to_array();
            o.paddle_ang_vel = (inv.rotation * blade_w).to_array();
            o.ball = match self.last_sample[i] {
                Some(s) => BallObs {
                    pos: s.pos,
                    t_capture_s: s.t_s,
                    age_s: (t - s.t_s) as f32,
                    visible: true,
                },
                None => BallObs::default(),
            };
            o.serving = server == side;
            o.in_play = in_play;
            o.foot_contact = self.feet_on_floor[i];
            o.falls = self.falls[i];
        }
        self.output.score = self.referee.score();
        self.output.done = self.referee.is_over();
    }

    /// The humanoids' link names in [`Arena::link_poses`]'s order, each with the index of its
    /// parent link there (None for the root): the skeleton a viewer draws.
    pub fn link_tree(&self) -> (Vec<String>, Vec<Option<usize>>) {
        let names: Vec<String> = self
            .link_poses(Side::A)
            .map(|(n, _)| n.to_string())
            .collect();
        let joints = &self.robot().urdf.joints;
        let parents = names
            .iter()
            .map(|n| {
                joints
                    .iter()
                    .find(|j| &j.child.link == n)
                    .and_then(|j| names.iter().position(|m| *m == j.parent.link))
            })
            .collect();
        (names, parents)
    }

    /// One humanoid's collision shapes, each in the frame of the link it is drawn with (the
    /// first link, in [`Arena::link_poses`]'s order, on the shape's body): what a 3D viewer
    /// draws, with each link's pose per frame.
    pub fn link_shapes(&self, side: Side) -> Vec<LinkShape> {
        let h = &self.world.humanoids[side.index()];
        let mut seen = Vec::new();
        let mut out = Vec::new();
        for (i, l) in h.links.iter().enumerate() {
            if seen.contains(&l.body) {
                continue;
            }
            seen.push(l.body);
            for &c in self.world.bodies[l.body].colliders() {
                let co = &self.world.colliders[c];
                let Some(shape) = ShapeKind::of(co.shape()) else {
                    continue;
                };
                let in_body = co.position_wrt_parent().copied().unwrap_or_default();
                out.push(LinkShape {
                    link: i,
                    local: l.offset.inverse() * in_body,
                    shape,
                });
            }
        }
        out
    }

    /// Every link's world pose of one humanoid, in the robot's link order (for export/render).
    pub fn link_poses(&self, side: Side) -> impl Iterator<Item = (&str, Pose)> + '_ {
        let h = &self.world.humanoids[side.index()];
        h.links.iter().map(|l| {
            (
                l.name.as_str(),
                *self.world.bodies[l.body].position() * l.offset,
            )
        })
    }
}

/// A primitive collision shape, in its own frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeKind {
    /// A sphere about the origin.
    Ball {
        /// Radius.
        radius_m: f32,
    },
    /// A box about the origin.
    Cuboid {
        /// Half extents along x, y, z.
        half_extents_m: [f32; 3],
    },
    /// A capsule around the segment from `a_m` to `b_m`.
    Capsule {
        /// One end of the axis.
        a_m: [f32; 3],
        /// The other end.
        b_m: [f32; 3],
        /// Radius.
        radius_m: f32,
    },
    /// A cylinder along y about the origin.
    Cylinder {
        /// Half its length.
        half_height_m: f32,
        /// Radius.
        radius_m: f32,
    },
}

impl ShapeKind {
    /// The primitive a collider's shape is, or None for other shapes (meshes, compounds).
    fn of(shape: &dyn rapier3d::geometry::Shape) -> Option<Self> {
        use rapier3d::geometry::TypedShape;
        Some(match shape.as_typed_shape() {
            TypedShape::Ball(b) => Self::Ball { radius_m: b.radius },
            TypedShape::Cuboid(c) => Self::Cuboid {
                half_extents_m: c.half_extents.to_array(),
            },
            TypedShape::Capsule(c) => Self::Capsule {
                a_m: c.segment.a.to_array(),
                b_m: c.segment.b.to_array(),
                radius_m: c.radius,
            },
            TypedShape::Cylinder(c) => Self::Cylinder {
                half_height_m: c.half_height,
                radius_m: c.radius,
            },
            _ => return None,
        })
    }
}

/// A collision shape of a humanoid's link ([`Arena::link_shapes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkShape {
    /// The link it moves with (index in [`Arena::link_poses`]'s order).
    pub link: usize,
    /// The shape's frame in the link's frame.
    pub local: Pose,
    /// The shape.
    pub shape: ShapeKind,
}
