//! `planner`: tools for the model-based planner (calibration of its physical constants).

use std::path::PathBuf;

use anyhow::{Context, Result};
use arena::config::ArenaConfig;
use clap::{Parser, Subcommand};
use player::bench::rally;
use player::calibrate;
use player::striker::PlannerConfig;

/// Tools for HITTER's model-based planner: `calibrate` fits its physical constants (drag, Magnus,
/// table and paddle restitution and friction) by least squares, and the striker's aim correction
/// (the systematic direction and speed error of its shots), from recorded planner-vs-planner
/// play; `rally` finds a long planner-vs-planner rally and renders it.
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
    /// Play planner-vs-planner matches (seed after seed) until a rally of at least
    /// --min-returns valid returns comes up, or --seeds matches were played, then render that
    /// rally (or the longest seen): top and side views of the table, both humanoids and the
    /// ball, as an animated GIF or a folder of PNG frames.
    Rally {
        /// Planner config of both players (TOML); default: the built-in one.
        #[arg(long)]
        planner_config: Option<PathBuf>,
        /// Output: a .gif, or a folder for PNG frames.
        #[arg(long, default_value = "out/planner-rally.gif")]
        out: PathBuf,
        /// Stop at the first rally with this many valid returns (both players).
        #[arg(long, default_value_t = 20)]
        min_returns: u32,
        /// First arena seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Most matches to play.
        #[arg(long, default_value_t = 40)]
        seeds: u64,
        /// Frames per second of the animation.
        #[arg(long, default_value_t = 20.0)]
        fps: f64,
        /// Robot (g1, k1).
        #[arg(long, default_value = "g1")]
        robot: String,
    },
}

/// The default arena config with `robot` in it, checked.
fn arena_for(robot: String) -> Result<ArenaConfig> {
    let mut cfg = ArenaConfig::default();
    cfg.robot.name = robot;
    cfg.validate()?;
    Ok(cfg)
}

/// The planner config in `path`, or the robot's built-in one.
fn load_planner(path: &Option<PathBuf>, robot: &str) -> Result<PlannerConfig> {
    Ok(match path {
        Some(p) => toml::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => PlannerConfig::for_robot(robot),
    })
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
            let cfg = arena_for(robot)?;
            let mut planner = load_planner(&planner_config, &cfg.robot.name)?;
            eprintln!("recording {sim_s} s of planner-vs-planner play ...");
            let rec = calibrate::record(&cfg, &planner, seed, sim_s)?;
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
        Cmd::Rally {
            planner_config: path,
            out,
            min_returns,
            seed,
            seeds,
            fps,
            robot,
        } => {
            let cfg = arena_for(robot)?;
            let planner = load_planner(&path, &cfg.robot.name)?;
            eprintln!(
                "looking for a rally of {min_returns}+ returns in up to {seeds} matches from seed \
                 {seed} ..."
            );
            let found = rally::find_long_rally(
                &cfg,
                &planner,
                seed,
                seeds,
                min_returns,
                arena::tools::export::SEARCH_SIM_S_MAX,
                |n, best| {
                    eprintln!(
                        "  {n} matches, longest rally {}",
                        best.map_or(0, |b| b.returns)
                    )
                },
            )?
            .context("no rally was played")?;
            println!(
                "rally: seed {}, serve {}, {} valid returns",
                found.seed, found.serve_index, found.returns
            );
            let arena = arena::Arena::new(cfg.clone(), found.seed)?;
            let [a, b] = rally::match_strikers(&cfg, &planner, arena.robot());
            let players: arena::tools::export::Players = [Box::new(a), Box::new(b)];
            let rec =
                arena::tools::export::record_with(&cfg, found.seed, players, found.serve_index)?;
            if let Some(dir) = out.parent() {
                std::fs::create_dir_all(dir)?;
            }
            let frames = arena::tools::render::render_recording(&rec, &cfg, fps, &out)?;
            println!("rendered {frames} frames to {}", out.display());
        }
    }
    Ok(())
}
