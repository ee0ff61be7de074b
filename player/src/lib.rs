//! Players map observations to actions; the arena knows none of them.
//!
//! HITTER's hierarchical player, high level first:
//! - [`estimate`]: ball state from noisy, delayed motion capture (HITTER's quadratic fit, and a
//!   drag- and bounce-aware EKF as the default);
//! - [`predict`]: flight plus bounce to the virtual hitting plane;
//! - [`plan`]: landing target, outgoing velocity, racket normal and velocity from restitution;
//! - [`striker`]: the scripted striker executing the plan through IK and reference swings
//!   ([`swing`]), the league's first real player and its rating anchor;
//! - [`calibrate`]: fits the planner's constants from recorded arena trajectories;
//! - [`signals`]: what a step meant in physics terms (contact, valid return, predicted landing
//!   and net clearance, torque and joint-limit load), the input of every reward;
//! - [`batched`]: one policy network answering every arena of a worker in batched forward passes;
//! - [`wbc`]: the whole-body controller that stands, balances and steps a floating humanoid
//!   under any other player;
//! - [`kinds`]: the player factory (`idle`, `tracker`, `planner[:noise]`);
//! - `bench` (cargo feature `tools`, on by default): the `planner-bench` measurements.

pub mod batched;
#[cfg(feature = "tools")]
pub mod bench;
pub mod calibrate;
pub mod error;
pub mod estimate;
pub mod kinds;
pub mod learned;
pub mod model;
pub mod plan;
pub mod policy;
pub mod predict;
pub mod signals;
pub mod striker;
pub mod swing;
pub mod wbc;

pub use error::PlayerError;
pub use kinds::PlayerSpec;
pub use striker::{PlannerConfig, StrikeAdjust, Striker};
