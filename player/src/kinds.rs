//! The player factory: one place that turns a player spec into a controller, so the worker and
//! the tools build any kind (scripted today, neural later) the same way.

use arena::Controller;
use arena::config::{ArenaConfig, BaseMode};
use arena::robot::RobotModel;
use arena::scripted::{Idle, Tracker};
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use crate::error::PlayerError;
use crate::learned::{Checkpoint, PolicyPlayer};
use crate::plan::ShotPolicy;
use crate::striker::{PlannerConfig, Striker};
use crate::wbc::{WbcConfig, WholeBody};
use vocab::{KindError, PlayerKind};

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
    /// A learned policy (a checkpoint by content hash), loaded.
    Policy(PolicyRef),
}

/// A checkpoint by its SHA-256, with the loaded policy once resolved.
#[derive(Clone, Serialize, Deserialize)]
pub struct PolicyRef {
    /// SHA-256 of the checkpoint bytes.
    pub sha256: String,
    /// The loaded checkpoint (not serialised).
    #[serde(skip)]
    pub loaded: Option<Arc<Checkpoint>>,
}

impl PolicyRef {
    /// The loaded policy as a player for a robot in an arena config (refused when it is not
    /// loaded or was trained for another robot shape); `seed` drives its striker.
    pub fn player(
        &self,
        robot: &RobotModel,
        arena: &ArenaConfig,
        seed: u64,
    ) -> Result<PolicyPlayer, PlayerError> {
        let ckpt = self.loaded.as_ref().ok_or_else(|| {
            PlayerError::Config(format!("checkpoint {} is not loaded", self.sha256))
        })?;
        PolicyPlayer::new((**ckpt).clone(), robot, arena, seed)
            .map_err(|e| PlayerError::Config(e.to_string()))
    }
}

impl PartialEq for PolicyRef {
    fn eq(&self, other: &Self) -> bool {
        self.sha256 == other.sha256
    }
}

impl std::fmt::Debug for PolicyRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "PolicyRef({}, loaded: {})",
            self.sha256,
            self.loaded.is_some()
        )
    }
}

impl PlayerSpec {
    /// Parses a [`PlayerKind`]'s text (`idle`, `tracker`, `planner`, `planner:NOISE`, either
    /// planner with `+placed`), or `policy:FILE` (a checkpoint file, loaded and hashed).
    pub fn parse(s: &str) -> Result<Self, PlayerError> {
        if let Some(path) = s.strip_prefix("policy:") {
            let bytes = std::fs::read(path)
                .map_err(|e| PlayerError::Config(format!("reading checkpoint {path}: {e}")))?;
            return Self::policy(&bytes, None);
        }
        let kind: PlayerKind = s.parse().map_err(|e: KindError| match e {
            KindError::Unknown(k) => PlayerError::UnknownKind(k),
            other => PlayerError::Config(other.to_string()),
        })?;
        Self::of_kind(&kind)
    }

    /// The player of a scripted kind; a policy kind is refused (its checkpoint bytes are
    /// needed: [`PlayerSpec::policy`]).
    pub fn of_kind(kind: &PlayerKind) -> Result<Self, PlayerError> {
        match kind {
            PlayerKind::Idle => Ok(Self::Idle),
            PlayerKind::Tracker => Ok(Self::Tracker),
            PlayerKind::Planner { shots, skill_noise } => Self::planner_with(*skill_noise, *shots),
            PlayerKind::Policy { checkpoint_sha256 } => Err(PlayerError::Config(format!(
                "policy {checkpoint_sha256} needs its checkpoint's bytes"
            ))),
        }
    }

    /// The kind of this player (a planner's is its noise and shot policy).
    pub fn kind(&self) -> Result<PlayerKind, PlayerError> {
        Ok(match self {
            Self::Idle => PlayerKind::Idle,
            Self::Tracker => PlayerKind::Tracker,
            Self::Planner(c) => PlayerKind::planner(c.skill_noise, c.plan.shots.policy)
                .map_err(|e| PlayerError::Config(e.to_string()))?,
            Self::Policy(p) => PlayerKind::Policy {
                checkpoint_sha256: p
                    .sha256
                    .parse()
                    .map_err(|e: KindError| PlayerError::Config(e.to_string()))?,
            },
        })
    }

    /// The planner with skill noise `noise` (>= 0; 0 is the rating anchor).
    pub fn planner(noise: f64) -> Result<Self, PlayerError> {
        Self::planner_with(noise, ShotPolicy::Centre)
    }

