//! The `fleet` binary answers as documented. (Building this test also builds
//! the binary, in the same `cargo test` run, for the end-to-end tests in
//! `tests/`.)

use std::process::Command;

#[test]
fn help_lists_every_subcommand() {
    let out = Command::new(env!("CARGO_BIN_EXE_fleet")).arg("--help").output().expect("run fleet");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for sub in ["run", "sim", "bench", "arena", "robot-agent"] {
        assert!(text.contains(sub), "--help does not list {sub}: {text}");
    }
}

#[test]
fn an_unknown_subcommand_fails() {
    let out = Command::new(env!("CARGO_BIN_EXE_fleet")).arg("fly").output().expect("run fleet");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("fly"));
}
