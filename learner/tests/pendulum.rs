//! A seeded Pendulum-v1 run repeats bit for bit.
//!
//! Alone in its test binary: burn's generator, which initialises the networks, is global to the
//! process, so a test initialising networks on another thread would draw from it in between.

use learner::pendulum::{PendulumRun, train};

#[test]
fn a_seeded_run_repeats() {
    let run = PendulumRun {
        timesteps: 4096,
        eval_episodes: 1,
        ..PendulumRun::default()
    };
    let a = train(&run, 3, |_| {}).unwrap();
    let b = train(&run, 3, |_| {}).unwrap();
    assert_eq!(a.final_return.to_bits(), b.final_return.to_bits());
    assert!(a.final_return.is_finite() && a.final_return < 0.0);
    // Another seed is another run.
    let c = train(&run, 4, |_| {}).unwrap();
    assert_ne!(a.final_return.to_bits(), c.final_return.to_bits());
}
