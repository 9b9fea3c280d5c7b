//! Behaviour files: the paper's tasks as data give the built-in runs, a
//! user's own file runs, and a bad file is refused with its line.

use crate::harness::{Dir, assert_clean, fleet, fleet_id, run_json, sim_json};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(600);

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

fn file(task: &str) -> String {
    repo(&format!("behaviours/{task}.toml")).display().to_string()
}

/// A record's run without its behaviour, and its steps and digest.
fn outcomes(text: &str) -> BTreeMap<String, (u64, String)> {
    text.lines()
        .map(|line| {
            let mut r: serde_json::Map<String, serde_json::Value> = serde_json::from_str(line).unwrap();
            r.remove("behaviour");
            let steps = r.remove("steps").unwrap().as_u64().unwrap();
            let digest = r.remove("digest").unwrap().as_str().unwrap().to_string();
            (serde_json::Value::Object(r).to_string(), (steps, digest))
        })
        .collect()
}

#[test]
fn the_paper_protocol_from_the_files_gives_every_committed_record() {
    // Sweeps take both cores.
    let _alone = crate::harness::exclusive();
    let dir = Dir::new("behaviour-paper");
    let out = dir.path("out");
    let mut args = vec!["sweep", "--preset", "paper-x8", "--quiet", "--out", out.to_str().unwrap()];
    let files: Vec<String> = ["forage", "consume", "graze"].iter().map(|t| file(t)).collect();
    for f in &files {
        args.extend(["--behaviour", f.as_str()]);
    }
    fleet(&args, WATCHDOG).ok();
    let text = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    assert!(text.lines().all(|l| l.contains("\"behaviour\":")), "every record names its behaviour file");
    let ours = outcomes(&text);
    let committed = outcomes(&std::fs::read_to_string(repo("docs/results/paper/runs.jsonl")).unwrap());
    assert_eq!(ours.len(), 100_800);
    assert_eq!(ours.len(), committed.len());
    let differ: Vec<_> = committed.iter().filter(|(k, v)| ours.get(*k) != Some(v)).take(3).collect();
    assert!(differ.is_empty(), "runs from the behaviour files differ from the committed records: {differ:?}");
}

#[test]
fn the_files_follow_the_parameter_set_and_the_profiles_as_the_built_in_does() {
    let cases: &[&[&str]] = &[
        &["--task", "forage", "--comm", "state", "--set", "task.follower_state_bit=1"],
        &["--task", "graze", "--comm", "goal", "--set", "task.graze_area_cells=2"],
        &["--task", "consume", "--comm", "goal", "--set", "schema.obstacle_sphere_from=\"surface\""],
        &["--task", "forage", "--comm", "goal", "--set", "schema.noise_gain_busy=0.2", "--drop-rate", "0.3"],
        &["--task", "forage", "--comm", "none", "--profile", "drv1,mrv2,mrv2", "--max-steps", "1500"],
        &["--task", "graze", "--comm", "state", "--kill", "1@40", "--restart", "--work", "2"],
    ];
    for case in cases {
        let mut built_in = vec!["--robots", "3", "--seed", "5"];
        built_in.extend_from_slice(case);
        let task = case[1];
        let f = file(task);
        let mut from_file = built_in.clone();
        from_file.extend(["--behaviour", f.as_str()]);
        let (a, b) = (sim_json(&built_in), sim_json(&from_file));
        assert_eq!((&a["steps"], &a["digest"]), (&b["steps"], &b["digest"]), "{case:?}");
    }
}

#[test]
fn a_fleet_of_processes_runs_the_file_as_the_in_process_runner_does() {
    let id = fleet_id("behaviour-ipc");
    let f = file("forage");
    let args = ["--behaviour", f.as_str(), "--comm", "goal", "--robots", "3", "--work", "2", "--seed", "3"];
    let fleet_run = run_json(&id, &[&args[..], &["--no-record"]].concat());
    let sim = sim_json(&args);
    assert_eq!((&fleet_run["steps"], &fleet_run["digest"]), (&sim["steps"], &sim["digest"]));
    assert_eq!(fleet_run["completed"], true);
    assert_clean(&id);
}

