//! The player crate's typed errors.

use thiserror::Error;

/// What can go wrong building a player.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlayerError {
    /// A malformed player spec, config or data file.
    #[error("invalid player config: {0}")]
    Config(String),
    /// An unknown player kind.
    #[error(
        "unknown player kind '{0}' (expected idle, tracker, planner[:NOISE][+placed] or policy:FILE)"
    )]
    UnknownKind(String),
}
