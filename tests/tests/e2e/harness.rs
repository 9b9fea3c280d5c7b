//! Starting real `fleet` processes under a watchdog.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// Held by the tests that load both cores for a while (sweeps, spinning
/// fleets, benchmarks) and by those that run several
/// fleets at once, so that one of them never runs beside another: on two
/// cores a fleet's low-priority monitor can starve beside such a load, and
/// its arena then waits for it step window by step window.
pub fn exclusive() -> std::sync::MutexGuard<'static, ()> {
    static HEAVY: std::sync::Mutex<()> = std::sync::Mutex::new(());
    HEAVY.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The `fleet` binary of this build profile. `cargo test --workspace`
/// builds it in the same run (the `fleet` package's own integration test
/// needs it); if it is missing or older than a source file of the
/// workspace, as after an edit and `cargo test -p fleet-tests`, it is built
/// here first.
pub fn fleet_bin() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/e2e-<hash> -> target/<profile>/fleet
        let profile_dir = exe.parent().and_then(|d| d.parent()).expect("target profile dir").to_path_buf();
        let bin = profile_dir.join(format!("fleet{}", std::env::consts::EXE_SUFFIX));
        let modified = |p: &std::path::Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let fresh = modified(&bin).is_some_and(|b| newest_source(&root).is_none_or(|src| b >= src));
        if !fresh {
            build_workspace(&profile_dir, "the fleet binary");
        }
        bin
    })
    .clone()
}

/// Build what `cargo test --workspace` builds in the profile of
/// `profile_dir`: the same build, so the feature set matches and nothing
/// else is rebuilt.
fn build_workspace(profile_dir: &std::path::Path, what: &str) {
    let mut build = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    build.args(["test", "--quiet", "--workspace", "--no-run"]);
    if profile_dir.file_name().is_some_and(|n| n == "release") {
        build.arg("--release");
    }
    let status = build.status().expect("run cargo build");
    assert!(status.success(), "building {what} failed");
}

/// The example `name` of `fleet-examples` of this build profile (one
/// without `test = true`, which `cargo test --workspace` builds into
/// `target/<profile>/examples/`), built with the workspace if it is missing
/// or older than the [`fleet_bin`] it was built with.
pub fn example_bin(name: &str) -> PathBuf {
    let fleet = fleet_bin();
    let profile_dir = fleet.parent().expect("target profile dir");
    let bin = profile_dir.join("examples").join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    let modified = |p: &std::path::Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if modified(&bin).is_none_or(|b| modified(&fleet).is_some_and(|f| b < f)) {
        build_workspace(profile_dir, &format!("the example {name}"));
    }
    assert!(bin.exists(), "no example {name} at {}", bin.display());
    bin
}

/// The newest modification time of the workspace's sources and manifests.
fn newest_source(root: &std::path::Path) -> Option<std::time::SystemTime> {
    let mut newest = None;
    let mut dirs = vec![root.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries.flatten() {
            let path = e.path();
            let name = e.file_name();
            let name = name.to_string_lossy();
            if path.is_dir() {
                if !name.starts_with('.') && name != "target" && name != "runs" {
                    dirs.push(path);
                }
            } else if name.ends_with(".rs") || name.ends_with(".toml") {
                let m = e.metadata().and_then(|m| m.modified()).ok();
                newest = newest.max(m);
            }
        }
    }
    newest
}

/// A folder of this test process, empty, removed on drop.
pub struct Dir(pub PathBuf);

