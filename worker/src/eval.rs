//! Frozen-player evaluation against the serve machine under a named condition, as the league
//! runs it on workers and `league eval` runs it locally. Every player faces the same balls:
//! serve `k` of arena seed `s` is a pure function of `(s, k)` (the serve stream has its own RNG),
//! and both sides of an evaluation arena are the evaluated player, so every launch is received
//! by it. Counts are over launched serves that reached the receiver's half; lets (the machine
//! missed the table) are counted apart.
//!
//! An evaluation is cut into arenas of at most [`SERVES_PER_ARENA`] serves, arena `k` seeded
//! `seed + k`: the unit a league job plays, and what runs in parallel locally. Counts add up,
//! so the sum over jobs equals the local evaluation with the same seed and serves.

use std::collections::BTreeMap;

use arena::conditions::Conditions;
use arena::referee::PointReason;
use arena::{Arena, ArenaConfig, EventKind, RallyResult, Side};
use player::PlayerSpec;
use player::wbc::WbcConfig;
use proto::v1;

use crate::PlayError;

/// The arena config of condition `name` of `conditions` over the league's arena config `base`
/// (its robot, physics and control rates, and whatever the condition does not set), with a match
/// format that never ends before the serves are played.
pub fn condition_in(
    conditions: &Conditions,
    base: &ArenaConfig,
    name: &str,
) -> Result<ArenaConfig, PlayError> {
    Ok(conditions.for_evaluation(base, name)?)
}

/// [`condition_in`] of the built-in conditions (`arena/conditions.toml`).
pub fn condition_of(base: &ArenaConfig, name: &str) -> Result<ArenaConfig, PlayError> {
    condition_in(&Conditions::builtin(), base, name)
}

/// [`condition_of`] over the default arena.
pub fn condition(name: &str) -> Result<ArenaConfig, PlayError> {
    condition_of(&ArenaConfig::default(), name)
}

/// One player's counts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counts {
    /// Serves that reached the receiver's half.
    pub serves: u64,
    /// Lets (the machine missed).
    pub lets: u64,
    /// The receiver's paddle touched the serve.
    pub contact: u64,
    /// Closest blade approach within 0.12 m and 0.05 m.
    pub hit_12: u64,
    /// Within 0.05 m.
    pub hit_05: u64,
    /// Valid returns.
    pub valid: u64,
    /// Returns that crossed the net plane above the net without touching it.
    pub net_cleared: u64,
    /// Returns whose first bounce was on the opponent's half.
    pub landed: u64,
    /// Sum of the landing distances from the target (the centre of the opponent's half), m.
    pub landing_error_sum_m: f64,
    /// How the receiver lost the point when it did, by referee reason.
    pub failures: BTreeMap<String, u64>,
    /// The evaluated player's falls (either side: both are the evaluated player), in play or
    /// between rallies.
    pub falls: u64,
}

impl Counts {
    /// Adds another arena's counts.
    pub fn add(&mut self, c: &Counts) {
        self.serves += c.serves;
        self.lets += c.lets;
        self.contact += c.contact;
        self.hit_12 += c.hit_12;
        self.hit_05 += c.hit_05;
        self.valid += c.valid;
        self.net_cleared += c.net_cleared;
        self.landed += c.landed;
        self.landing_error_sum_m += c.landing_error_sum_m;
        self.falls += c.falls;
        for (k, v) in &c.failures {
            *self.failures.entry(k.clone()).or_default() += v;
        }
    }

    /// As the protocol carries them.
    pub fn to_proto(&self) -> v1::EvalCounts {
        v1::EvalCounts {
            serves: self.serves,
            lets: self.lets,
            contact: self.contact,
            hit_at_0_12: self.hit_12,
            hit_at_0_05: self.hit_05,
            valid_returns: self.valid,
            net_cleared: self.net_cleared,
            landed: self.landed,
            landing_error_sum_m: self.landing_error_sum_m,
            failures: self.failures.iter().map(|(k, v)| (k.clone(), *v)).collect(),
            falls: self.falls,
        }
    }

