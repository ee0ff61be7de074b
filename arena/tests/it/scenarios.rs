//! Scripted sequences driven through real physics: the ball is placed on chosen trajectories and
//! the referee must turn rapier's contacts into the right events and points.

use arena::config::ArenaConfig;
use arena::referee::{LetReason, PointReason};
use arena::{Arena, EventKind, Side};

use crate::{hold, quiet_arena, until_in_play};

/// Steps with stance actions until a rally ends (or `max_steps`); returns all events.
fn run_until_rally_ends(arena: &mut Arena, max_steps: usize) -> Vec<EventKind> {
    let a = hold(arena);
    let mut kinds = vec![];
    for _ in 0..max_steps {
        let out = arena.step(&a).unwrap();
        kinds.extend(out.events.iter().map(|e| e.kind));
        if !out.rallies.is_empty() {
            break;
        }
    }
    kinds
}

fn point_of(kinds: &[EventKind]) -> Option<(Side, PointReason)> {
    kinds.iter().find_map(|k| match *k {
        EventKind::Point { winner, reason } => Some((winner, reason)),
        _ => None,
    })
}

/// Aims the ball at `side`'s blade so that, reflected with the paddle's restitution, it leaves
/// with `v_out` (world frame).
fn aim_at_paddle(arena: &mut Arena, side: Side, v_out: [f64; 3]) {
    let h = &arena.world.humanoids[side.index()];
    let pose = *arena.world.bodies[h.paddle_body].position();
    let c = pose.translation;
    let mut n = pose.rotation * rapier3d::math::Vector::X;
    let toward = if side == Side::A { 1.0 } else { -1.0 };
    if n.x * toward < 0.0 {
        n = -n;
    }
    let n = [n.x as f64, n.y as f64, n.z as f64];
    // Add a push along the face normal so the ball meets the face squarely.
    let v_out = [v_out[0] + 2.5 * n[0], v_out[1] + 2.5 * n[1], v_out[2] + 2.5 * n[2]];
    let e = arena.config().ball.paddle_restitution;
    let vn = v_out[0] * n[0] + v_out[1] * n[1] + v_out[2] * n[2];
    let v_in: Vec<f64> = (0..3).map(|i| v_out[i] - vn * n[i] - vn / e * n[i]).collect();
    let lead = 0.006; // seconds before impact
    let r = arena.config().ball.radius_m + 0.008;
    let p: Vec<f64> =
        (0..3).map(|i| [c.x, c.y, c.z][i] as f64 + n[i] * r - v_in[i] * lead).collect();
    arena.set_ball_state([p[0], p[1], p[2]], [v_in[0], v_in[1], v_in[2]], [0.0; 3]);
}

/// An arena in play, seed 2: A serves, B receives.
fn in_play() -> Arena {
    let mut arena = quiet_arena(2);
    until_in_play(&mut arena);
    assert_eq!(arena.referee().server(), Side::A);
    arena
}

/// Drops the ball on B's half so the serve counts, and steps until that bounce is seen.
fn legal_bounce_on_b(arena: &mut Arena) {
    let top = arena.config().table.height_m + arena.config().ball.radius_m;
    arena.set_ball_state([0.9, -0.3, top + 0.05], [0.0, 0.0, -1.0], [0.0; 3]);
    let a = hold(arena);
    for _ in 0..10 {
        let out = arena.step(&a).unwrap();
        if out.events.iter().any(|e| e.kind == EventKind::Bounce { side: Side::B }) {
            return;
        }
    }
    panic!("no bounce on B's half");
}

#[test]
fn double_bounce() {
    let mut arena = in_play();
    let top = arena.config().table.height_m + arena.config().ball.radius_m;
    arena.set_ball_state([0.6, 0.0, top + 0.2], [-0.5, 0.0, 0.0], [0.0; 3]);
    let kinds = run_until_rally_ends(&mut arena, 100);
    assert_eq!(point_of(&kinds), Some((Side::A, PointReason::DoubleBounce)), "{kinds:?}");
}

