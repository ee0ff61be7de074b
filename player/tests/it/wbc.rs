//! The whole-body controller's body model against rapier's own bodies, and the controller
//! holding a floating humanoid up.

use arena::config::{ArenaConfig, BaseMode};
use arena::rapier3d::prelude::*;
use arena::{Arena, Side};
use nalgebra::Vector3;
use player::PlayerSpec;
use player::wbc::body::BodyModel;

fn floating(robot: &str) -> ArenaConfig {
    let mut cfg = ArenaConfig::default();
    cfg.robot.base_mode = BaseMode::Floating;
    cfg.robot.name = robot.into();
    cfg
}

/// The humanoid's joint angles in the arena (robot order).
fn joint_angles(arena: &Arena, side: Side) -> Vec<f64> {
    arena.output().obs[side.index()]
        .joint_pos
        .iter()
        .map(|&q| q as f64)
        .collect()
}

/// Every link's pose relative to the pelvis, the total mass and the centre of mass: the model
/// against the rapier bodies the arena built from the same URDF, at the stance and after a
/// perturbation of every joint.
#[test]
fn the_body_model_matches_rapiers_bodies() {
    for robot in ["g1", "k1"] {
        let cfg = floating(robot);
        let mut arena = Arena::new(cfg, 3).unwrap();
        let model = BodyModel::new(arena.robot()).unwrap();
        // Perturb every live joint (rapier's coordinates) so the check is not of the stance
        // alone; a step settles the poses and mass properties.
        {
            let mb = arena.world.humanoids[0].multibody;
            let m = arena.world.multibody_joints.get_multibody_mut(mb).unwrap();
            let disp: Vec<f32> = (0..m.ndofs())
                .map(|k| {
                    if k < 6 {
                        0.0
                    } else {
                        0.05 * ((k % 5) as f32 - 2.0)
                    }
                })
                .collect();
            m.apply_displacements(&disp);
        }
        let hold = arena::obs::Action::hold(&arena.robot().stance());
        arena.step(&[hold.clone(), hold]).unwrap();
        let q = joint_angles(&arena, Side::A);
        let mut kin = model.kinematics();
        model.forward(&q, &mut kin);
        let pelvis = arena
            .link_poses(Side::A)
            .find(|(n, _)| *n == arena.robot().spec.base_link)
            .unwrap()
            .1;
        let names: Vec<String> = arena.link_poses(Side::A).map(|(n, _)| n.into()).collect();
        // Link frames: the arena's (world) brought into the pelvis frame.
        let mut checked = 0;
        for (name, pose) in arena.link_poses(Side::A) {
            let rel = pelvis.inverse() * pose;
            let k = model
                .link_index(name)
                .expect("every arena link is in the model");
            let m = kin.poses[k].translation.vector;
            let d = (Vector3::new(rel.translation.x, rel.translation.y, rel.translation.z)
                .cast::<f64>()
                - m)
                .norm();
            assert!(d < 2e-4, "{robot} link {name}: {d} m apart");
            checked += 1;
        }
        assert_eq!(checked, names.len(), "{robot}: every link checked");
        // Mass and centre of mass against rapier's bodies of humanoid A.
        let h = &arena.world.humanoids[0];
        let mb = &arena.world.multibody_joints[h.multibody];
        let (mut mass, mut moment) = (0.0f64, Vector3::zeros());
        for l in 0..mb.num_links() {
            let rb = &arena.world.bodies[mb.link(l).unwrap().rigid_body_handle()];
            let m = rb.mass() as f64;
            let c = rb.center_of_mass();
            mass += m;
            moment += Vector3::new(c.x as f64, c.y as f64, c.z as f64) * m;
        }
        let com_world = moment / mass;
        let com_rel = pelvis.inverse_transform_point(Vector::new(
            com_world.x as f32,
            com_world.y as f32,
            com_world.z as f32,
        ));
        let c = model.com(&kin);
        assert!(
            (model.total_mass() - mass).abs() < 1e-3 * mass,
            "{robot} mass {} vs rapier {mass}",
            model.total_mass()
        );
        let d = (Vector3::new(com_rel.x as f64, com_rel.y as f64, com_rel.z as f64) - c).norm();
        assert!(d < 5e-4, "{robot} centre of mass {d} m from rapier's");
    }
}

