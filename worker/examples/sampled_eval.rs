//! A checkpoint's valid-return rate when it acts with its Gaussian's mean (as `league eval`
//! plays it) and when it samples its actions (as in training), on the same serves: both
//! sides the policy, seed 777000, SERVES serves per row, under each CONDITION given.
//!
//! `cargo run --release -p worker --example sampled_eval -- CKPT SERVES CONDITION...`

use arena::Arena;
use arena::scripted::Controller;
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
            while received < serves {
                let o = arena.output();
                let a = [
                    players[0].act(&o.obs[0], &o.mocap[0]),
                    players[1].act(&o.obs[1], &o.mocap[1]),
                ];
                for r in &arena.step(&a)?.rallies {
                    if matches!(r.result, arena::RallyResult::Let { .. }) {
                        continue;
                    }
                    received += 1;
                    contact += u32::from(r.receiver_contact);
                    valid += u32::from(r.receiver_valid_return);
                }
            }
            let pct = |x: u32| 100.0 * f64::from(x) / f64::from(received);
            println!(
                "{condition:<9} {:<8}: serves {received}  contact {:>5.1} %  valid return {:>4.1} % ({valid})",
                if sampled { "sampled" } else { "mean" },
                pct(contact),
                pct(valid)
            );
        }
    }
    Ok(())
}
