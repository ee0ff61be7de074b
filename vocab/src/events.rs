//! What a match's event stream came to, as the league stores and lists it, and what the
//! rallies a player received came to, as the learner logs them.

use serde::{Deserialize, Serialize};

/// A match's events summary (`matches.events_json`): written from a worker's report and read
/// back by the same struct, so a damaged column is an error, not zeros. Fields missing from a
/// stored summary read as 0 or empty (a summary written before a field existed); fields it
/// does not know are ignored (one written by a newer league).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct EventsSummary {
    /// Rallies played.
    pub rallies: u32,
    /// Lets.
    pub lets: u32,
    /// Paddle contacts per side (A, B).
    pub contacts: Vec<u32>,
    /// Valid returns per side (A, B).
    pub valid_returns: Vec<u32>,
    /// Falls per side (A, B): floating-base matches; empty in a summary stored before falls
    /// were counted.
    pub falls: Vec<u32>,
}

impl EventsSummary {
    /// Its JSON, as stored.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a struct of integers serialises")
    }

    /// The summary stored as `json`.
    pub fn from_json(json: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(json)
    }
}

/// What happened in the rallies a player received (non-let serves to it), counted over steps
/// or rollouts; each rally counts once, at the step it ends (the player crate's
/// `StepSignals::received`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReceivedCounts {
    /// Received rallies that ended.
    pub serves: u64,
    /// Of those, the ones with a contact of this player.
    pub contacts: u64,
    /// Of those, the ones with a valid return of this player.
    pub valid_returns: u64,
    /// Of those, the ones whose closest blade approach was within the contact tau.
    pub hits_at_tau: u64,
}

impl std::ops::AddAssign for ReceivedCounts {
    fn add_assign(&mut self, o: Self) {
        self.serves += o.serves;
        self.contacts += o.contacts;
        self.valid_returns += o.valid_returns;
        self.hits_at_tau += o.hits_at_tau;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_reads_back_and_a_damaged_one_is_refused() {
        let s = EventsSummary {
            rallies: 3,
            lets: 1,
            contacts: vec![4, 2],
            valid_returns: vec![2, 1],
            falls: vec![1, 0],
        };
        assert_eq!(EventsSummary::from_json(&s.to_json()).unwrap(), s);
        assert_eq!(
            EventsSummary::from_json("{}").unwrap(),
            EventsSummary::default()
        );
        assert!(EventsSummary::from_json("{\"rallies\":-1}").is_err());
        assert!(EventsSummary::from_json("{\"rallies\":\"3\"}").is_err());
        assert!(EventsSummary::from_json("\"3\"").is_err());
    }
}
