//! World files (`--world`): the shipped lab scenes load and run, in-process
//! and as a fleet; a dumped world gives the run it was dumped from; a bad
//! file is refused with its line and column; a sweep study runs a world.

use crate::harness::{Dir, assert_refused, fleet, fleet_id, run_json, sim_json};
use std::path::PathBuf;
use std::time::Duration;

fn repo(rel: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel).display().to_string()
}

/// What two runs of one scene must share: the steps, how they ended, the
/// trajectory digest and the world's hash.
fn outcome(v: &serde_json::Value) -> (u64, bool, String, String) {
    (
        v["steps"].as_u64().unwrap(),
        v["completed"].as_bool().unwrap(),
        v["digest"].as_str().unwrap().to_string(),
        v["world"].as_str().unwrap().to_string(),
    )
}

#[test]
fn the_lab_scenes_load_and_run_with_the_denning_profiles() {
    let forage = repo("worlds/lab-forage.toml");
    let v = sim_json(&["--world", &forage, "--profile", "drv1,mrv2"]);
    assert_eq!((v["robots"].as_u64(), v["obstacles"].as_u64(), v["attractors"].as_u64()), (Some(2), Some(1), Some(3)));
    assert_eq!(v["completed"], true, "{v}");
    assert_eq!(v["attractors_removed"], 3);
    let consume = repo("worlds/lab-consume.toml");
    let mut digests = Vec::new();
    for comm in ["none", "state", "goal"] {
        let v = sim_json(&["--world", &consume, "--task", "consume", "--comm", comm, "--profile", "drv1,mrv2"]);
        assert_eq!((v["robots"].as_u64(), v["attractors"].as_u64()), (Some(2), Some(1)), "{v}");
        assert_eq!(v["completed"], true, "{comm}: {v}");
        digests.push(v["digest"].as_str().unwrap().to_string());
    }
    // Communication acts in the scene: the three levels move the robots differently.
    assert!(digests[0] != digests[1] && digests[0] != digests[2], "{digests:?}");
}

#[test]
fn a_lab_scene_runs_as_a_fleet_exactly_as_in_process() {
    let forage = repo("worlds/lab-forage.toml");
    let args = ["--world", forage.as_str(), "--profile", "drv1,mrv2", "--comm", "goal"];
    let sim = sim_json(&args);
    // run_json also checks that nothing of the fleet is left and that its
    // recording verifies and holds the run's result.
    let id = fleet_id("world-lab-ipc");
    let run = run_json(&id, &args);
    assert_eq!(outcome(&run), outcome(&sim));
    assert_eq!(run["robots"], 2);
}

#[test]
fn a_dumped_world_gives_the_run_it_was_written_from() {
    let dir = Dir::new("world-dump");
    let cases: &[&[&str]] = &[
        &["--seed", "3", "--robots", "3", "--work", "5"],
        &["--task", "consume", "--comm", "goal", "--robots", "4", "--seed", "7", "--run", "2"],
        &["--task", "graze", "--comm", "state", "--robots", "2", "--work", "2", "--seed", "5"],
        // Sonar perception turns with the heading: the file carries it exactly.
        &["--task", "forage", "--comm", "state", "--robots", "3", "--profile", "drv1", "--obstacles", "5"],
    ];
    for (k, args) in cases.iter().enumerate() {
        let file = dir.path(&format!("world-{k}.toml"));
        let file = file.to_str().unwrap();
        let generated = sim_json(&[&args[..], &["--dump-world", file]].concat());
        let text = std::fs::read_to_string(file).unwrap();
        assert!(text.contains("[[robots]]") && text.contains("heading = "), "{text}");
        // The same arguments with the file: --work (but Graze's) and
        // --obstacles no longer apply, the file's scene does.
        let from_file = sim_json(&[&args[..], &["--world", file]].concat());
        assert_eq!(outcome(&from_file), outcome(&generated), "{args:?}");
        assert!(generated["steps"].as_u64().unwrap() > 10, "{args:?}: {generated}");
    }
}

