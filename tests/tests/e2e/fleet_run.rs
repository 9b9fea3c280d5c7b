//! `fleet run`: the arena and one agent per robot as real processes over
//! iceoryx2, compared with the in-process runner, killed for real.

use crate::harness::{
    Dir, FOLLOWER_BIT_1, GRAZE_AREA_2, SPHERE_FROM_SURFACE, alive, assert_clean, assert_refused, eventually, fleet,
    fleet_id, params_file, run_json, run_json_exit, signal, sim_json, sim_json_exit, start,
};
use fleet_core::channels::{Liveness, Role, liveness};
use std::time::{Duration, Instant};

fn same_run(sim: &serde_json::Value, run: &serde_json::Value, what: &str) {
    assert_eq!(run["transport"], "ipc", "{what}");
    for key in ["steps", "digest", "completed", "timed_out", "all_failed_at", "world", "faults"] {
        assert_eq!(run[key], sim[key], "{what}: {key} differs\nsim: {sim}\nrun: {run}");
    }
}

#[test]
fn lockstep_runs_equal_in_process_runs_for_every_task_and_level() {
    let id = fleet_id("equal");
    for task in ["forage", "consume", "graze"] {
        for comm in ["none", "state", "goal"] {
            for degraded in [false, true] {
                let mut args = vec!["--task", task, "--comm", comm, "--robots", "3", "--work", "2", "--seed", "5"];
                if degraded {
                    args.extend(["--drop-rate", "0.3", "--comm-range", "30", "--comm-delay", "2"]);
                }
                let what = format!("{task}/{comm}{}", if degraded { " degraded" } else { "" });
                same_run(&sim_json(&args), &run_json(&id, &args), &what);
            }
        }
    }
}

/// `--params` reaches the agents: with the readings of the specification
/// moved, the processes run what the in-process runner runs, and that is
/// not the baseline's run.
#[test]
fn a_parameter_file_reaches_every_agent() {
    let id = fleet_id("params");
    let dir = Dir::new("run-params");
    let path = params_file(&dir, "moved.toml", &[GRAZE_AREA_2, FOLLOWER_BIT_1, SPHERE_FROM_SURFACE]);
    for task in ["graze", "forage"] {
        let args =
            ["--task", task, "--comm", "state", "--robots", "3", "--work", "2", "--seed", "4", "--max-steps", "600"];
        let moved = [&args[..], &["--params", &path]].concat();
        let sim = sim_json(&moved);
        same_run(&sim, &run_json(&id, &moved), &format!("{task} with the readings moved"));
        assert_ne!(sim["digest"], sim_json(&args)["digest"], "{task}: the readings changed nothing");
    }
}

#[test]
fn radio_changes_during_a_run_equal_in_process() {
    let id = fleet_id("radio");
    for extra in [&["--radio-off-at", "60"][..], &["--drop-schedule", "20:0.5,80:0.9"][..]] {
        let mut args = vec!["--comm", "goal", "--robots", "4", "--work", "3", "--seed", "3"];
        args.extend_from_slice(extra);
        same_run(&sim_json(&args), &run_json(&id, &args), &format!("{extra:?}"));
    }
}

#[test]
fn a_killed_agent_is_named_and_the_run_goes_on() {
    let id = fleet_id("kill");
    let args = ["--comm", "state", "--robots", "4", "--work", "3", "--kill", "1@30"];
    let run = run_json(&id, &args);
    same_run(&sim_json(&args), &run, "kill");
    assert_eq!(run["faults"], serde_json::json!([{"robot": 1, "step": 30, "event": "killed"}]));
    assert!(run["completed"].as_bool().unwrap() || run["timed_out"].as_bool().unwrap());
}

