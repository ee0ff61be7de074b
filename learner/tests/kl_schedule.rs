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

/// The synthetic problem's policy: small outputs, std e^-1.
fn net(device: &Device) -> player::policy::ActorCritic {
    ActorCriticConfig::new(20, 4)
        .with_hidden(vec![64, 64])
        .with_init_log_std(-1.0)
        .with_actor_out_scale(0.01)
        .init(device)
}

#[test]
fn the_kl_is_zero_for_an_unmoved_policy_and_a_small_kl_raises_the_rate() {
    let device = Device::default().autodiff();
    let model = net(&device);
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

/// The synthetic problem's update at a fixed rate from a fresh rollout of `model`: the KL at
/// its end.
fn kl_at_fixed_rate(model: &player::policy::ActorCritic, lr: f64, device: &Device) -> f32 {
    let r = rollout(model, device);
    let mut ppo = Ppo::new(PpoConfig {
        lr,
        lr_bounds: [lr, lr],
        ..PpoConfig::default()
    });
    ppo.update(model.clone(), &r, device).unwrap().1.kl
}

#[test]
fn the_rate_settles_near_the_fixed_rate_that_meets_the_kl_target_and_stays_off_the_floor() {
    let device = Device::default().autodiff();
    let model = net(&device);
    let cfg = PpoConfig::default();
    // 30 adaptive updates, each from a fresh rollout of the current policy.
    let mut ppo = Ppo::new(cfg.clone());
    let mut m = model;
    let (mut rates, mut kls) = (vec![], vec![]);
    for _ in 0..30 {
        let r = rollout(&m, &device);
        let (next, s) = ppo.update(m, &r, &device).unwrap();
        m = next;
        rates.push(s.lr_used);
        kls.push(s.kl);
        assert!(s.kl_max >= s.kl && s.epochs == cfg.epochs, "{s:?}");
    }
    // The fixed rate whose update of the policy as it now is ends at the KL target, by
    // bisection in log space.
    let (mut lo, mut hi) = (1e-7f64.ln(), 1e-1f64.ln());
    for _ in 0..16 {
        let mid = 0.5 * (lo + hi);
        if kl_at_fixed_rate(&m, mid.exp(), &device) > cfg.kl_target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let target_rate = (0.5 * (lo + hi)).exp();
    let last = *rates.last().unwrap();
    println!("fixed rate for the target {target_rate:.2e}; adaptive rates {rates:?}; kl {kls:?}");
    assert!(
        last > target_rate / 3.0 && last < target_rate * 3.0,
        "settled at {last:.2e}, the target's rate is {target_rate:.2e}"
    );
    let floor = cfg.lr_bounds[0];
    assert!(
        rates.iter().all(|&r| r > 2.0 * floor),
        "decayed to the floor: {rates:?}"
    );
    // And the update's KL stays near its target once settled.
    assert!(
        kls[20..]
            .iter()
            .all(|&k| k > 0.2 * cfg.kl_target && k < 4.0 * cfg.kl_target),
        "{kls:?}"
    );
}

#[test]
fn an_early_stop_ends_the_update_when_the_kl_passes_its_multiple() {
    let device = Device::default().autodiff();
    let model = net(&device);
    let r = rollout(&model, &device);
    // A rate far too high: the first epoch already passes 1.5 times the target.
    let mut ppo = Ppo::new(PpoConfig {
        lr: 1e-2,
        kl_stop: Some(1.5),
        ..PpoConfig::default()
    });
    let (_, s) = ppo.update(model, &r, &device).unwrap();
    assert!(s.epochs < 5 && s.kl > 1.5 * 0.01, "{s:?}");
    assert!(s.lr < 1e-2, "and the next rate is lower: {s:?}");
}
