//! The rapier world: table, net, floor, ball and two humanoids, built the same way for the arena
//! and for the bare-physics benchmark.
//!
//! Collision filtering (rapier interaction groups): the ball meets everything; a humanoid's links
//! meet only the ball, the table sensor and (floating mode) the floor; humanoids never touch each
//! other or themselves. The table is a thin slab with a sensor volume around it that detects a
//! humanoid touching it.

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

use crate::config::{ArenaConfig, BaseMode};
use crate::error::ArenaError;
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

/// Where an actuated joint lives: inside a multibody (reduced coordinates), or as an impulse
/// joint linking a split-off limb's multibody to its parent (see `RobotSpec::split_joints`).
#[derive(Debug, Clone, Copy)]
pub enum JointRef {
    /// A multibody joint.
    Multibody {
        /// The multibody.
        mb: MultibodyIndex,
        /// The child link's id in it.
        link: usize,
        /// The joint's generalized-coordinate index.
        dof: usize,
    },
    /// An impulse joint (revolute about its frames' x axis).
    Impulse {
        /// The joint.
        handle: ImpulseJointHandle,
        /// Parent body.
        body1: RigidBodyHandle,
        /// Child body (the root of the limb's multibody).
        body2: RigidBodyHandle,
        /// Joint frame on the parent.
        frame1: Pose,
        /// Joint frame on the child.
        frame2: Pose,
        /// The limb's multibody (its root is `body2`), if `body2` has multibody children.
        limb: Option<MultibodyIndex>,
    },
}

