//! The scripted striker in the arena.

use arena::config::ArenaConfig;
use arena::scripted::Controller;
use arena::{Arena, Event, RallyOutcome};
use player::estimate::BallEstimate;
use player::model::{BallModel, TableGeometry};
use player::predict::{NoHit, predict_hit};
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
