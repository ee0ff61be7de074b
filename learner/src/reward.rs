//! Rewards: one function from a step's physics signals ([`player::signals::StepSignals`]) and
//! the policy's actions to weighted terms, shared by the local trainer and the league learner.
//! Every weight is a field of [`RewardConfig`] with its source. Shaping terms (contact,
//! touchpoint, future touchpoint) are rates per second of play and scale with the control step;
//! event terms (contact, valid return, net clearance and landing at the contact, a lost point)
//! are paid once; regularisers are per step.

use player::signals::StepSignals;
use serde::{Deserialize, Serialize};

/// Reward terms and weights. Defaults from PHYSICS.md (TTRL's K1 config and the k1_tt report's
/// strict return profile) where they give them, else chosen and said so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Contact shaping `clip((tau - d) / tau, 0, 1)` on the step's closest blade-ball distance
    /// `d`, while a rally comes toward the player (TTRL: contact 150), per second of play.
    pub contact_shaping: f32,
    /// Threshold tau of the contact and touchpoint shaping (m). TTRL's curricula start at
    /// 0.35 m; the strict threshold is 0.05 m.
    pub contact_tau_m: f32,
    /// Touchpoint alignment `clip((tau - e) / tau, 0, 1)` on the axis-weighted blade-ball
    /// offset `e` (x 1.0, y 1.5, z 3.0) while the ball flies toward the player, per second
    /// (the strict return profile: touchpoint 100).
    pub touchpoint: f32,
    /// Predictive touchpoint shaping: the same kernel on the axis-weighted offset between the
    /// blade and the ball predictor's future ball position, per second (the report's
    /// `reward_future_dis_ee`; TTRL's future-EE weight is 2 per step at 50 Hz, i.e. 100 per
    /// second). Paid only by runs with predictive shaping (`learner train --shaping
    /// predictive`), which compute the offset.
    pub future_touchpoint: f32,
    /// A real paddle-ball collision of this player (an event; contact is not a return).
    pub contact_event: f32,
    /// Pay `contact_event` only for a contact after which the ball moves toward the opponent
    /// (its velocity at the contact step's end; chosen, default false: TTRL pays every contact).
    pub contact_event_forward_only: bool,
    /// A valid return (the referee's event: the ball bounced on the opponent's half after this
    /// player's stroke; TTRL: table_success 100).
    pub table_success: f32,
    /// At a contact, `w * exp(-(e / std)^2)` on the predicted height error at the net plane
    /// (TTRL: pass_net 100, std 0.4).
    pub pass_net: f32,
    /// At a contact, `w * exp(-(e / std)^2)` on the predicted landing point's distance from
    /// the target (TTRL: landing 60; its std is not given, so pass_net's is used).
    pub landing: f32,
    /// Width of the net-clearance and landing kernels (m; TTRL's pass_net std 0.4).
    pub post_contact_std_m: f32,
    /// At a contact, `w * clip(v / return_speed_target_mps, -1, 1)` on the ball's velocity
    /// `v` toward the opponent at the contact step's end: unlike the net and landing kernels,
    /// which pay nothing until a predicted flight reaches the net, it grades a ball that
    /// leaves backward below one that leaves forward (chosen; TTRL has no such term, so the
    /// default is 0: off).
    pub return_velocity: f32,
    /// The outgoing speed toward the opponent at which `return_velocity` pays in full (m/s;
    /// chosen: the serve machine's slowest launch, PHYSICS.md, so a return crosses the table
    /// about as a serve does).
    pub return_speed_target_mps: f32,
    /// At a contact, `w * (1 - 2 a / pi)` on the angle `a` between the blade's face normal
    /// (just before the contact, in the player's own frame) and the target normal: 1 facing the
    /// target, 0 at a right angle, -1 facing away, linear in the angle so a blade far off the
    /// target still learns which way to turn (the k1_tt report's "paddle face orientation at
    /// contact", PHYSICS.md; TTRL has no such term, so the default is 0: off).
    pub face_orientation: f32,
    /// Elevation of the target face normal above the horizontal, the normal pointing toward
    /// the opponent with no sideways component (degrees; 16: the planner's median blade normal
    /// at its contacts, x 0.96 and z 0.28 in its own frame, docs/results/learning.md, "The
    /// upright pose").
    pub face_target_elevation_deg: f32,
    /// At a contact, `-w * clip(-vz / downward_speed_full_mps, 0, 1)` on the ball's vertical
    /// velocity `vz` at the contact step's end: a penalty on a ball sent downward, nothing for
    /// one that leaves level or rising (the k1_tt report's "penalties for downward returns";
    /// default 0: off).
    pub downward_return: f32,
    /// The downward speed at which `downward_return` costs in full (m/s; 1: the upright flat
    /// run's own-half returns left at a median vz of -1.07 m/s, docs/results/learning.md).
    pub downward_speed_full_mps: f32,
    /// Losing a point (the referee's award), a fault penalty (chosen: a fifth of a return).
    pub point_lost: f32,
    /// Action rate: `-w * |a_t - a_{t-1}|^2` on the policy's actions (per step; chosen).
    pub action_rate: f32,
    /// Action size: `-w * |a_t|^2`, keeping a residual policy near the planner and a flat one
    /// near the stance (per step; chosen).
    pub residual: f32,
    /// Torque: `-w * mean((tau / effort)^2)` of the PD law's torque estimate (per step; chosen
    /// so a joint held at its effort limit costs about one action-rate unit).
    pub torque: f32,
    /// Joint limits: `-w` per radian inside the last 5 % of a joint's range (per step; chosen).
    pub joint_limit: f32,
    /// The strike-residual family's reward for a ball it decided: paid when the referee's
    /// valid return of that ball follows, 0 otherwise (1, so the critic's value is the ball's
    /// return probability; the family's only term, as its decision has no steps to shape).
    pub strike_valid_return: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            contact_shaping: 150.0,
            contact_tau_m: 0.35,
            touchpoint: 100.0,
            future_touchpoint: 100.0,
            contact_event: 150.0,
            contact_event_forward_only: false,
            table_success: 100.0,
            pass_net: 100.0,
            landing: 60.0,
            post_contact_std_m: 0.4,
            return_velocity: 0.0,
            return_speed_target_mps: 5.0,
            face_orientation: 0.0,
            face_target_elevation_deg: 16.0,
            downward_return: 0.0,
            downward_speed_full_mps: 1.0,
            point_lost: -20.0,
            action_rate: 0.05,
            residual: 0.05,
            torque: 0.05,
            joint_limit: 1.0,
            strike_valid_return: 1.0,
        }
    }
}

