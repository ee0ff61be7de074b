//! Stepping: footstep plans that carry the feet to a base target, the divergent component of
//! motion (DCM) reference that walks the centre of mass over them, and the swing foot's path.
//!
//! The DCM reference is Englsberger, Ott and Albu-Schaeffer's (IEEE T-RO 31(2), 2015,
//! eqs. 12-13) with the centre of pressure at each stance sole's centre and no double support
//! between steps: planned backwards from the DCM's end between the final feet, so that during
//! a step on a sole at `p` the reference is `p + exp(omega (t - T)) (xi_end - p)`. A capture
//! step (Pratt et al. 2006) is the same plan toward where the DCM is heading.
//!
//! Pure: no allocation (a plan is a fixed array of [`STEPS_MAX`] steps), every function a
//! function of its arguments.

use serde::{Deserialize, Serialize};

/// Most footsteps one plan holds.
pub const STEPS_MAX: usize = 8;

/// How far and how fast the feet may step. Every field has its source or measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepLimits {
    /// Smallest lateral distance between the sole centres (m): the soles are 8 cm wide
    /// (g1), so 16 cm leaves 8 cm between them (chosen).
    pub width_min_m: f64,
    /// Largest lateral distance between the sole centres (m): 0.62 m is about 16 degrees of
    /// hip abduction per leg on the g1's 0.7 m legs (chosen, inside the hip-roll range).
    pub width_max_m: f64,
    /// Largest fore-aft distance between the sole centres (m) (chosen: a short stride).
    pub stride_max_m: f64,
    /// Time a foot is in the air per step (s). HITTER's G1 covers 0.75 m in under 0.8 s;
    /// 0.25 s swings fit three steps and the weight shift in that (chosen).
    pub swing_s: f64,
    /// Time to shift the DCM onto the first stance foot before the first step (s).
    pub shift_s: f64,
    /// Height the swing foot's sole is lifted to at mid-swing (m) (chosen: clears the floor
    /// with the sole tilted by a few degrees).
    pub lift_m: f64,
    /// A base target that moves farther than this from the last plan's starts a plan (m).
    pub replan_m: f64,
    /// A base target farther than this from the estimated base starts a plan even when it
    /// has not moved (m; chosen: above the base estimate's drift over a few steps).
    pub settle_m: f64,
    /// Both feet down between steps (s): the landed foot takes weight before the other lifts.
    pub transfer_s: f64,
    /// How far below the floor the swing sole aims at touchdown (m), so it lands however the
    /// pelvis height is off (chosen: the pelvis sags by about 1 cm in single support; at 2 cm
    /// the leg pressing a toe into the floor dragged the foot back).
    pub touchdown_depth_m: f64,
    /// A foot lifts only when the DCM is within this distance of where the step needs it
    /// (m), or once the weight shift has taken its longest (chosen: a quarter of the sole's
    /// width).
    pub lift_dcm_error_m: f64,
}

impl Default for StepLimits {
    fn default() -> Self {
        Self {
            width_min_m: 0.16,
            width_max_m: 0.62,
            stride_max_m: 0.3,
            swing_s: 0.25,
            shift_s: 0.12,
            lift_m: 0.05,
            replan_m: 0.03,
            settle_m: 0.08,
            transfer_s: 0.04,
            touchdown_depth_m: 0.005,
            lift_dcm_error_m: 0.02,
        }
    }
}

/// One footstep: which foot lands where (own frame, the sole centre's x and y) at which yaw.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Footstep {
    /// 0 left, 1 right.
    pub foot: usize,
    /// Sole centre (m).
    pub pos: [f64; 2],
    /// Sole yaw (rad).
    pub yaw: f64,
}

/// A footstep plan: the steps left to take, in order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Plan {
    steps: [Footstep; STEPS_MAX],
    len: usize,
    next: usize,
}

impl Plan {
    /// The steps not yet taken.
    pub fn remaining(&self) -> &[Footstep] {
        &self.steps[self.next..self.len]
    }
    /// Whether every step is taken.
    pub fn is_done(&self) -> bool {
        self.next >= self.len
    }
    /// Marks the next step taken.
    pub fn advance(&mut self) {
        self.next = (self.next + 1).min(self.len);
    }
    fn push(&mut self, s: Footstep) -> bool {
        if self.len == STEPS_MAX {
            return false;
        }
        self.steps[self.len] = s;
        self.len += 1;
        true
    }
}

