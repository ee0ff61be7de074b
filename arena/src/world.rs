//! The rapier world: table, net, floor, ball and two humanoids, built the same way for the arena
//! and for the bare-physics benchmark.
//!
//! Collision filtering (rapier interaction groups): the ball meets everything; a humanoid's links
//! meet only the ball, the table sensor and (floating mode) the floor; humanoids never touch each
//! other or themselves. The table is a thin slab with a sensor volume around it that detects a
//! humanoid touching it.

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

use crate::config::{ArenaConfig, BaseMode, JointServo};
use crate::error::ArenaError;
use crate::freeze::MergedUrdf;
use crate::robot::RobotModel;

/// A player's side of the table: A plays at x < 0 facing +x, B at x > 0 facing -x.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Side {
    /// x < 0.
    A,
    /// x > 0.
    B,
}

impl Side {
    /// Both sides, in player-index order.
    pub const BOTH: [Side; 2] = [Side::A, Side::B];
    /// 0 for A, 1 for B.
    pub fn index(self) -> usize {
        match self {
            Side::A => 0,
            Side::B => 1,
        }
    }
    /// The other side.
    pub fn other(self) -> Side {
        match self {
            Side::A => Side::B,
            Side::B => Side::A,
        }
    }
    /// From a player index.
    pub fn from_index(i: usize) -> Side {
        if i == 0 { Side::A } else { Side::B }
    }
    /// +1 for A (faces +x), -1 for B: multiplies world x and y to get own-frame x and y.
    pub fn sign(self) -> f32 {
        match self {
            Side::A => 1.0,
            Side::B => -1.0,
        }
    }
    /// The side of the table a world x coordinate lies on.
    pub fn of_x(x: f64) -> Side {
        if x < 0.0 { Side::A } else { Side::B }
    }
}

/// What the ball touched, decoded from a collider's user data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The playing surface (which half is decided from the contact point).
    Table,
    /// The net.
    Net,
    /// The floor.
    Floor,
    /// A player's paddle blade.
    Paddle(Side),
    /// Any other link of a player's humanoid.
    Body(Side),
    /// The table's sensor volume (only humanoids meet it).
    TableSensor,
    /// The ball itself.
    Ball,
}

impl Surface {
    fn code(self) -> u128 {
        match self {
            Surface::Table => 1,
            Surface::Net => 2,
            Surface::Floor => 3,
            Surface::Paddle(Side::A) => 4,
            Surface::Paddle(Side::B) => 5,
            Surface::Body(Side::A) => 6,
            Surface::Body(Side::B) => 7,
            Surface::TableSensor => 8,
            Surface::Ball => 9,
        }
    }
    /// Decodes a collider's user data.
    pub fn from_code(code: u128) -> Option<Surface> {
        Some(match code {
            1 => Surface::Table,
            2 => Surface::Net,
            3 => Surface::Floor,
            4 => Surface::Paddle(Side::A),
            5 => Surface::Paddle(Side::B),
            6 => Surface::Body(Side::A),
            7 => Surface::Body(Side::B),
            8 => Surface::TableSensor,
            9 => Surface::Ball,
            _ => return None,
        })
    }
}

const G_BALL: Group = Group::GROUP_1;
const G_TABLE: Group = Group::GROUP_2;
const G_NET: Group = Group::GROUP_3;
const G_FLOOR: Group = Group::GROUP_4;
const G_PADDLE: Group = Group::GROUP_5;
const G_BODY_A: Group = Group::GROUP_6;
const G_BODY_B: Group = Group::GROUP_7;
const G_SENSOR: Group = Group::GROUP_8;

fn groups(memberships: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(memberships, filter, InteractionTestMode::And)
}

/// Carriage axes in the multibody joint's coordinate layout.
pub const CARRIAGE_AXES: [JointAxis; 3] = [JointAxis::LinX, JointAxis::LinY, JointAxis::AngZ];

/// Where an actuated joint lives.
#[derive(Debug, Clone, Copy)]
pub enum JointRef {
    /// A simulated joint of the humanoid's multibody (reduced coordinates).
    Live {
        /// The child link's id in the humanoid's multibody.
        link: usize,
        /// The joint's generalized-coordinate index.
        dof: usize,
        /// Rapier's own damping of that coordinate (N m s/rad), under the servo's.
        damping0: f32,
    },
    /// A joint held at a fixed angle (carriage mode's `frozen_joints`): its child link is merged
    /// into its parent body (see [`crate::freeze`]); targets for it are accepted and ignored.
    Frozen {
        /// The angle it is held at (rad): the stance.
        angle: f32,
    },
}

/// One URDF link of a humanoid: the rapier body that carries it and where on that body it sits
/// (identity for a simulated link, the merged pose for a frozen or welded one).
#[derive(Debug, Clone)]
pub struct LinkRef {
    /// URDF link name.
    pub name: String,
    /// The body carrying it.
    pub body: RigidBodyHandle,
    /// The link's frame in that body's frame.
    pub offset: Pose,
}

/// Handles of one humanoid.
#[derive(Debug, Clone)]
pub struct Humanoid {
    /// Its side.
    pub side: Side,
    /// The multibody holding every simulated link (anchor, carriage, pelvis, live joints).
    pub multibody: MultibodyIndex,
    /// Per actuated joint (robot order): where its state and servo live.
    pub joints: Vec<JointRef>,
    /// Per actuated joint: the current position target (rad), for the spring servo.
    pub targets: Vec<f32>,
    /// The carriage joint's link id and first dof (x, y, yaw follow), in carriage mode.
    pub carriage: Option<(usize, usize)>,
    /// The pelvis body.
    pub base_body: RigidBodyHandle,
    /// The body carrying the paddle blade (the paddle link's host after merging).
    pub paddle_body: RigidBodyHandle,
    /// The paddle link's frame (the blade: centre at the origin, face normal +x) in
    /// `paddle_body`'s frame.
    pub paddle_offset: Pose,
    /// The paddle blade collider.
    pub paddle_collider: ColliderHandle,
    /// Every URDF link, in URDF link order.
    pub links: Vec<LinkRef>,
    /// Simulated degrees of freedom of the multibody (carriage included).
    pub live_dofs: usize,
    /// Carriage ranges (x m, y m, yaw rad), kept by [`World::enforce_limits`] under the spring
    /// servo.
    pub carriage_range: [[f32; 2]; 3],
    /// Rapier's own damping of the carriage coordinates, under the servo's.
    pub carriage_damping0: [f32; 3],
    /// Per multibody coordinate: the inverse inertia with every other coordinate free
    /// (`diag(M^-1)`), refreshed by [`World::refresh_servo_inertia`]; the spring servo's effort
    /// cap predicts its force with it.
    pub inv_inertia: Vec<f32>,
    /// Per multibody coordinate: the spring servo's memory of the last step.
    pub servo_memory: Vec<ServoMemory>,
    /// Whether rapier has stepped this humanoid (its factorised mass matrix exists).
    pub stepped: bool,
    /// Scratch for a column of the inverse mass matrix (one entry per coordinate).
    pub impulse_response: rapier3d::math::DVector,
    /// World pose of the player's own frame (the carriage anchor at floor level).
    pub frame: Pose,
}

