//! Every command explains itself (and this test makes `cargo test` build the `league` binary
//! the cross-crate tests run).

#[test]
fn every_command_has_help() {
    let exe = env!("CARGO_BIN_EXE_league");
    let out = std::process::Command::new(exe)
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in [
        "serve",
        "worker",
        "demo",
        "ratings",
        "players",
        "matches",
        "status",
        "replay",
        "bench",
        "eval",
        "h2h",
        "evaluations",
        "promotions",
        "add-player",
        "retire",
    ] {
        assert!(text.contains(cmd), "{cmd} missing from --help:\n{text}");
        let sub = std::process::Command::new(exe)
            .args([cmd, "--help"])
            .output()
            .unwrap();
        assert!(sub.status.success(), "{cmd} --help failed");
    }
    let bad = std::process::Command::new(exe)
        .args(["serve", "--listen", "127.0.0.1:0"])
        .env_remove("LEAGUE_WORKER_TOKEN")
        .env_remove("LEAGUE_LEARNER_TOKEN")
        .env_remove("LEAGUE_ADMIN_TOKEN")
        .output()
        .unwrap();
    assert!(
        !bad.status.success(),
        "serve without tokens must refuse to start"
    );
    assert!(String::from_utf8_lossy(&bad.stderr).contains("tokens"));
}
