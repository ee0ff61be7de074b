//! A checkpoint's valid-return rate when it acts with its Gaussian's mean (as `league eval`
//! plays it) and when it samples its actions (as in training), on the same serves: both
//! sides the policy, seed 777000, SERVES serves per row, under each CONDITION given. Each row
//! also gives the blade at the receiver's first legal contact (the physics step before it, own
//! frame: x toward the opponent), median speed and forward velocity, for the contacts that
//! became valid returns and for the others.
//!
//! `cargo run --release -p worker --example sampled_eval -- CKPT SERVES CONDITION...`

use arena::Arena;
use arena::Controller;
use arena::referee::EventKind;
use player::learned::{Checkpoint, PolicyPlayer};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("a checkpoint file"))?;
    let serves: u32 = args.next().unwrap_or_else(|| "300".into()).parse()?;
    let bytes = std::fs::read(&path)?;
    let device = Default::default();
    for condition in args {
        let cfg = worker::eval::condition(&condition)?;
        for sampled in [false, true] {
            let mut arena = Arena::new(cfg.clone(), 777_000)?;
            let robot = arena.robot().clone();
            let player = |seed: u64| -> anyhow::Result<PolicyPlayer> {
                let ckpt = Checkpoint::from_bytes(&bytes, None, &device)?;
                let p = PolicyPlayer::new(ckpt, &robot, &cfg, seed)?;
                Ok(if sampled { p.exploring(seed) } else { p })
            };
            let mut players = [player(1)?, player(2)?];
            let (mut received, mut contact, mut valid) = (0u32, 0u32, 0u32);
            // The blade (speed, forward velocity) at the rally's first legal contact, and the
            // contacts' blades by whether the rally became a valid return.
            let mut first: Option<(f32, f32)> = None;
            let mut last_truth: Option<arena::obs::TruthSample> = None;
            let (mut at_valid, mut at_other) = (Vec::new(), Vec::new());
            while received < serves {
                let o = arena.output();
                let a = [
                    players[0].act(&o.obs[0], &o.mocap[0]),
                    players[1].act(&o.obs[1], &o.mocap[1]),
                ];
                let out = arena.step(&a)?;
                for e in &out.events {
                    if let EventKind::Contact {
                        player,
                        legal: true,
                    } = e.kind
                        && first.is_none()
                    {
                        let before = out.truth.iter().rev().find(|t| t.step < e.step);
                        if let Some(t) = before.or(last_truth.as_ref()) {
                            let v = t.paddle[player.index()][2];
                            let speed = v.iter().map(|x| x * x).sum::<f32>().sqrt();
                            first = Some((speed, v[0] * player.sign()));
                        }
                    }
                }
                last_truth = out.truth.last().copied();
                for r in &out.rallies {
                    let blade = first.take();
                    if matches!(r.result, arena::RallyResult::Let { .. }) {
                        continue;
                    }
                    received += 1;
                    contact += u32::from(r.receiver_contact);
                    valid += u32::from(r.receiver_valid_return);
                    if let Some(b) = blade {
                        if r.receiver_valid_return {
                            at_valid.push(b);
                        } else {
                            at_other.push(b);
                        }
                    }
                }
            }
            let blade = |v: &mut Vec<(f32, f32)>| -> String {
                if v.is_empty() {
                    return "-".into();
                }
                let median = |x: &mut Vec<f32>| {
                    x.sort_by(f32::total_cmp);
                    x[x.len() / 2]
                };
                let mut speed: Vec<f32> = v.iter().map(|b| b.0).collect();
                let mut vx: Vec<f32> = v.iter().map(|b| b.1).collect();
                format!(
                    "{} contacts, speed {:.2} m/s, vx {:+.2} m/s",
                    v.len(),
                    median(&mut speed),
                    median(&mut vx)
                )
            };
            let pct = |x: u32| 100.0 * f64::from(x) / f64::from(received);
            println!(
                "{condition:<9} {:<8}: serves {received}  contact {:>5.1} %  valid return {:>4.1} % ({valid})  blade at valid: {}  at others: {}",
                if sampled { "sampled" } else { "mean" },
                pct(contact),
                pct(valid),
                blade(&mut at_valid),
                blade(&mut at_other)
            );
        }
    }
    Ok(())
}
