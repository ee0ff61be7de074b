//! What one control step meant for one player, in physics terms: the signals rewards are shaped
//! from. Computed where the arena runs (the local trainer, a league worker) from the step's
//! flags, the referee's rally outcomes and the ground-truth substeps, and shipped to the learner
//! with the trajectory, so the learner owns the reward weights and a worker needs none of them.
//!
//! Success is a physics event (the referee's valid return: a paddle contact, then a real bounce
//! on the opponent's half), never a position zone; the landing and net-clearance predictions
//! only shape the reward around it.

use arena::ball::FlightModel;
use arena::referee::EventKind;
use arena::robot::RobotModel;
use arena::{Action, ArenaConfig, RallyResult, Side, StepOutput};
use vocab::ReceivedCounts;

/// Axis weights of the touchpoint error, x (along the table), y (across), z (up) (PHYSICS.md,
/// the k1_tt report: x 1.0, y 1.5, z 3.0).
pub const TOUCH_AXIS_WEIGHTS: [f32; 3] = [1.0, 1.5, 3.0];
/// The axis-weighted distance between a blade position and a ball position (m; the same frame
/// for both), with [`TOUCH_AXIS_WEIGHTS`].
pub fn touch_error_m(blade: [f32; 3], ball: [f32; 3]) -> f32 {
    (0..3)
        .map(|i| (TOUCH_AXIS_WEIGHTS[i] * (blade[i] - ball[i])).powi(2))
        .sum::<f32>()
        .sqrt()
}

/// Landing target, distance from the table's centre along x on the opponent's half (PHYSICS.md,
/// TTRL: target x = 1.15 m from centre, y = 0).
pub const LANDING_TARGET_X_M: f64 = 1.15;
/// Net-clearance target: ball height above the table top as it crosses the net plane (TTRL's
/// pass_net z 1.11 m on a 0.76 m table, PHYSICS.md).
pub const NET_CLEARANCE_TARGET_M: f64 = 0.35;
/// Longest flight a post-contact prediction integrates (s).
pub const PREDICT_FLIGHT_S_MAX: f64 = 2.0;
/// Integration step of the post-contact prediction (s).
pub const PREDICT_DT_S: f64 = 0.002;
/// Margin inside each joint limit where the limit penalty starts, as a fraction of the range.
pub const JOINT_LIMIT_MARGIN_FRACTION: f64 = 0.05;

/// One player's signals for one control step. Distances are metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepSignals {
    /// A rally is live and this player is not serving it.
    pub incoming: bool,
    /// Smallest blade-ball surface distance over the step's substeps.
    pub min_dist_m: f32,
    /// Smallest axis-weighted blade-centre to ball offset ([`TOUCH_AXIS_WEIGHTS`]) over the
    /// substeps where the ball flies toward this player (infinite when it never did).
    pub touch_err_m: f32,
    /// A real paddle-ball collision of this player started in this step, on a ball that was
    /// theirs to hit (the referee's legal contact: it had bounced once on their half). A touch
    /// of any other ball (the serve at its launch, a volley, a second hit) loses the point and
    /// is not a contact: no term pays for it.
    pub contact: bool,
    /// The referee's valid return of this player completed in this step.
    pub valid_return: bool,
    /// On a contact step: the predicted landing point's distance from the landing target
    /// (infinite when the predicted flight never comes down past the net).
    pub landing_err_m: f32,
    /// On a contact step: predicted height above the table top at the net plane minus
    /// [`NET_CLEARANCE_TARGET_M`] (infinite when the ball never reaches the net).
    pub net_err_m: f32,
    /// On a contact step: the ball's velocity toward the opponent at the step's end (m/s;
    /// negative when the ball still moves toward this player; 0 on other steps).
    pub return_speed_mps: f32,
    /// On a contact step: the ball's vertical velocity at the step's end (m/s; negative when it
    /// leaves downward; 0 on other steps).
    pub return_vz_mps: f32,
    /// On a contact step: the blade's face normal at the last physics step before the contact
    /// (or the contact's own step when it was the control step's first), in this player's own
    /// frame (x toward the opponent, y to its left, z up; unit; 0 on other steps).
    pub blade_normal: [f32; 3],
    /// Mean of `(tau / effort)^2` over joints, with `tau` the PD law's torque estimate
    /// `kp (target - q) - kd qdot` from the step's final joint state and the action.
    pub torque_sq: f32,
    /// Summed depth of joint positions inside [`JOINT_LIMIT_MARGIN_FRACTION`] of their limits
    /// (rad).
    pub limit_rad: f32,
    /// A rally ended in this step (the learner's episode end).
    pub rally_end: bool,
    /// The referee awarded a point against this player in this step.
    pub point_lost: bool,
    /// A non-let rally this player received ended in this step, with its contact, valid
    /// return and closest approach.
    pub received: bool,
    /// The received rally had a contact of this player.
    pub received_contact: bool,
    /// The received rally had a valid return of this player.
    pub received_valid: bool,
    /// The received rally's closest blade approach (m).
    pub received_min_dist_m: f32,
}

