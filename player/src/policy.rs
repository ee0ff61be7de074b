//! The actor-critic network of the learned players (burn): two MLPs with ELU activations, an
//! actor giving the mean of a diagonal Gaussian over actions with a learned, state-independent
//! log standard deviation, and a critic giving the state value. TTRL's defaults (PHYSICS.md,
//! "PPO"): hidden layers [512, 512, 128], ELU.
//!
//! The same module serves inference in workers (means only, no autodiff) and training in the
//! learner (on an autodiff device).

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

/// ln(2 pi).
const LN_2PI: f32 = 1.837_877_1;

/// Log-density of `action` under a diagonal Gaussian with `mean` and `log_std` (one value per
/// dimension): the per-sample form of [`ActorCritic::log_prob`], for code that samples actions
/// outside the autodiff graph.
pub fn gaussian_log_prob(action: &[f32], mean: &[f32], log_std: &[f32]) -> f32 {
    action
        .iter()
        .zip(mean)
        .zip(log_std)
        .map(|((a, m), l)| {
            let z = (a - m) / l.exp();
            -0.5 * z * z - l - 0.5 * LN_2PI
        })
        .sum()
}

/// Actions drawn around `means` (one or more rows in order) with per-dimension standard
/// deviations `std` (row `i`'s element `k` gets `std[k]`): the one exploration sampler, used by
/// exploring players and by the learner's rollouts alike.
pub fn sample_gaussian(means: &[f32], std: &[f32], rng: &mut impl rand::Rng) -> Vec<f32> {
    use rand_distr::{Distribution, StandardNormal};
    means
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let z: f32 = StandardNormal.sample(rng);
            m + std[i % std.len()] * z
        })
        .collect()
}

/// Shape of an actor-critic.
#[derive(Config, Debug, PartialEq)]
pub struct ActorCriticConfig {
    /// Observation features.
    pub obs_dim: usize,
    /// Action dimensions.
    pub act_dim: usize,
    /// Hidden layer widths of both networks (TTRL: [512, 512, 128]).
    #[config(default = "vec![512, 512, 128]")]
    pub hidden: Vec<usize>,
    /// Initial log standard deviation of the Gaussian head (std 1.0, rsl_rl's init_noise_std).
    #[config(default = 0.0)]
    pub init_log_std: f64,
    /// Scale of the actor's output layer at initialisation (1: the default init). A residual
    /// policy starts near 0 (0.01), so its first actions are the planner's.
    #[config(default = 1.0)]
    pub actor_out_scale: f64,
    /// Input features of the online ball predictor (0: none). The flat predictive family
    /// carries one: an MLP from a short ball history to the ball's future position, trained by
    /// regression beside the policy (the k1_tt report's predictor runner).
    #[config(default = 0)]
    pub predictor_in: usize,
    /// Hidden layers of the ball predictor ([`PREDICTOR_HIDDEN`]).
    #[config(default = "PREDICTOR_HIDDEN.to_vec()")]
    pub predictor_hidden: Vec<usize>,
}

/// Hidden layers of the ball predictor (PHYSICS.md: MLP [64, 64]).
pub const PREDICTOR_HIDDEN: [usize; 2] = [64, 64];

/// Outputs of the ball predictor: the ball's displacement over the prediction horizon (m, own
/// frame).
pub const PREDICTOR_OUT: usize = 3;

/// An MLP with ELU between layers and a linear output.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
}

/// ELU (alpha 1) as `relu(x) + exp(-relu(-x)) - 1`: the same function as `burn::nn::Elu`, built
/// from vectorised element-wise ops. Burn's own (`mask_where` over `exp(x) - 1`) spends most
/// of its time in a scalar, branching select on this CPU backend; measured by
/// `learner bench-vs-torch` (`docs/learner.md`).
pub fn elu(x: Tensor<2>) -> Tensor<2> {
    let neg_part = burn::tensor::activation::relu(x.clone().neg()).neg();
    burn::tensor::activation::relu(x) + neg_part.exp().sub_scalar(1.0)
}

impl Mlp {
    /// Layers `input -> hidden... -> output`, burn's default initialisation.
    pub fn new(input: usize, hidden: &[usize], output: usize, device: &Device) -> Self {
        let mut dims = vec![input];
        dims.extend_from_slice(hidden);
        dims.push(output);
        Self {
            layers: dims
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
        }
    }

    /// Input features.
    pub fn input_dim(&self) -> usize {
        self.layers[0].weight.val().dims()[0]
    }

