//! Per-ball statistics of planner-vs-planner rallies: every incoming ball (the serve, the return
//! of the serve, ...) is logged for its receiver, with what the receiver's plan wanted and what the
//! arena's physics did (true contact time, outgoing velocity, landing point), so failures can be
//! told apart by ball index and by cause.

use std::collections::BTreeMap;

use arena::Controller;
use arena::ball::V3;
use arena::config::ArenaConfig;
use arena::referee::PointReason;
use arena::robot::RobotModel;
use arena::{Arena, EventKind, Side};
use serde::Serialize;

use super::{own, own_vec, quantile};
use crate::model::TableGeometry;
use crate::plan::StrikePlan;
use crate::predict::NoHit;
use crate::striker::{PlannerConfig, Striker};

/// Ball-index buckets reported: the serve, the 2nd and 3rd balls, and every later one.
pub const BUCKETS: [&str; 4] = ["serve", "2nd", "3rd", "later"];

/// A signed quantity's spread.
#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct Spread {
    /// Values.
    pub n: usize,
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
}

/// The spread of a set of values.
pub fn spread(mut v: Vec<f64>) -> Spread {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return Spread::default();
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |f: f64| quantile(&v, f);
    Spread {
        n: v.len(),
        p10: q(0.1),
        median: q(0.5),
        p90: q(0.9),
    }
}

/// One incoming ball, in its receiver's own frame (m, m/s, rad/s): what [`records`] returns and
/// `planner-bench --balls-jsonl` writes.
#[derive(Debug, Clone, Serialize)]
pub struct BallRecord {
    /// 0 for the serve, 1 for its return, ...
    pub index: u32,
    /// Who received it.
    pub receiver: Side,
    /// The receiver's paddle touched it.
    pub contact: bool,
    /// The receiver returned it validly.
    pub valid: bool,
    /// The receiver's plan at its first contact.
    pub plan: Option<StrikePlan>,
    /// Its latest plan before any contact.
    pub last_plan: Option<StrikePlan>,
    /// Why its latest prediction for this ball found nothing to hit, if so.
    pub last_no_hit: Option<NoHit>,
    /// Without a contact by its latest plan's strike time: the carriage `(x, y, yaw)` and its
    /// target at the first control step at or after it.
    pub carriage_at_strike: Option<([f64; 3], [f64; 3])>,
    /// And the true ball centre and blade centre at the first physics step at or after it.
    pub ball_blade_at_strike: Option<(V3, V3)>,
    /// And the arm at that control step, by the planner's kinematic model.
    pub arm_at_strike: Option<ArmStep>,
    /// For a ball the receiver never touched: every control step's plan and arm, from its first
    /// plan to the point's end.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub arm_trace: Vec<ArmStep>,
    /// Carriage `(x, y, yaw)` at the contact.
    pub carriage: [f64; 3],
    /// Time of the contact (s, arena clock).
    pub t_contact_s: f64,
    /// Physics step of the contact; the outgoing velocity is read two steps later.
    #[serde(skip)]
    contact_step: Option<u64>,
    /// True ball velocity two steps after the contact.
    pub vel_out: Option<V3>,
    /// True blade normal and velocity at the contact.
    pub blade: Option<(V3, V3)>,
    /// Ball centre minus blade centre one step after the contact.
    pub blade_offset: Option<V3>,
    /// True ball velocity on the step before the contact.
    pub vel_in: V3,
    /// True ball spin on the step before the contact.
    pub spin_in: V3,
    /// The latest true velocity and spin before the contact (scratch).
    #[serde(skip)]
    vel_last: V3,
    #[serde(skip)]
    spin_last: V3,
    /// Where the return first bounced, or reached table height beside the table.
    pub landing: Option<V3>,
    #[serde(skip)]
    prev_z: f64,
    /// The ball's latest position after the contact (scratch).
    #[serde(skip)]
    last_pos: V3,
    /// How the receiver lost the point on this ball, if it did.
    pub failure: Option<PointReason>,
}

impl BallRecord {
    fn new(index: u32, receiver: Side) -> Self {
        Self {
            index,
            receiver,
            contact: false,
            valid: false,
            plan: None,
            last_plan: None,
            last_no_hit: None,
            carriage_at_strike: None,
            ball_blade_at_strike: None,
            arm_at_strike: None,
            arm_trace: Vec::new(),
            carriage: [0.0; 3],
            t_contact_s: 0.0,
            contact_step: None,
            vel_out: None,
            blade: None,
            blade_offset: None,
            vel_in: [0.0; 3],
            vel_last: [0.0; 3],
            spin_in: [0.0; 3],
            spin_last: [0.0; 3],
            landing: None,
            prev_z: f64::NAN,
            last_pos: [0.0; 3],
            failure: None,
        }
    }
}

