//! The arena's configuration: every physical constant, with the source it comes from.
//!
//! All lengths are metres, times seconds, speeds m/s, angles radians. The world frame has z up, x
//! along the table's length (side A plays at x < 0 facing +x, side B at x > 0), y across it, and
//! the origin at the floor below the table's centre.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::ArenaError;

/// Everything that decides what an arena simulates. Two arenas with equal configs and seeds
/// produce bit-identical event streams (same build, same machine).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArenaConfig {
    /// Time stepping of physics and control.
    pub physics: PhysicsConfig,
    /// Table, net and floor geometry and materials.
    pub table: TableConfig,
    /// Ball properties and its flight model.
    pub ball: BallConfig,
    /// The serve machine's launch distribution.
    pub serve: ServeConfig,
    /// The motion-capture model through which players see the ball.
    pub mocap: MocapConfig,
    /// Scoring rules and timeouts.
    pub rules: MatchRules,
    /// Which humanoid and how its base moves.
    pub robot: RobotConfig,
}

/// Physics and control rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsConfig {
    /// Physics step (TTRL / k1_tt: dt 0.002 s, 500 Hz).
    pub dt_s: f64,
    /// Physics steps per control step (TTRL decimation 10: control at 50 Hz).
    pub substeps: u32,
    /// Constraint-solver substeps per physics step (rapier's default is 4). At 500 Hz one is
    /// enough: the stance error is the PD law's gravity sag, the same at 1, 2 and 4 (measured:
    /// worst joint 1.49, 1.58, 1.61 degrees before the gains were raised), and each substep
    /// recomputes every multibody's mass matrix, the arena's main cost.
    pub solver_iterations: u32,
    /// Gravity (m/s^2, standard gravity).
    pub gravity_mps2: f64,
    /// How joint and carriage PD servos are simulated (see [`JointServo`]).
    pub joint_servo: JointServo,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.002,
            substeps: 10,
            solver_iterations: 1,
            gravity_mps2: 9.81,
            joint_servo: JointServo::Spring,
        }
    }
}

/// How the arena applies each joint's effort-capped PD law `clamp(kp (q* - q) - kd qd, +-effort)`
/// (and the carriage's, toward its moving reference).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointServo {
    /// Rapier's implicit joint spring (`dt^2 kp` on the mass matrix diagonal) and damping, with
    /// the spring's rest point moved before every physics step so the spring applies the capped
    /// PD force; joint ranges are kept after each step at the velocity level. No constraint rows:
    /// each motor or limit row costs a solve with the multibody's mass matrix (RAPIER-NOTES.md).
    Spring,
    /// Rapier's force-based joint motors with the effort as the impulse cap, and rapier's limit
    /// constraints: the arena before `physics.2`, kept as the reference the spring servo is
    /// tested against.
    Motor,
}

impl PhysicsConfig {
    /// Control period (s).
    pub fn control_dt_s(&self) -> f64 {
        self.dt_s * self.substeps as f64
    }
}

/// ITTF table geometry (PHYSICS.md, ITTF rules) and the materials the ball meets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TableConfig {
    /// Table length along x (ITTF: 2.74 m).
    pub length_m: f64,
    /// Table width along y (ITTF: 1.525 m).
    pub width_m: f64,
    /// Height of the playing surface above the floor (ITTF: 0.76 m).
    pub height_m: f64,
    /// Net height above the playing surface (ITTF: 15.25 cm).
    pub net_height_m: f64,
    /// How far the net extends beyond each side line (ITTF: 15.25 cm; 1.83 m long in all).
    pub net_overhang_m: f64,
    /// Table bounce: vertical restitution C_v (PHYSICS.md: 0.86-0.93; TTRL's predictor uses 0.9).
    pub bounce_restitution: f64,
    /// Table bounce: Coulomb friction between ball and table during the impact. With the
    /// hollow-ball rolling limit this gives a horizontal retention of about 0.75-0.85 for serve
    /// impacts (PHYSICS.md: retention ~0.7, friction 0.1-0.7 depending on the model; the
    /// sliding/rolling impact model of Nakashima et al., 2010).
    pub bounce_friction: f64,
    /// Net restitution: a net is nearly dead (chosen; the net absorbs most of the impact).
    pub net_restitution: f64,
    /// Floor restitution (a hard floor; only decides where a dead ball goes).
    pub floor_restitution: f64,
}