#[test]
fn a_restarted_agent_rejoins_and_the_task_completes() {
    let id = fleet_id("restart");
    let args = ["--comm", "goal", "--robots", "3", "--work", "3", "--kill", "0@40", "--kill", "2@0", "--restart"];
    let run = run_json(&id, &args);
    same_run(&sim_json(&args), &run, "restart");
    let events: Vec<(u64, String)> = run["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["robot"].as_u64().unwrap(), f["event"].as_str().unwrap().to_string()))
        .collect();
    assert!(events.contains(&(0, "rejoined".into())) && events.contains(&(2, "rejoined".into())), "{events:?}");
    assert_eq!(run["completed"], true);
    assert_eq!(run["agents_started"], 5, "three agents and two restarts");
}

/// The exit status of a run that ended because every robot had failed.
const ALL_FAILED: i32 = 3;

#[test]
fn a_fleet_whose_robots_all_fail_ends_at_that_step_as_in_process() {
    let id = fleet_id("all-failed");
    let args = ["--comm", "goal", "--robots", "2", "--work", "2", "--kill", "0@10", "--kill", "1@20"];
    let run = run_json_exit(&id, &args, ALL_FAILED);
    same_run(&sim_json_exit(&args, ALL_FAILED), &run, "every robot killed");
    assert_eq!((&run["steps"], &run["all_failed_at"], &run["timed_out"]), (&20.into(), &20.into(), &false.into()));
    // The last robot's agent crashing on its own ends the run too, at the
    // step the arena marks it dead.
    let args = ["--robots", "2", "--work", "2", "--kill", "0@10", "--misbehave", "1=crash@25", "--deadline-ms", "200"];
    let run = run_json_exit(&id, &args, ALL_FAILED);
    let faults = run["faults"].as_array().unwrap();
    assert_eq!((&faults[1]["robot"], &faults[1]["event"]), (&1.into(), &"died".into()), "{run}");
    assert!(faults[1]["step"].as_u64().unwrap() >= 25, "{run}");
    assert_eq!((&run["steps"], &run["all_failed_at"]), (&faults[1]["step"], &faults[1]["step"]), "{run}");
}

#[test]
fn an_agent_that_crashes_on_its_own_is_survived() {
    let id = fleet_id("crash");
    let run = run_json(&id, &["--robots", "3", "--work", "2", "--misbehave", "1=crash@25", "--deadline-ms", "200"]);
    let faults = run["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{run}");
    assert_eq!(faults[0]["robot"], 1);
    assert_eq!(faults[0]["event"], "died");
    assert!(faults[0]["step"].as_u64().unwrap() >= 25);
    assert!(run["completed"].as_bool().unwrap() || run["timed_out"].as_bool().unwrap());

    // An unplanned restart rejoins whenever the new agent is up; the real-time
    // clock leaves it the time to start.
    let run =
        run_json(&id, &["--robots", "3", "--work", "3", "--misbehave", "1=crash@25", "--restart", "--rate", "100"]);
    let events: Vec<&str> = run["faults"].as_array().unwrap().iter().map(|f| f["event"].as_str().unwrap()).collect();
    assert_eq!(events, vec!["died", "rejoined"], "{run}");
    assert_eq!(run["completed"], true);
}

#[test]
fn an_agent_that_hangs_is_marked_hung_and_stopped() {
    let id = fleet_id("hang");
    let run = run_json(
        &id,
        &["--robots", "3", "--work", "2", "--misbehave", "2=hang@15", "--deadline-ms", "50", "--hang-limit", "3"],
    );
    let faults = run["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{run}");
    assert_eq!((faults[0]["robot"].as_u64(), faults[0]["event"].as_str()), (Some(2), Some("hung")));
    assert_eq!(faults[0]["step"], 15);
    assert!(run["missed_deadlines"].as_u64().unwrap() >= 3);
}

/// An agent that ignores the shutdown, SIGTERM and the arena's end is killed
/// after the grace period; the run's result stands and nothing is left.
#[test]
fn an_agent_that_will_not_exit_is_killed_after_the_run() {
    let id = fleet_id("stubborn");
    let args = ["--robots", "3", "--work", "2"];
    let mut with = args.to_vec();
    with.extend(["--misbehave", "0=stubborn"]);
    same_run(&sim_json(&args), &run_json(&id, &with), "stubborn agent");
}

#[test]
fn an_agent_killed_during_start_up_is_survived() {
    let id = fleet_id("startup");
    let args = ["--robots", "3", "--work", "2", "--kill", "1@0"];
    let run = run_json(&id, &args);
    same_run(&sim_json(&args), &run, "start-up kill");
    assert_eq!(run["faults"][0]["event"], "killed");
    assert_eq!(run["faults"][0]["step"], 0);
}

/// Kill the arena for real: every agent exits on its own, promptly, with a
/// message, and nothing of the fleet stays behind.
#[test]
fn when_the_arena_dies_every_agent_exits_within_two_seconds() {
    let id = fleet_id("arena");
    let running =
        start(&["run", "--fleet-id", &id, "--robots", "3", "--work", "7", "--rate", "20"], Duration::from_secs(120));
    let names: Vec<Role> = (0..3).map(Role::Agent).collect();
    let pid_of = |role: &Role| match liveness(&id, *role).unwrap() {
        Liveness::Alive { pid } => Some(pid),
        _ => None,
    };
    let up = eventually(Duration::from_secs(60), || {
        pid_of(&Role::Arena).is_some() && names.iter().all(|n| pid_of(n).is_some())
    });
    assert!(up, "the fleet did not come up");
    // Let it step for a while: the arena dies in the middle of a run.
    std::thread::sleep(Duration::from_millis(500));
    let agents: Vec<u32> = names.iter().map(|n| pid_of(n).unwrap()).collect();
    let arena = pid_of(&Role::Arena).unwrap();
    // Each process carries its role's name, as top and perf show it.
    let comm = |pid: u32| std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap().trim_end().to_string();
    assert_eq!(comm(arena), "fleet-arena");
    for (i, &pid) in agents.iter().enumerate() {
        assert_eq!(comm(pid), format!("fleet-agent-{i}"));
    }
    signal(arena, "KILL");
    let killed = Instant::now();
    let gone = eventually(Duration::from_secs(5), || agents.iter().all(|&p| !alive(p)));
    let took = killed.elapsed();
    assert!(gone, "agents still running 5 s after the arena died");
    assert!(took < Duration::from_secs(2), "agents took {took:?} to notice the arena's death");
    let run = running.wait();
    assert_ne!(run.code, Some(0), "the launcher reports the arena's death");
    assert!(run.stderr.contains("arena"), "{}", run.stderr);
    let reasons = run.stderr.lines().filter(|l| l.contains("exits") && l.contains("arena")).count();
    assert_eq!(reasons, 3, "every agent says why it exits: {}", run.stderr);
    assert_clean(&id);
}

#[test]
fn two_fleets_at_once_do_not_interfere() {
    let _alone = crate::harness::exclusive();
    let (a, b) = (fleet_id("twin-a"), fleet_id("twin-b"));
    let args_a = ["--comm", "goal", "--robots", "4", "--work", "3", "--seed", "11"];
    let args_b = ["--comm", "state", "--robots", "3", "--work", "4", "--seed", "12", "--task", "consume"];
    let run = |id: &str, args: &[&str]| {
        let mut all = vec!["run", "--json", "--fleet-id", id];
        all.extend_from_slice(args);
        all.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let (ra, rb) = (run(&a, &args_a), run(&b, &args_b));
    let pa = start(&ra.iter().map(String::as_str).collect::<Vec<_>>(), Duration::from_secs(240));
    let pb = start(&rb.iter().map(String::as_str).collect::<Vec<_>>(), Duration::from_secs(240));
    let (ja, jb) = (pa.wait().json(), pb.wait().json());
    same_run(&sim_json(&args_a), &ja, "fleet a");
    same_run(&sim_json(&args_b), &jb, "fleet b");
    assert_clean(&a);
    assert_clean(&b);
}

/// A fleet id in use is refused; Ctrl-C (SIGINT to the launcher) stops the
/// running fleet cleanly.
#[test]
fn a_fleet_id_in_use_is_refused_and_ctrl_c_stops_cleanly() {
    let id = fleet_id("busy");
    let first = start(
        &["run", "--json", "--fleet-id", &id, "--robots", "2", "--work", "7", "--rate", "50"],
        Duration::from_secs(120),
    );
    assert!(eventually(Duration::from_secs(60), || matches!(
        liveness(&id, Role::Arena).unwrap(),
        Liveness::Alive { .. }
    )));
    let second = fleet(&["run", "--fleet-id", &id, "--robots", "2"], Duration::from_secs(60));
    assert_ne!(second.code, Some(0));
    assert!(second.stderr.contains(&format!("fleet id '{id}' is already in use")), "{}", second.stderr);
    // Let it step a while (on a loaded machine the agents can take seconds to start).
    for robot in 0..2 {
        assert!(eventually(Duration::from_secs(60), || matches!(
            liveness(&id, Role::Agent(robot)).unwrap(),
            Liveness::Alive { .. }
        )));
    }
    std::thread::sleep(Duration::from_millis(600));
    signal(first.pid(), "INT");
    let run = first.wait();
    assert_eq!(run.code, Some(130), "stopped by Ctrl-C: {}", run.stderr);
    let v: serde_json::Value = serde_json::from_str(run.stdout.trim()).unwrap();
    assert_eq!(v["stopped"], true);
    assert!(v["steps"].as_u64().unwrap() > 0);
    assert_clean(&id);
}

#[test]
fn sixty_four_robots_run_in_lockstep_to_completion() {
    let id = fleet_id("64");
    // Work 2: a short run, so that 65 processes stay bounded on a loaded
    // 2-core machine.
    let args = ["--robots", "64", "--work", "2", "--comm", "state"];
    let run = run_json(&id, &args);
    assert_eq!(run["robots"], 64);
    assert_eq!(run["completed"], true);
    same_run(&sim_json(&args), &run, "64 robots");
}

#[test]
fn real_time_mode_runs_the_clock_and_counts_late_commands() {
    let id = fleet_id("rt");
    let run = run_json(&id, &["--robots", "2", "--max-steps", "40", "--rate", "200"]);
    assert_eq!(run["steps"], 40);
    assert_eq!(run["mode"], "real time at 200 Hz");
    assert!(run["late_commands"].is_u64());
    // 40 steps at 200 Hz take at least 0.2 s of wall time.
    assert!(run["wall_seconds"].as_f64().unwrap() >= 0.19, "{run}");
}

#[test]
fn spin_then_block_gives_the_same_run() {
    let id = fleet_id("spin");
    let args = ["--robots", "3", "--work", "2", "--comm", "goal"];
    let mut spin = args.to_vec();
    spin.extend(["--wait", "spin:50"]);
    same_run(&sim_json(&args), &run_json(&id, &spin), "spin");
}

/// `--pin` places the processes (a process it cannot pin would be named
/// on stderr), and changes nothing of the run.
#[test]
fn a_pinned_fleet_gives_the_same_run() {
    let id = fleet_id("pin");
    let args = ["--robots", "3", "--work", "2", "--comm", "goal"];
    let mut pinned = vec!["run", "--json", "--no-record", "--pin", "--fleet-id", &id];
    pinned.extend(args);
    let r = fleet(&pinned, Duration::from_secs(240));
    assert_clean(&id);
    assert!(!r.stderr.contains("cannot pin"), "{}", r.stderr);
    let run = r.json();
    assert!(run["mode"].as_str().unwrap().ends_with(", pinned"), "{run}");
    same_run(&sim_json(&args), &run, "pinned");
}

#[test]
fn bad_run_input_is_named_and_fails() {
    let cases: &[(&[&str], &str)] = &[
        (&["--robots", "3", "--kill", "7@10"], "robot 7"),
        (&["--kill", "1@9000"], "9000"),
        (&["--kill", "one@5"], "one"),
        (&["--rate", "0"], "rate 0"),
        (&["--rate", "-5"], "-5"),
        (&["--fleet-id", "bad/id"], "bad/id"),
        (&["--wait", "spin:0"], "spin:0"),
        (&["--kill-random", "9", "--robots", "3"], "9"),
        (&["--restart", "--restart-delay", "0", "--kill", "0@5"], "--restart-delay 0"),
        (&["--record", "/proc/fleet-cannot/run.mcap"], "/proc/fleet-cannot"),
        (&["--record", "x.mcap", "--no-record"], "--no-record"),
        (&["--compression", "bz2"], "bz2"),
        (&["--deadline-ms", "0"], "--deadline-ms"),
        (&["--hang-limit", "0"], "--hang-limit"),
        (&["--startup-timeout", "0"], "--startup-timeout"),
        (&["--record", "/dev/full"], "/dev/full: it is not a regular file"),
    ];
    assert_refused("run", cases);
}
