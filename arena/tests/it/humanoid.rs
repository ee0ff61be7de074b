//! Robots load, hold their stance, stand in floating mode.

use arena::config::{ArenaConfig, BaseMode};
use arena::{Arena, Observation};

use crate::hold;

#[test]
fn both_robots_load_with_their_joint_counts() {
    for (robot, n) in [("g1", 29), ("k1", 22)] {
        let mut cfg = ArenaConfig::default();
        cfg.robot.name = robot.into();
        let arena = Arena::new(cfg, 0).unwrap();
        assert_eq!(arena.robot().num_joints(), n);
        assert_eq!(arena.output().obs[0].joint_pos.len(), n);
        let mut flat = vec![0.0; Observation::flat_len(n)];
        arena.output().obs[1].write_flat(&mut flat);
        assert!(flat.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn carriage_stance_is_held_within_one_degree() {
    for robot in ["g1", "k1"] {
        let mut cfg = ArenaConfig::default();
        cfg.robot.name = robot.into();
        cfg.serve.first_delay_s = 100.0; // no ball
        let mut arena = Arena::new(cfg, 0).unwrap();
        let a = hold(&arena);
        for _ in 0..75 {
            arena.step(&a).unwrap();
        }
        let stance = arena.robot().stance();
        for o in &arena.output().obs {
            for (k, (&q, &s)) in o.joint_pos.iter().zip(&stance).enumerate() {
                let err_deg = (q - s).abs().to_degrees();
                let name = &arena.robot().joints[k].name;
                assert!(err_deg < 1.0, "{robot} {name}: {err_deg:.2} deg off stance");
            }
        }
    }
}

#[test]
fn floating_humanoid_stays_upright_for_a_second() {
    let mut cfg = ArenaConfig::default();
    cfg.robot.base_mode = BaseMode::Floating;
    cfg.serve.first_delay_s = 100.0;
    let mut arena = Arena::new(cfg, 0).unwrap();
    let a = hold(&arena);
    let h0 = arena.output().obs[0].base_pos[2];
    for _ in 0..50 {
        arena.step(&a).unwrap();
    }
    for o in &arena.output().obs {
        assert!(
            o.gravity_base[2] < -0.95,
            "tilted: gravity in base frame {:?}",
            o.gravity_base
        );
        assert!(
            o.base_pos[2] > 0.85 * h0,
            "fell: pelvis at {} m (start {h0} m)",
            o.base_pos[2]
        );
    }
}
