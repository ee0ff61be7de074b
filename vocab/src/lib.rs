//! The project's vocabulary: every closed set of names that crosses a crate, a file or the
//! database, as a type. Each has one parser ([`std::str::FromStr`], refusing an unknown name
//! with [`UnknownName`]) and one printer (`as_str`, `Display`, serde), so adding a member is a
//! compile error wherever a `match` must handle it. With the `sqlx` feature each is a SQLite
//! TEXT column: a stored name outside the set is a decoding error, never a silent default.
//!
//! - [`PlayerRole`]: what a league player is for (matchmaking, ratings, promotion).
//! - [`MatchStatus`]: where a match is in its life.
//! - [`EvaluationStatus`]: where an evaluation is (derived from its jobs).
//! - [`PromotionStatus`]: where a promotion test is, and how it ended.
//! - [`PolicyFamily`]: what a learned policy's network drives.
//! - [`FlatPose`]: the pose a flat policy's actions are offsets from.
//! - [`ShotPolicy`]: how a planner picks where its returns land.
//!
//! And the values built from them: [`Sha256`], a checkpoint's content hash, and
//! [`PlayerKind`], what a league player is, with one text form (`planner:0.5+placed`) and one
//! JSON form (what the league stores).
//!
//! The ids: [`PlayerId`], [`MatchId`], [`LeaseId`], [`WorkerId`], [`LearnerId`],
//! [`EvaluationId`], [`PromotionId`], one type each, and
//! [`PlayerVersion`], one version of one player; [`ConditionName`], an evaluation condition's
//! checked name; [`EventsSummary`], what a match's events came to; and [`ReceivedCounts`],
//! what the rallies a player received came to.

/// SQLite TEXT encoding and decoding (feature `sqlx`) of a type with `as_str(&self) -> &str`:
/// `$decode` turns the stored text back into the type, and its error is a decoding error (a
/// stored value outside the type is never read as a default).
macro_rules! sqlite_text {
    ($name:ty, $decode:expr) => {
        #[cfg(feature = "sqlx")]
        impl sqlx::Type<sqlx::Sqlite> for $name {
            fn type_info() -> sqlx::sqlite::SqliteTypeInfo {
                <str as sqlx::Type<sqlx::Sqlite>>::type_info()
            }
            fn compatible(ty: &sqlx::sqlite::SqliteTypeInfo) -> bool {
                <str as sqlx::Type<sqlx::Sqlite>>::compatible(ty)
            }
        }

        #[cfg(feature = "sqlx")]
        impl<'q> sqlx::Encode<'q, sqlx::Sqlite> for $name {
            fn encode_by_ref(
                &self,
                buf: &mut Vec<sqlx::sqlite::SqliteArgumentValue<'q>>,
            ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
                <String as sqlx::Encode<'q, sqlx::Sqlite>>::encode(self.as_str().to_owned(), buf)
            }
        }

        #[cfg(feature = "sqlx")]
        impl<'r> sqlx::Decode<'r, sqlx::Sqlite> for $name {
            fn decode(
                value: sqlx::sqlite::SqliteValueRef<'r>,
            ) -> Result<Self, sqlx::error::BoxDynError> {
                let s = <&str as sqlx::Decode<'r, sqlx::Sqlite>>::decode(value)?;
                Ok($decode(s)?)
            }
        }
    };
}

/// The impls every text newtype `$name(String)` shares, whatever checks its construction:
/// `as_str`, `into_string`, `Display`, `AsRef<str>`, `Borrow<str>` (a map keyed by it is
/// searched by text), comparison with `str`, and the text back out as `String`.
macro_rules! text_newtype {
    ($name:ident) => {
        impl $name {
            /// Its text.
            pub fn as_str(&self) -> &str {
                &self.0
            }

            /// Its text, owned.
            pub fn into_string(self) -> String {
                self.0
            }
        }

        impl From<$name> for String {
            fn from(v: $name) -> String {
                v.0
            }
        }

        impl AsRef<str> for $name {
            fn as_ref(&self) -> &str {
                &self.0
            }
        }

        impl std::borrow::Borrow<str> for $name {
            fn borrow(&self) -> &str {
                &self.0
            }
        }

        impl PartialEq<str> for $name {
            fn eq(&self, other: &str) -> bool {
                self.0 == other
            }
        }

        impl PartialEq<&str> for $name {
            fn eq(&self, other: &&str) -> bool {
                self.0 == *other
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(&self.0)
            }
        }
    };
}

mod events;
mod ids;
mod kind;

pub use events::{EventsSummary, ReceivedCounts};
pub use ids::{
    BadConditionName, CONDITION_NAME_BYTES_MAX, ConditionName, EvaluationId, LearnerId, LeaseId,
    MatchId, PlayerId, PlayerVersion, PromotionId, WorkerId,
};
pub use kind::{KindError, PlayerKind, Sha256, hex};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A name outside a closed set.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown {what} '{name}' (one of: {allowed})")]
pub struct UnknownName {
    /// The set ("player role", ...).
    pub what: &'static str,
    /// What was given.
    pub name: String,
    /// The members, comma-separated.
    pub allowed: String,
}

