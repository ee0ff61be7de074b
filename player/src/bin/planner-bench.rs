//! `planner-bench`: ball-prediction accuracy, strike timing, the striker against the serve
//! machine, planner-vs-planner rallies and planning cost, for both estimators.

use std::path::PathBuf;

use anyhow::{Context, Result};
use arena::conditions::Conditions;
use arena::config::ArenaConfig;
use clap::Parser;
use player::bench;
use player::estimate::EstimatorKind;
use player::striker::PlannerConfig;

/// Measures HITTER's planner and the scripted striker in the arena (motion-capture noise and delay
/// on, the arena's physics as ground truth): ball-prediction and strike-timing errors at horizons
/// before impact, contact and valid-return rates against the serve machine, planner-vs-planner
/// rallies (per ball index: serve, 2nd, 3rd, later balls, with landing and outgoing-velocity
/// errors and how points were lost), the rally-length histogram and the re-plan time, for each
/// ball estimator (EKF, QuadFit).
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    /// Robot: g1 (the reference) or k1.
    #[arg(long, default_value = "g1")]
    robot: String,
    /// Points (rallies) per estimator.
    #[arg(long, default_value_t = 1000)]
    serves: usize,
    /// Estimators to run, the first is the JSON summary's (ekf, quad_fit; default both).
    #[arg(long, value_delimiter = ',', default_value = "ekf,quad_fit", value_parser = parse_estimator)]
    estimator: Vec<EstimatorKind>,
    /// Planner config (TOML, as `planner calibrate` writes); default: the robot's built-in one
    /// (`PlannerConfig::for_robot`).
    #[arg(long)]
    planner_config: Option<PathBuf>,
    /// Serve condition: a name of `arena/conditions.toml` (original, narrowed, faster) or of
    /// --conditions, laid over the default arena config of the robot.
    #[arg(long, default_value = "original")]
    condition: String,
    /// More conditions (TOML, the format of `arena/conditions.toml`).
    #[arg(long)]
    conditions: Option<PathBuf>,
    /// Threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Shorter run (60 serves; finishes within 60 s).
    #[arg(long)]
    quick: bool,
    /// Write the prediction-error plot here (PNG).
    #[arg(long, default_value = "out/planner-bench.png")]
    plot: PathBuf,
    /// Write the rally-length histogram here (PNG).
    #[arg(long, default_value = "out/planner-bench-rallies.png")]
    hist: PathBuf,
    /// Also write every incoming ball (plan, true contact, outgoing velocity, landing) as JSON
    /// lines here, one per ball, with its estimator.
    #[arg(long)]
    balls_jsonl: Option<PathBuf>,
    /// Print one JSON object as the last line.
    #[arg(long)]
    json: bool,
}

fn parse_estimator(s: &str) -> Result<EstimatorKind, String> {
    match s {
        "ekf" => Ok(EstimatorKind::Ekf),
        "quad_fit" | "quadfit" => Ok(EstimatorKind::QuadFit),
        _ => Err(format!("unknown estimator {s:?} (ekf, quad_fit)")),
    }
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let mut base = ArenaConfig::default();
    base.robot.name = cli.robot.clone();
    base.validate()?;
    let conditions = match &cli.conditions {
        Some(p) => Conditions::builtin_and(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("conditions {}", p.display()))?,
        None => Conditions::builtin(),
    };
    let cfg = conditions.apply(&base, &cli.condition)?;
    let planner: PlannerConfig = match &cli.planner_config {
        Some(p) => toml::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => PlannerConfig::for_robot(&cfg.robot.name),
    };
    let threads = if cli.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        cli.threads
    };
    let serves = if cli.quick { 60 } else { cli.serves };
    eprintln!(
        "planner-bench: robot {}, condition {}, {serves} serves per estimator, {threads} threads",
        cfg.robot.name, cli.condition
    );
    let report = bench::run(&cfg, &planner, &cli.estimator, serves, threads, true)?;
    print!("{}", bench::markdown(&report));
    for path in [&cli.plot, &cli.hist] {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
    }
    bench::plot(&report, &cli.plot).with_context(|| format!("writing {}", cli.plot.display()))?;
    bench::plot_hist(&report, &cli.hist)
        .with_context(|| format!("writing {}", cli.hist.display()))?;
    println!("plots: {}, {}", cli.plot.display(), cli.hist.display());
    if let Some(path) = &cli.balls_jsonl {
        let mut out = String::new();
        for r in &report.results {
            for b in &r.ball_records {
                let mut v = serde_json::to_value(b)?;
                v["estimator"] = serde_json::to_value(r.estimator)?;
                out.push_str(&v.to_string());
                out.push('\n');
            }
        }
        std::fs::write(path, out).with_context(|| format!("writing {}", path.display()))?;
        println!("balls: {}", path.display());
    }
    if cli.json {
        let mut summary = bench::summary(&report);
        summary["condition"] = cli.condition.clone().into();
        println!("{}", serde_json::to_string(&summary)?);
    }
    Ok(())
}
