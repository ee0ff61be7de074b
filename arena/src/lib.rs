//! A deterministic rapier3d simulation of two humanoids playing table tennis.
//!
//! - [`config`]: every constant, with its source; [`ArenaConfig::hash`] identifies a config.
//! - [`world`]: the rapier world (table, net, floor, ball, two URDF humanoids on carriages).
//! - [`ball`]: flight (drag, Magnus) and table-bounce models.
//! - [`referee`]: contact events to table-tennis events and points.
//! - [`mocap`]: how players see the ball (rate, delay, noise).
//! - [`arena`]: [`Arena`], one match stepped at the control rate; [`batch`]: many on all cores.
//! - [`obs`]: observations, actions, step outputs (each player in its own frame).
//! - [`robot`], [`kinematics`]: robot descriptions and a kinematic model of the paddle chain;
//!   [`freeze`]: the URDF rewrite that holds frozen joints and merges rigid links.
//! - [`fuzz`]: seeded byte mutations, for the robustness tests of the parsers.
//! - [`controller`]: [`Controller`], the interface every player implements.
//! - [`scripted`]: two reference controllers (`idle`, `tracker`) for tools and benchmarks.
//! - `tools` (cargo feature `tools`): the `arena` command's play, export, render and bench.
//!
//! Pure: no async runtime, no network, no database, no neural-network crate.

pub mod arena;
pub mod ball;
pub mod batch;
pub mod conditions;
pub mod config;
pub mod controller;
pub mod error;
pub mod freeze;
pub mod fuzz;
pub mod kinematics;
pub mod mocap;
pub mod obs;
pub mod referee;
pub mod robot;
pub mod scripted;
#[cfg(feature = "tools")]
pub mod tools;
pub mod world;

pub use arena::{ARENA_VERSION, Arena, LinkShape, ShapeKind};
pub use batch::ArenaBatch;
pub use config::ArenaConfig;
pub use controller::Controller;
pub use error::ArenaError;
pub use obs::{Action, Observation, StepOutput};
/// The physics engine, re-exported so callers use the same version's math types.
pub use rapier3d;
pub use referee::{Event, EventKind, RallyOutcome, RallyResult, Score};
pub use world::Side;
