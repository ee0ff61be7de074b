//! Hybrid prediction: flight plus table bounce until the ball reaches the strike point (own
//! frame), or the reason it never will. The strike point is where the path is highest inside a
//! window of hitting planes behind the end line (HITTER's fixed virtual plane when the window is
//! a single plane): the top of the bounce when it falls inside the window, else the window's edge
//! nearer to it.

use arena::ball::V3;
use serde::Serialize;

use crate::estimate::BallEstimate;
use crate::model::{BallModel, TableGeometry};

/// Integration step of the predictor (s).
pub const PREDICT_DT_S: f64 = 0.002;
/// Longest prediction horizon (s).
pub const HORIZON_S_MAX: f64 = 2.5;

/// Where and when the ball crosses the hitting plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HitPrediction {
    /// Absolute time of the crossing (s, the arena clock).
    pub t_hit_s: f64,
    /// Ball centre at the crossing (m).
    pub pos: V3,
    /// Ball velocity there (m/s).
    pub vel: V3,
    /// Ball spin there (rad/s): the estimate's, carried through the predicted bounce by the
    /// bounce model (the estimator itself assumes none in flight).
    pub spin: V3,
    /// Bounces on the player's own half before the crossing.
    pub own_bounces: u32,
}

/// Why there is nothing to hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum NoHit {
    /// The estimate is not usable (non-finite).
    Invalid,
    /// The ball moves away from the player.
    MovingAway,
    /// It ends in the net.
    Net,
    /// It leaves the table without a legal bounce on the player's half (out, or long).
    Out,
    /// It would reach the plane before bouncing on the player's half (a volley).
    BeforeBounce,
    /// It bounces twice on the player's half first.
    DoubleBounce,
    /// It does not reach the plane within the horizon.
    NeverReaches,
}

/// Where a short ball, one that would bounce a second time on the player's half before the
/// strike window, is struck instead: over the table, on its way down after the first bounce, at
/// the last point at least `z_min_m` high, if that point lies at `x <= x_max_m` (own frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShortBall {
    /// Farthest x the blade reaches over the table (m).
    pub x_max_m: f64,
    /// Lowest ball-centre height to strike at (m).
    pub z_min_m: f64,
}

/// The strike a fraction `a` of the way through the integration step from `(p, v)` at `t` to
/// `(p1, v1)`.
fn between(
    t: f64,
    a: f64,
    (p, v): (V3, V3),
    (p1, v1): (V3, V3),
    spin: V3,
    own: u32,
) -> HitPrediction {
    let lerp = |x: V3, y: V3| [0, 1, 2].map(|k| x[k] + a * (y[k] - x[k]));
    HitPrediction {
        t_hit_s: t + a * PREDICT_DT_S,
        pos: lerp(p, p1),
        vel: lerp(v, v1),
        spin,
        own_bounces: own,
    }
}

/// Predicts the crossing of `x = plane_x_m`, moving toward the player (decreasing x). With
/// `require_bounce` (a legal strike) a crossing before a bounce on the player's half is
/// [`NoHit::BeforeBounce`]; without it any crossing counts (calibration, volleys).
pub fn predict_hit(
    est: &BallEstimate,
    model: &BallModel,
    table: &TableGeometry,
    plane_x_m: f64,
    require_bounce: bool,
) -> Result<HitPrediction, NoHit> {
    predict_strike(
        est,
        model,
        table,
        [plane_x_m, plane_x_m],
        None,
        require_bounce,
    )
}

/// Where inside the strike window the ball is struck on its step from `(p, v)` to `(p1, v1)`,
/// as the fraction of the step: at the front plane `front_x` if the ball enters the window
/// already falling, at its apex (vertical velocity through zero), or at once if it entered
/// falling; None while it still rises.
fn window_fraction(
    (p, v): (V3, V3),
    (p1, v1): (V3, V3),
    front_x: f64,
    entering: bool,
) -> Option<f64> {
    if entering && p[0] > front_x {
        let a = (p[0] - front_x) / (p[0] - p1[0]);
        (v[2] + a * (v1[2] - v[2]) <= 0.0).then_some(a)
    } else if v[2] > 0.0 && v1[2] <= 0.0 {
        Some(v[2] / (v[2] - v1[2]))
    } else if entering && v[2] <= 0.0 {
        Some(0.0)
    } else {
        None
    }
}

