//! Ball physics through the arena: drop rebound, free flight against an independent RK4.

use arena::config::ArenaConfig;

use crate::{hold, quiet_arena, until_in_play};

/// Independent reference: RK4 of a = g - kd|v|v + km (w x v) at a fine step.
fn reference(p: [f64; 3], v: [f64; 3], w: [f64; 3], t: f64, h: f64, cfg: &ArenaConfig) -> [f64; 3] {
    let (kd, km, g) = (
        cfg.ball.drag_per_m,
        cfg.ball.magnus,
        cfg.physics.gravity_mps2,
    );
    let acc = |v: [f64; 3]| {
        let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let c = [
            w[1] * v[2] - w[2] * v[1],
            w[2] * v[0] - w[0] * v[2],
            w[0] * v[1] - w[1] * v[0],
        ];
        [
            -kd * s * v[0] + km * c[0],
            -kd * s * v[1] + km * c[1],
            -g - kd * s * v[2] + km * c[2],
        ]
    };
    let (mut p, mut v) = (p, v);
    let n = (t / h).round() as usize;
    for _ in 0..n {
        let k1v = acc(v);
        let v2: Vec<f64> = (0..3).map(|i| v[i] + 0.5 * h * k1v[i]).collect();
        let k2v = acc([v2[0], v2[1], v2[2]]);
        let v3: Vec<f64> = (0..3).map(|i| v[i] + 0.5 * h * k2v[i]).collect();
        let k3v = acc([v3[0], v3[1], v3[2]]);
        let v4: Vec<f64> = (0..3).map(|i| v[i] + h * k3v[i]).collect();
        let k4v = acc([v4[0], v4[1], v4[2]]);
        for i in 0..3 {
            p[i] += h / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
    }
    p
}

fn flight_error(p: [f64; 3], v: [f64; 3], w: [f64; 3], duration_s: f64) -> f64 {
    let mut arena = quiet_arena(2);
    until_in_play(&mut arena);
    arena.set_ball_state(p, v, w);
    let a = hold(&arena);
    let t0 = arena.time_s();
    while arena.time_s() - t0 < duration_s - 1e-9 {
        let out = arena.step(&a).unwrap();
        assert!(
            out.events.is_empty(),
            "free flight touched something: {:?}",
            out.events
        );
    }
    let cfg = arena.config().clone();
    let expect = reference(p, v, w, arena.time_s() - t0, 1e-4, &cfg);
    let (got, _, _, _) = arena.ball_truth();
    ((got[0] - expect[0]).powi(2) + (got[1] - expect[1]).powi(2) + (got[2] - expect[2]).powi(2))
        .sqrt()
}

#[test]
fn free_flight_matches_fine_rk4() {
    // Default-serve speeds over 0.5 s, high above everything; with and without spin.
    for w in [[0.0; 3], [0.0, 150.0, 40.0]] {
        let e = flight_error([-1.5, 0.0, 3.0], [6.0, -0.5, 1.8], w, 0.5);
        assert!(e < 0.002, "serve-speed flight error {e} m with spin {w:?}");
        let e = flight_error([-3.0, 0.0, 4.0], [20.0, 0.0, 0.0], w, 0.3);
        assert!(e < 0.01, "20 m/s flight error {e} m with spin {w:?}");
    }
}

#[test]
fn drop_rebounds_to_the_model_height() {
    let mut arena = quiet_arena(2);
    until_in_play(&mut arena);
    let cfg = arena.config().clone();
    let r = cfg.ball.radius_m;
    let top = cfg.table.height_m;
    let h = 0.3;
    // Side B's half (A serves with an even seed, so B receives: one bounce is legal).
    arena.set_ball_state([0.6, 0.2, top + r + h], [0.0; 3], [0.0; 3]);
    let a = hold(&arena);
    let mut bounced = false;
    let mut apex: f64 = 0.0;
    for _ in 0..100 {
        let out = arena.step(&a).unwrap();
        if out
            .events
            .iter()
            .any(|e| matches!(e.kind, arena::EventKind::Bounce { .. }))
        {
            if bounced {
                break;
            }
            bounced = true;
        }
        let (p, v, _, _) = arena.ball_truth();
        if bounced && v[2] <= 0.0 && p[2] - top - r > 0.01 {
            apex = apex.max(p[2] - top - r);
            break;
        }
        if bounced {
            apex = apex.max(p[2] - top - r);
        }
    }
    assert!(bounced);
    // The model: fall from h with drag, v_z+ = -C_v v_z-, rise with drag (fine Euler steps).
    let (kd, g, cv) = (
        cfg.ball.drag_per_m,
        cfg.physics.gravity_mps2,
        cfg.table.bounce_restitution,
    );
    let (mut z, mut vz, dt) = (h, 0.0f64, 1e-5);
    while z > 0.0 {
        vz += (-g + kd * vz * vz) * dt;
        z += vz * dt;
    }
    vz *= -cv;
    z = 0.0;
    while vz > 0.0 {
        vz += (-g - kd * vz * vz) * dt;
        z += vz * dt;
    }
    let rel = (apex - z).abs() / z;
    assert!(
        rel < 0.05,
        "rebound {apex:.4} m vs model {z:.4} m ({:.1} %)",
        rel * 100.0
    );
}

#[test]
fn default_serves_land_on_the_receivers_half() {
    use arena::batch::ArenaBatch;
    use arena::config::MatchFormat;
    use arena::{EventKind, Side};
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 0.0;
    cfg.serve.interval_s = 0.02;
    cfg.rules.rally_timeout_s = 0.7;
    cfg.rules.max_consecutive_lets = u32::MAX;
    cfg.rules.format = MatchFormat::FirstTo { points: 1_000_000 };
    let seeds = [100, 101];
    let mut batch = ArenaBatch::new(&cfg, &seeds, 2).unwrap();
    let mut a = hold(&batch.arenas[0]);
    for act in &mut a {
        act.base_target = [-0.6, 0.0, 0.0]; // nobody touches the serve
    }
    let actions = vec![a.clone(), a];
    let per_arena = 500;
    let mut serves = [0usize; 2];
    let mut good = 0usize;
    let mut first: [Option<(Side, bool)>; 2] = [None; 2]; // (receiver, net seen) of the open serve
    while serves.iter().any(|&n| n < per_arena) || first.iter().any(Option::is_some) {
        batch.step(&actions);
        for (i, arena) in batch.arenas.iter().enumerate() {
            for e in &arena.output().events {
                match e.kind {
                    EventKind::Serve { server, .. } if serves[i] < per_arena => {
                        serves[i] += 1;
                        first[i] = Some((server.other(), false));
                    }
                    EventKind::Net => {
                        if let Some(f) = &mut first[i] {
                            f.1 = true;
                        }
                    }
                    EventKind::Bounce { side } => {
                        if let Some((receiver, net)) = first[i].take()
                            && side == receiver
                            && !net
                        {
                            good += 1;
                        }
                    }
                    EventKind::Floor | EventKind::Let { .. } => {
                        first[i] = None;
                    }
                    _ => {}
                }
            }
        }
    }
    let total = serves.iter().sum::<usize>();
    assert_eq!(total, 2 * per_arena);
    let rate = good as f64 / total as f64;
    println!("{good} of {total} default serves landed on the receiver's half clear of the net");
    assert!(
        rate >= 0.99,
        "only {:.1} % landed on the receiver's half",
        rate * 100.0
    );
}

#[test]
fn fast_balls_never_pass_through_a_swinging_paddle() {
    use arena::{Arena, EventKind, Side};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut speeds = vec![];
    for trial in 0..40 {
        let mut cfg = ArenaConfig::default();
        cfg.serve.first_delay_s = 0.6;
        let mut arena = Arena::new(cfg, 2 + 2 * trial).unwrap();
        let robot = arena.robot().clone();
        let mut a = hold(&arena);
        let pose = |rng: &mut rand_chacha::ChaCha8Rng| -> Vec<f32> {
            let mut q = robot.stance();
            for &j in &robot.right_arm {
                let info = &robot.joints[j];
                let mid = q[j] as f64;
                let span = 0.8 * (info.upper - info.lower).min(3.0);
                q[j] =
                    (mid + rng.random_range(-0.5..0.5) * span).clamp(info.lower, info.upper) as f32;
            }
            q
        };
        a[1].joint_targets = pose(&mut rng);
        while !arena.referee().in_play() {
            arena.step(&a).unwrap();
        }
        // Swing to another pose; aim once the blade is moving (20-80 ms into the swing).
        a[1].joint_targets = pose(&mut rng);
        for _ in 0..rng.random_range(1..=4) {
            arena.step(&a).unwrap();
        }
        let h = &arena.world.humanoids[1];
        let (pose, vel, _) = h.blade_state(&arena.world.bodies);
        let (c, rot) = (pose.translation, pose.rotation);
        speeds.push(vel.length());
        let n = rot * rapier3d::math::Vector::X;
        let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        // A direction within about 40 degrees of the face normal, from either side.
        let jitter = rapier3d::math::Vector::new(
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
            rng.random_range(-0.6..0.6),
        );
        let dir = (n * sign + jitter).normalize();
        let speed = 30.0;
        let dist = 0.25;
        let lead = dist / speed;
        let target = c + vel * lead;
        let start = target + dir * dist;
        let v = -dir * speed;
        arena.set_ball_state(
            [start.x as f64, start.y as f64, start.z as f64],
            [v.x as f64, v.y as f64, v.z as f64],
            [0.0; 3],
        );
        let mut hit = false;
        for _ in 0..3 {
            let out = arena.step(&a).unwrap();
            hit |= out.events.iter().any(|e| {
                matches!(
                    e.kind,
                    EventKind::Contact {
                        player: Side::B,
                        ..
                    } | EventKind::BodyHit { player: Side::B }
                )
            });
            if hit || !out.rallies.is_empty() {
                break;
            }
        }
        assert!(
            hit,
            "trial {trial}: a 30 m/s ball passed a blade moving {:.1} m/s",
            vel.length()
        );
    }
    let max = speeds.iter().cloned().fold(0.0f32, f32::max);
    println!("40 trials, blade speeds up to {max:.1} m/s at aim time: every ball collided");
}
