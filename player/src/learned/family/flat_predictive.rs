//! The flat predictive family: the flat reactive input plus the online ball predictor's
//! future ball position ([`crate::learned::BallHistory`]).

use arena::{Action, Observation};
use vocab::PolicyFamily;

use super::flat_reactive::FlatReactive;
use super::{Decision, Family};
use crate::learned::spec::{ActionLimits, PolicySpec};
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

    fn decision(&self) -> Decision {
        Decision::PerStep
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

    fn to_action(
        &self,
        base: &Action,
        action: &[f32],
        spec: &PolicySpec,
        limits: &ActionLimits,
        striker: Option<&mut Striker>,
    ) -> Action {
        FlatReactive.to_action(base, action, spec, limits, striker)
    }
}
