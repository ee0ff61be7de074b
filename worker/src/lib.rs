//! League workers: processes on any machine that lease matches, play them on the arena and
//! report results.
//!
//! - [`play_match`] turns a leased match spec into a result through the one player factory
//!   (`player::PlayerSpec`), with the event stream's hash so the league can replay and check it.
//! - [`eval`]: evaluation jobs (a player against the serve machine under a named condition).
//! - [`checkpoints`]: checkpoints cached by content hash, verified on every read.
//! - [`play_match_recorded`] also records the trajectories of the sides the spec asks for.
//! - [`client`] is the leasing loop: register, lease as many matches as slots, play them in
//!   parallel, heartbeat, upload trajectories, report, reconnect with backoff, stop cleanly.

pub mod checkpoints;
pub mod client;
pub mod eval;

use arena::{Arena, ArenaConfig, EventKind, RallyResult};
use player::PlayerSpec;
use proto::v1::{self, player_kind::Kind};
use sha2::{Digest, Sha256};
use thiserror::Error;

/// Lowercase hex of bytes (digests).
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Longest simulated match (s): a cap so a stuck match cannot hold a core forever.
pub const MATCH_SIM_S_MAX: f64 = 3_600.0;

/// Why a match could not be played.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlayError {
    /// The spec is malformed.
    #[error("invalid match spec: {0}")]
    Spec(String),
    /// The arena refused it.
    #[error(transparent)]
    Arena(#[from] arena::ArenaError),
    /// It did not finish within [`MATCH_SIM_S_MAX`].
    #[error("the match did not finish within {0} s of simulated time")]
    TooLong(f64),
}

/// A played match, ready to report.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchOutcome {
    /// Points of A and B over the match.
    pub score: [u32; 2],
    /// 0 = A, 1 = B.
    pub winner: u32,
    /// The events summary, with the event stream's SHA-256.
    pub events: v1::EventsSummary,
    /// Simulated duration (s).
    pub sim_duration_s: f64,
    /// The arena version and config hash it ran under.
    pub arena_version: String,
    /// Config hash.
    pub config_hash: String,
}

/// The player spec of a protobuf player kind; policies are read from the default checkpoint
/// cache ([`checkpoints::CheckpointCache::default_dir`]).
pub fn player_spec(kind: Option<&v1::PlayerKind>) -> Result<PlayerSpec, PlayError> {
    player_spec_in(
        kind,
        &checkpoints::CheckpointCache::new(checkpoints::CheckpointCache::default_dir()),
    )
}

/// [`player_spec`] reading policies from `cache` (which must already hold them: the leasing
/// loop fetches every checkpoint of a lease before playing it).
pub fn player_spec_in(
    kind: Option<&v1::PlayerKind>,
    cache: &checkpoints::CheckpointCache,
) -> Result<PlayerSpec, PlayError> {
    match kind.and_then(|k| k.kind.as_ref()) {
        Some(Kind::Idle(_)) => Ok(PlayerSpec::Idle),
        Some(Kind::Tracker(_)) => Ok(PlayerSpec::Tracker),
        Some(Kind::Planner(p)) => {
            PlayerSpec::planner(p.skill_noise).map_err(|e| PlayError::Spec(e.to_string()))
        }
        Some(Kind::Policy(p)) => {
            let bytes = cache.local(&p.checkpoint_sha256).ok_or_else(|| {
                PlayError::Spec(format!("checkpoint {} is not cached", p.checkpoint_sha256))
            })?;
            PlayerSpec::policy(&bytes, Some(&p.checkpoint_sha256))
                .map_err(|e| PlayError::Spec(e.to_string()))
        }
        None => Err(PlayError::Spec("a side has no player kind".into())),
    }
}

/// Steps per uploaded trajectory chunk: about 1 MB of observations for a 29-joint humanoid, well
/// under the league's 4 MiB message limit.
pub const TRAJECTORY_CHUNK_STEPS: usize = 2_048;

/// One side's trajectory as it is recorded, cut into chunks of [`TRAJECTORY_CHUNK_STEPS`].
///
/// Scripted players are deterministic, so their log-probabilities and values are 0; the reward
/// is the sparse point signal (+1 when the side wins a point, -1 when it loses one, on the step
/// the point ends; `done` marks that step). Shaped rewards are the learner's to compute.
#[derive(Debug)]
struct Recorder {
    side: usize,
    player_id: String,
    version: u32,
    obs_dim: usize,
    act_dim: usize,
    chunk: v1::TrajectoryChunk,
    chunks: Vec<v1::TrajectoryChunk>,
    scratch: Vec<f32>,
}

