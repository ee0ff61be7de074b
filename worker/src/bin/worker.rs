//! `worker`: adds a machine to a league. Leases matches, plays them on all cores, reports
//! results; Ctrl-C or SIGTERM stops leasing and exits once the matches in hand are reported.

use anyhow::Result;
use clap::Parser;
use worker::client::{WorkerArgs, run_until_signal};

/// A league worker: leases matches from a coordinator, plays them on the arena on all cores and
/// reports the results. Logs go to stderr (RUST_LOG sets the level).
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(flatten)]
    args: WorkerArgs,
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let cli = Cli::parse();
    let n = run_until_signal(&cli.args)
        .await
        .map_err(|s| anyhow::anyhow!("{}: {}", s.code(), s.message()))?;
    println!("reported {n} matches");
    Ok(())
}
