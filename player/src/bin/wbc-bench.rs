//! `wbc-bench`: the whole-body controller in floating mode: standing, side steps and pushes.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use player::bench::wbc::{WbcBenchConfig, run};

/// Measures the whole-body controller on a floating humanoid in the arena, with the arena's
/// fall events and the simulator's true poses: an idle humanoid standing (falls, how far the
/// feet slide, the lowest pelvis), seeded side steps to a base target (time until the pelvis
/// settles within 5 cm, falls) and pelvis pushes from 8 directions while standing and
/// mid-swing (falls). Trials run in parallel on all cores; each prints a line when done.
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    /// Robot: g1 or k1.
    #[arg(long, default_value = "g1")]
    robot: String,
    /// Simulated standing time (s).
    #[arg(long, default_value_t = 600.0)]
    stand_s: f64,
    /// Lateral base target of the step trials (m).
    #[arg(long, default_value_t = 0.75)]
    step_m: f64,
    /// Step trials per direction.
    #[arg(long, default_value_t = 20)]
    trials: u32,
    /// Push force (N), applied for --push-s.
    #[arg(long, default_value_t = 150.0)]
    push_n: f64,
    /// Push duration (s).
    #[arg(long, default_value_t = 0.05)]
    push_s: f64,
    /// Seed of the trials' jitter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Whole-body controller config (TOML, the fields of `player::wbc::WbcConfig`); default:
    /// the built-in one.
    #[arg(long)]
    wbc_config: Option<PathBuf>,
    /// Hold the free arm at its stance (the arena's `robot.freeze_free_arm`: fewer live
    /// joints, a faster step).
    #[arg(long)]
    freeze_free_arm: bool,
    /// Shorter run: 60 s standing, 5 step trials per direction.
    #[arg(long)]
    quick: bool,
    /// Write the whole report (every trial) here as JSON.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let wbc = match &cli.wbc_config {
        Some(p) => toml::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => Default::default(),
    };
    let cfg = WbcBenchConfig {
        robot: cli.robot.clone(),
        stand_s: if cli.quick { 60.0 } else { cli.stand_s },
        step_m: cli.step_m,
        step_trials: if cli.quick { 5 } else { cli.trials },
        push_n: cli.push_n,
        push_s: cli.push_s,
        seed: cli.seed,
        freeze_free_arm: cli.freeze_free_arm,
        wbc,
        ..Default::default()
    };
    let report = run(&cfg, |line| eprintln!("[wbc-bench] {line}"))?;
    let n = report.steps.len();
    println!(
        "| measure | {} floating (arena {}) |\n|---|---|",
        report.robot, report.arena_version
    );
    println!(
        "| standing {:.0} s | {} falls, feet slid at most {:.1} mm, pelvis at least {:.3} m |",
        report.stand.seconds,
        report.stand.falls,
        report.stand.slide_max_m * 1e3,
        report.stand.pelvis_min_m
    );
    println!(
        "| side step {} m, {n} trials | {} within 5 cm in under 0.8 s, {} by {:.0} s (median {}), {} falls |",
        cfg.step_m,
        report.steps_within_0_8_s,
        report.steps_reached,
        cfg.trial_s,
        report
            .step_time_median_s
            .map_or("-".into(), |t| format!("{t:.2} s")),
        report.step_falls
    );
    println!(
        "| pushes {:.1} N s, 8 directions | standing {}/8, mid-swing {}/8 without a fall |",
        cfg.push_n * cfg.push_s,
        report.pushes_survived[0],
        report.pushes_survived[1]
    );
    if let Some(p) = &cli.out {
        std::fs::write(p, serde_json::to_string_pretty(&report)?)
            .with_context(|| format!("writing {}", p.display()))?;
        eprintln!("[wbc-bench] wrote {}", p.display());
    }
    if cli.json {
        let mut summary = serde_json::to_value(&report)?;
        if let Some(o) = summary.as_object_mut() {
            o.remove("steps");
            o.remove("pushes");
        }
        println!("{summary}");
    }
    Ok(())
}
