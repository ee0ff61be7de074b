//! `planner`: tools for the model-based planner (calibration of its physical constants).

use std::path::PathBuf;

use anyhow::{Context, Result};
use arena::config::ArenaConfig;
use clap::{Parser, Subcommand};
use player::calibrate;
use player::striker::PlannerConfig;

/// Tools for HITTER's model-based planner: `calibrate` fits its physical constants (drag, Magnus,
/// table and paddle restitution and friction) by least squares, and the striker's aim correction
/// (the systematic direction and speed error of its shots), from recorded planner-vs-planner
/// play.
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Record planner-vs-planner play in the arena and fit the planner's drag, table-bounce,
    /// Magnus and paddle constants by least squares and its aim correction from the recorded
    /// shots; write a planner config TOML.
    Calibrate {
        /// Planner config to record with and start from (TOML); default: the built-in one.
        #[arg(long)]
        planner_config: Option<PathBuf>,
        /// Output planner config (TOML).
        #[arg(long, default_value = "out/planner.toml")]
        out: PathBuf,
        /// Simulated seconds of play to record.
        #[arg(long, default_value_t = 120.0)]
        sim_s: f64,
        /// Robot (g1, k1).
        #[arg(long, default_value = "g1")]
        robot: String,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn main() -> Result<()> {
    match Cli::parse().cmd {
        Cmd::Calibrate {
            planner_config,
            out,
            sim_s,
            robot,
            seed,
        } => {
            let mut cfg = ArenaConfig::default();
            cfg.robot.name = robot;
            cfg.validate()?;
            let mut planner: PlannerConfig = match &planner_config {
                Some(p) => toml::from_str(
                    &std::fs::read_to_string(p)
                        .with_context(|| format!("reading {}", p.display()))?,
                )
                .with_context(|| format!("parsing {}", p.display()))?,
                None => PlannerConfig::default(),
            };
            eprintln!("recording {sim_s} s of planner-vs-planner play ...");
            let rec = calibrate::record(&cfg, &planner, seed, sim_s).map_err(anyhow::Error::msg)?;
            let cal = calibrate::fit(&rec, &planner.model);
            println!(
                "{} flights, {} bounces, {} paddle contacts; flight RMS residual {:.2} mm",
                cal.flights,
                cal.bounces,
                cal.contacts,
                cal.flight_rms_m * 1000.0
            );
            println!("{}", toml::to_string(&cal.model)?);
            planner.model = cal.model;
            if let Some(aim) = cal.aim {
                println!(
                    "aim over {} shots: yaw {:+.2} deg, elevation {:+.2} deg, speed ratio {:.3}",
                    cal.shots,
                    aim.yaw_rad.to_degrees(),
                    aim.elevation_rad.to_degrees(),
                    aim.speed_ratio
                );
                planner.plan.aim = aim;
            }
            if let Some(dir) = out.parent() {
                std::fs::create_dir_all(dir)?;
            }
            std::fs::write(&out, toml::to_string(&planner)?)
                .with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {}", out.display());
        }
    }
    Ok(())
}
