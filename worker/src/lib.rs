//! League workers: processes on any machine that lease matches, play them on the arena and
//! report results.
//!
//! - [`play_match`] turns a leased match spec into a result through the one player factory
//!   (`player::PlayerSpec`), with the event stream's hash so the league can replay and check it.
//! - [`client`] is the leasing loop: register, lease as many matches as slots, play them in
//!   parallel, heartbeat, report, reconnect with backoff, stop cleanly. Trajectory upload and the
//!   checkpoint cache come with neural players.

pub mod client;

use arena::{Arena, ArenaConfig, EventKind, RallyResult};
use player::PlayerSpec;
use proto::v1::{self, player_kind::Kind};
use sha2::{Digest, Sha256};
use thiserror::Error;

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

/// The player spec of a protobuf player kind (checkpoint players arrive with the learner).
pub fn player_spec(kind: Option<&v1::PlayerKind>) -> Result<PlayerSpec, PlayError> {
    match kind.and_then(|k| k.kind.as_ref()) {
        Some(Kind::Idle(_)) => Ok(PlayerSpec::Idle),
        Some(Kind::Tracker(_)) => Ok(PlayerSpec::Tracker),
        Some(Kind::Planner(p)) => {
            PlayerSpec::planner(p.skill_noise).map_err(|e| PlayError::Spec(e.to_string()))
        }
        Some(Kind::Policy(_)) => Err(PlayError::Spec("policy players are not built yet".into())),
        None => Err(PlayError::Spec("a side has no player kind".into())),
    }
}

/// Plays a leased match to its end.
pub fn play_match(spec: &v1::MatchSpec) -> Result<MatchOutcome, PlayError> {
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
    if spec.sides.len() != 2 {
        return Err(PlayError::Spec(format!(
            "{} sides, expected 2",
            spec.sides.len()
        )));
    }
    let mut arena = Arena::new(cfg.clone(), spec.seed)?;
    let robot = arena.robot().clone();
    let mut players = [
        player_spec(spec.sides[0].kind.as_ref())?.build(&robot, &cfg, spec.seed.wrapping_mul(2)),
        player_spec(spec.sides[1].kind.as_ref())?.build(
            &robot,
            &cfg,
            spec.seed.wrapping_mul(2) + 1,
        ),
    ];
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
        let out = arena.step(&a)?;
        for e in &out.events {
            hasher.update(serde_json::to_string(e).unwrap_or_default().as_bytes());
            match e.kind {
                EventKind::Contact { player, .. } => contacts[player.index()] += 1,
                EventKind::ValidReturn { player } => valid[player.index()] += 1,
                _ => {}
            }
        }
        for r in &out.rallies {
            rallies += 1;
            if matches!(r.result, RallyResult::Let { .. }) {
                lets += 1;
            }
        }
    }
    let score = arena.output().score;
    let winner = match score.winner {
        Some(arena::Side::A) => 0,
        Some(arena::Side::B) => 1,
        None => return Err(PlayError::Spec("the match ended without a winner".into())),
    };
    Ok(MatchOutcome {
        score: score.total_points,
        winner,
        events: v1::EventsSummary {
            rallies,
            lets,
            contacts: contacts.to_vec(),
            valid_returns: valid.to_vec(),
            events_sha256: hasher
                .finalize()
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect(),
        },
        sim_duration_s: arena.time_s(),
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: cfg.hash(),
    })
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
