//! The hierarchical family (HITTER's): per-step residuals on the scripted striker's joint
//! and carriage targets, so learning starts from the planner's skill.

use arena::{Action, Observation};
use vocab::PolicyFamily;

use super::Family;
use crate::learned::spec::PolicySpec;
use crate::striker::Striker;

/// Longest time to strike the observation carries (s); later strikes read as this.
pub const TAU_OBS_MAX_S: f32 = 2.0;

/// Features the hierarchical policy sees for a robot of `n_joints` joints.
pub fn hierarchical_obs_len(n_joints: usize) -> usize {
    Observation::flat_len(n_joints) + n_joints + 3 + 5
}

/// Actions of the hierarchical policy: a residual per joint and three carriage residuals.
pub fn hierarchical_act_len(n_joints: usize) -> usize {
    n_joints + 3
}

/// Writes the hierarchical observation: the flat observation, the striker's action (joint and
/// carriage targets), and its plan (1 if a strike is planned, the blade's strike position in the
/// own frame, the time to strike clamped to [0, `TAU_OBS_MAX_S`]).
pub fn hierarchical_obs(obs: &Observation, striker: &Striker, base: &Action, out: &mut Vec<f32>) {
    let flat = Observation::flat_len(obs.joint_pos.len());
    out.clear();
    out.resize(flat, 0.0);
    obs.write_flat(&mut out[..flat]);
    out.extend_from_slice(&base.joint_targets);
    out.extend_from_slice(&base.base_target);
    match striker.plan() {
        Some(p) => {
            out.push(1.0);
            out.extend(p.paddle_pos.iter().map(|&x| x as f32));
            out.push(((p.t_strike_s - obs.t_s) as f32).clamp(0.0, TAU_OBS_MAX_S));
        }
        None => out.extend_from_slice(&[0.0; 5]),
    }
}

/// The hierarchical family.
#[derive(Debug, Clone, Copy)]
pub struct Hierarchical;

impl Family for Hierarchical {
    fn id(&self) -> PolicyFamily {
        PolicyFamily::Hierarchical
    }

    fn spec(&self, robot: &str, n_joints: usize, hidden: Vec<usize>) -> PolicySpec {
        PolicySpec::new(
            self.id(),
            robot,
            (
                hierarchical_obs_len(n_joints),
                hierarchical_act_len(n_joints),
            ),
            hidden,
            (0.1, 0.1),
        )
    }

    fn uses_striker(&self) -> bool {
        true
    }

    fn observe(
        &self,
        obs: &Observation,
        striker: Option<&Striker>,
        base: &Action,
        out: &mut Vec<f32>,
    ) -> bool {
        let Some(s) = striker else { return false };
        hierarchical_obs(obs, s, base, out);
        true
    }
}
