//! `planner-bench`: ball-prediction accuracy, strike timing, the striker against the serve
//! machine, planner-vs-planner rallies and planning cost, for both estimators.

use std::path::PathBuf;

use anyhow::{Result, anyhow};
use arena::config::ArenaConfig;
use clap::Parser;
use player::bench;

/// Measures HITTER's planner and the scripted striker in the arena (motion-capture noise and delay
/// on, the arena's physics as ground truth): ball-prediction and strike-timing errors at horizons
/// before impact, contact and valid-return rates against the serve machine, planner-vs-planner
/// rallies and the re-plan time, for both ball estimators (EKF, QuadFit).
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    /// Robot: g1 (the reference) or k1.
    #[arg(long, default_value = "g1")]
    robot: String,
    /// Serves per estimator.
    #[arg(long, default_value_t = 1000)]
    serves: usize,
    /// Threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Shorter run (60 serves; finishes within 60 s).
    #[arg(long)]
    quick: bool,
    /// Write the prediction-error plot here (PNG).
    #[arg(long, default_value = "out/planner-bench.png")]
    plot: PathBuf,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let mut cfg = ArenaConfig::default();
    cfg.robot.name = cli.robot.clone();
    cfg.validate()?;
    let threads = if cli.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        cli.threads
    };
    let serves = if cli.quick { 60 } else { cli.serves };
    eprintln!(
        "planner-bench: robot {}, {serves} serves per estimator, {threads} threads",
        cfg.robot.name
    );
    let report = bench::run(&cfg, serves, threads, true).map_err(|e| anyhow!(e))?;
    print!("{}", bench::markdown(&report));
    if let Some(dir) = cli.plot.parent() {
        std::fs::create_dir_all(dir)?;
    }
    bench::plot(&report, &cli.plot).map_err(|e| anyhow!(e))?;
    println!("plot: {}", cli.plot.display());
    if cli.json {
        println!("{}", serde_json::to_string(&bench::summary(&report))?);
    }
    Ok(())
}