/// Floats per step in a trajectory chunk's `signals`.
pub const SIGNALS_DIM: usize = 20;

/// Stands in for "never" (an infinite distance) on the wire, where values must be finite.
pub const FAR_M: f32 = 10.0;

fn b(x: bool) -> f32 {
    f32::from(u8::from(x))
}

fn far(x: f32) -> f32 {
    if x.is_finite() { x.min(FAR_M) } else { FAR_M }
}

impl StepSignals {
    /// Folds a later step into this one, so one row stands for a window of steps (a
    /// strike-residual decision and the steps until its ball is decided): flags are any step's,
    /// distances the window's smallest, the contact-time errors those of its last contact, and
    /// torque and joint-limit depth the largest of any step.
    pub fn fold(&mut self, later: &StepSignals) {
        self.incoming |= later.incoming;
        self.min_dist_m = self.min_dist_m.min(later.min_dist_m);
        self.touch_err_m = self.touch_err_m.min(later.touch_err_m);
        if later.contact {
            self.landing_err_m = later.landing_err_m;
            self.net_err_m = later.net_err_m;
            self.return_speed_mps = later.return_speed_mps;
            self.return_vz_mps = later.return_vz_mps;
            self.blade_normal = later.blade_normal;
        }
        self.contact |= later.contact;
        self.valid_return |= later.valid_return;
        self.torque_sq = self.torque_sq.max(later.torque_sq);
        self.limit_rad = self.limit_rad.max(later.limit_rad);
        self.rally_end |= later.rally_end;
        self.point_lost |= later.point_lost;
        if later.received {
            self.received = true;
            self.received_contact = later.received_contact;
            self.received_valid = later.received_valid;
            self.received_min_dist_m = later.received_min_dist_m;
        }
    }

    /// The received-serve counts this step adds, each 0 or 1.
    pub fn received_counts(&self, tau_m: f32) -> ReceivedCounts {
        let r = self.received;
        ReceivedCounts {
            serves: u64::from(r),
            contacts: u64::from(r && self.received_contact),
            valid_returns: u64::from(r && self.received_valid),
            hits_at_tau: u64::from(r && self.received_min_dist_m <= tau_m),
        }
    }

    /// The wire row (every value finite; infinities become [`FAR_M`]).
    pub fn to_row(&self) -> [f32; SIGNALS_DIM] {
        [
            b(self.incoming),
            far(self.min_dist_m),
            far(self.touch_err_m),
            b(self.contact),
            b(self.valid_return),
            far(self.landing_err_m),
            far(self.net_err_m.abs()).copysign(self.net_err_m),
            self.torque_sq,
            self.limit_rad,
            b(self.rally_end),
            b(self.point_lost),
            b(self.received),
            b(self.received_contact),
            b(self.received_valid),
            far(self.received_min_dist_m),
            self.return_speed_mps,
            self.return_vz_mps,
            self.blade_normal[0],
            self.blade_normal[1],
            self.blade_normal[2],
        ]
    }