impl Humanoid {
    /// The blade's world pose (centre, normal along +x).
    pub fn blade_pose(&self, bodies: &RigidBodySet) -> Pose {
        *bodies[self.paddle_body].position() * self.paddle_offset
    }

    /// The blade's pose and the world velocity of its centre (m/s) and angular velocity (rad/s).
    pub fn blade_state(&self, bodies: &RigidBodySet) -> (Pose, Vector, Vector) {
        let b = &bodies[self.paddle_body];
        let pose = *b.position() * self.paddle_offset;
        (pose, b.velocity_at_point(pose.translation), b.angvel())
    }
}

/// The whole rapier state plus the handles the arena needs.
pub struct World {
    /// Gravity vector.
    pub gravity: Vector,
    /// Integration parameters (see [`World::build`] for the tuned values).
    pub params: IntegrationParameters,
    /// Pipeline.
    pub pipeline: PhysicsPipeline,
    /// Islands.
    pub islands: IslandManager,
    /// Broad phase.
    pub broad_phase: BroadPhaseBvh,
    /// Narrow phase.
    pub narrow_phase: NarrowPhase,
    /// Bodies.
    pub bodies: RigidBodySet,
    /// Colliders.
    pub colliders: ColliderSet,
    /// Impulse joints (unused, required by the pipeline).
    pub impulse_joints: ImpulseJointSet,
    /// How joints and carriage are servoed.
    pub servo: JointServo,
    /// Multibody joints (the humanoids).
    pub multibody_joints: MultibodyJointSet,
    /// Soft bodies (unused, required by the pipeline).
    pub soft_bodies: SoftBodySet,
    /// CCD solver.
    pub ccd: CCDSolver,
    /// The ball body.
    pub ball_body: RigidBodyHandle,
    /// The ball collider.
    pub ball_collider: ColliderHandle,
    /// The table-touch sensor.
    pub table_sensor: ColliderHandle,
    /// The two humanoids, A then B.
    pub humanoids: [Humanoid; 2],
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("bodies", &self.bodies.len())
            .field("colliders", &self.colliders.len())
            .finish()
    }
}

/// Thickness of the table's slab collider (m): its top face is the playing surface.
pub const TABLE_SLAB_M: f32 = 0.015;

/// Rapier friction of the table collider. 0: on the ball's first step of contact the arena
/// replaces its velocity and spin by its own bounce model (`ball::BounceModel`, with
/// `TableConfig::bounce_friction`), so rapier's friction must not act on it too.
pub const TABLE_FRICTION: f32 = 0.0;

/// Rapier friction of the net collider: the net grips a ball that touches it (the combine rule
/// takes the larger coefficient; the ball's is 0).
pub const NET_FRICTION: f32 = 1.0;

/// Rapier friction of the floor, on which the humanoids stand in floating-base mode.
pub const FLOOR_FRICTION: f32 = 0.9;

/// Rapier's integration parameters for a config. Its defaults are sized for game objects; a
/// 20 mm ball needs tighter tolerances: 0.5 mm slop (default 5 mm: a quarter of the ball's
/// radius), 1 cm speculative margin, and no contact recycling (its 5 cm drift threshold is
/// larger than the ball).
fn integration_params(cfg: &ArenaConfig) -> IntegrationParameters {
    let mut params = IntegrationParameters {
        dt: cfg.physics.dt_s as f32,
        num_solver_iterations: cfg.physics.solver_iterations as usize,
        ..IntegrationParameters::default()
    };
    params.normalized_allowed_linear_error = 0.0005;
    params.normalized_prediction_distance = 0.01;
    params.contact_recycling = false;
    params.max_ccd_substeps = 1;
    params
}

/// Inserts the fixed bodies: the table (and its sensor), the net and the floor; the sensor's
/// handle.
fn insert_fixed(
    cfg: &ArenaConfig,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> ColliderHandle {
    let t = &cfg.table;
    let (hl, hw, h) = (
        t.half_length_m() as f32,
        t.half_width_m() as f32,
        t.height_m as f32,
    );
    let slab = TABLE_SLAB_M;
    let table_body =
        bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, h - slab)));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(hl, hw, slab)
            .restitution(t.bounce_restitution as f32)
            .restitution_combine_rule(CoefficientCombineRule::Max)
            .friction(TABLE_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .collision_groups(groups(G_TABLE, G_BALL))
            .user_data(Surface::Table.code()),
        table_body,
        bodies,
    );
    // The sensor: the slab grown by 2 cm all round; humanoid links inside it touch the table.
    let table_sensor = colliders.insert_with_parent(
        ColliderBuilder::cuboid(hl + 0.02, hw + 0.02, slab + 0.02)
            .sensor(true)
            .collision_groups(groups(G_SENSOR, G_BODY_A | G_BODY_B))
            .user_data(Surface::TableSensor.code()),
        table_body,
        bodies,
    );
    let net_half_len = (t.half_width_m() + t.net_overhang_m) as f32;
    let net_half_h = t.net_height_m as f32 / 2.0;
    let net_body =
        bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, h + net_half_h)));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(0.002, net_half_len, net_half_h)
            .restitution(t.net_restitution as f32)
            .restitution_combine_rule(CoefficientCombineRule::Min)
            .friction(NET_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Max)
            .collision_groups(groups(G_NET, G_BALL))
            .user_data(Surface::Net.code()),
        net_body,
        bodies,
    );
    let floating = cfg.robot.base_mode == BaseMode::Floating;
    let floor_filter = if floating {
        G_BALL | G_BODY_A | G_BODY_B
    } else {
        G_BALL
    };
    let floor_body =
        bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(20.0, 20.0, 0.05)
            .restitution(t.floor_restitution as f32)
            .friction(FLOOR_FRICTION)
            .collision_groups(groups(G_FLOOR, floor_filter))
            .user_data(Surface::Floor.code()),
        floor_body,
        bodies,
    );

    table_sensor
}

