//! `arena`: play, export, render and benchmark table-tennis matches locally.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use arena::config::ArenaConfig;
use arena::tools;
use clap::{Parser, Subcommand};

/// Local tools for the table-tennis arena: no league, no network.
#[derive(Parser, Debug)]
#[command(version, about, long_about = None)]
struct Cli {
    /// Arena config (TOML; every field optional, defaults documented in arena/src/config.rs).
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Robot: a built-in (g1, k1) or a robot spec TOML path. Overrides the config's.
    #[arg(long, global = true)]
    robot: Option<String>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Play a local match between two scripted players and print the event log and score.
    Play {
        #[command(flatten)]
        m: MatchArgs,
        /// Stop after this much simulated time (s).
        #[arg(long, default_value_t = 600.0)]
        max_sim_s: f64,
    },
    /// Write one rally (ball state, every link's pose, events) as CSV or JSON lines, or a
    /// rally or the whole match as a Rerun recording (--rrd; built with the `rrd` feature).
    Export {
        /// Output file (.csv or .jsonl).
        #[arg(long, required_unless_present = "rrd")]
        out: Option<PathBuf>,
        /// Rerun recording (.rrd) of the table, both humanoids' collision shapes, the ball
        /// with its trail and spin, the score and the events; open it with `rerun FILE`
        /// (`pip install rerun-sdk`). Needs a build with `--features rrd`.
        #[arg(long)]
        rrd: Option<PathBuf>,
        #[command(flatten)]
        m: MatchArgs,
        /// Which rally (0 = the first). Default: the first for --out, the whole match for
        /// --rrd.
        #[arg(long)]
        rally: Option<u32>,
    },
    /// Draw one rally: ball path and stick figures, top and side views, as PNG frames or a GIF.
    Render {
        /// Output: a .gif file, or a folder for PNG frames.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        m: MatchArgs,
        /// Which rally.
        #[arg(long, default_value_t = 0)]
        rally: u32,
        /// Frames per simulated second.
        #[arg(long, default_value_t = 25.0)]
        fps: f64,
    },
    /// Measure agent steps per second on all cores, and the arena's overhead over bare rapier.
    Bench {
        /// Arenas per thread.
        #[arg(long, default_value_t = 8)]
        arenas_per_thread: usize,
        /// Threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Shorter run (finishes within 60 s).
        #[arg(long)]
        quick: bool,
        /// Print one JSON object as the last line.
        #[arg(long)]
        json: bool,
    },
}

/// The two players and the seed of a local match.
#[derive(clap::Args, Debug)]
struct MatchArgs {
    /// Player on side A: idle or tracker.
    #[arg(long, default_value = "tracker")]
    a: String,
    /// Player on side B: idle or tracker.
    #[arg(long, default_value = "tracker")]
    b: String,
    /// Seed (serves, noise, delay).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn load_config(cli: &Cli) -> Result<ArenaConfig> {
    let mut cfg = match &cli.config {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            ArenaConfig::from_toml(&text)?
        }
        None => ArenaConfig::default(),
    };
    if let Some(r) = &cli.robot {
        cfg.robot.name = r.clone();
    }
    cfg.validate()?;
    Ok(cfg)
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    let cfg = load_config(&cli)?;
    match &cli.cmd {
        Cmd::Play { m, max_sim_s } => {
            let MatchArgs { a, b, seed } = m;
            println!(
                "{} config {} robot {}: {a} (A) vs {b} (B), seed {seed}",
                arena::ARENA_VERSION,
                cfg.hash(),
                cfg.robot.name
            );
            let mut out = std::io::stdout();
            let r = tools::play::play(&cfg, *seed, a, b, *max_sim_s, Some(&mut out))?;
            let lets = r
                .rallies
                .iter()
                .filter(|o| matches!(o.result, arena::RallyResult::Let { .. }))
                .count();
            println!(
                "final score: A {} - {} B (games {}-{}), {} rallies ({} lets), {:.1} s simulated{}",
                r.score.total_points[0],
                r.score.total_points[1],
                r.score.games[0],
                r.score.games[1],
                r.rallies.len(),
                lets,
                r.sim_s,
                match r.score.winner {
                    Some(w) => format!(", winner {w:?}"),
                    None => ", unfinished".into(),
                }
            );
        }
        Cmd::Export { out, rrd, m, rally } => {
            let MatchArgs { a, b, seed } = m;
            if let Some(out) = out {
                let n = tools::export::export(&cfg, *seed, a, b, rally.unwrap_or(0), out)?;
                println!("wrote {n} rows to {}", out.display());
            }
            if let Some(rrd) = rrd {
                write_rrd(&cfg, *seed, a, b, *rally, rrd)?;
            }
        }
        Cmd::Render { out, m, rally, fps } => {
            let MatchArgs { a, b, seed } = m;
            let n = tools::render::render(&cfg, *seed, a, b, *rally, *fps, out)?;
            println!("wrote {n} frames to {}", out.display());
        }
        Cmd::Bench {
            arenas_per_thread,
            threads,
            quick,
            json,
        } => {
            if *arenas_per_thread == 0 {
                bail!("--arenas-per-thread must be at least 1");
            }
            let report = tools::bench::run(&cfg, *arenas_per_thread, *threads, *quick, true)?;
            if *json {
                println!("{}", serde_json::to_string(&report)?);
            }
        }
    }
    Ok(())
}

/// `arena export --rrd`; refused, with the command that builds it, in a build without the
/// `rrd` feature.
fn write_rrd(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
    rally: Option<u32>,
    out: &std::path::Path,
) -> Result<()> {
    #[cfg(not(feature = "rrd"))]
    {
        let _ = (cfg, seed, a, b, rally, out);
        bail!(
            "this arena was built without Rerun support: build it with \
             `cargo build --release -p arena --features rrd`"
        )
    }
    #[cfg(feature = "rrd")]
    {
        use tools::export::Span;
        let span = rally.map_or(Span::Match, Span::Rally);
        let s = tools::rrd::export(cfg, seed, a, b, span, out)?;
        println!(
            "wrote {} steps ({} body frames, {} events) to {}; open it with `rerun {}`",
            s.steps,
            s.body_frames,
            s.events,
            out.display(),
            out.display()
        );
        Ok(())
    }
}
