//! The spring servo on the frozen carriage world swings like the motor servo with every joint
//! simulated (the arena before `physics.2`): blade pose at the strike and peak blade speed over a
//! batch of seeded, effort-saturating swings with carriage moves.
//!
//! The reference is rapier's force-based motor solved to convergence (16 PGS iterations per
//! step): the backward-Euler, effort-capped PD law that both servos implement. With one PGS
//! iteration (the arena before `physics.2`), the motors of one multibody are solved one after the
//! other once per step, which leaves tens of millimetres of solver error in a fast swing; the
//! test prints that figure too.

use arena::config::{ArenaConfig, JointServo};
use arena::obs::Action;
use arena::{Arena, Side};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Swings in the batch.
const SWINGS: u64 = 12;
/// Control steps of one swing: 0.2 s to settle, 0.2 s of swing to the strike, 0.1 s after.
const SETTLE_STEPS: usize = 10;
const SWING_STEPS: usize = 10;
const AFTER_STEPS: usize = 5;
/// How far a swing's targets go from the stance (rad).
const ARM_REACH_RAD: f64 = 1.2;
const WAIST_REACH_RAD: f64 = 0.15;
/// Allowed differences (the bounds).
const STRIKE_POSE_MM_MAX: f64 = 5.0;
const PEAK_SPEED_REL_MAX: f64 = 0.02;

/// One seeded swing: the paddle arm and waist from the stance to random targets, the carriage
/// to a random (x, y, yaw) target; the blade's strike position (world, m) and peak speed (m/s).
/// PGS iterations per step that converge the motor reference (64 gives the same figures).
const REFERENCE_PGS_ITERATIONS: usize = 16;

fn swing(cfg: &ArenaConfig, seed: u64, pgs: usize) -> ([f64; 3], f64) {
    let mut arena = Arena::new(cfg.clone(), seed).unwrap();
    arena.world.params.num_internal_pgs_iterations = pgs;
    let robot = arena.robot().clone();
    let stance = robot.stance();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut target = stance.clone();
    // The arm anywhere within 1.2 rad of the stance (limits included), the waist within 0.3 rad:
    // a torso rolled and pitched to its limits at once falls under gravity past its effort cap,
    // which is a fall, not a swing.
    for (&k, reach) in robot
        .right_arm
        .iter()
        .map(|k| (k, ARM_REACH_RAD))
        .chain(robot.waist.iter().map(|k| (k, WAIST_REACH_RAD)))
    {
        let j = &robot.joints[k];
        let q = stance[k] as f64 + rng.random_range(-reach..reach);
        target[k] = q.clamp(j.lower, j.upper) as f32;
    }
    let rc = &cfg.robot;
    let base = [
        rng.random_range(rc.carriage_x_m[0]..rc.carriage_x_m[1]) as f32,
        rng.random_range(rc.carriage_y_m[0]..rc.carriage_y_m[1]) as f32,
        rng.random_range(-0.5..0.5),
    ];
    let hold = Action::hold(&stance);
    for _ in 0..SETTLE_STEPS {
        arena.step(&[hold.clone(), hold.clone()]).unwrap();
    }
    let mut peak = 0.0f64;
    let mut strike = [0.0; 3];
    for step in 0..SWING_STEPS + AFTER_STEPS {
        // A fast smooth approach to the target (smoothstep over the swing), then held.
        let s = ((step + 1) as f32 / SWING_STEPS as f32).min(1.0);
        let e = s * s * (3.0 - 2.0 * s);
        let a = Action {
            joint_targets: stance
                .iter()
                .zip(&target)
                .map(|(&q0, &q1)| q0 + e * (q1 - q0))
                .collect(),
            base_target: base.map(|b| b * e),
        };
        let out = arena.step(&[a, hold.clone()]).unwrap();
        for t in &out.truth {
            let v = t.paddle[Side::A.index()][2];
            peak = peak.max(v.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt());
        }
        if step + 1 == SWING_STEPS {
            strike = out.obs[0].paddle_pos.map(f64::from);
        }
    }
    (strike, peak)
}

fn difference(a: ([f64; 3], f64), b: ([f64; 3], f64)) -> (f64, f64) {
    let mm = (0..3)
        .map(|k| (a.0[k] - b.0[k]).powi(2))
        .sum::<f64>()
        .sqrt()
        * 1e3;
    (mm, (a.1 - b.1).abs() / b.1)
}

#[test]
fn spring_servo_on_the_frozen_world_swings_like_the_full_motor_world() {
    let mut reference = ArenaConfig::default();
    reference.serve.first_delay_s = 100.0; // no ball
    reference.physics.joint_servo = JointServo::Motor;
    reference.robot.freeze_joints = false;
    let mut fast = ArenaConfig::default();
    fast.serve.first_delay_s = 100.0;
    let (mut worst_mm, mut worst_rel) = (0.0f64, 0.0f64);
    let (mut old_mm, mut old_rel) = (0.0f64, 0.0f64);
    for seed in 0..SWINGS {
        let converged = swing(&reference, seed, REFERENCE_PGS_ITERATIONS);
        let one_pass = swing(&reference, seed, 1);
        let spring = swing(&fast, seed, 1);
        assert!(
            converged.1 > 2.0,
            "swing {seed} is not a swing: peak {} m/s",
            converged.1
        );
        let (mm, rel) = difference(spring, converged);
        let (mm1, rel1) = difference(one_pass, converged);
        eprintln!(
            "swing {seed}: peak {:.2} m/s; spring servo vs converged motor {mm:.2} mm, {:.2} %; \
             one-pass motor vs converged {mm1:.2} mm, {:.2} %",
            converged.1,
            rel * 100.0,
            rel1 * 100.0
        );
        worst_mm = worst_mm.max(mm);
        worst_rel = worst_rel.max(rel);
        old_mm = old_mm.max(mm1);
        old_rel = old_rel.max(rel1);
    }
    eprintln!(
        "worst over {SWINGS} swings: spring servo {worst_mm:.2} mm, {:.2} %; one-pass motor \
         {old_mm:.2} mm, {:.2} %",
        worst_rel * 100.0,
        old_rel * 100.0
    );
    assert!(
        worst_mm < STRIKE_POSE_MM_MAX,
        "strike pose differs by {worst_mm:.2} mm"
    );
    assert!(
        worst_rel < PEAK_SPEED_REL_MAX,
        "peak blade speed differs by {:.2} %",
        worst_rel * 100.0
    );
}
