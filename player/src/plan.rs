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
    /// With [`Self::strike_front_behind_end_m`] smaller, it is the back of the strike window.
    pub plane_behind_end_m: f64,
    /// Front of the strike window behind the own end line (m): the ball is struck at the top
    /// of its bounce when that falls between this plane and `plane_behind_end_m`, at this plane
    /// if it is already falling there, at the back plane if it still rises there. Equal to
    /// `plane_behind_end_m`: HITTER's fixed plane. Default 0.05: planner-bench, g1, EKF, 1,000
    /// points, mean rally 4.04 against 2.89 on the fixed plane (0.1: 3.52), later balls
    /// returned 74.8 % against 63.3 %, serves 83.0 % against 86.6 % (docs/results/planner.md).
    pub strike_front_behind_end_m: f64,
    /// Time before the strike from which the strike plane chosen in the window is kept for the
    /// rest of the ball (s; the default 10 keeps the first prediction's): the apex's x moves a
    /// lot with a small change of the estimated vertical velocity. Chasing it (0) returned 2.09
    /// per rally, locking at 0.3 s 3.53, at the first prediction 3.98 (400 points each).
    pub strike_lock_s: f64,
    /// How far over the table, in front of the own end line, the blade reaches for a short ball
    /// (m): one that would bounce twice before the strike window is struck on its way down
    /// after its first bounce, at the last point `short_ball_height_m` above the surface within
    /// this reach. 0 turns it off (the ball is let go).
    pub short_ball_reach_m: f64,
    /// Lowest height of the ball's centre above the playing surface for a short ball's strike
    /// (m).
    pub short_ball_height_m: f64,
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
    /// Smallest clearance over the player's own end of the table for a ball struck below the
    /// playing surface behind it (m).
    pub own_end_margin_m: f64,
    /// The executed shot's systematic error, inverted when planning (fitted by `planner
    /// calibrate` from recorded contacts).
    pub aim: AimCorrection,
    /// Where each return is aimed: always the target above, or placed per ball.
    pub shots: ShotSelection,
}

/// How a player picks where its returns land: [`ShotPolicy::Centre`] returns every ball to
/// [`PlanConfig::target_depth`] / [`PlanConfig::target_y_m`] over [`PlanConfig::net_margin_m`]
/// (the ball the opponent finds easiest, so the rally default: planner against planner it
/// keeps rallies longest, `docs/results/planner.md`); [`ShotPolicy::Placed`] draws a landing
/// point and arc per incoming ball within [`ShotSelection`]'s ranges, drawn back toward the
/// centre target the harder the incoming ball is to return.
pub use vocab::ShotPolicy;

/// Shot selection: where a placed return may land and how high it may pass the net, and which
/// incoming balls leave room to place it.
///
/// The ranges cover what a serve puts on a receiver's half (the arena's serve machine, g1
/// receiver, 320 serves: bounce 0.34-0.83 m from the end line, p10-p90, i.e. a depth of
/// 0.39-0.75 of the half from the net; crossing the hitting plane at y -0.38 to +0.16 m), so a
/// placed ball stays one the receiving striker was built for. How freely a ball is placed
/// follows what the striker returns reliably (fixed plane, 600 points): 91 % of balls struck
/// within 0.5 m/s of their apex, 60 % of those falling faster than 1.5 m/s; 91 % of balls
/// struck with their centre at 0.95-1.0 m (0.17-0.22 m above a ball resting on the table), 49 %
/// below 0.8 m (0.02 m above it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShotSelection {
    /// Centre (the default) or placed.
    pub policy: ShotPolicy,
    /// Landing depth range, as fractions of the opponent's half from the net.
    pub depth: [f64; 2],
    /// Largest landing |y| (m; the table's half width is 0.7625).
    pub side_m_max: f64,
    /// Largest clearance over the net a placed ball is given (m; the smallest is
    /// [`PlanConfig::net_margin_m`]): a higher arc is slower and bounces higher.
    pub net_margin_m_max: f64,
    /// Vertical speed at the strike up to which a ball counts as easy (m/s).
    pub easy_vz_mps: f64,
    /// Vertical speed at the strike from which it counts as hard: played to the centre (m/s).
    pub hard_vz_mps: f64,
    /// Height of the ball's centre at the strike above a ball resting on the table from which
    /// it counts as easy (m).
    pub easy_height_m: f64,
    /// That height at or below which it counts as hard (m).
    pub hard_height_m: f64,
}

