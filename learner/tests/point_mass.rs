//! PPO on a tiny continuous-control task: a point mass on a line reaching a target. The random
//! policy's return is measured in the same test, on the same seeds, and PPO must beat it by a
//! wide margin within a bounded number of updates.

use burn::prelude::*;
use learner::ppo::{Ppo, PpoConfig, Rollout, Transition};
use player::policy::sample_gaussian;
use player::policy::{ActorCritic, ActorCriticConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const ENVS: usize = 64;
const EPISODE_STEPS: usize = 20;
/// Metres moved per step at full action.
const SPEED: f32 = 0.1;

/// Positions and targets of `ENVS` point masses.
struct PointMass {
    pos: Vec<f32>,
    target: Vec<f32>,
    t: usize,
    rng: ChaCha8Rng,
}

impl PointMass {
    fn new(seed: u64) -> Self {
        let mut s = Self {
            pos: vec![0.0; ENVS],
            target: vec![0.0; ENVS],
            t: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        s.reset();
        s
    }

    fn reset(&mut self) {
        for e in 0..ENVS {
            self.pos[e] = self.rng.random_range(-1.0..1.0);
            self.target[e] = self.rng.random_range(-1.0..1.0);
        }
        self.t = 0;
    }

    fn obs(&self) -> Vec<f32> {
        (0..ENVS)
            .flat_map(|e| [self.pos[e], self.target[e]])
            .collect()
    }

    /// Moves every mass; returns rewards and whether the episode hit its time limit.
    fn step(&mut self, actions: &[f32]) -> (Vec<f32>, bool) {
        let mut r = vec![0.0; ENVS];
        for e in 0..ENVS {
            self.pos[e] += SPEED * actions[e].clamp(-1.0, 1.0);
            r[e] = -(self.pos[e] - self.target[e]).abs();
        }
        self.t += 1;
        (r, self.t >= EPISODE_STEPS)
    }
}

fn rows(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

/// Mean episode return over `episodes` episodes: sampled actions, or the means if `greedy`.
fn evaluate(model: Option<&ActorCritic>, device: &Device, seed: u64, episodes: usize) -> f32 {
    let mut env = PointMass::new(seed);
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xabc);
    let mut total = 0.0;
    for _ in 0..episodes {
        env.reset();
        loop {
            let a: Vec<f32> = match model {
                Some(m) => rows(m.mean(Tensor::from_data(
                    TensorData::new(env.obs(), [ENVS, 2]),
                    device,
                ))),
                None => (0..ENVS)
                    .map(|_| -> f32 { StandardNormal.sample(&mut rng) })
                    .collect(),
            };
            let (r, end) = env.step(&a);
            total += r.iter().sum::<f32>();
            if end {
                break;
            }
        }
    }
    total / (episodes * ENVS) as f32
}

#[test]
fn ppo_learns_to_reach_the_target_far_better_than_a_random_policy() {
    let device = Device::default().autodiff();
    let net = ActorCriticConfig::new(2, 1).with_hidden(vec![64, 64]);
    let mut model = net.init(&device);
    let mut ppo = Ppo::new(PpoConfig {
        seed: 1,
        ..PpoConfig::default()
    });
    let random = evaluate(None, &device, 99, 4);
    let untrained = evaluate(Some(&model), &device, 99, 4);
    let mut env = PointMass::new(7);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let gamma = ppo.cfg.gamma;
    // 40 updates of 64 envs x 20 steps: 51,200 samples.
    for _ in 0..40 {
        let log_std: Vec<f32> = model.log_std().into_data().try_to_vec().unwrap();
        let std = log_std[0].exp();
        let mut rollout = Rollout::new(ENVS, 2, 1, log_std.clone());
        env.reset();
        loop {
            let obs = env.obs();
            let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [ENVS, 2]), &device);
            let mean = rows(model.mean(x.clone()).detach());
            let value: Vec<f32> = model.value(x).detach().into_data().try_to_vec().unwrap();
            let act = sample_gaussian(&mean, &[std], &mut rng);
            let (rewards, end) = env.step(&act);
            // The time limit is a cut, not a terminal state: bootstrap with V(final obs).
            let final_values: Vec<f32> = if end {
                let x = Tensor::<2>::from_data(TensorData::new(env.obs(), [ENVS, 2]), &device);
                model.value(x).detach().into_data().try_to_vec().unwrap()
            } else {
                vec![]
            };
            let step: Vec<Transition<'_>> = (0..ENVS)
                .map(|e| {
                    let z = (act[e] - mean[e]) / std;
                    Transition {
                        obs: &obs[2 * e..2 * e + 2],
                        action: &act[e..e + 1],
                        mean: &mean[e..e + 1],
                        log_prob: -0.5 * z * z - log_std[0] - 0.918_938_5,
                        value: value[e],
                        reward: rewards[e],
                        done: end,
                        timeout_value: end.then(|| final_values[e]),
                    }
                })
                .collect();
            rollout.push_step(&step, gamma).unwrap();
            if end {
                rollout.last_values = final_values;
                break;
            }
        }
        let (next, stats) = ppo.update(model, &rollout, &device).unwrap();
        model = next;
        assert!(stats.kl.is_finite() && stats.lr > 0.0);
    }
    let trained = evaluate(Some(&model), &device, 99, 4);
    // Returns are negative distances: a random policy stays about as far as it started; the
    // trained one closes most of the gap within a few steps.
    assert!(
        trained > 0.5 * random && trained > 0.5 * untrained,
        "trained {trained}, random {random}, untrained {untrained}"
    );
    eprintln!("point mass: trained {trained:.3}, random {random:.3}, untrained {untrained:.3}");
}