/// Where the arm holds the blade at one control step of a missed ball (own frame, s, m): tells
/// an IK reference that does not reach the plan from joints that do not follow their reference.
/// The steps of [`BallRecord::arm_trace`], and [`BallRecord::arm_at_strike`].
#[derive(Debug, Clone, Serialize)]
pub struct ArmStep {
    /// Arena time.
    pub t_s: f64,
    /// The plan's strike time.
    pub t_strike_s: f64,
    /// The plan's blade centre at the strike.
    pub plan: V3,
    /// The IK reference's blade centre.
    pub reference: V3,
    /// The measured joints' blade centre.
    pub measured: V3,
    /// Per blade-chain joint: robot index, reference angle and measured angle (rad) and measured
    /// velocity (rad/s).
    pub joints: Vec<(usize, f64, f64, f64)>,
}

/// Logs every incoming ball of one arena.
#[derive(Debug, Default)]
pub struct RallyRecorder {
    current: Option<BallRecord>,
    done: Vec<BallRecord>,
}

impl RallyRecorder {
    /// Reads one control step's output.
    pub fn observe(&mut self, arena: &Arena, strikers: &[Striker; 2], table: &TableGeometry) {
        let out = arena.output();
        let surface = table.height_m + arena.config().ball.radius_m;
        let mut events = out.events.iter().peekable();
        for s in &out.truth {
            if let Some(b) = self.current.as_mut()
                && !b.contact
                && !s.parked
            {
                // Events of a step are read after its sample, so the step before the contact's
                // is the one kept when the contact arrives.
                b.vel_in = b.vel_last;
                b.vel_last = own_vec(arena, b.receiver, s.ball[1]);
                b.spin_in = b.spin_last;
                b.spin_last = own_vec(arena, b.receiver, s.ball[2]);
            }
            if let Some(b) = self.current.as_mut()
                && b.contact
            {
                let p = own(arena, b.receiver, s.ball[0]);
                if b.contact_step.is_some_and(|c| s.step == c + 1) && b.blade.is_none() {
                    let [c, n, v] = s.paddle[b.receiver.index()].map(|x| x.map(|c| c as f64));
                    b.blade = Some((own_vec(arena, b.receiver, n), own_vec(arena, b.receiver, v)));
                    let c = own(arena, b.receiver, c);
                    b.blade_offset = Some([p[0] - c[0], p[1] - c[1], p[2] - c[2]]);
                }
                if b.contact_step.is_some_and(|c| s.step >= c + 2) && b.vel_out.is_none() {
                    b.vel_out = Some(own_vec(arena, b.receiver, s.ball[1]));
                }
                let after = b.contact_step.is_some_and(|c| s.step > c);
                if after
                    && b.landing.is_none()
                    && b.prev_z > surface
                    && p[2] <= surface
                    && !s.parked
                {
                    b.landing = Some(p);
                }
                if after {
                    b.prev_z = p[2];
                    b.last_pos = p;
                }
            }
            while let Some(e) = events.next_if(|e| e.step <= s.step) {
                self.event(e, arena, strikers);
            }
        }
        for e in events {
            self.event(e, arena, strikers);
        }
        self.trace_plan(arena, strikers);
    }