/// The reward terms of one step (or their sums and means, for logging).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RewardTerms {
    /// Contact shaping.
    pub contact_shaping: f32,
    /// Touchpoint alignment.
    pub touchpoint: f32,
    /// Predictive touchpoint shaping.
    pub future_touchpoint: f32,
    /// Contact events.
    pub contact_event: f32,
    /// Valid returns.
    pub table_success: f32,
    /// Predicted net clearance at contacts.
    pub pass_net: f32,
    /// Predicted landing at contacts.
    pub landing: f32,
    /// Outgoing ball velocity at contacts.
    pub return_velocity: f32,
    /// Blade face orientation at contacts.
    pub face_orientation: f32,
    /// Downward balls at contacts.
    pub downward_return: f32,
    /// Lost points.
    pub point_lost: f32,
    /// Action rate.
    pub action_rate: f32,
    /// Action size.
    pub residual: f32,
    /// Torque estimate.
    pub torque: f32,
    /// Joint limits.
    pub joint_limit: f32,
}

impl RewardTerms {
    fn fields(&mut self) -> [&mut f32; 15] {
        [
            &mut self.contact_shaping,
            &mut self.touchpoint,
            &mut self.future_touchpoint,
            &mut self.contact_event,
            &mut self.table_success,
            &mut self.pass_net,
            &mut self.landing,
            &mut self.return_velocity,
            &mut self.face_orientation,
            &mut self.downward_return,
            &mut self.point_lost,
            &mut self.action_rate,
            &mut self.residual,
            &mut self.torque,
            &mut self.joint_limit,
        ]
    }

    /// The step's reward.
    pub fn total(&self) -> f32 {
        let mut c = *self;
        c.fields().into_iter().map(|x| *x).sum()
    }

    /// Adds another step's terms.
    pub fn add(&mut self, o: &RewardTerms) {
        let mut o = *o;
        for (a, b) in self.fields().into_iter().zip(o.fields()) {
            *a += *b;
        }
    }

    /// Every term divided by `n` (sums to means).
    pub fn mean_over(&self, n: f32) -> RewardTerms {
        let mut m = *self;
        for x in m.fields() {
            *x /= n.max(1.0);
        }
        m
    }
}

fn kernel(tau: f32, d: f32) -> f32 {
    ((tau - d) / tau).clamp(0.0, 1.0)
}

