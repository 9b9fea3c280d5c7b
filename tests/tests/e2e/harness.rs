//! Starting real `fleet` processes under a watchdog.

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The `fleet` binary of this build profile, brought up to date once per
/// test run (a no-op when `cargo test --workspace` has just built it), so
/// that `cargo test -p fleet-tests` never runs a stale binary.
pub fn fleet_bin() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/e2e-<hash> -> target/<profile>/fleet
        let profile_dir = exe.parent().and_then(|d| d.parent()).expect("target profile dir").to_path_buf();
        let bin = profile_dir.join(format!("fleet{}", std::env::consts::EXE_SUFFIX));
        {
            let release = profile_dir.file_name().is_some_and(|n| n == "release");
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let mut build = Command::new(cargo);
            build.args(["build", "--quiet", "-p", "fleet", "--bin", "fleet"]);
            if release {
                build.arg("--release");
            }
            let status = build.status().expect("run cargo build");
            assert!(status.success(), "cargo build of the fleet binary failed");
        }
        bin
    })
    .clone()
}

/// The outcome of one process.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    pub fn ok(&self) -> &Self {
        assert_eq!(self.code, Some(0), "fleet failed:\nstdout: {}\nstderr: {}", self.stdout, self.stderr);
        self
    }

    pub fn json(&self) -> serde_json::Value {
        self.ok();
        serde_json::from_str(self.stdout.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.stdout))
    }
}

/// Run `fleet ARGS` to the end; kill it and fail the test if it takes longer
/// than `watchdog`.
pub fn fleet(args: &[&str], watchdog: Duration) -> Run {
    let mut child = Command::new(fleet_bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fleet");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("poll fleet").is_some() {
            break;
        }
        if start.elapsed() > watchdog {
            let _ = child.kill();
            let _ = child.wait();
            panic!("watchdog: `fleet {}` still running after {watchdog:?}", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let Output { status, stdout, stderr } = child.wait_with_output().expect("collect fleet output");
    Run {
        code: status.code(),
        stdout: String::from_utf8_lossy(&stdout).into(),
        stderr: String::from_utf8_lossy(&stderr).into(),
    }
}

/// `fleet sim ARGS --json` with a watchdog sized for a debug build.
pub fn sim_json(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["sim", "--json"];
    all.extend_from_slice(args);
    fleet(&all, Duration::from_secs(120)).json()
}