/// Inserts the ball, parked; its body and collider.
fn insert_ball(
    cfg: &ArenaConfig,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> (RigidBodyHandle, ColliderHandle) {
    let b = &cfg.ball;
    // The ball: a thin shell (I = 2/3 m r^2), CCD on (the ball only: two CCD bodies do not
    // sweep each other), gravity applied by the arena's own integrator, never sleeping.
    let r = b.radius_m as f32;
    let m = b.mass_kg as f32;
    let shell_inertia = 2.0 / 3.0 * m * r * r;
    let ball_body = bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(BALL_PARK)
            .gravity_scale(0.0)
            .ccd_enabled(true)
            .can_sleep(false)
            .additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                m,
                Vector::splat(shell_inertia),
            )),
    );
    let ball_collider = colliders.insert_with_parent(
        ColliderBuilder::ball(r)
            .density(0.0)
            .restitution(0.0)
            .restitution_combine_rule(CoefficientCombineRule::Max)
            .friction(0.0)
            .friction_combine_rule(CoefficientCombineRule::Max)
            .collision_groups(groups(
                G_BALL,
                G_TABLE | G_NET | G_FLOOR | G_PADDLE | G_BODY_A | G_BODY_B,
            ))
            .user_data(Surface::Ball.code()),
        ball_body,
        bodies,
    );

    (ball_body, ball_collider)
}

/// Where the ball waits between rallies: high above the floor, far from everything.
pub const BALL_PARK: Vector = Vector::new(0.0, 3.0, 4.0);

impl World {
    /// Builds the world for a config and robot. Deterministic: insertion order is fixed (the
    /// table, its sensor, the net, the floor, the ball, then the humanoids A and B).
    pub fn build(cfg: &ArenaConfig, robot: &RobotModel) -> Result<World, ArenaError> {
        let params = integration_params(cfg);
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut multibody_joints = MultibodyJointSet::new();
        let impulse_joints = ImpulseJointSet::new();
        let table_sensor = insert_fixed(cfg, &mut bodies, &mut colliders);
        let (ball_body, ball_collider) = insert_ball(cfg, &mut bodies, &mut colliders);
        let mut humanoids = Vec::with_capacity(2);
        for side in Side::BOTH {
            humanoids.push(insert_humanoid(
                cfg,
                robot,
                side,
                &mut bodies,
                &mut colliders,
                &mut multibody_joints,
            )?);
        }
        let humanoids: [Humanoid; 2] = humanoids
            .try_into()
            .unwrap_or_else(|_| unreachable!("two sides"));

        Ok(World {
            gravity: Vector::new(0.0, 0.0, -cfg.physics.gravity_mps2 as f32),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints,
            servo: cfg.physics.joint_servo,
            multibody_joints,
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            ball_body,
            ball_collider,
            table_sensor,
            humanoids,
        })
    }

    /// One rapier step, nothing else.
    pub fn step_physics(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

/// The effort-capped PD law of one servo axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    /// Stiffness (N m/rad or N/m).
    pub kp: f32,
    /// Damping (N m s/rad or N s/m).
    pub kd: f32,
    /// Force or torque cap (N m or N).
    pub effort: f32,
}

/// A spring command for one axis: stiffness, rest point and the damping to add to rapier's own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringCommand {
    /// Spring stiffness (N m/rad or N/m).
    pub stiffness: f32,
    /// Spring rest point (rad or m).
    pub rest: f32,
    /// Damping on top of the axis's base damping (N m s/rad or N s/m).
    pub damping: f32,
}

/// What a spring-servoed axis did last step, to estimate the acceleration that the rest of the
/// body gives it (`Servo::spring_command`'s `a_free`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoMemory {
    /// Position (rad or m) and velocity at the start of the last step.
    pub q: f32,
    /// Velocity at the start of the last step.
    pub qd: f32,
    /// The spring command of the last step; `None` before the first.
    pub cmd: Option<SpringCommand>,
    /// The velocity rapier's step reached, before the arena's corrections, limits and caps
    /// (which are no force of the body's); `None` if not recorded.
    pub qd_reached: Option<f32>,
}

impl ServoMemory {
    /// The acceleration the rest of the body gave this axis last step, given the velocity `qd`
    /// it reached: the observed one less what the servo's own force explains. Then remembers
    /// this step's state and command.
    pub fn a_free(&self, qd: f32, dt: f32, inv_m: f32) -> f32 {
        let qd = self.qd_reached.unwrap_or(qd);
        match self.cmd {
            Some(c) => {
                let f_servo = c.stiffness * (c.rest - self.q - dt * qd) - c.damping * qd;
                (qd - self.qd) / dt - inv_m * f_servo
            }
            None => 0.0,
        }
    }
}

/// Stiffness of the spring that applies a capped servo's constant force, as a fraction of the
/// servo's `kp`: soft enough that its implicit `k dt qd+` term is negligible beside the cap.
const SATURATED_STIFFNESS_FRACTION: f32 = 1e-3;

impl Servo {
    /// The implicit spring and damping that apply the force of rapier's force-based motor with
    /// the same gains and cap, at the state `(q, qd)` toward `(q*, qd*)` over a step `dt`.
    ///
    /// Both are backward-Euler PD laws. The motor's soft constraint solves
    /// `F = kp (q* - q - dt (qd+ - qd*)) + kd (qd* - qd+)` for the velocity `qd+` after the step,
    /// with its impulse capped at `effort dt`; the spring applies
    /// `F = k (rest - q - dt qd+) - d qd+` (rapier's `set_spring` and `damping`). Below the cap
    /// they agree for `k = kp`, `d = kd`, `rest = q* + (dt + kd / kp) qd*`. When the force the PD
    /// law gives exceeds the cap, the motor pushes with the cap: a soft spring
    /// (`SATURATED_STIFFNESS_FRACTION` of `kp`, no added damping) stretched to that force does
    /// the same, since its velocity terms are then negligible. The motor's implicit force is
    /// predicted from `qd+ = qd + dt (a_free + inv_m F)`:
    /// `F = (kp (q* - q) + c (qd* - qd - dt a_free)) / (1 + c dt inv_m)` with `c = kp dt + kd`,
    /// `inv_m` the axis's inverse inertia with every other axis free (`diag(M^-1)`) and `a_free`
    /// the acceleration everything else gives the axis (gravity, coupling), estimated from the
    /// last step ([`ServoMemory`]).
    pub fn spring_command(
        &self,
        state: (f32, f32),
        target: (f32, f32),
        dt: f32,
        (inv_m, a_free): (f32, f32),
    ) -> SpringCommand {
        let ((q, qd), (q_target, qd_target)) = (state, target);
        let c = self.kp * dt + self.kd;
        let f = (self.kp * (q_target - q) + c * (qd_target - qd - dt * a_free))
            / (1.0 + c * dt * inv_m);
        if f.abs() <= self.effort {
            SpringCommand {
                stiffness: self.kp,
                rest: q_target + (dt + self.kd / self.kp) * qd_target,
                damping: self.kd,
            }
        } else {
            let k = self.kp * SATURATED_STIFFNESS_FRACTION;
            SpringCommand {
                stiffness: k,
                rest: q + dt * qd + self.effort.copysign(f) / k,
                damping: 0.0,
            }
        }
    }
}

