//! The rapier world: table, net, floor, ball and two humanoids, built the same way for the arena
//! and for the bare-physics benchmark.
//!
//! - [`surface`]: [`Side`] and [`Surface`], the vocabulary shared with the referee;
//! - `groups`: collision filtering (who meets whom);
//! - [`servo`]: the effort-capped PD law and the implicit springs that apply it;
//! - [`humanoid`]: one humanoid's handles and servo state;
//! - `build`: the fixed bodies, the ball and the URDF humanoids;
//! - `actuation`: per-step targets, servo commands, carriage drive, limits;
//! - `floor`: what of a humanoid touches the floor (feet, falls) and standing it back up.
//!
//! The table is a thin slab with a sensor volume around it that detects a humanoid touching it.

use rapier3d::prelude::*;

use crate::config::{ArenaConfig, JointServo};
use crate::error::ArenaError;
use crate::robot::RobotModel;
use build::{insert_ball, insert_fixed, insert_humanoid, integration_params};

mod actuation;
mod build;
mod floor;
mod groups;
pub mod humanoid;
pub mod servo;
pub mod surface;

pub use build::{FLOOR_FRICTION, NET_FRICTION, TABLE_FRICTION, TABLE_SLAB_M};
pub use floor::FloorContacts;
pub use humanoid::{Humanoid, JointRef, LinkRef};
pub use servo::{
    CARRIAGE_FORCE_N_MAX, CARRIAGE_KD, CARRIAGE_KP, Servo, ServoMemory, SpringCommand,
    limit_velocity,
};
pub use surface::{Side, Surface};

/// Carriage axes in the multibody joint's coordinate layout.
pub const CARRIAGE_AXES: [JointAxis; 3] = [JointAxis::LinX, JointAxis::LinY, JointAxis::AngZ];

/// The whole rapier state plus the handles the arena needs. The sets a caller reads (bodies,
/// colliders, multibodies, contacts, the humanoids' handles) are public, as rapier's own facade
/// has them, so tools can borrow them separately; the pipeline's internals are the world's own.
/// Mutate the world only through the arena.
pub struct World {
    /// Gravity vector.
    pub(crate) gravity: Vector,
    /// Integration parameters (see [`World::build`] for the tuned values).
    pub params: IntegrationParameters,
    /// Pipeline.
    pub(crate) pipeline: PhysicsPipeline,
    /// Islands.
    pub(crate) islands: IslandManager,
    /// Broad phase.
    pub(crate) broad_phase: BroadPhaseBvh,
    /// Narrow phase.
    pub narrow_phase: NarrowPhase,
    /// Bodies.
    pub bodies: RigidBodySet,
    /// Colliders.
    pub colliders: ColliderSet,
    /// Impulse joints (unused, required by the pipeline).
    pub(crate) impulse_joints: ImpulseJointSet,
    /// How joints and carriage are servoed.
    pub(crate) servo: JointServo,
    /// Multibody joints (the humanoids).
    pub multibody_joints: MultibodyJointSet,
    /// Soft bodies (unused, required by the pipeline).
    pub(crate) soft_bodies: SoftBodySet,
    /// CCD solver.
    pub(crate) ccd: CCDSolver,
    /// The ball body.
    pub ball_body: RigidBodyHandle,
    /// The ball collider.
    pub ball_collider: ColliderHandle,
    /// The table-touch sensor.
    pub(crate) table_sensor: ColliderHandle,
    /// The floor's collider.
    pub floor_collider: ColliderHandle,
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
    /// Builds the world for a config and robot. Deterministic: insertion order is fixed (the
    /// table, its sensor, the net, the floor, the ball, then the humanoids A and B).
    pub fn build(cfg: &ArenaConfig, robot: &RobotModel) -> Result<World, ArenaError> {
        let params = integration_params(cfg);
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut multibody_joints = MultibodyJointSet::new();
        let impulse_joints = ImpulseJointSet::new();
        let (table_sensor, floor_collider) = insert_fixed(cfg, &mut bodies, &mut colliders);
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
            floor_collider,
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
