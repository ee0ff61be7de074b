//! How the rallies of an evaluation arena end, by who won and why: the player given on the
//! command line on both sides (as `league eval` plays it) in `narrowed` arenas, tallied over
//! the first SERVES serves of seed 777000. Points a receiver wins without a valid return are
//! the ones `league eval`'s failure breakdown does not list.
//!
//! `cargo run --release -p worker --example rally_reasons -- SERVES PLAYER`

use arena::{Arena, RallyResult};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let serves: usize = args.next().unwrap_or_else(|| "200".into()).parse()?;
    let name = args.next().unwrap_or_else(|| "planner".into());
    let cfg = worker::eval::condition("narrowed")?;
    let spec = player::PlayerSpec::parse(&name).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    let mut arena = Arena::new(cfg.clone(), 777_000)?;
    let robot = arena.robot().clone();
    let build = |seed| {
        spec.build(&robot, &cfg, seed)
            .map_err(|e| anyhow::anyhow!("{e}"))
    };
    let mut players = [build(1)?, build(2)?];
    let mut tally = std::collections::BTreeMap::<String, u32>::new();
    let mut seen = 0;
    while seen < serves {
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        for r in &arena.step(&a)?.rallies {
            seen += 1;
            let key = match r.result {
                RallyResult::Point { winner, reason } => format!(
                    "{} wins, {reason:?}, receiver contact {}",
                    if winner == r.server {
                        "server"
                    } else {
                        "receiver"
                    },
                    r.receiver_contact
                ),
                RallyResult::Let { reason } => format!("let {reason:?}"),
            };
            *tally.entry(key).or_default() += 1;
        }
    }
    for (k, n) in &tally {
        println!("{n:>5}  {k}");
    }
    Ok(())
}