/// The velocity that stops a coordinate beyond `[lo, hi]` at the limit within `dt`: no motion
/// further out, and at most the return to the limit (unchanged inside the range).
pub fn limit_velocity(q: f32, qd: f32, lo: f32, hi: f32, dt: f32) -> f32 {
    if q > hi {
        qd.min((hi - q) / dt)
    } else if q < lo {
        qd.max((lo - q) / dt)
    } else {
        qd
    }
}

/// The spatial-axis index of a revolute joint's free axis (rapier-urdf frames it as x).
const REVOLUTE_AXIS: usize = 3;
/// The spatial-axis indices of the carriage's free axes (x, y, yaw).
const CARRIAGE_SPATIAL: [usize; 3] = [0, 1, 5];

impl World {
    /// Sets an actuated joint's PD target (rad) with its gains. A frozen joint ignores it.
    pub fn set_joint_target(&mut self, side: Side, k: usize, q: f32, kp: f32, kd: f32) {
        let h = &mut self.humanoids[side.index()];
        let JointRef::Live { link, .. } = h.joints[k] else {
            return;
        };
        h.targets[k] = q;
        if self.servo == JointServo::Motor
            && let Some(l) = self
                .multibody_joints
                .get_multibody_mut(h.multibody)
                .and_then(|m| m.link_mut(link))
        {
            l.joint.data.set_motor(JointAxis::AngX, q, 0.0, kp, kd);
        }
    }

    /// An actuated joint's position (rad) and velocity (rad/s); a frozen joint's angle and 0.
    pub fn joint_state(&self, side: Side, k: usize) -> (f32, f32) {
        match self.humanoids[side.index()].joints[k] {
            JointRef::Live { link, dof, .. } => {
                let h = &self.humanoids[side.index()];
                let Some(m) = self.multibody_joints.get_multibody(h.multibody) else {
                    return (0.0, 0.0);
                };
                let q = m
                    .link(link)
                    .map(|l| l.joint().coords()[REVOLUTE_AXIS])
                    .unwrap_or(0.0);
                let qd = m.generalized_velocity().get(dof).copied().unwrap_or(0.0);
                (q, qd)
            }
            JointRef::Frozen { angle } => (angle, 0.0),
        }
    }

    /// Under the spring servo: the physics step, a humanoid and its multibody.
    fn spring_parts(&mut self, side: Side) -> Option<(f32, &mut Humanoid, &mut Multibody)> {
        if self.servo != JointServo::Spring {
            return None;
        }
        let h = &mut self.humanoids[side.index()];
        let m = self.multibody_joints.get_multibody_mut(h.multibody)?;
        Some((self.params.dt, h, m))
    }

    /// Spring servo: moves every live joint's spring rest point so that the spring applies the
    /// effort-capped PD torque toward its target at the current state (call before each physics
    /// step). The motor servo needs nothing here: rapier's motor constraint does it.
    pub fn drive_joint_springs(&mut self, side: Side, servos: &[Servo]) {
        let Some((dt, h, m)) = self.spring_parts(side) else {
            return;
        };
        for ((j, &target), servo) in h.joints.iter().zip(&h.targets).zip(servos) {
            let JointRef::Live {
                link,
                dof,
                damping0,
                ..
            } = *j
            else {
                continue;
            };
            let qd = m.generalized_velocity()[dof];
            let Some(l) = m.link_mut(link) else {
                continue;
            };
            let q = l.joint().coords()[REVOLUTE_AXIS];
            let inv_m = h.inv_inertia[dof];
            let mem = &mut h.servo_memory[dof];
            let a_free = mem.a_free(qd, dt, inv_m);
            let cmd = servo.spring_command((q, qd), (target, 0.0), dt, (inv_m, a_free));
            *mem = ServoMemory {
                q,
                qd,
                cmd: Some(cmd),
                qd_reached: None,
            };
            l.joint.set_spring(REVOLUTE_AXIS, cmd.stiffness, cmd.rest);
            m.damping_mut()[dof] = damping0 + cmd.damping;
        }
    }

    /// Refreshes a humanoid's `inv_inertia` at the current configuration (the spring servo's
    /// only; once per control step is enough: the arm's inertia changes slowly).
    ///
    /// Each axis's servo sees the body with every other axis's implicit spring and damping in
    /// place (as the motor constraints are solved together), so its inverse inertia is
    /// `[A^-1]_ii` of `A = M + dt D + dt^2 K` less its own servo's terms: from the last step's
    /// factorisation `y = [A^-1]_ii` and its own terms `s = dt d_i + dt^2 k_i`,
    /// `x = y / (1 - s y)` (Sherman-Morrison). Before the first step, rapier's
    /// `dof_inverse_inertia` (`diag(M^-1)`) stands in.
    pub fn refresh_servo_inertia(&mut self, side: Side) {
        if self.servo != JointServo::Spring {
            return;
        }
        let dt = self.params.dt;
        let h = &mut self.humanoids[side.index()];
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        if !h.stepped {
            let d = m.dof_inverse_inertia(&self.bodies);
            for (o, &x) in h.inv_inertia.iter_mut().zip(d.iter()) {
                *o = x;
            }
            return;
        }
        for i in 0..h.inv_inertia.len() {
            let e = &mut h.impulse_response;
            e.fill(0.0);
            e[i] = 1.0;
            if !m.inv_augmented_mass().solve_mut(e) {
                continue;
            }
            let y = e[i];
            let s = h.servo_memory[i]
                .cmd
                .map_or(0.0, |c| dt * c.damping + dt * dt * c.stiffness);
            let x = y / (1.0 - s * y);
            if x.is_finite() && x > 0.0 {
                h.inv_inertia[i] = x;
            }
        }
    }