#[test]
fn bad_world_files_are_refused_naming_the_line_and_the_value() {
    let dir = Dir::new("world-bad");
    let good = std::fs::read_to_string(repo("worlds/lab-forage.toml")).unwrap();
    let line_of = |needle: &str| good.lines().position(|l| l.starts_with(needle)).unwrap() + 1;
    let obstacle = line_of("centre = [32.0, 42.0]");
    let mass = line_of("mass = 5.0");
    let start = line_of("start = [33.0, 32.0]");
    let cases: Vec<(&str, &str, String)> = vec![
        (
            "centre = [32.0, 42.0]",
            "centre = [63.0, 42.0]",
            format!(":{obstacle}:10: obstacle 0 (centre [63, 42], radius 2) leaves the 64 ft arena"),
        ),
        (
            "centre = [32.0, 42.0]",
            "centre = [32.0, 35.0]",
            format!(":{obstacle}:10: obstacle 0 (centre [32, 35], radius 2) overlaps the home base"),
        ),
        (
            "start = [33.0, 32.0]",
            "start = [32.5, 42.5]",
            format!(":{start}:9: robot 0 starts at [32.5, 42.5], inside obstacle 0"),
        ),
        (
            "start = [33.0, 32.0]",
            "start = [-1.0, 32.0]",
            format!(":{start}:9: robot 0 starts at [-1, 32], outside the 64 ft arena"),
        ),
        ("mass = 5.0", "mass = 0.0", format!(":{mass}:8: attractor 0's mass 0 must be positive")),
        ("mass = 5.0", "mass = -2.5", format!(":{mass}:8: attractor 0's mass -2.5 must be positive")),
        ("mass = 5.0", "mass = nan", format!(":{mass}:8: attractor 0's mass NaN is not a finite number")),
        (
            "centre = [32.0, 42.0]",
            "centre = [32.0, inf]",
            format!(":{obstacle}:10: obstacle 0's centre [32, inf] is not a finite point"),
        ),
        ("mass = 5.0", "mass = 5.0\nsmell = 1", format!(":{}:1: unknown field `smell`", mass + 1)),
    ];
    let mut refused: Vec<(Vec<String>, String)> = Vec::new();
    for (k, (from, to, want)) in cases.iter().enumerate() {
        let path = dir.path(&format!("bad-{k}.toml"));
        std::fs::write(&path, good.replacen(from, to, 1)).unwrap();
        let path = path.to_str().unwrap().to_string();
        refused.push((vec!["--world".into(), path.clone()], format!("{path}{want}")));
    }
    let path = repo("worlds/lab-forage.toml");
    refused.push((
        vec!["--world".into(), path.clone(), "--robots".into(), "3".into()],
        format!("--robots 3 does not match the world file {path}, which starts 2 robots"),
    ));
    let cases: Vec<(Vec<&str>, &str)> =
        refused.iter().map(|(a, w)| (a.iter().map(String::as_str).collect(), w.as_str())).collect();
    let cases: Vec<(&[&str], &str)> = cases.iter().map(|(a, w)| (&a[..], *w)).collect();
    assert_refused("sim", &cases);
    assert_refused("run", &cases[..2]);
}

#[test]
fn a_sweep_study_runs_in_a_world_file() {
    let dir = Dir::new("world-sweep");
    let world = repo("worlds/lab-consume.toml");
    let grid = dir.path("grid.toml");
    let text = format!(
        "name = \"lab\"\nseed = 1\nruns = 2\n[[study]]\nname = \"lab\"\ntask = [\"consume\"]\ncomm = [\"none\", \"state\", \"goal\"]\nrobots = [2]\nwork = [1, 3]\nworld = \"{world}\"\n"
    );
    std::fs::write(&grid, text).unwrap();
    let out = dir.path("out");
    let args = ["sweep", "--quiet", "--grid", grid.to_str().unwrap(), "--out", out.to_str().unwrap()];
    fleet(&args, Duration::from_secs(240)).ok();
    let records = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let records: Vec<serde_json::Value> = records.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    // Work is the file's one attractor: 3 levels x 2 runs, not 3 x 2 x 2.
    assert_eq!(records.len(), 6, "{records:?}");
    for r in &records {
        assert_eq!(r["world"], world.as_str());
        assert_eq!(r["work"], 1);
        let (comm, run) = (r["comm"].as_str().unwrap(), r["run"].to_string());
        let sim = sim_json(&["--world", &world, "--task", "consume", "--comm", comm, "--run", &run]);
        assert_eq!(
            (r["steps"].as_u64().unwrap(), r["digest"].as_str().unwrap().to_string()),
            (outcome(&sim).0, outcome(&sim).2)
        );
    }
}