    /// While the receiver has not touched the ball: its latest plan, the arm's reference and
    /// measured blade each step, why nothing could be hit, and at the strike time the
    /// carriage, the arm and the ball and blade positions.
    fn trace_plan(&mut self, arena: &Arena, strikers: &[Striker; 2]) {
        let out = arena.output();
        if let Some(b) = self.current.as_mut()
            && !b.contact
        {
            let s = &strikers[b.receiver.index()];
            let o = &out.obs[b.receiver.index()];
            if let Some(p) = s.plan() {
                b.last_plan = Some(*p);
            }
            let arm = |p: &StrikePlan| {
                let reference = s.reference_blade()?;
                let q: Vec<f64> = o.joint_pos.iter().map(|&x| x as f64).collect();
                Some(ArmStep {
                    t_s: arena.time_s(),
                    t_strike_s: p.t_strike_s,
                    plan: p.paddle_pos,
                    reference,
                    measured: s.blade_at(&q, o.carriage.map(|x| x as f64)),
                    joints: s
                        .reference_joints()
                        .map(|(j, r)| (j, r, q[j], o.joint_vel[j] as f64))
                        .collect(),
                })
            };
            if let Some(step) = s.plan().and_then(arm) {
                b.arm_trace.push(step);
            }
            b.last_no_hit = s.last_no_hit();
            if let Some(p) = b.last_plan
                && b.carriage_at_strike.is_none()
                && arena.time_s() >= p.t_strike_s
            {
                b.carriage_at_strike = Some((
                    o.carriage.map(|x| x as f64),
                    p.base_target.unwrap_or([0.0; 3]),
                ));
                b.arm_at_strike = arm(&p);
                // The physics step at the strike time (truth holds every step).
                if let Some(t) = out
                    .truth
                    .iter()
                    .find(|t| t.t_s >= p.t_strike_s)
                    .or(out.truth.last())
                {
                    let blade = t.paddle[b.receiver.index()][0].map(|x| x as f64);
                    b.ball_blade_at_strike = Some((
                        own(arena, b.receiver, t.ball[0]),
                        own(arena, b.receiver, blade),
                    ));
                }
            }
        }
    }

    fn event(&mut self, e: &arena::Event, arena: &Arena, strikers: &[Striker; 2]) {
        match e.kind {
            EventKind::Serve { server, .. } => {
                self.finish();
                self.current = Some(BallRecord::new(0, server.other()));
            }
            EventKind::Contact { player, .. } => {
                if let Some(b) = self.current.as_mut()
                    && b.receiver == player
                    && !b.contact
                {
                    let o = &arena.output().obs[player.index()];
                    b.contact = true;
                    b.arm_trace = Vec::new();
                    b.plan = strikers[player.index()].plan().copied();
                    b.carriage = o.carriage.map(|x| x as f64);
                    b.t_contact_s = e.t_s;
                    b.contact_step = Some(e.step);
                    b.prev_z = f64::NAN;
                }
            }
            EventKind::Bounce { .. } => {
                // The table contact holds the centre about a radius above the surface, so the
                // height crossing above only catches balls that miss the table.
                if let Some(b) = self.current.as_mut()
                    && b.contact
                    && b.landing.is_none()
                {
                    b.landing = Some(b.last_pos);
                }
            }
            EventKind::ValidReturn { player } => {
                if let Some(b) = self.current.as_mut()
                    && b.receiver == player
                {
                    b.valid = true;
                    let next = BallRecord::new(b.index + 1, player.other());
                    self.finish();
                    self.current = Some(next);
                }
            }
            EventKind::Point { winner, reason } => {
                if let Some(b) = self.current.as_mut()
                    && b.receiver == winner.other()
                {
                    b.failure = Some(reason);
                }
                self.finish();
            }
            EventKind::Let { .. } => self.current = None,
            _ => {}
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.current.take() {
            self.done.push(b);
        }
    }
}

/// Every ball of every recorder, in order.
pub fn records(recs: &[RallyRecorder]) -> Vec<BallRecord> {
    recs.iter().flat_map(|r| r.done.iter().cloned()).collect()
}

/// What one ball-index bucket measured.
#[derive(Debug, Clone, Serialize, Default)]
pub struct BallRow {
    /// Bucket name (see [`BUCKETS`]).
    pub bucket: String,
    /// Incoming balls.
    pub balls: usize,
    /// Receiver's paddle touched the ball.
    pub contact_rate: f64,
    /// Valid return.
    pub valid_return_rate: f64,
    /// Landing point minus the plan's target along the table (m; + is long), over contacts.
    pub landing_err_x_m: Spread,
    /// The same across the table (m; + is to the hitter's left).
    pub landing_err_y_m: Spread,
    /// Contact time minus the planned strike time (s).
    pub contact_time_err_s: Spread,
    /// True outgoing speed over the planned one.
    pub out_speed_ratio: Spread,
    /// True outgoing direction minus the planned one, in yaw (deg; + is to the hitter's left).
    pub out_yaw_err_deg: Spread,
    /// The same in elevation (deg; + is higher).
    pub out_elevation_err_deg: Spread,
    /// True blade normal minus the planned one at the contact, in yaw (deg).
    pub blade_yaw_err_deg: Spread,
    /// The same in elevation (deg).
    pub blade_elevation_err_deg: Spread,
    /// True blade speed along the planned normal over the planned racket speed.
    pub blade_speed_ratio: Spread,
    /// The plan's predicted incoming spin minus the true spin at the contact, about the
    /// hitter's y axis (top- or backspin; rad/s).
    pub spin_err_y_radps: Spread,
    /// |y| of the planned strike point (m).
    pub strike_abs_y_m: Spread,
    /// Carriage yaw at the contact (deg).
    pub carriage_yaw_deg: Spread,
    /// Valid returns among balls whose planned strike was within 0.3 m of the centre line.
    pub valid_return_rate_central: f64,
    /// Valid returns among the others.
    pub valid_return_rate_wide: f64,
    /// How the rallies that ended on this ball were lost by its receiver.
    pub failures: BTreeMap<String, usize>,
}

/// The rows of all buckets from every arena's recorder.
pub fn rows(recs: &[RallyRecorder]) -> Vec<BallRow> {
    let balls: Vec<&BallRecord> = recs.iter().flat_map(|r| r.done.iter()).collect();
    BUCKETS
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let mine: Vec<&&BallRecord> = balls
                .iter()
                .filter(|b| (b.index as usize).min(BUCKETS.len() - 1) == k)
                .collect();
            row(name, &mine)
        })
        .collect()
}

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

