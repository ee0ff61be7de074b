//! Robots load, hold their stance, stand in floating mode.

use arena::Side;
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

#[test]
fn frozen_joints_hold_the_stance_and_ignore_their_targets() {
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 100.0;
    let mut arena = Arena::new(cfg.clone(), 0).unwrap();
    let robot = arena.robot().clone();
    let live = arena.output().obs[0].joint_live.clone();
    assert_eq!(live.len(), robot.num_joints());
    for (j, info) in robot.joints.iter().enumerate() {
        assert_eq!(
            live[j],
            !robot.spec.frozen_joints.contains(&info.name),
            "{}",
            info.name
        );
    }
    assert_eq!(
        live.iter().filter(|&&l| l).count(),
        10,
        "g1: waist 3 + paddle arm 7"
    );
    // Targets far from the stance: frozen joints stay put, live ones move.
    let stance = robot.stance();
    let mut a = crate::hold(&arena);
    for (j, info) in robot.joints.iter().enumerate() {
        a[0].joint_targets[j] = (stance[j] as f64 + 0.4).min(info.upper) as f32;
    }
    for _ in 0..25 {
        arena.step(&a).unwrap();
    }
    let o = &arena.output().obs[0];
    for (j, info) in robot.joints.iter().enumerate() {
        if live[j] {
            assert!(
                (o.joint_pos[j] - stance[j]).abs() > 0.1,
                "{} did not move",
                info.name
            );
        } else {
            assert_eq!(o.joint_pos[j], stance[j], "{}", info.name);
            assert_eq!(o.joint_vel[j], 0.0, "{}", info.name);
        }
    }
    // Floating mode simulates every joint.
    cfg.robot.base_mode = BaseMode::Floating;
    let arena = Arena::new(cfg, 0).unwrap();
    assert!(arena.output().obs[0].joint_live.iter().all(|&l| l));
}

#[test]
fn observed_velocities_are_the_observed_joints_and_carriage() {
    // Each live joint's observed velocity is the relative angular velocity of its child and
    // parent bodies about its axis, and the carriage's is the pelvis frame's velocity in the own
    // frame: computed from the bodies, independently of the DoF indexing (stale indices once
    // made every observed velocity another coordinate's).
    use arena::rapier3d::math::Vector;
    use arena::world::JointRef;
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 100.0;
    let mut arena = Arena::new(cfg, 0).unwrap();
    let robot = arena.robot().clone();
    let mut a = crate::hold(&arena);
    for &k in robot.right_arm.iter().chain(&robot.waist) {
        a[0].joint_targets[k] += 0.3;
    }
    a[0].base_target = [0.2, 0.3, 0.2];
    let mut moving = 0;
    for _ in 0..25 {
        arena.step(&a).unwrap();
        let o = arena.output().obs[0].clone();
        let blade_before = arena.world.humanoids[0].blade_state(&arena.world.bodies).1;
        arena.world.sync_link_velocities(Side::A);
        let w = &arena.world;
        // The arena keeps the blade's body in step with the coordinates.
        let blade = w.humanoids[0].blade_state(&w.bodies).1;
        assert!((blade - blade_before).length() < 1e-4 * (1.0 + blade.length()));
        let h = &w.humanoids[0];
        let mb = w.multibody_joints.get_multibody(h.multibody).unwrap();
        for (k, j) in h.joints.iter().enumerate() {
            let JointRef::Live { link, .. } = *j else {
                continue;
            };
            let l = mb.link(link).unwrap();
            let parent = mb.link(l.parent_id().unwrap()).unwrap();
            let (c, p) = (
                &w.bodies[l.rigid_body_handle()],
                &w.bodies[parent.rigid_body_handle()],
            );
            let axis = (c.position().rotation * l.joint().data.local_frame2.rotation) * Vector::X;
            let rel = (c.angvel() - p.angvel()).dot(axis);
            assert!(
                (rel - o.joint_vel[k]).abs() < 1e-3 + 1e-3 * rel.abs(),
                "{}: bodies say {rel}, observed {}",
                robot.joints[k].name,
                o.joint_vel[k]
            );
            moving += usize::from(rel.abs() > 0.5);
        }
        let pelvis = &w.bodies[h.base_body];
        let v = h.frame.rotation.inverse() * pelvis.velocity_at_point(pelvis.translation());
        let yaw_rate = pelvis.angvel().z;
        for (k, body) in [v.x, v.y, yaw_rate].into_iter().enumerate() {
            assert!(
                (body - o.carriage_vel[k]).abs() < 1e-3 + 1e-3 * body.abs(),
                "carriage {k}: bodies say {body}, observed {}",
                o.carriage_vel[k]
            );
        }
    }
    assert!(moving > 20, "the arm moved: {moving} fast samples");
}

#[test]
fn the_upright_pose_turns_the_blade_toward_the_opponent_within_the_joint_limits() {
    for robot in ["g1", "k1"] {
        let mut cfg = ArenaConfig::default();
        cfg.robot.name = robot.into();
        let arena = Arena::new(cfg.clone(), 0).unwrap();
        let model = arena.robot();
        let chain = arena::kinematics::PaddleChain::new(model, model.spec.carriage_height_m);
        let as_f64 = |q: &[f32]| q.iter().map(|&x| x as f64).collect::<Vec<f64>>();
        let stance = chain.forward(&as_f64(&model.stance()), [0.0; 3]);
        let pose = arena::scripted::upright_pose(model, &cfg);
        let upright = chain.forward(&as_f64(&pose), [0.0; 3]);
        assert!(
            stance.normal.x < 0.5,
            "{robot}: the stance already faces the opponent"
        );
        // g1's 7-joint arm reaches the normal; k1's shorter chain only turns toward it.
        let want = nalgebra::Vector3::new(1.0, 0.0, 0.25).normalize();
        let min_dot = if robot == "g1" { 0.95 } else { 0.7 };
        assert!(
            upright.normal.dot(&want) > min_dot
                && upright.normal.dot(&want) > stance.normal.dot(&want),
            "{robot}: upright normal {:?}",
            upright.normal
        );
        assert!(
            upright.pos.z >= cfg.table.height_m + 0.1,
            "{robot}: blade below the table"
        );
        for (j, &q) in model.joints.iter().zip(&pose) {
            assert!(
                (j.lower as f32..=j.upper as f32).contains(&q),
                "{robot} {}: {q} outside its limits",
                j.name
            );
        }
    }
}