#[test]
fn valid_return_then_out_of_reach() {
    let mut arena = in_play();
    legal_bounce_on_b(&mut arena);
    aim_at_paddle(&mut arena, Side::B, [-4.0, 0.0, 1.6]);
    let kinds = run_until_rally_ends(&mut arena, 200);
    assert!(kinds.contains(&EventKind::Contact { player: Side::B, legal: true }), "{kinds:?}");
    assert!(kinds.contains(&EventKind::ValidReturn { player: Side::B }), "{kinds:?}");
    // A (idle) does not return it: B wins the point.
    assert_eq!(point_of(&kinds).map(|p| p.0), Some(Side::B), "{kinds:?}");
}

#[test]
fn out() {
    let mut arena = in_play();
    legal_bounce_on_b(&mut arena);
    aim_at_paddle(&mut arena, Side::B, [-9.0, 0.0, 2.5]);
    let kinds = run_until_rally_ends(&mut arena, 200);
    assert!(kinds.contains(&EventKind::Contact { player: Side::B, legal: true }), "{kinds:?}");
    assert_eq!(point_of(&kinds), Some((Side::A, PointReason::Out)), "{kinds:?}");
}

#[test]
fn double_hit() {
    let mut arena = in_play();
    legal_bounce_on_b(&mut arena);
    aim_at_paddle(&mut arena, Side::B, [-2.0, 0.0, 1.0]);
    let a = hold(&arena);
    let mut kinds = vec![];
    for _ in 0..5 {
        kinds.extend(arena.step(&a).unwrap().events.iter().map(|e| e.kind));
        if kinds.iter().any(|k| matches!(k, EventKind::Contact { .. })) {
            break;
        }
    }
    aim_at_paddle(&mut arena, Side::B, [-2.0, 0.0, 1.0]);
    kinds.extend(run_until_rally_ends(&mut arena, 50));
    assert_eq!(point_of(&kinds), Some((Side::A, PointReason::DoubleHit)), "{kinds:?}");
}

#[test]
fn volley() {
    let mut arena = in_play();
    aim_at_paddle(&mut arena, Side::B, [-3.0, 0.0, 1.0]);
    let kinds = run_until_rally_ends(&mut arena, 50);
    assert_eq!(point_of(&kinds), Some((Side::A, PointReason::Volley)), "{kinds:?}");
}

#[test]
fn net_then_over_is_a_valid_return() {
    let mut arena = in_play();
    legal_bounce_on_b(&mut arena);
    aim_at_paddle(&mut arena, Side::B, [-4.0, 0.0, 1.6]);
    let a = hold(&arena);
    let mut kinds = vec![];
    for _ in 0..5 {
        kinds.extend(arena.step(&a).unwrap().events.iter().map(|e| e.kind));
        if kinds.contains(&EventKind::Contact { player: Side::B, legal: true }) {
            break;
        }
    }
    // Clip the net's top edge on the way to A's half.
    let cfg = arena.config().clone();
    let net_top = cfg.table.height_m + cfg.table.net_height_m;
    arena.set_ball_state([0.03, 0.0, net_top + cfg.ball.radius_m - 0.006], [-3.0, 0.0, 0.5], [0.0; 3]);
    kinds.extend(run_until_rally_ends(&mut arena, 200));
    let net = kinds.iter().position(|k| *k == EventKind::Net).expect("net touched");
    let ret = kinds.iter().position(|k| *k == EventKind::ValidReturn { player: Side::B });
    assert!(ret.is_some_and(|r| r > net), "{kinds:?}");
}

#[test]
fn humanoid_touching_the_table_is_a_fault() {
    let mut arena = in_play();
    let mut a = hold(&arena);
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
    assert!(kinds.contains(&EventKind::TableTouch { player: Side::B }), "{kinds:?}");
    assert_eq!(point_of(&kinds), Some((Side::A, PointReason::TableTouch)), "{kinds:?}");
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
    assert!(kinds.contains(&EventKind::Let { reason: LetReason::ServeMissed }), "{kinds:?}");
    let serves = kinds.iter().filter(|k| matches!(k, EventKind::Serve { .. })).count();
    assert!(serves >= 2, "re-served");
    assert_eq!(arena.output().score.total_points, [0, 0], "a let scores nothing");
}

