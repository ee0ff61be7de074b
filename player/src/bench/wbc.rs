//! `wbc-bench`: the whole-body controller's standing, stepping and push recovery in floating
//! mode, each a physics measurement in the arena (falls are the arena's fall events; the
//! pelvis and feet are the simulator's true poses, never the controller's estimates).
//!
//! - Standing: an idle humanoid (the stance held, no base target) for `stand_s`; its falls,
//!   how far each foot slid on the floor from where it stood after the first half second, and
//!   the lowest pelvis.
//! - Stepping: a base target `step_m` to each side, `step_trials` seeded trials per side (the
//!   seed moves the command's time by up to 0.2 s and the target fore-aft by up to 2 cm);
//!   when the pelvis settled within `reach_m` of the target (the first time after which it
//!   stays there to the trial's end), and falls. HITTER's G1 covers 0.75 m in under 0.8 s.
//! - Pushes: a force on the pelvis (150 N for 0.05 s, iCub's 7.5 N s, arXiv 1909.10403) from 8
//!   directions while standing and mid-swing (during a 0.2 m side step, a quarter of the way
//!   into the first swing); falls in the 3 s after.
//!
//! Serves are off: the serve machine's first launch is put past the end of every trial.

use arena::config::{ArenaConfig, BaseMode};
use arena::mocap::MocapSample;
use arena::obs::{Action, Observation};
use arena::{Arena, Controller, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::wbc::{WbcConfig, WholeBody};

/// What one `wbc-bench` run measures.
#[derive(Debug, Clone)]
pub struct WbcBenchConfig {
    /// Robot (g1, k1).
    pub robot: String,
    /// Simulated standing time (s).
    pub stand_s: f64,
    /// Lateral base target of the step trials (m).
    pub step_m: f64,
    /// Step trials per direction.
    pub step_trials: u32,
    /// Time a trial runs after its command (s).
    pub trial_s: f64,
    /// The pelvis is at the target when within this distance of it (m; the 5 cm).
    pub reach_m: f64,
    /// Push force (N) and duration (s).
    pub push_n: f64,
    /// Push duration (s).
    pub push_s: f64,
    /// Seed of the trials' jitter.
    pub seed: u64,
    /// Hold the free arm at its stance (`robot.freeze_free_arm`).
    pub freeze_free_arm: bool,
    /// The whole-body controller's constants.
    pub wbc: WbcConfig,
}

impl Default for WbcBenchConfig {
    fn default() -> Self {
        Self {
            robot: "g1".into(),
            stand_s: 600.0,
            step_m: 0.75,
            step_trials: 20,
            trial_s: 4.0,
            reach_m: 0.05,
            push_n: 150.0,
            push_s: 0.05,
            seed: 1,
            freeze_free_arm: false,
            wbc: WbcConfig::default(),
        }
    }
}

/// Standing.
#[derive(Debug, Clone, Serialize)]
pub struct StandReport {
    /// Simulated time (s).
    pub seconds: f64,
    /// Falls.
    pub falls: u32,
    /// Largest horizontal slide of a foot from where it stood at 0.5 s (m).
    pub slide_max_m: f64,
    /// Lowest pelvis height (m).
    pub pelvis_min_m: f64,
}

/// One step trial.
#[derive(Debug, Clone, Serialize)]
pub struct StepTrial {
    /// Lateral target (m, own frame: + to the left).
    pub target_y_m: f64,
    /// Fore-aft target (m).
    pub target_x_m: f64,
    /// Time from the command until the pelvis settled within `reach_m` (s); None: it did not.
    pub reached_s: Option<f64>,
    /// The pelvis's distance from the target at the trial's end (m).
    pub final_error_m: f64,
    /// Falls.
    pub falls: u32,
}

/// When a push came.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PushPhase {
    /// Both feet down, no step.
    Standing,
    /// A foot in the air during a side step.
    MidSwing,
}

/// One push trial.
#[derive(Debug, Clone, Serialize)]
pub struct PushTrial {
    /// When.
    pub phase: PushPhase,
    /// Direction in the humanoid's own frame (degrees; 0 = forward, 90 = to its left).
    pub direction_deg: f64,
    /// Whether the push was applied (a mid-swing push needs a swing to start).
    pub applied: bool,
    /// Falls.
    pub falls: u32,
}

/// A whole `wbc-bench` run.
#[derive(Debug, Clone, Serialize)]
pub struct WbcBenchReport {
    /// Arena version.
    pub arena_version: String,
    /// Robot.
    pub robot: String,
    /// Standing.
    pub stand: StandReport,
    /// Step trials, both directions.
    pub steps: Vec<StepTrial>,
    /// Step trials that settled within `reach_m` in under 0.8 s with no fall.
    pub steps_within_0_8_s: usize,
    /// Step trials that settled within `reach_m` by the trial's end with no fall.
    pub steps_reached: usize,
    /// Median time to settle, over the trials that did (s).
    pub step_time_median_s: Option<f64>,
    /// Falls over all step trials.
    pub step_falls: u32,
    /// Push trials.
    pub pushes: Vec<PushTrial>,
    /// Push trials per phase with 0 falls: standing, mid-swing.
    pub pushes_survived: [usize; 2],
}

