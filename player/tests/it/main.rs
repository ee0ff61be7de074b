//! Black-box tests of the planner and striker against the arena.

mod calibration;
mod striker;
