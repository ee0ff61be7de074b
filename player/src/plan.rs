//! The striking plan: from a predicted hit, the outgoing velocity that lands on a target of the
//! opponent's half clearing the net, then the racket normal and velocity from the restitution model
//! (PHYSICS.md): `n = (v_out - v_in)/|v_out - v_in|`, `v_r.n = (v_out.n + e v_in.n)/(1 + e)`,
//! generalised to a tangential retention `k` (1 = HITTER's frictionless blade): with the racket
//! moving along its normal, `n = (v_out - k v_in)/|v_out - k v_in|`.

use arena::ball::V3;
use serde::{Deserialize, Serialize};

use crate::model::{BallModel, TableGeometry};
use crate::predict::HitPrediction;

/// Planning settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlanConfig {
    /// Hitting plane behind the own end line (m): HITTER plans strikes on a fixed virtual plane.
    pub plane_behind_end_m: f64,
    /// Landing target as a fraction of the opponent's half length from the net (0.5 = centre).
    pub target_depth: f64,
    /// Landing target y (m).
    pub target_y_m: f64,
    /// Smallest clearance over the net top (m).
    pub net_margin_m: f64,
    /// Flight times tried for the return, shortest first (s).
    pub flight_time_s: [f64; 2],
    /// Step between tried flight times (s).
    pub flight_time_step_s: f64,
    /// Racket speed above which a plan is refused (m/s; what the arm can swing).
    pub racket_speed_mps_max: f64,
}

impl Default for PlanConfig {
    fn default() -> Self {
        Self {
            plane_behind_end_m: 0.2,
            target_depth: 0.5,
            target_y_m: 0.0,
            net_margin_m: 0.08,
            flight_time_s: [0.35, 1.0],
            flight_time_step_s: 0.05,
            racket_speed_mps_max: 6.0,
        }
    }
}

/// What the striker must do.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StrikePlan {
    /// Strike time (s, arena clock).
    pub t_strike_s: f64,
    /// Ball centre at the strike.
    pub ball_pos: V3,
    /// Incoming ball velocity.
    pub ball_vel_in: V3,
    /// Planned outgoing ball velocity.
    pub ball_vel_out: V3,
    /// Blade centre at the strike.
    pub paddle_pos: V3,
    /// Blade normal (unit, pointing at the ball).
    pub paddle_normal: V3,
    /// Blade velocity at the strike.
    pub paddle_vel: V3,
    /// Forehand (the ball on the racket side of the body) or backhand.
    pub forehand: bool,
    /// Landing target.
    pub target: V3,
    /// Carriage target `(x, y, yaw)` that puts the blade at the strike pose, once the striker's
    /// whole-chain IK has solved it (None straight out of [`plan_strike`]).
    pub base_target: Option<[f64; 3]>,
}

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Integration step of the shot solver (s): RK4 at 10 ms is within 0.1 mm of a 1 ms step over a
/// 1 s flight (drag is smooth).
pub const SHOT_DT_S: f64 = 0.01;

/// Flies `t` seconds from `(p, v)` (no bounce, no spin); returns the end position and the height
/// where the path crosses `x = net_x` (if it does).
fn fly(model: &BallModel, p: V3, v: V3, t: f64, net_x: f64) -> (V3, Option<f64>) {
    let n = (t / SHOT_DT_S).ceil().max(1.0) as usize;
    let h = t / n as f64;
    let (mut p, mut v) = (p, v);
    let mut z_net = None;
    for _ in 0..n {
        let (p1, v1) = model.step(p, v, h);
        if z_net.is_none() && (p[0] - net_x) * (p1[0] - net_x) <= 0.0 && p1[0] != p[0] {
            let a = (net_x - p[0]) / (p1[0] - p[0]);
            z_net = Some(p[2] + a * (p1[2] - p[2]));
        }
        (p, v) = (p1, v1);
    }
    (p, z_net)
}

/// Solves the velocity from `p` that reaches `target` after `t` seconds under the drag model:
/// Newton with the drag-free Jacobian `t I` (exact without drag, within ~15 % with it, so each
/// iteration shrinks the error about tenfold). Returns the velocity and the net-crossing height.
pub fn solve_shot(
    model: &BallModel,
    p: V3,
    target: V3,
    t: f64,
    net_x: f64,
    guess: Option<V3>,
) -> Option<(V3, Option<f64>)> {
    let g = model.flight.gravity_mps2;
    let mut v = guess.unwrap_or([
        (target[0] - p[0]) / t,
        (target[1] - p[1]) / t,
        (target[2] - p[2]) / t + 0.5 * g * t,
    ]);
    for _ in 0..SHOT_ITERATIONS_MAX {
        let (end, z_net) = fly(model, p, v, t, net_x);
        let e = sub(end, target);
        if dot(e, e).sqrt() < 1e-4 {
            return Some((v, z_net));
        }
        for k in 0..3 {
            v[k] -= e[k] / t;
        }
    }
    None
}

