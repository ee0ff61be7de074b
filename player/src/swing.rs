//! Reference swings: joint-space offsets over normalised swing time, read from JSON files so
//! motion retargeted from human video can replace the built-in, hand-designed ones without code
//! changes. The format is documented in `player/swings/forehand.json` (its `format` field).

use serde::Deserialize;

use crate::error::PlayerError;

/// A reference swing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Swing {
    /// Name.
    pub name: String,
    /// Where it comes from (hand-designed, retargeted from ..).
    pub source: String,
    /// What the fields mean.
    #[serde(default)]
    pub format: String,
    /// Duration of the whole swing (s).
    pub duration_s: f64,
    /// Normalised time of the contact.
    pub contact_phase: f64,
    /// Joint names the offsets apply to.
    pub joints: Vec<String>,
    /// Normalised times of the rows, increasing from 0 to 1.
    pub phase: Vec<f64>,
    /// Offsets (rad), one row per phase, one column per joint.
    pub offsets_rad: Vec<Vec<f64>>,
}

const FOREHAND: &str = include_str!("../swings/forehand.json");
const BACKHAND: &str = include_str!("../swings/backhand.json");

impl Swing {
    /// Parses and validates a swing file's text.
    pub fn from_json(text: &str) -> Result<Self, PlayerError> {
        let s: Swing =
            serde_json::from_str(text).map_err(|e| PlayerError::Config(format!("swing: {e}")))?;
        let ok_phase = s.phase.len() >= 2
            && s.phase.windows(2).all(|w| w[0] < w[1])
            && s.phase[0] == 0.0
            && *s.phase.last().unwrap_or(&0.0) == 1.0;
        if !ok_phase {
            return Err(PlayerError::Config(format!(
                "swing {}: phase must rise from 0 to 1",
                s.name
            )));
        }
        if s.offsets_rad.len() != s.phase.len()
            || s.offsets_rad.iter().any(|r| r.len() != s.joints.len())
        {
            return Err(PlayerError::Config(format!(
                "swing {}: offsets must be phase x joints",
                s.name
            )));
        }
        if !(s.duration_s > 0.0 && (0.0..=1.0).contains(&s.contact_phase)) {
            return Err(PlayerError::Config(format!(
                "swing {}: bad duration or contact phase",
                s.name
            )));
        }
        if s.offsets_rad.iter().flatten().any(|x| !x.is_finite()) {
            return Err(PlayerError::Config(format!(
                "swing {}: non-finite offset",
                s.name
            )));
        }
        Ok(s)
    }

    /// The built-in forehand.
    pub fn forehand() -> Self {
        Self::from_json(FOREHAND).expect("built-in forehand parses")
    }
    /// The built-in backhand.
    pub fn backhand() -> Self {
        Self::from_json(BACKHAND).expect("built-in backhand parses")
    }

    /// Offsets at normalised time `s` (clamped to [0, 1]), one per joint of `joints`.
    pub fn offsets_at(&self, s: f64, out: &mut [f64]) {
        let s = s.clamp(0.0, 1.0);
        let i = self
            .phase
            .windows(2)
            .position(|w| s <= w[1])
            .unwrap_or(self.phase.len() - 2);
        let a = (s - self.phase[i]) / (self.phase[i + 1] - self.phase[i]);
        for (j, o) in out.iter_mut().enumerate().take(self.joints.len()) {
            *o = self.offsets_rad[i][j] * (1.0 - a) + self.offsets_rad[i + 1][j] * a;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_parse_and_are_zero_at_contact() {
        for s in [Swing::forehand(), Swing::backhand()] {
            let mut o = vec![1.0; s.joints.len()];
            s.offsets_at(s.contact_phase, &mut o);
            assert!(o.iter().all(|x| x.abs() < 1e-12), "{}: {o:?}", s.name);
        }
        assert!(Swing::from_json("{").is_err());
    }
}
