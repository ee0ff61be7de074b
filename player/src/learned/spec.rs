//! What a checkpoint is ([`PolicySpec`]) and how a policy's output becomes targets within the
//! robot's ranges ([`ActionLimits`], [`apply_residual`]).

use arena::robot::RobotModel;
use arena::{Action, ArenaConfig};
use serde::{Deserialize, Serialize};
pub use vocab::{FlatPose, PolicyFamily};

use super::checkpoint::CheckpointError;
use super::family::{self, Decision, Family};
use super::history::PREDICTOR_IN;
use crate::policy::ActorCriticConfig;

/// What a checkpoint is: family, network shape, action scales, the robot it drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicySpec {
    /// What the network drives (stored by name in the checkpoint; an unknown name does not
    /// load).
    pub family: PolicyFamily,
    /// The robot (its name in the arena config).
    pub robot: String,
    /// Observation features.
    pub obs_dim: usize,
    /// Action dimensions.
    pub act_dim: usize,
    /// Hidden layers of actor and critic.
    pub hidden: Vec<usize>,
    /// Joint residual per unit of action (rad). TTRL scales absolute joint targets by 0.25
    /// around the default pose (PHYSICS.md); a residual on the striker's targets needs less.
    pub joint_residual_rad: f32,
    /// Carriage residual per unit of action (m for x and y, rad for yaw).
    pub base_residual: f32,
    /// The pose the flat families' actions are offsets from (their zero action); the stance
    /// for the others and for checkpoints written before the field existed.
    #[serde(default)]
    pub flat_pose: FlatPose,
    /// Each unit action is clamped to `[-action_bound, action_bound]` before it is scaled: 1
    /// for every family by default and for checkpoints written before the field existed. A
    /// flat family may take more (`learner train --action-bound`, at most
    /// [`ACTION_BOUND_MAX`]): at 1 its range around the upright pose (0.25 rad per joint, 0.3
    /// m of carriage) cannot hold the planner's strokes, which return 0.0 % of 200 narrowed
    /// serves clamped to it and 85.5 % clamped to 4 units (`cargo run --release -p worker
    /// --example flat_box -- 200 1 2 4 0`, docs/results/learning.md).
    #[serde(default = "unit_action_bound")]
    pub action_bound: f32,
}

/// The largest [`PolicySpec::action_bound`] a checkpoint may carry: at the flat scales, 2 rad
/// of joint offset, more than the planner's strokes ask for (about 1.1-1.4 rad, `flat_box`).
pub const ACTION_BOUND_MAX: f32 = 8.0;

fn unit_action_bound() -> f32 {
    1.0
}

impl PolicySpec {
    /// A spec of `family` for `robot` with `dims` (observations, actions), `hidden` layers and
    /// `residual` scales (joint rad, carriage m and rad per unit action), offset from the
    /// stance with unit action bounds: what [`Family::spec`] builds.
    pub fn new(
        family: PolicyFamily,
        robot: &str,
        dims: (usize, usize),
        hidden: Vec<usize>,
        residual: (f32, f32),
    ) -> Self {
        Self {
            family,
            robot: robot.into(),
            obs_dim: dims.0,
            act_dim: dims.1,
            hidden,
            joint_residual_rad: residual.0,
            base_residual: residual.1,
            flat_pose: FlatPose::Stance,
            action_bound: 1.0,
        }
    }

    /// The spec of `family` for a robot of `n_joints` joints ([`Family::spec`]).
    pub fn for_family(
        family: PolicyFamily,
        robot: &str,
        n_joints: usize,
        hidden: Vec<usize>,
    ) -> Self {
        family::of(family).spec(robot, n_joints, hidden)
    }

    /// The hierarchical family's spec.
    pub fn hierarchical(robot: &str, n_joints: usize, hidden: Vec<usize>) -> Self {
        Self::for_family(PolicyFamily::Hierarchical, robot, n_joints, hidden)
    }

    /// The strike-residual family's spec (its sizes do not depend on the robot's joints).
    pub fn strike_residual(robot: &str, hidden: Vec<usize>) -> Self {
        Self::for_family(PolicyFamily::StrikeResidual, robot, 0, hidden)
    }