impl Default for TableConfig {
    fn default() -> Self {
        Self {
            length_m: 2.74,
            width_m: 1.525,
            height_m: 0.76,
            net_height_m: 0.1525,
            net_overhang_m: 0.1525,
            bounce_restitution: 0.9,
            bounce_friction: 0.2,
            net_restitution: 0.05,
            floor_restitution: 0.8,
        }
    }
}

impl TableConfig {
    /// Half length (x extent of each half).
    pub fn half_length_m(&self) -> f64 {
        self.length_m / 2.0
    }
    /// Half width.
    pub fn half_width_m(&self) -> f64 {
        self.width_m / 2.0
    }
}

/// The ball and its flight model `a = g - k_d |v| v + k_m (omega x v)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BallConfig {
    /// Radius (ITTF 40 mm ball).
    pub radius_m: f64,
    /// Mass (ITTF: 2.7 g).
    pub mass_kg: f64,
    /// Quadratic drag `k_d = rho C_d A / (2 m)` with rho 1.2, C_d 0.47, A = pi r^2: 0.131 1/m
    /// (PHYSICS.md; HITTER's flight model).
    pub drag_per_m: f64,
    /// Magnus coefficient `k_m = rho A r C_M / (2 m)` with C_M = 1 (lift ~ spin parameter, inside
    /// the C_L ~ 0.2-0.6 range PHYSICS.md gives for playing spins): 0.0056 (dimensionless,
    /// acceleration per (rad/s * m/s)).
    pub magnus: f64,
    /// Paddle restitution along the face normal (PHYSICS.md: MPI CRR 0.78).
    pub paddle_restitution: f64,
    /// Rubber friction between ball and paddle (inverted rubber grips; chosen high so brushing
    /// the ball produces spin).
    pub paddle_friction: f64,
    /// Restitution when the ball hits a humanoid's body (a soft, damped impact; chosen).
    pub body_restitution: f64,
    /// Friction between the ball and a humanoid's body (cloth and plastic covers; chosen).
    pub body_friction: f64,
}

impl Default for BallConfig {
    fn default() -> Self {
        Self {
            radius_m: 0.02,
            mass_kg: 0.0027,
            drag_per_m: 0.131,
            magnus: 0.0056,
            paddle_restitution: 0.78,
            paddle_friction: 0.8,
            body_restitution: 0.3,
            body_friction: 0.8,
        }
    }
}

/// A uniform range `[lo, hi]`.
pub type Range = [f64; 2];

/// A finite value above 0.
fn pos(name: &str, v: f64) -> Result<(), ArenaError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ArenaError::Config(format!(
            "{name} must be finite and > 0, got {v}"
        )))
    }
}
/// A finite value of at least 0.
fn nonneg(name: &str, v: f64) -> Result<(), ArenaError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ArenaError::Config(format!(
            "{name} must be finite and >= 0, got {v}"
        )))
    }
}
/// A finite value in [0, 1].
fn unit(name: &str, v: f64) -> Result<(), ArenaError> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ArenaError::Config(format!(
            "{name} must be in [0, 1], got {v}"
        )))
    }
}
/// A finite `[lo, hi]` range.
fn range(name: &str, r: Range) -> Result<(), ArenaError> {
    if r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] {
        Ok(())
    } else {
        Err(ArenaError::Config(format!(
            "{name} must be a finite [lo, hi] range, got {r:?}"
        )))
    }
}

impl PhysicsConfig {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        pos("physics.dt_s", self.dt_s)?;
        if self.dt_s > 0.01 {
            return Err(ArenaError::Config(format!(
                "physics.dt_s {} is too coarse for a 40 mm ball (at most 0.01 s)",
                self.dt_s
            )));
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(ArenaError::Config(
                "physics.substeps must be in 1..=1000".into(),
            ));
        }
        if self.solver_iterations == 0 || self.solver_iterations > 64 {
            return Err(ArenaError::Config(
                "physics.solver_iterations must be in 1..=64".into(),
            ));
        }
        nonneg("physics.gravity_mps2", self.gravity_mps2)?;
        Ok(())
    }
}

impl TableConfig {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        pos("table.length_m", self.length_m)?;
        pos("table.width_m", self.width_m)?;
        pos("table.height_m", self.height_m)?;
        pos("table.net_height_m", self.net_height_m)?;
        nonneg("table.net_overhang_m", self.net_overhang_m)?;
        unit("table.bounce_restitution", self.bounce_restitution)?;
        nonneg("table.bounce_friction", self.bounce_friction)?;
        unit("table.net_restitution", self.net_restitution)?;
        unit("table.floor_restitution", self.floor_restitution)?;
        Ok(())
    }
}

