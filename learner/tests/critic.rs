//! The critic learns returns of the size the event rewards give (about 100): with returns
//! normalised, the explained variance passes 0.8 within a bounded number of updates and stays
//! there; with the raw returns and a value clip of 0.2 in their units it gets there later (the
//! clip holds each sample's value within 0.2 of the rollout's, but the shared weights leak past
//! it). A league learner's critic fits as well when every sample was drawn by a version
//! that stays old (its values are that version's): the value clip is around the learner's own
//! critic as each update starts, not around the stale values.

use burn::prelude::*;
use learner::ppo::{Ppo, PpoConfig, Rollout, Transition};
use player::policy::{ActorCritic, ActorCriticConfig, gaussian_log_prob};

const OD: usize = 8;
const AD: usize = 2;
const ENVS: usize = 64;

/// One-step episodes whose return is `100 + 30 * obs[0] - 20 * obs[1]`.
fn rollout(model: &ActorCritic, ppo: &Ppo, t0: usize, device: &Device) -> Rollout {
    let vn = ppo.value_norm();
    let log_std: Vec<f32> = model.log_std().into_data().try_to_vec().unwrap();
    let mut r = Rollout::new(ENVS, OD, AD, log_std.clone());
    for t in t0..t0 + 16 {
        let obs: Vec<f32> = (0..ENVS * OD)
            .map(|i| (((i * 37 + t * 101) % 199) as f32 / 99.0) - 1.0)
            .collect();
        let x = Tensor::<2>::from_data(TensorData::new(obs.clone(), [ENVS, OD]), device);
        let mean: Vec<f32> = model.mean(x.clone()).into_data().try_to_vec().unwrap();
        let head: Vec<f32> = model.value(x).into_data().try_to_vec().unwrap();
        let steps: Vec<Transition> = (0..ENVS)
            .map(|e| {
                let o = &obs[e * OD..(e + 1) * OD];
                Transition {
                    obs: o,
                    action: &mean[e * AD..(e + 1) * AD],
                    mean: &mean[e * AD..(e + 1) * AD],
                    log_prob: gaussian_log_prob(
                        &mean[e * AD..(e + 1) * AD],
                        &mean[e * AD..(e + 1) * AD],
                        &log_std,
                    ),
                    value: vn.mean + vn.std * head[e],
                    reward: 100.0 + 30.0 * o[0] - 20.0 * o[1],
                    done: true,
                    timeout_value: None,
                }
            })
            .collect();
        r.push_step(&steps, 0.95).unwrap();
    }
    r.last_values = vec![0.0; ENVS];
    r
}

/// Explained variance of each of `updates` updates.
fn train(cfg: PpoConfig, updates: usize) -> Vec<f32> {
    let device = Device::default().autodiff();
    let mut model = ActorCriticConfig::new(OD, AD)
        .with_hidden(vec![64, 64])
        .with_init_log_std(-1.0)
        .with_actor_out_scale(0.01)
        .init(&device);
    let mut ppo = Ppo::new(cfg);
    let mut ev = vec![];
    for u in 0..updates {
        let r = rollout(&model, &ppo, 16 * u, &device);
        let (next, s) = ppo.update(model, &r, &device).unwrap();
        model = next;
        ev.push(s.explained_variance);
    }
    ev
}

#[test]
fn the_critic_explains_returns_of_about_100() {
    let ev = train(PpoConfig::default(), 30);
    println!("normalised returns: explained variance {ev:?}");
    assert!(
        ev[20..].iter().all(|&e| e > 0.8),
        "explained variance {ev:?}"
    );
    // The old critic: raw returns, value clip 0.2 in their units.
    let raw = train(
        PpoConfig {
            normalize_returns: false,
            ..PpoConfig::default()
        },
        30,
    );
    println!("raw returns: explained variance {raw:?}");
    let first = |v: &[f32]| v.iter().position(|&e| e > 0.8).unwrap_or(v.len());
    assert!(first(&ev) <= 10, "{ev:?}");
    assert!(first(&raw) > first(&ev), "{raw:?} against {ev:?}");
}

/// The learner's own critic's explained variance on a rollout (de-normalised by `ppo`'s scale).
fn own_ev(model: &ActorCritic, ppo: &Ppo, r: &Rollout, device: &Device) -> f32 {
    let n = r.obs.len() / OD;
    let x = Tensor::<2>::from_data(TensorData::new(r.obs.clone(), [n, OD]), device);
    let head: Vec<f32> = model.value(x).into_data().try_to_vec().unwrap();
    let vn = ppo.value_norm();
    let mean = r.rewards.iter().sum::<f32>() / n as f32;
    let var = r.rewards.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / n as f32;
    let err = r
        .rewards
        .iter()
        .zip(&head)
        .map(|(y, h)| (y - (vn.mean + vn.std * h)).powi(2))
        .sum::<f32>()
        / n as f32;
    1.0 - err / var
}

#[test]
fn the_critic_fits_samples_drawn_by_a_version_that_stays_old() {
    let device = Device::default().autodiff();
    let init = || {
        ActorCriticConfig::new(OD, AD)
            .with_hidden(vec![64, 64])
            .with_init_log_std(-1.0)
            .with_actor_out_scale(0.01)
            .init(&device)
    };
    // The behaviour version never changes: its values stay its fresh critic's (about 0, far
    // from returns of about 100).
    let behaviour = init();
    let frozen = Ppo::new(PpoConfig::default());
    let mut model = init();
    let mut ppo = Ppo::new(PpoConfig::default());
    let mut ev = vec![];
    for u in 0..30 {
        let r = rollout(&behaviour, &frozen, 16 * u, &device);
        let (next, _) = ppo.update(model, &r, &device).unwrap();
        model = next;
        ev.push(own_ev(&model, &ppo, &r, &device));
    }
    println!("the learner's critic on stale samples: explained variance {ev:?}");
    assert!(ev[20..].iter().all(|&e| e > 0.8), "{ev:?}");
}
