//! The PPO learner (burn): rollouts, updates, publishing new policy versions to the league.
//!
//! Empty for now.
