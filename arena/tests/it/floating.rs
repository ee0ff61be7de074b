//! Floating-base mode: falls are physics events the referee scores, the arena stands a fallen
//! humanoid back up, and pushes reach the pelvis.

use arena::config::{ArenaConfig, BaseMode};
use arena::obs::Action;
use arena::referee::{EventKind, PointReason, RallyResult};
use arena::{Arena, Side};

fn floating() -> ArenaConfig {
    let mut cfg = ArenaConfig::default();
    cfg.robot.base_mode = BaseMode::Floating;
    cfg
}

/// Holding the stance with the spec's gains, a floating g1 falls (the ankles are below
/// gravity's toppling stiffness): the referee emits a fall, the fallen side loses the rally in
/// play, the arena stands it back up where it started, and every fall is counted once.
#[test]
fn a_fall_is_an_event_costs_the_rally_and_the_humanoid_is_stood_back_up() {
    let mut cfg = floating();
    // Serves follow each other closely, so most falls happen in play.
    cfg.serve.interval_s = 0.1;
    let mut arena = Arena::new(cfg.clone(), 1).unwrap();
    let hold = Action::hold(&arena.robot().stance());
    let start = arena.output().obs[0].base_pos;
    let mut falls = Vec::new();
    let mut fall_points = 0;
    let mut stood = false;
    for _ in 0..(8.0 / cfg.physics.control_dt_s()) as usize {
        let out = arena.step(&[hold.clone(), hold.clone()]).unwrap();
        for e in &out.events {
            if let EventKind::Fall { player } = e.kind {
                falls.push(player);
            }
        }
        for r in &out.rallies {
            if let RallyResult::Point {
                reason: PointReason::Fall,
                ..
            } = r.result
            {
                fall_points += 1;
            }
        }
        let o = &out.obs[0];
        if o.falls > 0 && out.flags[0].fell {
            // The step that saw the fall ends with the humanoid back at its start, upright.
            let d: f32 = (0..3)
                .map(|k| (o.base_pos[k] - start[k]).powi(2))
                .sum::<f32>();
            assert!(d.sqrt() < 0.01, "stood up {} m from the start", d.sqrt());
            assert!(o.base_quat[3].abs() > 0.999, "upright after the stand-up");
            stood = true;
        }
    }
    assert!(
        stood,
        "a humanoid holding the stance falls and is stood back up"
    );
    let per_side = |s: Side| falls.iter().filter(|&&p| p == s).count() as u32;
    for side in Side::BOTH {
        assert_eq!(
            per_side(side),
            arena.output().obs[side.index()].falls,
            "{side:?}: one event per counted fall"
        );
        // Falling takes the better part of a second: a handful in 8 s, not one per step.
        assert!(
            per_side(side) <= 8,
            "{side:?} fell {} times",
            per_side(side)
        );
    }
    assert!(fall_points > 0, "a fall in play loses the rally");
}

/// A push on the pelvis moves the floating humanoid; the same push in carriage mode moves
/// nothing that the carriage holds.
#[test]
fn a_push_moves_the_pelvis() {
    let cfg = floating();
    let mut arena = Arena::new(cfg, 1).unwrap();
    let hold = Action::hold(&arena.robot().stance());
    arena.step(&[hold.clone(), hold.clone()]).unwrap();
    let v0 = arena.output().obs[0].base_lin_vel;
    arena.push_pelvis(Side::A, [0.0, 150.0, 0.0], 0.05);
    for _ in 0..3 {
        arena.step(&[hold.clone(), hold.clone()]).unwrap();
    }
    let v1 = arena.output().obs[0].base_lin_vel;
    let v1_b = arena.output().obs[1].base_lin_vel;
    assert!(v1[1] - v0[1] > 0.05, "pushed sideways: {v0:?} -> {v1:?}");
    assert!(
        v1_b[1].abs() < 0.05,
        "the other humanoid is not pushed: {v1_b:?}"
    );
}

/// `robot.freeze_free_arm` holds the free arm at its stance in floating mode (its joints not
/// live, reported at the stance whatever the action asks), leaves every other joint live, and
/// is left out of the serialised config while off, so older configs keep their hashes.
#[test]
fn the_free_arm_can_be_frozen_in_floating_mode() {
    let mut cfg = floating();
    let plain = cfg.hash();
    assert!(!cfg.to_toml().contains("freeze_free_arm"));
    cfg.robot.freeze_free_arm = true;
    assert_ne!(cfg.hash(), plain);
    let mut arena = Arena::new(cfg.clone(), 1).unwrap();
    let robot = arena.robot().clone();
    let stance = robot.stance();
    let free_arm: Vec<usize> = robot.left_arm.clone();
    assert!(!free_arm.is_empty());
    let mut act = Action::hold(&stance);
    for &k in &free_arm {
        act.joint_targets[k] = stance[k] + 0.5;
    }
    for _ in 0..25 {
        arena.step(&[act.clone(), act.clone()]).unwrap();
    }
    let o = &arena.output().obs[0];
    for k in 0..robot.num_joints() {
        assert_eq!(o.joint_live[k], !free_arm.contains(&k), "joint {k}");
    }
    for &k in &free_arm {
        assert!(
            (o.joint_pos[k] - stance[k]).abs() < 1e-6,
            "free-arm joint {k} moved"
        );
    }
}
