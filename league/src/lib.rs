//! The league coordinator (tonic gRPC): workers, leases, matchmaking, ratings, checkpoints and
//! the routing of trajectories to learners.
//!
//! - [`server::run`] serves `LeagueService` ([`service`]), `WorkerService` ([`workers`]) and
//!   `LearnerService` ([`learners`]) with gRPC health and reflection on one port, and runs the
//!   [`scheduler`] and the background Bradley-Terry fit beside them, over one [`core::League`].
//! - [`auth`]: bearer-token roles, checked by [`gate`] before a body is read. [`convert`]: stored
//!   rows to messages and store errors to status codes. [`clock`]: the league's monotonic time.
//!   [`core`] holds the state and depends on none of the RPC modules
//!   (`league/tests/module_graph.rs` checks that the modules import each other one way).
//! - [`ratings`]: online Elo with a fixed anchor; Bradley-Terry maximum likelihood with a weak
//!   prior and bootstrap 95 % intervals. [`matchmaking`]: prioritized fictitious self-play.
//! - [`evaluations`]: frozen-player evaluations run as jobs on the workers. [`promotion`]: a
//!   published version replaces the followed one when a GSPRT on paired matches accepts it.
//! - [`web`]: the read-only dashboard (pages, JSON API, live events, match replays) and
//!   [`metrics`] for Prometheus, on their own HTTP port.
//! - [`config`]: the documented TOML configuration.
//! - [`stats`]: Wilson intervals and the GSPRT on paired games, for evaluation and promotion.
//!
//! Its own code never imports the arena or the players: the arena it schedules for arrives as
//! opaque values ([`core::ArenaSpec`]) from the command line that composes the crates.

pub mod auth;
pub mod clock;
pub mod config;
pub mod conns;
pub mod convert;
pub mod core;
pub mod evaluations;
pub mod gate;
pub mod learners;
pub mod matchmaking;
pub mod metrics;
pub mod promotion;
pub mod ratings;
pub mod routing;
pub mod scheduler;
pub mod server;
pub mod service;
pub mod stats;
pub mod web;
pub mod workers;