/// Handles of one humanoid.
#[derive(Debug, Clone)]
pub struct Humanoid {
    /// Its side.
    pub side: Side,
    /// The multibody holding the base (anchor + carriage + pelvis and what is not split off).
    pub multibody: MultibodyIndex,
    /// Every multibody of this humanoid: the base's first, then split-off limbs.
    pub multibodies: Vec<MultibodyIndex>,
    /// Per actuated joint (robot order): where its state and motor live.
    pub joints: Vec<JointRef>,
    /// The carriage joint's link id and first dof (x, y, yaw follow), in carriage mode.
    pub carriage: Option<(usize, usize)>,
    /// The pelvis body.
    pub base_body: RigidBodyHandle,
    /// The paddle body.
    pub paddle_body: RigidBodyHandle,
    /// The paddle blade collider.
    pub paddle_collider: ColliderHandle,
    /// Every rigid body of the robot (links), in URDF link order.
    pub link_bodies: Vec<RigidBodyHandle>,
    /// URDF link names, matching `link_bodies`.
    pub link_names: Vec<String>,
    /// World pose of the player's own frame (the carriage anchor at floor level).
    pub frame: Pose,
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

/// Where the ball waits between rallies: high above the floor, far from everything.
pub const BALL_PARK: Vector = Vector::new(0.0, 3.0, 4.0);

impl World {
    /// Builds the world for a config and robot. Deterministic: insertion order is fixed.
    pub fn build(cfg: &ArenaConfig, robot: &RobotModel) -> Result<World, ArenaError> {
        let t = &cfg.table;
        let b = &cfg.ball;
        let mut params = IntegrationParameters {
            dt: cfg.physics.dt_s as f32,
            num_solver_iterations: cfg.physics.solver_iterations as usize,
            ..IntegrationParameters::default()
        };
        // Defaults are sized for game objects; a 20 mm ball needs tighter tolerances: 0.5 mm slop
        // (default 5 mm: a quarter of the ball's radius), 1 cm speculative margin, and no contact
        // recycling (its 5 cm drift threshold is larger than the ball).
        params.normalized_allowed_linear_error = 0.0005;
        params.normalized_prediction_distance = 0.01;
        params.contact_recycling = false;
        params.max_ccd_substeps = 1;

        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut multibody_joints = MultibodyJointSet::new();
        let mut impulse_joints = ImpulseJointSet::new();

        let (hl, hw, h) = (
            t.half_length_m() as f32,
            t.half_width_m() as f32,
            t.height_m as f32,
        );
        let slab = 0.015_f32;
        let table_body =
            bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, h - slab)));
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(hl, hw, slab)
                .restitution(t.bounce_restitution as f32)
                .restitution_combine_rule(CoefficientCombineRule::Max)
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(groups(G_TABLE, G_BALL))
                .user_data(Surface::Table.code()),
            table_body,
            &mut bodies,
        );
        // The sensor: the slab grown by 2 cm all round; humanoid links inside it touch the table.
        let table_sensor = colliders.insert_with_parent(
            ColliderBuilder::cuboid(hl + 0.02, hw + 0.02, slab + 0.02)
                .sensor(true)
                .collision_groups(groups(G_SENSOR, G_BODY_A | G_BODY_B))
                .user_data(Surface::TableSensor.code()),
            table_body,
            &mut bodies,
        );
        let net_half_len = (t.half_width_m() + t.net_overhang_m) as f32;
        let net_half_h = t.net_height_m as f32 / 2.0;
        let net_body = bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(
            0.0,
            0.0,
            h + net_half_h,
        )));
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(0.002, net_half_len, net_half_h)
                .restitution(t.net_restitution as f32)
                .restitution_combine_rule(CoefficientCombineRule::Min)
                .friction(1.0)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(groups(G_NET, G_BALL))
                .user_data(Surface::Net.code()),
            net_body,
            &mut bodies,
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
                .friction(0.9)
                .collision_groups(groups(G_FLOOR, floor_filter))
                .user_data(Surface::Floor.code()),
            floor_body,
            &mut bodies,
        );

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
            &mut bodies,
        );

        let mut humanoids = Vec::with_capacity(2);
        for side in Side::BOTH {
            humanoids.push(insert_humanoid(
                cfg,
                robot,
                side,
                &mut bodies,
                &mut colliders,
                &mut impulse_joints,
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

impl World {
    /// Sets an actuated joint's PD target (rad) with its gains.
    pub fn set_joint_target(&mut self, side: Side, k: usize, q: f32, kp: f32, kd: f32) {
        match self.humanoids[side.index()].joints[k] {
            JointRef::Multibody { mb, link, .. } => {
                if let Some(l) = self
                    .multibody_joints
                    .get_multibody_mut(mb)
                    .and_then(|m| m.link_mut(link))
                {
                    l.joint.data.set_motor(JointAxis::AngX, q, 0.0, kp, kd);
                }
            }
            JointRef::Impulse { handle, .. } => {
                if let Some(j) = self.impulse_joints.get_mut(handle, false) {
                    j.data.set_motor(JointAxis::AngX, q, 0.0, kp, kd);
                }
            }
        }
    }

    /// An actuated joint's position (rad) and velocity (rad/s).
    pub fn joint_state(&self, side: Side, k: usize) -> (f32, f32) {
        match self.humanoids[side.index()].joints[k] {
            JointRef::Multibody { mb, link, dof } => {
                let Some(m) = self.multibody_joints.get_multibody(mb) else {
                    return (0.0, 0.0);
                };
                let q = m.link(link).map(|l| l.joint().coords()[3]).unwrap_or(0.0);
                let qd = m.generalized_velocity().get(dof).copied().unwrap_or(0.0);
                (q, qd)
            }
            JointRef::Impulse {
                body1,
                body2,
                frame1,
                frame2,
                ..
            } => {
                let (b1, b2) = (&self.bodies[body1], &self.bodies[body2]);
                let f1 = *b1.position() * frame1;
                let f2 = *b2.position() * frame2;
                let rel = f1.rotation.inverse() * f2.rotation;
                let (x, w) = if rel.w < 0.0 {
                    (-rel.x, -rel.w)
                } else {
                    (rel.x, rel.w)
                };
                let axis = f1.rotation * Vector::X;
                (2.0 * x.atan2(w), (b2.angvel() - b1.angvel()).dot(axis))
            }
        }
    }

    /// Caps an actuated joint's velocity at `v_max` (rad/s).
    pub fn clamp_joint_velocity(&mut self, side: Side, k: usize, v_max: f32) {
        match self.humanoids[side.index()].joints[k] {
            JointRef::Multibody { mb, dof, .. } => {
                if let Some(m) = self.multibody_joints.get_multibody_mut(mb)
                    && let Some(v) = m.generalized_velocity_mut().get_mut(dof)
                {
                    *v = v.clamp(-v_max, v_max);
                }
            }
            JointRef::Impulse {
                body1,
                body2,
                frame1,
                limb,
                ..
            } => {
                let (_, qd) = self.joint_state(side, k);
                let excess = qd - qd.clamp(-v_max, v_max);
                if excess == 0.0 {
                    return;
                }
                // The limb's root is free: its generalized velocity is (linear, angular) in the
                // world frame; remove the excess rotation about the joint axis.
                let axis = (*self.bodies[body1].position() * frame1).rotation * Vector::X;
                match limb.and_then(|l| self.multibody_joints.get_multibody_mut(l)) {
                    Some(m) => {
                        let mut v = m.generalized_velocity_mut();
                        if v.len() >= 6 {
                            for i in 0..3 {
                                v[3 + i] -= excess * axis[i];
                            }
                        }
                    }
                    None => {
                        let b = &mut self.bodies[body2];
                        let w = b.angvel() - axis * excess;
                        b.set_angvel(w, false);
                    }
                }
            }
        }
    }
}

fn insert_humanoid(
    cfg: &ArenaConfig,
    robot: &RobotModel,
    side: Side,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    impulse_joints: &mut ImpulseJointSet,
    multibody_joints: &mut MultibodyJointSet,
) -> Result<Humanoid, ArenaError> {
    let rc = &cfg.robot;
    let floating = rc.base_mode == BaseMode::Floating;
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
    let height = if floating {
        robot.spec.standing_height_m
    } else {
        robot.spec.carriage_height_m
    } as f32;
    let base_pose = frame * Pose::from_translation(Vector::new(0.0, 0.0, height));

    let options = UrdfLoaderOptions {
        shift: base_pose,
        make_roots_fixed: false,
        enable_joint_collisions: false,
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        ..UrdfLoaderOptions::default()
    };
    let (urdf_robot, _) = UrdfRobot::from_str(&robot.urdf_text, options, &robot.dir)
        .map_err(|e| ArenaError::Robot(format!("URDF: {e}")))?;
    // Link names in UrdfRobot order (links may be squeezed away; map through their indices).
    let link_names: Vec<String> = urdf_robot
        .links
        .iter()
        .map(|l| robot.urdf.links[l.urdf_link_index].name.clone())
        .collect();
    // Insert links and colliders, then joints: multibody joints, except the robot's split joints
    // (carriage mode), which become impulse joints so each limb is its own small multibody
    // (rapier's multibody cost grows with links x dofs^2).
    let split = cfg.robot.split_limbs && !floating;
    let mut link_handles = Vec::with_capacity(urdf_robot.links.len());
    let mut link_colliders = Vec::with_capacity(urdf_robot.links.len());
    for link in urdf_robot.links {
        let body = bodies.insert(link.body);
        let cs: Vec<ColliderHandle> = link
            .colliders
            .into_iter()
            .map(|c| colliders.insert_with_parent(c.collider, body, bodies))
            .collect();
        link_handles.push(body);
        link_colliders.push(cs);
    }
    let mut impulse = Vec::new();
    for j in urdf_robot.joints {
        let name = &robot.urdf.joints[j.urdf_joint_index].name;
        let (b1, b2) = (link_handles[j.link1], link_handles[j.link2]);
        if split && robot.spec.split_joints.iter().any(|n| n == name) {
            let mut data = j.joint;
            data.contacts_enabled = false;
            let h = impulse_joints.insert(b1, b2, data, true);
            impulse.push((
                name.clone(),
                h,
                b1,
                b2,
                data.local_frame1,
                data.local_frame2,
            ));
        } else {
            multibody_joints
                .insert(b1, b2, j.joint, true)
                .ok_or_else(|| ArenaError::Robot(format!("joint '{name}' closes a loop")))?;
        }
    }
    let link_bodies: Vec<RigidBodyHandle> = link_handles;
    let body_of = |name: &str| -> Result<RigidBodyHandle, ArenaError> {
        link_names
            .iter()
            .position(|n| n == name)
            .map(|i| link_bodies[i])
            .ok_or_else(|| ArenaError::Robot(format!("link '{name}' has no body after loading")))
    };
    let base_body = body_of(&robot.spec.base_link)?;
    let paddle_body = body_of(&robot.spec.paddle_link)?;
    let paddle_index = link_names
        .iter()
        .position(|n| n == &robot.spec.paddle_link)
        .unwrap_or(0);
    let paddle_collider = link_colliders[paddle_index]
        .first()
        .copied()
        .ok_or_else(|| ArenaError::Robot("the paddle link has no collision shape".into()))?;

    let (body_group, paddle_surface, body_surface) = match side {
        Side::A => (G_BODY_A, Surface::Paddle(Side::A), Surface::Body(Side::A)),
        Side::B => (G_BODY_B, Surface::Paddle(Side::B), Surface::Body(Side::B)),
    };
    let body_filter = if floating {
        G_BALL | G_SENSOR | G_FLOOR
    } else {
        G_BALL | G_SENSOR
    };
    for (i, cs) in link_colliders.iter().enumerate() {
        for &c in cs {
            let co = &mut colliders[c];
            if i == paddle_index {
                co.set_collision_groups(groups(G_PADDLE, G_BALL));
                co.set_restitution(cfg.ball.paddle_restitution as f32);
                co.set_restitution_combine_rule(CoefficientCombineRule::Max);
                co.set_friction(cfg.ball.paddle_friction as f32);
                co.set_friction_combine_rule(CoefficientCombineRule::Max);
                co.user_data = paddle_surface.code();
            } else {
                co.set_collision_groups(groups(body_group, body_filter));
                co.set_restitution(cfg.ball.body_restitution as f32);
                co.set_friction(0.8);
                co.user_data = body_surface.code();
            }
        }
    }

    let mut carriage = None;
    if !floating {
        let anchor = bodies.insert(
            RigidBodyBuilder::fixed()
                .pose(frame * Pose::from_translation(Vector::new(0.0, 0.0, height))),
        );
        let mut joint = GenericJointBuilder::new(
            JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y,
        )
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
        )
        .build();
        for axis in CARRIAGE_AXES {
            joint.set_motor_model(axis, MotorModel::ForceBased);
            joint.set_motor(axis, 0.0, 0.0, CARRIAGE_KP, CARRIAGE_KD);
            joint.set_motor_max_force(axis, CARRIAGE_FORCE_N_MAX);
        }
        multibody_joints
            .insert(anchor, base_body, joint, true)
            .ok_or_else(|| {
                ArenaError::Robot("cannot attach the base link to its carriage".into())
            })?;
    }
    let link_id = *multibody_joints
        .rigid_body_link(base_body)
        .ok_or_else(|| ArenaError::Robot("the base link is not in a multibody".into()))?;
    let mb_index = link_id.multibody;
    if let Some(mb) = multibody_joints.get_multibody_mut(mb_index)
        && !floating
    {
        let dof = mb.link(link_id.id).map(|l| l.assembly_id()).unwrap_or(0);
        carriage = Some((link_id.id, dof));
    }
    // Resolve every actuated joint and configure its motor (force-based PD, effort-capped).
    let mut joints = Vec::with_capacity(robot.joints.len());
    let mut multibodies = vec![mb_index];
    for j in &robot.joints {
        let child = body_of(&j.child_link)?;
        if let Some(&(_, handle, body1, body2, frame1, frame2)) =
            impulse.iter().find(|(n, ..)| n == &j.name)
        {
            let limb = multibody_joints.rigid_body_link(body2).map(|l| l.multibody);
            if let Some(limb) = limb
                && !multibodies.contains(&limb)
            {
                multibodies.push(limb);
            }
            if let Some(joint) = impulse_joints.get_mut(handle, false) {
                configure_motor(&mut joint.data, j);
            }
            joints.push(JointRef::Impulse {
                handle,
                body1,
                body2,
                frame1,
                frame2,
                limb,
            });
            continue;
        }
        let l = *multibody_joints.rigid_body_link(child).ok_or_else(|| {
            ArenaError::Robot(format!("joint '{}' is not in a multibody", j.name))
        })?;
        let mb = multibody_joints
            .get_multibody_mut(l.multibody)
            .ok_or_else(|| ArenaError::Robot("multibody vanished".into()))?;
        let link = mb
            .link_mut(l.id)
            .ok_or_else(|| ArenaError::Robot("bad link".into()))?;
        if link.joint().ndofs() != 1 {
            return Err(ArenaError::Robot(format!(
                "joint '{}' is not a 1-DoF joint",
                j.name
            )));
        }
        let dof = link.assembly_id();
        configure_motor(&mut link.joint.data, j);
        joints.push(JointRef::Multibody {
            mb: l.multibody,
            link: l.id,
            dof,
        });
        if !multibodies.contains(&l.multibody) {
            multibodies.push(l.multibody);
        }
    }
    // Places the child of impulse joint `k` from its parent at the stance angle.
    let place = |bodies: &mut RigidBodySet, k: usize, limb_of: Option<MultibodyIndex>| {
        if let JointRef::Impulse {
            body1,
            body2,
            frame1,
            frame2,
            limb,
            ..
        } = joints[k]
            && limb == limb_of
        {
            let parent = *bodies[body1].position();
            let rot = Pose::from_rotation(Rotation::from_rotation_x(robot.joints[k].stance as f32));
            bodies[body2].set_position(parent * frame1 * rot * frame2.inverse(), false);
        }
    };
    // Links that are no multibody's (a chain split at every joint) are placed in joint order.
    for k in 0..joints.len() {
        place(bodies, k, None);
    }
    // Apply the stance pose (insertion leaves every coordinate at 0), base multibody first, then
    // each split-off limb placed from its parent through its impulse joint at the stance angle.
    for &mbi in &multibodies {
        for k in 0..joints.len() {
            place(bodies, k, Some(mbi));
        }
        let Some(mb) = multibody_joints.get_multibody_mut(mbi) else {
            continue;
        };
        mb.set_self_contacts_enabled(false);
        let mut disp = vec![0.0; mb.ndofs()];
        for (k, j) in robot.joints.iter().enumerate() {
            if let JointRef::Multibody { mb: m, dof, .. } = joints[k]
                && m == mbi
            {
                disp[dof] = j.stance as f32;
            }
        }
        mb.apply_displacements(&disp);
        // Read the root pose from its body: the anchor, the shifted pelvis, or a placed limb root.
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, false);
    }

    Ok(Humanoid {
        side,
        multibody: mb_index,
        multibodies,
        joints,
        carriage,
        base_body,
        paddle_body,
        paddle_collider,
        link_bodies,
        link_names,
        frame,
    })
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
