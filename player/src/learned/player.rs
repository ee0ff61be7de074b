//! [`PolicyPlayer`]: a `Controller` running a checkpoint with the Gaussian's mean, or, in a
//! training match, sampling from it and keeping each step's input, action, log-probability
//! and value for the learner.

use arena::Controller;
use arena::mocap::MocapSample;
use arena::robot::RobotModel;
use arena::{Action, ArenaConfig, Observation};
use burn::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::checkpoint::{Checkpoint, CheckpointError};
use super::family::{Decision, Family};
use super::history::{BallHistory, PREDICTOR_IN, predicted_position};
use super::spec::{ActionLimits, PolicySpec};
use crate::batched::BatchedNet;
use crate::policy::{gaussian_log_prob, sample_gaussian};
use crate::striker::{PlannerConfig, Striker};

/// A `Controller` running a checkpoint: its family ([`Family`]) says what the network sees
/// and what its output does, on top of the scripted striker or around the zero pose.
pub struct PolicyPlayer {
    striker: Option<Striker>,
    /// The checkpoint's family (read once rather than on every step).
    family: &'static dyn Family,
    /// The zero action's joint targets ([`PolicySpec::zero_pose`]).
    stance: Vec<f32>,
    ckpt: Checkpoint,
    device: Device,
    limits: ActionLimits,
    /// Set when the player explores (a training match).
    explore: Option<Exploration>,
    /// The ball history of a predictive policy.
    history: BallHistory,
    /// The batched server this player's forward passes go to (None: its own network).
    net: Option<BatchedNet>,
    last: Option<PolicyStep>,
}

/// An exploring player's noise source and its Gaussian's scale.
struct Exploration {
    rng: ChaCha8Rng,
    log_std: Vec<f32>,
    std: Vec<f32>,
}

/// What an exploring policy did at its last step, as a learner needs it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PolicyStep {
    /// The network's input (normalised observation).
    pub obs: Vec<f32>,
    /// The observation before normalisation (the per-ball families, whose learner fits the
    /// normaliser from it; empty for the per-step families).
    pub raw: Vec<f32>,
    /// The sampled action (policy units, before clamping and scaling).
    pub action: Vec<f32>,
    /// The Gaussian's mean.
    pub mean: Vec<f32>,
    /// Log-probability of `action`.
    pub log_prob: f32,
    /// The critic's value of `obs`.
    pub value: f32,
}

impl std::fmt::Debug for PolicyPlayer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyPlayer")
            .field("spec", &self.ckpt.spec)
            .finish_non_exhaustive()
    }
}

impl PolicyPlayer {
    /// A player for `robot` in `arena` running `ckpt` (refused if it was trained for another
    /// robot shape); it acts with the Gaussian's mean.
    pub fn new(
        ckpt: Checkpoint,
        robot: &RobotModel,
        arena: &ArenaConfig,
        seed: u64,
    ) -> Result<Self, CheckpointError> {
        let n = robot.num_joints();
        if ckpt.spec.dims_for(n) != (ckpt.spec.obs_dim, ckpt.spec.act_dim) {
            return Err(CheckpointError::Mismatch(format!(
                "a {} policy of {} observations and {} actions cannot drive a {n}-joint robot",
                ckpt.spec.family, ckpt.spec.obs_dim, ckpt.spec.act_dim
            )));
        }
        let family = ckpt.spec.kind();
        Ok(Self {
            striker: family
                .uses_striker()
                .then(|| Striker::new(PlannerConfig::default(), robot, arena, seed)),
            family,
            stance: ckpt.spec.zero_pose(robot, arena),
            device: ckpt.model.log_std().device(),
            ckpt,
            limits: ActionLimits::of(robot, arena),
            explore: None,
            history: BallHistory::default(),
            net: None,
            last: None,
        })
    }

    /// This player samples its actions from the Gaussian (seeded by `seed`) and keeps what
    /// it did at each step ([`PolicyPlayer::last_step`]), as a training match needs.
    pub fn exploring(mut self, seed: u64) -> Self {
        let log_std = self.log_std();
        self.explore = Some(Exploration {
            rng: ChaCha8Rng::seed_from_u64(seed),
            std: log_std.iter().map(|l| l.exp()).collect(),
            log_std,
        });
        self
    }

    /// The policy's log standard deviation per action.
    pub fn log_std(&self) -> Vec<f32> {
        self.ckpt
            .model
            .log_std()
            .into_data()
            .try_to_vec()
            .unwrap_or_default()
    }

    /// This player's forward passes go to `net` (a worker's batched server of the same
    /// checkpoint) instead of its own copy of the network.
    pub fn served_by(mut self, net: BatchedNet) -> Self {
        self.net = Some(net);
        self
    }

    /// The mean action and (when `value`) the critic's value of a normalised input; None
    /// for a non-finite or missized output.
    fn forward(&self, x: Vec<f32>, value: bool) -> Option<(Vec<f32>, f32)> {
        let (mean, v) = match &self.net {
            Some(net) => net.forward(x, value)?,
            None => {
                let input = Tensor::<2>::from_data(
                    TensorData::new(x, [1, self.ckpt.spec.obs_dim]),
                    &self.device,
                );
                let read =
                    |t: Tensor<2>| -> Vec<f32> { t.into_data().try_to_vec().unwrap_or_default() };
                let v = if value {
                    read(self.ckpt.value(input.clone()).unsqueeze_dim(1))
                        .first()
                        .copied()?
                } else {
                    0.0
                };
                (read(self.ckpt.model.mean(input)), v)
            }
        };
        (mean.len() == self.ckpt.spec.act_dim
            && mean.iter().all(|m| m.is_finite())
            && v.is_finite())
        .then_some((mean, v))
    }