fn row(name: &str, balls: &[&&BallRecord]) -> BallRow {
    let n = balls.len().max(1) as f64;
    let frac = |f: &dyn Fn(&BallRecord) -> bool| balls.iter().filter(|b| f(b)).count() as f64 / n;
    let with_plan: Vec<(&BallRecord, &StrikePlan)> = balls
        .iter()
        .filter_map(|b| b.plan.as_ref().map(|p| (**b, p)))
        .collect();
    let of = |f: &dyn Fn(&BallRecord, &StrikePlan) -> Option<f64>| {
        spread(with_plan.iter().filter_map(|(b, p)| f(b, p)).collect())
    };
    let yaw = |v: V3| v[1].atan2(v[0]);
    let elev = |v: V3| v[2].atan2(v[0].hypot(v[1]));
    let norm = |v: V3| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let wrap = |a: f64| {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let planned: Vec<&BallRecord> = balls
        .iter()
        .map(|b| **b)
        .filter(|b| b.plan.is_some())
        .collect();
    let rate_where = |f: &dyn Fn(&StrikePlan) -> bool| {
        let sel: Vec<&&BallRecord> = planned
            .iter()
            .filter(|b| f(b.plan.as_ref().unwrap()))
            .collect();
        if sel.is_empty() {
            0.0
        } else {
            sel.iter().filter(|b| b.valid).count() as f64 / sel.len() as f64
        }
    };
    let mut failures = BTreeMap::new();
    for b in balls {
        if let Some(r) = b.failure {
            let key = serde_json::to_value(r)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_else(|| format!("{r:?}"));
            *failures.entry(key).or_insert(0) += 1;
        }
    }
    BallRow {
        bucket: name.to_owned(),
        balls: balls.len(),
        contact_rate: frac(&|b| b.contact),
        valid_return_rate: frac(&|b| b.valid),
        landing_err_x_m: of(&|b, p| b.landing.map(|l| l[0] - p.target[0])),
        landing_err_y_m: of(&|b, p| b.landing.map(|l| l[1] - p.target[1])),
        contact_time_err_s: of(&|b, p| Some(b.t_contact_s - p.t_strike_s)),
        out_speed_ratio: of(&|b, p| b.vel_out.map(|v| norm(v) / norm(p.ball_vel_out))),
        out_yaw_err_deg: of(&|b, p| b.vel_out.map(|v| deg(wrap(yaw(v) - yaw(p.ball_vel_out))))),
        out_elevation_err_deg: of(&|b, p| b.vel_out.map(|v| deg(elev(v) - elev(p.ball_vel_out)))),
        blade_yaw_err_deg: of(&|b, p| {
            b.blade
                .map(|(n, _)| deg(wrap(yaw(n) - yaw(p.paddle_normal))))
        }),
        blade_elevation_err_deg: of(&|b, p| {
            b.blade.map(|(n, _)| deg(elev(n) - elev(p.paddle_normal)))
        }),
        blade_speed_ratio: of(&|b, p| {
            let planned = norm(p.paddle_vel);
            b.blade.filter(|_| planned > 1e-6).map(|(_, v)| {
                let n = p.paddle_normal;
                (v[0] * n[0] + v[1] * n[1] + v[2] * n[2]) / planned
            })
        }),
        spin_err_y_radps: of(&|b, p| b.contact.then(|| p.ball_spin_in[1] - b.spin_in[1])),
        strike_abs_y_m: of(&|_, p| Some(p.ball_pos[1].abs())),
        carriage_yaw_deg: of(&|b, _| Some(deg(b.carriage[2]))),
        valid_return_rate_central: rate_where(&|p| p.ball_pos[1].abs() <= 0.3),
        valid_return_rate_wide: rate_where(&|p| p.ball_pos[1].abs() > 0.3),
        failures,
    }
}

/// A rally found by [`find_long_rally`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct FoundRally {
    /// Arena seed of the match it belongs to.
    pub seed: u64,
    /// Its serve index in that match (what `arena::tools::export::record_with` takes).
    pub serve_index: u32,
    /// Valid returns in it (both players).
    pub returns: u32,
}

