//! `planner-bench`: the planner's accuracy and the striker's skill against the arena's physics.
//!
//! Both players are planners, so every serve has a planner receiving it; the serve machine's
//! launches follow the arena's default distribution, with motion-capture noise and delay on.
//! Ground truth for a serve's crossing of the receiver's hitting plane is the arena's true ball
//! state (position, velocity, spin) at the last control step before the crossing, integrated with
//! the arena's own flight and bounce models at 0.1 ms.

pub mod rally;
pub mod wbc;

use std::time::Instant;

use arena::Controller;
use arena::ball::{BounceModel, FlightModel, V3};
use arena::batch::ArenaBatch;
use arena::config::ArenaConfig;
use arena::{Arena, EventKind, RallyResult, Side};
use serde::Serialize;

use crate::estimate::{BallEstimate, EstimatorKind};
use crate::model::{BallModel, TableGeometry};
use crate::plan::plan_strike;
use crate::predict::{ShortBall, predict_strike};
use crate::striker::{PlannerConfig, Striker};

/// Horizons before impact at which prediction error is reported (s).
pub const HORIZONS_S: [f64; 6] = [0.6, 0.5, 0.4, 0.3, 0.2, 0.1];

/// Statistics of one quantity.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct Stats {
    /// Values.
    pub n: usize,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Mean.
    pub mean: f64,
}

/// The value at fraction `f` of sorted, non-empty `v` (nearest rank).
pub(crate) fn quantile(v: &[f64], f: f64) -> f64 {
    v[((v.len() - 1) as f64 * f).round() as usize]
}

