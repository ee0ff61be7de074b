//! Building the world: the fixed bodies (table, its sensor, net, floor), the ball, and the two
//! URDF humanoids (on their carriages or standing on the floor), posed at the stance.

use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

use super::actuation::{CARRIAGE_SPATIAL, REVOLUTE_AXIS};
use super::groups::*;
use super::humanoid::{Humanoid, JointRef, LinkRef};
use super::servo::{CARRIAGE_FORCE_N_MAX, CARRIAGE_KD, CARRIAGE_KP, ServoMemory};
use super::{BALL_PARK, CARRIAGE_AXES, Side, Surface};
use crate::config::{ArenaConfig, BaseMode, JointServo};
use crate::error::ArenaError;
use crate::freeze::MergedUrdf;
use crate::robot::RobotModel;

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
pub(crate) fn integration_params(cfg: &ArenaConfig) -> IntegrationParameters {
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
/// and the floor's collider handles.
pub(crate) fn insert_fixed(
    cfg: &ArenaConfig,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> (ColliderHandle, ColliderHandle) {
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
    let floor = colliders.insert_with_parent(
        ColliderBuilder::cuboid(20.0, 20.0, 0.05)
            .restitution(t.floor_restitution as f32)
            .friction(FLOOR_FRICTION)
            .collision_groups(groups(G_FLOOR, floor_filter))
            .user_data(Surface::Floor.code()),
        floor_body,
        bodies,
    );

    (table_sensor, floor)
}

/// Inserts the ball, parked; its body and collider.
pub(crate) fn insert_ball(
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

pub(crate) fn insert_humanoid(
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
    let (paddle_collider, foot_colliders) =
        set_surfaces(cfg, robot, merged, &loaded, side, colliders)?;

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
        foot_colliders,
        links,
        live_dofs,
        carriage_range,
        carriage_damping0,
        inv_inertia: vec![0.0; live_dofs],
        impulse_response: rapier3d::math::DVector::zeros(live_dofs),
        servo_memory: vec![ServoMemory::default(); live_dofs],
        stepped: false,
        frame,
        start_pose: base_pose,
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

/// Collision groups, materials and surface codes of a humanoid's colliders; returns the blade's
/// collider and each foot's (left, right; a foot's links keep the body's surface code).
fn set_surfaces(
    cfg: &ArenaConfig,
    robot: &RobotModel,
    merged: &MergedUrdf,
    loaded: &Loaded,
    side: Side,
    colliders: &mut ColliderSet,
) -> Result<(ColliderHandle, [Vec<ColliderHandle>; 2]), ArenaError> {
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
    let mut feet: [Vec<ColliderHandle>; 2] = [Vec::new(), Vec::new()];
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
                for (foot, name) in feet.iter_mut().zip(&robot.spec.foot_links) {
                    if source == name {
                        foot.push(c);
                    }
                }
            }
        }
    }
    let paddle =
        paddle.ok_or_else(|| ArenaError::Robot("the paddle link has no collision shape".into()))?;
    if floating && feet.iter().any(Vec::is_empty) {
        return Err(ArenaError::Robot(
            "a foot link has no collision shape of its own (floating mode)".into(),
        ));
    }
    Ok((paddle, feet))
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
