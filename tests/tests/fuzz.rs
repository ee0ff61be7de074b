//! Bad input, systematically: seeded mutations (`arena::fuzz`) of every file a user hands the
//! system and of the strings that name players. Each mutated input must parse to a clear error
//! or to a value that works; none may panic. `FUZZ_CASES=N` runs N cases per target (CI: 300).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use arena::fuzz::{Mutator, cases};
use arena::{Action, Arena, ArenaConfig};

const G1_SPEC: &str = include_str!("../../arena/robots/g1.toml");
const G1_URDF: &str = include_str!("../../arena/robots/g1.urdf");
const LEAGUE_TOML: &str = include_str!("../../deploy/league.toml");

/// Runs `f` on `cases()` mutations of `input`; panics (failing the test) if any call panicked,
/// naming the first such input. Returns how many parsed and how many were refused.
fn fuzz(name: &str, seed: u64, input: &[u8], mut f: impl FnMut(&[u8]) -> bool) -> (usize, usize) {
    assert!(f(input), "{name}: the unmutated input must parse");
    let mut m = Mutator::new(seed);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..cases() {
        let bytes = m.mutate(input);
        match catch_unwind(AssertUnwindSafe(|| f(&bytes))) {
            Ok(true) => ok += 1,
            Ok(false) => refused += 1,
            Err(_) => panic!(
                "{name}: case {case} panicked on {:?}",
                String::from_utf8_lossy(&bytes)
            ),
        }
    }
    eprintln!(
        "{name}: {} cases, {ok} parsed, {refused} refused, 0 panics",
        cases()
    );
    (ok, refused)
}

fn text(bytes: &[u8]) -> Option<&str> {
    std::str::from_utf8(bytes).ok()
}

#[test]
fn mutated_robot_specs_and_urdfs_are_errors_or_robots() {
    let dir = Path::new(".");
    let (_, refused) = fuzz("robot spec", 1, G1_SPEC.as_bytes(), |b| {
        text(b).is_some_and(|spec| arena::robot::RobotModel::from_parts(spec, G1_URDF, dir).is_ok())
    });
    assert!(refused > 0, "some mutations must be refused");
    let (_, refused) = fuzz("URDF", 2, G1_URDF.as_bytes(), |b| {
        text(b).is_some_and(|urdf| arena::robot::RobotModel::from_parts(G1_SPEC, urdf, dir).is_ok())
    });
    assert!(refused > 0);
}

#[test]
fn mutated_arena_configs_are_errors_or_arenas_that_step() {
    let base = ArenaConfig::default().to_toml();
    let (ok, refused) = fuzz("arena config", 3, base.as_bytes(), |b| {
        let Some(cfg) = text(b).and_then(|t| ArenaConfig::from_toml(t).ok()) else {
            return false;
        };
        // A config that validates must build an arena that steps (or refuses the step).
        let Ok(mut arena) = Arena::new(cfg, 1) else {
            return false;
        };
        let hold = Action::hold(&arena.robot().stance());
        for _ in 0..5 {
            if arena.step(&[hold.clone(), hold.clone()]).is_err() {
                break;
            }
        }
        true
    });
    assert!(ok > 0 && refused > 0, "{ok} parsed, {refused} refused");
}

#[test]
fn mutated_league_and_planner_configs_are_errors_or_configs() {
    // The shipped file's example tokens are refused by design; real ones make it a config.
    let league = LEAGUE_TOML
        .replace("change-me-worker", "worker-token-0123456789")
        .replace("change-me-learner", "learner-token-0123456789")
        .replace("change-me-admin", "admin-token-0123456789");
    let (_, refused) = fuzz("league config", 4, league.as_bytes(), |b| {
        text(b).is_some_and(|t| league::config::LeagueConfig::from_toml(t).is_ok())
    });
    assert!(refused > 0);
    let planner = "servo_lead_s = 0.0\nik_waist_weight = 0.2\n[plan.shots]\npolicy = \"placed\"\n\
                   [footwork]\nready_m = [0.0, 0.0]\nbackhand = false\n";
    let (_, refused) = fuzz("planner config", 5, planner.as_bytes(), |b| {
        text(b).is_some_and(|t| toml::from_str::<player::PlannerConfig>(t).is_ok())
    });
    assert!(refused > 0);
}

#[test]
fn mutated_player_kinds_and_checkpoints_are_errors_or_players() {
    let device = burn::prelude::Device::default();
    let spec = player::learned::PolicySpec::hierarchical("g1", 4, vec![8, 16]);
    let bytes = player::learned::Checkpoint::init(spec, &device)
        .to_bytes()
        .unwrap();
    let (_, refused) = fuzz("checkpoint", 9, &bytes, |b| {
        player::learned::Checkpoint::from_bytes(b, None, &device).is_ok()
    });
    assert!(refused > 0);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.ckpt");
    std::fs::write(&file, &bytes).unwrap();
    let policy = format!("policy:{}", file.display());
    for (seed, kind) in [
        (6, "planner:0.5+placed"),
        (7, "tracker"),
        (8, policy.as_str()),
    ] {
        fuzz("player kind", seed, kind.as_bytes(), |b| {
            text(b).is_some_and(|t| player::PlayerSpec::parse(t).is_ok())
        });
    }
}