/// The centre of mass's jacobian against finite differences of the model's own centre of
/// mass, at a configuration away from the stance.
#[test]
fn the_centre_of_mass_jacobian_is_the_derivative_of_the_centre_of_mass() {
    let robot = arena::robot::RobotModel::load("g1").unwrap();
    let model = BodyModel::new(&robot).unwrap();
    let n = robot.num_joints();
    let q: Vec<f64> = (0..n).map(|k| 0.1 * ((k % 7) as f64 - 3.0)).collect();
    let mut kin = model.kinematics();
    model.forward(&q, &mut kin);
    let mut jac = vec![Vector3::zeros(); n];
    model.com_jacobian(&kin, &mut jac);
    let h = 1e-6;
    for j in 0..n {
        let mut qp = q.clone();
        qp[j] += h;
        model.forward(&qp, &mut kin);
        let cp = model.com(&kin);
        qp[j] -= 2.0 * h;
        model.forward(&qp, &mut kin);
        let cm = model.com(&kin);
        let fd = (cp - cm) / (2.0 * h);
        assert!((fd - jac[j]).norm() < 1e-6, "joint {j}: {fd} vs {}", jac[j]);
    }
}

/// Idle players on the whole-body controller stand a floating match's first 20 s (g1 and k1):
/// no fall, pelvis well above the fall height, feet where they stood.
#[test]
fn idle_players_on_the_whole_body_controller_stand() {
    for name in ["g1", "k1"] {
        let cfg = floating(name);
        let mut arena = Arena::new(cfg.clone(), 1).unwrap();
        let robot = arena.robot().clone();
        let mut players = [
            PlayerSpec::Idle.build(&robot, &cfg, 1).unwrap(),
            PlayerSpec::Idle.build(&robot, &cfg, 2).unwrap(),
        ];
        let steps = (20.0 / cfg.physics.control_dt_s()) as usize;
        for _ in 0..steps {
            let out = arena.output();
            let actions = [
                players[0].act(&out.obs[0], &out.mocap[0]),
                players[1].act(&out.obs[1], &out.mocap[1]),
            ];
            arena.step(&actions).unwrap();
        }
        let out = arena.output();
        let low = robot.spec.fall_pelvis_height_m + 0.1;
        for side in Side::BOTH {
            let o = &out.obs[side.index()];
            assert_eq!(o.falls, 0, "{name} {side:?} fell");
            assert!(
                f64::from(o.base_pos[2]) > low,
                "{name} {side:?} pelvis at {}",
                o.base_pos[2]
            );
            assert_eq!(o.foot_contact, [true, true], "{name} {side:?} feet");
        }
    }
}

/// A k1 asked for its base 0.1 m to the side steps there: the true pelvis settles within 5 cm
/// of the target, with no fall (`wbc-bench`'s step trial).
#[test]
fn a_k1_steps_to_a_base_target_beside_it() {
    use player::bench::wbc::{WbcBenchConfig, step_trial};
    let cfg = WbcBenchConfig {
        robot: "k1".into(),
        step_m: 0.1,
        ..Default::default()
    };
    for dir in [1.0, -1.0] {
        let t = step_trial(&cfg, dir, 0).unwrap();
        assert_eq!(t.falls, 0, "{t:?}");
        assert!(t.reached_s.is_some(), "{t:?}");
        assert!(t.final_error_m <= cfg.reach_m, "{t:?}");
    }
}

/// The upper-body rate limits: every waist and arm target a planner sends through the
/// whole-body controller moves at most its limit per control step, and two planners so
/// slowed, standing where they are (no footstep plans), play 20 s without a fall (measured:
/// 20 falls in 30 s without the limits; docs/results/floating.md).
#[test]
fn rate_limited_upper_bodies_keep_two_standing_planners_up() {
    use player::wbc::{WbcConfig, WholeBody};
    let cfg = floating("g1");
    let mut arena = Arena::new(cfg.clone(), 1).unwrap();
    let robot = arena.robot().clone();
    let wbc = WbcConfig {
        waist_rate_radps: Some(0.5),
        arm_rate_radps: Some(2.0),
        follow_base_target: false,
        ..WbcConfig::default()
    };
    let planner = PlayerSpec::parse("planner").unwrap();
    let mut players: Vec<WholeBody> = (0..2)
        .map(|s| {
            let inner = planner.build_upper(&robot, &cfg, s).unwrap();
            WholeBody::new(inner, wbc.clone(), &robot, &cfg).unwrap()
        })
        .collect();
    let dt = cfg.physics.control_dt_s();
    let limited: Vec<(usize, f64)> = (0..robot.num_joints())
        .filter_map(|j| {
            if robot.waist.contains(&j) {
                Some((j, 0.5 * dt))
            } else if robot.right_arm.contains(&j) || robot.left_arm.contains(&j) {
                Some((j, 2.0 * dt))
            } else {
                None
            }
        })
        .collect();
    let mut last: Option<[Vec<f32>; 2]> = None;
    let mut moved = 0.0f64;
    for _ in 0..(20.0 / dt) as usize {
        let out = arena.output();
        let actions = [
            arena::Controller::act(&mut players[0], &out.obs[0], &out.mocap[0]),
            arena::Controller::act(&mut players[1], &out.obs[1], &out.mocap[1]),
        ];
        if let Some(prev) = &last {
            for (i, a) in actions.iter().enumerate() {
                for &(j, max) in &limited {
                    let d = f64::from((a.joint_targets[j] - prev[i][j]).abs());
                    assert!(d <= max + 1e-6, "joint {j} moved {d} rad in a step");
                    moved = moved.max(d);
                }
            }
        }
        last = Some([
            actions[0].joint_targets.clone(),
            actions[1].joint_targets.clone(),
        ]);
        arena.step(&actions).unwrap();
    }
    assert!(moved > 0.0, "the planners moved their upper bodies");
    for side in Side::BOTH {
        assert_eq!(arena.output().obs[side.index()].falls, 0, "{side:?} fell");
    }
}

