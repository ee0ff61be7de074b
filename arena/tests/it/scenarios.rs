//! Scripted sequences driven through real physics: the ball is placed on chosen trajectories and
//! the referee must turn rapier's contacts into the right events and points.

use arena::config::ArenaConfig;
use arena::kinematics::{IkGoal, PaddleChain};
use arena::referee::{LetReason, PointReason};
use arena::{Action, Arena, EventKind, Side};
use nalgebra::Vector3;

use crate::hold;

fn point_of(kinds: &[EventKind]) -> Option<(Side, PointReason)> {
    kinds.iter().find_map(|k| match *k {
        EventKind::Point { winner, reason } => Some((winner, reason)),
        _ => None,
    })
}

/// Aims the ball straight at `side`'s blade along its face normal, so it leaves along the normal
/// at about `speed_out` m/s.
fn aim_at_paddle(arena: &mut Arena, side: Side, speed_out: f64) {
    let h = &arena.world.humanoids[side.index()];
    let pose = h.blade_pose(&arena.world.bodies);
    let c = pose.translation;
    let mut n = pose.rotation * rapier3d::math::Vector::X;
    let toward = if side == Side::A { 1.0 } else { -1.0 };
    if n.x * toward < 0.0 {
        n = -n;
    }
    let n = [n.x as f64, n.y as f64, n.z as f64];
    let speed_in = speed_out / arena.config().ball.paddle_restitution;
    let lead = 0.004; // seconds before impact
    let r = arena.config().ball.radius_m + 0.008;
    let p: Vec<f64> = (0..3)
        .map(|i| [c.x, c.y, c.z][i] as f64 + n[i] * (r + speed_in * lead))
        .collect();
    let v: Vec<f64> = (0..3).map(|i| -n[i] * speed_in).collect();
    arena.set_ball_state([p[0], p[1], p[2]], [v[0], v[1], v[2]], [0.0; 3]);
}

/// Seed 2: A serves, B receives. B's blade is turned by IK to face A's half, 27 degrees up,
/// before the serve is launched. Returns the arena in play and the actions that hold the pose.
fn in_play() -> (Arena, [Action; 2]) {
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 0.8;
    let mut arena = Arena::new(cfg.clone(), 2).unwrap();
    let robot = arena.robot().clone();
    let chain = PaddleChain::new(&robot, robot.spec.carriage_height_m);
    let mut q: Vec<f64> = robot.stance().iter().map(|&x| x as f64).collect();
    let start = chain.forward(&q, [0.0; 3]);
    let lower: Vec<f64> = robot.joints.iter().map(|j| j.lower).collect();
    let upper: Vec<f64> = robot.joints.iter().map(|j| j.upper).collect();
    let normal = Vector3::new(1.0, 0.0, 0.5).normalize();
    let goal = IkGoal::facing(start.pos, normal, 1.0, 60);
    chain.solve(&mut q, [0.0; 3], &goal, &lower, &upper);
    let mut a = hold(&arena);
    a[1].joint_targets = q.iter().map(|&x| x as f32).collect();
    while !arena.referee().in_play() {
        arena.step(&a).unwrap();
    }
    assert_eq!(arena.referee().server(), Side::A);
    (arena, a)
}

/// Steps with `a` until a rally ends (or `max_steps`); returns all events.
fn run_with(arena: &mut Arena, a: &[Action; 2], max_steps: usize) -> Vec<EventKind> {
    let mut kinds = vec![];
    for _ in 0..max_steps {
        let out = arena.step(a).unwrap();
        kinds.extend(out.events.iter().map(|e| e.kind));
        if !out.rallies.is_empty() {
            break;
        }
    }
    kinds
}

/// Steps until `pred` holds for an event (at most `max_steps`); returns the events seen.
fn step_until(
    arena: &mut Arena,
    a: &[Action; 2],
    max_steps: usize,
    pred: impl Fn(&EventKind) -> bool,
) -> Vec<EventKind> {
    let mut kinds = vec![];
    for _ in 0..max_steps {
        let out = arena.step(a).unwrap();
        kinds.extend(out.events.iter().map(|e| e.kind));
        if kinds.iter().any(&pred) {
            break;
        }
    }
    kinds
}

/// Drops the ball on B's half so the serve counts, and steps until that bounce is seen.
fn legal_bounce_on_b(arena: &mut Arena, a: &[Action; 2]) {
    let top = arena.config().table.height_m + arena.config().ball.radius_m;
    arena.set_ball_state([0.9, -0.3, top + 0.05], [0.0, 0.0, -1.0], [0.0; 3]);
    let kinds = step_until(arena, a, 10, |k| *k == EventKind::Bounce { side: Side::B });
    assert!(
        kinds.contains(&EventKind::Bounce { side: Side::B }),
        "{kinds:?}"
    );
}

#[test]
fn double_bounce() {
    let (mut arena, a) = in_play();
    let top = arena.config().table.height_m + arena.config().ball.radius_m;
    arena.set_ball_state([0.6, 0.0, top + 0.2], [-0.5, 0.0, 0.0], [0.0; 3]);
    let kinds = run_with(&mut arena, &a, 100);
    assert_eq!(
        point_of(&kinds),
        Some((Side::A, PointReason::DoubleBounce)),
        "{kinds:?}"
    );
}

