//! `league eval`: frozen players against the serve machine under one named condition. Every
//! player faces the same balls: serve `k` of arena seed `s` is a pure function of `(s, k)`, and
//! both sides of each evaluation arena are the evaluated player, so every launch is received by
//! it. Rates are over all launched serves that reached the receiver's half (lets, where the
//! machine missed the table, are counted apart), each with a Wilson 95 % interval.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use arena::config::{MatchFormat, ServeConfig};
use arena::referee::PointReason;
use arena::{Arena, ArenaConfig, EventKind, RallyResult, Side};
use league::stats::{Z95, wilson};
use player::PlayerSpec;
use serde_json::json;

/// `league eval` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// Players to evaluate (idle, tracker, planner, planner:NOISE), comma-separated.
    #[arg(long, default_value = "planner,tracker,idle")]
    pub players: String,
    /// Serves per player.
    #[arg(long, default_value_t = 1_000)]
    pub serves: u32,
    /// Evaluation condition: original (TTRL's difficult serves), narrowed (the curriculum's
    /// start) or faster (10 % faster than original).
    #[arg(long, default_value = "original")]
    pub condition: String,
    /// Seed of the serve stream (the same for every player).
    #[arg(long, default_value_t = 20_261_215)]
    pub seed: u64,
    /// Output folder for the CSV and JSON files.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// The arena config of a named condition.
pub fn condition(name: &str) -> Result<ArenaConfig> {
    let serve = match name {
        "original" => ServeConfig::default(),
        "narrowed" => ServeConfig::narrowed(),
        "faster" => {
            let base = ServeConfig::default();
            ServeConfig {
                vx_mps: [base.vx_mps[0] * 1.1, base.vx_mps[1] * 1.1],
                ..base
            }
        }
        other => bail!("unknown condition '{other}' (original, narrowed, faster)"),
    };
    let mut cfg = ArenaConfig {
        serve,
        ..ArenaConfig::default()
    };
    // One long match per arena: serves keep coming until the count is reached.
    cfg.rules.format = MatchFormat::FirstTo { points: 1_000_000 };
    cfg.rules.max_consecutive_lets = 1_000_000;
    Ok(cfg)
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
}

/// The receiver's return during one rally, from physics events and the ball's true path.
#[derive(Debug, Default)]
struct Return {
    receiver: Option<Side>,
    contact_step: Option<u64>,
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
        let Some(c) = self.contact_step else {
            return;
        };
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

/// Serves per evaluation arena (each its own seed, so arenas run in parallel).
pub const SERVES_PER_ARENA: u32 = 50;

fn run_arena(cfg: &ArenaConfig, spec: &PlayerSpec, seed: u64, serves: u32) -> Result<Counts> {
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let robot = arena.robot().clone();
    let mut players = [
        spec.build(&robot, cfg, seed.wrapping_mul(2)),
        spec.build(&robot, cfg, seed.wrapping_mul(2) + 1),
    ];
    let mut c = Counts::default();
    let mut ret = Return::default();
    while c.serves + c.lets < u64::from(serves) {
        if arena.output().done || arena.time_s() > 3_600.0 {
            bail!("arena {seed} stopped before {serves} serves");
        }
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        let out = arena.step(&a)?;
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
            c.serves += 1;
            c.contact += u64::from(r.receiver_contact);
            c.hit_12 += u64::from(r.receiver_min_dist_m <= 0.12);
            c.hit_05 += u64::from(r.receiver_min_dist_m <= 0.05);
            c.valid += u64::from(r.receiver_valid_return);
            c.net_cleared += u64::from(ret.net_cleared);
            if let Some((side, at)) = ret.landing
                && side == r.server
            {
                c.landed += 1;
                // The target: the centre of the server's half (A's half is x < 0).
                let x = -f64::from(r.server.sign()) * cfg.table.half_length_m() / 2.0;
                c.landing_error_sum_m += ((at[0] - x).powi(2) + at[1].powi(2)).sqrt();
            }
            if let RallyResult::Point { winner, reason } = r.result
                && winner == r.server
                && !r.receiver_valid_return
            {
                let name = match (reason, ret.out_wide) {
                    (PointReason::Out, Some(true)) => "wide",
                    (PointReason::Out, _) => "long",
                    (r, _) => failure_name(r),
                };
                *c.failures.entry(name.into()).or_default() += 1;
            }
        }
    }
    Ok(c)
}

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
        PointReason::TableTouch | PointReason::Interference | PointReason::LetCap => "other",
    }
}

