//! Evaluation on the league's workers (`league eval --coordinator`) against the same evaluation
//! run locally: the same seed gives every player the same balls, however the serves are cut
//! into jobs and wherever they run, so the numbers must be identical.

mod common;

use std::process::Command;

use arena::ArenaConfig;
use common::*;
use proto::v1;

fn eval(args: &[&str], out: &std::path::Path) -> serde_json::Value {
    eval_n(args, "60", out)
}

fn eval_n(args: &[&str], serves: &str, out: &std::path::Path) -> serde_json::Value {
    let o = Command::new(league_bin())
        .arg("eval")
        .args(args)
        .args([
            "--condition",
            "narrowed",
            "--serves",
            serves,
            "--seed",
            "5",
            "--json",
        ])
        .arg("--out")
        .arg(out)
        .env("LEAGUE_ADMIN_TOKEN", ADMIN)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "league eval {args:?}: {}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn an_evaluation_on_the_workers_equals_the_local_one_and_is_stored_per_version() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("league.sqlite");
    // No league matches: the workers only play evaluation jobs.
    let mut coord = Coordinator::start(
        dir.path(),
        &db,
        &ArenaConfig::default(),
        "[scheduler]\nenabled = false\n",
    );
    let mut c = client(&coord.url).await;
    let planner = add(&mut c, "planner", "anchor", planner(0.0))
        .await
        .player_id;
    add(&mut c, "idle", "main", idle()).await;
    let cache = dir.path().join("cache");
    let cache_arg = cache.to_string_lossy().to_string();
    let mut worker = Worker::start(
        &coord.url,
        "w",
        2,
        &["--cache-dir", &cache_arg],
        &dir.path().join("worker.log"),
    );
    let remote = eval(
        &["--coordinator", &coord.url, "--players", "planner,idle@1"],
        &dir.path().join("remote"),
    );
    let local = eval(&["--players", "planner,idle"], &dir.path().join("local"));
    assert_eq!(remote["where"], "league");
    assert_eq!(local["where"], "local");
    assert_eq!(remote["config_hash"], local["config_hash"]);
    assert_eq!(remote["arena_version"], local["arena_version"]);
    let (r, l) = (
        remote["results"].as_array().unwrap(),
        local["results"].as_array().unwrap(),
    );
    assert_eq!(r.len(), 2);
    for (mut r, mut l) in r.iter().cloned().zip(l.iter().cloned()) {
        assert_eq!(r["player"], format!("{}@1", l["player"].as_str().unwrap()));
        r["player"] = serde_json::Value::Null;
        l["player"] = serde_json::Value::Null;
        assert_eq!(r, l);
    }
    // The planner returns some of the 60 balls; idle none.
    assert!(r[0]["valid_return_rate"].as_f64().unwrap() > 0.0);
    assert_eq!(r[1]["valid_return_rate"].as_f64().unwrap(), 0.0);

    // Stored with the player version, served over gRPC.
    let listed = c
        .list_evaluations(v1::ListEvaluationsRequest {
            player_id: planner.clone(),
            version: 1,
            ..Default::default()
        })
        .await
        .unwrap()
        .into_inner()
        .evaluations;
    assert_eq!(listed.len(), 1);
    let e = &listed[0];
    assert_eq!(
        (e.status.as_str(), e.jobs_total, e.jobs_done),
        ("done", 2, 2)
    );
    assert_eq!(
        (e.condition.as_str(), e.serves, e.seed),
        ("narrowed", 60, 5)
    );
    let valid = e.rates.iter().find(|x| x.metric == "valid_return").unwrap();
    assert_eq!(valid.rate, r[0]["valid_return_rate"].as_f64().unwrap());

    // A learned player enters from its checkpoint file (`league add-player --kind policy:FILE`
    // uploads it), and its evaluation runs on the worker, which fetches and caches it by hash.
    let n = arena::Arena::new(ArenaConfig::default(), 1)
        .unwrap()
        .robot()
        .num_joints();
    let spec = player::learned::PolicySpec::hierarchical("g1", n, vec![8]);
    let bytes = player::learned::Checkpoint::init(spec, &burn::prelude::Device::default())
        .to_bytes()
        .unwrap();
    let file = dir.path().join("student.safetensors");
    std::fs::write(&file, &bytes).unwrap();
    let kind = format!("policy:{}", file.display());
    let added = Command::new(league_bin())
        .args([
            "add-player",
            "--coordinator",
            &coord.url,
            "--name",
            "student",
        ])
        .args(["--kind", &kind])
        .env("LEAGUE_ADMIN_TOKEN", ADMIN)
        .output()
        .unwrap();
    assert!(
        added.status.success(),
        "{}",
        String::from_utf8_lossy(&added.stderr)
    );
    let student = eval_n(
        &["--coordinator", &coord.url, "--players", "student"],
        "10",
        &dir.path().join("student"),
    );
    let s = &student["results"][0];
    assert_eq!(s["player"], "student@1");
    assert_eq!(
        s["serves"].as_u64().unwrap() + s["lets"].as_u64().unwrap(),
        10
    );
    let sha = player::learned::sha256_hex(&bytes);
    assert_eq!(std::fs::read(cache.join(&sha)).unwrap(), bytes);
    // A file that is not a checkpoint is refused before anything is sent.
    std::fs::write(&file, b"not a checkpoint").unwrap();
    let refused = Command::new(league_bin())
        .args([
            "add-player",
            "--coordinator",
            &coord.url,
            "--name",
            "forged",
        ])
        .args(["--kind", &kind])
        .env("LEAGUE_ADMIN_TOKEN", ADMIN)
        .output()
        .unwrap();
    assert!(!refused.status.success());
    assert!(worker.stop().success());
    coord.stop();
}