#[test]
fn the_homing_example_completes_and_heads_home_after_a_fruitless_search() {
    use fleet::sim::{Setup, Sim};
    use fleet_core::behaviour::Behaviour;
    use fleet_core::config::{CommLevel, RunConfig, Task};
    use fleet_core::params::Params;
    use fleet_core::wire::RobotState;
    let path = repo("behaviours/examples/homing.toml");
    let b = std::sync::Arc::new(Behaviour::from_file(&path).unwrap());
    let params = Params::builtin();
    let (mut completed, mut homing, mut other) = (0, 0, 0);
    for run in 0..6 {
        let mut config = RunConfig::new(&params, Task::Forage, CommLevel::None, 3, 3, 1, run);
        let plain = Sim::new(Setup::new(config.clone(), params.clone(), &[]).unwrap()).unwrap().run();
        config.behaviour = Some(b.clone());
        let mut sim = Sim::new(Setup::new(config, params.clone(), &[]).unwrap()).unwrap();
        let mut seen_homing = false;
        while !sim.finished() {
            sim.step();
            seen_homing |= sim.commands().iter().any(|c| c.state() == RobotState::SeekGoal);
        }
        let result = sim.result();
        completed += result.completed as usize;
        homing += seen_homing as usize;
        // A run done before any search ran out is the built-in Forage's.
        assert_eq!(seen_homing, result.digest != plain.digest, "run {run}");
        other += (result.digest != plain.digest) as usize;
    }
    assert_eq!(completed, 6, "every run completes");
    assert!(homing >= 1 && other == homing, "some robot gave up a search and headed home");
    // It runs only at the level it is written for.
    let r = fleet(&["sim", "--behaviour", path.to_str().unwrap(), "--comm", "state"], WATCHDOG);
    assert!(r.code.is_some_and(|c| c != 0), "{}", r.stderr);
    assert!(r.stderr.contains("behaviour 'homing' runs at level none, not at level state"), "{}", r.stderr);
}

/// forage.toml with `from` replaced by `to` (which must be there once).
fn mutated(dir: &Dir, name: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(repo("behaviours/forage.toml")).unwrap();
    assert_eq!(text.matches(from).count(), 1, "{name}: '{from}' is not in forage.toml once");
    let path = dir.path(&format!("{name}.toml"));
    std::fs::write(&path, text.replace(from, to)).unwrap();
    path.display().to_string()
}

