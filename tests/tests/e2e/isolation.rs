//! One fleet's trouble never reaches the next: fleets interrupted during
//! start-up, debris planted in iceoryx2's folders, a killed launcher, two
//! fleets bound for one recording, a setup folder another user made, and a
//! soak of many short fleets with kills.

use crate::harness::{
    Dir, Opts, assert_clean, eventually, exclusive, fleet, fleet_id, fleet_processes, run_json, signal, signal_group,
    start, start_with,
};
use fleet_core::isolation::{self, Claim, SHM_DIR};
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long the processes of a fleet whose launcher died may live on.
const ORPHAN_LIMIT: Duration = Duration::from_secs(1);

/// Every process of fleet `id` is gone within [`ORPHAN_LIMIT`] (plus the
/// time the test takes to look).
fn assert_no_orphans(id: &str, what: &str) {
    let gone = eventually(ORPHAN_LIMIT + Duration::from_millis(200), || fleet_processes(id).is_empty());
    assert!(gone, "{what}: processes of fleet {id} outlived their launcher: {:?}", fleet_processes(id));
}

/// Whether process `pid` has a handler for SIGINT (its `SigCgt` mask).
fn catches_sigint(pid: u32) -> bool {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let mask =
        status.lines().find_map(|l| l.strip_prefix("SigCgt:")).and_then(|m| u64::from_str_radix(m.trim(), 16).ok());
    mask.is_some_and(|m| m & (1 << (libc::SIGINT - 1)) != 0)
}

/// A short, normal fleet after the trouble: it completes, and leaves nothing.
fn normal_fleet(id: &str) {
    let v = run_json(id, &["--robots", "3", "--work", "1", "--no-record"]);
    assert_eq!(v["completed"], true, "{v}");
}

/// Interrupted at any moment of its start-up, by Ctrl-C (SIGINT to its
/// process group), SIGTERM or SIGKILL of the launcher, at 8 and 64 robots, a fleet
/// leaves nothing that stops the next one: that one completes, and nothing
/// of any of them is left on the machine. Ctrl-C and SIGTERM exit 130 with
/// the summary line, never by the signal.
#[test]
fn fleets_interrupted_during_start_up_do_not_stop_the_next() {
    let _heavy = exclusive();
    let delays_ms = [0u64, 30, 150, 500];
    for robots in ["8", "64"] {
        // INT to the process group, as a terminal's Ctrl-C; TERM and KILL
        // to the launcher alone.
        for sig in ["INT", "TERM", "KILL"] {
            let mut ids = Vec::new();
            // The delays, and last: once every agent runs (the first steps).
            for k in 0..=delays_ms.len() {
                let id = fleet_id(&format!("int{robots}{sig}{k}"));
                let args = ["run", "--fleet-id", &id, "--robots", robots, "--work", "7", "--rate", "20"];
                let running = start_with(&args, &Opts { own_group: true, ..Opts::default() }, Duration::from_secs(120));
                match delays_ms.get(k) {
                    Some(&ms) => {
                        // 0 ms: the moment the launcher can first see a signal.
                        let caught = eventually(Duration::from_secs(30), || catches_sigint(running.pid()));
                        assert!(caught, "the launcher never handled SIGINT");
                        std::thread::sleep(Duration::from_millis(ms));
                    }
                    None => {
                        let last = fleet_core::channels::Role::Agent(robots.parse::<usize>().unwrap() - 1);
                        let up = eventually(Duration::from_secs(90), || {
                            matches!(
                                fleet_core::channels::liveness(&id, last),
                                Ok(fleet_core::channels::Liveness::Alive { .. })
                            )
                        });
                        assert!(up, "{id}: the fleet did not come up");
                    }
                }
                let what = format!("{robots} robots, SIG{sig} after {:?} ms", delays_ms.get(k));
                let launcher = running.pid();
                match sig {
                    "INT" => signal_group(launcher, "INT"),
                    other => signal(launcher, other),
                }
                let run = running.wait();
                if sig != "KILL" {
                    assert_eq!(run.code, Some(130), "{what}: {}\n{}", run.stdout, run.stderr);
                    assert!(run.stdout.contains("(stopped)"), "{what}: no summary line: {}", run.stdout);
                    assert!(!run.stderr.contains("panicked"), "{what}: {}", run.stderr);
                }
                assert_no_orphans(&id, &what);
                ids.push(id);
            }
            let next = fleet_id(&format!("next{robots}{sig}"));
            normal_fleet(&next);
            // The next fleet's launcher removed what every one of them left.
            for id in &ids {
                assert_clean(id);
            }
        }
    }
}