    /// The checkpoint's spec.
    pub fn spec(&self) -> &PolicySpec {
        &self.ckpt.spec
    }

    /// What the last `act` did, when exploring (None after a step the policy did not drive:
    /// a non-finite observation or output falls back to the striker's or the stance's action).
    pub fn last_step(&self) -> Option<&PolicyStep> {
        self.last.as_ref()
    }
}

impl Controller for PolicyPlayer {
    /// The striker acts (or the zero pose is held); when the family decides at this step,
    /// the network's mean (or a sample, exploring) becomes the action through the family. A
    /// non-finite input or output falls back to that base action, never a NaN target.
    fn act(&mut self, obs: &Observation, mocap: &[MocapSample]) -> Action {
        self.last = None;
        let base = match &mut self.striker {
            Some(s) => s.act(obs, mocap),
            None => Action::hold(&self.stance),
        };
        let mut x = Vec::new();
        let decides = self
            .family
            .observe(obs, self.striker.as_ref(), &base, &mut x);
        if let Some(p) = self.ckpt.model.predictor() {
            self.history.push(obs);
            if decides {
                let f = self.history.features();
                let input = Tensor::<2>::from_data(
                    TensorData::new(f.to_vec(), [1, PREDICTOR_IN]),
                    &self.device,
                );
                let d: Vec<f32> = p
                    .forward(input)
                    .into_data()
                    .try_to_vec()
                    .unwrap_or_default();
                if d.len() != 3 {
                    return base;
                }
                x.extend_from_slice(&predicted_position(&self.history, &d));
            }
        }
        if !decides {
            return base;
        }
        let exploring = self.explore.is_some();
        let raw = if exploring && self.family.decision() == Decision::PerBall {
            x.clone()
        } else {
            Vec::new()
        };
        self.ckpt.norm.apply(&mut x);
        if x.iter().any(|v| !v.is_finite()) {
            return base;
        }
        let x_copy = if exploring { x.clone() } else { Vec::new() };
        let Some((mean, value)) = self.forward(x, exploring) else {
            return base;
        };
        let action = match &mut self.explore {
            None => mean.clone(),
            Some(e) => sample_gaussian(&mean, &e.std, &mut e.rng),
        };
        let out = self.family.to_action(
            &base,
            &action,
            &self.ckpt.spec,
            &self.limits,
            self.striker.as_mut(),
        );
        if let Some(e) = &self.explore {
            self.last = Some(PolicyStep {
                log_prob: gaussian_log_prob(&action, &mean, &e.log_std),
                obs: x_copy,
                raw,
                action,
                mean,
                value,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::{STRIKE_ACT_LEN, STRIKE_DECIDE_TAU_S, STRIKE_OBS_LEN, strike_adjust};

    #[test]
    fn a_strike_policy_decides_once_per_received_ball_and_its_correction_moves_the_strike() {
        use arena::{Arena, RallyResult};
        let device = Device::default();
        // Seeded weights: the same corrections, so the same rallies, on every run.
        device.seed(5);
        let cfg = arena::conditions::Conditions::builtin()
            .for_evaluation(&ArenaConfig::default(), "original")
            .unwrap();
        let mut arena = Arena::new(cfg.clone(), 5).unwrap();
        let robot = arena.robot().clone();
        let ckpt = Checkpoint::init(PolicySpec::strike_residual("g1", vec![8]), &device);
        let mut players = [0, 1].map(|k| {
            PolicyPlayer::new(ckpt.clone(), &robot, &cfg, k)
                .unwrap()
                .exploring(k)
        });
        let (mut decisions, mut serves, mut rallies) = ([0u32; 2], 0, 0);
        let mut this_rally = [0u32; 2];
        while rallies < 4 {
            let o = arena.output();
            let a = [0, 1].map(|k| players[k].act(&o.obs[k], &o.mocap[k]));
            for k in 0..2 {
                if let Some(step) = players[k].last_step() {
                    decisions[k] += 1;
                    this_rally[k] += 1;
                    // The decision is due: a strike planned within the window, not yet made.
                    let s = players[k].striker.as_ref().unwrap();
                    let adjust = s.adjust().expect("the correction is set on the striker");
                    assert_eq!(*adjust, strike_adjust(&step.action));
                    let tau = s.plan().unwrap().t_strike_s - o.obs[k].t_s;
                    assert!(tau > 0.0 && tau <= STRIKE_DECIDE_TAU_S, "tau {tau}");
                    assert_eq!(
                        (step.obs.len(), step.raw.len()),
                        (STRIKE_OBS_LEN, STRIKE_OBS_LEN)
                    );
                    assert_eq!(step.action.len(), STRIKE_ACT_LEN);
                    assert!(step.log_prob.is_finite() && step.value.is_finite());
                }
            }
            let out = arena.step(&a).unwrap();
            for r in &out.rallies {
                rallies += 1;
                if !matches!(r.result, RallyResult::Let { .. }) {
                    serves += 1;
                }
                // One decision per incoming ball: the receiver decides for the serve, and
                // each side again for every ball the other side struck toward it.
                let (receiver, server) = (r.server.other().index(), r.server.index());
                assert!(
                    this_rally[receiver] <= r.contacts[server] + 1,
                    "{this_rally:?}, {r:?}"
                );
                assert!(
                    this_rally[server] <= r.contacts[receiver],
                    "{this_rally:?}, {r:?}"
                );
                this_rally = [0; 2];
            }
        }
        let total = decisions[0] + decisions[1];
        assert!(serves > 0 && total > 0, "{decisions:?} for {serves} serves");
    }
}