    /// From the protocol.
    pub fn from_proto(c: &v1::EvalCounts) -> Self {
        Self {
            serves: c.serves,
            lets: c.lets,
            contact: c.contact,
            hit_12: c.hit_at_0_12,
            hit_05: c.hit_at_0_05,
            valid: c.valid_returns,
            net_cleared: c.net_cleared,
            landed: c.landed,
            landing_error_sum_m: c.landing_error_sum_m,
            failures: c.failures.iter().map(|(k, v)| (k.clone(), *v)).collect(),
            falls: c.falls,
        }
    }
}

/// Plays an evaluation job leased from the league: both sides are the evaluated player, whose
/// checkpoint (for a policy) `cache` holds.
pub fn play_job(
    spec: &v1::MatchSpec,
    cache: &crate::checkpoints::CheckpointCache,
) -> Result<Counts, PlayError> {
    let job = spec
        .eval
        .as_ref()
        .ok_or_else(|| PlayError::Spec("not an evaluation job".into()))?;
    if job.serves == 0 {
        return Err(PlayError::Spec("an evaluation job of 0 serves".into()));
    }
    let cfg = crate::config_of(spec)?;
    let side = spec
        .sides
        .first()
        .ok_or_else(|| PlayError::Spec("an evaluation job names no player".into()))?;
    let player = crate::player_spec_in(side.kind.as_ref(), cache)?;
    run_arena(&cfg, &player, spec.seed, job.serves)
}

/// The receiver's first paddle contact of one rally, in the receiver's own frame (x toward the
/// opponent, y to its left, z up), from the arena's ground truth: what `league eval --contacts`
/// writes, one record per counted serve the receiver touched.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactRecord {
    /// The evaluation arena's seed.
    pub arena_seed: u64,
    /// The serve's index among the arena's counted serves (lets excluded).
    pub serve: u64,
    /// Blade velocity at the end of the physics step before the contact (m/s).
    pub blade_velocity_mps: [f32; 3],
    /// Blade normal at the end of the physics step before the contact (unit; the side the
    /// arena calls the face).
    pub blade_normal: [f32; 3],
    /// Ball velocity at the end of the physics step before the contact (m/s).
    pub ball_in_mps: [f64; 3],
    /// Ball velocity at the end of the physics step after the contact step (m/s).
    pub ball_out_mps: [f64; 3],
    /// `valid`, or how the receiver lost the point (the failure names of the counts).
    pub outcome: String,
}

/// The blade and ball at the end of one physics step, in one player's own frame.
#[derive(Debug, Clone, Copy)]
struct Snapshot {
    blade_velocity_mps: [f32; 3],
    blade_normal: [f32; 3],
    ball_mps: [f64; 3],
}

impl Snapshot {
    fn of(t: &arena::obs::TruthSample, side: Side) -> Self {
        let s = side.sign();
        let own32 = |v: [f32; 3]| [v[0] * s, v[1] * s, v[2]];
        let [_, n, v] = t.paddle[side.index()];
        let b = t.ball[1];
        let s64 = f64::from(s);
        Self {
            blade_velocity_mps: own32(v),
            blade_normal: own32(n),
            ball_mps: [b[0] * s64, b[1] * s64, b[2]],
        }
    }
}

/// The receiver's return during one rally, from physics events and the ball's true path.
#[derive(Debug, Default)]
struct Return {
    /// Record the first contact's blade and ball (`--contacts`); off, no snapshot is taken.
    trace: bool,
    receiver: Option<Side>,
    contact_step: Option<u64>,
    /// The receiver's blade and the ball one physics step ago (when tracing).
    previous: Option<Snapshot>,
    /// At the first contact: the step before it, and the ball after it once known.
    at_contact: Option<(Snapshot, Option<[f64; 3]>)>,
    net_touched: bool,
    net_cleared: bool,
    landing: Option<(Side, [f64; 2])>,
    /// Where the ball went below the table top beyond the table, if it did: `true` when wide.
    out_wide: Option<bool>,
    last: Option<[f64; 3]>,
}

impl Return {
    fn event(&mut self, e: &arena::Event) {
        match e.kind {
            EventKind::Serve { server, .. } => {
                *self = Return {
                    trace: self.trace,
                    receiver: Some(server.other()),
                    ..Return::default()
                };
            }
            EventKind::Contact { player, .. }
                if Some(player) == self.receiver && self.contact_step.is_none() =>
            {
                self.contact_step = Some(e.step);
            }
            EventKind::Net if self.contact_step.is_some() && !self.net_cleared => {
                self.net_touched = true
            }
            _ => {}
        }
    }