/// The files of iceoryx2's folders and `/dev/shm` whose names start with `prefix`.
fn with_prefix(prefix: &str) -> BTreeSet<PathBuf> {
    isolation::iceoryx2_files(prefix).into_iter().collect()
}

/// Start the debris maker under `which` (`default` or a fleet id), wait
/// until it has made everything, and SIGKILL it: a dead node and all its
/// segments stay behind.
fn plant_dead_node(which: &str) {
    use std::io::BufRead;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_debris"))
        .arg(which)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("start the debris maker");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "ready", "the debris maker failed");
    child.kill().unwrap();
    child.wait().unwrap();
}

/// Make one of the dead node's connection segments (those of `planted`) as
/// a process killed while creating it leaves it: 0 bytes, mode 0200.
/// iceoryx2's own clean-up of that dead node waits for ever to open it.
fn half_make_a_connection(planted: &BTreeSet<PathBuf>) -> PathBuf {
    let path = planted
        .iter()
        .find(|p| p.starts_with(SHM_DIR) && p.extension().is_some_and(|e| e == "connection"))
        .unwrap_or_else(|| panic!("no connection among {planted:?}"))
        .clone();
    std::fs::write(&path, b"").unwrap();
    std::fs::set_permissions(&path, std::os::unix::fs::PermissionsExt::from_mode(0o200)).unwrap();
    path
}

/// The debris that hung every fleet on the machine (a dead node whose
/// `.connection` segment is half made: 0 bytes, mode 0200), planted under
/// iceoryx2's default prefix and under a fleet's own: the next fleet of that
/// id neither hangs nor fails, removes its own prefix's debris and leaves
/// the default prefix's alone.
#[test]
fn planted_debris_neither_hangs_nor_fails_the_next_fleet() {
    let _heavy = exclusive();
    let id = fleet_id("debris");
    let before_default = with_prefix("iox2_");
    plant_dead_node("default");
    let planted: BTreeSet<PathBuf> = with_prefix("iox2_").difference(&before_default).cloned().collect();
    let default_segment = half_make_a_connection(&planted);
    let planted_default: Vec<PathBuf> = planted.into_iter().collect();
    assert!(planted_default.len() > 5, "the debris maker left too little: {planted_default:?}");

    // Held while planting, so that no other test's launcher sweeps the
    // debris first; let go just before the fleet starts, as a dead fleet's is.
    let planting = Claim::take(&id, Duration::ZERO).unwrap();
    plant_dead_node(&id);
    let own_segment = half_make_a_connection(&isolation::files(&id).into_iter().collect());
    assert!(isolation::files(&id).len() > 5, "{:?}", isolation::files(&id));
    drop(planting);

    let started = Instant::now();
    let run = fleet(
        &["run", "--json", "--fleet-id", &id, "--robots", "3", "--work", "1", "--no-record"],
        Duration::from_secs(120),
    );
    let v = run.json();
    assert_eq!(v["completed"], true, "{v}");
    assert!(started.elapsed() < Duration::from_secs(60), "the fleet took {:?}", started.elapsed());
    assert!(!own_segment.exists());
    assert_clean(&id);
    // Another prefix's files are not the fleet's to touch.
    assert!(planted_default.iter().all(|p| p.exists()), "the fleet removed debris of the default prefix");
    assert!(default_segment.exists());
    for p in &planted_default {
        let _ = std::fs::remove_file(p);
    }
    // Only the planted node's own folder: an empty one may be another
    // fleet's node, just made and not yet written into.
    let nodes = isolation::iceoryx2_root().join("nodes");
    for dir in planted_default.iter().filter_map(|p| p.parent()).filter(|d| d.parent() == Some(nodes.as_path())) {
        let _ = std::fs::remove_dir(dir);
    }
}

/// Every wait of start-up is bounded, and its end names what it waited
/// for: a fleet id whose claim is held (a fleet still ending) is refused
/// after a bounded wait, naming the id; an agent that never announces
/// itself is named after `--startup-timeout`, and the run goes on without it.
#[test]
fn start_up_waits_are_bounded_and_named() {
    let id = fleet_id("bounded");
    let held = Claim::take(&id, Duration::ZERO).unwrap();
    let started = Instant::now();
    let run = fleet(&["run", "--fleet-id", &id, "--no-record"], Duration::from_secs(60));
    assert_ne!(run.code, Some(0));
    assert!(run.stderr.contains(&format!("fleet id '{id}' is already in use")), "{}", run.stderr);
    assert!(started.elapsed() < Duration::from_secs(30), "{:?}", started.elapsed());
    drop(held);

    let args = ["--robots", "2", "--work", "1", "--startup-timeout", "2", "--misbehave", "1=silent"];
    let mut all = vec!["run", "--json", "--fleet-id", &id];
    all.extend_from_slice(&args);
    let run = fleet(&all, Duration::from_secs(120));
    let v = run.json();
    assert!(run.stderr.contains("robot 1's agent did not announce itself within 2 s"), "{}", run.stderr);
    assert_eq!(v["faults"][0]["event"], "never_started", "{v}");
    assert_clean(&id);
}