impl Default for ShotSelection {
    fn default() -> Self {
        Self {
            policy: ShotPolicy::Centre,
            depth: [0.39, 0.75],
            side_m_max: 0.45,
            net_margin_m_max: 0.25,
            easy_vz_mps: 0.5,
            hard_vz_mps: 1.5,
            easy_height_m: 0.17,
            hard_height_m: 0.02,
        }
    }
}

/// One incoming ball's draw for a placed shot: where in the ranges it aims (each in `[0, 1]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShotDraw {
    /// Along [`ShotSelection::depth`].
    pub depth: f64,
    /// Across `[-side_m_max, side_m_max]`.
    pub side: f64,
    /// Along `[net_margin_m, net_margin_m_max]`.
    pub arc: f64,
}

impl ShotSelection {
    /// How freely a ball struck as `hit` predicts can be placed: 1 for an easy ball (near its
    /// apex, high), 0 for a hard one (falling or rising fast, low), linear between; the lesser
    /// of the two.
    pub fn freedom(&self, hit: &HitPrediction, table: &TableGeometry, radius_m: f64) -> f64 {
        // 1 at or below `easy_vz_mps`, 0 at or above `hard_vz_mps`, linear between.
        let vz = hit.vel[2].abs();
        let by_vz = if self.hard_vz_mps > self.easy_vz_mps {
            ((self.hard_vz_mps - vz) / (self.hard_vz_mps - self.easy_vz_mps)).clamp(0.0, 1.0)
        } else {
            f64::from(u8::from(vz <= self.easy_vz_mps))
        };
        // 1 at or above `easy_height_m`, 0 at or below `hard_height_m`.
        let h = hit.pos[2] - (table.height_m + radius_m);
        let by_height = if self.easy_height_m > self.hard_height_m {
            ((h - self.hard_height_m) / (self.easy_height_m - self.hard_height_m)).clamp(0.0, 1.0)
        } else {
            f64::from(u8::from(h >= self.easy_height_m))
        };
        by_vz.min(by_height)
    }
}

impl PlanConfig {
    /// The landing target and net clearance of a ball: the centre target
    /// ([`PlanConfig::target_depth`], [`PlanConfig::target_y_m`], [`PlanConfig::net_margin_m`])
    /// for [`ShotPolicy::Centre`] or without a draw; else the draw's point within
    /// [`PlanConfig::shots`]' ranges, moved toward the centre target by the ball's lack of
    /// [`ShotSelection::freedom`].
    pub fn shot_target(
        &self,
        table: &TableGeometry,
        radius_m: f64,
        hit: &HitPrediction,
        draw: Option<ShotDraw>,
    ) -> (V3, f64) {
        let shots = &self.shots;
        let centre = (self.target_depth, self.target_y_m, self.net_margin_m);
        let (depth, y, margin) = match (shots.policy, draw) {
            (ShotPolicy::Placed, Some(d)) => {
                let f = shots.freedom(hit, table, radius_m);
                let lerp = |a: f64, b: f64, u: f64| a + (b - a) * u.clamp(0.0, 1.0);
                let depth = lerp(shots.depth[0], shots.depth[1], d.depth);
                let y = lerp(-shots.side_m_max, shots.side_m_max, d.side);
                let margin = lerp(self.net_margin_m, shots.net_margin_m_max, d.arc);
                (
                    lerp(centre.0, depth, f),
                    lerp(centre.1, y, f),
                    lerp(centre.2, margin, f),
                )
            }
            _ => centre,
        };
        let target = [
            table.net_x_m() + depth * table.length_m / 2.0,
            y,
            table.height_m + radius_m,
        ];
        (target, margin)
    }
}

