//! The PPO learner (burn): rollouts with a NaN guard, GAE with timeout bootstrapping, and the
//! clipped PPO update with an adaptive learning rate ([`ppo`]). The networks are
//! `player::policy::ActorCritic`, so workers run the same module for inference.
//!
//! [`league`] trains through the league: trajectories streamed from its workers, versions
//! published back. [`train`] is the local trainer, [`reward`] the shared reward terms;
//! both log each update to a JSON-lines file and to TensorBoard ([`tensorboard`]).
//!
//! The backend is picked at run time (`BURN_DEVICE`); the default build has the pure-Rust Flex
//! CPU backend.

pub mod bench;
pub mod league;
pub mod pendulum;
pub mod ppo;
pub mod predictor;
pub mod reward;
pub mod strike;
pub mod tensorboard;
pub mod train;