#[test]
fn valid_return() {
    let (mut arena, a) = in_play();
    legal_bounce_on_b(&mut arena, &a);
    aim_at_paddle(&mut arena, Side::B, 4.5);
    let kinds = run_with(&mut arena, &a, 200);
    assert!(
        kinds.contains(&EventKind::Contact {
            player: Side::B,
            legal: true
        }),
        "{kinds:?}"
    );
    let ret = kinds
        .iter()
        .position(|k| *k == EventKind::ValidReturn { player: Side::B });
    let bounce_a = kinds
        .iter()
        .position(|k| *k == EventKind::Bounce { side: Side::A });
    assert!(ret.is_some() && ret == bounce_a.map(|i| i + 1), "{kinds:?}");
    // A (idle) does not return it: B wins the point.
    assert_eq!(point_of(&kinds).map(|p| p.0), Some(Side::B), "{kinds:?}");
}

#[test]
fn out() {
    let (mut arena, a) = in_play();
    legal_bounce_on_b(&mut arena, &a);
    aim_at_paddle(&mut arena, Side::B, 12.0);
    let kinds = run_with(&mut arena, &a, 200);
    assert!(
        kinds.contains(&EventKind::Contact {
            player: Side::B,
            legal: true
        }),
        "{kinds:?}"
    );
    assert!(
        !kinds
            .iter()
            .any(|k| matches!(k, EventKind::ValidReturn { .. })),
        "{kinds:?}"
    );
    assert_eq!(
        point_of(&kinds),
        Some((Side::A, PointReason::Out)),
        "{kinds:?}"
    );
}

#[test]
fn double_hit() {
    let (mut arena, a) = in_play();
    legal_bounce_on_b(&mut arena, &a);
    aim_at_paddle(&mut arena, Side::B, 3.0);
    let mut kinds = step_until(&mut arena, &a, 5, |k| {
        matches!(k, EventKind::Contact { .. })
    });
    aim_at_paddle(&mut arena, Side::B, 3.0);
    kinds.extend(run_with(&mut arena, &a, 50));
    assert_eq!(
        point_of(&kinds),
        Some((Side::A, PointReason::DoubleHit)),
        "{kinds:?}"
    );
}

#[test]
fn volley() {
    let (mut arena, a) = in_play();
    aim_at_paddle(&mut arena, Side::B, 3.0);
    let kinds = run_with(&mut arena, &a, 50);
    assert_eq!(
        point_of(&kinds),
        Some((Side::A, PointReason::Volley)),
        "{kinds:?}"
    );
}

#[test]
fn net_then_over_is_a_valid_return() {
    let (mut arena, a) = in_play();
    legal_bounce_on_b(&mut arena, &a);
    aim_at_paddle(&mut arena, Side::B, 4.5);
    let mut kinds = step_until(&mut arena, &a, 5, |k| {
        *k == EventKind::Contact {
            player: Side::B,
            legal: true,
        }
    });
    // Clip the net's top edge on the way to A's half.
    let cfg = arena.config().clone();
    let net_top = cfg.table.height_m + cfg.table.net_height_m;
    arena.set_ball_state(
        [0.03, 0.0, net_top + cfg.ball.radius_m - 0.006],
        [-3.0, 0.0, 0.5],
        [0.0; 3],
    );
    kinds.extend(run_with(&mut arena, &a, 200));
    let net = kinds
        .iter()
        .position(|k| *k == EventKind::Net)
        .expect("net touched");
    let ret = kinds
        .iter()
        .position(|k| *k == EventKind::ValidReturn { player: Side::B });
    assert!(ret.is_some_and(|r| r > net), "{kinds:?}");
}

#[test]
fn humanoid_touching_the_table_is_a_fault() {
    let (mut arena, mut a) = in_play();
    // B drives its carriage into the table end with its free arm lowered onto the surface.
    a[1].base_target = [0.45, 0.0, 0.0];
    let robot = arena.robot().clone();
    for (k, j) in robot.joints.iter().enumerate() {
        if j.name == "left_shoulder_pitch_joint" {
            a[1].joint_targets[k] = -0.9;
        }
        if j.name == "left_elbow_joint" {
            a[1].joint_targets[k] = 0.0;
        }
        if j.name == "waist_pitch_joint" {
            a[1].joint_targets[k] = 0.5;
        }
    }
    let mut kinds = vec![];
    for _ in 0..100 {
        let out = arena.step(&a).unwrap();
        kinds.extend(out.events.iter().map(|e| e.kind));
        if !out.rallies.is_empty() {
            break;
        }
    }
    assert!(
        kinds.contains(&EventKind::TableTouch { player: Side::B }),
        "{kinds:?}"
    );
    assert_eq!(
        point_of(&kinds),
        Some((Side::A, PointReason::TableTouch)),
        "{kinds:?}"
    );
}

#[test]
fn a_short_launch_is_a_let_and_is_re_served() {
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 0.0;
    cfg.serve.interval_s = 0.2;
    cfg.serve.vx_mps = [1.0, 1.2]; // lands on the server's own half
    let mut arena = Arena::new(cfg, 2).unwrap();
    let a = hold(&arena);
    let mut kinds = vec![];
    for _ in 0..100 {
        kinds.extend(arena.step(&a).unwrap().events.iter().map(|e| e.kind));
    }
    assert!(
        kinds.contains(&EventKind::Let {
            reason: LetReason::ServeMissed
        }),
        "{kinds:?}"
    );
    let serves = kinds
        .iter()
        .filter(|k| matches!(k, EventKind::Serve { .. }))
        .count();
    assert!(serves >= 2, "re-served");
    assert_eq!(
        arena.output().score.total_points,
        [0, 0],
        "a let scores nothing"
    );
}
