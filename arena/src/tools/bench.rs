//! `arena bench`: agent control steps per second for [`ArenaBatch`] on all cores, tracker vs
//! tracker with every motor and limit on, against the same world (same builder, same parameters,
//! same threads) stepped by rapier alone, so `overhead_ratio` shows the arena's own cost.

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::batch::ArenaBatch;
use crate::config::ArenaConfig;
use crate::error::ArenaError;
use crate::robot::RobotModel;
use crate::scripted::{Controller, Tracker};
use crate::world::World;

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Agent control steps per second (two agents per arena control step), median of the reps.
    pub agent_steps_per_s: f64,
    /// Physics steps per second of the full arena, median.
    pub arena_physics_steps_per_s: f64,
    /// Physics steps per second of the same world stepped by rapier alone, median.
    pub bare_physics_steps_per_s: f64,
    /// bare / arena: the arena's own cost factor.
    pub overhead_ratio: f64,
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
    pub phase_us_per_physics_step: crate::arena::PhaseTimes,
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
    let mut arena_rates = Vec::new();
    for rep in 0..reps {
        let start = Instant::now();
        let mut control_steps = 0u64;
        while start.elapsed().as_secs_f64() < rep_s {
            batch.step_with(&mut players, |p, arena| {
                let o = arena.output();
                [
                    p[0].act(&o.obs[0], &o.mocap[0]),
                    p[1].act(&o.obs[1], &o.mocap[1]),
                ]
            });
            for (i, r) in batch.results.iter_mut().enumerate() {
                if r.is_err() {
                    // A finished match: start a new one so the batch keeps its size.
                    batch.arenas[i].reset(1_000 + i as u64 + control_steps)?;
                    *r = Ok(());
                }
            }
            control_steps += n as u64;
        }
        let secs = start.elapsed().as_secs_f64();
        let rate = control_steps as f64 * substeps / secs;
        if progress {
            eprintln!(
                "arena rep {}/{reps}: {:.0} physics steps/s, {:.0} agent steps/s",
                rep + 1,
                rate,
                2.0 * rate / substeps
            );
        }
        arena_rates.push(rate);
    }
    let phases = profile_phases(&mut batch, &mut players, rep_s.min(2.0))?;
    let live_dofs = batch.arenas.first().map_or(0, |a| a.live_dofs());
    let bodies_per_humanoid = batch.arenas.first().map_or(0, |a| {
        let mut b: Vec<_> = a.world.humanoids[0].links.iter().map(|l| l.body).collect();
        b.sort_by_key(|h| h.into_raw_parts());
        b.dedup();
        b.len()
    });
    drop(batch);

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ArenaError::Config(format!("thread pool: {e}")))?;
    let mut worlds = (0..n)
        .map(|_| World::build(cfg, &robot))
        .collect::<Result<Vec<_>, _>>()?;
    let mut bare_rates = Vec::new();
    for rep in 0..reps {
        let start = Instant::now();
        let mut steps = 0u64;
        while start.elapsed().as_secs_f64() < rep_s {
            pool.install(|| {
                worlds.par_iter_mut().for_each(|w| {
                    for _ in 0..cfg.physics.substeps {
                        w.step_physics();
                    }
                })
            });
            steps += n as u64 * cfg.physics.substeps as u64;
        }
        let rate = steps as f64 / start.elapsed().as_secs_f64();
        if progress {
            eprintln!("bare  rep {}/{reps}: {:.0} physics steps/s", rep + 1, rate);
        }
        bare_rates.push(rate);
    }
    let arena_physics = median(arena_rates);
    let bare = median(bare_rates);
    let report = Report {
        agent_steps_per_s: 2.0 * arena_physics / substeps,
        arena_physics_steps_per_s: arena_physics,
        bare_physics_steps_per_s: bare,
        overhead_ratio: bare / arena_physics,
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
        let p = &report.phase_us_per_physics_step;
        eprintln!(
            "phases (us per physics step, one thread): rapier {:.1}, forces {:.1}, referee {:.1}, mocap {:.1}, observe {:.1}; {} live dofs per humanoid",
            p.rapier_s, p.forces_s, p.referee_s, p.mocap_s, p.observe_s, report.live_dofs
        );
        eprintln!(
            "robot {} config {} threads {} arenas {}: {:.0} agent steps/s, arena {:.0} vs bare {:.0} physics steps/s, overhead_ratio {:.3}",
            report.robot,
            report.config_hash,
            threads,
            n,
            report.agent_steps_per_s,
            arena_physics,
            bare,
            report.overhead_ratio
        );
    }
    Ok(report)
}

/// Steps the batch for `secs` with phase timing on; microseconds per physics step per phase.
fn profile_phases(
    batch: &mut ArenaBatch,
    players: &mut [[Tracker; 2]],
    secs: f64,
) -> Result<crate::arena::PhaseTimes, ArenaError> {
    for a in &mut batch.arenas {
        a.set_profiling(true);
    }
    let steps0: u64 = batch.arenas.iter().map(|a| a.physics_steps()).sum();
    let start = Instant::now();
    let mut finished = crate::arena::PhaseTimes::default();
    let mut finished_steps = 0u64;
    while start.elapsed().as_secs_f64() < secs {
        batch.step_with(players, |p, arena| {
            let o = arena.output();
            [
                p[0].act(&o.obs[0], &o.mocap[0]),
                p[1].act(&o.obs[1], &o.mocap[1]),
            ]
        });
        for (i, r) in batch.results.iter_mut().enumerate() {
            if r.is_err() {
                let a = &mut batch.arenas[i];
                add_phases(&mut finished, &a.phase_times());
                finished_steps += a.physics_steps();
                a.reset(2_000_000 + i as u64 + finished_steps)?;
                a.set_profiling(true);
                *r = Ok(());
            }
        }
    }
    let mut total = finished;
    let mut steps = finished_steps;
    for a in &mut batch.arenas {
        add_phases(&mut total, &a.phase_times());
        steps += a.physics_steps();
        a.set_profiling(false);
    }
    let n = steps.saturating_sub(steps0).max(1) as f64 * 1e-6;
    Ok(crate::arena::PhaseTimes {
        rapier_s: total.rapier_s / n,
        forces_s: total.forces_s / n,
        referee_s: total.referee_s / n,
        mocap_s: total.mocap_s / n,
        observe_s: total.observe_s / n,
    })
}

fn add_phases(acc: &mut crate::arena::PhaseTimes, t: &crate::arena::PhaseTimes) {
    acc.rapier_s += t.rapier_s;
    acc.forces_s += t.forces_s;
    acc.referee_s += t.referee_s;
    acc.mocap_s += t.mocap_s;
    acc.observe_s += t.observe_s;
}