/// The line of forage.toml on which `needle` first stands.
fn line_of(needle: &str) -> usize {
    let text = std::fs::read_to_string(repo("behaviours/forage.toml")).unwrap();
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn bad_behaviour_files_are_refused_with_their_line_before_anything_runs() {
    let dir = Dir::new("behaviour-bad");
    let acquire_rule = "transitions = [{ when = \"target_lost\", to = \"wander\" }]";
    // (name, replace, with, the line the error names, what it says)
    let cases: &[(&str, &str, &str, usize, &str)] = &[
        (
            "syntax",
            "report = \"acquire\"",
            "report = acquire\"",
            line_of("report = \"acquire\""),
            "missing opening quote",
        ),
        (
            "unknown-key",
            "report = \"acquire\"",
            "report = \"acquire\"\ncolour = \"red\"",
            line_of("report = \"acquire\"") + 1,
            "unknown field `colour`",
        ),
        (
            "unknown-schema",
            "{ schema = \"avoid_static_obstacle\" },\n    { schema = \"avoid_robots\", gain = \"schema.robot_gain_wander\" }",
            "{ schema = \"avoid_walls\" },\n    { schema = \"avoid_robots\", gain = \"schema.robot_gain_wander\" }",
            line_of("{ schema = \"avoid_static_obstacle\" }"),
            "unknown schema 'avoid_walls'",
        ),
        (
            "unknown-trigger",
            acquire_rule,
            "transitions = [{ when = \"bored\", to = \"wander\" }]",
            line_of(acquire_rule),
            "unknown trigger 'bored'",
        ),
        (
            "missing-state",
            acquire_rule,
            "transitions = [{ when = \"target_lost\", to = \"sleep\" }]",
            line_of(acquire_rule),
            "transition to 'sleep', a state that does not exist",
        ),
        (
            "unreached",
            "{ when = \"heard_goal\", to = \"seek_goal\", comm = \"goal\" }",
            "{ when = \"heard_goal\", to = \"follow\", comm = \"goal\" }",
            line_of("[states.seek_goal]"),
            "state 'seek_goal' is never reached",
        ),
        ("no-initial", "initial = \"wander\"\n", "", 1, "missing field `initial`"),
        (
            "bad-initial",
            "initial = \"wander\"",
            "initial = \"roam\"",
            line_of("initial = \"wander\""),
            "initial state 'roam' does not exist",
        ),
        (
            "negative-gain",
            "gain = \"schema.robot_gain_wander\"",
            "gain = -0.5",
            line_of("gain = \"schema.robot_gain_wander\""),
            "is negative",
        ),
        (
            "infinite-gain",
            "gain = \"schema.robot_gain_deliver\"",
            "gain = inf",
            line_of("gain = \"schema.robot_gain_deliver\""),
            "is not a finite number",
        ),
        (
            "nan-gain",
            "gain = \"schema.robot_gain_deliver\"",
            "gain = nan",
            line_of("gain = \"schema.robot_gain_deliver\""),
            "is not a finite number",
        ),
        (
            "unknown-param",
            "gain = \"schema.robot_gain_deliver\"",
            "gain = \"schema.robot_gain_carry\"",
            line_of("gain = \"schema.robot_gain_deliver\""),
            "'schema.robot_gain_carry' is not a number of the parameter set",
        ),
        (
            "cannot-carry",
            "initial = \"wander\"",
            "initial = \"wander\"\ncomm = [\"none\", \"state\"]",
            line_of("broadcast = { state_bit = 1, goal = \"target\" }") + 1,
            "broadcasts a goal, but this behaviour runs only at levels none, state",
        ),
        (
            "state-bit-2",
            "broadcast = { state_bit = 0 }\n\n[states.acquire]",
            "broadcast = { state_bit = 2 }\n\n[states.acquire]",
            line_of("broadcast = { state_bit = 0 }"),
            "the state bit is one bit",
        ),
        (
            "no-target",
            "{ when = \"heard_busy\", to = \"follow\", comm = \"state\" }",
            "{ when = \"arrived\", to = \"follow\", comm = \"state\" }",
            line_of("{ when = \"heard_busy\", to = \"follow\", comm = \"state\" }"),
            "state 'wander' has no target (no move_to_goal), so 'arrived' cannot happen there",
        ),
        (
            "two-goals",
            "{ schema = \"move_to_goal\", target = \"home\" },",
            "{ schema = \"move_to_goal\", target = \"home\" },\n    { schema = \"move_to_goal\", target = \"leader\" },",
            line_of("{ schema = \"move_to_goal\", target = \"home\" },") + 1,
            "two move_to_goal",
        ),
        (
            "area-in-forage",
            "target = \"attractor\"",
            "target = \"area\"",
            line_of("target = \"attractor\""),
            "a forage world has no ungrazed area",
        ),
        (
            "unknown-report",
            "report = \"deliver\"",
            "report = \"carry\"",
            line_of("report = \"deliver\""),
            "unknown report 'carry'",
        ),
        (
            "timer-no-steps",
            "{ when = \"delivered\", to = \"wander\" }",
            "{ when = \"timer\", to = \"wander\" }",
            line_of("{ when = \"delivered\", to = \"wander\" }"),
            "the trigger timer needs 'steps'",
        ),
    ];
    for (name, from, to, line, says) in cases {
        let path = mutated(&dir, name, from, to);
        let r = fleet(&["sim", "--behaviour", &path, "--robots", "2"], WATCHDOG);
        assert!(r.code.is_some_and(|c| c != 0), "{name}: {}", r.stderr);
        let at = format!("{path}:{line}:");
        assert!(r.stderr.contains(&at), "{name}: the error does not name {at}: {}", r.stderr);
        assert!(r.stderr.contains(says), "{name}: the error does not say '{says}': {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{name}: {}", r.stderr);
    }
    // A file for another task, a missing file.
    let r = fleet(&["sim", "--behaviour", &file("graze"), "--task", "forage"], WATCHDOG);
    assert!(r.stderr.contains("behaviour 'graze' is written for graze, but the run's task is forage"), "{}", r.stderr);
    let r = fleet(&["sim", "--behaviour", dir.path("none.toml").to_str().unwrap()], WATCHDOG);
    assert!(r.stderr.contains("cannot read the behaviour file"), "{}", r.stderr);
    assert!(r.code.is_some_and(|c| c != 0));
}
