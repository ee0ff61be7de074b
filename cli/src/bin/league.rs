//! `league`: the self-play league for humanoid table tennis — the coordinator, its clients,
//! a one-machine demo, match replay and the benchmark.

use anyhow::Result;
use clap::{Parser, Subcommand};
use league_cli::query::Target;

/// The self-play league for humanoid table tennis.
///
/// `league demo` runs a whole league on this machine. `league serve` runs the coordinator;
/// `worker --coordinator URL` (or `league worker`) adds a machine; `league ratings`,
/// `players`, `matches` and `status` query a running league over gRPC. Logs go to stderr;
/// RUST_LOG sets the level.
#[derive(Parser, Debug)]
#[command(version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run the coordinator on an embedded SQLite file (gRPC, health and reflection on one port).
    Serve(league_cli::serve::ServeArgs),
    /// Run a worker: lease matches from a coordinator, play them on all cores, report results.
    Worker(worker::client::WorkerArgs),
    /// A whole league on this machine: coordinator, two workers, four scripted players.
    Demo(league_cli::demo::DemoArgs),
    /// The leaderboard: Elo, Bradley-Terry with 95 % intervals, record and points.
    Ratings(Target),
    /// Players and their versions.
    Players {
        #[command(flatten)]
        target: Target,
        /// Include retired players.
        #[arg(long)]
        all: bool,
    },
    /// Recent matches, newest first.
    Matches {
        #[command(flatten)]
        target: Target,
        /// Only this player's matches.
        #[arg(long)]
        player: Option<String>,
        /// How many.
        #[arg(long, default_value_t = 20)]
        limit: u32,
    },
    /// Workers, queue, leases and match rate.
    Status(Target),
    /// Add a player: scripted, or a learned policy from its checkpoint file (admin token).
    AddPlayer {
        #[command(flatten)]
        target: Target,
        /// Admin bearer token.
        #[arg(long, env = "LEAGUE_ADMIN_TOKEN", hide_env_values = true)]
        token: String,
        /// Unique name.
        #[arg(long)]
        name: String,
        /// idle, tracker, `planner[:NOISE][+placed]` (placed shots), policy:FILE (a checkpoint file, uploaded) or
        /// policy:SHA256 (a checkpoint the league stores).
        #[arg(long)]
        kind: String,
        /// main, exploiter, anchor or frozen.
        #[arg(long, default_value = "main")]
        role: storage::PlayerRole,
    },
    /// Retire a player: no new matches, history kept (admin token).
    Retire {
        #[command(flatten)]
        target: Target,
        /// Admin bearer token.
        #[arg(long, env = "LEAGUE_ADMIN_TOKEN", hide_env_values = true)]
        token: String,
        /// The player's id.
        player_id: String,
    },
    /// Re-simulate a stored match and check its events hash; optionally export or render a rally.
    Replay(league_cli::replay::ReplayArgs),
    /// Measure results per second, GetRatings latency and matches per hour.
    Bench(league_cli::bench::BenchArgs),
    /// Evaluate frozen players against the serve machine under one named condition, locally or
    /// (--coordinator) on the league's workers.
    Eval(league_cli::eval::EvalArgs),
    /// Train one recipe (`learner train` arguments after --) over several seeds, evaluate each
    /// seed's final checkpoint frozen on the same held-out serves, and write the table: every
    /// seed, the across-seed mean with its t interval, and baselines on the same serves.
    Seeds(league_cli::seeds::SeedsArgs),
    /// Evaluations stored by the league, per player version, newest first.
    Evaluations {
        #[command(flatten)]
        target: Target,
        /// Only this player's (id).
        #[arg(long)]
        player: Option<String>,
        /// Only this version (0: all).
        #[arg(long, default_value_t = 0)]
        version: u32,
    },
    /// Promotion tests of published versions (GSPRT on paired matches), newest first.
    Promotions {
        #[command(flatten)]
        target: Target,
        /// Only this player's (id).
        #[arg(long)]
        player: Option<String>,
    },
    /// Paired head-to-head matches between two players with a sequential probability ratio test.
    H2h(league_cli::h2h::H2hArgs),
    /// A player's Elo per version as a PNG, against every other player's (the anchor in red).
    EloPlot {
        #[command(flatten)]
        target: Target,
        /// The player's name.
        #[arg(long, default_value = "learner")]
        player: String,
        /// The PNG to write.
        #[arg(long, default_value = "out/elo-versions.png")]
        out: std::path::PathBuf,
    },
}

#[tokio::main]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    // `log_json` may come from the flag or the config file (read again, with errors, by serve).
    let json_logs = match &cli.cmd {
        Cmd::Serve(a) => a.log_json || a.league_config().is_ok_and(|c| c.log_json),
        _ => false,
    };
    let quiet = matches!(
        &cli.cmd,
        Cmd::Demo(_) | Cmd::Bench(_) | Cmd::Eval(_) | Cmd::Seeds(_) | Cmd::H2h(_)
    );
    league_cli::init_logging(json_logs, if quiet { "warn" } else { "info" });
    match cli.cmd {
        Cmd::Serve(a) => league_cli::serve::serve(&a).await,
        Cmd::Worker(a) => {
            let n = worker::client::run_until_signal(&a)
                .await
                .map_err(|s| anyhow::anyhow!("{}: {}", s.code(), s.message()))?;
            println!("reported {n} matches");
            Ok(())
        }
        Cmd::Demo(a) => league_cli::demo::run(&a).await,
        Cmd::Ratings(t) => league_cli::query::ratings(&t).await,
        Cmd::Players { target, all } => league_cli::query::players(&target, all).await,
        Cmd::Matches {
            target,
            player,
            limit,
        } => league_cli::query::matches(&target, player, limit).await,
        Cmd::Status(t) => league_cli::query::status(&t).await,
        Cmd::AddPlayer {
            target,
            token,
            name,
            kind,
            role,
        } => league_cli::query::add_player(&target, &token, &name, &kind, role).await,
        Cmd::Retire {
            target,
            token,
            player_id,
        } => league_cli::query::retire(&target, &token, &player_id).await,
        Cmd::Replay(a) => league_cli::replay::run(&a).await,
        Cmd::Bench(a) => league_cli::bench::run(&a).await,
        Cmd::Evaluations {
            target,
            player,
            version,
        } => league_cli::query::evaluations(&target, player, version).await,
        Cmd::Promotions { target, player } => league_cli::query::promotions(&target, player).await,
        Cmd::Eval(a) => tokio::task::spawn_blocking(move || league_cli::eval::run(&a)).await?,
        Cmd::Seeds(a) => tokio::task::spawn_blocking(move || league_cli::seeds::run(&a)).await?,
        Cmd::H2h(a) => tokio::task::spawn_blocking(move || league_cli::h2h::run(&a)).await?,
        Cmd::EloPlot {
            target,
            player,
            out,
        } => {
            let mut c = target.connect().await?;
            let (rs, _, _) = league_cli::query::all_ratings(&mut c).await?;
            let n = league_cli::demo::plot_elo_versions(&rs, &player, &out)?;
            println!("{player}'s Elo over {n} versions: {}", out.display());
            Ok(())
        }
    }
}
