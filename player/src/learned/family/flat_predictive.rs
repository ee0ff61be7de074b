//! The flat predictive family: the flat reactive input plus the online ball predictor's
//! future ball position ([`crate::learned::BallHistory`]).

use arena::{Action, Observation};
use vocab::PolicyFamily;

use super::Family;
use super::flat_reactive::FlatReactive;
use crate::learned::spec::PolicySpec;
use crate::striker::Striker;

/// The flat predictive family.
#[derive(Debug, Clone, Copy)]
pub struct FlatPredictive;

impl Family for FlatPredictive {
    fn id(&self) -> PolicyFamily {
        PolicyFamily::FlatPredictive
    }

    fn spec(&self, robot: &str, n_joints: usize, hidden: Vec<usize>) -> PolicySpec {
        PolicySpec {
            family: self.id(),
            obs_dim: Observation::flat_len(n_joints) + 3,
            ..FlatReactive.spec(robot, n_joints, hidden)
        }
    }

    fn uses_striker(&self) -> bool {
        false
    }

    fn predictive(&self) -> bool {
        true
    }

    fn observe(
        &self,
        obs: &Observation,
        striker: Option<&Striker>,
        base: &Action,
        out: &mut Vec<f32>,
    ) -> bool {
        FlatReactive.observe(obs, striker, base, out)
    }
}