    /// Drives the carriage servo toward a reference position and velocity (x m, y m, yaw rad).
    pub fn drive_carriage(&mut self, side: Side, pos: [f32; 3], vel: [f32; 3]) {
        let dt = self.params.dt;
        let h = &mut self.humanoids[side.index()];
        let Some((link_id, dof)) = h.carriage else {
            return;
        };
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        let qd: [f32; 3] = std::array::from_fn(|k| m.generalized_velocity()[dof + k]);
        let mut cmds = [SpringCommand {
            stiffness: 0.0,
            rest: 0.0,
            damping: 0.0,
        }; 3];
        let Some(link) = m.link_mut(link_id) else {
            return;
        };
        for (k, axis) in CARRIAGE_AXES.into_iter().enumerate() {
            match self.servo {
                JointServo::Motor => {
                    link.joint
                        .data
                        .set_motor(axis, pos[k], vel[k], CARRIAGE_KP, CARRIAGE_KD);
                }
                JointServo::Spring => {
                    let q = link.joint().coords()[CARRIAGE_SPATIAL[k]];
                    let inv_m = h.inv_inertia[dof + k];
                    let mem = &mut h.servo_memory[dof + k];
                    let a_free = mem.a_free(qd[k], dt, inv_m);
                    cmds[k] = CARRIAGE_SERVO.spring_command(
                        (q, qd[k]),
                        (pos[k], vel[k]),
                        dt,
                        (inv_m, a_free),
                    );
                    *mem = ServoMemory {
                        q,
                        qd: qd[k],
                        cmd: Some(cmds[k]),
                        qd_reached: None,
                    };
                    link.joint
                        .set_spring(CARRIAGE_SPATIAL[k], cmds[k].stiffness, cmds[k].rest);
                }
            }
        }
        if self.servo == JointServo::Spring {
            for (k, cmd) in cmds.iter().enumerate() {
                m.damping_mut()[dof + k] = h.carriage_damping0[k] + cmd.damping;
            }
        }
    }

    /// After a physics step under the spring servo: where a joint's spring applied a force that
    /// differs from the capped PD law at the velocity the step reached (a swing's first step, when
    /// the other joints' torques accelerate this one more than the last step predicted), the
    /// generalized impulse along the joint that makes up the difference, spread through the
    /// inverse mass matrix as a motor row's impulse is. One pass over the joints, in order.
    /// Also records the velocity each axis reached for the next step's `a_free` estimate, before
    /// the limits and velocity caps change it (they are no force of the body's: counting them
    /// once made every capped swing's next step mispredict its saturation).
    pub fn correct_servo_forces(&mut self, side: Side, servos: &[Servo]) {
        let Some((dt, h, m)) = self.spring_parts(side) else {
            return;
        };
        for (mem, &v) in h
            .servo_memory
            .iter_mut()
            .zip(m.generalized_velocity().iter())
        {
            mem.qd_reached = Some(v);
        }
        for ((j, &target), servo) in h.joints.iter().zip(&h.targets).zip(servos) {
            let JointRef::Live { dof, .. } = *j else {
                continue;
            };
            let mem = h.servo_memory[dof];
            let Some(cmd) = mem.cmd else {
                continue;
            };
            let v = m.generalized_velocity()[dof];
            let c = servo.kp * dt + servo.kd;
            // The motor's law at the reached velocity, and what the spring applied.
            let f_pd = servo.kp * (target - mem.q - dt * v) - servo.kd * v;
            let f_cap = f_pd.clamp(-servo.effort, servo.effort);
            let pd_spring = cmd.stiffness == servo.kp;
            let applied = servo.effort.copysign(cmd.rest - mem.q);
            if (pd_spring && f_cap == f_pd) || (!pd_spring && f_cap == applied) {
                continue; // the common case: nothing to make up, no solve.
            }
            // The response to a unit impulse along `dof`: column `dof` of A^-1.
            let x = &mut h.impulse_response;
            x.fill(0.0);
            x[dof] = 1.0;
            if !m.inv_augmented_mass().solve_mut(x) || x[dof] <= 0.0 {
                continue;
            }
            let impulse = if pd_spring {
                // The spring was the PD law itself: remove the excess over the cap.
                (f_cap - f_pd) * dt
            } else {
                // The soft spring applied the cap; the law wants less once the step is known.
                (f_pd - applied) * dt / (1.0 + c * x[dof] * dt)
            };
            if impulse == 0.0 || !impulse.is_finite() {
                continue;
            }
            let x = &h.impulse_response;
            let mut gv = m.generalized_velocity_mut();
            for (g, r) in gv.iter_mut().zip(x.iter()) {
                *g += r * impulse;
            }
        }
    }

    /// After a physics step: with the spring servo (which has no limit constraints), a joint or
    /// carriage axis beyond its range gets the generalized impulse along that axis that stops it
    /// at the limit within a step (`limit_velocity`), spread over the whole multibody through its
    /// inverse mass matrix as a limit constraint's impulse is; then every live joint's velocity
    /// is capped at its URDF limit (both servos), and the blade's and pelvis's bodies get the
    /// velocities of the coordinates (what observations and ground truth read).
    pub fn enforce_limits(&mut self, side: Side, joints: &[crate::robot::JointInfo]) {
        let dt = self.params.dt;
        let spring = self.servo == JointServo::Spring;
        let h = &mut self.humanoids[side.index()];
        h.stepped = true;
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        if spring {
            let mut axes = [(0usize, 0.0f32, [0.0f32; 2]); 3];
            if let Some((link_id, dof)) = h.carriage {
                let c = m
                    .link(link_id)
                    .map(|l| l.joint().coords())
                    .unwrap_or_default();
                for (k, a) in axes.iter_mut().enumerate() {
                    *a = (dof + k, c[CARRIAGE_SPATIAL[k]], h.carriage_range[k]);
                }
            }
            let carriage_axes = if h.carriage.is_some() { &axes[..] } else { &[] };
            let joint_axes = h
                .joints
                .iter()
                .zip(joints)
                .filter_map(|(j, info)| match *j {
                    JointRef::Live { link, dof, .. } => {
                        let q = m.link(link).map(|l| l.joint().coords()[REVOLUTE_AXIS])?;
                        Some((dof, q, [info.lower as f32, info.upper as f32]))
                    }
                    JointRef::Frozen { .. } => None,
                });
            let violations: [Option<(usize, f32, [f32; 2])>; LIMIT_HITS_PER_STEP_MAX] = {
                let mut v = [None; LIMIT_HITS_PER_STEP_MAX];
                let mut n = 0;
                for a in carriage_axes.iter().copied().chain(joint_axes) {
                    let (_, q, [lo, hi]) = a;
                    if (q > hi || q < lo) && n < LIMIT_HITS_PER_STEP_MAX {
                        v[n] = Some(a);
                        n += 1;
                    }
                }
                v
            };
            for (dof, q, [lo, hi]) in violations.into_iter().flatten() {
                let v = m.generalized_velocity()[dof];
                let target = limit_velocity(q, v, lo, hi, dt);
                if target == v {
                    continue;
                }
                // The response to a unit impulse along `dof`: column `dof` of M^-1.
                let x = &mut h.impulse_response;
                x.fill(0.0);
                x[dof] = 1.0;
                if !m.inv_augmented_mass().solve_mut(x) || x[dof] <= 0.0 {
                    continue;
                }
                let scale = (target - v) / x[dof];
                let mut gv = m.generalized_velocity_mut();
                for (g, r) in gv.iter_mut().zip(x.iter()) {
                    *g += r * scale;
                }
            }
        }
        for (j, info) in h.joints.iter().zip(joints) {
            if let JointRef::Live { dof, .. } = *j {
                let v_max = info.velocity as f32;
                let mut gv = m.generalized_velocity_mut();
                gv[dof] = gv[dof].clamp(-v_max, v_max);
            }
        }
        sync_body_velocities(m, &mut self.bodies, Some(&[h.paddle_body, h.base_body]));
    }