    fn sample(&mut self, cfg: &ArenaConfig, t: &arena::obs::TruthSample, bounce: Option<Side>) {
        let now = self
            .receiver
            .filter(|_| self.trace)
            .map(|r| Snapshot::of(t, r));
        let previous = std::mem::replace(&mut self.previous, now);
        let Some(c) = self.contact_step else {
            return;
        };
        if t.step == c {
            self.at_contact = previous.map(|p| (p, None));
        }
        if t.step == c + 1
            && let (Some((_, out @ None)), Some(now)) = (&mut self.at_contact, now)
        {
            *out = Some(now.ball_mps);
        }
        if t.step <= c || t.parked {
            return;
        }
        let p = t.ball[0];
        let top = cfg.table.height_m;
        if let Some(prev) = self.last {
            // The net plane is x = 0.
            if prev[0].signum() != p[0].signum() && !self.net_touched {
                let f = prev[0] / (prev[0] - p[0]);
                let z = prev[2] + f * (p[2] - prev[2]);
                if z > top + cfg.table.net_height_m {
                    self.net_cleared = true;
                }
            }
        }
        if let (Some(side), None) = (bounce, self.landing) {
            self.landing = Some((side, [p[0], p[1]]));
        }
        let beyond =
            p[0].abs() > cfg.table.half_length_m() || p[1].abs() > cfg.table.half_width_m();
        if self.landing.is_none() && self.out_wide.is_none() && p[2] < top && beyond {
            self.out_wide = Some(p[1].abs() > cfg.table.half_width_m());
        }
        self.last = Some(p);
    }
}

/// Serves per evaluation arena (each its own seed, so arenas run in parallel): the league's
/// job size.
pub const SERVES_PER_ARENA: u32 = proto::EVAL_SERVES_PER_JOB;

/// Plays `serves` serves (lets included) of one evaluation arena with seed `seed`.
pub fn run_arena(
    cfg: &ArenaConfig,
    spec: &PlayerSpec,
    seed: u64,
    serves: u32,
) -> Result<Counts, PlayError> {
    run_arena_traced(cfg, spec, seed, serves, None, &WbcConfig::for_play())
}

/// [`run_arena`], pushing the receiver's first contact of each counted serve onto `contacts`
/// when given, with the whole-body controller's constants `wbc` (floating mode).
pub fn run_arena_traced(
    cfg: &ArenaConfig,
    spec: &PlayerSpec,
    seed: u64,
    serves: u32,
    mut contacts: Option<&mut Vec<ContactRecord>>,
    wbc: &WbcConfig,
) -> Result<Counts, PlayError> {
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let robot = arena.robot().clone();
    let build = |k: u64| {
        spec.build_on(&robot, cfg, seed.wrapping_mul(2) + k, wbc)
            .map_err(|e| PlayError::Spec(e.to_string()))
    };
    let mut players = [build(0)?, build(1)?];
    let mut c = Counts::default();
    let mut ret = Return {
        trace: contacts.is_some(),
        ..Return::default()
    };
    while c.serves + c.lets < u64::from(serves) {
        if arena.output().done || arena.time_s() > crate::MATCH_SIM_S_MAX {
            return Err(PlayError::TooLong(crate::MATCH_SIM_S_MAX));
        }
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        let out = arena.step(&a)?;
        // Both sides are the evaluated player: every fall is its own.
        c.falls += out.flags.iter().filter(|f| f.fell).count() as u64;
        // Events and the ball's true path, interleaved by physics step.
        let mut events = out.events.iter().peekable();
        for t in &out.truth {
            let mut bounce = None;
            while let Some(e) = events.next_if(|e| e.step <= t.step) {
                ret.event(e);
                if let EventKind::Bounce { side } = e.kind
                    && ret.contact_step.is_some_and(|s| e.step > s)
                {
                    bounce = Some(side);
                }
            }
            ret.sample(cfg, t, bounce);
        }
        for e in events {
            ret.event(e);
        }
        for r in &out.rallies {
            if c.serves + c.lets >= u64::from(serves) {
                break;
            }
            if let RallyResult::Let { .. } = r.result {
                c.lets += 1;
                continue;
            }
            let serve = c.serves;
            let outcome = c.count_serve(cfg, r, &ret);
            if let (Some(list), Some((before, Some(out)))) =
                (contacts.as_deref_mut(), ret.at_contact)
            {
                list.push(ContactRecord {
                    arena_seed: seed,
                    serve,
                    blade_velocity_mps: before.blade_velocity_mps,
                    blade_normal: before.blade_normal,
                    ball_in_mps: before.ball_mps,
                    ball_out_mps: out,
                    outcome: outcome.into(),
                });
            }
        }
    }
    Ok(c)
}

