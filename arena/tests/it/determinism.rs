//! Same build, config and seed: bit-identical events and final state; bad input changes nothing.

use arena::Controller;
use arena::batch::ArenaBatch;
use arena::config::ArenaConfig;
use arena::scripted::Tracker;
use arena::{Action, Arena, ArenaError, Event};

fn run(seed: u64, control_steps: usize) -> (Vec<Event>, Vec<u32>) {
    run_with(seed, control_steps, &ArenaConfig::default(), true).0
}

/// Tracker vs tracker; with `sparse` false, the stock dense mass-matrix assembly of rapier
/// (`Multibody::set_sparse_mass_matrix`). Also returns the state bits after every step.
#[allow(clippy::type_complexity)]
fn run_with(
    seed: u64,
    control_steps: usize,
    cfg: &ArenaConfig,
    sparse: bool,
) -> ((Vec<Event>, Vec<u32>), Vec<Vec<u32>>) {
    let mut arena = Arena::new(cfg.clone(), seed).unwrap();
    for side in arena::Side::BOTH {
        let mb = arena.world.humanoids[side.index()].multibody;
        if let Some(m) = arena.world.multibody_joints.get_multibody_mut(mb) {
            m.set_sparse_mass_matrix(sparse);
        }
    }
    let mut trace = vec![];
    let mut events = vec![];
    let robot = arena.robot().clone();
    let mut p = [Tracker::new(&robot, cfg), Tracker::new(&robot, cfg)];
    for _ in 0..control_steps {
        let o = arena.output();
        let a = [
            p[0].act(&o.obs[0], &o.mocap[0]),
            p[1].act(&o.obs[1], &o.mocap[1]),
        ];
        events.extend_from_slice(&arena.step(&a).unwrap().events);
        trace.push(state_bits(&arena));
    }
    ((events, state_bits(&arena)), trace)
}

#[test]
fn sparse_mass_matrix_is_bit_identical_to_rapiers_dense_one() {
    // The vendored rapier's one change (vendor/README.md) against its stock code path, on the
    // frozen world and on the whole robot, in carriage and floating mode: every step's state
    // has the same bits.
    let mut whole = ArenaConfig::default();
    whole.robot.freeze_joints = false;
    let mut floating = ArenaConfig::default();
    floating.robot.base_mode = arena::config::BaseMode::Floating;
    for cfg in [ArenaConfig::default(), whole, floating] {
        let (a, ta) = run_with(5, 120, &cfg, true);
        let (b, tb) = run_with(5, 120, &cfg, false);
        assert!(!a.0.is_empty());
        assert_eq!(a, b);
        for (k, (x, y)) in ta.iter().zip(&tb).enumerate() {
            assert_eq!(x, y, "state differs after control step {k}");
        }
    }
}

fn state_bits(arena: &Arena) -> Vec<u32> {
    let (p, v, w, _) = arena.ball_truth();
    let mut bits: Vec<u32> = p
        .iter()
        .chain(&v)
        .chain(&w)
        .map(|x| (*x as f32).to_bits())
        .collect();
    for o in &arena.output().obs {
        bits.extend(
            o.joint_pos
                .iter()
                .chain(&o.joint_vel)
                .chain(&o.paddle_pos)
                .map(|x| x.to_bits()),
        );
    }
    bits
}

#[test]
fn same_seed_same_events_and_state() {
    let (e1, s1) = run(7, 150);
    let (e2, s2) = run(7, 150);
    assert!(!e1.is_empty());
    assert_eq!(e1, e2);
    assert_eq!(s1, s2);
    let (e3, _) = run(8, 150);
    assert_ne!(e1, e3, "another seed gives another match");
}

#[test]
fn batch_results_do_not_depend_on_threads() {
    let cfg = ArenaConfig::default();
    let seeds = [3, 4, 5];
    let mut runs = vec![];
    for threads in [1, 2] {
        let mut batch = ArenaBatch::new(&cfg, &seeds, threads).unwrap();
        let robot = batch.arenas[0].robot().clone();
        let mut players: Vec<[Tracker; 2]> = seeds
            .iter()
            .map(|_| [Tracker::new(&robot, &cfg), Tracker::new(&robot, &cfg)])
            .collect();
        let mut events = vec![vec![]; seeds.len()];
        for _ in 0..100 {
            batch.step_with(&mut players, |p, a| {
                let o = a.output();
                [
                    p[0].act(&o.obs[0], &o.mocap[0]),
                    p[1].act(&o.obs[1], &o.mocap[1]),
                ]
            });
            for (i, a) in batch.arenas.iter().enumerate() {
                events[i].extend_from_slice(&a.output().events);
            }
        }
        let states: Vec<Vec<u32>> = batch.arenas.iter().map(state_bits).collect();
        runs.push((events, states));
    }
    assert_eq!(runs[0], runs[1]);
}

#[test]
fn bad_actions_are_errors_and_change_nothing() {
    let cfg = ArenaConfig::default();
    let mut a1 = Arena::new(cfg.clone(), 11).unwrap();
    let mut a2 = Arena::new(cfg, 11).unwrap();
    let good = crate::hold(&a1);
    let n = good[0].joint_targets.len();
    let mut nan = good.clone();
    nan[1].joint_targets[3] = f32::NAN;
    let mut inf = good.clone();
    inf[0].base_target[1] = f32::INFINITY;
    let mut far = good.clone();
    far[0].joint_targets[0] = 10.0;
    let mut base_far = good.clone();
    base_far[1].base_target[0] = 5.0;
    let mut short = good.clone();
    short[0].joint_targets.truncate(n - 1);
    for _ in 0..30 {
        a1.step(&good).unwrap();
        a2.step(&good).unwrap();
    }
    let before = state_bits(&a1);
    assert!(matches!(
        a1.step(&nan),
        Err(ArenaError::ActionNotFinite { player: 1, .. })
    ));
    assert!(matches!(
        a1.step(&inf),
        Err(ArenaError::ActionNotFinite { player: 0, .. })
    ));
    assert!(matches!(
        a1.step(&far),
        Err(ArenaError::ActionOutOfRange { player: 0, .. })
    ));
    assert!(matches!(
        a1.step(&base_far),
        Err(ArenaError::ActionOutOfRange { player: 1, .. })
    ));
    assert!(matches!(
        a1.step(&short),
        Err(ArenaError::ActionShape { player: 0, .. })
    ));
    assert_eq!(state_bits(&a1), before);
    for _ in 0..30 {
        a1.step(&good).unwrap();
        a2.step(&good).unwrap();
    }
    assert_eq!(
        state_bits(&a1),
        state_bits(&a2),
        "rejected actions left no trace"
    );
    let _: Action = good[0].clone();
}