/// A launcher killed in the middle of a recorded run: its arena, agents
/// and monitor are gone within a second, the monitor closes the recording
/// cleanly (it verifies, and says why it stopped), nothing half-written is
/// left beside it, and the next fleet of that id runs.
#[test]
fn a_killed_launcher_leaves_no_process_and_a_closed_recording() {
    let dir = Dir::new("killed-launcher");
    let out = dir.0.join("cut.mcap");
    let id = fleet_id("orphans");
    let args = ["run", "--fleet-id", &id, "--robots", "3", "--work", "7", "--rate", "50", "--record"];
    let mut all = args.to_vec();
    all.push(out.to_str().unwrap());
    let running = start(&all, Duration::from_secs(120));
    let up = eventually(Duration::from_secs(60), || {
        matches!(
            fleet_core::channels::liveness(&id, fleet_core::channels::Role::Agent(2)),
            Ok(fleet_core::channels::Liveness::Alive { .. })
        )
    });
    assert!(up, "the fleet did not come up");
    std::thread::sleep(Duration::from_millis(1500));
    signal(running.pid(), "KILL");
    // Its stderr is the monitor's too: it must close the file, not panic on the broken pipe.
    let run = running.wait();
    assert!(!run.stderr.contains("panicked"), "{}", run.stderr);
    assert_no_orphans(&id, "SIGKILL of the launcher mid-run");
    let report = fleet_monitor::check::verify(&out).unwrap_or_else(|e| panic!("{e}"));
    assert!(report.messages > 0);
    let names: Vec<String> =
        std::fs::read_dir(&dir.0).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names, vec!["cut.mcap".to_string()], "left beside the recording");
    normal_fleet(&id);
}

/// Two fleets of one setup and different ids, started together, bound for
/// the same default recording: both end with a valid recording in place,
/// and nothing half-written is left.
#[test]
fn two_fleets_bound_for_one_recording_both_leave_a_valid_one() {
    let _heavy = exclusive();
    let dir = Dir::new("collide");
    let ids = [fleet_id("collide-a"), fleet_id("collide-b")];
    let opts = Opts { cwd: Some(&dir.0), default_recording: true, ..Opts::default() };
    let runs: Vec<_> = ids
        .iter()
        .map(|id| {
            start_with(
                &["run", "--json", "--fleet-id", id, "--robots", "2", "--work", "3"],
                &opts,
                Duration::from_secs(120),
            )
        })
        .collect();
    let paths: Vec<String> = runs
        .into_iter()
        .map(|r| {
            let v = r.wait().json();
            assert_eq!(v["recording"]["complete"], true, "{v}");
            v["recording"]["path"].as_str().unwrap().to_string()
        })
        .collect();
    assert_eq!(paths[0], paths[1], "the same setup records to the same default file");
    let path = dir.0.join(&paths[0]);
    fleet_monitor::check::verify(&path).unwrap_or_else(|e| panic!("{e}"));
    let runs_dir = path.parent().unwrap();
    let names: Vec<String> =
        std::fs::read_dir(runs_dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    assert_eq!(names.len(), 1, "{names:?}");
    for id in &ids {
        assert_clean(id);
    }
}

/// A setup the processes are pointed at must be the user's own: in a
/// folder another user owns, in a folder others may write, or behind a
/// link, it is refused before anything is read from it. The launcher's
/// own folder is fresh, private and gone after the run.
#[test]
fn a_setup_folder_not_the_users_own_is_refused() {
    let dir = Dir::new("setup");
    // A real setup, written by a real launcher's code path (fleet sim prints none): make one.
    let setup = fleet_core::config::Setup::new(
        fleet_core::config::RunConfig::new(
            &fleet_core::params::Params::builtin(),
            fleet_core::config::Task::Forage,
            fleet_core::config::CommLevel::None,
            2,
            1,
            1,
            0,
        ),
        fleet_core::params::Params::builtin(),
        &[],
    )
    .unwrap();
    let foreign = dir.0.join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("setup.json"), setup.to_json()).unwrap();
    // Another user's folder (the tests run as root; on a machine where they
    // do not, chown fails and this case is skipped).
    let chowned = std::process::Command::new("chown")
        .args(["-R", "65534", foreign.to_str().unwrap()])
        .status()
        .is_ok_and(|s| s.success());
    let open = dir.0.join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::write(open.join("setup.json"), setup.to_json()).unwrap();
    std::fs::set_permissions(&open, std::os::unix::fs::PermissionsExt::from_mode(0o777)).unwrap();
    let linked = dir.0.join("linked");
    std::fs::create_dir(&linked).unwrap();
    std::os::unix::fs::symlink(open.join("setup.json"), linked.join("setup.json")).unwrap();
    std::fs::set_permissions(&linked, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
    let mut cases =
        vec![(open.join("setup.json"), "others may write its folder"), (linked.join("setup.json"), "it is a link")];
    if chowned {
        cases.push((foreign.join("setup.json"), "belongs to user 65534"));
    }
    let id = fleet_id("setup");
    for (path, needle) in cases {
        for role in ["arena", "monitor"] {
            let mut args = vec![role, "--fleet-id", &id, "--setup", path.to_str().unwrap()];
            if role == "monitor" {
                args.extend(["--out", "/dev/null"]);
            }
            let r = fleet(&args, Duration::from_secs(30));
            assert_eq!(r.code, Some(1), "{role} {path:?}: {}", r.stderr);
            assert!(
                r.stderr.contains("refusing the run setup") && r.stderr.contains(needle),
                "{role} {path:?}: {}",
                r.stderr
            );
        }
    }
    assert_clean(&id);
}

/// What the soak counts: the files of its fleets, the descriptors any
/// process holds on them, and the processes of its fleets.
#[derive(Debug, PartialEq, Eq)]
struct Resources {
    files: usize,
    descriptors: usize,
    processes: usize,
}

fn resources(ids: &[String]) -> Resources {
    let prefixes: Vec<String> = ids.iter().map(|id| isolation::prefix(id)).collect();
    let claims: Vec<String> = ids.iter().map(|id| format!("/fleets/{id}.lock")).collect();
    let descriptors = std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .flat_map(|p| std::fs::read_dir(p.path().join("fd")).into_iter().flatten().flatten())
        .filter_map(|fd| std::fs::read_link(fd.path()).ok())
        .filter(|target| {
            let t = target.to_string_lossy();
            let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            prefixes.iter().any(|p| name.starts_with(p.as_str())) || claims.iter().any(|c| t.ends_with(c.as_str()))
        })
        .count();
    Resources {
        files: ids.iter().map(|id| isolation::files(id).len()).sum(),
        descriptors,
        processes: ids.iter().map(|id| fleet_processes(id).len()).sum(),
    }
}

/// This process's open descriptors.
fn own_descriptors() -> usize {
    std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count())
}

