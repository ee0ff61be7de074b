//! The player factory: one place that turns a player spec into a controller, so the worker and
//! the tools build any kind (scripted today, neural later) the same way.

use arena::config::ArenaConfig;
use arena::robot::RobotModel;
use arena::scripted::{Controller, Idle, Tracker};
use serde::{Deserialize, Serialize};

use crate::error::PlayerError;
use crate::striker::{PlannerConfig, Striker};

/// A player: its kind and parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlayerSpec {
    /// Holds the stance.
    Idle,
    /// Follows the ball with its paddle.
    Tracker,
    /// HITTER's planner with the scripted striker.
    Planner(Box<PlannerConfig>),
}

impl PlayerSpec {
    /// Parses `idle`, `tracker`, `planner` or `planner:NOISE` (skill noise, e.g. `planner:0.5`).
    pub fn parse(s: &str) -> Result<Self, PlayerError> {
        match s.split_once(':') {
            None => match s {
                "idle" => Ok(Self::Idle),
                "tracker" => Ok(Self::Tracker),
                "planner" => Ok(Self::Planner(Box::default())),
                other => Err(PlayerError::UnknownKind(other.into())),
            },
            Some(("planner", noise)) => {
                let n: f64 = noise.parse().map_err(|_| {
                    PlayerError::Config(format!("planner skill noise '{noise}' is not a number"))
                })?;
                Self::planner(n)
            }
            Some((kind, _)) => Err(PlayerError::UnknownKind(kind.into())),
        }
    }

    /// The planner with skill noise `noise` (>= 0; 0 is the rating anchor).
    pub fn planner(noise: f64) -> Result<Self, PlayerError> {
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(PlayerError::Config(format!(
                "skill noise must be >= 0, got {noise}"
            )));
        }
        Ok(Self::Planner(Box::new(PlannerConfig {
            skill_noise: noise,
            ..PlannerConfig::default()
        })))
    }

    /// Short name for tables and logs.
    pub fn name(&self) -> String {
        match self {
            Self::Idle => "idle".into(),
            Self::Tracker => "tracker".into(),
            Self::Planner(c) if c.skill_noise == 0.0 => "planner".into(),
            Self::Planner(c) => format!("planner:{}", c.skill_noise),
        }
    }

    /// Builds the controller for a robot in an arena config; `seed` drives any randomness.
    pub fn build(&self, robot: &RobotModel, arena: &ArenaConfig, seed: u64) -> Box<dyn Controller> {
        match self {
            Self::Idle => Box::new(Idle::new(robot)),
            Self::Tracker => Box::new(Tracker::new(robot, arena)),
            Self::Planner(c) => Box::new(Striker::new((**c).clone(), robot, arena, seed)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_name_themselves() {
        for s in ["idle", "tracker", "planner", "planner:0.5"] {
            assert_eq!(PlayerSpec::parse(s).unwrap().name(), s);
        }
        for bad in [
            "",
            "robot",
            "planner:x",
            "planner:-1",
            "planner:nan",
            "idle:1",
        ] {
            assert!(PlayerSpec::parse(bad).is_err(), "{bad}");
        }
    }
}
