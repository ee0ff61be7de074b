//! The ball history the online ball predictor reads, and its sizes.

use arena::Observation;

/// Ball positions in the predictor's history (PHYSICS.md: a history of 5 ball observations).
pub const BALL_HISTORY: usize = 5;
/// Input features of the ball predictor: the latest position and its differences to the
/// `BALL_HISTORY - 1` earlier ones (m, own frame).
pub const PREDICTOR_IN: usize = 3 * BALL_HISTORY;
/// Control steps ahead the predictor looks (10 steps, 0.2 s at 50 Hz: about the time from the
/// bounce on the receiver's half to the strike; chosen).
pub const PREDICT_HORIZON_STEPS: usize = 10;

/// The last [`BALL_HISTORY`] ball positions a player saw during the live rally, one per control
/// step; cleared when the ball is out of play or not yet seen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BallHistory {
    pos: std::collections::VecDeque<[f32; 3]>,
}

impl BallHistory {
    /// Records this step's observation.
    pub fn push(&mut self, obs: &Observation) {
        if !obs.in_play || !obs.ball.visible {
            self.pos.clear();
            return;
        }
        if self.pos.len() == BALL_HISTORY {
            self.pos.pop_front();
        }
        self.pos.push_back(obs.ball.pos);
    }

    /// The latest position, when the ball is in play and seen.
    pub fn latest(&self) -> Option<[f32; 3]> {
        self.pos.back().copied()
    }

    /// The predictor's input (zeros when nothing is seen; a short history repeats its oldest
    /// position).
    pub fn features(&self) -> [f32; PREDICTOR_IN] {
        let mut f = [0.0; PREDICTOR_IN];
        let Some(last) = self.latest() else { return f };
        f[..3].copy_from_slice(&last);
        let n = self.pos.len();
        for k in 1..BALL_HISTORY {
            let earlier = self.pos[n.saturating_sub(1 + k)];
            for i in 0..3 {
                f[3 * k + i] = last[i] - earlier[i];
            }
        }
        f
    }
}

/// The predicted future ball position (own frame) from a predictor output (a displacement):
/// the latest position plus the displacement, or zeros when the ball is not seen.
pub fn predicted_position(history: &BallHistory, displacement: &[f32]) -> [f32; 3] {
    match history.latest() {
        Some(p) => [0, 1, 2].map(|i| p[i] + displacement[i]),
        None => [0.0; 3],
    }
}