/// Whether the step from `p` to `p1` crosses the net's plane `net_x` below its top `net_top`
/// (ball centre heights) within `half_span_m` of the centre line.
fn into_net(p: V3, p1: V3, net_x: f64, net_top: f64, half_span_m: f64) -> bool {
    if (p[0] - net_x) * (p1[0] - net_x) > 0.0 || p[0] == p1[0] {
        return false;
    }
    let a = (p[0] - net_x) / (p[0] - p1[0]);
    let z = p[2] + a * (p1[2] - p[2]);
    let y = p[1] + a * (p1[1] - p[1]);
    z < net_top && y.abs() < half_span_m
}

/// Predicts the strike point inside the window of planes `window_x_m = [front, back]` (own
/// frame, `front >= back`; the ball moves toward decreasing x): from the crossing of `front`,
/// the first point where the ball stops rising (its apex), or the crossing of `back` if it
/// rises all the way. A ball already falling at `front` is struck there. `require_bounce` as in
/// [`predict_hit`], checked at `front`. With `short`, a ball that would bounce twice first is
/// struck as [`ShortBall`] says instead of being [`NoHit::DoubleBounce`].
pub fn predict_strike(
    est: &BallEstimate,
    model: &BallModel,
    table: &TableGeometry,
    window_x_m: [f64; 2],
    short: Option<ShortBall>,
    require_bounce: bool,
) -> Result<HitPrediction, NoHit> {
    let [front_x, plane_x_m] = window_x_m;
    if !(est.pos.iter().chain(&est.vel).all(|x| x.is_finite())
        && front_x.is_finite()
        && plane_x_m.is_finite())
    {
        return Err(NoHit::Invalid);
    }
    let front_x = front_x.max(plane_x_m);
    if est.vel[0] >= -0.05 {
        return Err(NoHit::MovingAway);
    }
    let r = model.radius_m;
    let surface = table.height_m + r;
    let net_top = table.height_m + table.net_height_m + r;
    let net_x = table.net_x_m();
    let (mut p, mut v, mut w) = (est.pos, est.vel, est.spin);
    let mut t = est.t_s;
    // A bounce already seen on the player's half counts.
    let mut own = u32::from(est.bounced && est.pos[0] < net_x);
    let steps = (HORIZON_S_MAX / PREDICT_DT_S) as usize;
    let mut in_window = p[0] <= front_x;
    // The latest point of the path after the first own bounce that is high enough for a short
    // ball's strike.
    let mut high: Option<HitPrediction> = None;
    for _ in 0..steps {
        let (p1, v1) = model.step_spin(p, v, w, PREDICT_DT_S);
        if let Some(sb) = short
            && own == 1
            && p[2] >= sb.z_min_m
            && p[0] <= sb.x_max_m
        {
            high = Some(HitPrediction {
                t_hit_s: t,
                pos: p,
                vel: v,
                spin: w,
                own_bounces: own,
            });
        }
        // Inside the window: strike at the apex, or at the front if already falling there.
        if front_x > plane_x_m && p1[0] <= front_x && p1[0] > plane_x_m {
            if !in_window && own == 0 && require_bounce {
                return Err(NoHit::BeforeBounce);
            }
            let entering = !in_window;
            in_window = true;
            if let Some(a) = window_fraction((p, v), (p1, v1), front_x, entering) {
                return Ok(between(t, a, (p, v), (p1, v1), w, own));
            }
        }
        if into_net(p, p1, net_x, net_top, table.width_m / 2.0 + 0.1525 + r) {
            return Err(NoHit::Net);
        }
        // The plane.
        if p[0] > plane_x_m && p1[0] <= plane_x_m {
            let a = (p[0] - plane_x_m) / (p[0] - p1[0]);
            if own == 0 && require_bounce {
                return Err(NoHit::BeforeBounce);
            }
            return Ok(between(t, a, (p, v), (p1, v1), w, own));
        }
        // The table surface.
        if p1[2] < surface && v1[2] < 0.0 {
            if table.over_table(p1[0], p1[1]) && p[2] >= surface - 0.005 {
                if p1[0] < net_x {
                    own += 1;
                    if own > 1 {
                        return high.ok_or(NoHit::DoubleBounce);
                    }
                }
                let (vb, wb) = model.bounce.apply(v1, w);
                p = [p1[0], p1[1], 2.0 * surface - p1[2]];
                v = vb;
                w = wb;
                t += PREDICT_DT_S;
                continue;
            }
            if p1[2] < table.height_m - 0.02 && own == 0 {
                return Err(NoHit::Out);
            }
        }
        if p1[2] < 0.0 {
            return Err(NoHit::Out);
        }
        p = p1;
        v = v1;
        t += PREDICT_DT_S;
    }
    Err(NoHit::NeverReaches)
}
