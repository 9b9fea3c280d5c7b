//! Latency profiling of a real fleet: `fleet run --latency` reports every
//! stage and records the samples; without it nothing is stamped.

use crate::harness::{fleet_id, run_recorded};
use crate::recording::messages;

fn ordered(q: &serde_json::Value, what: &str) {
    let f = |k: &str| q[k].as_f64().unwrap_or_else(|| panic!("{what}: no {k} in {q}"));
    let (p50, p90, p99, p999, max) = (f("p50_us"), f("p90_us"), f("p99_us"), f("p999_us"), f("max_us"));
    assert!(p50 > 0.0, "{what}: {q}");
    assert!(p50 <= p90 && p90 <= p99 && p99 <= p999 && p999 <= max * 1.01, "{what}: {q}");
}

#[test]
fn a_profiled_fleet_reports_and_records_every_stage() {
    let id = fleet_id("latency");
    let args = ["--robots", "3", "--work", "2", "--comm", "goal", "--latency", "--kill", "1@40"];
    let (v, bytes) = run_recorded(&id, &args);
    let steps = v["steps"].as_u64().unwrap();
    assert!(steps > 40, "{v}");
    let l = &v["latency"];
    assert_eq!(l["step"]["count"].as_u64(), Some(steps), "{l}");
    ordered(&l["step"], "step");
    for stage in ["perception", "compute", "command", "round_trip"] {
        ordered(&l[stage], stage);
        // Robot 1 answered steps 1-39, the others every step.
        assert_eq!(l[stage]["count"].as_u64(), Some(2 * steps + 39), "{stage}: {l}");
    }
    let robots = l["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 3);
    for (i, r) in robots.iter().enumerate() {
        let expect = if i == 1 { 39 } else { steps };
        assert_eq!(r["round_trip"]["count"].as_u64(), Some(expect), "robot {i}: {r}");
        ordered(&r["round_trip"], "round trip");
        assert_eq!(r["missed_deadlines"], 0);
    }

    // The same samples, step by step, in the recording.
    let m = messages(&bytes);
    let recorded = &m["/latency"];
    assert_eq!(recorded.len() as u64, steps);
    for (k, s) in recorded.iter().enumerate() {
        let step = s["step"].as_u64().unwrap();
        assert_eq!(step, k as u64 + 1, "in step order");
        let rs = s["robots"].as_array().unwrap();
        let ids: Vec<u64> = rs.iter().map(|r| r["robot"].as_u64().unwrap()).collect();
        assert_eq!(ids, if step < 40 { vec![0, 1, 2] } else { vec![0, 2] }, "step {step}");
        let step_us = s["step_us"].as_f64().unwrap();
        for r in rs {
            let f = |k: &str| r[k].as_f64().unwrap();
            // The stages lie inside the round trip, which lies inside the step.
            let inside = f("perception_us") + f("compute_us") + f("command_us");
            assert!(inside <= f("round_trip_us") + 1e-6, "step {step}: {r}");
            assert!(f("round_trip_us") <= step_us + 1e-6, "step {step}: {r} in {step_us} us");
            assert!(f("perception_us") > 0.0 && f("command_us") > 0.0, "step {step}: {r}");
        }
    }
    // The commands carry the agents' stamps.
    for c in &m["/commands"] {
        let t = &c["latency"];
        let f = |k: &str| t[k].as_u64().unwrap_or_else(|| panic!("{c}"));
        assert!(f("published") < f("received") && f("received") <= f("computed") && f("computed") <= f("sent"), "{c}");
    }
}

#[test]
fn without_profiling_nothing_is_stamped() {
    let id = fleet_id("no-latency");
    let (v, bytes) = run_recorded(&id, &["--robots", "2", "--work", "1"]);
    assert!(v.get("latency").is_none(), "{v}");
    let m = messages(&bytes);
    assert!(!m.contains_key("/latency"), "latency samples without --latency");
    assert!(!m["/commands"].is_empty());
    for c in &m["/commands"] {
        assert!(c.get("latency").is_none(), "a stamped command: {c}");
    }
}

/// Agents that count their commands wake the arena once a step: over a run
/// of 8 robots the arena waits for commands no more often than it steps
/// (and a few stale notifications of the start-up), no step needs a
/// deadline to find commands that were all in, and the run is the one the
/// agents run when each notifies after every command (the baseline, which
/// wakes it many times a step).
#[test]
fn counting_agents_wake_the_arena_once_a_step() {
    let runs: Vec<serde_json::Value> = [&[][..], &["--notify-every-command"][..]]
        .iter()
        .enumerate()
        .map(|(k, extra)| {
            let id = fleet_id(&format!("wake-{k}"));
            // A long deadline: on a loaded machine an agent kept from the
            // core for a second would add waits that are not the design's.
            let mut args =
                vec!["--robots", "8", "--work", "3", "--comm", "none", "--no-record", "--deadline-ms", "20000"];
            args.extend_from_slice(extra);
            crate::harness::run_json(&id, &args)
        })
        .collect();
    let [counting, every] = [&runs[0], &runs[1]];
    for key in ["steps", "digest", "completed"] {
        assert_eq!(counting[key], every[key], "{key}: the same run either way");
    }
    let steps = counting["steps"].as_u64().unwrap();
    assert!(steps > 20, "{counting}");
    let wakeups = |v: &serde_json::Value| v["arena_wakeups"].as_u64().unwrap();
    eprintln!(
        "{steps} steps: the arena waited {} times, {} with every command notifying",
        wakeups(counting),
        wakeups(every)
    );
    assert!(wakeups(counting) <= steps + 3, "{} waits in {steps} steps: {counting}", wakeups(counting));
    assert!(wakeups(counting) > 0, "{counting}");
    assert_eq!(counting["unwoken_steps"], 0, "{counting}");
    assert_eq!(counting["missed_deadlines"], 0, "{counting}");
}

/// The benchmark's Unix-socket fleet runs the very run the iceoryx2 fleet
/// runs, pinned or not (the bench itself fails otherwise, so the test's
/// success is that check), and reports its step times and slice sizes,
/// each transport's step against its own floor, measured in the same run.
#[test]
fn the_socket_transport_runs_the_same_run_as_iceoryx2() {
    let _alone = crate::harness::exclusive();
    let r = crate::harness::fleet(
        &[
            "bench",
            "--only",
            "sockets",
            "--lockstep-robots",
            "1,3",
            "--lockstep-steps",
            "150",
            "--floor-count",
            "300",
            "--json",
        ],
        std::time::Duration::from_secs(240),
    );
    let v = r.json();
    let floor = v["floor"].as_array().unwrap();
    let modes: Vec<&str> = floor.iter().map(|f| f["mode"].as_str().unwrap()).collect();
    assert_eq!(modes, ["busy", "event", "socket-busy", "socket", "futex"]);
    for f in floor {
        assert_eq!(f["round_trip"]["count"], 300, "{f}");
        assert!(f["round_trip"]["p50_us"].as_f64().unwrap() > 0.0, "{f}");
    }
    let figures = v["sockets"].as_array().unwrap();
    assert_eq!(figures.len(), 4, "each size unpinned, then pinned");
    for (f, (robots, pinned)) in figures.iter().zip([(1, false), (1, true), (3, false), (3, true)]) {
        assert_eq!(f["sockets"]["robots"], robots);
        assert_eq!(f["iceoryx2"]["pinned"], pinned, "{f}");
        assert!(f["sockets"]["step"]["count"].as_u64().unwrap() > 0, "{f}");
        assert!(f["sockets"]["slice_bytes"].as_f64().unwrap() > 50.0, "{f}");
        for over in ["iceoryx2_vs_floor", "sockets_vs_floor"] {
            assert!(f[over].as_f64().unwrap() > 0.0, "{over}: {f}");
        }
        // The baseline, beside it: the same run, every command notifying.
        assert_eq!(f["iceoryx2"]["notify"], "last", "{f}");
        assert_eq!(f["iceoryx2_every"]["notify"], "every", "{f}");
        assert_eq!(f["iceoryx2_every"]["digest"], f["iceoryx2"]["digest"], "{f}");
        assert!(f["every_ratio"].as_f64().unwrap() > 0.0, "{f}");
        for fleet in ["iceoryx2", "iceoryx2_every"] {
            assert!(f[fleet]["wakeups_per_step"].as_f64().unwrap() >= 0.0, "{fleet}: {f}");
        }
    }
    // The arena waits only for a command not yet in: one robot may answer
    // before the arena looks in all of a short run's steps (seen under a
    // full suite's load), but not every fleet of every cell.
    for fleet in ["iceoryx2", "iceoryx2_every"] {
        let woken: f64 = figures.iter().map(|f| f[fleet]["wakeups_per_step"].as_f64().unwrap()).sum();
        assert!(woken > 0.0, "{fleet}: no cell's arena ever waited: {figures:?}");
    }
    // 3 robots over 1, unpinned and pinned.
    let scaling = v["scaling"].as_array().unwrap();
    assert_eq!(scaling.len(), 2, "{scaling:?}");
    for (s, pinned) in scaling.iter().zip([false, true]) {
        assert_eq!(
            (s["pinned"].as_bool(), s["robots"].as_u64(), s["of_robots"].as_u64()),
            (Some(pinned), Some(3), Some(1))
        );
        for t in ["iceoryx2", "iceoryx2_every", "sockets"] {
            assert!(s[t].as_f64().unwrap() > 0.0, "{t}: {s}");
        }
    }
}