fn stats(mut v: Vec<f64>) -> Stats {
    if v.is_empty() {
        return Stats::default();
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| quantile(&v, f);
    Stats {
        n: v.len(),
        median: q(0.5),
        p95: q(0.95),
        mean: v.iter().sum::<f64>() / v.len() as f64,
    }
}

/// Prediction accuracy at one horizon.
#[derive(Debug, Clone, Serialize)]
pub struct HorizonRow {
    /// Seconds before the true crossing.
    pub horizon_s: f64,
    /// Serves with a true crossing.
    pub serves_with_crossing: usize,
    /// Of those, serves with a prediction at this horizon.
    pub with_estimate: usize,
    /// with_estimate / serves_with_crossing.
    pub estimate_fraction: f64,
    /// Hit-position error (m) over the serves with an estimate.
    pub pos_err_m: Stats,
    /// Strike-time error (s).
    pub time_err_s: Stats,
}

/// One estimator's results.
#[derive(Debug, Clone, Serialize)]
pub struct EstimatorResult {
    /// Which estimator.
    pub estimator: EstimatorKind,
    /// Serves launched.
    pub serves: usize,
    /// Lets among them.
    pub lets: usize,
    /// Prediction accuracy per horizon.
    pub horizons: Vec<HorizonRow>,
    /// Receiver's paddle touched the serve / serves.
    pub contact_rate: f64,
    /// Ball surface came within 0.05 m of the receiver's blade.
    pub hit_rate_at_0_05: f64,
    /// Within 0.12 m.
    pub hit_rate_at_0_12: f64,
    /// Valid return of the serve / serves.
    pub valid_return_rate: f64,
    /// Rally lengths (valid returns per rally, both players) over all point rallies.
    pub rally_len_mean: f64,
    /// Longest rally.
    pub rally_len_max: u32,
    /// Rallies behind the rally statistics.
    pub rallies: usize,
    /// Rally-length histogram: counts per bin of [`rally::HIST_EDGES`].
    pub rally_len_hist: Vec<usize>,
    /// Per ball index in the rally (serve, 2nd, 3rd, later).
    pub balls: Vec<rally::BallRow>,
    /// Full re-plan cost (predict + plan) from recorded fresh estimates (us).
    pub plan_us: Stats,
    /// p99 of the same (us).
    pub plan_us_p99: f64,
    /// Every incoming ball as recorded (written by `--balls-jsonl`, not part of the summary).
    #[serde(skip)]
    pub ball_records: Vec<rally::BallRecord>,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Robot.
    pub robot: String,
    /// Serves per estimator.
    pub serves: usize,
    /// Per estimator.
    pub results: Vec<EstimatorResult>,
    /// Arena config hash.
    pub config_hash: String,
}

#[derive(Debug, Clone, Default)]
struct ServeLog {
    receiver: Option<Side>,
    /// (t_now, prediction (t_hit, pos) if any), receiver's own frame.
    preds: Vec<(f64, Option<(f64, V3)>)>,
    /// Latest truth state before the crossing: (t, p, v, w) own frame.
    truth: Option<(f64, V3, V3, V3)>,
    crossed: bool,
}

struct Recorder {
    current: ServeLog,
    done: Vec<ServeLog>,
    estimates: Vec<BallEstimate>,
    outcomes: Vec<arena::RallyOutcome>,
}

/// A world point in `side`'s own frame.
pub(crate) fn own(arena: &Arena, side: Side, p: V3) -> V3 {
    let f = arena.world.humanoids[side.index()].frame;
    let q = f.inverse_transform_point(rapier3d_vec(p));
    [q.x as f64, q.y as f64, q.z as f64]
}
/// A world vector in `side`'s own frame.
pub(crate) fn own_vec(arena: &Arena, side: Side, v: V3) -> V3 {
    let f = arena.world.humanoids[side.index()].frame;
    let q = f.rotation.inverse() * rapier3d_vec(v);
    [q.x as f64, q.y as f64, q.z as f64]
}
fn rapier3d_vec(p: V3) -> arena::rapier3d::math::Vector {
    arena::rapier3d::math::Vector::new(p[0] as f32, p[1] as f32, p[2] as f32)
}

impl Recorder {
    /// `front_x`: the front of the strike window (own frame); the truth state kept is the
    /// latest before the ball reaches it.
    fn observe(&mut self, arena: &Arena, strikers: &[Striker; 2], front_x: f64) {
        let out = arena.output();
        for e in &out.events {
            if let EventKind::Serve { server, .. } = e.kind {
                if self.current.receiver.is_some() {
                    self.done.push(std::mem::take(&mut self.current));
                }
                self.current.receiver = Some(server.other());
            }
            if let EventKind::Contact { player, .. } = e.kind
                && Some(player) == self.current.receiver
            {
                self.current.crossed = true; // truth stops at the receiver's contact
            }
        }
        self.outcomes.extend_from_slice(&out.rallies);
        let Some(recv) = self.current.receiver else {
            return;
        };
        let (p, v, w, parked) = arena.ball_truth();
        if !parked && !self.current.crossed {
            let (po, vo, wo) = (
                own(arena, recv, p),
                own_vec(arena, recv, v),
                own_vec(arena, recv, w),
            );
            if po[0] > front_x && vo[0] < 0.0 {
                self.current.truth = Some((arena.time_s(), po, vo, wo));
            } else if po[0] <= front_x {
                self.current.crossed = true;
            }
        }
        let s = &strikers[recv.index()];
        let pred = s.last_prediction().map(|h| (h.t_hit_s, h.pos));
        self.current.preds.push((arena.time_s(), pred));
        if let Some(e) = s.estimate()
            && self.estimates.len() < ESTIMATES_TIMED_MAX
        {
            self.estimates.push(e);
        }
        if !out.rallies.is_empty() && self.current.receiver.is_some() {
            self.done.push(std::mem::take(&mut self.current));
        }
    }
}

/// Recorded estimates timed for the planning cost.
pub const ESTIMATES_TIMED_MAX: usize = 5_000;

/// The true path from a true own-frame state, with the arena's models, sampled every 0.1 ms
/// until it passes `x = plane` (or leaves play): `(t, p)` with x decreasing.
fn truth_path(
    state: (f64, V3, V3, V3),
    flight: &FlightModel,
    bounce: &BounceModel,
    table: &TableGeometry,
    r: f64,
    plane: f64,
) -> Vec<(f64, V3)> {
    let (mut t, mut p, mut v, mut w) = state;
    let dt = 1e-4;
    let surface = table.height_m + r;
    let mut path = vec![(t, p)];
    for _ in 0..20_000 {
        let (p1, v1) = flight.rk4(p, v, w, dt);
        if p1[2] < surface && v1[2] < 0.0 && table.over_table(p1[0], p1[1]) {
            let (vb, wb) = bounce.apply(v1, w);
            p = [p1[0], p1[1], 2.0 * surface - p1[2]];
            v = vb;
            w = wb;
        } else {
            p = p1;
            v = v1;
        }
        t += dt;
        if p[2] < 0.0 || v[0] >= 0.0 {
            break;
        }
        path.push((t, p));
        if p[0] <= plane {
            break;
        }
    }
    path
}

/// Where and when a path from [`truth_path`] crosses `x` (None if it does not).
fn crossing(path: &[(f64, V3)], x: f64) -> Option<(f64, V3)> {
    let k = path.partition_point(|(_, p)| p[0] > x);
    if k == 0 || k == path.len() {
        return None;
    }
    let ((t0, p0), (t1, p1)) = (path[k - 1], path[k]);
    let a = (p0[0] - x) / (p0[0] - p1[0]);
    Some((
        t0 + a * (t1 - t0),
        [0, 1, 2].map(|i| p0[i] + a * (p1[i] - p0[i])),
    ))
}

/// Runs the benchmark for one estimator.
pub fn run_one(
    cfg: &ArenaConfig,
    planner: &PlannerConfig,
    serves: usize,
    threads: usize,
    progress: bool,
) -> Result<EstimatorResult, arena::ArenaError> {
    let arenas = (threads * 4).max(1);
    let table = TableGeometry::from_arena(cfg);
    // The strike window and short-ball rule come from the config and robot alone.
    let robot = arena::robot::RobotModel::load(&cfg.robot.name)?;
    let probe = Striker::new(planner.clone(), &robot, cfg, 0);
    let [front_x, plane_x] = probe.strike_window_x_m();
    let short = probe.short_ball();
    let per_arena = serves.div_ceil(arenas);
    let (recs, rally_recs) = play_serves(cfg, planner, arenas, threads, per_arena, progress)?;
    let horizons = prediction_accuracy(cfg, &recs, &table, plane_x);
    // The striker against the serve machine, and rallies.
    let outcomes: Vec<arena::RallyOutcome> = recs
        .iter()
        .flat_map(|r| r.outcomes.iter().take(per_arena).copied())
        .collect();
    let n = outcomes.len().max(1) as f64;
    let rate = |f: &dyn Fn(&arena::RallyOutcome) -> bool| {
        outcomes.iter().filter(|o| f(o)).count() as f64 / n
    };
    let lets = outcomes
        .iter()
        .filter(|o| matches!(o.result, RallyResult::Let { .. }))
        .count();
    let points: Vec<u32> = outcomes
        .iter()
        .filter(|o| matches!(o.result, RallyResult::Point { .. }))
        .map(|o| o.valid_returns[0] + o.valid_returns[1])
        .collect();

    let (plan_us, plan_us_p99) = planning_cost(planner, &recs, &table, [front_x, plane_x], short);
    Ok(EstimatorResult {
        estimator: planner.estimator.kind,
        serves: outcomes.len(),
        lets,
        horizons,
        contact_rate: rate(&|o| o.receiver_contact),
        hit_rate_at_0_05: rate(&|o| o.receiver_min_dist_m <= 0.05),
        hit_rate_at_0_12: rate(&|o| o.receiver_min_dist_m <= 0.12),
        valid_return_rate: rate(&|o| o.receiver_valid_return),
        rally_len_mean: if points.is_empty() {
            0.0
        } else {
            points.iter().sum::<u32>() as f64 / points.len() as f64
        },
        rally_len_max: points.iter().copied().max().unwrap_or(0),
        rallies: points.len(),
        rally_len_hist: rally::histogram(&points),
        balls: rally::rows(&rally_recs),
        plan_us,
        plan_us_p99,
        ball_records: rally::records(&rally_recs),
    })
}

/// Plays `per_arena` serves in each of `arenas` arenas (on `threads` threads) between
/// strikers; each arena's serve and rally records.
fn play_serves(
    cfg: &ArenaConfig,
    planner: &PlannerConfig,
    arenas: usize,
    threads: usize,
    per_arena: usize,
    progress: bool,
) -> Result<(Vec<Recorder>, Vec<rally::RallyRecorder>), arena::ArenaError> {
    let seeds: Vec<u64> = (0..arenas as u64).map(|i| 10_000 + i).collect();
    let mut batch = ArenaBatch::new(cfg, &seeds, threads)?;
    let robot = batch.arenas[0].robot().clone();
    let mut strikers: Vec<[Striker; 2]> = (0..arenas)
        .map(|i| {
            [
                Striker::new(planner.clone(), &robot, cfg, 2 * i as u64),
                Striker::new(planner.clone(), &robot, cfg, 2 * i as u64 + 1),
            ]
        })
        .collect();
    let [front_x, _] = strikers[0][0].strike_window_x_m();
    let mut recs: Vec<Recorder> = (0..arenas)
        .map(|_| Recorder {
            current: ServeLog::default(),
            done: vec![],
            estimates: vec![],
            outcomes: vec![],
        })
        .collect();
    let mut rally_recs: Vec<rally::RallyRecorder> = (0..arenas)
        .map(|_| rally::RallyRecorder::default())
        .collect();
    let table = TableGeometry::from_arena(cfg);
    let started = Instant::now();
    let mut last_report = Instant::now();
    loop {
        let finished = recs
            .iter()
            .filter(|r| r.outcomes.len() >= per_arena)
            .count();
        if finished == arenas {
            break;
        }
        batch.step_with(&mut strikers, |s, arena| {
            let o = arena.output();
            [
                s[0].act(&o.obs[0], &o.mocap[0]),
                s[1].act(&o.obs[1], &o.mocap[1]),
            ]
        });
        for (i, r) in batch.results.iter_mut().enumerate() {
            if r.is_err() {
                batch.arenas[i].reset(20_000 + i as u64 + recs[i].outcomes.len() as u64 * 1000)?;
                *r = Ok(());
            }
        }
        for i in 0..arenas {
            if recs[i].outcomes.len() < per_arena {
                recs[i].observe(&batch.arenas[i], &strikers[i], front_x);
                rally_recs[i].observe(&batch.arenas[i], &strikers[i], &table);
            }
        }
        if progress && last_report.elapsed().as_secs_f64() > 5.0 {
            let done: usize = recs.iter().map(|r| r.outcomes.len().min(per_arena)).sum();
            eprintln!(
                "  {:?}: {done}/{} rallies, {:.0} s",
                planner.estimator.kind,
                per_arena * arenas,
                started.elapsed().as_secs_f64()
            );
            last_report = Instant::now();
        }
    }

    Ok((recs, rally_recs))
}

/// Prediction accuracy at each of [`HORIZONS_S`]: each prediction scored against the true
/// crossing of its own strike plane (the strike point moves inside the window until it is
/// locked), at the horizon to that crossing.
fn prediction_accuracy(
    cfg: &ArenaConfig,
    recs: &[Recorder],
    table: &TableGeometry,
    plane_x: f64,
) -> Vec<HorizonRow> {
    let truth_flight = FlightModel::from_config(&cfg.ball, cfg.physics.gravity_mps2);
    let truth_bounce = BounceModel::table(&cfg.table, &cfg.ball);
    let mut per_h: Vec<(usize, usize, Vec<f64>, Vec<f64>)> =
        HORIZONS_S.iter().map(|_| (0, 0, vec![], vec![])).collect();
    for rec in recs {
        for log in &rec.done {
            let Some(state) = log.truth else { continue };
            // Each prediction is scored against the true crossing of its own strike plane (the
            // strike point moves inside the window until it is locked), at the horizon to that
            // crossing.
            let path = truth_path(
                state,
                &truth_flight,
                &truth_bounce,
                table,
                cfg.ball.radius_m,
                plane_x,
            );
            if crossing(&path, plane_x).is_none() {
                continue;
            }
            let scored: Vec<(f64, f64, V3, f64, V3)> = log
                .preds
                .iter()
                .filter_map(|&(t_now, pred)| {
                    let (t_hit, p) = pred?;
                    let (t_true, p_true) = crossing(&path, p[0])?;
                    Some((t_true - t_now, t_hit, p, t_true, p_true))
                })
                .collect();
            for (h, acc) in HORIZONS_S.iter().zip(per_h.iter_mut()) {
                acc.0 += 1;
                let best = scored
                    .iter()
                    .min_by(|a, b| (a.0 - h).abs().total_cmp(&(b.0 - h).abs()));
                if let Some(&(horizon, t_hit, p, t_true, p_true)) = best
                    && (horizon - h).abs() <= 0.0101
                {
                    acc.1 += 1;
                    let d = ((p[0] - p_true[0]).powi(2)
                        + (p[1] - p_true[1]).powi(2)
                        + (p[2] - p_true[2]).powi(2))
                    .sqrt();
                    acc.2.push(d);
                    acc.3.push((t_hit - t_true).abs());
                }
            }
        }
    }
    HORIZONS_S
        .iter()
        .zip(per_h)
        .map(|(&h, (n, k, d, t))| HorizonRow {
            horizon_s: h,
            serves_with_crossing: n,
            with_estimate: k,
            estimate_fraction: if n > 0 { k as f64 / n as f64 } else { 0.0 },
            pos_err_m: stats(d),
            time_err_s: stats(t),
        })
        .collect()
}

/// The planning cost (us per full re-plan: prediction and strike plan) over recorded
/// estimates that lead to a hit prediction; its statistics and 99th percentile.
fn planning_cost(
    planner: &PlannerConfig,
    recs: &[Recorder],
    table: &TableGeometry,
    window: [f64; 2],
    short: Option<ShortBall>,
) -> (Stats, f64) {
    let model = BallModel::new(&planner.model);
    let mut times = vec![];
    // Only estimates that lead to a hit prediction: a full re-plan (prediction and strike plan).
    for e in recs
        .iter()
        .flat_map(|r| r.estimates.iter())
        .take(ESTIMATES_TIMED_MAX)
    {
        if predict_strike(e, &model, table, window, short, true).is_err() {
            continue;
        }
        let t0 = Instant::now();
        if let Ok(hit) = predict_strike(e, &model, table, window, short, true) {
            std::hint::black_box(plan_strike(&hit, &model, table, &planner.plan, 0.006));
        }
        times.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let mut sorted = times.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let p99 = sorted
        .get(((sorted.len().max(1) - 1) as f64 * 0.99) as usize)
        .copied()
        .unwrap_or(0.0);

    (stats(times), p99)
}

/// Runs the planner `base` once per estimator of `estimators` (the first is the summary's).
pub fn run(
    cfg: &ArenaConfig,
    base: &PlannerConfig,
    estimators: &[EstimatorKind],
    serves: usize,
    threads: usize,
    progress: bool,
) -> Result<Report, arena::ArenaError> {
    let mut results = vec![];
    for &kind in estimators {
        let mut p = base.clone();
        p.estimator.kind = kind;
        results.push(run_one(cfg, &p, serves, threads, progress)?);
    }
    Ok(Report {
        robot: cfg.robot.name.clone(),
        serves,
        results,
        config_hash: cfg.hash(),
    })
}

/// The Markdown tables of a report.
pub fn markdown(r: &Report) -> String {
    let mut s = format!(
        "robot {} (arena config {}), {} serves per estimator\n\n",
        r.robot, r.config_hash, r.serves
    );
    for e in &r.results {
        s += &format!(
            "### estimator {:?}\n\n| horizon (s) | with estimate | pos err median (cm) | p95 (cm) | time err median (ms) | p95 (ms) |\n|---|---|---|---|---|---|\n",
            e.estimator
        );
        for h in &e.horizons {
            s += &format!(
                "| {:.1} | {}/{} ({:.1} %) | {:.2} | {:.2} | {:.1} | {:.1} |\n",
                h.horizon_s,
                h.with_estimate,
                h.serves_with_crossing,
                100.0 * h.estimate_fraction,
                100.0 * h.pos_err_m.median,
                100.0 * h.pos_err_m.p95,
                1000.0 * h.time_err_s.median,
                1000.0 * h.time_err_s.p95
            );
        }
        s += &format!(
            "\nserves {} (lets {}): contact {:.1} %, hit@0.05 {:.1} %, hit@0.12 {:.1} %, valid return {:.1} %; rallies {} (mean {:.2}, longest {} returns); re-plan {:.1} us median, {:.1} us p99\n\n",
            e.serves,
            e.lets,
            100.0 * e.contact_rate,
            100.0 * e.hit_rate_at_0_05,
            100.0 * e.hit_rate_at_0_12,
            100.0 * e.valid_return_rate,
            e.rallies,
            e.rally_len_mean,
            e.rally_len_max,
            e.plan_us.median,
            e.plan_us_p99
        );
        s += &balls_markdown(&e.balls);
        s += &format!(
            "\nrally lengths (valid returns per point): {}\n\n",
            rally::HIST_EDGES
                .iter()
                .zip(&e.rally_len_hist)
                .map(|(edge, n)| format!("{edge}+: {n}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    s
}

/// The per-ball-index table.
pub fn balls_markdown(rows: &[rally::BallRow]) -> String {
    let mut s = String::from(
        "| ball | n | contact | valid | landing err x (m) p10/med/p90 | y (m) | contact time err (ms) | out speed ratio | out yaw err (deg) | elev err (deg) | blade yaw err (deg) | blade elev err (deg) | blade speed ratio | spin err y (rad/s) | valid \\|y\\|<=0.3 / wider | failures |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let sp = |x: &rally::Spread, k: f64, d: usize| {
        format!(
            "{:.d$} / {:.d$} / {:.d$}",
            k * x.p10,
            k * x.median,
            k * x.p90
        )
    };
    for r in rows {
        s += &format!(
            "| {} | {} | {:.1} % | {:.1} % | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0} % / {:.0} % | {} |\n",
            r.bucket,
            r.balls,
            100.0 * r.contact_rate,
            100.0 * r.valid_return_rate,
            sp(&r.landing_err_x_m, 1.0, 2),
            sp(&r.landing_err_y_m, 1.0, 2),
            sp(&r.contact_time_err_s, 1000.0, 0),
            sp(&r.out_speed_ratio, 1.0, 2),
            sp(&r.out_yaw_err_deg, 1.0, 1),
            sp(&r.out_elevation_err_deg, 1.0, 1),
            sp(&r.blade_yaw_err_deg, 1.0, 1),
            sp(&r.blade_elevation_err_deg, 1.0, 1),
            sp(&r.blade_speed_ratio, 1.0, 2),
            sp(&r.spin_err_y_radps, 1.0, 0),
            100.0 * r.valid_return_rate_central,
            100.0 * r.valid_return_rate_wide,
            r.failures
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    s
}

/// The JSON summary (the default estimator's figures, and the others' beside them).
pub fn summary(r: &Report) -> serde_json::Value {
    let d = &r.results[0];
    let at = |e: &EstimatorResult, h: f64| {
        e.horizons
            .iter()
            .find(|x| (x.horizon_s - h).abs() < 1e-9)
            .cloned()
    };
    let h5 = at(d, 0.5);
    let h3 = at(d, 0.3);
    serde_json::json!({
        "robot": r.robot,
        "serves": r.serves,
        "estimator": d.estimator,
        "pred_err_m_median_at_0_5s": h5.as_ref().map(|h| h.pos_err_m.median),
        "pred_err_m_p95_at_0_5s": h5.as_ref().map(|h| h.pos_err_m.p95),
        "estimate_fraction_at_0_5s": h5.as_ref().map(|h| h.estimate_fraction),
        "timing_err_s_p95_at_0_3s": h3.as_ref().map(|h| h.time_err_s.p95),
        "contact_rate": d.contact_rate,
        "hit_rate_at_0_05": d.hit_rate_at_0_05,
        "hit_rate_at_0_12": d.hit_rate_at_0_12,
        "valid_return_rate": d.valid_return_rate,
        "rally_len_mean": d.rally_len_mean,
        "rally_len_max": d.rally_len_max,
        "valid_return_rate_by_ball": d.balls.iter().map(|b| (b.bucket.clone(), b.valid_return_rate)).collect::<std::collections::BTreeMap<_, _>>(),
        "rally_len_hist": d.rally_len_hist,
        "plan_us_median": d.plan_us.median,
        "plan_us_p99": d.plan_us_p99,
        "config_hash": r.config_hash,
        "all": r.results,
    })
}

/// Draws median and p95 hit-position error against horizon, one colour per estimator
/// (EKF blue, QuadFit red; solid median, dotted p95); y axis 0-20 cm with 5 cm grid lines,
/// x axis 0.6 s (left) to 0.1 s (right) before impact.
pub fn plot(r: &Report, path: &std::path::Path) -> Result<(), image::ImageError> {
    use image::{Rgb, RgbImage};
    let (w, h) = (640u32, 400u32);
    // Below the x axis: tick labels; left of the y axis: centimetres.
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let (x0, x1, y0, y1) = (60.0f64, 600.0f64, 370.0f64, 20.0f64);
    let xm = |hz: f64| x0 + (0.6 - hz) / 0.5 * (x1 - x0);
    let ym = |m: f64| y0 - (m / 0.20).min(1.0) * (y0 - y1);
    let line = |img: &mut RgbImage, a: (f64, f64), b: (f64, f64), c: Rgb<u8>, dotted: bool| {
        let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
        for i in 0..=n {
            if dotted && (i / 4) % 2 == 1 {
                continue;
            }
            let t = i as f64 / n as f64;
            let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
            for d in 0..2 {
                let (px, py) = (x as u32 + d, y as u32);
                if px < w && py < h {
                    img.put_pixel(px, py, c);
                }
            }
        }
    };
    let grey = Rgb([200, 200, 200]);
    let black = Rgb([0, 0, 0]);
    for k in 0..=4 {
        let y = ym(0.05 * k as f64);
        line(&mut img, (x0, y), (x1, y), grey, false);
        text(&mut img, &format!("{}", 5 * k), 30, y as u32 - 7, black);
    }
    for hz in HORIZONS_S {
        line(&mut img, (xm(hz), y0), (xm(hz), y1), grey, false);
        text(
            &mut img,
            &format!("{hz:.1}"),
            xm(hz) as u32 - 10,
            378,
            black,
        );
    }
    line(&mut img, (x0, y0), (x1, y0), Rgb([0, 0, 0]), false);
    line(&mut img, (x0, y0), (x0, y1), Rgb([0, 0, 0]), false);
    let colours = [Rgb([30, 80, 220]), Rgb([220, 50, 40])];
    for (e, c) in r.results.iter().zip(colours) {
        for pair in e.horizons.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            line(
                &mut img,
                (xm(a.horizon_s), ym(a.pos_err_m.median)),
                (xm(b.horizon_s), ym(b.pos_err_m.median)),
                c,
                false,
            );
            line(
                &mut img,
                (xm(a.horizon_s), ym(a.pos_err_m.p95)),
                (xm(b.horizon_s), ym(b.pos_err_m.p95)),
                c,
                true,
            );
        }
    }
    img.save(path)
}

/// Draws the rally-length histogram of the first result: one bar per bin of
/// [`rally::HIST_EDGES`] (labelled with its lower edge), height the share of points (0-100 %,
/// grid every 20 %), blue for the first estimator, red beside it for the second.
pub fn plot_hist(r: &Report, path: &std::path::Path) -> Result<(), image::ImageError> {
    use image::{Rgb, RgbImage};
    let (w, h) = (640u32, 400u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    let (x0, x1, y0, y1) = (60u32, 620u32, 360u32, 20u32);
    let bins = rally::HIST_EDGES.len() as u32;
    let slot = (x1 - x0) / bins;
    let black = Rgb([0, 0, 0]);
    let grey = Rgb([210, 210, 210]);
    for k in 0..=5u32 {
        let y = y0 - k * (y0 - y1) / 5;
        for x in x0..x1 {
            img.put_pixel(x, y, if k == 0 { black } else { grey });
        }
        text(
            &mut img,
            &format!("{}", 20 * k),
            10,
            y.saturating_sub(7),
            black,
        );
    }
    let colours = [Rgb([30, 80, 220]), Rgb([220, 50, 40])];
    for (i, (e, c)) in r.results.iter().zip(colours).enumerate() {
        let total = e.rally_len_hist.iter().sum::<usize>().max(1) as f64;
        for (b, &n) in e.rally_len_hist.iter().enumerate() {
            let frac = n as f64 / total;
            let top = y0 - (frac * (y0 - y1) as f64).round() as u32;
            let left = x0 + b as u32 * slot + 4 + i as u32 * (slot - 8) / 2;
            for x in left..left + (slot - 8) / 2 {
                for y in top..y0 {
                    img.put_pixel(x, y, c);
                }
            }
        }
    }
    for (b, edge) in rally::HIST_EDGES.iter().enumerate() {
        text(
            &mut img,
            &format!("{edge}"),
            x0 + b as u32 * slot + 6,
            y0 + 12,
            black,
        );
    }
    img.save(path)
}

/// 3x5 glyphs for digits and '.', each row 3 bits (MSB left).
const GLYPHS: [(char, [u8; 5]); 11] = [
    ('0', [7, 5, 5, 5, 7]),
    ('1', [2, 6, 2, 2, 7]),
    ('2', [7, 1, 7, 4, 7]),
    ('3', [7, 1, 7, 1, 7]),
    ('4', [5, 5, 7, 1, 1]),
    ('5', [7, 4, 7, 1, 7]),
    ('6', [7, 4, 7, 5, 7]),
    ('7', [7, 1, 1, 1, 1]),
    ('8', [7, 5, 7, 5, 7]),
    ('9', [7, 5, 7, 1, 7]),
    ('.', [0, 0, 0, 0, 2]),
];

/// Draws digits and '.' at 3x scale (tick labels in plots; other characters are skipped).
pub fn text(img: &mut image::RgbImage, s: &str, x: u32, y: u32, c: image::Rgb<u8>) {
    const SCALE: u32 = 3;
    for (i, ch) in s.chars().enumerate() {
        let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == ch) else {
            continue;
        };
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..3u32 {
                if bits & (4 >> col) != 0 {
                    for dx in 0..SCALE {
                        for dy in 0..SCALE {
                            let px = x + i as u32 * 4 * SCALE + col * SCALE + dx;
                            let py = y + r as u32 * SCALE + dy;
                            if px < img.width() && py < img.height() {
                                img.put_pixel(px, py, c);
                            }
                        }
                    }
                }
            }
        }
    }
}