    /// Sets every link body of a humanoid to the velocity of its coordinates (the arena itself
    /// keeps only the blade's and the pelvis's in step: see [`World::enforce_limits`]).
    pub fn sync_link_velocities(&mut self, side: Side) {
        let h = &self.humanoids[side.index()];
        if let Some(m) = self.multibody_joints.get_multibody(h.multibody) {
            sync_body_velocities(m, &mut self.bodies, None);
        }
    }
}

/// Sets every link body's velocity from the multibody's generalized velocities (`v = J qd`, with
/// the jacobians of the configuration the step reached). After rapier's step the link bodies hold
/// velocities that are not those of the final generalized velocities (measured: a waist joint's
/// relative body velocity 3.99 rad/s against its 4.25 rad/s coordinate velocity in a swing), and
/// the arena's corrections, limits and caps change the coordinates after that; without this the
/// blade velocity in observations and ground truth would disagree with the joints'. Rapier
/// recomputes the bodies' velocities from the coordinates at the start of its next step.
fn sync_body_velocities(
    m: &Multibody,
    bodies: &mut RigidBodySet,
    only: Option<&[RigidBodyHandle]>,
) {
    let qd = m.generalized_velocity();
    for i in 0..m.num_links() {
        let Some(link) = m.link(i) else {
            continue;
        };
        let handle = link.rigid_body_handle();
        if only.is_some_and(|o| !o.contains(&handle)) {
            continue;
        }
        let j = m.body_jacobian(i);
        let mut v = [0.0f32; 6];
        for (column, &q) in j.column_iter().zip(qd.iter()) {
            for (out, &x) in v.iter_mut().zip(column.iter()) {
                *out += x * q;
            }
        }
        if let Some(rb) = bodies.get_mut(handle) {
            rb.set_linvel(Vector::new(v[0], v[1], v[2]), false);
            rb.set_angvel(Vector::new(v[3], v[4], v[5]), false);
        }
    }
}

/// Limit violations handled per humanoid per physics step (more are left to the next step).
const LIMIT_HITS_PER_STEP_MAX: usize = 8;

/// The humanoid's rapier objects as loaded from the (merged) URDF.
struct Loaded {
    link_bodies: Vec<RigidBodyHandle>,
    link_colliders: Vec<Vec<ColliderHandle>>,
}

/// Where humanoid `side` stands: its own frame and its pelvis pose.
fn humanoid_frame(cfg: &ArenaConfig, robot: &RobotModel, side: Side) -> (Pose, Pose) {
    let rc = &cfg.robot;
    let x_anchor = -(cfg.table.half_length_m() + rc.anchor_behind_end_m) as f32 * side.sign();
    let yaw = if side == Side::A {
        0.0
    } else {
        std::f32::consts::PI
    };
    let frame = Pose::from_parts(
        Vector::new(x_anchor, 0.0, 0.0),
        Rotation::from_rotation_z(yaw),
    );
    let height = match rc.base_mode {
        BaseMode::Floating => robot.spec.standing_height_m,
        BaseMode::Carriage => robot.spec.carriage_height_m,
    } as f32;
    (
        frame,
        frame * Pose::from_translation(Vector::new(0.0, 0.0, height)),
    )
}

/// Inserts the merged URDF's links, colliders and joints (every joint a multibody joint).
fn load_links(
    merged: &MergedUrdf,
    base_pose: Pose,
    dir: &std::path::Path,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    multibody_joints: &mut MultibodyJointSet,
) -> Result<Loaded, ArenaError> {
    let options = UrdfLoaderOptions {
        shift: base_pose,
        make_roots_fixed: false,
        enable_joint_collisions: false,
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        // Every kept link has a shape and mass: nothing to squeeze, and squeezing would renumber
        // links behind `MergedUrdf::hosts`.
        squeeze_empty_fixed_links: false,
        ..UrdfLoaderOptions::default()
    };
    let urdf_robot = UrdfRobot::from_robot(&merged.robot, options, dir);
    let mut link_bodies = vec![RigidBodyHandle::invalid(); merged.robot.links.len()];
    let mut link_colliders = vec![Vec::new(); merged.robot.links.len()];
    for link in urdf_robot.links {
        let i = link.urdf_link_index;
        if link.colliders.len() != merged.collision_sources[i].len() {
            return Err(ArenaError::Robot(format!(
                "link '{}': {} collision elements gave {} colliders (primitive shapes only)",
                merged.robot.links[i].name,
                merged.collision_sources[i].len(),
                link.colliders.len()
            )));
        }
        let body = bodies.insert(link.body);
        link_colliders[i] = link
            .colliders
            .into_iter()
            .map(|c| colliders.insert_with_parent(c.collider, body, bodies))
            .collect();
        link_bodies[i] = body;
    }
    for j in urdf_robot.joints {
        let name = &merged.robot.joints[j.urdf_joint_index].name;
        let (b1, b2) = (link_bodies[j.link1], link_bodies[j.link2]);
        multibody_joints
            .insert(b1, b2, j.joint, true)
            .ok_or_else(|| ArenaError::Robot(format!("joint '{name}' closes a loop")))?;
    }
    Ok(Loaded {
        link_bodies,
        link_colliders,
    })
}