    /// The flat reactive family's spec.
    pub fn flat_reactive(robot: &str, n_joints: usize, hidden: Vec<usize>) -> Self {
        Self::for_family(PolicyFamily::FlatReactive, robot, n_joints, hidden)
    }

    /// This spec's family.
    pub fn kind(&self) -> &'static dyn Family {
        family::of(self.family)
    }

    /// When this spec's family decides.
    pub fn decision(&self) -> Decision {
        self.kind().decision()
    }

    /// This spec with its flat actions offset from `pose` (the families without the
    /// striker; the others keep the stance).
    pub fn with_flat_pose(mut self, pose: FlatPose) -> Self {
        if !self.kind().uses_striker() {
            self.flat_pose = pose;
        }
        self
    }

    /// This spec with its flat actions clamped to `[-bound, bound]` units (the families
    /// without the striker; the others keep 1). Refused unless `bound` is finite and within
    /// 1..=[`ACTION_BOUND_MAX`].
    pub fn with_action_bound(mut self, bound: f32) -> Result<Self, CheckpointError> {
        check_action_bound(bound)?;
        if !self.kind().uses_striker() {
            self.action_bound = bound;
        }
        Ok(self)
    }

    /// The joint targets of this policy's zero action on `robot` in `arena`: the flat pose
    /// for the families without the striker, the stance (the striker's fallback) for the
    /// others.
    pub fn zero_pose(&self, robot: &RobotModel, arena: &ArenaConfig) -> Vec<f32> {
        match self.flat_pose {
            FlatPose::Upright if !self.kind().uses_striker() => {
                arena::scripted::upright_pose(robot, arena)
            }
            _ => robot.stance(),
        }
    }

    /// The (observation, action) sizes of this family on a robot of `n_joints` joints.
    pub fn dims_for(&self, n_joints: usize) -> (usize, usize) {
        let s = Self::for_family(self.family, &self.robot, n_joints, vec![]);
        (s.obs_dim, s.act_dim)
    }

    /// The network config.
    pub fn net(&self) -> ActorCriticConfig {
        let predictor_in = if self.kind().predictive() {
            PREDICTOR_IN
        } else {
            0
        };
        ActorCriticConfig::new(self.obs_dim, self.act_dim)
            .with_hidden(self.hidden.clone())
            .with_predictor_in(predictor_in)
    }
}

/// The ranges an action must stay in: joint limits and the carriage's x, y and yaw ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionLimits {
    /// Lower joint limits (rad).
    pub lower: Vec<f32>,
    /// Upper joint limits (rad).
    pub upper: Vec<f32>,
    /// Carriage target ranges: x, y (m) and yaw (rad).
    pub base: [[f32; 2]; 3],
}

impl ActionLimits {
    /// The limits of `robot` in `arena`.
    pub fn of(robot: &RobotModel, arena: &ArenaConfig) -> Self {
        let rc = &arena.robot;
        let r = |v: [f64; 2]| [v[0] as f32, v[1] as f32];
        Self {
            lower: robot.joints.iter().map(|j| j.lower as f32).collect(),
            upper: robot.joints.iter().map(|j| j.upper as f32).collect(),
            base: [
                r(rc.carriage_x_m),
                r(rc.carriage_y_m),
                r(rc.carriage_yaw_rad),
            ],
        }
    }
}

/// Whether `bound` is a unit-action bound a spec may carry.
pub(crate) fn check_action_bound(bound: f32) -> Result<(), CheckpointError> {
    if (1.0..=ACTION_BOUND_MAX).contains(&bound) {
        Ok(())
    } else {
        Err(CheckpointError::Format(format!(
            "action bound {bound} is not within 1..={ACTION_BOUND_MAX}"
        )))
    }
}

