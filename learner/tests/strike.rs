//! The strike-residual trainer end to end at a tiny size: one sample per received serve at
//! most, its log and checkpoints written, and a checkpoint the evaluation plays.

use learner::ppo::PpoConfig;
use learner::strike::{StrikeTrainConfig, train_strike};
use player::PlayerSpec;

#[test]
fn a_tiny_strike_run_writes_a_playable_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let arena = arena::conditions::Conditions::builtin()
        .for_evaluation(&arena::ArenaConfig::default(), "original")
        .unwrap();
    let cfg = StrikeTrainConfig {
        arenas: 2,
        serves_per_arena: 3,
        updates: 2,
        hidden: vec![8],
        arena: arena.clone(),
        init_log_std: player::learned::INIT_LOG_STD,
        ppo: PpoConfig {
            epochs: 1,
            minibatches: 2,
            ..PpoConfig::default()
        },
        rewards: learner::reward::RewardConfig::default(),
        seed: 3,
        out: dir.path().to_path_buf(),
        save_every: 1,
    };
    let mut lines = Vec::new();
    let bytes = train_strike(&cfg, |l| lines.push(l.clone())).unwrap();
    assert_eq!(lines.len(), 2);
    let serves: u64 = lines.iter().map(|l| l.rallies).sum();
    let decisions = lines[1].env_steps;
    assert!(serves <= 2 * 2 * 3, "lets are not counted as serves");
    assert!(
        decisions > 0 && decisions <= serves,
        "{decisions} samples from {serves} received serves"
    );
    for l in &lines {
        assert!(l.kl.is_finite() && (0.0..=1.0).contains(&l.mean_reward));
        assert_eq!(
            l.mean_reward > 0.0,
            l.valid_returns > 0,
            "the reward is the valid return"
        );
    }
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