/// `player/wbc/play.toml` is what players play with, and `stepping.toml` the controller's
/// defaults.
#[test]
fn the_shipped_controller_files_hold_the_play_constants_and_the_defaults() {
    use player::wbc::WbcConfig;
    let read = |name: &str| -> WbcConfig {
        let path = format!("{}/wbc/{name}", env!("CARGO_MANIFEST_DIR"));
        toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
    };
    assert_eq!(read("play.toml"), WbcConfig::for_play());
    assert_eq!(read("stepping.toml"), WbcConfig::default());
    assert_eq!(
        read("play-capped.toml"),
        WbcConfig {
            strike_window_s: Some(0.6),
            strike_waist_rate_radps: Some(2.0),
            strike_arm_rate_radps: Some(8.0),
            ..WbcConfig::for_play()
        }
    );
    // Every named set parses (an unknown or misspelt field is refused).
    let dir = format!("{}/wbc", env!("CARGO_MANIFEST_DIR"));
    for e in std::fs::read_dir(&dir).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".toml") {
            read(&name);
        }
    }
}

/// The strike window: the rate limits hold while the ball is far in time, and lift while it
/// is coming and due at the pelvis within the window.
#[test]
fn the_rate_limits_lift_only_inside_the_strike_window() {
    use player::wbc::{WbcConfig, WholeBody};
    /// Asks for the waist 1 rad from the stance every step.
    struct Lean(Vec<f32>, Vec<usize>);
    impl arena::Controller for Lean {
        fn act(
            &mut self,
            _: &arena::Observation,
            _: &[arena::mocap::MocapSample],
        ) -> arena::Action {
            let mut a = arena::Action::hold(&self.0);
            for &j in &self.1 {
                a.joint_targets[j] += 1.0;
            }
            a
        }
    }
    let cfg = floating("g1");
    let arena = Arena::new(cfg.clone(), 1).unwrap();
    let robot = arena.robot().clone();
    let wbc = WbcConfig {
        waist_rate_radps: Some(0.5),
        strike_window_s: Some(0.4),
        ..WbcConfig::default()
    };
    let dt = cfg.physics.control_dt_s();
    let waist = robot.waist[0];
    let stance = robot.stance();
    // The waist's first target after a ball seen at 3.0 m and then at 3.0 - speed * 0.1 m.
    let first_step = |wbc: &WbcConfig, speed: f32| -> f64 {
        let inner = Lean(stance.clone(), robot.waist.clone());
        let mut c = WholeBody::new(Box::new(inner), wbc.clone(), &robot, &cfg).unwrap();
        let mut obs = arena.output().obs[0].clone();
        obs.ball.visible = true;
        obs.ball.pos = [3.0, 0.0, 1.0];
        obs.ball.t_capture_s = 0.0;
        arena::Controller::act(&mut c, &obs, &[]);
        obs.ball.pos = [3.0 - speed * 0.1, 0.0, 1.0];
        obs.ball.t_capture_s = 0.1;
        let a = arena::Controller::act(&mut c, &obs, &[]);
        f64::from(a.joint_targets[waist] - stance[waist])
    };
    // At 1 m/s the ball is ~2.9 s away: the waist moves 0.5 rad/s for two steps.
    assert!((first_step(&wbc, 1.0) - 2.0 * 0.5 * dt).abs() < 1e-5);
    // At 10 m/s it is 0.29 s away: the target goes through as sent.
    assert!((first_step(&wbc, 10.0) - 1.0).abs() < 1e-5);
    // Going away from the player (negative speed toward it): limited.
    assert!((first_step(&wbc, -10.0) - 2.0 * 0.5 * dt).abs() < 1e-5);
    // With a limit of its own inside the window, the second step moves 3 rad/s.
    let capped = WbcConfig {
        strike_waist_rate_radps: Some(3.0),
        ..wbc.clone()
    };
    assert!((first_step(&capped, 10.0) - (0.5 + 3.0) * dt).abs() < 1e-5);
    assert!((first_step(&capped, 1.0) - 2.0 * 0.5 * dt).abs() < 1e-5);
}
