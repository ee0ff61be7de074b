//! Two reference controllers that drive the arena for its own tools, tests and benchmarks:
//! `idle` holds the stance; `tracker` moves its paddle toward the ball with damped-least-squares
//! inverse kinematics so that contacts happen. They see only their observation, like any player;
//! the `player` crate offers them as player kinds beside the planner.

use nalgebra::Vector3;

use crate::config::ArenaConfig;
use crate::controller::Controller;
use crate::error::ArenaError;
use crate::kinematics::{IkGoal, PaddleChain};
use crate::mocap::MocapSample;
use crate::obs::{Action, Observation};
use crate::robot::RobotModel;

/// Holds the stance, carriage at its anchor.
#[derive(Debug, Clone)]
pub struct Idle {
    action: Action,
}

impl Idle {
    /// For a robot.
    pub fn new(robot: &RobotModel) -> Self {
        Self {
            action: Action::hold(&robot.stance()),
        }
    }
}

impl Controller for Idle {
    fn act(&mut self, _obs: &Observation, _mocap: &[MocapSample]) -> Action {
        self.action.clone()
    }
}

/// Follows the ball with the paddle: the carriage keeps the paddle arm behind the ball's lateral
/// position, and IK places the blade at the ball's position clamped to a box in front of the
/// robot, face toward the opponent.
#[derive(Debug, Clone)]
pub struct Tracker {
    chain: PaddleChain,
    lower: Vec<f64>,
    upper: Vec<f64>,
    stance: Vec<f32>,
    q: Vec<f64>,
    carriage_y: [f64; 2],
    /// Reach box in the own frame: x range (m from the anchor), z range (m above the floor).
    reach_x_m: [f64; 2],
    reach_z_m: [f64; 2],
    /// Lateral offset of the blade from the pelvis centre in stance (m).
    paddle_y_m: f64,
}

impl Tracker {
    /// For a robot under a config (carriage height and range).
    pub fn new(robot: &RobotModel, cfg: &ArenaConfig) -> Self {
        let chain = PaddleChain::new(robot, robot.spec.carriage_height_m);
        let stance = robot.stance();
        let q: Vec<f64> = stance.iter().map(|&x| x as f64).collect();
        let rest = chain.forward(&q, [0.0; 3]);
        let end = cfg.robot.anchor_behind_end_m;
        let (lower, upper) = robot.joint_limits();
        Self {
            lower,
            upper,
            chain,
            stance,
            q,
            carriage_y: cfg.robot.carriage_y_m,
            reach_x_m: [rest.pos.x - 0.15, (rest.pos.x + 0.25).min(end)],
            reach_z_m: [cfg.table.height_m - 0.05, cfg.table.height_m + 0.55],
            paddle_y_m: rest.pos.y,
        }
    }
}

impl Controller for Tracker {
    fn act(&mut self, obs: &Observation, _mocap: &[MocapSample]) -> Action {
        let mut action = Action::hold(&self.stance);
        if !obs.ball.visible {
            return action;
        }
        let b = obs.ball.pos;
        let base_y = (b[1] as f64 - self.paddle_y_m).clamp(self.carriage_y[0], self.carriage_y[1]);
        action.base_target = [0.0, base_y as f32, 0.0];
        let target = Vector3::new(
            (b[0] as f64).clamp(self.reach_x_m[0], self.reach_x_m[1]),
            b[1] as f64,
            (b[2] as f64).clamp(self.reach_z_m[0], self.reach_z_m[1]),
        );
        for (q, &p) in self.q.iter_mut().zip(&obs.joint_pos) {
            *q = p as f64;
        }
        let base = [
            obs.carriage[0] as f64,
            obs.carriage[1] as f64,
            obs.carriage[2] as f64,
        ];
        let goal = IkGoal::facing(target, upright_normal(), 0.3, 6);
        self.chain
            .solve(&mut self.q, base, &goal, &self.lower, &self.upper);
        for &j in &self.chain.joints {
            action.joint_targets[j] = self.q[j] as f32;
        }
        action
    }
}

/// The blade normal the tracker holds and the upright pose is solved for (own frame):
/// toward the opponent, tilted up by atan(0.25) = 14 degrees (the planner's median normal at
/// contact is (0.96, 0, 0.28), `league eval --contacts`, docs/results/learning.md).
fn upright_normal() -> Vector3<f64> {
    Vector3::new(1.0, 0.0, 0.25).normalize()
}

/// IK iterations for the upright pose (a one-off solve from the stance, so many; chosen: the
/// normal's error stops falling well before this).
const UPRIGHT_IK_ITERATIONS: usize = 200;

/// A hitting pose for `robot` under `cfg`: the stance with the paddle arm turned by IK so the
/// blade faces the opponent (normal (1, 0, 0.25), as the tracker holds it) at the stance's
/// blade position, raised to at least 15 cm above the table top; the carriage at its anchor.
/// Every other joint keeps its stance angle. A pure function of the robot and the table height.
pub fn upright_pose(robot: &RobotModel, cfg: &ArenaConfig) -> Vec<f32> {
    let chain = PaddleChain::new(robot, robot.spec.carriage_height_m);
    let (lower, upper) = robot.joint_limits();
    let mut q: Vec<f64> = robot.stance().iter().map(|&x| x as f64).collect();
    let rest = chain.forward(&q, [0.0; 3]);
    let target = Vector3::new(
        rest.pos.x,
        rest.pos.y,
        rest.pos.z.max(cfg.table.height_m + 0.15),
    );
    let goal = IkGoal::facing(target, upright_normal(), 1.0, UPRIGHT_IK_ITERATIONS);
    chain.solve(&mut q, [0.0; 3], &goal, &lower, &upper);
    q.iter().map(|&x| x as f32).collect()
}

/// A controller by name: `idle` or `tracker`.
pub fn by_name(
    name: &str,
    robot: &RobotModel,
    cfg: &ArenaConfig,
) -> Result<Box<dyn Controller>, ArenaError> {
    match name {
        "idle" => Ok(Box::new(Idle::new(robot))),
        "tracker" => Ok(Box::new(Tracker::new(robot, cfg))),
        other => Err(ArenaError::UnknownScripted(other.to_string())),
    }
}