impl Dir {
    /// `fleet-e2e-PID-NAME` in the system's temporary folder, made empty.
    pub fn new(name: &str) -> Dir {
        let p = std::env::temp_dir().join(format!("fleet-e2e-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Dir(p)
    }

    pub fn path(&self, rel: &str) -> PathBuf {
        self.0.join(rel)
    }

    pub fn s(&self) -> &str {
        self.0.to_str().unwrap()
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The readings of the specification moved off their baseline, each as the
/// text of its entry in params/model.toml before and after.
pub const GRAZE_AREA_2: (&str, &str) = ("[task.graze_area_cells]\nvalue = 1\n", "[task.graze_area_cells]\nvalue = 2\n");
pub const FOLLOWER_BIT_1: (&str, &str) =
    ("[task.follower_state_bit]\nvalue = 0\n", "[task.follower_state_bit]\nvalue = 1\n");
pub const SPHERE_FROM_SURFACE: (&str, &str) =
    ("[schema.obstacle_sphere_from]\nvalue = \"centre\"\n", "[schema.obstacle_sphere_from]\nvalue = \"surface\"\n");

/// A parameter file in `dir`: the shipped one with `edits` made.
pub fn params_file(dir: &Dir, name: &str, edits: &[(&str, &str)]) -> String {
    let mut text = fleet_core::params::BUILTIN_TOML.to_string();
    for (from, to) in edits {
        assert!(text.contains(from), "params/model.toml has no {from:?}");
        text = text.replace(from, to);
    }
    let path = dir.path(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

/// The outcome of one process.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    /// The recording of a `fleet run`, removed with the `Run`.
    pub recording: Option<PathBuf>,
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(p) = &self.recording {
            let _ = std::fs::remove_file(p);
        }
    }
}

impl Run {
    pub fn ok(&self) -> &Self {
        assert_eq!(self.code, Some(0), "fleet failed:\nstdout: {}\nstderr: {}", self.stdout, self.stderr);
        self
    }

    pub fn json(&self) -> serde_json::Value {
        self.json_exit(0)
    }

    /// The JSON printed by a run that exited with `code`.
    pub fn json_exit(&self, code: i32) -> serde_json::Value {
        assert_eq!(self.code, Some(code), "fleet exited otherwise:\nstdout: {}\nstderr: {}", self.stdout, self.stderr);
        serde_json::from_str(self.stdout.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.stdout))
    }
}

/// A `fleet` process running in the background.
pub struct Running {
    pub child: Child,
    started: Instant,
    watchdog: Duration,
    out: Receiver<String>,
    err: Receiver<String>,
    args: String,
    recording: Option<PathBuf>,
}

fn drain(mut r: impl Read + Send + 'static) -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        let mut s = String::new();
        let _ = r.read_to_string(&mut s);
        let _ = tx.send(s);
    });
    rx
}

/// Start `fleet ARGS`; it is killed if it outlives `watchdog`. A `fleet
/// run` that names no recording records to a file of its own in the
/// system's temporary folder (not under `runs/`), removed with its [`Run`].
pub fn start(args: &[&str], watchdog: Duration) -> Running {
    start_with_env(args, &[], watchdog)
}

/// [`start`], with these environment variables set for `fleet` (and so for
/// the processes it starts).
pub fn start_with_env(args: &[&str], env: &[(&str, &str)], watchdog: Duration) -> Running {
    start_with(args, &Opts { env, ..Opts::default() }, watchdog)
}

/// How [`start_with`] starts `fleet`.
#[derive(Default)]
pub struct Opts<'a> {
    /// Environment variables for `fleet` (and so for the processes it starts).
    pub env: &'a [(&'a str, &'a str)],
    /// Its working folder (default: the test's).
    pub cwd: Option<&'a std::path::Path>,
    /// A process group of its own, led by it, as a shell starts a command:
    /// [`signal_group`] then signals it and its children as Ctrl-C does.
    pub own_group: bool,
    /// Record where `fleet run` records by default (no `--record` added).
    pub default_recording: bool,
}

/// [`start`], as `opts` says.
pub fn start_with(args: &[&str], opts: &Opts, watchdog: Duration) -> Running {
    use std::os::unix::process::CommandExt;
    let mut args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    let mut recording = None;
    let named = args.iter().any(|a| a == "--record" || a == "--no-record");
    if args.first().is_some_and(|a| a == "run") && !named && !opts.default_recording {
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!("fleet-e2e-{}-{k}.mcap", std::process::id()));
        args.extend(["--record".to_string(), path.to_string_lossy().into_owned()]);
        recording = Some(path);
    }
    let mut cmd = Command::new(fleet_bin());
    if let Some(dir) = opts.cwd {
        cmd.current_dir(dir);
    }
    if opts.own_group {
        cmd.process_group(0);
    }
    let mut child = cmd
        .args(&args)
        .envs(opts.env.iter().copied())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fleet");
    let out = drain(child.stdout.take().expect("stdout"));
    let err = drain(child.stderr.take().expect("stderr"));
    Running { child, started: Instant::now(), watchdog, out, err, args: args.join(" "), recording }
}