impl RewardConfig {
    /// The angle between a blade normal (own frame) and the target face normal (rad); None
    /// for a normal that is not a direction (a zero or non-finite vector).
    pub fn face_angle_rad(&self, n: [f32; 3]) -> Option<f32> {
        let len = n.iter().map(|x| x * x).sum::<f32>().sqrt();
        if !len.is_finite() || len < 1e-6 {
            return None;
        }
        let e = self.face_target_elevation_deg.to_radians();
        let cos = (n[0] * e.cos() + n[2] * e.sin()) / len;
        Some(cos.clamp(-1.0, 1.0).acos())
    }

    /// The terms of one step: its signals `s`, the policy's action `a` and previous action
    /// `prev` (policy units), the control step `dt_s`, and the axis-weighted blade to
    /// predicted-ball offset when the run shapes with the predictor.
    pub fn terms(
        &self,
        s: &StepSignals,
        a: &[f32],
        prev: &[f32],
        dt_s: f32,
        future_err_m: Option<f32>,
    ) -> RewardTerms {
        let tau = self.contact_tau_m;
        let mut t = RewardTerms::default();
        if s.incoming {
            t.contact_shaping = self.contact_shaping * dt_s * kernel(tau, s.min_dist_m);
            t.touchpoint = self.touchpoint * dt_s * kernel(tau, s.touch_err_m);
            if let Some(e) = future_err_m {
                t.future_touchpoint = self.future_touchpoint * dt_s * kernel(tau, e);
            }
        }
        let gauss = |e: f32| (-(e / self.post_contact_std_m).powi(2)).exp();
        if s.contact {
            if !self.contact_event_forward_only || s.return_speed_mps > 0.0 {
                t.contact_event = self.contact_event;
            }
            t.pass_net = self.pass_net * gauss(s.net_err_m);
            t.landing = self.landing * gauss(s.landing_err_m);
            let v = s.return_speed_mps / self.return_speed_target_mps.max(1e-3);
            t.return_velocity = self.return_velocity * v.clamp(-1.0, 1.0);
            if let Some(a) = self.face_angle_rad(s.blade_normal) {
                t.face_orientation =
                    self.face_orientation * (1.0 - a / std::f32::consts::FRAC_PI_2);
            }
            let down = -s.return_vz_mps / self.downward_speed_full_mps.max(1e-3);
            t.downward_return = -self.downward_return * down.clamp(0.0, 1.0);
        }
        if s.valid_return {
            t.table_success = self.table_success;
        }
        if s.point_lost {
            t.point_lost = self.point_lost;
        }
        t.action_rate = -self.action_rate
            * a.iter()
                .zip(prev)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f32>();
        t.residual = -self.residual * a.iter().map(|x| x.clamp(-1.0, 1.0).powi(2)).sum::<f32>();
        t.torque = -self.torque * s.torque_sq;
        t.joint_limit = -self.joint_limit * s.limit_rad;
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terms_follow_the_signals_and_a_contact_alone_is_not_a_return() {
        let rw = RewardConfig::default();
        let none = rw.terms(&StepSignals::default(), &[0.0], &[0.0], 0.02, None);
        assert_eq!(none.total(), 0.0);
        // The ball 0.1 m from the blade on an incoming rally: 150 * 0.02 * (0.25 / 0.35).
        let near = StepSignals {
            incoming: true,
            min_dist_m: 0.1,
            touch_err_m: 10.0,
            ..StepSignals::default()
        };
        let t = rw.terms(&near, &[0.0], &[0.0], 0.02, Some(0.0));
        assert!((t.contact_shaping - 150.0 * 0.02 * 0.25 / 0.35).abs() < 1e-5);
        // Out of the touchpoint basin; on the predicted ball: the full predictive rate.
        assert_eq!(t.touchpoint, 0.0);
        assert!((t.future_touchpoint - 100.0 * 0.02).abs() < 1e-5);
        let plain = rw.terms(&near, &[0.0], &[0.0], 0.02, None);
        assert_eq!(plain.future_touchpoint, 0.0);
        // A contact whose predicted flight lands on target and clears the net as wanted pays
        // the contact, net and landing terms, but no table success until the referee says so.
        let contact = StepSignals {
            contact: true,
            ..StepSignals::default()
        };
        let t = rw.terms(&contact, &[0.0], &[0.0], 0.02, None);
        assert_eq!(
            (t.contact_event, t.pass_net, t.landing),
            (150.0, 100.0, 60.0)
        );
        assert_eq!(t.table_success, 0.0);
        let far = StepSignals {
            contact: true,
            net_err_m: 0.4,
            landing_err_m: player::signals::FAR_M,
            ..StepSignals::default()
        };
        let t = rw.terms(&far, &[0.0], &[0.0], 0.02, None);
        assert!((t.pass_net - 100.0 * (-1.0f32).exp()).abs() < 1e-4 && t.landing < 1e-6);
        // The outgoing-velocity term is off by default; on, it grades the ball's direction.
        assert_eq!(t.return_velocity, 0.0);
        let on = RewardConfig {
            return_velocity: 100.0,
            ..RewardConfig::default()
        };
        // The terms of a contact after which the ball leaves at `v` toward the opponent.
        let at = |cfg: &RewardConfig, v: f32| {
            let s = StepSignals {
                return_speed_mps: v,
                ..contact
            };
            cfg.terms(&s, &[0.0], &[0.0], 0.02, None)
        };
        let leaving = |v: f32| at(&on, v).return_velocity;
        assert_eq!(
            (leaving(-9.0), leaving(-2.5), leaving(2.5), leaving(9.0)),
            (-100.0, -50.0, 50.0, 100.0)
        );
        // Paid only for a forward ball, the contact event follows the ball's direction.
        let forward_only = RewardConfig {
            contact_event_forward_only: true,
            ..RewardConfig::default()
        };
        let paid = |v: f32| at(&forward_only, v).contact_event;
        assert_eq!((paid(-1.0), paid(0.0), paid(1.0)), (0.0, 0.0, 150.0));
        // Regularisers are penalties.
        let load = StepSignals {
            torque_sq: 2.0,
            limit_rad: 0.1,
            ..StepSignals::default()
        };
        let t = rw.terms(&load, &[1.0, -1.0], &[0.0, 0.0], 0.02, None);
        assert!(t.torque < 0.0 && t.joint_limit < 0.0 && t.action_rate < 0.0 && t.residual < 0.0);
        let mut sum = t;
        sum.add(&t);
        assert!((sum.mean_over(2.0).total() - t.total()).abs() < 1e-6);
    }

    #[test]
    fn the_face_and_downward_terms_grade_the_blade_and_the_ball_at_a_contact_only() {
        let on = RewardConfig {
            face_orientation: 100.0,
            downward_return: 50.0,
            ..RewardConfig::default()
        };
        let at = |n: [f32; 3], vz: f32, contact: bool| {
            let s = StepSignals {
                contact,
                blade_normal: n,
                return_vz_mps: vz,
                ..StepSignals::default()
            };
            on.terms(&s, &[0.0], &[0.0], 0.02, None)
        };
        let e = 16f32.to_radians();
        let target = [e.cos(), 0.0, e.sin()];
        let face = |n: [f32; 3]| at(n, 0.0, true).face_orientation;
        assert!((face(target) - 100.0).abs() < 1e-3);
        // The normal's length does not matter; a right angle pays 0, facing away -100.
        assert!((face(target.map(|x| 3.0 * x)) - 100.0).abs() < 1e-3);
        assert!(face([-e.sin(), 0.0, e.cos()]).abs() < 1e-3);
        assert!((face(target.map(|x| -x)) + 100.0).abs() < 1e-3);
        // Linear in the angle: tilted 30 degrees below the target pays a third less.
        let d = (16f32 - 30.0).to_radians();
        assert!((face([d.cos(), 0.0, d.sin()]) - 100.0 * (1.0 - 30.0 / 90.0)).abs() < 1e-2);
        // A sideways tilt costs as a vertical one does.
        assert!(
            (face([e.cos() * 0.5f32.cos(), 0.5f32.sin(), e.sin() * 0.5f32.cos()])
                - 100.0 * (1.0 - 0.5 / std::f32::consts::FRAC_PI_2))
                .abs()
                < 1e-2
        );
        // No direction, no term; off by default.
        assert_eq!(face([0.0; 3]), 0.0);
        assert_eq!(face([f32::NAN, 0.0, 1.0]), 0.0);
        let plain = RewardConfig::default().terms(
            &StepSignals {
                contact: true,
                blade_normal: target,
                return_vz_mps: -5.0,
                ..StepSignals::default()
            },
            &[0.0],
            &[0.0],
            0.02,
            None,
        );
        assert_eq!((plain.face_orientation, plain.downward_return), (0.0, 0.0));
        // Downward balls cost up to the full weight at 1 m/s; rising ones nothing.
        let down = |vz: f32| at(target, vz, true).downward_return;
        assert_eq!(
            (down(2.0), down(0.0), down(-0.5), down(-3.0)),
            (0.0, 0.0, -25.0, -50.0)
        );
        // Neither pays without a contact.
        let none = at(target, -3.0, false);
        assert_eq!((none.face_orientation, none.downward_return), (0.0, 0.0));
    }
}
