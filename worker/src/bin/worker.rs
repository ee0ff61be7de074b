//! `worker`: adds a machine to a league. Leases matches, plays them on all cores, reports
//! results; Ctrl-C or SIGTERM stops leasing and exits once the matches in hand are reported.

use anyhow::Result;
use clap::Parser;
use worker::client::{self, WorkerConfig};

/// A league worker.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    /// Coordinator URL.
    #[arg(
        long,
        env = "LEAGUE_COORDINATOR",
        default_value = "http://127.0.0.1:50051"
    )]
    coordinator: String,
    /// Worker bearer token.
    #[arg(long, env = "LEAGUE_WORKER_TOKEN")]
    token: String,
    /// Matches at once (0 = all cores).
    #[arg(long, default_value_t = 0)]
    slots: u32,
    /// Stop after this many matches (0 = run until stopped).
    #[arg(long, default_value_t = 0)]
    max_matches: u64,
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let cli = Cli::parse();
    let slots = if cli.slots == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get() as u32)
    } else {
        cli.slots
    };
    let (tx, rx) = tokio::sync::watch::channel(false);
    tokio::spawn(async move {
        let term = async {
            #[cfg(unix)]
            {
                if let Ok(mut s) =
                    tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
                {
                    s.recv().await;
                    return;
                }
            }
            std::future::pending::<()>().await
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {},
            _ = term => {},
        }
        let _ = tx.send(true);
    });
    let cfg = WorkerConfig {
        coordinator: cli.coordinator,
        token: cli.token,
        slots,
        hostname: std::env::var("HOSTNAME").unwrap_or_else(|_| "worker".into()),
        poll_ms: 500,
        max_matches: cli.max_matches,
    };
    let n = client::run(cfg, rx)
        .await
        .map_err(|s| anyhow::anyhow!("{}: {}", s.code(), s.message()))?;
    println!("reported {n} matches");
    Ok(())
}