fn insert_humanoid(
    cfg: &ArenaConfig,
    robot: &RobotModel,
    side: Side,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    multibody_joints: &mut MultibodyJointSet,
) -> Result<Humanoid, ArenaError> {
    let floating = cfg.robot.base_mode == BaseMode::Floating;
    let merged = robot.merged(&cfg.robot)?;
    let (frame, base_pose) = humanoid_frame(cfg, robot, side);
    let loaded = load_links(
        merged,
        base_pose,
        &robot.dir,
        bodies,
        colliders,
        multibody_joints,
    )?;
    let links: Vec<LinkRef> = merged
        .hosts
        .iter()
        .map(|h| LinkRef {
            name: h.link.clone(),
            body: loaded.link_bodies[h.host],
            offset: iso_to_pose(&h.offset),
        })
        .collect();
    let link = |name: &str| -> Result<&LinkRef, ArenaError> {
        links
            .iter()
            .find(|l| l.name == name)
            .ok_or_else(|| ArenaError::Robot(format!("link '{name}' has no body after loading")))
    };
    let base_body = link(&robot.spec.base_link)?.body;
    let paddle = link(&robot.spec.paddle_link)?;
    let (paddle_body, paddle_offset) = (paddle.body, paddle.offset);
    let paddle_collider = set_surfaces(cfg, robot, merged, &loaded, side, colliders)?;

    let carriage_range = [
        cfg.robot.carriage_x_m,
        cfg.robot.carriage_y_m,
        cfg.robot.carriage_yaw_rad,
    ]
    .map(|r| [r[0] as f32, r[1] as f32]);
    if !floating {
        attach_carriage(cfg, base_pose, base_body, bodies, multibody_joints)?;
    }
    let link_id = *multibody_joints
        .rigid_body_link(base_body)
        .ok_or_else(|| ArenaError::Robot("the base link is not in a multibody".into()))?;
    let mb_index = link_id.multibody;
    let mb = multibody_joints
        .get_multibody_mut(mb_index)
        .ok_or_else(|| ArenaError::Robot("the humanoid's multibody vanished".into()))?;
    // Forward kinematics settles the root's type first: a fixed anchor's 6 free DoFs are dropped
    // there (`Multibody::update_root_type`), which shifts every assembly id. Read dofs after it.
    mb.forward_kinematics(bodies, true);
    let carriage = if floating {
        None
    } else {
        let dof = mb.link(link_id.id).map(|l| l.assembly_id()).unwrap_or(0);
        Some((link_id.id, dof))
    };
    let joints = resolve_joints(cfg, robot, &loaded, merged, mb_index, multibody_joints)?;
    let mb = multibody_joints
        .get_multibody_mut(mb_index)
        .ok_or_else(|| ArenaError::Robot("the humanoid's multibody vanished".into()))?;
    let carriage_damping0 = pose_stance(cfg, robot, &joints, carriage, mb, bodies);
    let live_dofs = mb.ndofs();

    Ok(Humanoid {
        side,
        multibody: mb_index,
        targets: robot.stance(),
        joints,
        carriage,
        base_body,
        paddle_body,
        paddle_offset,
        paddle_collider,
        links,
        live_dofs,
        carriage_range,
        carriage_damping0,
        inv_inertia: vec![0.0; live_dofs],
        impulse_response: rapier3d::math::DVector::zeros(live_dofs),
        servo_memory: vec![ServoMemory::default(); live_dofs],
        stepped: false,
        frame,
    })
}

/// Adds the carriage's damping (with the spring servo) and applies the stance pose (insertion
/// leaves every coordinate at 0); the carriage's damping before the addition.
fn pose_stance(
    cfg: &ArenaConfig,
    robot: &RobotModel,
    joints: &[JointRef],
    carriage: Option<(usize, usize)>,
    mb: &mut Multibody,
    bodies: &mut RigidBodySet,
) -> [f32; 3] {
    let mut carriage_damping0 = [0.0; 3];
    if let (JointServo::Spring, Some((_, dof))) = (cfg.physics.joint_servo, carriage) {
        for (k, d0) in carriage_damping0.iter_mut().enumerate() {
            *d0 = mb.damping()[dof + k];
            mb.damping_mut()[dof + k] += CARRIAGE_KD;
        }
    }
    mb.set_self_contacts_enabled(false);
    let mut disp = vec![0.0; mb.ndofs()];
    for (k, j) in robot.joints.iter().enumerate() {
        if let JointRef::Live { dof, .. } = joints[k] {
            disp[dof] = j.stance as f32;
        }
    }
    mb.apply_displacements(&disp);
    mb.forward_kinematics(bodies, true);
    mb.update_rigid_bodies(bodies, false);
    carriage_damping0
}

/// Collision groups, materials and surface codes of a humanoid's colliders; returns the blade's.
fn set_surfaces(
    cfg: &ArenaConfig,
    robot: &RobotModel,
    merged: &MergedUrdf,
    loaded: &Loaded,
    side: Side,
    colliders: &mut ColliderSet,
) -> Result<ColliderHandle, ArenaError> {
    let floating = cfg.robot.base_mode == BaseMode::Floating;
    let (body_group, paddle_surface, body_surface) = match side {
        Side::A => (G_BODY_A, Surface::Paddle(Side::A), Surface::Body(Side::A)),
        Side::B => (G_BODY_B, Surface::Paddle(Side::B), Surface::Body(Side::B)),
    };
    let body_filter = if floating {
        G_BALL | G_SENSOR | G_FLOOR
    } else {
        G_BALL | G_SENSOR
    };
    let mut paddle = None;
    for (cs, sources) in loaded.link_colliders.iter().zip(&merged.collision_sources) {
        for (&c, source) in cs.iter().zip(sources) {
            let co = &mut colliders[c];
            if source == &robot.spec.paddle_link {
                co.set_collision_groups(groups(G_PADDLE, G_BALL));
                co.set_restitution(cfg.ball.paddle_restitution as f32);
                co.set_restitution_combine_rule(CoefficientCombineRule::Max);
                co.set_friction(cfg.ball.paddle_friction as f32);
                co.set_friction_combine_rule(CoefficientCombineRule::Max);
                co.user_data = paddle_surface.code();
                paddle.get_or_insert(c);
            } else {
                co.set_collision_groups(groups(body_group, body_filter));
                co.set_restitution(cfg.ball.body_restitution as f32);
                co.set_friction(cfg.ball.body_friction as f32);
                co.user_data = body_surface.code();
            }
        }
    }
    paddle.ok_or_else(|| ArenaError::Robot("the paddle link has no collision shape".into()))
}

