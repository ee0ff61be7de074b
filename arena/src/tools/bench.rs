//! `arena bench`: agent control steps per second for [`ArenaBatch`] on all cores, tracker vs
//! tracker with every servo and limit on, against the same world (same builder, same parameters,
//! same threads) stepped by rapier alone, so `overhead_ratio` shows the arena's own cost (the
//! trackers' time is measured and taken out of it; `overhead_ratio_with_controllers` keeps it).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::batch::ArenaBatch;
use crate::config::ArenaConfig;
use crate::controller::Controller;
use crate::error::ArenaError;
use crate::robot::RobotModel;
use crate::scripted::Tracker;
use crate::world::World;

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Agent control steps per second (two agents per arena control step), median of the reps.
    pub agent_steps_per_s: f64,
    /// Physics steps per second of the full arena, median (controllers included).
    pub arena_physics_steps_per_s: f64,
    /// Physics steps per second of the same world stepped by rapier alone, median.
    pub bare_physics_steps_per_s: f64,
    /// bare / arena, the arena's rate counted without the controllers' time (each thread's
    /// wall time less the time its trackers spent choosing actions): the arena's own cost factor.
    pub overhead_ratio: f64,
    /// bare / arena with the controllers' time included (what a user of these controllers sees).
    pub overhead_ratio_with_controllers: f64,
    /// The trackers' time per control step of one arena (both players, one thread, us).
    pub controller_us_per_control_step: f64,
    /// Robot.
    pub robot: String,
    /// Threads.
    pub threads: usize,
    /// Arenas in the batch.
    pub arenas: usize,
    /// Repetitions the medians are over.
    pub reps: usize,
    /// Seconds per repetition.
    pub rep_s: f64,
    /// Config hash.
    pub config_hash: String,
    /// Arena version.
    pub arena_version: String,
    /// Whether rapier's enhanced determinism is compiled in.
    pub enhanced_determinism: bool,
    /// Simulated degrees of freedom per humanoid (carriage included, frozen joints excluded).
    pub live_dofs: usize,
    /// Rigid bodies per humanoid that rapier simulates (links after merging).
    pub bodies_per_humanoid: usize,
    /// How joints are servoed.
    pub joint_servo: crate::config::JointServo,
    /// Where an arena physics step's time goes (microseconds of one thread per physics step),
    /// from one extra repetition with phase timing on (not part of the rates above).
    pub phase_us_per_physics_step: PhaseMicros,
}

/// Microseconds of one thread per physics step in each phase (see
/// [`crate::arena::PhaseTimes`] for what each covers).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PhaseMicros {
    /// Rapier's pipeline step.
    pub rapier_us: f64,
    /// The arena's forces and hooks.
    pub forces_us: f64,
    /// Contacts, referee, sensors, ground truth.
    pub referee_us: f64,
    /// Motion capture.
    pub mocap_us: f64,
    /// Actions, targets, observations.
    pub observe_us: f64,
}

/// The median (0 for none).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Prints the per-phase times and the summary line of a report to stderr.
fn print_summary(report: &Report) {
    let p = &report.phase_us_per_physics_step;
    eprintln!(
        "phases (us per physics step, one thread): rapier {:.1}, forces {:.1}, referee {:.1}, mocap {:.1}, observe {:.1}; {} live dofs per humanoid",
        p.rapier_us, p.forces_us, p.referee_us, p.mocap_us, p.observe_us, report.live_dofs
    );
    eprintln!(
        "robot {} config {} threads {} arenas {}: {:.0} agent steps/s, arena {:.0} vs bare {:.0} physics steps/s, overhead_ratio {:.3} ({:.3} with the trackers' {:.1} us per control step)",
        report.robot,
        report.config_hash,
        report.threads,
        report.arenas,
        report.agent_steps_per_s,
        report.arena_physics_steps_per_s,
        report.bare_physics_steps_per_s,
        report.overhead_ratio,
        report.overhead_ratio_with_controllers,
        report.controller_us_per_control_step
    );
}

