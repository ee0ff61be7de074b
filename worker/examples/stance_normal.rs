//! The blade's mean normal over the first 200 control steps of a `narrowed` arena, per player
//! kind given on the command line (side A; A's own frame is the world frame: x toward the
//! opponent, z up). With `idle` it is the stance every flat policy's actions are offsets from.
//!
//! `cargo run --release -p worker --example stance_normal -- idle tracker policy:FILE`

fn main() -> anyhow::Result<()> {
    let cfg = worker::eval::condition("narrowed")?;
    for name in std::env::args().skip(1) {
        let spec = player::PlayerSpec::parse(&name).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        let mut arena = arena::Arena::new(cfg.clone(), 5)?;
        let robot = arena.robot().clone();
        let build = |seed| {
            spec.build(&robot, &cfg, seed)
                .map_err(|e| anyhow::anyhow!("{name}: {e}"))
        };
        let mut players = [build(1)?, build(2)?];
        let (mut sum, mut n) = ([0.0f32; 3], 0);
        for _ in 0..200 {
            let o = arena.output();
            let a = [
                players[0].act(&o.obs[0], &o.mocap[0]),
                players[1].act(&o.obs[1], &o.mocap[1]),
            ];
            for t in &arena.step(&a)?.truth {
                for (s, x) in sum.iter_mut().zip(t.paddle[0][1]) {
                    *s += x;
                }
                n += 1;
            }
        }
        let mean = sum.map(|x| x / n.max(1) as f32);
        println!("{name}: mean blade normal (x, y, z) = {mean:.2?}");
    }
    Ok(())
}
