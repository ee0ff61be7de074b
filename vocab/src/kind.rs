//! What a league player is ([`PlayerKind`]) and a checkpoint's content hash ([`Sha256`]).
//!
//! One text form, parsed by `FromStr` and printed by `Display`:
//! `idle`, `tracker`, `planner`, `planner:NOISE` (skill noise >= 0, e.g. `planner:0.5`), either
//! planner with `+placed` (placed shots), and `policy:SHA256` (a checkpoint by its hash).
//!
//! One JSON form (serde), the league's stored `kind_json`:
//! `{"kind":"idle"}`, `{"kind":"planner","skill_noise":0.5}` (a centre planner omits `shots`),
//! `{"kind":"planner","shots":"placed","skill_noise":0.5}`,
//! `{"kind":"policy","checkpoint_sha256":"..."}`. A name outside the sets, a negative or
//! non-finite noise or a malformed hash is refused by both.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use sha2::Digest;
use thiserror::Error;

use crate::{ShotPolicy, UnknownName};

/// A SHA-256 as 64 lowercase hex digits (a checkpoint's content address).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Sha256(String);

text_newtype!(Sha256);

impl Sha256 {
    /// Hex digits of a SHA-256.
    pub const HEX_LEN: usize = 64;

    /// The hash of `bytes`.
    pub fn of(bytes: &[u8]) -> Self {
        Self(hex(&sha2::Sha256::digest(bytes)))
    }

    /// The first 12 hex digits, for tables and logs.
    pub fn short(&self) -> &str {
        &self.0[..12]
    }

    /// Whether `s` is 64 lowercase hex digits.
    pub fn is_hex(s: &str) -> bool {
        s.len() == Self::HEX_LEN && s.bytes().all(|c| matches!(c, b'0'..=b'9' | b'a'..=b'f'))
    }
}

/// Lowercase hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    use fmt::Write;
    bytes
        .iter()
        .fold(String::with_capacity(2 * bytes.len()), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
}

sqlite_text!(Sha256, <Sha256 as FromStr>::from_str);

impl FromStr for Sha256 {
    type Err = KindError;
    fn from_str(s: &str) -> Result<Self, KindError> {
        if Self::is_hex(s) {
            Ok(Self(s.to_string()))
        } else {
            Err(KindError::Sha256(s.to_string()))
        }
    }
}

impl TryFrom<String> for Sha256 {
    type Error = KindError;
    fn try_from(s: String) -> Result<Self, KindError> {
        if Self::is_hex(&s) {
            Ok(Self(s))
        } else {
            Err(KindError::Sha256(s))
        }
    }
}

/// What a league player is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlayerKind {
    /// Holds the stance.
    Idle,
    /// Follows the ball with its paddle.
    Tracker,
    /// HITTER's planner with the scripted striker.
    Planner {
        /// Where its returns land (centre, the default, is omitted from the JSON).
        #[serde(default, skip_serializing_if = "ShotPolicy::is_centre")]
        shots: ShotPolicy,
        /// Skill noise (>= 0; 0 is the rating anchor).
        #[serde(default, deserialize_with = "skill_noise")]
        skill_noise: f64,
    },
    /// A learned policy: a checkpoint by its content hash.
    Policy {
        /// SHA-256 of the checkpoint's bytes.
        checkpoint_sha256: Sha256,
    },
}

/// Why a player kind was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KindError {
    /// Not one of idle, tracker, planner, policy.
    #[error("unknown player kind '{0}' (idle, tracker, planner[:NOISE][+placed], policy:SHA256)")]
    Unknown(String),
    /// A skill noise that is not a number >= 0.
    #[error("planner skill noise must be a number >= 0, got '{0}'")]
    SkillNoise(String),
    /// A shot policy on a kind that has none, or an unknown one.
    #[error("{0}")]
    Shots(String),
    /// A message without a kind.
    #[error("player kind is required")]
    Missing,
    /// A shot policy number outside the API's enum.
    #[error("unknown planner shot policy {0}")]
    ShotNumber(i32),
    /// A checkpoint hash that is not 64 lowercase hex digits.
    #[error("checkpoint_sha256 must be 64 lowercase hex digits, got '{0}'")]
    Sha256(String),
}

impl From<UnknownName> for KindError {
    fn from(e: UnknownName) -> Self {
        Self::Shots(e.to_string())
    }
}

fn skill_noise<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let x = f64::deserialize(d)?;
    PlayerKind::check_noise(x).map_err(serde::de::Error::custom)
}

impl PlayerKind {
    /// The planner with skill noise `skill_noise` (refused unless finite and >= 0) and shot
    /// policy `shots`.
    pub fn planner(skill_noise: f64, shots: ShotPolicy) -> Result<Self, KindError> {
        Ok(Self::Planner {
            shots,
            skill_noise: Self::check_noise(skill_noise)?,
        })
    }