/// Runs the benchmark; `progress` prints one line per repetition to stderr.
pub fn run(
    cfg: &ArenaConfig,
    arenas_per_thread: usize,
    threads: usize,
    quick: bool,
    progress: bool,
) -> Result<Report, ArenaError> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let n = threads * arenas_per_thread;
    let (reps, rep_s) = if quick { (3, 2.0) } else { (5, 6.0) };
    let seeds: Vec<u64> = (0..n as u64).collect();
    let robot = RobotModel::load(&cfg.robot.name)?;
    let substeps = cfg.physics.substeps as f64;

    let mut batch = ArenaBatch::new(cfg, &seeds, threads)?;
    let mut players: Vec<[Tracker; 2]> = (0..n)
        .map(|_| [Tracker::new(&robot, cfg), Tracker::new(&robot, cfg)])
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ArenaError::Config(format!("thread pool: {e}")))?;
    let mut worlds = (0..n)
        .map(|_| World::build(cfg, &robot))
        .collect::<Result<Vec<_>, _>>()?;
    // Arena and bare repetitions alternate, so a shared machine's drift lands on both sides of
    // each pair; the ratios are per pair, then their median.
    let (mut arena_rates, mut bare_rates, mut controller_us) = (vec![], vec![], vec![]);
    let (mut own_ratios, mut all_ratios) = (vec![], vec![]);
    for rep in 0..reps {
        let (rate, own_rate, ctrl_us) =
            arena_rep(&mut batch, &mut players, rep_s, threads, substeps)?;
        let bare = bare_rep(&pool, &mut worlds, rep_s, cfg.physics.substeps);
        if progress {
            eprintln!(
                "rep {}/{reps}: arena {rate:.0} physics steps/s ({:.0} agent steps/s), bare {bare:.0}",
                rep + 1,
                2.0 * rate / substeps
            );
        }
        arena_rates.push(rate);
        bare_rates.push(bare);
        controller_us.push(ctrl_us);
        own_ratios.push(bare / own_rate);
        all_ratios.push(bare / rate);
    }
    let phases = profile_phases(&mut batch, &mut players, rep_s.min(2.0))?;
    let live_dofs = batch.arenas.first().map_or(0, |a| a.live_dofs());
    let bodies_per_humanoid = batch.arenas.first().map_or(0, |a| {
        let mut b: Vec<_> = a.world.humanoids[0].links.iter().map(|l| l.body).collect();
        b.sort_by_key(|h| h.into_raw_parts());
        b.dedup();
        b.len()
    });
    let arena_physics = median(arena_rates);
    let bare = median(bare_rates);
    let report = Report {
        agent_steps_per_s: 2.0 * arena_physics / substeps,
        arena_physics_steps_per_s: arena_physics,
        bare_physics_steps_per_s: bare,
        overhead_ratio: median(own_ratios),
        overhead_ratio_with_controllers: median(all_ratios),
        controller_us_per_control_step: median(controller_us),
        robot: cfg.robot.name.clone(),
        threads,
        arenas: n,
        reps,
        rep_s,
        config_hash: cfg.hash(),
        arena_version: crate::ARENA_VERSION.to_string(),
        enhanced_determinism: crate::arena::ENHANCED_DETERMINISM,
        live_dofs,
        bodies_per_humanoid,
        joint_servo: cfg.physics.joint_servo,
        phase_us_per_physics_step: phases,
    };
    if progress {
        print_summary(&report);
    }
    Ok(report)
}

