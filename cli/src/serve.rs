//! `league serve`: the coordinator. Settings come from the TOML file (`--config`), then the
//! environment, then flags, each overriding the one before.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use league::config::LeagueConfig;
use league::core::League;

/// `league serve` arguments.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ServeArgs {
    /// League config (TOML, every field documented in deploy/league.toml).
    #[arg(long, env = "LEAGUE_CONFIG")]
    pub config: Option<PathBuf>,
    /// SQLite database file (created if missing; migrations applied at start).
    #[arg(long, env = "LEAGUE_DB")]
    pub db: Option<PathBuf>,
    /// Address to listen on (gRPC services, health and reflection).
    #[arg(long, env = "LEAGUE_LISTEN")]
    pub listen: Option<String>,
    /// Bearer token for workers.
    #[arg(long, env = "LEAGUE_WORKER_TOKEN", hide_env_values = true)]
    pub worker_token: Option<String>,
    /// Bearer token for learners.
    #[arg(long, env = "LEAGUE_LEARNER_TOKEN", hide_env_values = true)]
    pub learner_token: Option<String>,
    /// Bearer token for administrators (league writes).
    #[arg(long, env = "LEAGUE_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// The dashboard's read-only token, which its readers sign in with where
    /// `[http] reads_need_token` is on.
    #[arg(long, env = "LEAGUE_DASHBOARD_TOKEN", hide_env_values = true)]
    pub dashboard_token: Option<String>,
    /// Arena config every match is played under (TOML; default: the arena's defaults).
    #[arg(long, env = "LEAGUE_ARENA_CONFIG")]
    pub arena_config: Option<PathBuf>,
    /// Evaluation conditions to offer besides the built-in ones (TOML, the format of
    /// `arena/conditions.toml`), each laid over the arena config.
    #[arg(long, env = "LEAGUE_CONDITIONS")]
    pub conditions: Option<PathBuf>,
    /// Serve the read-only web dashboard, its JSON API and Prometheus /metrics on this
    /// address (e.g. 127.0.0.1:8080; plain HTTP). Off unless set here or in `[http]`.
    #[arg(long, env = "LEAGUE_HTTP")]
    pub http: Option<String>,
    /// TLS certificate chain (PEM, leaf first): with --tls-key, the port speaks TLS only.
    #[arg(long, env = "LEAGUE_TLS_CERT")]
    pub tls_cert: Option<PathBuf>,
    /// TLS private key (PEM) of --tls-cert.
    #[arg(long, env = "LEAGUE_TLS_KEY")]
    pub tls_key: Option<PathBuf>,
    /// CA certificates (PEM): clients must present a certificate signed by one (mutual TLS).
    #[arg(long, env = "LEAGUE_TLS_CLIENT_CA")]
    pub client_ca: Option<PathBuf>,
    /// Log JSON lines.
    #[arg(long)]
    pub log_json: bool,
}

impl ServeArgs {
    /// The configuration: file, then these overrides; validated.
    pub fn league_config(&self) -> Result<LeagueConfig> {
        let mut cfg = match &self.config {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("reading {}", p.display()))?;
                LeagueConfig::parse_toml(&text)
                    .map_err(anyhow::Error::msg)
                    .with_context(|| format!("league config {}", p.display()))?
            }
            None => LeagueConfig::default(),
        };
        if let Some(db) = &self.db {
            cfg.db = db.clone();
        }
        if let Some(l) = &self.listen {
            cfg.listen = l.clone();
        }
        for (slot, v) in [
            (&mut cfg.tokens.worker, &self.worker_token),
            (&mut cfg.tokens.learner, &self.learner_token),
            (&mut cfg.tokens.admin, &self.admin_token),
            (&mut cfg.tokens.dashboard, &self.dashboard_token),
        ] {
            if let Some(v) = v {
                *slot = v.clone();
            }
        }
        for (slot, v) in [
            (&mut cfg.tls.cert_pem, &self.tls_cert),
            (&mut cfg.tls.key_pem, &self.tls_key),
            (&mut cfg.tls.client_ca_pem, &self.client_ca),
        ] {
            if let Some(v) = v {
                *slot = v.clone();
            }
        }
        if let Some(h) = &self.http {
            cfg.http.listen = h.clone();
        }
        cfg.log_json |= self.log_json;
        cfg.validate().map_err(anyhow::Error::msg)?;
        Ok(cfg)
    }
}

/// Serves until Ctrl-C or SIGTERM.
pub async fn serve(args: &ServeArgs) -> Result<()> {
    let cfg = args.league_config()?;
    let arena = crate::arena_spec(args.arena_config.as_deref())?;
    let conditions = crate::conditions_file(args.conditions.as_deref())?;
    let listener = tokio::net::TcpListener::bind(&cfg.listen)
        .await
        .with_context(|| format!("binding {}", cfg.listen))?;
    // One line on stdout for scripts (the port, when --listen asked for port 0).
    println!("league listening on {}", listener.local_addr()?);
    let http = bind_http(&cfg).await?;
    if let Some(h) = &http {
        println!("dashboard on http://{}/", h.local_addr()?);
    }
    serve_on(listener, http, cfg, arena, conditions, shutdown_signal()).await
}

/// The dashboard's listener, when the config asks for one.
pub async fn bind_http(cfg: &LeagueConfig) -> Result<Option<tokio::net::TcpListener>> {
    if !cfg.http.enabled() {
        return Ok(None);
    }
    let l = tokio::net::TcpListener::bind(&cfg.http.listen)
        .await
        .with_context(|| format!("binding the dashboard's {}", cfg.http.listen))?;
    Ok(Some(l))
}

/// Serves a configuration on a bound listener (and the dashboard on `http`, if given) until
/// `shutdown` resolves.
pub async fn serve_on(
    listener: tokio::net::TcpListener,
    http: Option<tokio::net::TcpListener>,
    cfg: LeagueConfig,
    arena: league::core::ArenaSpec,
    conditions: arena::conditions::Conditions,
    shutdown: impl std::future::Future<Output = ()> + Send,
) -> Result<()> {
    let store = storage::Store::open(&cfg.db)
        .await
        .with_context(|| format!("opening {}", cfg.db.display()))?;
    tracing::info!(db = %cfg.db.display(), "store open");
    let conditions = crate::conditions(&arena, &conditions)?;
    let league: Arc<League> = League::with_conditions(store, cfg, arena, conditions);
    if let Some(http) = http {
        // Replays cache the checkpoints they play beside the database.
        let cache = league.cfg.db.with_extension("replay-checkpoints");
        let replayer: Arc<dyn league::web::Replayer> =
            Arc::new(crate::replay::TrackReplayer::new(cache));
        let mut closing = league.closing.subscribe();
        let web = league::web::serve(http, Arc::clone(&league), Some(replayer), async move {
            let _ = closing.wait_for(|c| *c).await;
        });
        tokio::spawn(async move {
            if let Err(e) = web.await {
                tracing::error!(error = %e, "the dashboard stopped");
            }
        });
    }
    league::server::run(listener, league, shutdown)
        .await
        .map_err(|e| anyhow::anyhow!(e))
}

/// Resolves on Ctrl-C or SIGTERM.
pub async fn shutdown_signal() {
    proto::stop_signal().await;
    tracing::info!("shutting down");
}
