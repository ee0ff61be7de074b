//! The local trainer end to end at a tiny size: it writes its log and checkpoints, and the
//! checkpoint it returns is a player the evaluation can run.

use learner::ppo::PpoConfig;
use learner::train::{RewardConfig, TrainConfig, train};
use player::PlayerSpec;

#[test]
fn a_tiny_training_run_writes_a_playable_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let arena = arena::conditions::Conditions::builtin()
        .for_evaluation(&arena::ArenaConfig::default(), "narrowed")
        .unwrap();
    let cfg = TrainConfig {
        family: player::learned::PolicyFamily::Hierarchical,
        curriculum: None,
        arenas: 2,
        steps_per_env: 8,
        updates: 2,
        hidden: vec![8],
        arena: arena.clone(),
        rewards: RewardConfig::default(),
        flat_pose: player::learned::FlatPose::Stance,
        action_bound: 1.0,
        predictive_shaping: false,
        init_log_std: player::learned::INIT_LOG_STD,
        ppo: PpoConfig {
            epochs: 1,
            minibatches: 2,
            ..PpoConfig::default()
        },
        seed: 3,
        out: dir.path().to_path_buf(),
        save_every: 1,
    };
    let mut lines = Vec::new();
    let bytes = train(&cfg, |l| lines.push(l.clone())).unwrap();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[1].env_steps, 2 * 2 * 8 * 2);
    assert!(
        lines
            .iter()
            .all(|l| l.mean_reward.is_finite() && l.kl.is_finite())
    );
    let log = std::fs::read_to_string(dir.path().join("train.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 2);
    assert_eq!(
        std::fs::read(dir.path().join("policy.safetensors")).unwrap(),
        bytes
    );
    assert!(dir.path().join("policy-00001.safetensors").exists());
    let spec = PlayerSpec::policy(&bytes, None).unwrap();
    let c = worker::eval::evaluate(&arena, &spec, 2, 9).unwrap();
    assert_eq!(c.serves + c.lets, 2);
}

#[test]
fn a_tiny_predictive_run_trains_its_ball_predictor_and_plays_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let arena = arena::conditions::Conditions::builtin()
        .for_evaluation(&arena::ArenaConfig::default(), "narrowed")
        .unwrap();
    let cfg = TrainConfig {
        family: player::learned::PolicyFamily::FlatPredictive,
        // A basin wide enough that the untrained predictor's target is inside it.
        curriculum: None,
        arenas: 2,
        // Long enough for a serve to fly and its labels (10 steps later) to arrive.
        steps_per_env: 60,
        updates: 2,
        hidden: vec![8],
        arena: arena.clone(),
        rewards: RewardConfig {
            contact_tau_m: 5.0,
            ..RewardConfig::default()
        },
        flat_pose: player::learned::FlatPose::Upright,
        action_bound: 4.0,
        predictive_shaping: true,
        init_log_std: player::learned::INIT_LOG_STD,
        ppo: PpoConfig {
            epochs: 1,
            minibatches: 2,
            ..PpoConfig::default()
        },
        seed: 4,
        out: dir.path().to_path_buf(),
        save_every: 0,
    };
    let mut lines = Vec::new();
    let bytes = train(&cfg, |l| lines.push(l.clone())).unwrap();
    let mse: Vec<f32> = lines.iter().filter_map(|l| l.predictor_mse).collect();
    assert_eq!(mse.len(), 2, "the predictor is fitted after every update");
    assert!(mse.iter().all(|m| m.is_finite()));
    assert!(
        lines.iter().any(|l| l.terms.future_touchpoint > 0.0),
        "predictive shaping pays"
    );
    // The checkpoint carries the predictor and plays (it needs it to observe).
    let spec = PlayerSpec::policy(&bytes, None).unwrap();
    let PlayerSpec::Policy(p) = &spec else {
        panic!("a policy")
    };
    let ckpt = p.loaded.as_ref().unwrap();
    assert_eq!(
        ckpt.spec.family,
        player::learned::PolicyFamily::FlatPredictive
    );
    assert!(ckpt.model.predictor().is_some());
    assert_eq!(
        ckpt.spec.flat_pose,
        player::learned::FlatPose::Upright,
        "the checkpoint keeps the pose its actions are offsets from"
    );
    assert_eq!(ckpt.spec.action_bound, 4.0, "and its action bound");
    let c = worker::eval::evaluate(&arena, &spec, 2, 9).unwrap();
    assert_eq!(c.serves + c.lets, 2);
}
