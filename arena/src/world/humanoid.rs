//! One humanoid's handles: its multibody, where each actuated joint lives, its links, blade and
//! pelvis bodies, and the servo state the arena keeps for it.

use rapier3d::prelude::*;

use super::Side;
use super::servo::ServoMemory;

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
    pub(crate) targets: Vec<f32>,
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
    /// The colliders of each foot link (left, right): the only links that may touch the floor
    /// in floating mode. Empty in carriage mode, where the feet merge into the pelvis.
    pub foot_colliders: [Vec<ColliderHandle>; 2],
    /// Every URDF link, in URDF link order.
    pub links: Vec<LinkRef>,
    /// Simulated degrees of freedom of the multibody (carriage included).
    pub live_dofs: usize,
    /// Carriage ranges (x m, y m, yaw rad), kept by [`World::enforce_limits`] under the spring
    /// servo.
    pub(crate) carriage_range: [[f32; 2]; 3],
    /// Rapier's own damping of the carriage coordinates, under the servo's.
    pub(crate) carriage_damping0: [f32; 3],
    /// Per multibody coordinate: the inverse inertia with every other coordinate free
    /// (`diag(M^-1)`), refreshed by [`World::refresh_servo_inertia`]; the spring servo's effort
    /// cap predicts its force with it.
    pub(crate) inv_inertia: Vec<f32>,
    /// Per multibody coordinate: the spring servo's memory of the last step.
    pub(crate) servo_memory: Vec<ServoMemory>,
    /// Whether rapier has stepped this humanoid (its factorised mass matrix exists).
    pub(crate) stepped: bool,
    /// Scratch for a column of the inverse mass matrix (one entry per coordinate).
    pub(crate) impulse_response: rapier3d::math::DVector,
    /// World pose of the player's own frame (the carriage anchor at floor level).
    pub frame: Pose,
    /// World pose of the pelvis at the start (the stance's), where a fallen floating humanoid
    /// is stood back up.
    pub start_pose: Pose,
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