/// Defines a closed set of names: the enum, `ALL`, `as_str`, `FromStr`, `Display`, serde as
/// the name, and (feature `sqlx`) SQLite TEXT encoding and decoding.
macro_rules! closed_set {
    (
        $(#[$meta:meta])*
        $name:ident, $what:literal {
            $( $(#[$vmeta:meta])* $variant:ident = $text:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(try_from = "String", into = "&'static str")]
        pub enum $name {
            $( $(#[$vmeta])* $variant ),+
        }

        impl $name {
            /// Every member, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The member's name.
            pub const fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $text),+
                }
            }
        }

        impl std::str::FromStr for $name {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                match s {
                    $($text => Ok($name::$variant),)+
                    _ => Err(UnknownName {
                        what: $what,
                        name: s.to_string(),
                        allowed: [$($text),+].join(", "),
                    }),
                }
            }
        }

        impl TryFrom<String> for $name {
            type Error = UnknownName;
            fn try_from(s: String) -> Result<Self, UnknownName> {
                s.parse()
            }
        }

        impl From<$name> for &'static str {
            fn from(v: $name) -> &'static str {
                v.as_str()
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        sqlite_text!($name, <$name as std::str::FromStr>::from_str);
    };
}

closed_set! {
    /// What a league player is for.
    PlayerRole, "player role" {
        /// A focal player, matched by the main weighting (PFSP) and self-play share.
        Main = "main",
        /// A focal player, matched by the exploiter weighting and self-play share.
        Exploiter = "exploiter",
        /// The rating reference: its Elo does not move, the Bradley-Terry fit is pinned to
        /// it, and it is matched as a main player.
        Anchor = "anchor",
        /// An opponent only: never the focal player a match is chosen for.
        Frozen = "frozen",
    }
}

closed_set! {
    /// Where a match is in its life: queued, leased to a worker, or finished.
    MatchStatus, "match status" {
        /// Waiting for a lease.
        Pending = "pending",
        /// Leased to a worker.
        Leased = "leased",
        /// Finished with a stored result.
        Done = "done",
        /// Given up after its attempts.
        Failed = "failed",
    }
}

closed_set! {
    /// Where an evaluation is: it follows from its jobs (matches), so it is derived, never
    /// stored.
    EvaluationStatus, "evaluation status" {
        /// Jobs are still queued or playing.
        Running = "running",
        /// Every job finished.
        Done = "done",
        /// A job failed.
        Failed = "failed",
    }
}

closed_set! {
    /// Where a promotion test is, and how it ended.
    PromotionStatus, "promotion status" {
        /// Games are being played.
        Testing = "testing",
        /// The test accepted H1: the candidate became the current version.
        Promoted = "promoted",
        /// The test accepted H0.
        Rejected = "rejected",
        /// The pair budget ran out before a decision.
        Undecided = "undecided",
        /// A newer candidate's test replaced this one.
        Superseded = "superseded",
    }
}

closed_set! {
    /// What a learned policy's network drives: the shape of its input and output, and
    /// whether it plays through the scripted striker (the names; what each does is its
    /// `player::learned::Family`).
    PolicyFamily, "policy family" {
        /// Per-step residuals on the scripted striker's joint and carriage targets.
        Hierarchical = "hierarchical",
        /// One correction of the striker's strike per incoming ball.
        StrikeResidual = "strike-residual",
        /// Joint and carriage targets around the default pose from the observation alone.
        FlatReactive = "flat-reactive",
        /// The flat reactive input plus an online ball predictor's future ball position.
        FlatPredictive = "flat-predictive",
    }
}

closed_set! {
    /// The joint pose a flat policy's actions are offsets from (its zero action).
    #[derive(Default)]
    FlatPose, "flat pose" {
        /// The robot's default stance (TTRL's default pose; the blade faces up).
        #[default]
        Stance = "stance",
        /// A hitting pose: the stance's arm turned by IK so the blade faces the opponent,
        /// tilted up as the tracker and the planner hold it at contact.
        Upright = "upright",
    }
}

closed_set! {
    /// How a planner picks where its returns land.
    #[derive(Default)]
    ShotPolicy, "shot policy" {
        /// Every return to the plan's centre target over its net margin: the ball the
        /// opponent finds easiest, so the rally default.
        #[default]
        Centre = "centre",
        /// A landing point and arc drawn per incoming ball within the shot selection's
        /// ranges, drawn back toward the centre target the harder the incoming ball is.
        Placed = "placed",
    }
}

impl ShotPolicy {
    /// Whether this is the default, [`ShotPolicy::Centre`] (whose JSON and text omit it).
    pub fn is_centre(&self) -> bool {
        *self == Self::Centre
    }
}

impl PromotionStatus {
    /// Whether a running test may end with this status by its own decision (promoted,
    /// rejected or undecided; superseding is the store's doing).
    pub const fn is_decision(self) -> bool {
        matches!(self, Self::Promoted | Self::Rejected | Self::Undecided)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_member_prints_and_parses_back_and_strangers_are_refused() {
        for r in PlayerRole::ALL {
            assert_eq!(r.as_str().parse::<PlayerRole>(), Ok(*r));
            assert_eq!(serde_json::to_string(r).unwrap(), format!("\"{r}\""));
            assert_eq!(
                serde_json::from_str::<PlayerRole>(&format!("\"{r}\"")).unwrap(),
                *r
            );
        }
        for s in MatchStatus::ALL {
            assert_eq!(s.to_string().parse::<MatchStatus>(), Ok(*s));
        }
        for s in EvaluationStatus::ALL {
            assert_eq!(s.to_string().parse::<EvaluationStatus>(), Ok(*s));
        }
        for s in PromotionStatus::ALL {
            assert_eq!(s.to_string().parse::<PromotionStatus>(), Ok(*s));
        }
        let e = "boss".parse::<PlayerRole>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown player role 'boss' (one of: main, exploiter, anchor, frozen)"
        );
        assert!(serde_json::from_str::<MatchStatus>("\"Done\"").is_err());
        let decisions: Vec<_> = PromotionStatus::ALL
            .iter()
            .filter(|s| s.is_decision())
            .map(|s| s.as_str())
            .collect();
        assert_eq!(decisions, ["promoted", "rejected", "undecided"]);
    }
}
