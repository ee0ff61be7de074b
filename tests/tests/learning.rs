//! League training end to end, as OS processes: a coordinator, a worker and `learner
//! --coordinator`. The learner attaches to a policy player, PPO-updates from the trajectories
//! its training matches stream, and publishes versions that the league then holds and plays.

mod common;

use std::process::Command;
use std::time::Duration;

use burn::prelude::Device;
use common::*;
use player::learned::{Checkpoint, PolicySpec, sha256_hex};
use proto::v1::{self, player_kind::Kind};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_learner_trains_from_league_trajectories_and_publishes_versions() {
    let dir = tempfile::tempdir().unwrap();
    let arena = arena_config(3);
    let mut coord = Coordinator::start(
        dir.path(),
        &dir.path().join("league.sqlite"),
        &arena,
        "[promotion]\nenabled = false\n",
    );
    let mut c = client(&coord.url).await;
    add(&mut c, "planner", "anchor", planner(0.0)).await;
    add(&mut c, "idle", "main", idle()).await;
    let n = arena::robot::RobotModel::load("g1").unwrap().num_joints();
    let bytes = Checkpoint::init(
        PolicySpec::hierarchical("g1", n, vec![16, 16]),
        &Device::default(),
    )
    .to_bytes()
    .unwrap();
    let sha = sha256_hex(&bytes);
    let file = dir.path().join("start.safetensors");
    std::fs::write(&file, &bytes).unwrap();
    let me = c
        .add_player(authed(
            v1::AddPlayerRequest {
                name: "learner".into(),
                role: "main".into(),
                kind: Some(v1::PlayerKind {
                    kind: Some(Kind::Policy(v1::PolicyParams {
                        checkpoint_sha256: sha.clone(),
                    })),
                }),
                checkpoint: bytes.clone(),
            },
            ADMIN,
        ))
        .await
        .unwrap()
        .into_inner();
    // The worker batches the policy's forward passes across its two slots.
    let _worker = Worker::start(
        &coord.url,
        "w",
        2,
        &["--batched-inference"],
        &dir.path().join("worker.log"),
    );
    let run = |extra: &[&str], file: &std::path::Path| {
        Command::new(learner_bin())
            .args([
                "--coordinator",
                &coord.url,
                "--player",
                "learner",
                "--checkpoint",
            ])
            .arg(file)
            .args(extra)
            .env("LEAGUE_LEARNER_TOKEN", LEARNER)
            .output()
            .unwrap()
    };
    // A starting file that is not the player's newest version is refused before anything is
    // trained or published.
    let other = dir.path().join("other.safetensors");
    let other_bytes = Checkpoint::init(
        PolicySpec::hierarchical("g1", n, vec![16, 8]),
        &Device::default(),
    )
    .to_bytes()
    .unwrap();
    std::fs::write(&other, other_bytes).unwrap();
    let refused = run(&["--updates", "1"], &other);
    assert!(!refused.status.success());
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("newest version 1 ("),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    let out = dir.path().join("learner-out");
    let done = run(
        &[
            "--samples-per-update",
            "400",
            "--publish-every",
            "1",
            "--updates",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        &file,
    );
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "learner failed:\n{stderr}");
    assert!(
        stderr.contains("[learner] update    1"),
        "progress lines:\n{stderr}"
    );
    // Two updates, each on at least 400 samples of the version it followed; versions 2 and 3
    // published (the update after the first publication trains on version 1 or 2 data: lag 1).
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("league.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["published"], 2);
    assert_eq!(lines[1]["published"], 3);
    for l in &lines {
        let by_version = l["samples_by_version"].as_object().unwrap();
        let total: u64 = by_version.values().map(|v| v.as_u64().unwrap()).sum();
        assert!(total >= 400, "{l}");
        let version = l["version"].as_u64().unwrap();
        assert!(by_version.keys().all(|v| {
            let v: u64 = v.parse().unwrap();
            v <= version && version - v <= 1
        }));
        assert!(l["kl"].as_f64().unwrap().is_finite());
    }
    assert!(out.join("policy-v0003.safetensors").exists());
    assert_eq!(
        std::fs::read(out.join("policy-latest.safetensors")).unwrap(),
        std::fs::read(out.join("policy-v0003.safetensors")).unwrap(),
        "the last update was published: the latest weights are version 3's"
    );
    assert!(out.join("learning.png").exists());
    // The league holds the published versions; the newest is the one training matches play
    // and, with promotion off, the one it follows.
    let players = c
        .list_players(v1::ListPlayersRequest::default())
        .await
        .unwrap()
        .into_inner()
        .players;
    let p = players
        .iter()
        .find(|p| p.player_id == me.player_id)
        .unwrap();
    assert_eq!((p.latest_version, p.current_version), (3, 3));
    let published = std::fs::read(out.join("policy-v0003.safetensors")).unwrap();
    wait_for(Duration::from_secs(120), "a match of version 3", || {
        let mut c = c.clone();
        let id = me.player_id.clone();
        async move {
            let ms = c
                .list_matches(v1::ListMatchesRequest {
                    player_id: id.clone(),
                    page_size: 100,
                    ..Default::default()
                })
                .await
                .ok()?
                .into_inner()
                .matches;
            ms.iter()
                .any(|m| m.sides.iter().any(|s| s.player_id == id && s.version == 3))
                .then_some(())
        }
    })
    .await;
    assert_ne!(sha256_hex(&published), sha, "the weights changed");
    coord.stop();
}

/// `league seeds`: one recipe over two seeds, each final checkpoint evaluated frozen on the
/// same serves, with a baseline beside them; a recipe that sets its own seed, and an
/// evaluation seed among the training serves, are refused.
#[test]
fn league_seeds_trains_every_seed_and_writes_the_across_seed_table() {
    let dir = tempfile::tempdir().unwrap();
    learner_bin();
    let recipe = [
        "--family",
        "strike-residual",
        "--updates",
        "1",
        "--arenas",
        "1",
        "--serves-per-arena",
        "2",
        "--hidden",
        "8,8",
        "--condition",
        "original",
    ];
    let out = dir.path().join("seeds");
    let run = |extra: &[&str], recipe: &[&str]| {
        Command::new(league_bin())
            .args([
                "seeds",
                "--seeds",
                "1,2",
                "--eval-serves",
                "6",
                "--baseline",
                "idle",
            ])
            .arg("--out")
            .arg(&out)
            .args(extra)
            .arg("--")
            .args(recipe)
            .output()
            .unwrap()
    };
    let ok = run(&["--eval-seed", "5"], &recipe);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let table = String::from_utf8_lossy(&ok.stdout);
    assert!(table.contains("Across 2 seeds: mean"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("seeds.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 3, "two seeds and the baseline");
    for (r, seed) in rows.iter().zip([1, 2]) {
        assert_eq!(r["seed"], seed);
        assert_eq!(r["updates"], 1);
        assert!(r["samples"].as_u64().unwrap() > 0);
        assert!(r["serves"].as_u64().unwrap() >= 5, "{r}");
        assert!(out.join(format!("seed-{seed}/policy.safetensors")).exists());
    }
    assert_eq!(rows[2]["player"], "idle");
    assert_eq!(rows[2]["valid"], 0, "idle returns nothing");
    let across = &json["across_seeds"];
    assert_eq!(across["n"], 2);
    let mean = across["mean"].as_f64().unwrap();
    let rates: Vec<f64> = rows[..2]
        .iter()
        .map(|r| r["valid_rate"].as_f64().unwrap())
        .collect();
    assert!((mean - (rates[0] + rates[1]) / 2.0).abs() < 1e-12);
    assert!(across["ci95"].is_array());

    let mut own_seed = recipe.to_vec();
    own_seed.extend(["--seed", "3"]);
    let refused = run(&["--eval-seed", "5"], &own_seed);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--seed"));
    let training = run(&["--eval-seed", "1000000001"], &recipe);
    assert!(!training.status.success());
    assert!(String::from_utf8_lossy(&training.stderr).contains("training seed"));
}