/// Steps the batch with the trackers for `secs`, timing the trackers into `controller_ns`; a
/// finished match is handed to `on_finish` and replaced by a new one (seeded from `seed_base`),
/// with phase timing on again if `profile`. Returns the control steps taken (all arenas).
fn run_batch(
    batch: &mut ArenaBatch,
    players: &mut [[Tracker; 2]],
    secs: f64,
    seed_base: u64,
    profile: bool,
    controller_ns: &AtomicU64,
    on_finish: &mut dyn FnMut(&crate::Arena),
) -> Result<u64, ArenaError> {
    let n = batch.arenas.len() as u64;
    let start = Instant::now();
    let mut control_steps = 0u64;
    while start.elapsed().as_secs_f64() < secs {
        batch.step_with(players, |p, arena| {
            let t = Instant::now();
            let o = arena.output();
            let a = [
                p[0].act(&o.obs[0], &o.mocap[0]),
                p[1].act(&o.obs[1], &o.mocap[1]),
            ];
            controller_ns.fetch_add(t.elapsed().as_nanos() as u64, Ordering::Relaxed);
            a
        });
        for (i, r) in batch.results.iter_mut().enumerate() {
            if r.is_err() {
                // A finished match: start a new one so the batch keeps its size.
                let a = &mut batch.arenas[i];
                on_finish(a);
                a.reset(seed_base + i as u64 + control_steps)?;
                a.set_profiling(profile);
                *r = Ok(());
            }
        }
        control_steps += n;
    }
    Ok(control_steps)
}

/// One arena repetition: physics steps per second, the same without the controllers' time, and
/// the controllers' microseconds per control step of one arena.
fn arena_rep(
    batch: &mut ArenaBatch,
    players: &mut [[Tracker; 2]],
    rep_s: f64,
    threads: usize,
    substeps: f64,
) -> Result<(f64, f64, f64), ArenaError> {
    let start = Instant::now();
    let controller_ns = AtomicU64::new(0);
    let control_steps = run_batch(
        batch,
        players,
        rep_s,
        1_000,
        false,
        &controller_ns,
        &mut |_| {},
    )?;
    let secs = start.elapsed().as_secs_f64();
    let ctrl_s = controller_ns.load(Ordering::Relaxed) as f64 * 1e-9;
    let steps = control_steps as f64 * substeps;
    Ok((
        steps / secs,
        steps / (secs - ctrl_s / threads as f64),
        ctrl_s * 1e6 / control_steps.max(1) as f64,
    ))
}

/// One bare repetition: the same worlds stepped by rapier alone; physics steps per second.
fn bare_rep(pool: &rayon::ThreadPool, worlds: &mut [World], rep_s: f64, substeps: u32) -> f64 {
    let start = Instant::now();
    let mut steps = 0u64;
    while start.elapsed().as_secs_f64() < rep_s {
        pool.install(|| {
            worlds.par_iter_mut().for_each(|w| {
                for _ in 0..substeps {
                    w.step_physics();
                }
            })
        });
        steps += worlds.len() as u64 * substeps as u64;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// Steps the batch for `secs` with phase timing on; microseconds per physics step per phase.
fn profile_phases(
    batch: &mut ArenaBatch,
    players: &mut [[Tracker; 2]],
    secs: f64,
) -> Result<PhaseMicros, ArenaError> {
    for a in &mut batch.arenas {
        a.set_profiling(true);
    }
    let steps0: u64 = batch.arenas.iter().map(|a| a.physics_steps()).sum();
    let mut finished = crate::arena::PhaseTimes::default();
    let mut finished_steps = 0u64;
    run_batch(
        batch,
        players,
        secs,
        2_000_000,
        true,
        &AtomicU64::new(0),
        &mut |a| {
            add_phases(&mut finished, &a.phase_times());
            finished_steps += a.physics_steps();
        },
    )?;
    let mut total = finished;
    let mut steps = finished_steps;
    for a in &mut batch.arenas {
        add_phases(&mut total, &a.phase_times());
        steps += a.physics_steps();
        a.set_profiling(false);
    }
    let n = steps.saturating_sub(steps0).max(1) as f64 * 1e-6;
    Ok(PhaseMicros {
        rapier_us: total.rapier_s / n,
        forces_us: total.forces_s / n,
        referee_us: total.referee_s / n,
        mocap_us: total.mocap_s / n,
        observe_us: total.observe_s / n,
    })
}

fn add_phases(acc: &mut crate::arena::PhaseTimes, t: &crate::arena::PhaseTimes) {
    acc.rapier_s += t.rapier_s;
    acc.forces_s += t.forces_s;
    acc.referee_s += t.referee_s;
    acc.mocap_s += t.mocap_s;
    acc.observe_s += t.observe_s;
}
