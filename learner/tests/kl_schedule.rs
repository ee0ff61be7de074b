//! The KL divergence an update reports and the learning rate it adapts: zero KL when the policy
//! does not move, and a rate that rises while the KL stays under half its target.

use burn::prelude::*;
use learner::ppo::{Ppo, PpoConfig, Rollout, Transition};
use player::policy::{ActorCriticConfig, gaussian_log_prob};

fn rollout(model: &player::policy::ActorCritic, device: &Device) -> Rollout {
    let (od, ad, envs) = (20, 4, 64);
    let log_std: Vec<f32> = model.log_std().into_data().try_to_vec().unwrap();
    let mut r = Rollout::new(envs, od, ad, log_std.clone());
    for t in 0..24 {
        let obs: Vec<f32> = (0..envs * od)
            .map(|i| (((i + t * 7) * 31 % 97) as f32 / 48.0) - 1.0)
            .collect();
        let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [envs, od]), device);
        let mean: Vec<f32> = model.mean(x.clone()).into_data().try_to_vec().unwrap();
        let value: Vec<f32> = model.value(x).into_data().try_to_vec().unwrap();
        let act: Vec<f32> = mean
            .iter()
            .enumerate()
            .map(|(i, m)| m + 0.3 * (((i * 13 + t) % 7) as f32 - 3.0) / 3.0)
            .collect();
        let row = |v: &[f32], e: usize| v[e * ad..(e + 1) * ad].to_vec();
        let (acts, means): (Vec<Vec<f32>>, Vec<Vec<f32>>) =
            (0..envs).map(|e| (row(&act, e), row(&mean, e))).unzip();
        let steps: Vec<Transition> = (0..envs)
            .map(|e| Transition {
                obs: &obs[e * od..(e + 1) * od],
                action: &acts[e],
                mean: &means[e],
                log_prob: gaussian_log_prob(&acts[e], &means[e], &log_std),
                value: value[e],
                reward: (e % 3) as f32,
                done: t % 10 == 9,
                timeout_value: None,
            })
            .collect();
        r.push_step(&steps, 0.95).unwrap();
    }
    r.last_values = vec![0.0; envs];
    r
}

#[test]
fn the_kl_is_zero_for_an_unmoved_policy_and_a_small_kl_raises_the_rate() {
    let device = Device::default().autodiff();
    let model = ActorCriticConfig::new(20, 4)
        .with_hidden(vec![64, 64])
        .with_init_log_std(-1.0)
        .with_actor_out_scale(0.01)
        .init(&device);
    let r = rollout(&model, &device);
    let mut still = Ppo::new(PpoConfig {
        lr: 1e-12,
        lr_bounds: [1e-13, 1e-12],
        ..PpoConfig::default()
    });
    let (_, s) = still.update(model.clone(), &r, &device).unwrap();
    assert!(s.kl.abs() < 1e-6 && s.clip_fraction == 0.0, "{s:?}");
    let mut ppo = Ppo::new(PpoConfig {
        lr: 1e-5,
        ..PpoConfig::default()
    });
    let (_, s) = ppo.update(model, &r, &device).unwrap();
    assert!(s.kl > 0.0 && s.lr > 1e-5, "{s:?}");
}