/// The planar carriage: a fixed anchor under the pelvis and a 3-DoF (x, y, yaw) joint.
fn attach_carriage(
    cfg: &ArenaConfig,
    base_pose: Pose,
    base_body: RigidBodyHandle,
    bodies: &mut RigidBodySet,
    multibody_joints: &mut MultibodyJointSet,
) -> Result<(), ArenaError> {
    let rc = &cfg.robot;
    let anchor = bodies.insert(RigidBodyBuilder::fixed().pose(base_pose));
    let mut builder = GenericJointBuilder::new(
        JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y,
    );
    if cfg.physics.joint_servo == JointServo::Motor {
        builder = builder
            .limits(
                JointAxis::LinX,
                [rc.carriage_x_m[0] as f32, rc.carriage_x_m[1] as f32],
            )
            .limits(
                JointAxis::LinY,
                [rc.carriage_y_m[0] as f32, rc.carriage_y_m[1] as f32],
            )
            .limits(
                JointAxis::AngZ,
                [rc.carriage_yaw_rad[0] as f32, rc.carriage_yaw_rad[1] as f32],
            );
    }
    let mut joint = builder.build();
    match cfg.physics.joint_servo {
        JointServo::Motor => {
            for axis in CARRIAGE_AXES {
                joint.set_motor_model(axis, MotorModel::ForceBased);
                joint.set_motor(axis, 0.0, 0.0, CARRIAGE_KP, CARRIAGE_KD);
                joint.set_motor_max_force(axis, CARRIAGE_FORCE_N_MAX);
            }
        }
        JointServo::Spring => {}
    }
    let handle = multibody_joints
        .insert(anchor, base_body, joint, true)
        .ok_or_else(|| ArenaError::Robot("cannot attach the base link to its carriage".into()))?;
    if cfg.physics.joint_servo == JointServo::Spring
        && let Some((mb, id)) = multibody_joints.get_mut(handle)
        && let Some(link) = mb.link_mut(id)
    {
        for axis in CARRIAGE_SPATIAL {
            link.joint.set_spring(axis, CARRIAGE_KP, 0.0);
        }
    }
    Ok(())
}

/// Every actuated joint's place (a live multibody dof or a frozen angle), with its servo set up:
/// a force-based motor with rapier's limits, or an implicit spring and damping without them.
fn resolve_joints(
    cfg: &ArenaConfig,
    robot: &RobotModel,
    loaded: &Loaded,
    merged: &MergedUrdf,
    multibody: MultibodyIndex,
    multibody_joints: &mut MultibodyJointSet,
) -> Result<Vec<JointRef>, ArenaError> {
    let frozen = robot.frozen_angles(&cfg.robot);
    let mut joints = Vec::with_capacity(robot.joints.len());
    for j in &robot.joints {
        if let Some(&angle) = frozen.get(&j.name) {
            joints.push(JointRef::Frozen {
                angle: angle as f32,
            });
            continue;
        }
        let child = merged
            .host_of(&j.child_link)
            .map(|h| loaded.link_bodies[h.host])
            .ok_or_else(|| ArenaError::Robot(format!("joint '{}' has no child body", j.name)))?;
        let l = *multibody_joints.rigid_body_link(child).ok_or_else(|| {
            ArenaError::Robot(format!("joint '{}' is not in a multibody", j.name))
        })?;
        if l.multibody != multibody {
            return Err(ArenaError::Robot(format!(
                "joint '{}' is not in the humanoid's multibody",
                j.name
            )));
        }
        let mb = multibody_joints
            .get_multibody_mut(l.multibody)
            .ok_or_else(|| ArenaError::Robot("multibody vanished".into()))?;
        let (dof, ndofs) = mb
            .link(l.id)
            .map(|link| (link.assembly_id(), link.joint().ndofs()))
            .ok_or_else(|| ArenaError::Robot("bad link".into()))?;
        if ndofs != 1 {
            return Err(ArenaError::Robot(format!(
                "joint '{}' is not a 1-DoF joint",
                j.name
            )));
        }
        let damping0 = mb.damping()[dof];
        if cfg.physics.joint_servo == JointServo::Spring {
            mb.damping_mut()[dof] += j.kd as f32;
        }
        let link = mb
            .link_mut(l.id)
            .ok_or_else(|| ArenaError::Robot("bad link".into()))?;
        match cfg.physics.joint_servo {
            JointServo::Motor => configure_motor(&mut link.joint.data, j),
            JointServo::Spring => {
                link.joint.data.limit_axes = JointAxesMask::empty();
                link.joint.data.motor_axes = JointAxesMask::empty();
                link.joint
                    .set_spring(REVOLUTE_AXIS, j.kp as f32, j.stance as f32);
            }
        }
        joints.push(JointRef::Live {
            link: l.id,
            dof,
            damping0,
        });
    }
    Ok(joints)
}

fn iso_to_pose(t: &nalgebra::Isometry3<f64>) -> Pose {
    let q = t.rotation.coords;
    Pose::from_parts(
        Vector::new(
            t.translation.x as f32,
            t.translation.y as f32,
            t.translation.z as f32,
        ),
        Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}

fn configure_motor(data: &mut GenericJoint, j: &crate::robot::JointInfo) {
    data.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
    data.set_motor(
        JointAxis::AngX,
        j.stance as f32,
        0.0,
        j.kp as f32,
        j.kd as f32,
    );
    data.set_motor_max_force(JointAxis::AngX, j.effort as f32);
}

/// Carriage position-servo stiffness (N/m, and N m/rad for yaw): stiff enough to track the
/// bang-bang reference within millimetres for a 35 kg humanoid (chosen).
pub const CARRIAGE_KP: f32 = 40_000.0;
/// Carriage servo damping (N s/m): about critical for the humanoid's mass (chosen).
pub const CARRIAGE_KD: f32 = 2_500.0;
/// Carriage force limit (N): 35 kg at 4.7 m/s^2 needs 165 N; headroom for tracking (chosen).
pub const CARRIAGE_FORCE_N_MAX: f32 = 3_000.0;
/// The carriage servo on every axis.
const CARRIAGE_SERVO: Servo = Servo {
    kp: CARRIAGE_KP,
    kd: CARRIAGE_KD,
    effort: CARRIAGE_FORCE_N_MAX,
};