impl BallConfig {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        pos("ball.radius_m", self.radius_m)?;
        pos("ball.mass_kg", self.mass_kg)?;
        nonneg("ball.drag_per_m", self.drag_per_m)?;
        nonneg("ball.magnus", self.magnus)?;
        unit("ball.paddle_restitution", self.paddle_restitution)?;
        nonneg("ball.paddle_friction", self.paddle_friction)?;
        unit("ball.body_restitution", self.body_restitution)?;
        nonneg("ball.body_friction", self.body_friction)?;
        Ok(())
    }
}

impl ServeConfig {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        range("serve.vx_mps", self.vx_mps)?;
        range("serve.vy_mps", self.vy_mps)?;
        range("serve.vz_mps", self.vz_mps)?;
        if self.vx_mps[0] <= 0.0 {
            return Err(ArenaError::Config(
                "serve.vx_mps must be > 0 (toward the receiver)".into(),
            ));
        }
        nonneg("serve.launch_behind_end_m", self.launch_behind_end_m)?;
        pos("serve.launch_height_m", self.launch_height_m)?;
        nonneg("serve.launch_y_m", self.launch_y_m)?;
        nonneg("serve.spin_radps", self.spin_radps)?;
        pos("serve.interval_s", self.interval_s)?;
        nonneg("serve.first_delay_s", self.first_delay_s)?;
        Ok(())
    }
}

impl MocapConfig {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        pos("mocap.rate_hz", self.rate_hz)?;
        range("mocap.delay_s", self.delay_s)?;
        if self.delay_s[0] < 0.0 || self.delay_s[1] > crate::mocap::DELAY_S_MAX {
            return Err(ArenaError::Config(format!(
                "mocap.delay_s must lie in [0, {}]",
                crate::mocap::DELAY_S_MAX
            )));
        }
        if self.rate_hz > crate::mocap::RATE_HZ_MAX {
            return Err(ArenaError::Config(format!(
                "mocap.rate_hz must be at most {}",
                crate::mocap::RATE_HZ_MAX
            )));
        }
        nonneg("mocap.noise_sigma_m", self.noise_sigma_m)?;
        Ok(())
    }
}

impl MatchRules {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        match self.format {
            MatchFormat::Games { best_of, points } => {
                if best_of == 0 || best_of % 2 == 0 || points == 0 {
                    return Err(ArenaError::Config(
                        "rules.format: best_of must be odd and points > 0".into(),
                    ));
                }
            }
            MatchFormat::FirstTo { points } => {
                if points == 0 {
                    return Err(ArenaError::Config(
                        "rules.format: points must be > 0".into(),
                    ));
                }
            }
        }
        if self.serves_per_turn == 0 {
            return Err(ArenaError::Config(
                "rules.serves_per_turn must be > 0".into(),
            ));
        }
        pos("rules.rally_timeout_s", self.rally_timeout_s)?;
        pos("rules.rolling_as_bounce_s", self.rolling_as_bounce_s)?;
        Ok(())
    }
}

impl RobotConfig {
    /// Refuses a value outside its range, naming the field.
    pub fn validate(&self) -> Result<(), ArenaError> {
        if self.name.is_empty() {
            return Err(ArenaError::Config("robot.name must name a robot".into()));
        }
        nonneg("robot.anchor_behind_end_m", self.anchor_behind_end_m)?;
        range("robot.carriage_x_m", self.carriage_x_m)?;
        range("robot.carriage_y_m", self.carriage_y_m)?;
        range("robot.carriage_yaw_rad", self.carriage_yaw_rad)?;
        pos("robot.carriage_speed_mps_max", self.carriage_speed_mps_max)?;
        pos(
            "robot.carriage_accel_mps2_max",
            self.carriage_accel_mps2_max,
        )?;
        pos(
            "robot.carriage_yaw_rate_radps_max",
            self.carriage_yaw_rate_radps_max,
        )?;
        pos(
            "robot.carriage_yaw_accel_radps2_max",
            self.carriage_yaw_accel_radps2_max,
        )?;
        Ok(())
    }
}

