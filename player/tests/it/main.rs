//! Black-box tests of the planner, the striker and the whole-body controller against the arena.

mod calibration;
mod striker;
mod wbc;