/// +1 for the left foot (index 0, at +y of the right one), -1 for the right.
fn side_sign(foot: usize) -> f64 {
    if foot == 0 { 1.0 } else { -1.0 }
}

/// Rotates `v` by `yaw`.
fn rot(yaw: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

/// Footsteps from the soles at `feet` (own frame x, y; left then right) to the stance around
/// `target` (pelvis x, y, yaw), where `offsets` are the soles' nominal places relative to the
/// pelvis (its frame). The foot on the side of the motion leads; the feet alternate; every
/// step keeps the feet inside `limits`' width and stride. Empty when the feet are already
/// within a centimetre of their places.
pub fn plan_footsteps(
    feet: [[f64; 2]; 2],
    offsets: [[f64; 2]; 2],
    target: [f64; 3],
    limits: &StepLimits,
) -> Plan {
    let goal = [0, 1].map(|f| {
        let o = rot(target[2], offsets[f]);
        [target[0] + o[0], target[1] + o[1]]
    });
    let mut cur = feet;
    let mut plan = Plan::default();
    let far = |cur: &[[f64; 2]; 2], f: usize| {
        ((goal[f][0] - cur[f][0]).powi(2) + (goal[f][1] - cur[f][1]).powi(2)).sqrt()
    };
    // The lead: the foot on the side the base moves to; else the one farther from its place.
    let dy = (goal[0][1] + goal[1][1] - feet[0][1] - feet[1][1]) / 2.0;
    let mut foot = if dy.abs() > 0.01 {
        usize::from(dy < 0.0)
    } else {
        usize::from(far(&cur, 1) > far(&cur, 0))
    };
    let mut idle = 0;
    while idle < 2 && !(far(&cur, 0) < 0.01 && far(&cur, 1) < 0.01) {
        let other = 1 - foot;
        let s = side_sign(foot);
        let mut p = goal[foot];
        // Lateral: this foot stays on its side of the other, within the width limits.
        let sep = (s * (p[1] - cur[other][1])).clamp(limits.width_min_m, limits.width_max_m);
        p[1] = cur[other][1] + s * sep;
        p[0] = p[0].clamp(
            cur[other][0] - limits.stride_max_m,
            cur[other][0] + limits.stride_max_m,
        );
        let moved = ((p[0] - cur[foot][0]).powi(2) + (p[1] - cur[foot][1]).powi(2)).sqrt();
        if moved < 0.005 {
            idle += 1;
        } else {
            idle = 0;
            let yaw = target[2];
            if !plan.push(Footstep { foot, pos: p, yaw }) {
                break;
            }
            cur[foot] = p;
        }
        foot = other;
    }
    plan
}

/// The DCM reference at time `t` (s) into the current step of `plan`'s remaining steps, the
/// stance sole at `stance` (own frame), with `omega` (1/s) the inverted pendulum's
/// eigenfrequency and `end` where the DCM comes to rest (between the final feet): the
/// reference DCM and the reference centre of pressure (the stance sole's centre).
pub fn dcm_reference(
    remaining: &[Footstep],
    stance: [f64; 2],
    end: [f64; 2],
    t: f64,
    omega: f64,
    swing_s: f64,
) -> ([f64; 2], [f64; 2]) {
    // Backwards over the steps: the feet alternate, so step k's stance is step k-1's landing
    // (step 0's is `stance`); the DCM at the end of the last step is `end`.
    let decay = (-omega * swing_s).exp();
    let mut xi_end = end;
    for k in (1..remaining.len()).rev() {
        let p = remaining[k - 1].pos;
        xi_end = [
            p[0] + decay * (xi_end[0] - p[0]),
            p[1] + decay * (xi_end[1] - p[1]),
        ];
    }
    let grow = (omega * (t.min(swing_s) - swing_s)).exp();
    (
        [
            stance[0] + grow * (xi_end[0] - stance[0]),
            stance[1] + grow * (xi_end[1] - stance[1]),
        ],
        stance,
    )
}

/// The DCM at the start of the first step of `remaining` (stance sole `stance`), where the
/// weight shift before the first step brings it.
pub fn dcm_start(
    remaining: &[Footstep],
    stance: [f64; 2],
    end: [f64; 2],
    omega: f64,
    swing_s: f64,
) -> [f64; 2] {
    dcm_reference(remaining, stance, end, 0.0, omega, swing_s).0
}

/// The swing sole's position at phase `s` in [0, 1] from `from` to `to` (x, y, and z above
/// the floor): minimum-jerk across, lifted by `lift_m` in a half sine.
pub fn swing_point(from: [f64; 2], to: [f64; 2], s: f64, lift_m: f64) -> [f64; 3] {
    let s = s.clamp(0.0, 1.0);
    let m = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    [
        from[0] + m * (to[0] - from[0]),
        from[1] + m * (to[1] - from[1]),
        lift_m * (std::f64::consts::PI * s).sin(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    const OFFSETS: [[f64; 2]; 2] = [[0.035, 0.114], [0.035, -0.114]];

    fn feet_at(x: f64, y: f64) -> [[f64; 2]; 2] {
        [[x + 0.035, y + 0.114], [x + 0.035, y - 0.114]]
    }

    #[test]
    fn a_lateral_target_is_reached_lead_foot_first_within_the_width_limits() {
        let limits = StepLimits::default();
        for dy in [0.75, -0.75, 0.2, -0.05] {
            let plan = plan_footsteps(feet_at(0.0, 0.0), OFFSETS, [0.0, dy, 0.0], &limits);
            let steps = plan.remaining();
            assert!(!steps.is_empty(), "{dy}");
            assert_eq!(steps[0].foot, usize::from(dy < 0.0), "{dy}: lead foot");
            let mut cur = feet_at(0.0, 0.0);
            for s in steps {
                cur[s.foot] = s.pos;
                let w = cur[0][1] - cur[1][1];
                assert!(
                    w >= limits.width_min_m - 1e-9 && w <= limits.width_max_m + 1e-9,
                    "{dy}: width {w}"
                );
            }
            let want = feet_at(0.0, dy);
            for f in 0..2 {
                for a in 0..2 {
                    assert!(
                        (cur[f][a] - want[f][a]).abs() < 1e-9,
                        "{dy}: feet at their places"
                    );
                }
            }
            for w in steps.windows(2) {
                assert_ne!(w[0].foot, w[1].foot, "{dy}: feet alternate");
            }
        }
        assert!(plan_footsteps(feet_at(0.1, 0.0), OFFSETS, [0.1, 0.0, 0.0], &limits).is_done());
        // 0.75 m to the side takes four shuffle steps (the second foot cannot come closer
        // than the minimum width until the lead has stepped twice).
        let plan = plan_footsteps(feet_at(0.0, 0.0), OFFSETS, [0.0, 0.75, 0.0], &limits);
        assert_eq!(plan.remaining().len(), 4);
    }

    #[test]
    fn the_dcm_reference_ends_between_the_final_feet_and_starts_over_the_stance_side() {
        let limits = StepLimits::default();
        let plan = plan_footsteps(feet_at(0.0, 0.0), OFFSETS, [0.0, 0.4, 0.0], &limits);
        let steps = plan.remaining();
        let omega = (9.81f64 / 0.7).sqrt();
        let end = [0.035, 0.4];
        // The last step: at its end the reference is `end`.
        let last = &steps[steps.len() - 1..];
        let stance = steps[steps.len() - 2].pos;
        let (xi, _) = dcm_reference(last, stance, end, limits.swing_s, omega, limits.swing_s);
        assert!((xi[0] - end[0]).abs() < 1e-12 && (xi[1] - end[1]).abs() < 1e-12);
        // The first step's stance is the trailing (right) foot; its start DCM lies between
        // that foot and the end, closer to the foot.
        let right = feet_at(0.0, 0.0)[1];
        let xi0 = dcm_start(steps, right, end, omega, limits.swing_s);
        assert!(xi0[1] > right[1] && xi0[1] < end[1], "{xi0:?}");
    }

    #[test]
    fn the_swing_lifts_and_lands() {
        let a = swing_point([0.0, 0.0], [0.0, 0.3], 0.0, 0.05);
        let m = swing_point([0.0, 0.0], [0.0, 0.3], 0.5, 0.05);
        let b = swing_point([0.0, 0.0], [0.0, 0.3], 1.0, 0.05);
        assert_eq!(a, [0.0, 0.0, 0.0]);
        assert!((m[1] - 0.15).abs() < 1e-12 && (m[2] - 0.05).abs() < 1e-12);
        assert!((b[1] - 0.3).abs() < 1e-12 && b[2].abs() < 1e-12);
    }
}
