//! The player interface: what drives a humanoid in the arena. Every player (the scripted
//! references in [`crate::scripted`], the planner and the learned policies in the `player`
//! crate) implements [`Controller`]; it sees only its own observation and the motion-capture
//! samples delivered with it, never the simulator's ground truth.

use crate::mocap::MocapSample;
use crate::obs::{Action, Observation};

/// A controller that maps an observation (and the motion-capture samples delivered with it) to
/// an action.
pub trait Controller: Send {
    /// The action for this observation; `mocap` holds every sample delivered since the last step.
    fn act(&mut self, obs: &Observation, mocap: &[MocapSample]) -> Action;
}