    /// Reads a wire row; None when it has the wrong length or a non-finite value.
    pub fn from_row(r: &[f32]) -> Option<Self> {
        if r.len() != SIGNALS_DIM || r.iter().any(|x| !x.is_finite()) {
            return None;
        }
        let t = |x: f32| x > 0.5;
        Some(Self {
            incoming: t(r[0]),
            min_dist_m: r[1],
            touch_err_m: r[2],
            contact: t(r[3]),
            valid_return: t(r[4]),
            landing_err_m: r[5],
            net_err_m: r[6],
            torque_sq: r[7],
            limit_rad: r[8],
            rally_end: t(r[9]),
            point_lost: t(r[10]),
            received: t(r[11]),
            received_contact: t(r[12]),
            received_valid: t(r[13]),
            received_min_dist_m: r[14],
            return_speed_mps: r[15],
            return_vz_mps: r[16],
            blade_normal: [r[17], r[18], r[19]],
        })
    }
}

/// Computes [`StepSignals`] for both players of an arena.
#[derive(Debug, Clone)]
pub struct SignalProbe {
    flight: FlightModel,
    table_top_m: f64,
    ball_radius_m: f64,
    half_length_m: f64,
    kp: Vec<f32>,
    kd: Vec<f32>,
    effort: Vec<f32>,
    limits: Vec<[f64; 2]>,
}

impl SignalProbe {
    /// For `robot` in an arena configured by `cfg`.
    pub fn new(robot: &RobotModel, cfg: &ArenaConfig) -> Self {
        let j = &robot.joints;
        Self {
            flight: FlightModel::from_config(&cfg.ball, cfg.physics.gravity_mps2),
            table_top_m: cfg.table.height_m,
            ball_radius_m: cfg.ball.radius_m,
            half_length_m: cfg.table.length_m / 2.0,
            kp: j.iter().map(|j| j.kp as f32).collect(),
            kd: j.iter().map(|j| j.kd as f32).collect(),
            effort: j.iter().map(|j| j.effort.max(1e-6) as f32).collect(),
            limits: j.iter().map(|j| [j.lower, j.upper]).collect(),
        }
    }

    /// Player `k`'s signals for the step that produced `out` under `action`. The torque
    /// estimate uses the joint state at the step's end, where the PD law applies it next.
    pub fn signals(&self, out: &StepOutput, k: usize, action: &Action) -> StepSignals {
        let side = if k == 0 { Side::A } else { Side::B };
        // Side A stands at x < 0: the ball comes toward it with vx < 0.
        let toward = if k == 0 { -1.0 } else { 1.0 };
        let f = &out.flags[k];
        let mut s = StepSignals {
            incoming: out.obs[k].in_play && !out.obs[k].serving,
            min_dist_m: f.min_paddle_ball_dist_m,
            touch_err_m: f32::INFINITY,
            contact: f.contact && legal_contact(out, side),
            valid_return: f.valid_return,
            landing_err_m: f32::INFINITY,
            net_err_m: f32::INFINITY,
            ..StepSignals::default()
        };
        for t in &out.truth {
            if t.parked || t.ball[1][0] * toward <= 0.0 {
                continue;
            }
            let e = touch_error_m(t.paddle[k][0], t.ball[0].map(|x| x as f32));
            s.touch_err_m = s.touch_err_m.min(e);
        }
        if s.contact
            && let Some(t) = out.truth.last()
            && !t.parked
        {
            (s.landing_err_m, s.net_err_m) = self.predict_return(t.ball, -toward);
            s.return_speed_mps = (-toward * t.ball[1][0]) as f32;
            s.return_vz_mps = t.ball[1][2] as f32;
            s.blade_normal = blade_normal_at_contact(out, side);
        }
        let o = &out.obs[k];
        let n = self.kp.len().min(o.joint_pos.len());
        let mut torque = 0.0;
        for i in 0..n {
            let (q, qd) = (o.joint_pos[i], o.joint_vel[i]);
            let tau = self.kp[i] * (action.joint_targets[i] - q) - self.kd[i] * qd;
            torque += (tau / self.effort[i]).powi(2);
        }
        s.torque_sq = torque / n.max(1) as f32;
        for (i, q) in out.obs[k]
            .joint_pos
            .iter()
            .enumerate()
            .take(self.limits.len())
        {
            let [lo, hi] = self.limits[i];
            let m = JOINT_LIMIT_MARGIN_FRACTION * (hi - lo);
            let q = f64::from(*q);
            s.limit_rad += ((lo + m - q).max(0.0) + (q - (hi - m)).max(0.0)) as f32;
        }
        for r in &out.rallies {
            s.rally_end = true;
            if let RallyResult::Point { winner, .. } = r.result
                && winner != side
            {
                s.point_lost = true;
            }
            if r.server != side && !matches!(r.result, RallyResult::Let { .. }) {
                s.received = true;
                s.received_contact = r.receiver_contact;
                s.received_valid = r.receiver_valid_return;
                s.received_min_dist_m = r.receiver_min_dist_m;
            }
        }
        s
    }

