//! Learned players. A policy family ([`family`]) says what a network observes, what its
//! output does and when it decides: the hierarchical family of HITTER adds residual joint and
//! carriage targets to the scripted striker's, so learning starts from the planner's skill;
//! the strike-residual family corrects the planner's strike once per incoming ball; the flat
//! families act alone.
//!
//! - [`ObsNorm`]: running mean and variance of observations (Welford/Chan), frozen in a
//!   checkpoint so inference normalises as training did.
//! - [`Checkpoint`]: the network and its normaliser as safetensors bytes, with the JSON
//!   [`PolicySpec`] in the safetensors metadata; content-addressed by SHA-256 for the league.
//! - [`PolicyPlayer`]: a `Controller` running a checkpoint through its family.

mod checkpoint;
pub mod family;
mod history;
mod obs_norm;
mod player;
mod spec;

pub use checkpoint::{Checkpoint, CheckpointError, INIT_LOG_STD, ValueNorm, hex, sha256_hex};
pub use family::{
    Decision, FLAT_BASE_SCALE, FLAT_JOINT_SCALE_RAD, Family, STRIKE_ACT_LEN, STRIKE_DECIDE_TAU_S,
    STRIKE_OBS_LEN, STRIKE_SCALES, TAU_OBS_MAX_S, flat_obs, hierarchical_act_len, hierarchical_obs,
    hierarchical_obs_len, strike_adjust, strike_obs,
};
pub use history::{
    BALL_HISTORY, BallHistory, PREDICT_HORIZON_STEPS, PREDICTOR_IN, predicted_position,
};
pub use obs_norm::{OBS_CLIP, OBS_VAR_EPS, ObsNorm};
pub use player::{PolicyPlayer, PolicyStep};
pub use spec::{
    ACTION_BOUND_MAX, ActionLimits, FlatPose, PolicyFamily, PolicySpec, apply_residual,
};
