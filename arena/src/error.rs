//! The arena's typed errors: every bad input is one of these, never a panic.

use thiserror::Error;

/// What can go wrong building or stepping an arena.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ArenaError {
    /// The configuration is malformed or physically meaningless.
    #[error("invalid arena config: {0}")]
    Config(String),
    /// No scripted player has this name (`scripted::by_name`).
    #[error("unknown scripted player '{0}' (expected idle or tracker)")]
    UnknownScripted(String),
    /// The robot description (spec TOML or URDF) cannot be used.
    #[error("invalid robot description: {0}")]
    Robot(String),
    /// An action has the wrong shape.
    #[error("player {player}: action has {got} joint targets, the robot has {expected} joints")]
    ActionShape {
        /// Player index (0 = side A, 1 = side B).
        player: usize,
        /// Joints the robot has.
        expected: usize,
        /// Joint targets given.
        got: usize,
    },
    /// An action holds NaN or infinity.
    #[error("player {player}: {what} is not finite ({value})")]
    ActionNotFinite {
        /// Player index.
        player: usize,
        /// Which entry.
        what: String,
        /// The value.
        value: f32,
    },
    /// An action target lies outside the joint's (or carriage's) range.
    #[error("player {player}: {what} = {value} is outside [{lo}, {hi}]")]
    ActionOutOfRange {
        /// Player index.
        player: usize,
        /// Which entry.
        what: String,
        /// The value.
        value: f32,
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
    /// The match is over: reset before stepping again.
    #[error("the match is over; call reset before stepping")]
    MatchOver,
}
