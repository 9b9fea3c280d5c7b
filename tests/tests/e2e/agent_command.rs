//! `fleet run --agent-command`: a program of one's own as a robot's agent.
//!
//! The example agent (`examples/forager.rs`, the `fleet-agent` node loop
//! with a controller of its own) drives a robot beside built-in agents, is
//! killed and restarted like them; commands that do not exist, exit at once
//! or never join fail the run, named, in bounded time, with nothing left
//! behind.

use crate::harness::{
    assert_clean, assert_refused, example_bin, fleet, fleet_bin, fleet_id, fleet_processes, processes_whose,
    run_recorded,
};
use std::time::{Duration, Instant};

/// The example agent, `examples/forager.rs`.
fn forager() -> String {
    example_bin("forager").to_str().unwrap().to_string()
}

/// The processes still running with `FLEET_ID=id` in their environment:
/// every agent command the launcher of fleet `id` started, whatever its
/// command line.
fn own_agents(id: &str) -> Vec<u32> {
    processes_whose("environ", &format!("\0FLEET_ID={id}\0"))
}

#[test]
fn an_agent_of_ones_own_drives_a_robot_beside_built_in_ones() {
    let id = fleet_id("own-agent");
    let own = format!("2={}", forager());
    let (run, bytes) = run_recorded(&id, &["--robots", "3", "--work", "2", "--agent-command", &own]);
    assert_eq!(run["completed"], true, "{run}");
    assert_eq!(run["agents_started"], 3);
    let steps = run["steps"].as_u64().unwrap();
    let commands = &crate::recording::messages(&bytes)["/commands"];
    let of_robot_2 = commands.iter().filter(|c| c["robot"] == 2).count() as u64;
    assert_eq!(of_robot_2, steps, "robot 2 answers every step");
    // Its own behaviour: the built-in agent would have run otherwise.
    let builtin = crate::harness::run_json(&id, &["--robots", "3", "--work", "2"]);
    assert_ne!(builtin["digest"], run["digest"], "the example agent's robot moves otherwise");
}

#[test]
fn an_agent_of_ones_own_is_killed_and_restarted_like_the_built_in_one() {
    let id = fleet_id("own-agent-restart");
    let own = format!("2={}", forager());
    let args = ["--robots", "3", "--work", "3", "--kill", "2@30", "--restart", "--agent-command", &own];
    let (run, _) = run_recorded(&id, &args);
    let events: Vec<(u64, &str)> = run["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["robot"].as_u64().unwrap(), f["event"].as_str().unwrap()))
        .collect();
    assert_eq!(events, [(2, "killed"), (2, "rejoined")], "{run}");
    assert_eq!(run["completed"], true, "{run}");
    assert_eq!(run["agents_started"], 4, "three agents and one restart");
}

#[test]
fn agent_commands_that_fail_are_named_and_leave_nothing() {
    let cases: &[(&str, &str)] = &[
        (
            "/nonexistent/fleet-agent --fast",
            "cannot start the agent command '/nonexistent/fleet-agent --fast' of robot 2: No such file",
        ),
        ("false", "the agent command 'false' of robot 2 exited with status 1 before it joined"),
        ("sh -c 'exit 3'", "the agent command \"sh -c 'exit 3'\" of robot 2 exited with status 3 before it joined"),
        (
            "sh -c 'exec sleep 600'",
            "the agent command \"sh -c 'exec sleep 600'\" of robot 2 did not join (announce itself to the arena) within the start-up timeout of 2 s",
        ),
    ];
    // Built (if need be) before the clock starts.
    fleet_bin();
    for (k, (cmd, message)) in cases.iter().enumerate() {
        let id = fleet_id(&format!("own-fails-{k}"));
        let own = format!("2={cmd}");
        let started = Instant::now();
        let args = ["run", "--fleet-id", &id, "--robots", "3", "--startup-timeout", "2", "--agent-command", &own];
        let r = fleet(&args, Duration::from_secs(60));
        assert_eq!(r.code, Some(1), "{cmd}: {}", r.stderr);
        assert!(r.stderr.contains(message), "{cmd}: stderr does not say {message:?}: {}", r.stderr);
        assert!(started.elapsed() < Duration::from_secs(20), "{cmd}: took {:?}", started.elapsed());
        assert_clean(&id);
        assert_eq!(fleet_processes(&id), Vec::<u32>::new(), "{cmd}: processes of the fleet left");
        assert_eq!(own_agents(&id), Vec::<u32>::new(), "{cmd}: agent commands left");
        let recording = r.recording.as_ref().unwrap();
        assert!(!recording.exists(), "{cmd}: a failed launch left its recording");
    }
}

#[test]
fn bad_agent_commands_are_refused_before_anything_starts() {
    let cases: &[(&[&str], &str)] = &[
        (&["--robots", "3", "--agent-command", "3=./agent"], "names robot 3, but the fleet has robots 0..3"),
        (&["--agent-command", "1="], "the agent command '' is empty"),
        (&["--agent-command", "1=./a 'b"], "unclosed quote"),
        (&["--agent-command", "1=./a", "--agent-command", "1=./b"], "names robot 1 twice, with './a' and './b'"),
        (&["--agent-command", "./a", "--agent-command", "./b"], "two commands for all robots, './a' and './b'"),
        (&["--agent-command", "1=./a", "--misbehave", "1=stubborn"], "robot 1, which runs the agent command './a'"),
    ];
    assert_refused("run", cases);
}

/// `(robot, event, step)` of a run's faults.
fn faults(run: &serde_json::Value) -> Vec<(u64, String, u64)> {
    let each = run["faults"].as_array().unwrap().iter();
    each.map(|f| (f["robot"].as_u64().unwrap(), f["event"].as_str().unwrap().into(), f["step"].as_u64().unwrap()))
        .collect()
}

/// The built-in agent started as a command (`fleet robot-agent`) is the
/// same agent: the same run as in-process, restart included, which shows
/// that the arguments it is given are the built-in agent's; and one that
/// hangs or crashes after it has joined is a fault of the run, as the
/// built-in agent's would be, not a failed launch.
#[test]
fn the_built_in_agent_as_a_command_is_the_same_agent() {
    let id = fleet_id("own-builtin");
    let agent = format!("{} robot-agent", fleet_bin().display());
    let args = ["--robots", "3", "--work", "2", "--kill", "1@20", "--restart"];
    let sim = crate::harness::sim_json(&args);
    let run = crate::harness::run_json(&id, &[&args[..], &["--agent-command", &agent]].concat());
    for key in ["steps", "completed", "digest", "faults"] {
        assert_eq!(sim[key], run[key], "{key}");
    }
    let hang = format!("2={agent} --misbehave hang@15");
    let args = ["--robots", "3", "--work", "2", "--deadline-ms", "50", "--hang-limit", "3", "--agent-command", &hang];
    assert_eq!(faults(&crate::harness::run_json(&id, &args)), [(2, "hung".to_string(), 15)]);
    let crash = format!("1={agent} --misbehave crash@25");
    let args = ["--robots", "3", "--work", "2", "--deadline-ms", "200", "--agent-command", &crash];
    let run = crate::harness::run_json(&id, &args);
    let faults = faults(&run);
    assert_eq!((faults.len(), faults[0].0, faults[0].1.as_str()), (1, 1, "died"), "{run}");
}