/// How the outgoing ball velocity the striker produces differs, systematically, from the one it
/// planned the racket for: `v_true = speed_ratio * rotate(v_cmd, yaw_rad, elevation_rad)`, where
/// the rotation adds `yaw_rad` to the direction's azimuth (about +z, + to the hitter's left) and
/// `elevation_rad` to its elevation. The planner plans the racket for the command that this
/// model maps onto the outgoing velocity it wants.
///
/// The defaults are what `planner calibrate --robot g1 --sim-s 600` fits from the g1 striker's
/// shots with the spin-aware contact model (medians over 459 recorded shots, arena
/// `+physics.2`; `docs/results/planner.md`): the ball leaves 3.1 deg right of, 2.0 deg below
/// and at 0.965 of the commanded velocity. (A second pass, started from the first's output,
/// fitted -2.9 / -2.7 deg / 0.952 and played no better: 3.88 returns per rally against 4.09 over
/// 1,000 points.) Other robots, or other striker settings, should be calibrated for themselves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AimCorrection {
    /// Azimuth of the outgoing direction above the commanded one (rad).
    pub yaw_rad: f64,
    /// Elevation above the commanded one (rad).
    pub elevation_rad: f64,
    /// Outgoing speed over the commanded one.
    pub speed_ratio: f64,
}

impl Default for AimCorrection {
    fn default() -> Self {
        Self {
            yaw_rad: -0.05358,
            elevation_rad: -0.03421,
            speed_ratio: 0.965,
        }
    }
}

/// Azimuth (rad), elevation (rad) and speed of a velocity.
type Spherical = (f64, f64, f64);

fn azimuth_elevation(v: V3) -> Spherical {
    let speed = dot(v, v).sqrt();
    (v[1].atan2(v[0]), v[2].atan2(v[0].hypot(v[1])), speed)
}

fn from_azimuth_elevation(az: f64, el: f64, speed: f64) -> V3 {
    [
        speed * el.cos() * az.cos(),
        speed * el.cos() * az.sin(),
        speed * el.sin(),
    ]
}

impl AimCorrection {
    /// No correction.
    pub const NONE: Self = Self {
        yaw_rad: 0.0,
        elevation_rad: 0.0,
        speed_ratio: 1.0,
    };

    /// The outgoing velocity a command produces under this model.
    pub fn apply(&self, v_cmd: V3) -> V3 {
        let (az, el, speed) = azimuth_elevation(v_cmd);
        from_azimuth_elevation(
            az + self.yaw_rad,
            el + self.elevation_rad,
            speed * self.speed_ratio,
        )
    }

    /// The command that produces `v_want` under this model.
    pub fn command_for(&self, v_want: V3) -> V3 {
        let (az, el, speed) = azimuth_elevation(v_want);
        from_azimuth_elevation(
            az - self.yaw_rad,
            el - self.elevation_rad,
            speed / self.speed_ratio.max(1e-3),
        )
    }