/// Holds the stance and, from `command_s` on, asks for the base at `target`.
#[derive(Debug, Clone)]
pub struct BaseMover {
    stance: Vec<f32>,
    command_s: f64,
    target: [f32; 3],
}

impl BaseMover {
    /// A mover for `stance` joint targets.
    pub fn new(stance: Vec<f32>, command_s: f64, target: [f64; 3]) -> Self {
        Self {
            stance,
            command_s,
            target: target.map(|x| x as f32),
        }
    }
}

impl Controller for BaseMover {
    fn act(&mut self, obs: &Observation, _mocap: &[MocapSample]) -> Action {
        let mut a = Action::hold(&self.stance);
        if obs.t_s >= self.command_s {
            a.base_target = self.target;
        }
        a
    }
}

/// One trial's arena and the whole-body controllers of both sides (B holds its stance).
struct Trial {
    arena: Arena,
    players: [WholeBody; 2],
}

impl Trial {
    /// Side A asks for its base at `target` from `command_s` on; side B holds its stance.
    fn new(
        cfg: &WbcBenchConfig,
        seed: u64,
        command_s: f64,
        target: [f64; 3],
    ) -> anyhow::Result<Self> {
        let mut ac = ArenaConfig::default();
        ac.robot.name = cfg.robot.clone();
        ac.robot.base_mode = BaseMode::Floating;
        ac.robot.freeze_free_arm = cfg.freeze_free_arm;
        ac.serve.first_delay_s = 1e9;
        let arena = Arena::new(ac.clone(), seed)?;
        let robot = arena.robot().clone();
        let mover = BaseMover::new(robot.stance(), command_s, target);
        let idle = BaseMover::new(robot.stance(), f64::INFINITY, [0.0; 3]);
        let players = [
            WholeBody::new(Box::new(mover), cfg.wbc.clone(), &robot, &ac)?,
            WholeBody::new(Box::new(idle), cfg.wbc.clone(), &robot, &ac)?,
        ];
        Ok(Self { arena, players })
    }

    fn step(&mut self) -> anyhow::Result<&Observation> {
        let out = self.arena.output();
        let actions = [
            self.players[0].act(&out.obs[0], &out.mocap[0]),
            self.players[1].act(&out.obs[1], &out.mocap[1]),
        ];
        let out = self.arena.step(&actions)?;
        Ok(&out.obs[0])
    }

    fn t_s(&self) -> f64 {
        self.arena.output().obs[0].t_s
    }

    /// Side A's feet, world x and y.
    fn feet(&self, names: &[String; 2]) -> [[f64; 2]; 2] {
        let mut out = [[0.0; 2]; 2];
        for (name, pose) in self.arena.link_poses(Side::A) {
            for (k, f) in names.iter().enumerate() {
                if name == f {
                    out[k] = [pose.translation.x as f64, pose.translation.y as f64];
                }
            }
        }
        out
    }
}

/// Standing: an idle humanoid for `cfg.stand_s`.
pub fn stand(cfg: &WbcBenchConfig) -> anyhow::Result<StandReport> {
    let mut trial = Trial::new(cfg, cfg.seed, f64::INFINITY, [0.0; 3])?;
    let feet_names = trial.arena.robot().spec.foot_links.clone();
    let mut start = None;
    let mut slide_max: f64 = 0.0;
    let mut pelvis_min = f64::INFINITY;
    let mut falls = 0;
    while trial.t_s() < cfg.stand_s {
        let obs = trial.step()?;
        falls = obs.falls;
        let z = obs.base_pos[2] as f64;
        if trial.t_s() >= 0.5 {
            let now = trial.feet(&feet_names);
            let s = *start.get_or_insert(now);
            for k in 0..2 {
                let d = ((now[k][0] - s[k][0]).powi(2) + (now[k][1] - s[k][1]).powi(2)).sqrt();
                slide_max = slide_max.max(d);
            }
            pelvis_min = pelvis_min.min(z);
        }
    }
    Ok(StandReport {
        seconds: cfg.stand_s,
        falls,
        slide_max_m: slide_max,
        pelvis_min_m: pelvis_min,
    })
}

/// One step trial toward `dir` (+1 left, -1 right), trial `k`.
pub fn step_trial(cfg: &WbcBenchConfig, dir: f64, k: u32) -> anyhow::Result<StepTrial> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ (u64::from(k) << 8) ^ (dir > 0.0) as u64);
    let command_s = 1.0 + rng.random_range(0.0..0.2);
    let target = [rng.random_range(-0.02..0.02), dir * cfg.step_m, 0.0];
    let mut trial = Trial::new(cfg, cfg.seed + u64::from(k), command_s, target)?;
    let end_s = command_s + cfg.trial_s;
    let mut settled_at: Option<f64> = None;
    let mut falls = 0;
    let mut err = f64::INFINITY;
    while trial.t_s() < end_s {
        let obs = trial.step()?;
        falls = obs.falls;
        let p = obs.base_pos;
        err = ((p[0] as f64 - target[0]).powi(2) + (p[1] as f64 - target[1]).powi(2)).sqrt();
        let t = obs.t_s;
        if t >= command_s {
            if err <= cfg.reach_m {
                settled_at.get_or_insert(t - command_s);
            } else {
                settled_at = None;
            }
        }
    }
    Ok(StepTrial {
        target_y_m: target[1],
        target_x_m: target[0],
        reached_s: if falls == 0 { settled_at } else { None },
        final_error_m: err,
        falls,
    })
}

