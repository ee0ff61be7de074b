//! Calibration recovers the arena's constants; the calibrated planner predicts the arena.

use arena::config::ArenaConfig;
use arena::{Arena, Side};
use player::calibrate;
use player::estimate::BallEstimate;
use player::model::{BallModel, BallModelConfig, TableGeometry};
use player::predict::{NoHit, predict_hit};
use player::striker::PlannerConfig;

fn perturbed(sign: f64) -> BallModelConfig {
    let d = BallModelConfig::default();
    BallModelConfig {
        drag_per_m: d.drag_per_m * (1.0 + 0.2 * sign),
        magnus: d.magnus * (1.0 - 0.2 * sign),
        bounce_restitution: d.bounce_restitution * (1.0 - 0.1 * sign),
        bounce_friction: d.bounce_friction * (1.0 + 0.2 * sign),
        paddle_restitution: d.paddle_restitution * (1.0 + 0.2 * sign),
        paddle_tangential_retention: d.paddle_tangential_retention * (1.0 - 0.2 * sign),
        ..d
    }
}

#[test]
fn calibration_recovers_the_arena_constants_from_perturbed_starts() {
    let cfg = ArenaConfig::default();
    let rec = calibrate::record(&cfg, &PlannerConfig::default(), 3, 40.0).unwrap();
    assert!(
        rec.bounces.len() > 5 && rec.contacts.len() > 5,
        "enough data recorded"
    );
    for sign in [1.0, -1.0] {
        let cal = calibrate::fit(&rec, &perturbed(sign));
        let m = &cal.model;
        let close = |got: f64, want: f64, tol: f64, what: &str| {
            assert!(
                (got - want).abs() <= tol * want,
                "{what}: fitted {got}, arena {want}"
            );
        };
        close(m.drag_per_m, cfg.ball.drag_per_m, 0.02, "drag");
        close(
            m.bounce_restitution,
            cfg.table.bounce_restitution,
            0.02,
            "bounce restitution",
        );
        close(
            m.bounce_friction,
            cfg.table.bounce_friction,
            0.05,
            "bounce friction",
        );
        close(m.magnus, cfg.ball.magnus, 0.1, "magnus");
        // The paddle's effective restitution includes rapier's friction losses: it is fitted, not
        // the nominal collider value; it must be physical and repeatable.
        assert!(
            (0.5..=0.9).contains(&m.paddle_restitution),
            "paddle e {}",
            m.paddle_restitution
        );
        assert!(
            cal.flight_rms_m < 1e-3,
            "flight residual {}",
            cal.flight_rms_m
        );
    }
}

/// Launches a ball toward side A from a world state and returns (truth crossing of A's plane in
/// A's frame, the planner's prediction from the noise-free initial state).
fn crossing(
    p: [f64; 3],
    v: [f64; 3],
    model: &BallModel,
) -> ([f64; 3], f64, Result<player::predict::HitPrediction, NoHit>) {
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 0.0;
    // An odd seed: B serves first, so A receives and a bounce on A's half keeps the ball in play.
    let mut arena = Arena::new(cfg.clone(), 3).unwrap();
    let stance = arena.robot().stance();
    // Both carriages far back so nothing touches the ball.
    let mut a = arena::Action::hold(&stance);
    a.base_target = [-0.6, 0.0, 0.0];
    let actions = [a.clone(), a];
    while !arena.referee().in_play() {
        arena.step(&actions).unwrap();
    }
    arena.set_ball_state(p, v, [0.0; 3]);
    let frame = arena.world.humanoids[Side::A.index()].frame;
    let to_own = |q: [f64; 3]| {
        let r = frame.inverse_transform_point(arena::rapier3d::math::Vector::new(
            q[0] as f32,
            q[1] as f32,
            q[2] as f32,
        ));
        [r.x as f64, r.y as f64, r.z as f64]
    };
    let table = TableGeometry::from_arena(&cfg);
    let plane = table.near_end_x_m - 0.2;
    let est = BallEstimate {
        t_s: arena.time_s(),
        pos: to_own(p),
        vel: v,
        acc: [0.0; 3],
        spin: [0.0; 3],
        bounced: false,
    };
    let pred = predict_hit(&est, model, &table, plane, false);
    let mut prev: Option<([f64; 3], f64)> = None;
    for _ in 0..100 {
        let out = arena.step(&actions).unwrap().clone();
        for s in &out.truth {
            let q = to_own(s.ball[0]);
            if let Some((pq, pt)) = prev
                && pq[0] > plane
                && q[0] <= plane
            {
                let a = (pq[0] - plane) / (pq[0] - q[0]);
                return (
                    [0, 1, 2].map(|k| pq[k] + a * (q[k] - pq[k])),
                    pt + a * (s.t_s - pt),
                    pred,
                );
            }
            prev = Some((q, s.t_s));
        }
    }
    panic!("the ball never crossed the plane");
}

#[test]
fn calibrated_prediction_matches_the_arena_at_the_hitting_plane() {
    let cfg = ArenaConfig::default();
    let rec = calibrate::record(&cfg, &PlannerConfig::default(), 5, 30.0).unwrap();
    let model = BallModel::new(&calibrate::fit(&rec, &perturbed(1.0)).model);
    // World frame: A's anchor is at x = -1.92; its plane at world x = -1.57.
    // A direct ball from above the far half, flying over A's end without touching the table.
    let (truth, t_truth, pred) = crossing([1.0, 0.1, 1.6], [-6.5, -0.2, 1.0], &model);
    let pred = pred.expect("direct ball predicted");
    let err = ((pred.pos[0] - truth[0]).powi(2)
        + (pred.pos[1] - truth[1]).powi(2)
        + (pred.pos[2] - truth[2]).powi(2))
    .sqrt();
    assert_eq!(pred.own_bounces, 0);
    assert!(err < 0.01, "direct ball: {err} m off at the plane");
    assert!((pred.t_hit_s - t_truth).abs() < 0.004, "direct ball timing");
    // A spinless ball that bounces once on A's half.
    let (truth, _, pred) = crossing([0.8, 0.0, 1.2], [-4.5, 0.1, 0.0], &model);
    let pred = pred.expect("bouncing ball predicted");
    let err = ((pred.pos[0] - truth[0]).powi(2)
        + (pred.pos[1] - truth[1]).powi(2)
        + (pred.pos[2] - truth[2]).powi(2))
    .sqrt();
    assert_eq!(pred.own_bounces, 1);
    assert!(err < 0.03, "one bounce: {err} m off at the plane");
}