    /// `[batch, input]` to `[batch, output]`.
    pub fn forward(&self, mut x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(x);
            if i < last {
                x = elu(x);
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elu_is_burns_elu() {
        let device = Device::default();
        let x = Tensor::<2>::from_data(
            TensorData::new(vec![-3.0f32, -1.0, -0.1, 0.0, 0.1, 2.0], [2, 3]),
            &device,
        );
        let ours: Vec<f32> = elu(x.clone()).into_data().try_to_vec().unwrap();
        let theirs: Vec<f32> = burn::nn::EluConfig::new()
            .init()
            .forward(x)
            .into_data()
            .try_to_vec()
            .unwrap();
        for (a, b) in ours.iter().zip(&theirs) {
            assert!((a - b).abs() < 1e-6, "{ours:?} vs {theirs:?}");
        }
    }
}

/// The actor and critic.
#[derive(Module, Debug)]
pub struct ActorCritic {
    actor: Mlp,
    critic: Mlp,
    log_std: Param<Tensor<1>>,
    /// The ball predictor of a predictive policy (trained by regression, outside PPO's loss).
    predictor: Option<Mlp>,
}

impl ActorCriticConfig {
    /// A freshly initialised network on `device`.
    pub fn init(&self, device: &Device) -> ActorCritic {
        let mut actor = Mlp::new(self.obs_dim, &self.hidden, self.act_dim, device);
        if self.actor_out_scale != 1.0
            && let Some(last) = actor.layers.last_mut()
        {
            last.weight =
                Param::from_tensor(last.weight.val().mul_scalar(self.actor_out_scale).detach());
            if let Some(b) = &last.bias {
                last.bias = Some(Param::from_tensor(b.val().mul_scalar(0.0).detach()));
            }
        }
        ActorCritic {
            actor,
            critic: Mlp::new(self.obs_dim, &self.hidden, 1, device),
            log_std: Param::from_tensor(
                Tensor::ones([self.act_dim], device).mul_scalar(self.init_log_std),
            ),
            predictor: (self.predictor_in > 0).then(|| {
                Mlp::new(
                    self.predictor_in,
                    &self.predictor_hidden,
                    PREDICTOR_OUT,
                    device,
                )
            }),
        }
    }
}

impl ActorCritic {
    /// Action means, `[batch, act_dim]`.
    pub fn mean(&self, obs: Tensor<2>) -> Tensor<2> {
        self.actor.forward(obs)
    }

    /// State values, `[batch]`.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        self.critic.forward(obs).squeeze_dim(1)
    }

    /// The ball predictor, if this policy has one.
    pub fn predictor(&self) -> Option<&Mlp> {
        self.predictor.as_ref()
    }

    /// Replaces the ball predictor (the trainer fits it apart from PPO's loss).
    pub fn set_predictor(&mut self, p: Mlp) {
        self.predictor = Some(p);
    }

    /// The log standard deviations, `[act_dim]`.
    pub fn log_std(&self) -> Tensor<1> {
        self.log_std.val()
    }

    /// Log-density of `actions` under the Gaussian with `mean` and this network's std,
    /// `[batch]`.
    pub fn log_prob(&self, mean: Tensor<2>, actions: Tensor<2>) -> Tensor<1> {
        let log_std = self.log_std().unsqueeze_dim::<2>(0);
        let z = (actions - mean) / log_std.clone().exp();
        let per_dim = z.powi_scalar(2).mul_scalar(-0.5) - log_std - LN_2PI * 0.5;
        per_dim.sum_dim(1).squeeze_dim(1)
    }

    /// Entropy of the Gaussian (the same for every state), a scalar tensor `[1]`.
    pub fn entropy(&self) -> Tensor<1> {
        (self.log_std() + 0.5 * (1.0 + LN_2PI)).sum()
    }
}

#[cfg(test)]
mod batch_tests {
    use super::*;

    fn rows_of(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec().unwrap()
    }

    /// Batched inference (a worker answering its arenas together) must not change a match:
    /// every row's mean and value have the same bits alone and in a batch of any size.
    #[test]
    fn a_row_gets_the_same_bits_alone_and_in_a_batch() {
        let device = Device::default();
        let net = ActorCriticConfig::new(140, 32).init(&device);
        let rows: Vec<f32> = (0..16 * 140)
            .map(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
            .collect();
        let input = |lo: usize, hi: usize| {
            Tensor::from_data(
                TensorData::new(rows[lo * 140..hi * 140].to_vec(), [hi - lo, 140]),
                &device,
            )
        };
        let single: Vec<(Vec<f32>, Vec<f32>)> = (0..16)
            .map(|r| {
                let x = input(r, r + 1);
                (
                    rows_of(net.mean(x.clone())),
                    rows_of(net.value(x).unsqueeze_dim(1)),
                )
            })
            .collect();
        for n in 1..=16 {
            let x = input(0, n);
            let (mean, value) = (
                rows_of(net.mean(x.clone())),
                rows_of(net.value(x).unsqueeze_dim(1)),
            );
            for (r, (m, v)) in single.iter().enumerate().take(n) {
                assert_eq!(m[..], mean[r * 32..(r + 1) * 32], "mean, row {r} of {n}");
                assert_eq!(v[0], value[r], "value, row {r} of {n}");
            }
        }
    }
}
