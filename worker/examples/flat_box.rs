//! Whether the planner's strokes fit inside the flat family's action range. Side A is the
//! planner with every target clamped to what a flat policy around a pose can command (joint
//! offsets of at most `k * FLAT_JOINT_SCALE_RAD`, carriage offsets of at most
//! `k * FLAT_BASE_SCALE` per axis; `k = 0`: unclamped), side B the unclamped planner, in
//! `narrowed` arenas. Per pose and `k`: of the serves A receives, the contacts and valid
//! returns (the referee's), and the median over A's contacts of the largest unit action the
//! planner asked for in the 0.2 s before the contact.
//!
//! `cargo run --release -p worker --example flat_box -- SERVES K...`
//! (e.g. `-- 300 1 2 4 0`)

use arena::{Action, Arena, Side};
use player::learned::{ActionLimits, PolicyFamily, PolicySpec, apply_residual};

/// Control steps before a contact over which the planner's largest unit action is taken.
const SWING_STEPS: usize = 10;
/// Control steps allowed per wanted serve before the run gives up (a serve every 2-3 s).
const STEPS_PER_SERVE_MAX: usize = 1_000;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let serves: u32 = args.next().unwrap_or_else(|| "300".into()).parse()?;
    let scales: Vec<f32> = args.map(|k| k.parse()).collect::<Result<_, _>>()?;
    let cfg = worker::eval::condition("narrowed")?;
    let planner = player::PlayerSpec::parse("planner").map_err(|e| anyhow::anyhow!("{e}"))?;
    let robot = Arena::new(cfg.clone(), 1)?.robot().clone();
    let limits = ActionLimits::of(&robot, &cfg);
    let poses = [
        ("stance", robot.stance()),
        ("upright", arena::scripted::upright_pose(&robot, &cfg)),
    ];
    for (pose_name, pose) in &poses {
        for &k in &scales {
            let mut spec = PolicySpec::for_family(
                PolicyFamily::FlatReactive,
                &cfg.robot.name,
                pose.len(),
                vec![],
            );
            // k = 0: a range far wider than any joint's, i.e. unclamped.
            let k_range = if k <= 0.0 { 1e3 } else { k };
            spec.joint_residual_rad *= k_range;
            spec.base_residual *= k_range;
            let mut arena = Arena::new(cfg.clone(), 777_000)?;
            let build = |seed| {
                planner
                    .build(&robot, &cfg, seed)
                    .map_err(|e| anyhow::anyhow!("{e}"))
            };
            let mut players = [build(1)?, build(2)?];
            let (mut received, mut contacts, mut valid) = (0u32, 0u32, 0u32);
            let mut recent = std::collections::VecDeque::with_capacity(SWING_STEPS);
            let mut at_contact: Vec<f32> = Vec::new();
            for _ in 0..STEPS_PER_SERVE_MAX * serves as usize {
                if received >= serves {
                    break;
                }
                let o = arena.output();
                let want = players[0].act(&o.obs[0], &o.mocap[0]);
                let u = unit_action(&want, pose, &spec);
                let largest = u.iter().fold(0.0f32, |m, x| m.max(x.abs()));
                if recent.len() == SWING_STEPS {
                    recent.pop_front();
                }
                recent.push_back(largest * k_range);
                let a = [
                    apply_residual(&Action::hold(pose), &u, &spec, &limits),
                    players[1].act(&o.obs[1], &o.mocap[1]),
                ];
                let out = arena.step(&a)?;
                if out.flags[0].contact {
                    at_contact.push(recent.iter().fold(0.0f32, |m, &x| m.max(x)));
                }
                for r in &out.rallies {
                    if r.server == Side::B {
                        received += 1;
                        contacts += u32::from(r.receiver_contact);
                        valid += u32::from(r.receiver_valid_return);
                    }
                }
            }
            at_contact.sort_by(f32::total_cmp);
            let median = at_contact
                .get(at_contact.len() / 2)
                .copied()
                .unwrap_or(f32::NAN);
            let pct = |x: u32| 100.0 * f64::from(x) / f64::from(received.max(1));
            println!(
                "pose {pose_name:<8} k {k:>3}: received {received}  contact {:>5.1} %  valid return {:>5.1} %  largest unit action before A's contacts (median, k = 1 units) {median:.2}",
                pct(contacts),
                pct(valid),
            );
        }
    }
    Ok(())
}

/// The flat action (before clamping) that reproduces `want` around `pose` under `spec`'s
/// scales.
fn unit_action(want: &Action, pose: &[f32], spec: &PolicySpec) -> Vec<f32> {
    let joints = want
        .joint_targets
        .iter()
        .zip(pose)
        .map(|(t, p)| (t - p) / spec.joint_residual_rad);
    let base = want.base_target.iter().map(|b| b / spec.base_residual);
    joints.chain(base).collect()
}
