//! The planner's own physical model of the ball and the table, in the player's own frame (x toward
//! the opponent, z up, origin at the carriage anchor on the floor).
//!
//! It reuses the arena's structural models ([`FlightModel`], [`BounceModel`]) with constants of its
//! own: defaults are the published values (PHYSICS.md), and `planner calibrate` fits them from
//! recorded trajectories. The planner never reads the arena's ground truth.

use arena::ball::{BounceModel, FlightModel, V3};
use arena::config::ArenaConfig;
use serde::{Deserialize, Serialize};

/// Physical constants the planner believes in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BallModelConfig {
    /// Gravity (m/s^2).
    pub gravity_mps2: f64,
    /// Quadratic drag (1/m; HITTER's flight model, PHYSICS.md: ~0.131).
    pub drag_per_m: f64,
    /// Magnus coefficient (HITTER neglects it; the default is PHYSICS.md's C_L-based 0.0056,
    /// applied to the spin the planner's own bounce model predicts, since spin is unobserved).
    pub magnus: f64,
    /// Table bounce vertical restitution (PHYSICS.md: 0.86-0.93; TTRL's predictor 0.9).
    pub bounce_restitution: f64,
    /// Table bounce friction (sets the horizontal retention, PHYSICS.md ~0.7-0.85).
    pub bounce_friction: f64,
    /// Paddle restitution along the face normal (PHYSICS.md: MPI CRR 0.78; the default 0.770 is
    /// what `planner calibrate --sim-s 600` fits from g1 arena contacts (arena `+physics.2`,
    /// see `docs/results/planner.md`), where the blade's friction also takes normal energy).
    pub paddle_restitution: f64,
    /// Share of the contact point's slip (the ball surface's velocity relative to the blade,
    /// centre velocity plus spin, along the face) that survives the contact; see
    /// `plan::rebound`. 1 is HITTER's frictionless model; grippy rubber brings a thin-shell
    /// ball to rolling, which keeps 1 - 1/(1 + m r^2/I) = 0.6 of it (I = 2/3 m r^2); the default
    /// 0.635 is what `planner calibrate --sim-s 600` fits from g1 arena contacts. With the
    /// spin in the slip, the model's outgoing velocity is 0.125 m/s (median) from the true one,
    /// against 0.306 m/s without it (g1, 2,780 contacts of planner-bench, 600 points).
    pub paddle_tangential_retention: f64,
    /// Ball radius (m).
    pub ball_radius_m: f64,
}

impl Default for BallModelConfig {
    fn default() -> Self {
        Self {
            gravity_mps2: 9.81,
            drag_per_m: 0.131,
            magnus: 0.0056,
            bounce_restitution: 0.9,
            bounce_friction: 0.2,
            paddle_restitution: 0.7696,
            paddle_tangential_retention: 0.6349,
            ball_radius_m: 0.02,
        }
    }
}

/// The table in the player's own frame. Geometry is public (ITTF rules and where the player
/// stands), not ball state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TableGeometry {
    /// x of the player's own end line.
    pub near_end_x_m: f64,
    /// Table length (ITTF 2.74 m).
    pub length_m: f64,
    /// Table width (ITTF 1.525 m).
    pub width_m: f64,
    /// Playing surface height (ITTF 0.76 m).
    pub height_m: f64,
    /// Net height (ITTF 15.25 cm).
    pub net_height_m: f64,
}

impl Default for TableGeometry {
    fn default() -> Self {
        Self::from_arena(&ArenaConfig::default())
    }
}

impl TableGeometry {
    /// The geometry a player of an arena config sees from its own side.
    pub fn from_arena(cfg: &ArenaConfig) -> Self {
        Self {
            near_end_x_m: cfg.robot.anchor_behind_end_m,
            length_m: cfg.table.length_m,
            width_m: cfg.table.width_m,
            height_m: cfg.table.height_m,
            net_height_m: cfg.table.net_height_m,
        }
    }
    /// x of the net.
    pub fn net_x_m(&self) -> f64 {
        self.near_end_x_m + self.length_m / 2.0
    }
    /// x of the opponent's end line.
    pub fn far_end_x_m(&self) -> f64 {
        self.near_end_x_m + self.length_m
    }
    /// Whether (x, y) lies over the table.
    pub fn over_table(&self, x: f64, y: f64) -> bool {
        x >= self.near_end_x_m && x <= self.far_end_x_m() && y.abs() <= self.width_m / 2.0
    }
}

/// The flight and bounce models built from a config.
#[derive(Debug, Clone, Copy)]
pub struct BallModel {
    /// Flight.
    pub flight: FlightModel,
    /// Table bounce.
    pub bounce: BounceModel,
    /// Paddle restitution.
    pub paddle_restitution: f64,
    /// Tangential retention at the paddle.
    pub paddle_tangential: f64,
    /// Ball radius.
    pub radius_m: f64,
}

impl BallModel {
    /// From the planner's constants.
    pub fn new(c: &BallModelConfig) -> Self {
        Self {
            flight: FlightModel {
                gravity_mps2: c.gravity_mps2,
                drag_per_m: c.drag_per_m,
                magnus: c.magnus,
            },
            bounce: BounceModel {
                restitution: c.bounce_restitution,
                friction: c.bounce_friction,
                radius_m: c.ball_radius_m,
            },
            paddle_restitution: c.paddle_restitution,
            paddle_tangential: c.paddle_tangential_retention,
            radius_m: c.ball_radius_m,
        }
    }

    /// One flight step without spin.
    #[inline]
    pub fn step(&self, p: V3, v: V3, dt: f64) -> (V3, V3) {
        self.flight.rk4(p, v, [0.0; 3], dt)
    }

    /// One flight step with spin `w` (constant in flight).
    #[inline]
    pub fn step_spin(&self, p: V3, v: V3, w: V3, dt: f64) -> (V3, V3) {
        self.flight.rk4(p, v, w, dt)
    }
}
