//! Identifiers: each kind of id is its own type, so a match id cannot be passed where a player
//! id is expected. An id is opaque text (the league makes them; a user may name a player's id
//! in a request), printed and stored as that text: serde, `Display` and (feature `sqlx`) a
//! SQLite TEXT column.

use serde::{Deserialize, Serialize};

/// Defines an opaque text id: the newtype, construction from any text, the shared text impls
/// ([`text_newtype!`]), serde as the text, and (feature `sqlx`) SQLite TEXT encoding.
macro_rules! text_id {
    ($(#[$meta:meta])* $name:ident) => {
        $(#[$meta])*
        #[derive(
            Debug, Clone, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
        )]
        #[serde(transparent)]
        pub struct $name(String);

        impl $name {
            /// The id of this text.
            pub fn new(text: impl Into<String>) -> Self {
                Self(text.into())
            }

            /// Whether it is empty (a request that named none).
            pub fn is_empty(&self) -> bool {
                self.0.is_empty()
            }
        }

        text_newtype!($name);

        impl From<String> for $name {
            fn from(s: String) -> Self {
                Self(s)
            }
        }

        impl From<&str> for $name {
            fn from(s: &str) -> Self {
                Self(s.to_string())
            }
        }

        impl From<&String> for $name {
            fn from(s: &String) -> Self {
                Self(s.clone())
            }
        }

        sqlite_text!($name, |s: &str| Ok::<_, std::convert::Infallible>(Self::new(s)));
    };
}

text_id! {
    /// A league player's id (`players.player_id`; not its name, which a user may change).
    PlayerId
}

text_id! {
    /// A match's id (`matches.match_id`), also an evaluation job's or a promotion game's.
    MatchId
}

text_id! {
    /// A lease's id: one attempt of a worker at a match; a report names it, so a report of a
    /// lease that expired is told apart from the current one.
    LeaseId
}

text_id! {
    /// A worker's id, given at its registration.
    WorkerId
}

text_id! {
    /// An attached learner's id, given when it attaches to the player it trains.
    LearnerId
}

text_id! {
    /// An evaluation's id (`evaluations.evaluation_id`): one frozen version under one condition.
    EvaluationId
}

text_id! {
    /// A promotion test's id (`promotions.promotion_id`): a candidate version against the
    /// incumbent.
    PromotionId
}

/// One version of one player: what a side of a match plays, what a rating belongs to.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct PlayerVersion {
    /// The player.
    pub player: PlayerId,
    /// Its version (from 1).
    pub version: u32,
}

impl PlayerVersion {
    /// Version `version` of `player`.
    pub fn new(player: impl Into<PlayerId>, version: u32) -> Self {
        Self {
            player: player.into(),
            version,
        }
    }
}

impl std::fmt::Display for PlayerVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} v{}", self.player, self.version)
    }
}

/// Longest evaluation condition name (bytes).
pub const CONDITION_NAME_BYTES_MAX: usize = 64;

/// A condition's name that is not 1 to [`CONDITION_NAME_BYTES_MAX`] ASCII letters, digits,
/// '-' or '_'.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("condition name {0:?}: 1-{CONDITION_NAME_BYTES_MAX} letters, digits, '-' or '_'")]
pub struct BadConditionName(pub String);

/// An evaluation condition's name (`original`, `narrowed`, or one a conditions file adds):
/// conditions are data, so the set is open, but every name is 1 to
/// [`CONDITION_NAME_BYTES_MAX`] ASCII letters, digits, '-' or '_', checked wherever one is made
/// (parsed, deserialised, read from the database).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct ConditionName(String);

text_newtype!(ConditionName);

impl Default for ConditionName {
    /// `original`: the arena config's own serves (the built-in condition every tool defaults
    /// to).
    fn default() -> Self {
        Self("original".to_string())
    }
}

impl std::str::FromStr for ConditionName {
    type Err = BadConditionName;
    fn from_str(s: &str) -> Result<Self, BadConditionName> {
        let ok = !s.is_empty()
            && s.len() <= CONDITION_NAME_BYTES_MAX
            && s.bytes()
                .all(|c| c.is_ascii_alphanumeric() || c == b'-' || c == b'_');
        if ok {
            Ok(Self(s.to_string()))
        } else {
            Err(BadConditionName(s.to_string()))
        }
    }
}

impl TryFrom<String> for ConditionName {
    type Error = BadConditionName;
    fn try_from(s: String) -> Result<Self, BadConditionName> {
        s.parse()
    }
}

sqlite_text!(
    ConditionName,
    <ConditionName as std::str::FromStr>::from_str
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_id_is_its_text_in_every_form() {
        let id = PlayerId::new("p-1");
        assert_eq!(id.as_str(), "p-1");
        assert_eq!(id, "p-1");
        assert_eq!(id.to_string(), "p-1");
        assert_eq!(serde_json::to_string(&id).unwrap(), "\"p-1\"");
        assert_eq!(serde_json::from_str::<PlayerId>("\"p-1\"").unwrap(), id);
        let pv = PlayerVersion::new("p-1", 3);
        assert_eq!(pv.to_string(), "p-1 v3");
        assert_eq!(
            serde_json::to_string(&pv).unwrap(),
            r#"{"player":"p-1","version":3}"#
        );
    }

    #[test]
    fn a_condition_name_is_checked_wherever_one_is_made() {
        let n: ConditionName = "narrowed-2".parse().unwrap();
        assert_eq!(n, *"narrowed-2");
        assert_eq!(serde_json::to_string(&n).unwrap(), "\"narrowed-2\"");
        let long = "x".repeat(CONDITION_NAME_BYTES_MAX + 1);
        for bad in ["", "two words", "naïve", "a/b", long.as_str()] {
            assert!(bad.parse::<ConditionName>().is_err(), "{bad:?}");
            let json = serde_json::to_string(bad).unwrap();
            assert!(
                serde_json::from_str::<ConditionName>(&json).is_err(),
                "{bad:?}"
            );
        }
        assert_eq!(
            "a b".parse::<ConditionName>().unwrap_err().to_string(),
            "condition name \"a b\": 1-64 letters, digits, '-' or '_'"
        );
    }
}