impl Recorder {
    fn new(match_id: &str, side: usize, s: &v1::MatchSide, n_joints: usize) -> Self {
        let obs_dim = arena::Observation::flat_len(n_joints);
        let act_dim = n_joints + 3;
        Self {
            side,
            player_id: s.player_id.clone(),
            version: s.version,
            obs_dim,
            act_dim,
            chunk: v1::TrajectoryChunk {
                match_id: match_id.to_string(),
                player_id: s.player_id.clone(),
                version: s.version,
                obs_dim: obs_dim as u32,
                act_dim: act_dim as u32,
                ..Default::default()
            },
            chunks: vec![],
            scratch: vec![0.0; obs_dim],
        }
    }

    fn record(&mut self, obs: &arena::Observation, act: &arena::Action, reward: f32, done: bool) {
        obs.write_flat(&mut self.scratch);
        let c = &mut self.chunk;
        c.observations.extend_from_slice(&self.scratch);
        c.actions.extend_from_slice(&act.joint_targets);
        c.actions.extend_from_slice(&act.base_target);
        c.log_probs.push(0.0);
        c.rewards.push(reward);
        c.dones.push(done);
        c.values.push(0.0);
        if c.log_probs.len() >= TRAJECTORY_CHUNK_STEPS {
            self.flush();
        }
    }

    fn flush(&mut self) {
        if self.chunk.log_probs.is_empty() {
            return;
        }
        let next = v1::TrajectoryChunk {
            match_id: self.chunk.match_id.clone(),
            player_id: self.player_id.clone(),
            version: self.version,
            obs_dim: self.obs_dim as u32,
            act_dim: self.act_dim as u32,
            ..Default::default()
        };
        self.chunks.push(std::mem::replace(&mut self.chunk, next));
    }
}

/// The arena config a leased spec carries, checked against its hash.
pub fn config_of(spec: &v1::MatchSpec) -> Result<ArenaConfig, PlayError> {
    let cfg = if spec.arena_config_toml.trim().is_empty() {
        ArenaConfig::default()
    } else {
        ArenaConfig::from_toml(&spec.arena_config_toml)?
    };
    if !spec.config_hash.is_empty() && spec.config_hash != cfg.hash() {
        return Err(PlayError::Spec(format!(
            "config hash {} does not match the config's {}",
            spec.config_hash,
            cfg.hash()
        )));
    }
    Ok(cfg)
}

/// Plays a leased match to its end.
pub fn play_match(spec: &v1::MatchSpec) -> Result<MatchOutcome, PlayError> {
    play_match_recorded(spec).map(|(o, _)| o)
}

/// Plays a leased match to its end, recording the trajectories of the sides whose players
/// `spec.trajectory_player_ids` names.
pub fn play_match_recorded(
    spec: &v1::MatchSpec,
) -> Result<(MatchOutcome, Vec<v1::TrajectoryChunk>), PlayError> {
    play_match_recorded_in(
        spec,
        &checkpoints::CheckpointCache::new(checkpoints::CheckpointCache::default_dir()),
    )
}

/// [`play_match_recorded`] with policies from `cache`.
pub fn play_match_recorded_in(
    spec: &v1::MatchSpec,
    cache: &checkpoints::CheckpointCache,
) -> Result<(MatchOutcome, Vec<v1::TrajectoryChunk>), PlayError> {
    let cfg = config_of(spec)?;
    if spec.sides.len() != 2 {
        return Err(PlayError::Spec(format!(
            "{} sides, expected 2",
            spec.sides.len()
        )));
    }
    let mut arena = Arena::new(cfg.clone(), spec.seed)?;
    let robot = arena.robot().clone();
    let build = |i: usize| {
        player_spec_in(spec.sides[i].kind.as_ref(), cache)?
            .build(&robot, &cfg, spec.seed.wrapping_mul(2) + i as u64)
            .map_err(|e| PlayError::Spec(e.to_string()))
    };
    let mut players = [build(0)?, build(1)?];
    let mut recorders: Vec<Recorder> = spec
        .sides
        .iter()
        .enumerate()
        .filter(|(_, s)| spec.trajectory_player_ids.contains(&s.player_id))
        .map(|(i, s)| Recorder::new(&spec.match_id, i, s, robot.num_joints()))
        .collect();
    let mut hasher = Sha256::new();
    let (mut rallies, mut lets) = (0u32, 0u32);
    let (mut contacts, mut valid) = ([0u32; 2], [0u32; 2]);
    while !arena.output().done {
        if arena.time_s() > MATCH_SIM_S_MAX {
            return Err(PlayError::TooLong(MATCH_SIM_S_MAX));
        }
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        let obs = if recorders.is_empty() {
            None
        } else {
            Some([o.obs[0].clone(), o.obs[1].clone()])
        };
        let out = arena.step(&a)?;
        for e in &out.events {
            hasher.update(serde_json::to_string(e).unwrap_or_default().as_bytes());
            match e.kind {
                EventKind::Contact { player, .. } => contacts[player.index()] += 1,
                EventKind::ValidReturn { player } => valid[player.index()] += 1,
                _ => {}
            }
        }
        let mut point: Option<usize> = None;
        for r in &out.rallies {
            rallies += 1;
            match r.result {
                RallyResult::Let { .. } => lets += 1,
                RallyResult::Point { winner, .. } => point = Some(winner.index()),
            }
        }
        if let Some(obs) = obs {
            for rec in &mut recorders {
                let (reward, done) = match point {
                    Some(w) if w == rec.side => (1.0, true),
                    Some(_) => (-1.0, true),
                    None => (0.0, false),
                };
                rec.record(&obs[rec.side], &a[rec.side], reward, done);
            }
        }
    }
    let mut chunks = Vec::new();
    for mut rec in recorders {
        rec.flush();
        chunks.append(&mut rec.chunks);
    }
    let score = arena.output().score;
    let winner = match score.winner {
        Some(arena::Side::A) => 0,
        Some(arena::Side::B) => 1,
        None => return Err(PlayError::Spec("the match ended without a winner".into())),
    };
    let outcome = MatchOutcome {
        score: score.total_points,
        winner,
        events: v1::EventsSummary {
            rallies,
            lets,
            contacts: contacts.to_vec(),
            valid_returns: valid.to_vec(),
            events_sha256: hex(&hasher.finalize()),
        },
        sim_duration_s: arena.time_s(),
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: cfg.hash(),
    };
    Ok((outcome, chunks))
}