/// One push trial.
fn push_trial(cfg: &WbcBenchConfig, phase: PushPhase, dir_deg: f64) -> anyhow::Result<PushTrial> {
    let mut trial = match phase {
        PushPhase::Standing => Trial::new(cfg, cfg.seed, f64::INFINITY, [0.0; 3])?,
        PushPhase::MidSwing => Trial::new(cfg, cfg.seed, 1.0, [0.0, 0.2, 0.0])?,
    };
    let swing_s = cfg.wbc.steps.swing_s;
    let mut push_at = match phase {
        PushPhase::Standing => Some(1.5),
        PushPhase::MidSwing => None,
    };
    let mut pushed_at = None;
    let mut falls = 0;
    let (s, c) = dir_deg.to_radians().sin_cos();
    // Side A faces +x in the world, so its own frame is the world's.
    let force = [cfg.push_n * c, cfg.push_n * s, 0.0];
    loop {
        let t = trial.t_s();
        if pushed_at.is_some_and(|p: f64| t >= p + 3.0) || t > 6.0 {
            break;
        }
        if push_at.is_none() && phase == PushPhase::MidSwing {
            let sup = trial.players[0].state().support;
            if !(sup[0] && sup[1]) {
                push_at = Some(t + 0.25 * swing_s);
            }
        }
        if let Some(p) = push_at
            && pushed_at.is_none()
            && t >= p
        {
            trial.arena.push_pelvis(Side::A, force, cfg.push_s);
            pushed_at = Some(t);
        }
        falls = trial.step()?.falls;
    }
    Ok(PushTrial {
        phase,
        direction_deg: dir_deg,
        applied: pushed_at.is_some(),
        falls,
    })
}

/// The whole run; trials in parallel on rayon's pool, `progress` called after each part.
pub fn run(cfg: &WbcBenchConfig, progress: impl Fn(&str) + Sync) -> anyhow::Result<WbcBenchReport> {
    let stand = stand(cfg)?;
    progress(&format!(
        "stand {:.0} s: {} falls, feet slid {:.1} mm",
        stand.seconds,
        stand.falls,
        stand.slide_max_m * 1e3
    ));
    let jobs: Vec<(f64, u32)> = [1.0, -1.0]
        .iter()
        .flat_map(|&d| (0..cfg.step_trials).map(move |k| (d, k)))
        .collect();
    let steps: Vec<StepTrial> = jobs
        .par_iter()
        .map(|&(d, k)| step_trial(cfg, d, k))
        .collect::<Result<_, _>>()?;
    let ok: Vec<f64> = steps.iter().filter_map(|s| s.reached_s).collect();
    let within = ok.iter().filter(|&&t| t < 0.8).count();
    let mut sorted = ok.clone();
    sorted.sort_by(f64::total_cmp);
    let median = (!sorted.is_empty()).then(|| super::quantile(&sorted, 0.5));
    let step_falls = steps.iter().map(|s| s.falls).sum();
    progress(&format!(
        "steps of {} m: {within}/{} within 0.8 s, {}/{} reached, {step_falls} falls",
        cfg.step_m,
        steps.len(),
        ok.len(),
        steps.len()
    ));
    let push_jobs: Vec<(PushPhase, f64)> = [PushPhase::Standing, PushPhase::MidSwing]
        .iter()
        .flat_map(|&p| (0..8).map(move |k| (p, 45.0 * k as f64)))
        .collect();
    let pushes: Vec<PushTrial> = push_jobs
        .par_iter()
        .map(|&(p, d)| push_trial(cfg, p, d))
        .collect::<Result<_, _>>()?;
    let survived = |ph: PushPhase| {
        pushes
            .iter()
            .filter(|p| p.phase == ph && p.applied && p.falls == 0)
            .count()
    };
    let pushes_survived = [survived(PushPhase::Standing), survived(PushPhase::MidSwing)];
    progress(&format!(
        "pushes {:.1} N s: standing {}/8, mid-swing {}/8 without a fall",
        cfg.push_n * cfg.push_s,
        pushes_survived[0],
        pushes_survived[1]
    ));
    Ok(WbcBenchReport {
        arena_version: arena::ARENA_VERSION.to_string(),
        robot: cfg.robot.clone(),
        stand,
        steps_within_0_8_s: within,
        steps_reached: ok.len(),
        step_time_median_s: median,
        step_falls,
        steps,
        pushes,
        pushes_survived,
    })
}
