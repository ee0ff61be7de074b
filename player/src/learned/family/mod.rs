//! Policy families behind one trait: what a network observes, what its output does, and when
//! it decides. Every caller (the [`PolicyPlayer`](super::PolicyPlayer), the worker's
//! recorder, `learner train`, league training and the demo) asks a family through
//! [`Family`] instead of branching on its name.
//!
//! Adding a family: a file here with a unit struct implementing [`Family`], its line in
//! [`of`], and its name in `vocab::PolicyFamily` (the closed set the wire and checkpoints
//! carry).

mod flat_predictive;
mod flat_reactive;
mod hierarchical;
mod strike_residual;

pub use flat_predictive::FlatPredictive;
pub use flat_reactive::{FLAT_BASE_SCALE, FLAT_JOINT_SCALE_RAD, FlatReactive, flat_obs};
pub use hierarchical::{
    Hierarchical, TAU_OBS_MAX_S, hierarchical_act_len, hierarchical_obs, hierarchical_obs_len,
};
pub use strike_residual::{
    STRIKE_ACT_LEN, STRIKE_DECIDE_TAU_S, STRIKE_OBS_LEN, STRIKE_SCALES, StrikeResidual,
    strike_adjust, strike_obs,
};

use arena::{Action, Observation};
use vocab::PolicyFamily;

use super::spec::{ActionLimits, PolicySpec, apply_residual};
use crate::striker::Striker;

/// When a family's network decides, which fixes what the worker records and how the
/// learner prepares its batches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Every control step: rows are steps, advantages by GAE over the rally (per-step PPO,
    /// `learner::train`).
    PerStep,
    /// Once per incoming ball: rows are balls, each its own episode whose reward is that
    /// ball's outcome (a contextual bandit, `learner::strike`).
    PerBall,
}

/// One policy family.
pub trait Family: Sync {
    /// Its name in the closed set.
    fn id(&self) -> PolicyFamily;

    /// Its spec for a robot of `n_joints` joints: observation and action sizes, action
    /// scales (the flat pose stance, action bound 1).
    fn spec(&self, robot: &str, n_joints: usize, hidden: Vec<usize>) -> PolicySpec;

    /// When it decides (by default every control step).
    fn decision(&self) -> Decision {
        Decision::PerStep
    }

    /// Whether it plays through the scripted striker: the striker's action is the base its
    /// output corrects, and the flat pose and action bound do not apply.
    fn uses_striker(&self) -> bool;

    /// Whether its input ends with the online ball predictor's predicted ball position (3
    /// features after [`Family::observe`]'s).
    fn predictive(&self) -> bool {
        false
    }

    /// Whether `learner train` runs the contact curriculum for it (families that have to
    /// learn to reach the ball at all).
    fn contact_curriculum(&self) -> bool {
        !self.uses_striker()
    }

    /// Whether a league learner (`learner --coordinator`, `league demo --learn`) trains it;
    /// otherwise it trains locally only (`learner train`).
    fn league_trainable(&self) -> bool {
        self.uses_striker()
    }

    /// Writes this step's features into `out` (cleared first) and returns true when the
    /// network decides at this step; `striker` is the player's striker (for the families
    /// that use one) after it acted, and `base` its action or the zero pose's hold.
    fn observe(
        &self,
        obs: &Observation,
        striker: Option<&Striker>,
        base: &Action,
        out: &mut Vec<f32>,
    ) -> bool;

    /// The arena action of the network's `action` (policy units) on top of `base`, kept
    /// within `limits`: by default the spec's scaled residuals added to `base`
    /// ([`apply_residual`]); a family that corrects the striker's plan sets it on `striker`
    /// and returns `base`, the correction acting from the next step.
    fn to_action(
        &self,
        base: &Action,
        action: &[f32],
        spec: &PolicySpec,
        limits: &ActionLimits,
        _striker: Option<&mut Striker>,
    ) -> Action {
        apply_residual(base, action, spec, limits)
    }
}

/// The family named `id`: the registry, one line per family.
pub fn of(id: PolicyFamily) -> &'static dyn Family {
    match id {
        PolicyFamily::Hierarchical => &Hierarchical,
        PolicyFamily::StrikeResidual => &StrikeResidual,
        PolicyFamily::FlatReactive => &FlatReactive,
        PolicyFamily::FlatPredictive => &FlatPredictive,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_family_is_registered_under_its_own_name_with_sizes_that_fit_its_spec() {
        for &id in PolicyFamily::ALL {
            let f = of(id);
            assert_eq!(f.id(), id);
            let spec = f.spec("g1", 29, vec![8]);
            assert_eq!(spec.family, id);
            assert_eq!(spec.dims_for(29), (spec.obs_dim, spec.act_dim));
            assert!(spec.obs_dim > 0 && spec.act_dim > 0, "{id}");
            // Only per-step families run without the striker's plan to decide on.
            if f.decision() == Decision::PerBall {
                assert!(f.uses_striker(), "{id}");
            }
        }
    }
}