/// Evaluates one player on `serves` serves of a condition; arenas run on all cores.
pub fn evaluate(cfg: &ArenaConfig, spec: &PlayerSpec, serves: u32, seed: u64) -> Result<Counts> {
    let arenas = serves.div_ceil(SERVES_PER_ARENA);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicU32::new(0);
    let results: Vec<Result<Counts>> = std::thread::scope(|s| {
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
                        mine.push(run_arena(cfg, spec, seed.wrapping_add(u64::from(k)), n));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    let mut total = Counts::default();
    for r in results {
        let c = r?;
        total.serves += c.serves;
        total.lets += c.lets;
        total.contact += c.contact;
        total.hit_12 += c.hit_12;
        total.hit_05 += c.hit_05;
        total.valid += c.valid;
        total.net_cleared += c.net_cleared;
        total.landed += c.landed;
        total.landing_error_sum_m += c.landing_error_sum_m;
        for (k, v) in c.failures {
            *total.failures.entry(k).or_default() += v;
        }
    }
    Ok(total)
}

fn rate(k: u64, n: u64) -> serde_json::Value {
    let ci = wilson(k, n, Z95);
    json!({"rate": if n == 0 { 0.0 } else { k as f64 / n as f64 }, "ci95": ci})
}

/// `league eval` (local).
pub fn run(a: &EvalArgs) -> Result<()> {
    let cfg = condition(&a.condition)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let mut results = Vec::new();
    // Per player: (contact, valid returns, serves), for the chart.
    let mut bars = Vec::new();
    let mut csv = String::from(
        "player,serves,lets,contact_rate,contact_lo,contact_hi,hit_rate_at_0_12,hit_rate_at_0_05,valid_return_rate,valid_return_lo,valid_return_hi\n",
    );
    println!(
        "| player | serves | lets | contact | hit@0.12 m | hit@0.05 m | over the net | on the table | landing error | valid return (95 % CI) | failures |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for name in a
        .players
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
    {
        let spec = PlayerSpec::parse(name).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        eprintln!(
            "[eval] {name}: {} serves, condition {}",
            a.serves, a.condition
        );
        let c = evaluate(&cfg, &spec, a.serves, a.seed)?;
        let n = c.serves;
        let v = wilson(c.valid, n, Z95);
        let ct = wilson(c.contact, n, Z95);
        let pct = |k: u64| 100.0 * k as f64 / n.max(1) as f64;
        let failures: Vec<String> = c.failures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!(
            "| {name} | {n} | {} | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {:.1} % | {} | {:.1} % [{:.1}, {:.1}] | {} |",
            c.lets,
            pct(c.contact),
            pct(c.hit_12),
            pct(c.hit_05),
            pct(c.net_cleared),
            pct(c.landed),
            if c.landed > 0 {
                format!("{:.2} m", c.landing_error_sum_m / c.landed as f64)
            } else {
                "-".into()
            },
            pct(c.valid),
            100.0 * v[0],
            100.0 * v[1],
            failures.join(", ")
        );
        csv += &format!(
            "{name},{n},{},{},{},{},{},{},{},{},{}\n",
            c.lets,
            c.contact as f64 / n.max(1) as f64,
            ct[0],
            ct[1],
            c.hit_12 as f64 / n.max(1) as f64,
            c.hit_05 as f64 / n.max(1) as f64,
            c.valid as f64 / n.max(1) as f64,
            v[0],
            v[1]
        );
        bars.push((c.contact, c.valid, n));
        results.push(json!({
            "player": name, "serves": n, "lets": c.lets,
            "contact_rate": c.contact as f64 / n.max(1) as f64, "contact": rate(c.contact, n),
            "hit_rate_at_0_12": c.hit_12 as f64 / n.max(1) as f64, "hit_at_0_12": rate(c.hit_12, n),
            "hit_rate_at_0_05": c.hit_05 as f64 / n.max(1) as f64, "hit_at_0_05": rate(c.hit_05, n),
            "valid_return_rate": c.valid as f64 / n.max(1) as f64, "valid_return_ci95": v,
            "net_clearance_rate": c.net_cleared as f64 / n.max(1) as f64,
            "net_clearance": rate(c.net_cleared, n),
            "landing_rate": c.landed as f64 / n.max(1) as f64, "landing": rate(c.landed, n),
            "landing_error_m": if c.landed > 0 { c.landing_error_sum_m / c.landed as f64 } else { f64::NAN },
            "failures": c.failures,
        }));
    }
    let summary = json!({
        "condition": a.condition, "serves": a.serves, "seed": a.seed,
        "arena_version": arena::ARENA_VERSION, "config_hash": cfg.hash(), "results": results,
    });
    std::fs::write(a.out.join("eval.csv"), csv)?;
    chart(&bars, &a.out.join("eval.png"))?;
    std::fs::write(
        a.out.join("eval.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    eprintln!(
        "[eval] wrote {}/eval.csv, eval.json and eval.png",
        a.out.display()
    );
    if a.json {
        println!("{summary}");
    }
    Ok(())
}

/// The bar chart: per player (in the order given, left to right) contact (blue) and valid return
/// (red), from `(contact, valid returns, serves)`, with their Wilson 95 % intervals as whiskers;
/// y from 0 to 100 % with a grid line every 25 %.
pub fn chart(bars: &[(u64, u64, u64)], path: &std::path::Path) -> Result<()> {
    use image::{Rgb, RgbImage};
    let (w_group, h, left, bottom, top) = (140u32, 420u32, 60u32, 30u32, 20u32);
    let width = left + w_group * bars.len().max(1) as u32 + 20;
    let mut img = RgbImage::from_pixel(width, h, Rgb([255, 255, 255]));
    let plot_h = (h - bottom - top) as f64;
    let y_of = |v: f64| h - bottom - (v.clamp(0.0, 1.0) * plot_h).round() as u32;
    for tick in 0..=4 {
        let y = y_of(tick as f64 / 4.0);
        for x in left..width - 10 {
            img.put_pixel(x, y, Rgb([215, 215, 215]));
        }
        player::bench::text(
            &mut img,
            &format!("{}", tick * 25),
            8,
            y.saturating_sub(7),
            Rgb([0, 0, 0]),
        );
    }
    let colours = [Rgb([40, 90, 200]), Rgb([200, 40, 40])];
    for (g, &(contact, valid, n)) in bars.iter().enumerate() {
        for (k, hits) in [contact, valid].into_iter().enumerate() {
            let v = &(hits as f64 / n.max(1) as f64);
            let [lo, hi] = &wilson(hits, n, Z95);
            let x0 = left + g as u32 * w_group + 20 + k as u32 * 50;
            for x in x0..x0 + 40 {
                for y in y_of(*v)..=y_of(0.0) {
                    img.put_pixel(x, y, colours[k]);
                }
            }
            let xc = x0 + 20;
            for y in y_of(*hi)..=y_of(*lo) {
                img.put_pixel(xc, y, Rgb([0, 0, 0]));
            }
            for x in xc - 8..=xc + 8 {
                img.put_pixel(x, y_of(*hi), Rgb([0, 0, 0]));
                img.put_pixel(x, y_of(*lo), Rgb([0, 0, 0]));
            }
        }
    }
    img.save(path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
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
    fn conditions_are_named() {
        assert!(condition("original").is_ok() && condition("faster").is_ok());
        let fast = condition("faster").unwrap();
        assert!(fast.serve.vx_mps[1] > condition("original").unwrap().serve.vx_mps[1]);
        assert!(condition("gentle").is_err());
    }
}