impl Counts {
    /// Counts one served rally `r` (not a let) whose receiver's return is `ret`; returns its
    /// outcome: "valid", the failure's name, or [`OPPONENT_FAULT`] (a point the receiver won
    /// without returning the serve).
    fn count_serve(
        &mut self,
        cfg: &ArenaConfig,
        r: &arena::RallyOutcome,
        ret: &Return,
    ) -> &'static str {
        self.serves += 1;
        self.contact += u64::from(r.receiver_contact);
        self.hit_12 += u64::from(r.receiver_min_dist_m <= 0.12);
        self.hit_05 += u64::from(r.receiver_min_dist_m <= 0.05);
        self.valid += u64::from(r.receiver_valid_return);
        self.net_cleared += u64::from(ret.net_cleared);
        if let Some((side, at)) = ret.landing
            && side == r.server
        {
            self.landed += 1;
            // The target: the centre of the server's half (A's half is x < 0).
            let x = -f64::from(r.server.sign()) * cfg.table.half_length_m() / 2.0;
            self.landing_error_sum_m += ((at[0] - x).powi(2) + at[1].powi(2)).sqrt();
        }
        if r.receiver_valid_return {
            return "valid";
        }
        let RallyResult::Point { winner, reason } = r.result else {
            return "other";
        };
        if winner != r.server {
            // Won without a return: the serving side's fault (its paddle or body touched the
            // serve, or it touched the table). Listed, so the breakdown covers every serve.
            *self.failures.entry(OPPONENT_FAULT.into()).or_default() += 1;
            return OPPONENT_FAULT;
        }
        let name = match (reason, ret.out_wide) {
            (PointReason::Out, Some(true)) => "wide",
            (PointReason::Out, _) => "long",
            (r, _) => failure_name(r),
        };
        *self.failures.entry(name.into()).or_default() += 1;
        name
    }
}

/// The breakdown's name for a point the receiver won without returning the serve.
pub const OPPONENT_FAULT: &str = "opponent_fault";

fn failure_name(r: PointReason) -> &'static str {
    match r {
        PointReason::Missed | PointReason::DoubleBounce => "missed",
        PointReason::IntoNet => "into_net",
        PointReason::Out => "out",
        // Struck down into the striker's own half.
        PointReason::OwnHalf => "downward",
        PointReason::DoubleHit => "double_hit",
        PointReason::BodyHit => "body_hit",
        PointReason::Volley => "volley",
        PointReason::Fall => "fall",
        PointReason::TableTouch | PointReason::Interference | PointReason::LetCap => "other",
    }
}

/// Evaluates one player on `serves` serves of a condition; arenas run on all cores.
pub fn evaluate(
    cfg: &ArenaConfig,
    spec: &PlayerSpec,
    serves: u32,
    seed: u64,
) -> Result<Counts, PlayError> {
    Ok(evaluate_traced(cfg, spec, serves, seed, false, &WbcConfig::for_play())?.0)
}