/// The planner strikers of a planner-vs-planner match (skill-noise seeds 1 and 2, as
/// [`find_long_rally`] plays them).
pub fn match_strikers(
    cfg: &ArenaConfig,
    planner: &PlannerConfig,
    robot: &RobotModel,
) -> [Striker; 2] {
    [1, 2].map(|s| Striker::new(planner.clone(), robot, cfg, s))
}

/// Plays planner-vs-planner matches from seed `first_seed` on (each to its end, or `sim_s`
/// simulated seconds) until one has a rally of at least `min_returns` valid returns, or
/// `seeds` matches were played; returns the first such rally, else the longest seen. `progress`
/// gets (matches played, longest so far).
pub fn find_long_rally(
    cfg: &ArenaConfig,
    planner: &PlannerConfig,
    first_seed: u64,
    seeds: u64,
    min_returns: u32,
    sim_s: f64,
    mut progress: impl FnMut(u64, Option<FoundRally>),
) -> Result<Option<FoundRally>, arena::ArenaError> {
    let mut best: Option<FoundRally> = None;
    for (k, seed) in (first_seed..first_seed.saturating_add(seeds)).enumerate() {
        let mut arena = Arena::new(cfg.clone(), seed)?;
        let robot = arena.robot().clone();
        let mut p = match_strikers(cfg, planner, &robot);
        while arena.time_s() < sim_s && !arena.output().done {
            let o = arena.output();
            let a = [
                p[0].act(&o.obs[0], &o.mocap[0]),
                p[1].act(&o.obs[1], &o.mocap[1]),
            ];
            let out = arena.step(&a)?;
            for r in &out.rallies {
                let returns = r.valid_returns[0] + r.valid_returns[1];
                if best.is_none_or(|b| returns > b.returns) {
                    best = Some(FoundRally {
                        seed,
                        serve_index: r.serve_index,
                        returns,
                    });
                }
            }
            if best.is_some_and(|b| b.returns >= min_returns) {
                progress(k as u64 + 1, best);
                return Ok(best);
            }
        }
        progress(k as u64 + 1, best);
    }
    Ok(best)
}

/// Rally-length histogram bins (valid returns per rally, both players): lower edges.
pub const HIST_EDGES: [u32; 10] = [0, 1, 2, 3, 5, 10, 20, 50, 100, 300];

/// Counts per bin of [`HIST_EDGES`] (the last bin is open).
pub fn histogram(lengths: &[u32]) -> Vec<usize> {
    let mut h = vec![0; HIST_EDGES.len()];
    for &l in lengths {
        let k = HIST_EDGES.iter().rposition(|&e| l >= e).unwrap_or(0);
        h[k] += 1;
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_bins_by_lower_edge() {
        let h = histogram(&[0, 0, 1, 2, 4, 5, 9, 10, 49, 50, 299, 300, 1000]);
        assert_eq!(h, vec![2, 1, 1, 1, 2, 1, 1, 1, 1, 2]);
        assert_eq!(h.iter().sum::<usize>(), 13);
    }

    #[test]
    fn spread_ignores_non_finite() {
        let s = spread(vec![3.0, f64::NAN, 1.0, 2.0]);
        assert_eq!((s.n, s.median), (3, 2.0));
    }
}
