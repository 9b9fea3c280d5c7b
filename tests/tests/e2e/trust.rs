//! Who may speak for a robot (issue 31): a hostile agent (`src/bin/hostile.rs`,
//! the built-in agent of its robot that also misbehaves on the wire) harms
//! only itself. Its hellos and commands in another robot's name, and its
//! radio messages in another's name, are dropped and it is named; what it
//! forks ends with it; 1,000 random payloads leave the fleet as if it had
//! simply died.

use crate::harness::{Opts, assert_clean, fleet_bin, fleet_id, fleet_processes, start_with};
use serde_json::Value;
use std::time::{Duration, Instant};

const WATCHDOG: Duration = Duration::from_secs(180);

/// `--agent-command ROBOT=hostile MODE`.
fn hostile(robot: usize, mode: &str) -> String {
    format!("{robot}={} {mode}", env!("CARGO_BIN_EXE_hostile"))
}

/// A finished run: its report, its stderr, and its recording's `/events` lines.
struct Ran {
    report: Value,
    stderr: String,
    events: Vec<String>,
}

/// `fleet run --fleet-id ID ARGS --json` to the end (recorded unless ARGS
/// say `--no-record`), leaving nothing behind.
fn run(id: &str, args: &[&str]) -> Ran {
    let mut all = vec!["run", "--fleet-id", id, "--json", "--quiet"];
    all.extend_from_slice(args);
    fleet_bin();
    let run = start_with(&all, &Opts::default(), WATCHDOG).wait();
    assert_eq!(run.code, Some(0), "{}\n{}", run.stdout, run.stderr);
    let report: Value = serde_json::from_str(run.stdout.lines().last().unwrap()).unwrap();
    let events = match &run.recording {
        Some(path) => crate::recording::messages(&std::fs::read(path).unwrap())["/events"]
            .iter()
            .filter_map(|e| e["message"].as_str().map(str::to_string))
            .collect(),
        None => Vec::new(),
    };
    assert_clean(id);
    Ran { report, stderr: run.stderr.clone(), events }
}

/// The pid the hostile agent says it runs as.
fn hostile_pid(stderr: &str) -> u32 {
    stderr
        .lines()
        .find_map(|l| l.strip_prefix("hostile: process "))
        .and_then(|p| p.trim().parse().ok())
        .unwrap_or_else(|| panic!("the hostile agent named itself: {stderr}"))
}

const SMALL: [&str; 8] = ["--robots", "3", "--work", "3", "--comm", "goal", "--max-steps", "400"];

#[test]
fn a_spoofed_hello_brings_no_robot_back_and_the_spoofer_is_named() {
    // Robot 2 is killed and restarted at step 40 while robot 1's agent
    // announces itself as robot 2, a newer incarnation every step.
    let plan = ["--kill", "2@30", "--restart", "--restart-delay", "10"];
    let honest =
        run(&fleet_id("hello-honest"), &[&SMALL[..], &plan, &["--agent-command", &hostile(1, "die@100000")]].concat());
    let id = fleet_id("hello-spoof");
    let spoof = run(&id, &[&SMALL[..], &plan, &["--agent-command", &hostile(1, "hello-as:2@5")]].concat());
    assert_eq!(spoof.report["agents_started"], 4, "one restart, as planned: {}", spoof.report);
    assert_eq!(spoof.report["digest"], honest.report["digest"], "the run is the honest run");
    let faults: Vec<&str> =
        spoof.report["faults"].as_array().unwrap().iter().map(|f| f["event"].as_str().unwrap()).collect();
    assert_eq!(faults, ["killed", "rejoined"], "{}", spoof.report);
    let pid = hostile_pid(&spoof.stderr);
    let named = format!("process {pid} sent a hello in robot 2's name");
    assert_eq!(spoof.events.iter().filter(|l| l.contains(&named)).count(), 1, "named once: {:?}", spoof.events);
    assert!(spoof.report["foreign_samples"].as_u64().unwrap() > 300, "every one counted: {}", spoof.report);
}

#[test]
fn an_agent_cannot_drive_another_robot() {
    let honest =
        run(&fleet_id("drive-honest"), &[&SMALL[..], &["--agent-command", &hostile(1, "die@100000")]].concat());
    let id = fleet_id("drive-other");
    let taken = run(&id, &[&SMALL[..], &["--agent-command", &hostile(1, "command-as:0@5")]].concat());
    assert_eq!(taken.report["digest"], honest.report["digest"], "robot 0 went its own way");
    assert_eq!(taken.report["steps"], honest.report["steps"]);
    let pid = hostile_pid(&taken.stderr);
    let named = format!("process {pid} sent a command in robot 0's name at step 5: not its agent, dropped");
    assert!(taken.events.iter().any(|l| l == &named), "{named} in {:?}", taken.events);
    assert!(taken.stderr.contains(&format!("robot 1's agent (process {pid}) sent a command in robot 0's name")));
    // The recording holds what the fleet did: not one of its commands.
    assert_eq!(
        taken.report["recording"]["messages"]["/commands"], honest.report["recording"]["messages"]["/commands"],
        "{}",
        taken.report
    );
    assert!(taken.stderr.contains(&format!(
        "monitor: robot 1's agent (process {pid}) sent a command in robot 0's name; it is not recorded"
    )));
}

