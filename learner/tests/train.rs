//! The local trainer end to end at a tiny size: it writes its log and checkpoints, and the
//! checkpoint it returns is a player the evaluation can run.

use learner::ppo::PpoConfig;
use learner::train::{RewardConfig, TrainConfig, train};
use player::PlayerSpec;

#[test]
fn a_tiny_training_run_writes_a_playable_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let arena = worker::eval::condition("narrowed").unwrap();
    let cfg = TrainConfig {
        family: "hierarchical".into(),
        curriculum: None,
        arenas: 2,
        steps_per_env: 8,
        updates: 2,
        hidden: vec![8],
        arena: arena.clone(),
        rewards: RewardConfig::default(),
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
