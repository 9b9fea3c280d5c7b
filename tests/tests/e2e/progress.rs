//! Progress on stderr without a terminal (the harness pipes it): a sweep's
//! lines per 5 % up to 100 %, a real-time run's step every 5 s and where it
//! ended, the benchmark's measurement of how many; `--quiet` silences each,
//! a lockstep run shows none, and stdout (`--json`) is the same one object.

use crate::harness::{Dir, assert_clean, exclusive, fleet, fleet_id};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

/// 40 quick runs: every line of a sweep falls on a multiple of 5 %.
const GRID: &str = r#"
name = "progress"
seed = 5
runs = 5
[[study]]
name = "cells"
task = ["forage", "graze"]
comm = ["none", "goal"]
robots = [1, 3]
work = [1]
"#;

/// The lines of `stderr` that begin with `prefix`.
fn lines<'a>(stderr: &'a str, prefix: &str) -> Vec<&'a str> {
    stderr.lines().filter(|l| l.starts_with(prefix)).collect()
}

#[test]
fn a_sweep_without_a_terminal_prints_a_line_per_five_percent_up_to_100() {
    let _alone = exclusive();
    let dir = Dir::new("progress-sweep");
    let grid = dir.path("grid.toml");
    std::fs::write(&grid, GRID).unwrap();
    let (g, out) = (grid.to_str().unwrap(), dir.path("out"));
    let r = fleet(&["sweep", "--json", "--grid", g, "--out", out.to_str().unwrap()], WATCHDOG);
    let summary = r.json();
    assert_eq!(summary["ran"], 40, "{summary}");
    let shown = lines(&r.stderr, "sweep: ");
    assert_eq!(shown.len(), r.stderr.lines().count(), "only progress on stderr: {}", r.stderr);
    let pcts: Vec<u64> = shown
        .iter()
        .map(|l| l.split_whitespace().nth(1).and_then(|p| p.parse().ok()).unwrap_or_else(|| panic!("{l}")))
        .collect();
    assert_eq!(pcts, (1..=20).map(|k| 5 * k).collect::<Vec<u64>>(), "{}", r.stderr);
    assert!(shown[0].contains("(2/40 runs)") && shown[0].contains(" elapsed, about "), "{}", shown[0]);
    assert!(shown[19].starts_with("sweep: 100 % (40/40 runs), ") && shown[19].ends_with(" elapsed"), "{}", shown[19]);

    let quiet = dir.path("quiet");
    let r = fleet(&["sweep", "--json", "--quiet", "--grid", g, "--out", quiet.to_str().unwrap()], WATCHDOG);
    assert_eq!(r.json()["ran"], 40);
    assert_eq!(r.stderr, "", "--quiet prints nothing on stderr");
}

#[test]
fn a_real_time_run_without_a_terminal_prints_its_step_and_where_it_ended() {
    // 350 steps at 50 Hz: 7 s, so the line due at 5 s comes mid-run (Graze
    // at work 7 needs about 1000 steps, so the run goes to its timeout).
    let id = fleet_id("progress-rate");
    let args = ["--task", "graze", "--work", "7", "--max-steps", "350", "--rate", "50", "--no-record"];
    let r = fleet(&[&["run", "--json", "--fleet-id", &id][..], &args].concat(), WATCHDOG);
    let v = r.json();
    assert_clean(&id);
    assert_eq!(v["steps"], 350, "{v}");
    assert_eq!(r.stdout.trim().lines().count(), 1, "stdout is the one JSON object: {}", r.stdout);
    let steps = lines(&r.stderr, "run: step ");
    let mid: Vec<u64> = steps
        .iter()
        .filter(|l| l.contains(" of 350 (") && l.contains(" elapsed, at most "))
        .map(|l| l["run: step ".len()..].split(' ').next().unwrap().parse().unwrap())
        .filter(|&s| s > 0 && s < 350)
        .collect();
    assert!(!mid.is_empty(), "a line names a step of the run: {}", r.stderr);
    let end = lines(&r.stderr, "run: ended at step ");
    assert_eq!(end.len(), 1, "{}", r.stderr);
    assert!(end[0].starts_with("run: ended at step 350 of 350 (100 %), "), "{}", end[0]);
}

#[test]
fn quiet_and_lockstep_runs_print_no_progress() {
    let id = fleet_id("progress-quiet");
    for extra in [&["--rate", "50", "--quiet"][..], &[][..]] {
        let args = [&["run", "--json", "--fleet-id", &id, "--max-steps", "20", "--no-record"][..], extra].concat();
        let r = fleet(&args, WATCHDOG);
        assert_eq!(r.json()["steps"], 20);
        assert_clean(&id);
        assert!(lines(&r.stderr, "run: ").is_empty(), "{extra:?}: {}", r.stderr);
    }
}

#[test]
fn the_benchmark_without_a_terminal_names_its_measurements() {
    let _alone = exclusive();
    let bench = ["bench", "--only", "floor", "--floor-count", "300", "--json"];
    let r = fleet(&bench, WATCHDOG);
    assert_eq!(r.json()["floor"].as_array().map(Vec::len), Some(5));
    let end = lines(&r.stderr, "bench: ");
    assert!(end.last().is_some_and(|l| l.starts_with("bench: 5 of 5 measurements done, ")), "{}", r.stderr);
    let r = fleet(&[&bench[..], &["-q"]].concat(), WATCHDOG);
    r.json();
    assert!(lines(&r.stderr, "bench: ").is_empty(), "{}", r.stderr);
}