    /// The planner with skill noise `noise` and shot policy `shots`.
    pub fn planner_with(noise: f64, shots: ShotPolicy) -> Result<Self, PlayerError> {
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(PlayerError::Config(format!(
                "skill noise must be >= 0, got {noise}"
            )));
        }
        Ok(Self::Planner(Box::new(kind_config(
            PlannerConfig::default(),
            noise,
            shots,
        ))))
    }

    /// A policy from checkpoint bytes, checked against `sha256` when given, loaded for
    /// inference on the default device.
    pub fn policy(bytes: &[u8], sha256: Option<&str>) -> Result<Self, PlayerError> {
        let device = burn::prelude::Device::default();
        let ckpt = Checkpoint::from_bytes(bytes, sha256, &device)
            .map_err(|e| PlayerError::Config(e.to_string()))?;
        Ok(Self::Policy(PolicyRef {
            sha256: crate::learned::sha256_hex(bytes),
            loaded: Some(Arc::new(ckpt)),
        }))
    }

    /// Short name for tables and logs: the kind's text, a policy's hash cut to 12 digits.
    pub fn name(&self) -> String {
        match self.kind() {
            Ok(k) => k.short(),
            // Only a hand-built spec gets here (a parsed or loaded one has a valid kind).
            Err(_) => "?".into(),
        }
    }

    /// Builds the controller for a robot in an arena config; `seed` drives any randomness. A
    /// policy that is not loaded, or was trained for another robot shape, is refused. In
    /// floating-base mode the player stands on the whole-body controller
    /// ([`crate::wbc::WholeBody`], constants [`WbcConfig::for_play`]): it drives the legs, the
    /// player the arms and waist.
    pub fn build(
        &self,
        robot: &RobotModel,
        arena: &ArenaConfig,
        seed: u64,
    ) -> Result<Box<dyn Controller>, PlayerError> {
        self.build_on(robot, arena, seed, &WbcConfig::for_play())
    }

    /// [`Self::build`] with the whole-body controller's constants given (floating mode; in
    /// carriage mode `wbc` is unused). League matches always use [`WbcConfig::for_play`], so
    /// that every worker plays a stored match the same way.
    pub fn build_on(
        &self,
        robot: &RobotModel,
        arena: &ArenaConfig,
        seed: u64,
        wbc: &WbcConfig,
    ) -> Result<Box<dyn Controller>, PlayerError> {
        let inner = self.build_upper(robot, arena, seed)?;
        Ok(match arena.robot.base_mode {
            BaseMode::Carriage => inner,
            BaseMode::Floating => Box::new(WholeBody::new(inner, wbc.clone(), robot, arena)?),
        })
    }

    /// The player itself, without the whole-body controller (in floating mode it drives the
    /// arms and waist, and names a base target, for a whole-body controller to wrap).
    pub fn build_upper(
        &self,
        robot: &RobotModel,
        arena: &ArenaConfig,
        seed: u64,
    ) -> Result<Box<dyn Controller>, PlayerError> {
        Ok(match self {
            Self::Idle => Box::new(Idle::new(robot)),
            Self::Tracker => Box::new(Tracker::new(robot, arena)),
            Self::Planner(c) => {
                // A planner kind (no config of its own) plays with its robot's defaults.
                let (noise, shots) = (c.skill_noise, c.plan.shots.policy);
                let cfg = if **c == kind_config(PlannerConfig::default(), noise, shots) {
                    kind_config(PlannerConfig::for_robot(&robot.spec.name), noise, shots)
                } else {
                    (**c).clone()
                };
                Box::new(Striker::new(cfg, robot, arena, seed))
            }
            Self::Policy(p) => Box::new(p.player(robot, arena, seed)?),
        })
    }
}

/// `cfg` with a kind's skill noise and shot policy.
fn kind_config(mut cfg: PlannerConfig, noise: f64, shots: ShotPolicy) -> PlannerConfig {
    cfg.skill_noise = noise;
    cfg.plan.shots.policy = shots;
    cfg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_name_themselves() {
        for s in [
            "idle",
            "tracker",
            "planner",
            "planner:0.5",
            "planner+placed",
            "planner:0.5+placed",
        ] {
            assert_eq!(PlayerSpec::parse(s).unwrap().name(), s);
        }
        for bad in [
            "",
            "robot",
            "planner:x",
            "planner:-1",
            "planner:nan",
            "idle:1",
            "idle+placed",
            "planner+wild",
            "planner:0.5+",
        ] {
            assert!(PlayerSpec::parse(bad).is_err(), "{bad}");
        }
    }
}