#[test]
fn a_radio_message_in_another_robots_name_is_dropped() {
    let honest =
        run(&fleet_id("radio-honest"), &[&SMALL[..], &["--agent-command", &hostile(1, "die@100000")]].concat());
    let id = fleet_id("radio-spoof");
    let spoof = run(&id, &[&SMALL[..], &["--agent-command", &hostile(1, "radio-as:0@5")]].concat());
    assert_eq!(spoof.report["digest"], honest.report["digest"], "nobody followed the spoofer");
    let pid = hostile_pid(&spoof.stderr);
    let named = format!("process {pid} sent a radio message in robot 0's name");
    assert!(spoof.events.iter().any(|l| l.contains(&named)), "{named} in {:?}", spoof.events);
    assert_eq!(
        spoof.report["recording"]["messages"]["/radio"], honest.report["recording"]["messages"]["/radio"],
        "the recording holds no spoofed message: {}",
        spoof.report
    );
    assert!(
        spoof
            .stderr
            .contains(&format!("monitor: robot 1's agent (process {pid}) sent a radio message in robot 0's name"))
    );
}

#[test]
fn what_only_the_arena_publishes_is_taken_from_the_arena_alone() {
    let honest =
        run(&fleet_id("arena-honest"), &[&SMALL[..], &["--agent-command", &hostile(1, "die@100000")]].concat());
    let id = fleet_id("arena-spoof");
    // Robot 1's agent publishes robot 0's slices far ahead, kill requests
    // for robot 0 and world states, every step from step 5.
    let spoof = run(&id, &[&SMALL[..], &["--agent-command", &hostile(1, "arena-as:0@5")]].concat());
    assert_eq!(spoof.report["digest"], honest.report["digest"], "robot 0 heard only the arena: {}", spoof.report);
    assert_eq!(spoof.report["steps"], honest.report["steps"]);
    assert_eq!(spoof.report["agents_started"], honest.report["agents_started"], "nobody was killed: {}", spoof.report);
    assert_eq!(spoof.report["faults"], honest.report["faults"]);
    assert_eq!(
        spoof.report["recording"]["messages"], honest.report["recording"]["messages"],
        "the recording holds nothing of it"
    );
    let pid = hostile_pid(&spoof.stderr);
    for said in [
        format!("robot-agent 0: process {pid} sent a perception slice in the arena's place"),
        format!("monitor: process {pid}, not the arena, sent a world state; it is not recorded"),
    ] {
        assert!(spoof.stderr.contains(&said), "{said} in {}", spoof.stderr);
    }
}

/// Processes holding a descriptor of a file of fleet `id` (its iceoryx2
/// files, deleted or not, and its claim).
fn holders(id: &str) -> Vec<(u32, String)> {
    let prefix = fleet_core::isolation::prefix(id);
    let claim = format!("/fleets/{id}.lock");
    let mut found = Vec::new();
    for pid in std::fs::read_dir("/proc").unwrap().flatten().filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
    {
        for fd in std::fs::read_dir(format!("/proc/{pid}/fd")).into_iter().flatten().flatten() {
            let Ok(target) = std::fs::read_link(fd.path()) else { continue };
            let target = target.to_string_lossy().into_owned();
            if target.contains(&prefix) || target.contains(&claim) {
                found.push((pid, target));
            }
        }
    }
    found
}

#[test]
fn what_an_agent_forks_ends_with_the_fleet() {
    let id = fleet_id("forking-agent");
    let args = ["run", "--fleet-id", &id, "--robots", "2", "--max-steps", "60", "--no-record", "--quiet"];
    let own = hostile(1, "fork");
    let all = [&args[..], &["--agent-command", &own]].concat();
    // The harness fails the run if a child of it keeps its stdout or stderr open.
    let r = start_with(&all, &Opts::default(), WATCHDOG).wait();
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    let ended = Instant::now();
    let pid = hostile_pid(&r.stderr);
    std::thread::sleep(Duration::from_secs(1).saturating_sub(ended.elapsed()));
    assert_eq!(fleet_processes(&id), Vec::<u32>::new(), "nothing of fleet {id} runs (the agent was {pid})");
    assert_eq!(holders(&id), Vec::<(u32, String)>::new(), "nobody holds a file of the fleet");
    assert_clean(&id);
}

#[test]
fn a_thousand_hostile_payloads_leave_the_fleet_as_if_their_sender_had_died() {
    let common = ["--robots", "4", "--work", "3", "--comm", "state", "--max-steps", "300", "--no-record"];
    let died = run(&fleet_id("fuzz-died"), &[&common[..], &["--agent-command", &hostile(2, "die@40")]].concat());
    let id = fleet_id("fuzz-hostile");
    let fuzzed = run(&id, &[&common[..], &["--agent-command", &hostile(2, "fuzz:31@40")]].concat());
    let fault = |r: &Value| r["faults"].to_string();
    assert_eq!(fault(&fuzzed.report), fault(&died.report), "robot 2 died at step 40 in both");
    assert_eq!(fuzzed.report["steps"], died.report["steps"]);
    assert_eq!(fuzzed.report["digest"], died.report["digest"], "every other robot went its way");
    assert_eq!(fuzzed.report["agents_started"], 4);
}
