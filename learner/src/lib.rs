//! The PPO learner (burn): rollouts with a NaN guard, GAE with timeout bootstrapping, and the
//! clipped PPO update with an adaptive learning rate ([`ppo`]). The networks are
//! `player::policy::ActorCritic`, so workers run the same module for inference.
//!
//! The backend is picked at run time (`BURN_DEVICE`); the default build has the pure-Rust Flex
//! CPU backend.

pub mod bench;
pub mod ppo;
pub mod reward;
pub mod train;
