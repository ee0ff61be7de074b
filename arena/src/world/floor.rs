//! What of a humanoid touches the floor, and standing a fallen humanoid back up.
//!
//! In floating mode a humanoid stands on its feet: the robot spec's `foot_links` are the only
//! links that may touch the floor. Any other link on the floor, or the pelvis under the spec's
//! `fall_pelvis_height_m`, is a fall (decided by the arena, scored by the referee).

use rapier3d::prelude::*;

use super::actuation::REVOLUTE_AXIS;
use super::humanoid::JointRef;
use super::servo::ServoMemory;
use super::{Side, Surface, World};

/// What of one humanoid touched the floor in the last physics step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FloorContacts {
    /// Each foot (left, right) is in contact with the floor.
    pub feet: [bool; 2],
    /// Some link other than a foot is in contact with the floor.
    pub other_link: bool,
}

impl World {
    /// Both humanoids' floor contacts after the last physics step (A, B): contact pairs with
    /// the floor that carried a non-zero solver impulse (as the ball's touches are read).
    pub fn floor_contacts(&self) -> [FloorContacts; 2] {
        let mut out = [FloorContacts::default(); 2];
        for pair in self.narrow_phase.contact_pairs_with(self.floor_collider) {
            if pair.total_impulse_magnitude() <= 0.0 {
                continue;
            }
            let other = if pair.collider1 == self.floor_collider {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(Surface::Body(side)) = self
                .colliders
                .get(other)
                .and_then(|c| Surface::from_code(c.user_data))
            else {
                continue;
            };
            let h = &self.humanoids[side.index()];
            let c = &mut out[side.index()];
            match h.foot_colliders.iter().position(|f| f.contains(&other)) {
                Some(foot) => c.feet[foot] = true,
                None => c.other_link = true,
            }
        }
        out
    }

    /// The pelvis height above the floor (m).
    pub fn pelvis_height_m(&self, side: Side) -> f32 {
        self.bodies[self.humanoids[side.index()].base_body]
            .translation()
            .z
    }

    /// Puts a floating humanoid back where it started, in `stance` (one angle per actuated
    /// joint, robot order), at rest, with its servo memory cleared and its targets at the
    /// stance. Only between rallies, after a fall: the one place the arena moves a humanoid by
    /// hand. A no-op in carriage mode (no free root). Allocates nothing.
    pub fn stand_up(&mut self, side: Side, stance: &[f32]) {
        let h = &mut self.humanoids[side.index()];
        if h.carriage.is_some() {
            return;
        }
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        let root = m.root().joint();
        let (coords, rot) = (root.coords(), root.joint_rot());
        let start = h.start_pose;
        let disp = &mut h.impulse_response;
        disp.fill(0.0);
        for k in 0..3 {
            disp[k] = start.translation[k] - coords[k];
        }
        let turn = (start.rotation * rot.inverse()).to_scaled_axis();
        for k in 0..3 {
            disp[3 + k] = turn[k];
        }
        for (j, &q_stance) in h.joints.iter().zip(stance) {
            if let JointRef::Live { link, dof, .. } = *j {
                let q = m
                    .link(link)
                    .map(|l| l.joint().coords()[REVOLUTE_AXIS])
                    .unwrap_or(q_stance);
                disp[dof] = q_stance - q;
            }
        }
        m.apply_displacements(disp.as_slice());
        m.generalized_velocity_mut().fill(0.0);
        // `false`: the root's new coordinates, not its rigid body's old pose.
        m.forward_kinematics(&self.bodies, false);
        m.update_rigid_bodies(&mut self.bodies, false);
        for i in 0..m.num_links() {
            if let Some(rb) = m
                .link(i)
                .and_then(|l| self.bodies.get_mut(l.rigid_body_handle()))
            {
                rb.set_linvel(Vector::ZERO, false);
                rb.set_angvel(Vector::ZERO, false);
            }
        }
        h.targets.copy_from_slice(stance);
        h.servo_memory.fill(ServoMemory::default());
    }
}