    /// Flies a struck ball (world position, velocity, spin) in free flight toward `dir` (+1:
    /// +x): the distance of its first descent to the table top's height beyond the net from the
    /// landing target, and its height above the table at the net plane minus the clearance
    /// target. Either is infinite when the flight never gets there.
    pub fn predict_return(&self, ball: [[f64; 3]; 3], dir: f64) -> (f32, f32) {
        let [mut p, mut v, w] = ball;
        let (mut landing, mut net) = (f32::INFINITY, f32::INFINITY);
        let z_land = self.table_top_m + self.ball_radius_m;
        let steps = (PREDICT_FLIGHT_S_MAX / PREDICT_DT_S) as usize;
        for _ in 0..steps {
            let (p2, v2) = self.flight.rk4(p, v, w, PREDICT_DT_S);
            if net.is_infinite() && p[0] * dir < 0.0 && p2[0] * dir >= 0.0 {
                let a = p[0].abs() / (p[0].abs() + p2[0].abs()).max(1e-12);
                let z = p[2] + a * (p2[2] - p[2]);
                net = (z - self.table_top_m - NET_CLEARANCE_TARGET_M) as f32;
            }
            if p2[2] <= z_land && v2[2] < 0.0 && p2[0] * dir > 0.0 {
                let target = [dir * LANDING_TARGET_X_M, 0.0];
                landing =
                    (((p2[0] - target[0]).powi(2) + (p2[1] - target[1]).powi(2)).sqrt()) as f32;
                break;
            }
            if p2[2] < 0.0 || p2[0].abs() > 3.0 * self.half_length_m {
                break;
            }
            (p, v) = (p2, v2);
        }
        (landing, net)
    }
}

/// The physics step of `side`'s legal paddle contact in `out` (the referee's `Contact` event
/// with `legal`), if there is one.
fn legal_contact_step(out: &StepOutput, side: Side) -> Option<u64> {
    out.events.iter().find_map(|e| match e.kind {
        EventKind::Contact {
            player,
            legal: true,
        } if player == side => Some(e.step),
        _ => None,
    })
}

/// Whether `out` holds a legal paddle contact of `side`.
fn legal_contact(out: &StepOutput, side: Side) -> bool {
    legal_contact_step(out, side).is_some()
}

