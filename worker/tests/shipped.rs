//! The players shipped under `models/` load with this revision's code and still return balls:
//! each, on 32 serves of the condition it was trained for, returns more of them than the
//! scripted tracker does on the same serves. A change to the observation, the action layout or
//! the checkpoint format that breaks a shipped player fails here, not in a user's hands.

use player::PlayerSpec;
use worker::eval::{condition, evaluate};

/// Every shipped model and the condition its evaluation in its README uses.
const SHIPPED: [(&str, &str); 3] = [
    ("flat-reactive", "narrowed"),
    ("strike-residual", "original"),
    ("strike-residual-league", "original"),
];

const SERVES: u32 = 32;
const SEED: u64 = 4242;

#[test]
fn every_shipped_model_loads_and_returns_more_balls_than_the_tracker() {
    let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut listed: Vec<String> = std::fs::read_dir(&models)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.path().is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    listed.sort();
    let mut named: Vec<String> = SHIPPED.iter().map(|(m, _)| m.to_string()).collect();
    named.sort();
    assert_eq!(listed, named, "every folder under models/ is checked here");
    let tracker = PlayerSpec::parse("tracker").unwrap();
    for (model, cond) in SHIPPED {
        let cfg = condition(cond).unwrap();
        let path = models.join(model).join("policy.safetensors");
        let spec = PlayerSpec::parse(&format!("policy:{}", path.display())).unwrap();
        let mine = evaluate(&cfg, &spec, SERVES, SEED).unwrap();
        let base = evaluate(&cfg, &tracker, SERVES, SEED).unwrap();
        assert!(
            mine.valid > base.valid,
            "{model} under {cond}: {} valid returns of {} serves, the tracker {}",
            mine.valid,
            mine.serves,
            base.valid
        );
    }
}
