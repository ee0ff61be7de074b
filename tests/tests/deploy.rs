//! Every command line in `deploy/` (the Dockerfile, the compose file and the Kubernetes
//! manifests) is one the binaries accept: each runs with `--help` appended, which makes the
//! argument parser check every flag and value before it prints the help instead of running. A
//! renamed or mistyped flag fails here. No container runtime is needed.

mod common;

use std::path::PathBuf;

use common::manifest_dir;
use std::process::Command;

/// The JSON-array command lines of a file: `command: [...]` (compose, Kubernetes) and
/// `CMD [...]` / `ENTRYPOINT [...]` (Dockerfile), each on one line.
fn command_lines(text: &str) -> Vec<Vec<String>> {
    text.lines()
        .filter_map(|l| {
            let l = l.trim();
            let rest = ["command: ", "CMD ", "ENTRYPOINT "]
                .iter()
                .find_map(|k| l.strip_prefix(k))?;
            rest.starts_with('[')
                .then(|| serde_json::from_str::<Vec<String>>(rest).expect(l))
        })
        .collect()
}

fn deploy_files() -> Vec<PathBuf> {
    let dir = manifest_dir().join("../deploy");
    let mut files = vec![dir.join("Dockerfile"), dir.join("compose.yaml")];
    for e in std::fs::read_dir(dir.join("k8s")).unwrap() {
        files.push(e.unwrap().path());
    }
    files.sort();
    files
}

#[test]
fn every_command_line_in_deploy_parses() {
    let mut seen = std::collections::BTreeSet::new();
    let mut checked = 0;
    for file in deploy_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        for argv in command_lines(&text) {
            let bin = match argv[0].as_str() {
                "league" => common::league_bin(),
                "worker" => common::worker_bin(),
                "learner" => common::learner_bin(),
                // The image's entrypoint: a script that runs the command it is given.
                "/usr/local/bin/with-secrets" => continue,
                other => panic!("{}: unknown binary {other}", file.display()),
            };
            let out = Command::new(&bin)
                .args(&argv[1..])
                .arg("--help")
                .env_clear()
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}: {argv:?} is refused: {}",
                file.display(),
                String::from_utf8_lossy(&out.stderr)
            );
            seen.insert(argv[0].clone());
            checked += 1;
        }
    }
    assert_eq!(
        seen.into_iter().collect::<Vec<_>>(),
        ["league", "learner", "worker"],
        "every binary appears in deploy/"
    );
    assert!(checked >= 6, "{checked} command lines");
}

#[test]
fn a_renamed_flag_is_refused() {
    let out = Command::new(common::league_bin())
        .args(["serve", "--listen-address", "0.0.0.0:50051", "--help"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let lines = command_lines("    command: [\"worker\", \"--slots\", \"0\"]\nCMD [\"league\"]\n");
    assert_eq!(lines, [vec!["worker", "--slots", "0"], vec!["league"]]);
}

#[test]
fn the_kubernetes_manifests_have_probes_a_grace_period_and_secret_tokens() {
    let dir = manifest_dir().join("../deploy/k8s");
    let coordinator = std::fs::read_to_string(dir.join("coordinator.yaml")).unwrap();
    for needle in [
        "kind: StatefulSet",
        "volumeClaimTemplates",
        "readinessProbe",
        "grpc: { port: 50051",
        "terminationGracePeriodSeconds",
        "secretKeyRef",
    ] {
        assert!(
            coordinator.contains(needle),
            "coordinator.yaml lacks {needle}"
        );
    }
    let workers = std::fs::read_to_string(dir.join("workers.yaml")).unwrap();
    for needle in [
        "kind: Deployment",
        "terminationGracePeriodSeconds",
        "secretKeyRef",
    ] {
        assert!(workers.contains(needle), "workers.yaml lacks {needle}");
    }
    // No token value in a command line.
    for file in deploy_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        for argv in command_lines(&text) {
            assert!(!argv.iter().any(|a| a.contains("token")), "{argv:?}");
        }
    }
}
