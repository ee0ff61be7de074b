//! The `league` command line: the thin layer that composes the coordinator (`league`), the arena,
//! the players and the workers. The coordinator's own crate never imports the arena or the
//! players; the commands that need them (serve's arena spec, demo, replay, bench) live here.
//!
//! - [`serve`]: the coordinator, configured from TOML, environment and flags.
//! - [`query`]: gRPC clients printing tables or JSON (`players`, `ratings`, `matches`,
//!   `status`, `add-player`, `retire`).
//! - [`eval`]: frozen players against the serve machine under a named condition (local).
//! - [`h2h`]: paired head-to-head matches with the GSPRT (local).
//! - [`replay`]: re-simulates a stored match and checks its events hash.
//! - [`demo`]: a coordinator, two worker processes and four scripted players on one machine.
//! - [`mod@bench`]: results per second, GetRatings latency, matches per hour.

pub mod bench;
pub mod demo;
pub mod eval;
pub mod h2h;
pub mod query;
pub mod replay;
pub mod scale;
pub mod seeds;
pub mod serve;

use std::path::Path;

use anyhow::{Context, Result};
use arena::ArenaConfig;
use arena::conditions::Conditions;
use league::core::ArenaSpec;

/// The arena spec of a config file (or the arena's defaults): version, TOML and hash.
pub fn arena_spec(path: Option<&Path>) -> Result<ArenaSpec> {
    Ok(spec_of(&arena_config(path)?))
}

/// The arena config in the TOML file at `path` (None: the default).
pub fn arena_config(path: Option<&Path>) -> Result<ArenaConfig> {
    Ok(match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            ArenaConfig::from_toml(&text)
                .with_context(|| format!("arena config {}", p.display()))?
        }
        None => ArenaConfig::default(),
    })
}

/// The arena spec of a config.
pub fn spec_of(cfg: &ArenaConfig) -> ArenaSpec {
    ArenaSpec {
        version: arena::ARENA_VERSION.to_string(),
        config_toml: cfg.to_toml(),
        config_hash: cfg.hash(),
    }
}

/// The evaluation conditions a league on `arena` offers: each of `conditions` laid over its
/// config.
pub fn conditions(
    arena: &ArenaSpec,
    conditions: &Conditions,
) -> Result<std::collections::BTreeMap<vocab::ConditionName, ArenaSpec>> {
    let base = if arena.config_toml.trim().is_empty() {
        ArenaConfig::default()
    } else {
        ArenaConfig::from_toml(&arena.config_toml)?
    };
    conditions
        .condition_names()
        .map(|name| {
            let cfg = worker::eval::condition_in(conditions, &base, name.as_str())?;
            Ok((name.clone(), spec_of(&cfg)))
        })
        .collect()
}

/// The built-in evaluation conditions, with those of the TOML file at `path` added.
pub fn conditions_file(path: Option<&Path>) -> Result<Conditions> {
    Ok(match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Conditions::builtin_and(&text).with_context(|| format!("conditions {}", p.display()))?
        }
        None => Conditions::builtin(),
    })
}

/// A checkpoint file: its bytes and SHA-256, refused unless it loads as a policy.
pub fn policy_file(path: &str) -> Result<(Vec<u8>, String)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {path}"))?;
    player::PlayerSpec::policy(&bytes, None).map_err(|e| anyhow::anyhow!("{path}: {e}"))?;
    let sha = player::learned::sha256_hex(&bytes);
    Ok((bytes, sha))
}

/// Logging to stderr with tracing: `RUST_LOG` picks the level (default `default`), JSON lines
/// when asked.
pub fn init_logging(json: bool, default: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| default.to_string().into());
    use std::io::IsTerminal;
    let builder = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(filter);
    if json {
        builder.json().init();
    } else {
        builder.init();
    }
}

/// A fresh random token (hex), for demos and benchmarks.
pub fn random_token() -> String {
    // 128 bits from the OS (the clock and pid where it has none), as 32 hex digits.
    format!("{:032x}", league::core::os_nonce())
}