/// Most Newton iterations of the shot solver.
pub const SHOT_ITERATIONS_MAX: usize = 12;

/// The plan for a predicted hit, or None if no return within the limits exists.
pub fn plan_strike(
    hit: &HitPrediction,
    model: &BallModel,
    table: &TableGeometry,
    cfg: &PlanConfig,
    half_thickness_m: f64,
    base_y_m: f64,
) -> Option<StrikePlan> {
    let target = [
        table.net_x_m() + cfg.target_depth * table.length_m / 2.0,
        cfg.target_y_m,
        table.height_m + model.radius_m,
    ];
    let net_top = table.height_m + table.net_height_m + model.radius_m;
    let e = model.paddle_restitution;
    let mut t = cfg.flight_time_s[0];
    let mut guess: Option<V3> = None;
    while t <= cfg.flight_time_s[1] + 1e-9 {
        let solved = solve_shot(model, hit.pos, target, t, table.net_x_m(), guess);
        // Warm start the next flight time: the drag-free change of velocity with flight time.
        guess = solved.map(|(v, _)| {
            let dt = cfg.flight_time_step_s;
            let g = model.flight.gravity_mps2;
            [
                v[0] * t / (t + dt),
                v[1] * t / (t + dt),
                v[2] + 0.5 * g * dt,
            ]
        });
        if let Some((v_out, z_net)) = solved {
            let clears = z_net.is_some_and(|z| z >= net_top + cfg.net_margin_m);
            let k = model.paddle_tangential;
            let d = [0, 1, 2].map(|i| v_out[i] - k * hit.vel[i]);
            let dn = dot(d, d).sqrt();
            if clears && dn > 1e-6 {
                let n = [d[0] / dn, d[1] / dn, d[2] / dn];
                let vrn = (dot(v_out, n) + e * dot(hit.vel, n)) / (1.0 + e);
                if vrn.abs() <= cfg.racket_speed_mps_max {
                    let off = model.radius_m + half_thickness_m;
                    return Some(StrikePlan {
                        t_strike_s: hit.t_hit_s,
                        ball_pos: hit.pos,
                        ball_vel_in: hit.vel,
                        ball_vel_out: v_out,
                        paddle_pos: [0, 1, 2].map(|k| hit.pos[k] - n[k] * off),
                        paddle_normal: n,
                        paddle_vel: n.map(|x| x * vrn),
                        forehand: hit.pos[1] <= base_y_m + 0.05,
                        target,
                        base_target: None,
                    });
                }
            }
        }
        t += cfg.flight_time_step_s;
    }
    None
}

/// The outgoing velocity the contact model gives for racket velocity `v_r`, normal `n`, incoming
/// `v_in`: relative normal velocity reversed and scaled by `e`, relative tangential velocity
/// scaled by `k`.
pub fn rebound(v_in: V3, n: V3, v_r: V3, e: f64, k: f64) -> V3 {
    let rel = sub(v_in, v_r);
    let rn = dot(rel, n);
    let rel_t = [0, 1, 2].map(|i| rel[i] - rn * n[i]);
    [0, 1, 2].map(|i| v_r[i] - e * rn * n[i] + k * rel_t[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BallModelConfig;

    #[test]
    fn planned_racket_velocity_gives_the_planned_outgoing_velocity() {
        let model = BallModel::new(&BallModelConfig::default());
        let table = TableGeometry::default();
        let hit = HitPrediction {
            t_hit_s: 1.0,
            pos: [0.35, -0.2, 1.0],
            vel: [-4.0, 0.3, 1.2],
            own_bounces: 1,
        };
        let plan = plan_strike(&hit, &model, &table, &PlanConfig::default(), 0.006, 0.0).unwrap();
        let out = rebound(
            hit.vel,
            plan.paddle_normal,
            plan.paddle_vel,
            model.paddle_restitution,
            model.paddle_tangential,
        );
        for k in 0..3 {
            assert!(
                (out[k] - plan.ball_vel_out[k]).abs() < 1e-9,
                "{out:?} vs {:?}",
                plan.ball_vel_out
            );
        }
        // And that velocity lands on the target, clearing the net.
        let mut t = 0.3;
        while t < 1.05 {
            let (land, z_net) = fly(&model, hit.pos, plan.ball_vel_out, t, table.net_x_m());
            if (land[0] - plan.target[0]).abs() < 1e-3 {
                assert!((land[2] - plan.target[2]).abs() < 1e-3, "lands on target");
                assert!(
                    z_net.unwrap() > table.height_m + table.net_height_m,
                    "clears the net"
                );
                return;
            }
            t += 0.05;
        }
        panic!("never lands on the target");
    }
}