/// [`evaluate`], with the receiver's first contact of every counted serve when `trace` is set
/// (ordered by arena seed, then serve), and the whole-body controller's constants `wbc`
/// (floating mode).
pub fn evaluate_traced(
    cfg: &ArenaConfig,
    spec: &PlayerSpec,
    serves: u32,
    seed: u64,
    trace: bool,
    wbc: &WbcConfig,
) -> Result<(Counts, Vec<ContactRecord>), PlayError> {
    let arenas = serves.div_ceil(SERVES_PER_ARENA);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicU32::new(0);
    type ArenaResult = (u32, Result<(Counts, Vec<ContactRecord>), PlayError>);
    let mut results: Vec<ArenaResult> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= arenas {
                            return mine;
                        }
                        let n = SERVES_PER_ARENA.min(serves - k * SERVES_PER_ARENA);
                        let mut contacts = Vec::new();
                        let arena_seed = seed.wrapping_add(u64::from(k));
                        let sink = trace.then_some(&mut contacts);
                        let counts = run_arena_traced(cfg, spec, arena_seed, n, sink, wbc);
                        mine.push((k, counts.map(|c| (c, contacts))));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    results.sort_by_key(|(k, _)| *k);
    let mut total = Counts::default();
    let mut contacts = Vec::new();
    for (_, r) in results {
        let (c, list) = r?;
        total.add(&c);
        contacts.extend(list);
    }
    Ok((total, contacts))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_player_and_seed_give_the_same_numbers() {
        let cfg = condition("narrowed").unwrap();
        let tracker = PlayerSpec::parse("tracker").unwrap();
        let first = evaluate(&cfg, &tracker, 12, 5).unwrap();
        let again = evaluate(&cfg, &tracker, 12, 5).unwrap();
        assert_eq!(first, again);
        assert_eq!(first.serves + first.lets, 12);
        let idle = evaluate(&cfg, &PlayerSpec::Idle, 12, 5).unwrap();
        assert_eq!((idle.contact, idle.valid), (0, 0));
        assert!(first.contact >= idle.contact);
    }

    #[test]
    fn the_planner_returns_more_than_the_tracker_which_returns_no_less_than_idle() {
        let cfg = condition("original").unwrap();
        let rate = |name: &str| {
            let c = evaluate(&cfg, &PlayerSpec::parse(name).unwrap(), 40, 11).unwrap();
            (c.valid, c.serves)
        };
        let (planner, tracker, idle) = (rate("planner"), rate("tracker"), rate("idle"));
        // The same 40 balls for each.
        assert_eq!((planner.1, tracker.1), (idle.1, idle.1));
        assert!(planner.0 > tracker.0, "{planner:?} vs {tracker:?}");
        assert!(tracker.0 >= idle.0, "{tracker:?} vs {idle:?}");
    }

    #[test]
    fn a_contact_record_per_touched_serve_and_valid_returns_leave_toward_the_opponent() {
        let cfg = condition("original").unwrap();
        let planner = PlayerSpec::parse("planner").unwrap();
        let (counts, contacts) =
            evaluate_traced(&cfg, &planner, 40, 11, true, &WbcConfig::for_play()).unwrap();
        assert_eq!(counts, evaluate(&cfg, &planner, 40, 11).unwrap());
        assert_eq!(contacts.len() as u64, counts.contact);
        let valid: Vec<_> = contacts.iter().filter(|r| r.outcome == "valid").collect();
        assert_eq!(valid.len() as u64, counts.valid);
        assert!(!valid.is_empty());
        for r in &contacts {
            // The serve comes toward the receiver: -x in its own frame.
            assert!(r.ball_in_mps[0] < 0.0, "{r:?}");
        }
        for r in valid {
            assert!(r.ball_out_mps[0] > 0.0, "{r:?}");
        }
    }

    #[test]
    fn a_point_won_without_a_return_is_listed_as_the_opponents_fault() {
        let cfg = condition("narrowed").unwrap();
        let rally = |winner, reason| arena::RallyOutcome {
            serve_index: 0,
            server: arena::Side::B,
            result: arena::RallyResult::Point { winner, reason },
            contacts: [0, 0],
            valid_returns: [0, 0],
            receiver_contact: false,
            receiver_valid_return: false,
            receiver_min_dist_m: 1.0,
            duration_s: 1.0,
        };
        let mut c = Counts::default();
        let ret = Return::default();
        let fault = rally(arena::Side::A, PointReason::Interference);
        assert_eq!(c.count_serve(&cfg, &fault, &ret), OPPONENT_FAULT);
        let missed = rally(arena::Side::B, PointReason::Missed);
        assert_eq!(c.count_serve(&cfg, &missed, &ret), "missed");
        assert_eq!((c.serves, c.valid), (2, 0));
        assert_eq!(c.failures[OPPONENT_FAULT], 1);
        assert_eq!(
            c.failures.values().sum::<u64>(),
            c.serves,
            "every serve is listed"
        );
    }

    #[test]
    fn conditions_are_named() {
        assert!(condition("original").is_ok() && condition("faster").is_ok());
        let fast = condition("faster").unwrap();
        assert!(fast.serve.vx_mps[1] > condition("original").unwrap().serve.vx_mps[1]);
        assert!(condition("gentle").is_err());
    }
}
