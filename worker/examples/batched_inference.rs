//! Measures batched inference on a worker: `--matches` policy-against-policy matches played at
//! once (one thread each, as a worker's slots are), with each player's own forward passes and
//! with one batched server for the shared checkpoint, alternating, `--repeats` times; prints the
//! median wall time of each and their ratio.
//!
//! `cargo run --release -p worker --example batched_inference -- --matches 4 --repeats 3`

use std::time::Instant;

use arena::ArenaConfig;
use arena::config::MatchFormat;
use burn::prelude::Device;
use player::learned::{Checkpoint, PolicySpec};
use proto::v1::{self, player_kind::Kind};
use worker::checkpoints::CheckpointCache;

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let (k, repeats) = (arg("--matches", 4), arg("--repeats", 3));
    let dir = tempfile::tempdir().expect("a temporary folder");
    let cache = CheckpointCache::new(dir.path());
    let n = arena::robot::RobotModel::load("g1")
        .expect("g1")
        .num_joints();
    let spec = PolicySpec::hierarchical("g1", n, vec![512, 512, 128]);
    let sha = cache
        .put(
            &Checkpoint::init(spec, &Device::default())
                .to_bytes()
                .expect("bytes"),
        )
        .expect("cached");
    let mut cfg = ArenaConfig::default();
    cfg.rules.format = MatchFormat::FirstTo { points: 3 };
    let side = |id: &str| v1::MatchSide {
        player_id: id.into(),
        version: 1,
        kind: Some(v1::PlayerKind {
            kind: Some(Kind::Policy(v1::PolicyParams {
                checkpoint_sha256: sha.clone(),
            })),
        }),
    };
    let specs: Vec<v1::MatchSpec> = (0..k)
        .map(|i| v1::MatchSpec {
            match_id: format!("m{i}"),
            sides: vec![side("a"), side("b")],
            seed: 100 + i as u64,
            config_hash: cfg.hash(),
            arena_config_toml: cfg.to_toml(),
            ..Default::default()
        })
        .collect();
    let run = |batched: bool| -> (f64, u64, u64) {
        let nets = if batched {
            worker::policy_nets(&specs, &cache)
        } else {
            worker::PolicyNets::new()
        };
        let t = Instant::now();
        std::thread::scope(|s| {
            for spec in &specs {
                let (cache, nets) = (&cache, &nets);
                s.spawn(move || worker::play_match_served(spec, cache, nets).expect("played"));
            }
        });
        let (b, r) = nets.values().next().map_or((0, 0), |n| n.stats());
        (t.elapsed().as_secs_f64(), b, r)
    };
    let (mut own, mut served) = (Vec::new(), Vec::new());
    let mut rows_per_batch = 0.0;
    for rep in 0..repeats {
        let (a, _, _) = run(false);
        let (b, batches, rows) = run(true);
        rows_per_batch = rows as f64 / batches.max(1) as f64;
        eprintln!(
            "[bench] repeat {}: own forward passes {a:.2} s, batched {b:.2} s ({rows_per_batch:.2} rows per batch)",
            rep + 1
        );
        own.push(a);
        served.push(b);
    }
    let (a, b) = (
        arena::tools::bench::median(own),
        arena::tools::bench::median(served),
    );
    println!(
        "{k} concurrent policy matches ([512, 512, 128] hierarchical, first to 3): own forward passes {a:.2} s, batched {b:.2} s (median of {repeats}); speed-up {:.2}x; {rows_per_batch:.2} rows per batch",
        a / b
    );
}