/// Adds scaled residuals (each clamped to the spec's `[-action_bound, action_bound]` first)
/// to a base action, keeping every target within its range.
pub fn apply_residual(
    base: &Action,
    residual: &[f32],
    spec: &PolicySpec,
    limits: &ActionLimits,
) -> Action {
    let n = base.joint_targets.len();
    let mut a = base.clone();
    for (k, (t, r)) in a.joint_targets.iter_mut().zip(residual).enumerate() {
        let r = r.clamp(-spec.action_bound, spec.action_bound) * spec.joint_residual_rad;
        *t = (*t + r).clamp(limits.lower[k], limits.upper[k]);
    }
    for ((t, r), range) in a
        .base_target
        .iter_mut()
        .zip(&residual[n..])
        .zip(limits.base)
    {
        let r = r.clamp(-spec.action_bound, spec.action_bound) * spec.base_residual;
        *t = (*t + r).clamp(range[0], range[1]);
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::{Checkpoint, FLAT_BASE_SCALE, FLAT_JOINT_SCALE_RAD};
    use burn::prelude::*;

    #[test]
    fn a_spec_without_a_flat_pose_reads_as_the_stance_and_only_flat_families_take_another() {
        let flat = PolicySpec::flat_reactive("g1", 4, vec![8]);
        let mut json = serde_json::to_value(&flat).unwrap();
        json.as_object_mut().unwrap().remove("flat_pose");
        let old: PolicySpec = serde_json::from_value(json).unwrap();
        assert_eq!(
            old.flat_pose,
            FlatPose::Stance,
            "a spec written before the field"
        );
        assert_eq!(
            flat.clone().with_flat_pose(FlatPose::Upright).flat_pose,
            FlatPose::Upright
        );
        let h = PolicySpec::hierarchical("g1", 4, vec![8]).with_flat_pose(FlatPose::Upright);
        assert_eq!(
            h.flat_pose,
            FlatPose::Stance,
            "the striker families keep the stance"
        );
        let mut bad = serde_json::to_value(&flat).unwrap();
        bad["flat_pose"] = "sideways".into();
        assert!(serde_json::from_value::<PolicySpec>(bad).is_err());
    }

    #[test]
    fn the_action_bound_defaults_to_one_clamps_flat_actions_and_is_refused_outside_its_range() {
        let flat = PolicySpec::flat_reactive("g1", 2, vec![8]);
        let mut json = serde_json::to_value(&flat).unwrap();
        json.as_object_mut().unwrap().remove("action_bound");
        let old: PolicySpec = serde_json::from_value(json).unwrap();
        assert_eq!(old.action_bound, 1.0, "a spec written before the field");
        let wide = flat.clone().with_action_bound(4.0).unwrap();
        assert_eq!(wide.action_bound, 4.0);
        let h = PolicySpec::hierarchical("g1", 2, vec![8]).with_action_bound(4.0);
        assert_eq!(h.unwrap().action_bound, 1.0, "the striker families keep 1");
        for bad in [0.5, 8.5, f32::NAN, f32::INFINITY] {
            assert!(flat.clone().with_action_bound(bad).is_err(), "{bad}");
        }
        let limits = ActionLimits {
            lower: vec![-10.0; 2],
            upper: vec![10.0; 2],
            base: [[-5.0, 5.0]; 3],
        };
        let base = Action::hold(&[0.0, 0.0]);
        let joint0 = |spec: &PolicySpec, a: f32| {
            apply_residual(&base, &[a, 0.0, a, 0.0, 0.0], spec, &limits)
        };
        let s = FLAT_JOINT_SCALE_RAD;
        assert!((joint0(&flat, 3.0).joint_targets[0] - s).abs() < 1e-6);
        assert!((joint0(&wide, 3.0).joint_targets[0] - 3.0 * s).abs() < 1e-6);
        assert!((joint0(&wide, 10.0).joint_targets[0] - 4.0 * s).abs() < 1e-6);
        assert!((joint0(&wide, -10.0).base_target[0] + 4.0 * FLAT_BASE_SCALE).abs() < 1e-6);
        // A checkpoint carrying an absurd bound does not load.
        let device = Device::default();
        let mut spec = flat.clone();
        spec.action_bound = 100.0;
        let bytes = Checkpoint::init(spec, &device).to_bytes().unwrap();
        let err = Checkpoint::from_bytes(&bytes, None, &device).unwrap_err();
        assert!(err.to_string().contains("action bound"), "{err}");
    }
}
