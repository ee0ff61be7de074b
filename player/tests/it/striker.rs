//! The scripted striker in the arena.

use arena::Controller;
use arena::config::ArenaConfig;
use arena::{Arena, Event, RallyOutcome};
use player::estimate::BallEstimate;
use player::model::{BallModel, TableGeometry};
use player::predict::{NoHit, ShortBall, predict_hit, predict_strike};
use player::striker::{PlannerConfig, Striker};

fn play(seed: u64, serves: usize) -> (Vec<Event>, Vec<RallyOutcome>) {
    let cfg = ArenaConfig::default();
    let mut arena = Arena::new(cfg.clone(), seed).unwrap();
    let robot = arena.robot().clone();
    let mut p = [
        Striker::new(PlannerConfig::default(), &robot, &cfg, 1),
        Striker::new(PlannerConfig::default(), &robot, &cfg, 2),
    ];
    let (mut events, mut rallies) = (vec![], vec![]);
    while rallies.len() < serves {
        let o = arena.output();
        let a = [
            p[0].act(&o.obs[0], &o.mocap[0]),
            p[1].act(&o.obs[1], &o.mocap[1]),
        ];
        let Ok(out) = arena.step(&a) else { break };
        events.extend_from_slice(&out.events);
        rallies.extend_from_slice(&out.rallies);
    }
    (events, rallies)
}

#[test]
fn the_striker_is_deterministic() {
    let (e1, r1) = play(21, 2);
    let (e2, r2) = play(21, 2);
    assert_eq!(e1, e2);
    assert_eq!(r1, r2);
}

#[test]
fn the_striker_meets_and_returns_default_serves() {
    let (_, rallies) = play(31, 24);
    let n = rallies.len() as f64;
    let contact = rallies.iter().filter(|r| r.receiver_contact).count() as f64 / n;
    let valid = rallies.iter().filter(|r| r.receiver_valid_return).count() as f64 / n;
    println!(
        "{} serves: contact {:.0} %, valid return {:.0} %",
        rallies.len(),
        100.0 * contact,
        100.0 * valid
    );
    // The rates themselves belong to planner-bench; this checks the striker plays at all well.
    assert!(contact >= 0.8, "contact rate {contact}");
    assert!(valid >= 0.25, "valid-return rate {valid}");
}

#[test]
fn the_strike_window_takes_the_top_of_the_bounce_or_its_nearer_edge() {
    let model = BallModel::new(&Default::default());
    let table = TableGeometry::default();
    let (front, back) = (table.near_end_x_m - 0.05, table.near_end_x_m - 0.2);
    // After the bounce on the receiver's half, near its end line.
    let ball = |z: f64, vz: f64| BallEstimate {
        t_s: 1.0,
        pos: [table.near_end_x_m + 0.35, 0.1, z],
        vel: [-3.0, 0.0, vz],
        acc: [0.0; 3],
        spin: [0.0; 3],
        bounced: true,
    };
    let hit =
        |e: &BallEstimate| predict_strike(e, &model, &table, [front, back], None, true).unwrap();
    // Rising into the window, topping out inside it: the apex.
    let apex = hit(&ball(0.8, 1.6));
    assert!(apex.pos[0] < front && apex.pos[0] > back, "{apex:?}");
    assert!(apex.vel[2].abs() < 0.05, "{apex:?}");
    // Already falling at the front: the front.
    let falling = hit(&ball(0.95, 0.0));
    assert!((falling.pos[0] - front).abs() < 1e-9, "{falling:?}");
    assert!(falling.vel[2] < 0.0);
    // Still rising at the back: the back, as the fixed plane would.
    let rising = hit(&ball(0.8, 2.5));
    assert!((rising.pos[0] - back).abs() < 1e-9, "{rising:?}");
    assert!(rising.vel[2] > 0.0);
    assert_eq!(
        Ok(rising),
        predict_hit(&ball(0.8, 2.5), &model, &table, back, true)
    );
    // A short ball, bouncing twice before the window: let go, or struck over the table on its
    // way down when a short-ball reach is given.
    let short = BallEstimate {
        pos: [table.near_end_x_m + 1.0, 0.0, 0.8],
        vel: [-1.5, 0.0, 1.0],
        ..ball(0.8, 1.0)
    };
    assert_eq!(
        predict_strike(&short, &model, &table, [front, back], None, true),
        Err(NoHit::DoubleBounce)
    );
    let reach = ShortBall {
        x_max_m: table.near_end_x_m + 0.9,
        z_min_m: table.height_m + 0.03,
    };
    let s = predict_strike(&short, &model, &table, [front, back], Some(reach), true).unwrap();
    assert!(
        s.pos[0] <= reach.x_max_m && s.pos[2] >= reach.z_min_m,
        "{s:?}"
    );
    assert!(s.vel[2] < 0.0 && s.own_bounces == 1, "{s:?}");
    // A one-plane window is the fixed plane.
    for e in [ball(0.8, 1.6), ball(0.95, 0.0)] {
        assert_eq!(
            predict_strike(&e, &model, &table, [back, back], None, true),
            predict_hit(&e, &model, &table, back, true)
        );
    }
}

#[test]
fn degenerate_estimates_give_no_plan() {
    let model = BallModel::new(&Default::default());
    let table = TableGeometry::default();
    let base = BallEstimate {
        t_s: 1.0,
        pos: [2.0, 0.0, 1.0],
        vel: [-5.0, 0.0, 0.5],
        acc: [0.0; 3],
        spin: [0.0; 3],
        bounced: false,
    };
    let away = BallEstimate {
        vel: [3.0, 0.0, 0.5],
        ..base
    };
    assert_eq!(
        predict_hit(&away, &model, &table, 0.35, true),
        Err(NoHit::MovingAway)
    );
    let nan = BallEstimate {
        vel: [f64::NAN, 0.0, 0.0],
        ..base
    };
    assert_eq!(
        predict_hit(&nan, &model, &table, 0.35, true),
        Err(NoHit::Invalid)
    );
    let into_net = BallEstimate {
        pos: [2.6, 0.0, 0.8],
        vel: [-6.0, 0.0, -0.2],
        ..base
    };
    assert_eq!(
        predict_hit(&into_net, &model, &table, 0.35, true),
        Err(NoHit::Net)
    );
    // A striker fed nothing, or garbage, holds its stance and never panics.
    let cfg = ArenaConfig::default();
    let arena = Arena::new(cfg.clone(), 1).unwrap();
    let mut s = Striker::new(PlannerConfig::default(), arena.robot(), &cfg, 0);
    let mut obs = arena.output().obs[0].clone();
    obs.in_play = true;
    let garbage = [arena::mocap::MocapSample {
        t_s: f64::NAN,
        pos: [f32::NAN; 3],
    }; 4];
    let a = s.act(&obs, &garbage);
    assert_eq!(a.joint_targets, arena.robot().stance());
    assert!(s.plan().is_none());
}