/// Player `side`'s blade normal, in its own frame, at the end of the last physics step of `out`
/// before its legal contact (the contact's own step when none precedes it in this control
/// step); zero without one.
fn blade_normal_at_contact(out: &StepOutput, side: Side) -> [f32; 3] {
    let Some(c) = legal_contact_step(out, side) else {
        return [0.0; 3];
    };
    let before = out.truth.iter().rev().find(|t| t.step < c);
    let Some(t) = before.or_else(|| out.truth.iter().find(|t| t.step >= c)) else {
        return [0.0; 3];
    };
    let n = t.paddle[side.index()][1];
    let s = side.sign();
    [n[0] * s, n[1] * s, n[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_legal_contact_is_a_contact() {
        let with = |player, legal| {
            let mut out = StepOutput::default();
            out.flags[0].contact = true;
            out.flags[1].contact = true;
            out.events.push(arena::referee::Event {
                t_s: 1.0,
                step: 10,
                kind: EventKind::Contact { player, legal },
            });
            out
        };
        assert!(legal_contact(&with(Side::A, true), Side::A));
        assert!(
            !legal_contact(&with(Side::A, false), Side::A),
            "not A's ball to hit"
        );
        assert!(!legal_contact(&with(Side::B, true), Side::A), "B's contact");
        assert!(legal_contact(&with(Side::B, true), Side::B));
        assert!(!legal_contact(&StepOutput::default(), Side::A));
    }

    #[test]
    fn the_blade_normal_at_contact_is_read_before_the_contact_in_the_players_own_frame() {
        let sample = |step, n: [f32; 3]| arena::obs::TruthSample {
            step,
            paddle: [[[0.0; 3], n, [0.0; 3]], [[0.0; 3], n, [0.0; 3]]],
            ..arena::obs::TruthSample::default()
        };
        let mut out = StepOutput {
            truth: vec![
                sample(8, [0.0, 1.0, 0.0]),
                sample(9, [0.6, 0.0, 0.8]),
                sample(10, [0.0, 0.0, 1.0]),
            ],
            ..StepOutput::default()
        };
        assert_eq!(
            blade_normal_at_contact(&out, Side::A),
            [0.0; 3],
            "no contact"
        );
        out.events.push(arena::referee::Event {
            t_s: 1.0,
            step: 10,
            kind: EventKind::Contact {
                player: Side::B,
                legal: true,
            },
        });
        // B stands at +x: its own frame turns x and y.
        assert_eq!(blade_normal_at_contact(&out, Side::B), [-0.6, -0.0, 0.8]);
        assert_eq!(
            blade_normal_at_contact(&out, Side::A),
            [0.0; 3],
            "B's contact"
        );
        // A contact at the control step's first physics step reads that step.
        out.events[0].step = 8;
        assert_eq!(blade_normal_at_contact(&out, Side::B), [-0.0, -1.0, 0.0]);
    }

    #[test]
    fn rows_round_trip_and_infinities_become_far() {
        let s = StepSignals {
            incoming: true,
            min_dist_m: 0.2,
            touch_err_m: f32::INFINITY,
            contact: true,
            net_err_m: -0.1,
            landing_err_m: 0.4,
            return_speed_mps: -1.5,
            return_vz_mps: -0.7,
            blade_normal: [0.9, -0.1, 0.4],
            torque_sq: 0.5,
            rally_end: true,
            received: true,
            received_min_dist_m: 0.01,
            ..StepSignals::default()
        };
        let back = StepSignals::from_row(&s.to_row()).unwrap();
        assert_eq!(back.touch_err_m, FAR_M);
        assert_eq!(
            StepSignals {
                touch_err_m: FAR_M,
                ..s
            },
            back
        );
        assert!(StepSignals::from_row(&[0.0; 3]).is_none());
        let mut nan = s.to_row();
        nan[7] = f32::NAN;
        assert!(StepSignals::from_row(&nan).is_none());
    }

    #[test]
    fn a_ball_struck_over_the_net_is_predicted_to_land_on_the_far_half() {
        let cfg = ArenaConfig::default();
        let robot = RobotModel::load(&cfg.robot.name).unwrap();
        let probe = SignalProbe::new(&robot, &cfg);
        let top = cfg.table.height_m;
        // From A's end, 0.3 m above the table, toward +x at 5 m/s, slightly up.
        let (landing, net) =
            probe.predict_return([[-1.3, 0.0, top + 0.3], [5.0, 0.0, 1.0], [0.0; 3]], 1.0);
        assert!(
            landing.is_finite() && landing < 1.0,
            "landing error {landing}"
        );
        assert!(
            net.is_finite() && net > -NET_CLEARANCE_TARGET_M as f32,
            "net {net}"
        );
        // Struck backwards: it never reaches the net.
        let (l2, n2) =
            probe.predict_return([[-1.3, 0.0, top + 0.3], [-5.0, 0.0, 1.0], [0.0; 3]], 1.0);
        assert!(l2.is_infinite() && n2.is_infinite());
    }
}