/// Many short fleets, the launcher of every fifth killed at a different
/// moment (during start-up, or while it runs): every other one completes,
/// and at the end the files, descriptors and processes are what they were.
/// `FLEET_SOAK_RUNS=N` runs N fleets instead of 200 (the long soak in
/// docs/runtime.md).
#[test]
fn soak_short_fleets_with_kills_leaves_what_it_found() {
    let _heavy = exclusive();
    let runs: usize = std::env::var("FLEET_SOAK_RUNS").ok().and_then(|n| n.parse().ok()).unwrap_or(200);
    let ids: Vec<String> = (0..runs).map(|k| fleet_id(&format!("soak{k}"))).collect();
    let start_counts = resources(&ids);
    let own_at_start = own_descriptors();
    let mut completed = 0;
    for (k, id) in ids.iter().enumerate() {
        let args =
            ["run", "--json", "--fleet-id", id, "--robots", "2", "--work", "1", "--max-steps", "60", "--no-record"];
        let running = start(&args, Duration::from_secs(120));
        if k % 5 == 4 {
            // Every fifth: killed after 0 to 400 ms, a different moment each time.
            std::thread::sleep(Duration::from_millis(((k / 5) as u64 * 37) % 400));
            signal(running.pid(), "KILL");
            let _ = running.wait();
            assert_no_orphans(id, "soak");
        } else {
            let v = running.wait().json();
            assert_eq!(v["steps"].as_u64().map(|s| s > 0), Some(true), "{v}");
            completed += 1;
        }
    }
    assert_eq!(completed, runs - runs / 5);
    // The last killed fleet's files go with the next launcher's sweep.
    normal_fleet(&fleet_id("soak-end"));
    assert_eq!(resources(&ids), start_counts);
    assert_eq!(start_counts, Resources { files: 0, descriptors: 0, processes: 0 });
    // This process's own (other tests beside it open and close some too).
    let own = eventually(Duration::from_secs(10), || own_descriptors() <= own_at_start);
    assert!(own, "this process holds {} descriptors, {own_at_start} at the start", own_descriptors());
}
