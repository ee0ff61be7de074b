//! Every `learner` command explains itself.

#[test]
fn every_command_has_help() {
    let exe = env!("CARGO_BIN_EXE_learner");
    let out = std::process::Command::new(exe)
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for cmd in ["bench-vs-torch", "train", "plot"] {
        assert!(text.contains(cmd), "{cmd} missing from --help:\n{text}");
        let sub = std::process::Command::new(exe)
            .args([cmd, "--help"])
            .output()
            .unwrap();
        assert!(sub.status.success(), "{cmd} --help failed");
    }
    // A bad network spec is refused with its reason, before any arena is built.
    let bad = std::process::Command::new(exe)
        .args(["train", "--hidden", "wide", "--updates", "1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--hidden"));
}
