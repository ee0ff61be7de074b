//! `league`: the coordinator and its user commands.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use league::service::{self, Tokens};

/// The self-play league coordinator for humanoid table tennis.
#[derive(Parser, Debug)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Run the coordinator on an embedded SQLite file (gRPC, health and reflection on one port).
    Serve {
        /// SQLite database file (created if missing; migrations applied at start).
        #[arg(long, default_value = "league.sqlite", env = "LEAGUE_DB")]
        db: PathBuf,
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1:50051", env = "LEAGUE_LISTEN")]
        listen: String,
        /// Bearer token for workers.
        #[arg(long, env = "LEAGUE_WORKER_TOKEN")]
        worker_token: String,
        /// Bearer token for learners.
        #[arg(long, env = "LEAGUE_LEARNER_TOKEN")]
        learner_token: String,
        /// Bearer token for administrators (league writes).
        #[arg(long, env = "LEAGUE_ADMIN_TOKEN")]
        admin_token: String,
        /// Arena version workers must run.
        #[arg(long, default_value = "arena-0.1.0+physics.1")]
        arena_version: String,
    },
}

#[tokio::main]
async fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    match Cli::parse().cmd {
        Cmd::Serve {
            db,
            listen,
            worker_token,
            learner_token,
            admin_token,
            arena_version,
        } => {
            let tokens = Tokens {
                worker: worker_token,
                learner: learner_token,
                admin: admin_token,
            };
            if tokens.worker == tokens.admin
                || tokens.learner == tokens.admin
                || tokens.worker == tokens.learner
            {
                anyhow::bail!("the worker, learner and admin tokens must differ");
            }
            let store = storage::Store::open(&db)
                .await
                .with_context(|| format!("opening {}", db.display()))?;
            let listener = tokio::net::TcpListener::bind(&listen)
                .await
                .with_context(|| format!("binding {listen}"))?;
            let shutdown = async {
                let _ = tokio::signal::ctrl_c().await;
                tracing::info!("shutting down");
            };
            service::run(listener, store, tokens, arena_version, shutdown)
                .await
                .map_err(|e| anyhow::anyhow!(e))?;
        }
    }
    Ok(())
}