    fn check_noise(x: f64) -> Result<f64, KindError> {
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(KindError::SkillNoise(x.to_string()))
        }
    }

    /// The stored JSON (keys sorted, as the league has always written them).
    pub fn to_json(&self) -> String {
        // Through a Value, whose map is sorted: `kind` is not always the first key.
        serde_json::to_value(self)
            .map(|v| v.to_string())
            .unwrap_or_default()
    }

    /// Reads the stored JSON.
    pub fn from_json(s: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(s)
    }

    /// The text form with a policy's hash cut to 12 digits, for tables and logs.
    pub fn short(&self) -> String {
        match self {
            Self::Policy { checkpoint_sha256 } => format!("policy:{}", checkpoint_sha256.short()),
            other => other.to_string(),
        }
    }
}

impl fmt::Display for PlayerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Idle => f.write_str("idle"),
            Self::Tracker => f.write_str("tracker"),
            Self::Planner { shots, skill_noise } => {
                f.write_str("planner")?;
                if *skill_noise != 0.0 {
                    write!(f, ":{skill_noise}")?;
                }
                if !shots.is_centre() {
                    write!(f, "+{shots}")?;
                }
                Ok(())
            }
            Self::Policy { checkpoint_sha256 } => write!(f, "policy:{checkpoint_sha256}"),
        }
    }
}

impl FromStr for PlayerKind {
    type Err = KindError;
    fn from_str(s: &str) -> Result<Self, KindError> {
        if let Some(sha) = s.strip_prefix("policy:") {
            return Ok(Self::Policy {
                checkpoint_sha256: sha.parse()?,
            });
        }
        let (base, shots) = match s.split_once('+') {
            Some((base, shots)) => (base, Some(shots.parse::<ShotPolicy>()?)),
            None => (s, None),
        };
        let (name, noise) = match base.split_once(':') {
            Some((name, noise)) => (name, Some(noise)),
            None => (base, None),
        };
        match (name, noise, shots) {
            ("idle", None, None) => Ok(Self::Idle),
            ("tracker", None, None) => Ok(Self::Tracker),
            ("idle" | "tracker", None, Some(_)) => {
                Err(KindError::Shots(format!("'{name}' takes no shot policy")))
            }
            ("planner", noise, shots) => {
                let x = match noise {
                    None => 0.0,
                    Some(t) => t
                        .parse::<f64>()
                        .map_err(|_| KindError::SkillNoise(t.to_string()))?,
                };
                Self::planner(x, shots.unwrap_or_default())
            }
            _ => Err(KindError::Unknown(s.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHA: &str = "a1dead4d3881d7fe939ee7481554fcd004d63243d89f207404b967d0eb1e8ed8";

    #[test]
    fn kinds_print_and_parse_back_in_text_and_json() {
        let policy = format!("policy:{SHA}");
        for s in [
            "idle",
            "tracker",
            "planner",
            "planner:0.5",
            "planner+placed",
            "planner:0.5+placed",
            policy.as_str(),
        ] {
            let k: PlayerKind = s.parse().unwrap();
            assert_eq!(k.to_string(), s);
            assert_eq!(PlayerKind::from_json(&k.to_json()).unwrap(), k);
        }
        for bad in [
            "",
            "robot",
            "planner:x",
            "planner:-1",
            "planner:nan",
            "planner:inf",
            "idle:1",
            "idle+placed",
            "planner+wild",
            "planner:0.5+",
            "policy:abc",
            "policy:A1DEAD4D3881D7FE939EE7481554FCD004D63243D89F207404B967D0EB1E8ED8",
        ] {
            assert!(bad.parse::<PlayerKind>().is_err(), "{bad}");
        }
        assert_eq!(
            "policy:1234".parse::<PlayerKind>().unwrap_err().to_string(),
            "checkpoint_sha256 must be 64 lowercase hex digits, got '1234'"
        );
    }

    #[test]
    fn the_stored_json_is_the_leagues() {
        let json = |s: &str| s.parse::<PlayerKind>().unwrap().to_json();
        assert_eq!(json("idle"), r#"{"kind":"idle"}"#);
        assert_eq!(json("planner"), r#"{"kind":"planner","skill_noise":0.0}"#);
        assert_eq!(
            json("planner:1+placed"),
            r#"{"kind":"planner","shots":"placed","skill_noise":1.0}"#
        );
        assert_eq!(
            json(&format!("policy:{SHA}")),
            format!(r#"{{"checkpoint_sha256":"{SHA}","kind":"policy"}}"#)
        );
        // Rows written before shot policies (or noise) existed still read.
        let old = PlayerKind::from_json(r#"{"kind":"planner"}"#).unwrap();
        assert_eq!(old, PlayerKind::planner(0.0, ShotPolicy::Centre).unwrap());
        for bad in [
            r#"{"kind":"planner","skill_noise":-1.0}"#,
            r#"{"kind":"planner","shots":"wild"}"#,
            r#"{"kind":"policy","checkpoint_sha256":"zz"}"#,
            r#"{"kind":"robot"}"#,
            r#"{"kind":"planner","skill_noise":0.5,"extra":1}"#,
        ] {
            assert!(PlayerKind::from_json(bad).is_err(), "{bad}");
        }
        assert_eq!(Sha256::of(b"").as_str().len(), Sha256::HEX_LEN);
        assert_eq!(
            Sha256::of(b"abc").as_str(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