/// The serve machine. Velocities are in the server's frame: x points from the server toward the
/// receiver, so TTRL's `vx in [-6.5, -5.0]` "toward the robot" becomes `[5.0, 6.5]` here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServeConfig {
    /// Launch speed toward the receiver (TTRL original difficult distribution: 5.0-6.5 m/s).
    pub vx_mps: Range,
    /// Lateral launch speed, in the receiver's frame as TTRL states it (TTRL: -0.8..0.4 m/s).
    pub vy_mps: Range,
    /// Vertical launch speed (TTRL: 1.5-2.0 m/s).
    pub vz_mps: Range,
    /// Launch point behind the server's end line (0 = above the end line, as in TTRL's setup).
    pub launch_behind_end_m: f64,
    /// Launch height above the playing surface (TTRL: 0.2 m).
    pub launch_height_m: f64,
    /// Lateral launch position, uniform in `[-y, y]` (TTRL: 0.1 m).
    pub launch_y_m: f64,
    /// Spin at launch (rad/s, each component uniform in `[-s, s]`; TTRL serves carry none).
    pub spin_radps: f64,
    /// Time from a rally's end to the next launch (TTRL launches a ball every 1.8 s).
    pub interval_s: f64,
    /// Time from reset to the first launch, so players reach their ready pose.
    pub first_delay_s: f64,
}

impl Default for ServeConfig {
    fn default() -> Self {
        Self {
            vx_mps: [5.0, 6.5],
            vy_mps: [-0.8, 0.4],
            vz_mps: [1.5, 2.0],
            launch_behind_end_m: 0.0,
            launch_height_m: 0.2,
            launch_y_m: 0.1,
            spin_radps: 0.0,
            interval_s: 1.0,
            first_delay_s: 0.5,
        }
    }
}

impl ServeConfig {
    /// The narrowed curriculum distribution of TTRL (PHYSICS.md).
    pub fn narrowed() -> Self {
        Self {
            vx_mps: [5.0, 5.6],
            vy_mps: [-0.2, 0.2],
            vz_mps: [1.55, 1.85],
            ..Self::default()
        }
    }
}

/// Motion capture: how players see the ball (HITTER: 9 cameras at 360 Hz).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MocapConfig {
    /// Sample rate (HITTER: 360 Hz).
    pub rate_hz: f64,
    /// Delivery delay, sampled uniformly per episode (k1_tt: 2-5 physics steps = 4-10 ms).
    pub delay_s: Range,
    /// Position noise per axis, Gaussian (chosen: 2 mm, a good optical system).
    pub noise_sigma_m: f64,
}

impl Default for MocapConfig {
    fn default() -> Self {
        Self {
            rate_hz: 360.0,
            delay_s: [0.004, 0.010],
            noise_sigma_m: 0.002,
        }
    }
}

/// How a match is scored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MatchFormat {
    /// Best of `games` games, each to `points` won by 2 (ITTF: 11 points).
    Games {
        /// Number of games (odd).
        best_of: u32,
        /// Points to win a game.
        points: u32,
    },
    /// The first player to `points` points wins (no win-by-2; never a draw).
    FirstTo {
        /// Points to win.
        points: u32,
    },
}

/// Scoring rules and limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchRules {
    /// Match format (default: one game to 11).
    pub format: MatchFormat,
    /// Serves per turn before service changes (ITTF: 2; every point from 10-10).
    pub serves_per_turn: u32,
    /// A rally longer than this is a let (re-served).
    pub rally_timeout_s: f64,
    /// After this many lets in a row, the next let instead awards the point to the receiver, so a
    /// match always ends.
    pub max_consecutive_lets: u32,
    /// A ball resting on the table this long counts as a second bounce.
    pub rolling_as_bounce_s: f64,
}

impl Default for MatchRules {
    fn default() -> Self {
        Self {
            format: MatchFormat::Games {
                best_of: 1,
                points: 11,
            },
            serves_per_turn: 2,
            rally_timeout_s: 20.0,
            max_consecutive_lets: 10,
            rolling_as_bounce_s: 0.05,
        }
    }
}

/// How a humanoid's pelvis is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseMode {
    /// The pelvis rides a planar carriage (x, y, yaw) on its own fixed anchor.
    Carriage,
    /// The pelvis is free; the legs stand on the floor.
    Floating,
}