impl Running {
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Wait for the end. The pipes must close soon after the process ends:
    /// an open pipe means one of its children outlived it.
    pub fn wait(mut self) -> Run {
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("poll fleet") {
                break status;
            }
            if self.started.elapsed() > self.watchdog {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("watchdog: `fleet {}` still running after {:?}", self.args, self.watchdog);
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let grace = Duration::from_secs(10);
        let stdout =
            self.out.recv_timeout(grace).unwrap_or_else(|_| panic!("a child of `fleet {}` outlived it", self.args));
        let stderr =
            self.err.recv_timeout(grace).unwrap_or_else(|_| panic!("a child of `fleet {}` outlived it", self.args));
        Run { code: status.code(), stdout, stderr, recording: self.recording.take() }
    }
}

/// Run `fleet ARGS` to the end under a watchdog.
pub fn fleet(args: &[&str], watchdog: Duration) -> Run {
    start(args, watchdog).wait()
}

/// `fleet sim ARGS --json` with a watchdog sized for a debug build.
pub fn sim_json(args: &[&str]) -> serde_json::Value {
    sim_json_exit(args, 0)
}

/// [`sim_json`] of a run that exits with `code`.
pub fn sim_json_exit(args: &[&str], code: i32) -> serde_json::Value {
    let mut all = vec!["sim", "--json"];
    all.extend_from_slice(args);
    fleet(&all, Duration::from_secs(120)).json_exit(code)
}

/// A fleet id of this test process, unique per test name.
pub fn fleet_id(test: &str) -> String {
    let id = format!("t{}-{test}", std::process::id());
    id.chars().take(32).collect()
}

/// `fleet run ARGS --json --fleet-id ID` under a watchdog; then checks that
/// nothing of the fleet is left in iceoryx2, and that the run's recording is
/// complete, without gaps, verifies, and ends in the run's result.
pub fn run_json(id: &str, args: &[&str]) -> serde_json::Value {
    run_recorded(id, args).0
}

/// [`run_json`] of a run that exits with `code`.
pub fn run_json_exit(id: &str, args: &[&str], code: i32) -> serde_json::Value {
    run_recorded_exit(id, args, code).0
}

/// [`run_json`], and the bytes of the run's recording (empty if none).
pub fn run_recorded(id: &str, args: &[&str]) -> (serde_json::Value, Vec<u8>) {
    run_recorded_exit(id, args, 0)
}

/// [`run_recorded`] of a run that exits with `code`.
pub fn run_recorded_exit(id: &str, args: &[&str], code: i32) -> (serde_json::Value, Vec<u8>) {
    let mut all = vec!["run", "--json", "--fleet-id", id];
    all.extend_from_slice(args);
    let run = fleet(&all, Duration::from_secs(240));
    let v = run.json_exit(code);
    assert_clean(id);
    if let Some(path) = &run.recording {
        let rec = &v["recording"];
        assert_eq!(rec["gaps"], 0, "{id}: gaps in the recording: {rec}");
        assert_eq!(rec["complete"], true, "{id}: {rec}");
        let report = fleet_monitor::check::verify(path).unwrap_or_else(|e| panic!("{id}: {e}"));
        let recorded = report.result.expect("a recorded result");
        for key in ["steps", "completed", "all_failed_at", "digest", "world", "faults", "attractors_removed"] {
            assert_eq!(recorded[key], v[key], "{id}: recorded {key}");
        }
    }
    let bytes = run.recording.as_ref().map(|p| std::fs::read(p).expect("read the recording")).unwrap_or_default();
    (v, bytes)
}

/// Nothing of fleet `id` is left: no node or service in iceoryx2, and no
/// file of its prefix in `/dev/shm` or iceoryx2's folders, no claim, no
/// setup folder.
pub fn assert_clean(id: &str) {
    let left = fleet_core::channels::fleet_resources(id).expect("list iceoryx2 resources");
    assert!(left.is_empty(), "fleet {id} left {left:?}");
    let files = fleet_core::isolation::files(id);
    assert!(files.is_empty(), "fleet {id} left files: {files:?}");
    let claim = fleet_core::isolation::iceoryx2_root().join("fleets").join(format!("{id}.lock"));
    assert!(!claim.exists(), "fleet {id} left its claim {}", claim.display());
}

/// Send a signal to the process group `pid` leads (see [`Opts::own_group`]),
/// as Ctrl-C in a shell does.
pub fn signal_group(pid: u32, sig: &str) {
    let status = Command::new("kill").args([&format!("-{sig}"), "--", &format!("-{pid}")]).status().expect("run kill");
    assert!(status.success(), "kill -{sig} -{pid} failed");
}

/// The processes of fleet `id` that are still running (not zombies): every
/// process whose command line has `--fleet-id ID`.
pub fn fleet_processes(id: &str) -> Vec<u32> {
    processes_whose("cmdline", &format!("\0--fleet-id\0{id}\0"))
}

/// The processes still running (not zombies) whose `/proc/PID/FILE`, its
/// NUL-separated words between NULs, holds `needle`.
pub fn processes_whose(file: &str, needle: &str) -> Vec<u32> {
    let mut pids: Vec<u32> = std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| {
            let mut words = vec![0u8];
            words.extend(std::fs::read(format!("/proc/{pid}/{file}")).unwrap_or_default());
            words.push(0);
            String::from_utf8_lossy(&words).contains(needle) && alive(pid)
        })
        .collect();
    pids.sort();
    pids
}

/// Send a signal with the system's `kill`.
pub fn signal(pid: u32, sig: &str) {
    let status = Command::new("kill").args([&format!("-{sig}"), &pid.to_string()]).status().expect("run kill");
    assert!(status.success(), "kill -{sig} {pid} failed");
}

/// Is process `pid` still there (and not a zombie)?
pub fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat.rsplit(')').next().is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

/// Poll `cond` every 10 ms for up to `limit`.
pub fn eventually(limit: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    cond()
}

/// Each `fleet SUBCOMMAND ARGS` of `cases` must fail with a non-zero exit
/// (not a signal, not a panic) and an error that names the given text.
pub fn assert_refused(subcommand: &str, cases: &[(&[&str], &str)]) {
    for (args, needle) in cases {
        let mut all = vec![subcommand];
        all.extend_from_slice(args);
        let r = fleet(&all, Duration::from_secs(60));
        assert_ne!(r.code, Some(0), "{subcommand} {args:?} succeeded");
        assert!(r.code.is_some(), "{subcommand} {args:?} died from a signal");
        assert!(r.stderr.contains(needle), "{subcommand} {args:?}: stderr does not name {needle:?}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{subcommand} {args:?} panicked: {}", r.stderr);
    }
}