    /// Fits the model from `(commanded, true)` outgoing velocities: the medians of the azimuth
    /// and elevation differences and of the speed ratio (medians, since a mishit is an outlier
    /// and not a bias). None without pairs.
    pub fn fit(pairs: &[(V3, V3)]) -> Option<Self> {
        let median = |mut v: Vec<f64>| -> Option<f64> {
            v.retain(|x| x.is_finite());
            if v.is_empty() {
                return None;
            }
            v.sort_by(|a, b| a.total_cmp(b));
            Some(v[v.len() / 2])
        };
        let wrap = |a: f64| {
            (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        let ae: Vec<(Spherical, Spherical)> = pairs
            .iter()
            .map(|(c, t)| (azimuth_elevation(*c), azimuth_elevation(*t)))
            .filter(|(c, _)| c.2 > 1e-6)
            .collect();
        Some(Self {
            yaw_rad: median(ae.iter().map(|(c, t)| wrap(t.0 - c.0)).collect())?,
            elevation_rad: median(ae.iter().map(|(c, t)| t.1 - c.1).collect())?,
            speed_ratio: median(ae.iter().map(|(c, t)| t.2 / c.2).collect())?,
        })
    }
}

impl Default for PlanConfig {
    fn default() -> Self {
        Self {
            plane_behind_end_m: 0.2,
            strike_front_behind_end_m: 0.05,
            strike_lock_s: 10.0,
            short_ball_reach_m: 0.0,
            short_ball_height_m: 0.06,
            target_depth: 0.5,
            target_y_m: 0.0,
            net_margin_m: 0.08,
            flight_time_s: [0.35, 1.0],
            flight_time_step_s: 0.05,
            racket_speed_mps_max: 6.0,
            own_end_margin_m: 0.03,
            aim: AimCorrection::default(),
            shots: ShotSelection::default(),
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
    /// Incoming ball spin as predicted (rad/s).
    pub ball_spin_in: V3,
    /// Planned outgoing ball velocity (what lands on the target).
    pub ball_vel_out: V3,
    /// The outgoing velocity the racket is planned for: `ball_vel_out` through the inverse of
    /// [`PlanConfig::aim`].
    pub ball_vel_cmd: V3,
    /// Blade centre at the strike.
    pub paddle_pos: V3,
    /// Blade normal (unit, pointing at the ball).
    pub paddle_normal: V3,
    /// Blade velocity at the strike.
    pub paddle_vel: V3,
    /// Forehand (the blade on the racket side of the body) or backhand: true out of
    /// [`plan_strike`]; the striker's footwork chooses (see `FootworkConfig`).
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

/// The height at which a ball struck at `(p, v)` crosses the player's own end line (None if it
/// comes down first or never gets there within [`CARRY_STEPS_MAX`] steps).
fn own_end_height(model: &BallModel, table: &TableGeometry, p: V3, v: V3) -> Option<f64> {
    let near = table.near_end_x_m;
    let (mut p, mut v) = (p, v);
    for _ in 0..CARRY_STEPS_MAX {
        let (p1, v1) = model.step(p, v, SHOT_DT_S);
        if p[0] < near && p1[0] >= near {
            return Some(p[2] + (near - p[0]) / (p1[0] - p[0]) * (p1[2] - p[2]));
        }
        if p1[2] < 0.0 {
            return None;
        }
        (p, v) = (p1, v1);
    }
    None
}

/// Longest flight simulated when checking the own-end clearance (steps of [`SHOT_DT_S`]).
pub const CARRY_STEPS_MAX: usize = 100;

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

/// Fixed-point iterations of the blade normal for a spinning ball (none without spin).
pub const SPIN_ITERATIONS: usize = 3;

/// Most Newton iterations of the shot solver.
pub const SHOT_ITERATIONS_MAX: usize = 12;

/// The plan for a predicted hit, or None if no return within the limits exists.
///
/// Flight times of the config's range are tried shortest first (HITTER's fast, flat returns);
/// the first whose outgoing velocity clears the net by `net_margin_m` (and, for a ball struck
/// below the playing surface behind the table, the player's own end by `own_end_margin_m`)
/// within the racket-speed limit is kept.
pub fn plan_strike(
    hit: &HitPrediction,
    model: &BallModel,
    table: &TableGeometry,
    cfg: &PlanConfig,
    half_thickness_m: f64,
) -> Option<StrikePlan> {
    let (target, margin) = cfg.shot_target(table, model.radius_m, hit, None);
    plan_strike_to(hit, model, table, cfg, half_thickness_m, target, margin)
}

/// [`plan_strike`] to a given landing target over a given net clearance (m), as
/// [`PlanConfig::shot_target`] chooses them.
#[allow(clippy::too_many_arguments)]
pub fn plan_strike_to(
    hit: &HitPrediction,
    model: &BallModel,
    table: &TableGeometry,
    cfg: &PlanConfig,
    half_thickness_m: f64,
    target: V3,
    net_margin_m: f64,
) -> Option<StrikePlan> {
    let net_top = table.height_m + table.net_height_m + model.radius_m;
    let e = model.paddle_restitution;
    let mut t = cfg.flight_time_s[0];
    let mut guess: Option<V3> = None;
    let surface = table.height_m + model.radius_m;
    let struck_low = hit.pos[2] < surface && hit.pos[0] < table.near_end_x_m;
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
        t += cfg.flight_time_step_s;
        let Some((v_out, z_net)) = solved else {
            continue;
        };
        if !z_net.is_some_and(|z| z >= net_top + net_margin_m) {
            continue;
        }
        let k = model.paddle_tangential;
        let v_cmd = cfg.aim.command_for(v_out);
        // With the racket moving along its normal, the outgoing tangential velocity is
        // `k v_in_t - (1 - k) slip(n)` (see [`rebound`]), so `n` is along
        // `v_cmd - k v_in + (1 - k) slip(n)`: a fixed point, started spinless; the slip is a few
        // percent of the velocities, so a few iterations converge.
        let mut n = [0.0; 3];
        let mut slip = [0.0; 3];
        let mut ok = true;
        for _ in 0..SPIN_ITERATIONS {
            let d = [0, 1, 2].map(|i| v_cmd[i] - k * hit.vel[i] + (1.0 - k) * slip[i]);
            let dn = dot(d, d).sqrt();
            if dn <= 1e-6 {
                ok = false;
                break;
            }
            n = [d[0] / dn, d[1] / dn, d[2] / dn];
            slip = spin_slip(hit.spin, n, model.radius_m);
        }
        if !ok {
            continue;
        }
        let vrn = (dot(v_cmd, n) + e * dot(hit.vel, n)) / (1.0 + e);
        if vrn.abs() > cfg.racket_speed_mps_max {
            continue;
        }
        if struck_low
            && !own_end_height(model, table, hit.pos, v_out)
                .is_some_and(|z| z >= surface + cfg.own_end_margin_m)
        {
            continue;
        }
        let off = model.radius_m + half_thickness_m;
        return Some(StrikePlan {
            t_strike_s: hit.t_hit_s,
            ball_pos: hit.pos,
            ball_vel_in: hit.vel,
            ball_spin_in: hit.spin,
            ball_vel_out: v_out,
            ball_vel_cmd: v_cmd,
            paddle_pos: [0, 1, 2].map(|k| hit.pos[k] - n[k] * off),
            paddle_normal: n,
            paddle_vel: n.map(|x| x * vrn),
            forehand: true,
            target,
            base_target: None,
        });
    }
    None
}

/// The outgoing velocity the contact model gives for racket velocity `v_r`, normal `n` (unit,
/// toward the ball), incoming velocity `v_in` and spin `w_in` of a ball of radius `r`: the
/// relative normal velocity reversed and scaled by `e`; the relative tangential velocity loses
/// `1 - k` of the contact point's slip, the slip being the tangential velocity of the ball's
/// surface where it touches the blade (`v_in + w_in x (-r n)` relative to the blade). Without
/// spin this is the centre's tangential velocity scaled by `k` (HITTER's frictionless blade at
/// `k = 1`); with it, a ball with topspin leaves higher and backspin lower (fitted against the
/// arena's contacts, `docs/results/planner.md`).
pub fn rebound(v_in: V3, w_in: V3, n: V3, v_r: V3, e: f64, k: f64, r: f64) -> V3 {
    let rel = sub(v_in, v_r);
    let rn = dot(rel, n);
    let rel_t = [0, 1, 2].map(|i| rel[i] - rn * n[i]);
    let slip = spin_slip(w_in, n, r);
    [0, 1, 2].map(|i| v_r[i] - e * rn * n[i] + rel_t[i] - (1.0 - k) * (rel_t[i] + slip[i]))
}

/// The spin's share of the contact point's tangential velocity, `w x (-r n)` (perpendicular to
/// `n`).
pub fn spin_slip(w: V3, n: V3, r: f64) -> V3 {
    let c = [
        w[1] * n[2] - w[2] * n[1],
        w[2] * n[0] - w[0] * n[2],
        w[0] * n[1] - w[1] * n[0],
    ];
    c.map(|x| -r * x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BallModelConfig;

    #[test]
    fn planned_racket_velocity_gives_the_planned_outgoing_velocity() {
        let model = BallModel::new(&BallModelConfig::default());
        let table = TableGeometry::default();
        let cfg = PlanConfig {
            aim: AimCorrection::NONE,
            ..PlanConfig::default()
        };
        let mut normals = vec![];
        // Spinless, then topspin as a return carries it (the blade's fixed point converges to
        // well under a millimetre per second).
        for (spin, tol) in [([0.0; 3], 1e-9), ([5.0, -60.0, 10.0], 1e-3)] {
            let hit = HitPrediction {
                t_hit_s: 1.0,
                pos: [0.35, -0.2, 1.0],
                vel: [-4.0, 0.3, 1.2],
                spin,
                own_bounces: 1,
            };
            let plan = plan_strike(&hit, &model, &table, &cfg, 0.006).unwrap();
            for k in 0..3 {
                assert!(
                    (plan.ball_vel_cmd[k] - plan.ball_vel_out[k]).abs() < 1e-9,
                    "no correction"
                );
            }
            let out = rebound(
                hit.vel,
                hit.spin,
                plan.paddle_normal,
                plan.paddle_vel,
                model.paddle_restitution,
                model.paddle_tangential,
                model.radius_m,
            );
            for k in 0..3 {
                assert!(
                    (out[k] - plan.ball_vel_cmd[k]).abs() < tol,
                    "{out:?} vs {:?}",
                    plan.ball_vel_out
                );
            }
            // And that velocity lands on the target, clearing the net.
            let mut t = 0.3;
            let landed = loop {
                let (land, z_net) = fly(&model, hit.pos, plan.ball_vel_out, t, table.net_x_m());
                if (land[0] - plan.target[0]).abs() < 1e-3 {
                    assert!((land[2] - plan.target[2]).abs() < 1e-3, "lands on target");
                    assert!(
                        z_net.unwrap() > table.height_m + table.net_height_m,
                        "clears the net"
                    );
                    break true;
                }
                t += 0.05;
                if t > 1.05 {
                    break false;
                }
            };
            assert!(landed, "never lands on the target");
            normals.push(plan.paddle_normal);
        }
        // The spin turns the blade: the plan does use it.
        let turned = dot(normals[0], normals[1]).clamp(-1.0, 1.0).acos();
        assert!(turned > 0.01, "{turned} rad");
    }

    #[test]
    fn aim_correction_inverts_and_the_fit_recovers_an_injected_bias() {
        let bias = AimCorrection {
            yaw_rad: -0.08,
            elevation_rad: 0.05,
            speed_ratio: 0.93,
        };
        let v = [5.0, -0.4, 1.5];
        let back = bias.apply(bias.command_for(v));
        for k in 0..3 {
            assert!((back[k] - v[k]).abs() < 1e-9, "{back:?}");
        }
        // Recorded shots: varied commands, the biased outcome with scatter and 10 % mishits.
        let mut seed = 12345u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let pairs: Vec<(V3, V3)> = (0..400)
            .map(|i| {
                let cmd = [4.0 + 2.0 * uniform(), uniform(), 1.0 + uniform()];
                let scatter = AimCorrection {
                    yaw_rad: bias.yaw_rad + 0.04 * uniform(),
                    elevation_rad: bias.elevation_rad + 0.04 * uniform(),
                    speed_ratio: bias.speed_ratio * (1.0 + 0.1 * uniform()),
                };
                let out = if i % 10 == 0 {
                    [-1.0, 3.0, 0.0] // a mishit
                } else {
                    scatter.apply(cmd)
                };
                (cmd, out)
            })
            .collect();
        let fit = AimCorrection::fit(&pairs).unwrap();
        assert!((fit.yaw_rad - bias.yaw_rad).abs() < 0.005, "{fit:?}");
        assert!(
            (fit.elevation_rad - bias.elevation_rad).abs() < 0.005,
            "{fit:?}"
        );
        assert!((fit.speed_ratio - bias.speed_ratio).abs() < 0.01, "{fit:?}");
        assert!(AimCorrection::fit(&[]).is_none());
        // Planning through the fitted model lands the modelled outcome on the target.
        let model = BallModel::new(&BallModelConfig::default());
        let table = TableGeometry::default();
        let hit = HitPrediction {
            t_hit_s: 1.0,
            pos: [0.35, -0.2, 1.0],
            vel: [-4.0, 0.3, 1.2],
            spin: [0.0; 3],
            own_bounces: 1,
        };
        let cfg = PlanConfig {
            aim: bias,
            ..PlanConfig::default()
        };
        let plan = plan_strike(&hit, &model, &table, &cfg, 0.006).unwrap();
        let produced = bias.apply(plan.ball_vel_cmd);
        for (p, want) in produced.iter().zip(plan.ball_vel_out) {
            assert!((p - want).abs() < 1e-9);
        }
    }

    #[test]
    fn placed_shots_stay_in_their_ranges_and_play_hard_balls_to_the_centre() {
        let model = BallModel::new(&BallModelConfig::default());
        let table = TableGeometry::default();
        let r = model.radius_m;
        let mut cfg = PlanConfig {
            aim: AimCorrection::NONE,
            ..PlanConfig::default()
        };
        let centre = cfg.shot_target(&table, r, &easy_hit(), None);
        let draw = ShotDraw {
            depth: 1.0,
            side: 0.0,
            arc: 1.0,
        };
        // The centre policy ignores a draw.
        assert_eq!(cfg.shot_target(&table, r, &easy_hit(), Some(draw)), centre);
        cfg.shots.policy = ShotPolicy::Placed;
        let (target, margin) = cfg.shot_target(&table, r, &easy_hit(), Some(draw));
        let deep = table.net_x_m() + cfg.shots.depth[1] * table.length_m / 2.0;
        assert!((target[0] - deep).abs() < 1e-9, "{target:?}");
        assert!(
            (target[1] + cfg.shots.side_m_max).abs() < 1e-9,
            "{target:?}"
        );
        assert!((margin - cfg.shots.net_margin_m_max).abs() < 1e-9);
        // A ball falling fast at the strike is played to the centre; one half-way is half-way.
        let mut hard = easy_hit();
        hard.vel[2] = -cfg.shots.hard_vz_mps - 0.1;
        assert_eq!(cfg.shot_target(&table, r, &hard, Some(draw)), centre);
        let mut half = easy_hit();
        half.vel[2] = -0.5 * (cfg.shots.easy_vz_mps + cfg.shots.hard_vz_mps);
        let (t_half, _) = cfg.shot_target(&table, r, &half, Some(draw));
        assert!((t_half[1] - 0.5 * (centre.0[1] + target[1])).abs() < 1e-9);
        // So is a low one.
        let mut low = easy_hit();
        low.pos[2] = table.height_m + r + cfg.shots.hard_height_m - 0.01;
        assert_eq!(cfg.shot_target(&table, r, &low, Some(draw)), centre);
        // And the plan to the placed target lands there, over the higher arc.
        let plan =
            plan_strike_to(&easy_hit(), &model, &table, &cfg, 0.006, target, margin).unwrap();
        assert_eq!(plan.target, target);
        let mut t = 0.3;
        while t < 1.05 {
            let (land, z_net) = fly(&model, plan.ball_pos, plan.ball_vel_out, t, table.net_x_m());
            if (land[0] - target[0]).abs() < 2e-3 {
                assert!((land[1] - target[1]).abs() < 2e-3, "{land:?}");
                let top = table.height_m + table.net_height_m + r;
                assert!(z_net.unwrap() >= top + margin - 1e-3, "{z_net:?}");
                return;
            }
            t += 0.01;
        }
        panic!("the placed shot never reaches its target");
    }

    fn easy_hit() -> HitPrediction {
        HitPrediction {
            t_hit_s: 1.0,
            pos: [0.35, -0.2, 0.97],
            vel: [-4.0, 0.3, 0.1],
            spin: [0.0; 3],
            own_bounces: 1,
        }
    }
}
