//! The flat reactive family (the k1_tt report's reactive policy): joint and carriage
//! targets around a pose from the observation alone, no planner.

use arena::{Action, Observation};
use vocab::PolicyFamily;

use super::Family;
use crate::learned::spec::PolicySpec;
use crate::striker::Striker;

/// Joint target scale of the flat family around the default pose (rad per unit action; TTRL's
/// action scale 0.25, PHYSICS.md).
pub const FLAT_JOINT_SCALE_RAD: f32 = 0.25;
/// Carriage target scale of the flat family around the anchor (m, m, rad per unit action).
pub const FLAT_BASE_SCALE: f32 = 0.3;

/// The flat family's observation: the player's flattened observation alone (the k1_tt report's
/// reactive policy: proprioception and the current ball state).
pub fn flat_obs(obs: &Observation, out: &mut Vec<f32>) {
    out.clear();
    out.resize(Observation::flat_len(obs.joint_pos.len()), 0.0);
    obs.write_flat(out);
}

/// The flat reactive family.
#[derive(Debug, Clone, Copy)]
pub struct FlatReactive;

impl Family for FlatReactive {
    fn id(&self) -> PolicyFamily {
        PolicyFamily::FlatReactive
    }

    fn spec(&self, robot: &str, n_joints: usize, hidden: Vec<usize>) -> PolicySpec {
        PolicySpec::new(
            self.id(),
            robot,
            (Observation::flat_len(n_joints), n_joints + 3),
            hidden,
            (FLAT_JOINT_SCALE_RAD, FLAT_BASE_SCALE),
        )
    }

    fn uses_striker(&self) -> bool {
        false
    }

    fn observe(
        &self,
        obs: &Observation,
        _striker: Option<&Striker>,
        _base: &Action,
        out: &mut Vec<f32>,
    ) -> bool {
        flat_obs(obs, out);
        true
    }
}