#[cfg(test)]
mod tests {
    use super::*;
    use arena::config::MatchFormat;

    fn kind(k: Kind) -> Option<v1::PlayerKind> {
        Some(v1::PlayerKind { kind: Some(k) })
    }

    fn spec(a: Kind, b: Kind, seed: u64) -> v1::MatchSpec {
        let mut cfg = ArenaConfig::default();
        cfg.rules.format = MatchFormat::FirstTo { points: 5 };
        v1::MatchSpec {
            match_id: "m".into(),
            sides: vec![
                v1::MatchSide {
                    player_id: "a".into(),
                    version: 1,
                    kind: kind(a),
                },
                v1::MatchSide {
                    player_id: "b".into(),
                    version: 1,
                    kind: kind(b),
                },
            ],
            seed,
            config_hash: cfg.hash(),
            arena_config_toml: toml_of(&cfg),
            ..Default::default()
        }
    }

    fn toml_of(cfg: &ArenaConfig) -> String {
        toml::to_string(cfg).unwrap()
    }

    #[test]
    fn planner_beats_idle_and_replays_identically() {
        let s = spec(
            Kind::Planner(v1::PlannerParams { skill_noise: 0.0 }),
            Kind::Idle(v1::Empty {}),
            4,
        );
        let first = play_match(&s).unwrap();
        assert_eq!(first.winner, 0, "{first:?}");
        assert_eq!(first.score[0], 5);
        let again = play_match(&s).unwrap();
        assert_eq!(first, again, "same spec, same events hash");
    }

    #[test]
    fn trajectories_are_recorded_for_the_sides_asked_for() {
        let mut s = spec(
            Kind::Planner(v1::PlannerParams { skill_noise: 0.0 }),
            Kind::Idle(v1::Empty {}),
            6,
        );
        let (plain, none) = play_match_recorded(&s).unwrap();
        assert!(none.is_empty());
        s.trajectory_player_ids = vec!["b".into()];
        let (outcome, chunks) = play_match_recorded(&s).unwrap();
        assert_eq!(outcome, plain, "recording changes nothing in the match");
        assert!(chunks.iter().all(|c| c.player_id == "b" && c.version == 1));
        let steps: usize = chunks.iter().map(|c| c.log_probs.len()).sum();
        let c = &chunks[0];
        assert_eq!(c.observations.len(), c.log_probs.len() * c.obs_dim as usize);
        assert_eq!(c.actions.len(), c.log_probs.len() * c.act_dim as usize);
        // One done per point, and B (idle) loses every point it does not win.
        let dones: usize = chunks.iter().flat_map(|c| &c.dones).filter(|d| **d).count();
        let reward: f32 = chunks.iter().flat_map(|c| &c.rewards).sum();
        let [a, b] = outcome.score;
        assert_eq!(dones as u32, a + b);
        assert_eq!(reward, b as f32 - a as f32);
        assert!(steps > dones);
    }

    #[test]
    fn bad_specs_are_errors() {
        let mut s = spec(Kind::Idle(v1::Empty {}), Kind::Idle(v1::Empty {}), 1);
        s.config_hash = "deadbeef".into();
        assert!(matches!(play_match(&s), Err(PlayError::Spec(_))));
        let mut s = spec(Kind::Idle(v1::Empty {}), Kind::Idle(v1::Empty {}), 1);
        s.sides.pop();
        assert!(matches!(play_match(&s), Err(PlayError::Spec(_))));
        let mut s = spec(Kind::Idle(v1::Empty {}), Kind::Idle(v1::Empty {}), 1);
        s.arena_config_toml = "[physics]\ndt_s = -1.0".into();
        s.config_hash.clear();
        assert!(matches!(play_match(&s), Err(PlayError::Arena(_))));
    }
}
