//! The strike-residual family: one correction of the planner's strike (blade position,
//! velocity and normal, strike time) per incoming ball, decided shortly before the strike.

use arena::{Action, Observation};
use vocab::PolicyFamily;

use super::{Decision, Family};
use crate::learned::spec::{ActionLimits, PolicySpec};
use crate::striker::{StrikeAdjust, Striker};

/// The strike-residual family decides its correction at the first control step of an incoming
/// ball whose planned strike is at most this far ahead (s): late enough for the plan to have
/// settled (the planner's strike-point prediction is 1.02 cm median / 2.21 cm p95 off at 0.3 s
/// before the strike, against 2.79 / 8.79 cm at 0.5 s; docs/results/planner.md), early enough
/// for the approach (`PlannerConfig::approach_s`) to follow the corrected path. A plan first
/// made later is decided at once.
pub const STRIKE_DECIDE_TAU_S: f64 = 0.3;
/// Strike-residual action scales per unit of action (each action clamped to [-1, 1]): blade
/// position (m), blade velocity (m/s), normal yaw and pitch (rad), strike time (s). Chosen to
/// cover the planner's measured errors at the strike (docs/results/planner.md, serves): the
/// strike point's p95 prediction error at 0.3 s (2.2 cm), the outgoing speed ratio's p10-p90
/// (0.90-1.06, about 0.3 m/s at 4 m/s), twice the outgoing yaw and elevation errors' p10-p90
/// (about 2-3 degrees, 0.05 rad), the contact-time error's median (9 ms).
pub const STRIKE_SCALES: [f64; 9] = [0.03, 0.03, 0.03, 0.3, 0.3, 0.3, 0.1, 0.1, 0.01];
/// Actions of the strike-residual family.
pub const STRIKE_ACT_LEN: usize = STRIKE_SCALES.len();
/// Features the strike-residual family sees.
pub const STRIKE_OBS_LEN: usize = 29;

/// The strike-residual family's features when the striker's plan for the current ball is due
/// for a decision (see [`STRIKE_DECIDE_TAU_S`]; None otherwise, or once a correction is set):
/// the planned ball position, incoming velocity and spin at the strike, the blade's planned
/// position, normal and velocity, the landing target, the time to the strike, the hand
/// (1 forehand), the carriage now and its planned target (own frame).
pub fn strike_obs(obs: &Observation, striker: &Striker) -> Option<Vec<f32>> {
    if !obs.in_play || striker.adjust().is_some() {
        return None;
    }
    let p = striker.plan()?;
    let tau = p.t_strike_s - obs.t_s;
    if tau > STRIKE_DECIDE_TAU_S || tau <= 0.0 {
        return None;
    }
    let carriage = [0, 1, 2].map(|i| f64::from(obs.carriage[i]));
    let mut x = Vec::with_capacity(STRIKE_OBS_LEN);
    for v in [
        p.ball_pos,
        p.ball_vel_in,
        p.ball_spin_in,
        p.paddle_pos,
        p.paddle_normal,
        p.paddle_vel,
        p.target,
    ] {
        x.extend(v.iter().map(|&c| c as f32));
    }
    x.push(tau as f32);
    x.push(if p.forehand { 1.0 } else { 0.0 });
    x.extend(carriage.iter().map(|&c| c as f32));
    x.extend(p.base_target.unwrap_or(carriage).iter().map(|&c| c as f32));
    debug_assert_eq!(x.len(), STRIKE_OBS_LEN);
    Some(x)
}

/// The strike correction of an action (each component clamped to [-1, 1], then scaled by
/// [`STRIKE_SCALES`]).
pub fn strike_adjust(action: &[f32]) -> StrikeAdjust {
    let a = |k: usize| {
        f64::from(action.get(k).copied().unwrap_or(0.0).clamp(-1.0, 1.0)) * STRIKE_SCALES[k]
    };
    StrikeAdjust {
        pos_m: [a(0), a(1), a(2)],
        vel_mps: [a(3), a(4), a(5)],
        normal_rad: [a(6), a(7)],
        time_s: a(8),
    }
}

/// The strike-residual family.
#[derive(Debug, Clone, Copy)]
pub struct StrikeResidual;

impl Family for StrikeResidual {
    fn id(&self) -> PolicyFamily {
        PolicyFamily::StrikeResidual
    }

    /// Scales [`STRIKE_SCALES`]; the joint and carriage residual fields are unused (0).
    fn spec(&self, robot: &str, _n_joints: usize, hidden: Vec<usize>) -> PolicySpec {
        PolicySpec::new(
            self.id(),
            robot,
            (STRIKE_OBS_LEN, STRIKE_ACT_LEN),
            hidden,
            (0.0, 0.0),
        )
    }

    fn decision(&self) -> Decision {
        Decision::PerBall
    }

    fn uses_striker(&self) -> bool {
        true
    }

    fn observe(
        &self,
        obs: &Observation,
        striker: Option<&Striker>,
        _base: &Action,
        out: &mut Vec<f32>,
    ) -> bool {
        out.clear();
        match striker.and_then(|s| strike_obs(obs, s)) {
            Some(x) => {
                out.extend_from_slice(&x);
                true
            }
            None => false,
        }
    }

    fn to_action(
        &self,
        base: &Action,
        action: &[f32],
        _spec: &PolicySpec,
        _limits: &ActionLimits,
        striker: Option<&mut Striker>,
    ) -> Action {
        if let Some(s) = striker {
            s.set_adjust(strike_adjust(action));
        }
        base.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_strike_correction_turns_the_normal_and_clamps_its_action() {
        use crate::plan::StrikePlan;
        let plan = StrikePlan {
            t_strike_s: 1.0,
            ball_pos: [0.0; 3],
            ball_vel_in: [0.0; 3],
            ball_spin_in: [0.0; 3],
            ball_vel_out: [0.0; 3],
            ball_vel_cmd: [0.0; 3],
            paddle_pos: [-1.5, 0.1, 1.0],
            paddle_normal: [1.0, 0.0, 0.0],
            paddle_vel: [3.0, 0.0, 1.0],
            forehand: true,
            target: [0.0; 3],
            base_target: None,
        };
        let a = strike_adjust(&[1.0, -2.0, 0.0, 0.5, 0.0, 0.0, 1.0, 0.0, -1.0]);
        assert_eq!(
            a.pos_m,
            [0.03, -0.03, 0.0],
            "each action clamped to [-1, 1]"
        );
        let (t, p, v, n) = a.apply(&plan);
        assert!((t - 0.99).abs() < 1e-12);
        assert!((p - nalgebra::Vector3::new(-1.47, 0.07, 1.0)).norm() < 1e-12);
        assert!((v - nalgebra::Vector3::new(3.15, 0.0, 1.0)).norm() < 1e-12);
        // 0.1 rad of yaw turns the +x normal toward +y.
        assert!((n - nalgebra::Vector3::new(0.1f64.cos(), 0.1f64.sin(), 0.0)).norm() < 1e-12);
        let pitch = strike_adjust(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        let (_, _, _, n) = pitch.apply(&plan);
        assert!(
            (n.norm() - 1.0).abs() < 1e-12 && n.z < 0.0 && n.y == 0.0,
            "{n:?}"
        );
    }
}