/// Which robot plays and how its base moves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    /// A built-in robot (`g1`, `k1`) or a path to a robot spec TOML next to its URDF.
    pub name: String,
    /// Base mode.
    pub base_mode: BaseMode,
    /// In carriage mode, hold the robot spec's `frozen_joints` (legs, free arm, head) at their
    /// stance angles, their links merged into the body that carries them (`arena::freeze`): the
    /// ball still hits them, their actions are accepted and ignored. False simulates every joint
    /// (floating mode always does).
    pub freeze_joints: bool,
    /// In floating mode, hold the free arm (the spec's `left_arm`) at its stance the same way
    /// (`docs/results/floating.md` measures its speed and whether balance allows it). Off by
    /// default: every joint is simulated. Left out of the serialised config while off, so
    /// that configs (and their hashes) from before it are unchanged.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub freeze_free_arm: bool,
    /// Carriage anchor distance behind the end line (chosen so the stance paddle sits about
    /// 0.3 m behind the end line, where the default serves arrive at hitting height).
    pub anchor_behind_end_m: f64,
    /// Carriage travel along x relative to the anchor (own frame; + toward the table).
    pub carriage_x_m: Range,
    /// Carriage travel along y relative to the anchor.
    pub carriage_y_m: Range,
    /// Carriage yaw range.
    pub carriage_yaw_rad: Range,
    /// Carriage speed limit (HITTER: 0.75 m in 0.8 s bang-bang gives 1.9 m/s peak).
    pub carriage_speed_mps_max: f64,
    /// Carriage acceleration limit (HITTER: 0.75 m in 0.8 s bang-bang gives 4.7 m/s^2).
    pub carriage_accel_mps2_max: f64,
    /// Carriage yaw rate limit (chosen).
    pub carriage_yaw_rate_radps_max: f64,
    /// Carriage yaw acceleration limit (chosen).
    pub carriage_yaw_accel_radps2_max: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            name: "g1".into(),
            base_mode: BaseMode::Carriage,
            freeze_joints: true,
            freeze_free_arm: false,
            anchor_behind_end_m: 0.55,
            carriage_x_m: [-0.6, 0.45],
            carriage_y_m: [-0.9, 0.9],
            carriage_yaw_rad: [-0.8, 0.8],
            carriage_speed_mps_max: 1.9,
            carriage_accel_mps2_max: 4.7,
            carriage_yaw_rate_radps_max: 3.0,
            carriage_yaw_accel_radps2_max: 15.0,
        }
    }
}

impl ArenaConfig {
    /// Parses a TOML config; unknown keys are an error.
    pub fn from_toml(text: &str) -> Result<Self, ArenaError> {
        let cfg: Self =
            toml::from_str(text).map_err(|e| ArenaError::Config(format!("TOML: {e}")))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every field for a physically meaningful value.
    pub fn validate(&self) -> Result<(), ArenaError> {
        self.physics.validate()?;
        self.table.validate()?;
        self.ball.validate()?;
        self.serve.validate()?;
        self.mocap.validate()?;
        self.rules.validate()?;
        self.robot.validate()
    }

    /// This config as TOML (every field written, so it reads back equal).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }

    /// SHA-256 of the canonical JSON of this config, hex, first 16 characters. Recorded with every
    /// match so results from different configs are never mixed.
    pub fn hash(&self) -> String {
        let json = serde_json::to_string(self).expect("config serialises");
        let digest = Sha256::digest(json.as_bytes());
        digest.iter().take(8).map(|b| format!("{b:02x}")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_validates_and_roundtrips_through_toml() {
        let cfg = ArenaConfig::default();
        cfg.validate().unwrap();
        let text = toml::to_string(&cfg).unwrap();
        let back = ArenaConfig::from_toml(&text).unwrap();
        assert_eq!(back, cfg);
        assert_eq!(back.hash(), cfg.hash());
    }

    #[test]
    fn hash_changes_with_any_field() {
        let a = ArenaConfig::default();
        let mut b = a.clone();
        b.ball.drag_per_m = 0.14;
        assert_ne!(a.hash(), b.hash());
    }

    #[test]
    fn malformed_configs_are_errors() {
        for text in [
            "[physics]\ndt_s = -1.0",
            "[physics]\ndt_s = nan",
            "[physics]\nsubsteps = 0",
            "[ball]\nradius_m = 0.0",
            "[serve]\nvx_mps = [6.0, 5.0]",
            "[mocap]\ndelay_s = [0.0, 5.0]",
            "[table]\nbounce_restitution = 1.5",
            "[rules.format]\nkind = \"games\"\nbest_of = 2\npoints = 11",
            "[nonsense]\nx = 1",
            "not toml at all [",
        ] {
            let err = ArenaConfig::from_toml(text).unwrap_err();
            assert!(matches!(err, ArenaError::Config(_)), "{text}: {err}");
        }
    }
}
