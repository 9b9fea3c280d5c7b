//! `fleet sweep` and `fleet report` as a user runs them: resuming, shards,
//! both transports, the drop-rate check, bad input.

use crate::harness::{Dir, alive, assert_clean, assert_refused, eventually, fleet, fleet_id, signal, start};
use fleet::report::format::thousands;
use std::path::{Path, PathBuf};
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

/// Write a grid file into `dir`.
fn grid(dir: &Dir, text: &str) -> String {
    grid_named(dir, "grid.toml", text)
}

/// Write grid `text` into file `name` of `dir`; its path.
fn grid_named(dir: &Dir, name: &str, text: &str) -> String {
    let p = dir.path(name);
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// Every record of a folder's records files, as sorted JSON lines.
fn records(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("runs") && name.ends_with(".jsonl") {
            let text = std::fs::read_to_string(e.path()).unwrap();
            for line in text.lines() {
                let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{name}: {e}: {line}"));
                out.push(v.to_string());
            }
        }
    }
    out.sort();
    out
}

fn sweep(args: &[&str]) -> serde_json::Value {
    let mut all = vec!["sweep", "--json"];
    all.extend_from_slice(args);
    fleet(&all, WATCHDOG).json()
}

const CELLS: &str = r#"
name = "resume"
seed = 3
runs = 12
[[study]]
name = "cells"
task = ["forage", "graze"]
comm = ["none", "goal"]
robots = [1, 3]
work = [1, 2]
"#;

#[test]
fn an_interrupted_sweep_resumes_to_the_records_of_an_uninterrupted_one() {
    // Sweeps take both cores.
    let _alone = crate::harness::exclusive();
    let (whole, cut, killed) = (Dir::new("whole"), Dir::new("cut"), Dir::new("killed"));
    let file = grid(&whole, CELLS);
    let s = sweep(&["--grid", &file, "--out", whole.s()]);
    assert_eq!((s["grid_runs"].as_u64(), s["ran"].as_u64(), s["skipped"].as_u64()), (Some(192), Some(192), Some(0)));
    let reference = records(&whole.0);
    assert_eq!(reference.len(), 192);

    // Cut short by hand: ten records and half of the eleventh.
    std::fs::copy(whole.path("sweep.json"), cut.path("sweep.json")).unwrap();
    let text = std::fs::read_to_string(whole.path("runs.jsonl")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let partial = format!("{}\n{}", lines[..10].join("\n"), &lines[10][..lines[10].len() / 2]);
    std::fs::write(cut.path("runs.jsonl"), partial).unwrap();
    let s = sweep(&["--grid", &file, "--out", cut.s()]);
    assert_eq!((s["ran"].as_u64(), s["skipped"].as_u64()), (Some(182), Some(10)));
    assert_eq!(records(&cut.0), reference, "resumed after a cut-short record");

    // Killed for real, one run at a time, some way in.
    let running = start(&["sweep", "--grid", &file, "--out", killed.s(), "--jobs", "1"], WATCHDOG);
    let pid = running.pid();
    let lines = || std::fs::read_to_string(killed.path("runs.jsonl")).map_or(0, |t| t.lines().count());
    assert!(eventually(Duration::from_secs(60), || lines() >= 20), "the sweep recorded nothing");
    signal(pid, "KILL");
    let r = running.wait();
    assert_eq!(r.code, None, "the sweep ended before it was killed");
    assert!(!alive(pid));
    let before = lines();
    assert!((20..192).contains(&before), "{before} records before the kill");
    let s = sweep(&["--grid", &file, "--out", killed.s()]);
    assert_eq!(s["skipped"].as_u64(), Some(before as u64));
    assert_eq!(s["ran"].as_u64(), Some(192 - before as u64));
    assert_eq!(records(&killed.0), reference, "resumed after a SIGKILL");
    // Nothing is left to do, and nothing is run twice.
    let s = sweep(&["--grid", &file, "--out", killed.s()]);
    assert_eq!((s["ran"].as_u64(), s["skipped"].as_u64()), (Some(0), Some(192)));
    assert_eq!(records(&killed.0).len(), 192);
}

#[test]
fn shards_merged_give_the_report_of_the_whole() {
    // Sweeps take both cores.
    let _alone = crate::harness::exclusive();
    let (whole, shards) = (Dir::new("shard-whole"), Dir::new("shards"));
    let file = grid(&whole, CELLS);
    sweep(&["--grid", &file, "--out", whole.s()]);
    let mut counts = Vec::new();
    // Shard 1 as given; shard 2 as task 7 of a Slurm array 6-8; shard 3 as
    // index 2 of a Kubernetes Indexed Job of 3 completions.
    let envs: [&[(&str, &str)]; 3] = [
        &[],
        &[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "6"),
            ("SLURM_ARRAY_TASK_MAX", "8"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
        &[("JOB_COMPLETION_INDEX", "2"), ("FLEET_SHARDS", "3")],
    ];
    for k in 1..=3 {
        let given = format!("{k}/3");
        let shard = if k == 1 { given.as_str() } else { "auto" };
        let args = ["sweep", "--json", "--grid", &file, "--out", shards.s(), "--shard", shard];
        let s = crate::harness::start_with_env(&args, envs[k - 1], WATCHDOG).wait().json();
        assert_eq!(s["shard"], given, "{s}");
        counts.push(s["ran"].as_u64().unwrap());
        assert_eq!(s["shard_runs"], s["ran"]);
        assert!(shards.path(&format!("runs-{k}-of-3.jsonl")).exists());
    }
    assert_eq!(counts, [64, 64, 64], "disjoint, even shares");
    assert_eq!(records(&shards.0), records(&whole.0));
    let report = |dir: &Dir| fleet(&["report", dir.s(), "--json"], WATCHDOG).json();
    assert_eq!(report(&shards), report(&whole));
    for f in
        ["REPORT.md", "tables/cells.csv", "tables/ratios.csv", "tables/summary.csv", "figures/graze-goal-speedup.svg"]
    {
        let (a, b) = (std::fs::read(whole.path(f)).unwrap(), std::fs::read(shards.path(f)).unwrap());
        assert!(a == b, "{f} differs between the whole and the merged shards");
    }
    let md = std::fs::read_to_string(shards.path("REPORT.md")).unwrap();
    assert!(md.contains("192 of the grid's 192 runs are recorded"), "{md}");
    // A report of one shard alone says what is missing.
    let one = Dir::new("one-shard");
    std::fs::copy(shards.path("sweep.json"), one.path("sweep.json")).unwrap();
    std::fs::copy(shards.path("runs-2-of-3.jsonl"), one.path("runs-2-of-3.jsonl")).unwrap();
    let r = fleet(&["report", one.s(), "--allow-partial"], WATCHDOG);
    r.ok();
    assert!(r.stdout.contains("128 runs of the grid are missing"), "{}", r.stdout);
    // Without --allow-partial it is written all the same, and fails; --json counts per shard.
    let r = fleet(&["report", one.s(), "--json"], WATCHDOG);
    assert_eq!(r.code, Some(5), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("128 of the grid's 192 runs are missing (shard 1/3 misses 64 of 64, shard 3/3 misses 64 of 64)"),
        "{}",
        r.stderr
    );
    let j: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(
        (j["recorded"].as_u64(), j["missing"].as_u64(), j["partial"].as_bool()),
        (Some(64), Some(128), Some(true))
    );
    let shard2 = serde_json::json!({"shard": "2/3", "expected": 64, "recorded": 64, "missing": 0});
    assert_eq!(j["shards"][1], shard2);
    assert!(j["conclusions"].as_array().unwrap().iter().all(|c| c["partial"] == true));
    let md = std::fs::read_to_string(one.path("REPORT.md")).unwrap();
    assert!(md.contains("*(partial data: 64 of 192 runs)*"), "every figure is marked");
    // The whole folder's report has no such marks.
    assert!(!std::fs::read_to_string(shards.path("REPORT.md")).unwrap().contains("partial data"));
}

/// A folder missing 1,000 runs: `missing: 1000` and a failing exit.
#[test]
fn a_report_of_a_folder_missing_runs_counts_them_and_fails() {
    // Sweeps take both cores.
    let _alone = crate::harness::exclusive();
    // 16 cells of 80 runs: 1,280.
    let big = Dir::new("missing-1000-big");
    let file = grid(&big, &CELLS.replace("runs = 12", "runs = 80"));
    sweep(&["--grid", &file, "--out", big.s()]);
    let path = big.path("runs.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() > 1000, "{}", lines.len());
    std::fs::write(&path, lines[1000..].iter().map(|l| format!("{l}\n")).collect::<String>()).unwrap();
    let r = fleet(&["report", big.s(), "--json"], WATCHDOG);
    assert_eq!(r.code, Some(5), "{}", r.stderr);
    let j: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(j["missing"], 1000);
    assert_eq!(j["recorded"].as_u64(), Some(lines.len() as u64 - 1000));
    assert_eq!(j["shards"][0]["missing"], 1000);
    let r = fleet(&["report", big.s(), "--json", "--allow-partial"], WATCHDOG);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
}

#[test]
fn in_process_and_ipc_sweeps_record_the_same_runs() {
    let (inproc, ipc) = (Dir::new("inproc"), Dir::new("ipc"));
    let file = grid(
        &inproc,
        r#"
name = "spot"
seed = 2
runs = 2
[[study]]
name = "cells"
task = ["forage", "consume"]
comm = ["none", "goal"]
robots = [2]
work = [1]
drop_rate = [0.0, 0.5]
[[study]]
name = "kills"
factor = "kills"
task = ["forage"]
comm = ["goal"]
robots = [3]
work = [1]
kills = [1]
kill_step = 20
restart = true
[[study]]
name = "gain-half"
set = { "schema.noise_gain_busy" = 0.05 }
task = ["forage"]
comm = ["goal"]
robots = [2]
work = [1]
"#,
    );
    sweep(&["--grid", &file, "--out", inproc.s()]);
    let id = fleet_id("sweep-ipc");
    let s = sweep(&["--grid", &file, "--out", ipc.s(), "--transport", "ipc", "--fleet-id", &id]);
    assert_eq!((s["ran"].as_u64(), s["transport"].as_str(), s["jobs"].as_u64()), (Some(20), Some("ipc"), Some(1)));
    for k in 0..20 {
        assert_clean(&format!("{id}-{k}"));
    }
    let (a, b) = (records(&inproc.0), records(&ipc.0));
    assert_eq!(a.len(), 20);
    assert_eq!(a, b, "the transports disagree");
    // The study that halves the busy noise gain ran with it, apart from
    // the same cell at baseline.
    let varied: Vec<&String> = a.iter().filter(|r| r.contains(r#""set":{"schema.noise_gain_busy":0.05}"#)).collect();
    assert_eq!(varied.len(), 2);
    let digest = |r: &str| serde_json::from_str::<serde_json::Value>(r).unwrap()["digest"].clone();
    let baseline: Vec<serde_json::Value> = a
        .iter()
        .filter(|r| !r.contains("\"set\"") && r.contains(r#""comm":"goal""#) && r.contains(r#""drop_rate":0.0,"#))
        .filter(|r| r.contains(r#""task":"forage""#) && r.contains(r#""robots":2,"#))
        .map(|r| digest(r))
        .collect();
    assert_eq!(baseline.len(), 2);
    assert!(varied.iter().any(|r| !baseline.contains(&digest(r))), "halving the busy noise changed nothing");
}

const REPLICATED: &str = r#"
name = "replicated"
seed = 3
runs = 2
[[study]]
name = "cells"
task = ["forage"]
comm = ["none", "goal"]
robots = [1, 2]
work = [1]
"#;

#[test]
fn a_sweep_grows_to_more_replicates_and_the_report_gives_their_means() {
    let (one, grown) = (Dir::new("replicates-one"), Dir::new("replicates-grown"));
    let file = grid(&one, REPLICATED);
    let s = sweep(&["--grid", &file, "--out", one.s()]);
    assert_eq!((s["replicates"].as_u64(), s["grid_runs"].as_u64()), (Some(1), Some(8)));
    let s = sweep(&["--grid", &file, "--out", grown.s(), "--replicates", "2"]);
    assert_eq!((s["ran"].as_u64(), s["grown_from"].as_u64()), (Some(16), None));
    let before = records(&grown.0);
    let s = sweep(&["--grid", &file, "--out", grown.s(), "--replicates", "3"]);
    assert_eq!((s["skipped"].as_u64(), s["ran"].as_u64(), s["grown_from"].as_u64()), (Some(16), Some(8), Some(2)));
    let after = records(&grown.0);
    assert!(before.iter().all(|r| after.contains(r)), "growing lost a record");
    // The first replicate is the one-replicate sweep, run for run.
    assert!(records(&one.0).iter().all(|r| after.contains(r)));
    let seeds: std::collections::BTreeSet<u64> =
        after.iter().map(|r| serde_json::from_str::<serde_json::Value>(r).unwrap()["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds.into_iter().collect::<Vec<_>>(), [3, 4, 5]);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(grown.path("sweep.json")).unwrap()).unwrap();
    assert_eq!(manifest["grid"]["replicates"], 3);
    let text = fleet(&["sweep", "--grid", &file, "--out", grown.s(), "--replicates", "3"], WATCHDOG);
    assert!(
        text.ok().stdout.contains("sweep replicated (3 replicates): ran 0 of 24 runs (24 already recorded)"),
        "{}",
        text.stdout
    );
    let shrink = format!("{} holds a sweep of grid 'replicated' with 3 replicates, and 1 given", grown.s());
    assert_refused(
        "sweep",
        &[
            (&["--grid", &file, "--out", grown.s()], &shrink),
            (&["--grid", &file, "--out", grown.s(), "--replicates", "0"], "0 replicates would run nothing"),
            (&["--grid", &file, "--out", grown.s(), "--replicates", "x"], "'x' is not a number of replicates"),
        ],
    );
    assert_eq!(records(&grown.0), after, "a refused sweep touched the records");
    // The report: the protocol's figures, and beside them the replicates'.
    let report = fleet(&["report", grown.s(), "--json"], WATCHDOG).json();
    let protocol = fleet(&["report", one.s(), "--json"], WATCHDOG).json();
    assert_eq!(report["speedup"]["forage"]["avg"], protocol["speedup"]["forage"]["avg"]);
    assert_eq!(report["speedup"]["forage"]["replicates"]["avg"]["n"], 3, "{report}");
    assert_eq!(report["ratios"]["forage"]["goal_vs_none"]["replicates"]["avg_i2"]["n"], 3, "{report}");
    assert_eq!(report["conclusions"][0]["replicates"], 3, "{report}");
    assert!(!protocol.to_string().contains("replicates"), "{protocol}");
    let md = std::fs::read_to_string(grown.path("REPORT.md")).unwrap();
    assert!(md.contains("mean of 3 replicates (95 % CI)") && md.contains("base seeds 3-5"), "{md}");
}

#[test]
fn a_study_that_changes_parameters_is_fleet_sim_with_set() {
    let dir = Dir::new("set");
    let text = REPLICATED.replace("name = \"cells\"", "name = \"gain-double\"\nset = { schema.noise_gain_busy = 0.2 }");
    let file = grid(&dir, &text);
    let out = dir.path("out");
    let out = out.to_str().unwrap();
    sweep(&["--grid", &file, "--out", out]);
    for line in records(&dir.path("out")) {
        let r: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(r["set"]["schema.noise_gain_busy"], 0.2, "{r}");
        let (seed, run, robots) = (r["seed"].to_string(), r["run"].to_string(), r["robots"].to_string());
        let comm = r["comm"].as_str().unwrap();
        let args =
            ["--task", "forage", "--comm", comm, "--robots", &robots, "--work", "1", "--seed", &seed, "--run", &run];
        let set = [&args[..], &["--set", "schema.noise_gain_busy=0.2"]].concat();
        let sim = crate::harness::sim_json(&set);
        assert_eq!((&sim["steps"], &sim["digest"]), (&r["steps"], &r["digest"]), "{r}");
    }
    let report = fleet(&["report", out, "--json"], WATCHDOG).json();
    assert_eq!(report["sensitivity"]["rows"][0]["study"], "gain-double", "{report}");
    assert!(dir.path("out/tables/sensitivity.md").exists());
    let bad = grid_named(&dir, "bad.toml", &text.replace("noise_gain_busy = 0.2", "noise_gain_busy = \"high\""));
    let fresh = dir.path("fresh");
    assert_refused(
        "sweep",
        &[(
            &["--grid", &bad, "--out", fresh.to_str().unwrap()],
            "cannot set parameter schema.noise_gain_busy = \"high\"",
        )],
    );
    assert!(!fresh.exists(), "a refused sweep made its folder");
    assert_refused(
        "sim",
        &[
            (&["--set", "schema.noise_gain_bussy=0.2"], "schema.noise_gain_bussy = 0.2: there is no such parameter"),
            (&["--set", "schema.noise_persistence_busy=2.5"], "expected an integer"),
            (&["--set", "schema.noise_gain_busy"], "is not NAME=VALUE"),
        ],
    );
}

#[test]
fn drop_rate_one_equals_no_communication_cell_by_cell() {
    // Sweeps take both cores.
    let _alone = crate::harness::exclusive();
    let dir = Dir::new("drop");
    let file = grid(
        &dir,
        r#"
name = "drop"
seed = 5
runs = 4
[[study]]
name = "drop_rate"
factor = "drop_rate"
task = ["forage", "consume", "graze"]
comm = ["none", "state", "goal"]
robots = [2, 4]
work = [1, 3]
drop_rate = [0.0, 1.0]
"#,
    );
    sweep(&["--grid", &file, "--out", dir.s()]);
    let recs: Vec<serde_json::Value> = records(&dir.0).iter().map(|l| serde_json::from_str(l).unwrap()).collect();
    let find = |r: &serde_json::Value, comm: &str, drop: f64| {
        recs.iter()
            .find(|o| {
                ["task", "robots", "work", "run"].iter().all(|k| o[k] == r[k])
                    && o["comm"] == comm
                    && o["drop_rate"].as_f64() == Some(drop)
            })
            .unwrap_or_else(|| panic!("no {comm} run at drop {drop} for {r}"))
    };
    let (mut compared, mut helped) = (0, 0);
    for r in recs.iter().filter(|r| r["comm"] != "none") {
        let none = find(r, "none", r["drop_rate"].as_f64().unwrap());
        if r["drop_rate"].as_f64() == Some(1.0) {
            assert_eq!((&r["steps"], &r["digest"]), (&none["steps"], &none["digest"]), "{r} vs {none}");
            // And none itself is untouched by the drop rate.
            let none0 = find(r, "none", 0.0);
            assert_eq!((&none["steps"], &none["digest"]), (&none0["steps"], &none0["digest"]));
            compared += 1;
        } else if r["digest"] != none["digest"] {
            helped += 1;
        }
    }
    assert_eq!(compared, 3 * 2 * 2 * 2 * 4);
    // With the radio on, communication changes runs (else this proves nothing).
    assert!(helped > 0, "no run with communication differs from none");
    let r = fleet(&["report", dir.s(), "--png"], WATCHDOG);
    if r.code == Some(0) {
        let png = std::fs::read(dir.path("figures/drop_rate-forage.png")).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "not a PNG");
    } else {
        // A machine without fonts says so.
        assert!(r.stderr.contains("need a font"), "{}", r.stderr);
        fleet(&["report", dir.s()], WATCHDOG).ok();
    }
    let md = std::fs::read_to_string(dir.path("REPORT.md")).unwrap();
    assert!(md.contains(&format!("**{compared} of {compared} identical**")), "{md}");
    assert!(dir.path("figures/drop_rate-forage.svg").exists());
    let csv = std::fs::read_to_string(dir.path("tables/faults.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 3 * 2, "{csv}");
}

#[test]
fn bad_sweeps_are_refused_and_lose_nothing() {
    let dir = Dir::new("refused");
    let unknown_field = grid(&dir, &CELLS.replace("work = [1, 2]", "work = [1, 2]\nspeed = [3]"));
    let bad_rate = grid_named(&dir, "rate.toml", &CELLS.replace("work = [1, 2]", "work = [1, 2]\ndrop_rate = [1.5]"));
    let empty = grid_named(&dir, "empty.toml", &CELLS.replace("robots = [1, 3]", "robots = []"));
    let out = dir.path("out");
    let out = out.to_str().unwrap();
    assert_refused(
        "sweep",
        &[
            (&[], "give a grid"),
            (&["--preset", "nope"], "unknown preset 'nope'"),
            (&["--preset", "paper", "--shard", "4/3"], "shard 4/3"),
            (&["--preset", "paper", "--shard", "x"], "'x' is not K/N"),
            (&["--preset", "paper", "--shard", "auto"], "no batch scheduler's array variables are set"),
            (&["--preset", "paper", "--jobs", "0"], "0 is not in 1..=1024"),
            (&["--grid", "/nonexistent/grid.toml"], "/nonexistent/grid.toml"),
            (&["--grid", &unknown_field, "--out", out], "speed"),
            (&["--grid", &bad_rate, "--out", out], "drop rate 1.5"),
            (&["--grid", &empty, "--out", out], "empty robots list"),
            (&["--preset", "paper", "--transport", "ipc", "--fleet-id", "bad id"], "bad id"),
        ],
    );
    assert!(!dir.path("out").exists(), "a refused sweep made its folder");
    // A folder of another sweep is not touched.
    let good = grid_named(&dir, "good.toml", &CELLS.replace("runs = 12", "runs = 1"));
    sweep(&["--grid", &good, "--out", out]);
    let before = std::fs::read(dir.path("out/runs.jsonl")).unwrap();
    assert_refused("sweep", &[(&["--preset", "paper", "--out", out], "holds a sweep of another grid")]);
    assert_eq!(std::fs::read(dir.path("out/runs.jsonl")).unwrap(), before);
    // Reports of what is not a sweep folder, or of a corrupt one.
    let mut corrupt = String::from_utf8(before.clone()).unwrap();
    corrupt.insert_str(corrupt.find('\n').unwrap() + 1, "{not a record\n");
    std::fs::write(dir.path("out/runs-2-of-2.jsonl"), corrupt).unwrap();
    assert_refused(
        "report",
        &[
            (&[dir.s()], "not a sweep folder"),
            (&["/nonexistent/sweep"], "/nonexistent/sweep"),
            (&[out], "runs-2-of-2.jsonl line 2 is not a run record"),
        ],
    );
    assert!(!dir.path("out/REPORT.md").exists(), "a refused report wrote something");
}

#[test]
fn a_grid_or_study_name_that_leaves_the_folder_is_refused_before_anything_runs() {
    let dir = Dir::new("names");
    let one = CELLS.replace("runs = 12", "runs = 1");
    let grid_name = grid_named(&dir, "grid-name.toml", &one.replace("\"resume\"", "\"g/../../x\""));
    let study_name = grid_named(&dir, "study-name.toml", &one.replace("\"cells\"", "\"../cells\""));
    let out = dir.path("deep/out");
    let out = out.to_str().unwrap();
    assert_refused(
        "sweep",
        &[
            (&["--grid", &grid_name, "--out", out], "grid name 'g/../../x' leaves the output folder"),
            (&["--grid", &study_name, "--out", out], "study name '../cells' leaves the output folder"),
        ],
    );
    assert!(!dir.path("deep").exists(), "a refused sweep made its folder");
}

/// Every file under `dir` with its bytes.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    files(dir).into_iter().map(|f| (f.clone(), std::fs::read(dir.join(&f)).unwrap())).collect()
}

#[test]
fn a_sweep_over_records_of_another_grid_is_refused_and_touches_nothing() {
    let dir = Dir::new("conflict");
    let one = CELLS.replace("runs = 12", "runs = 1");
    let a = grid_named(&dir, "a.toml", &one);
    let other = one.replace("\"resume\"", "\"other\"").replace(r#"comm = ["none", "goal"]"#, r#"comm = ["none"]"#);
    let b = grid_named(&dir, "b.toml", &other);
    let (of_a, of_b, bare) = (dir.path("a"), dir.path("b"), dir.path("bare"));
    sweep(&["--grid", &a, "--out", of_a.to_str().unwrap()]);
    sweep(&["--grid", &b, "--out", of_b.to_str().unwrap()]);
    // Grid a's records without their sweep.json, and among grid b's.
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(of_a.join("runs.jsonl"), bare.join("runs.jsonl")).unwrap();
    std::fs::copy(of_a.join("runs.jsonl"), of_b.join("runs-2-of-2.jsonl")).unwrap();
    let before: Vec<_> = [&of_a, &of_b, &bare].iter().map(|d| snapshot(d)).collect();
    let (of_a, of_b, bare) = (of_a.to_str().unwrap(), of_b.to_str().unwrap(), bare.to_str().unwrap());
    let no_manifest = format!("{bare} holds records ({bare}/runs.jsonl) but no sweep.json");
    assert_refused(
        "sweep",
        &[
            (&["--grid", &b, "--out", of_a], &format!("{of_a} holds a sweep of another grid")),
            (&["--grid", &b, "--out", of_a], "grid 'resume' in its sweep.json, grid 'other' given"),
            (&["--grid", &b, "--out", bare], &no_manifest),
            (&["--grid", &b, "--out", of_b], &format!("{of_b} holds a record of another grid")),
            (&["--grid", &b, "--out", of_b], "runs-2-of-2.jsonl line "),
            (&["--grid", &b, "--out", of_b], "is not a run of grid 'other'"),
        ],
    );
    let after: Vec<_> = [of_a, of_b, bare].iter().map(|d| snapshot(Path::new(d))).collect();
    assert!(before == after, "a refused sweep touched a folder");
    // The sweep of the folder's own grid still resumes: nothing left to run.
    let s = sweep(&["--grid", &a, "--out", of_a]);
    assert_eq!((s["ran"].as_u64(), s["skipped"].as_u64()), (Some(0), Some(16)));
}

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                todo.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn the_committed_paper_report_is_what_the_code_makes() {
    // Sweeps take both cores.
    let _alone = crate::harness::exclusive();
    let committed = repo("docs/results/paper");
    let manifest = fleet::sweep::Manifest::read(&committed).unwrap();
    // The paper's protocol over base seeds 1-8: seed 1 is the paper preset.
    assert_eq!(manifest.grid, fleet::sweep::Grid::load(Some("paper-x8"), None).unwrap(), "the paper-x8 preset changed");
    assert_eq!(manifest.params, fleet_core::params::Params::builtin(), "the parameter set changed");
    // The records are all the grid's, and the code's: a sample runs again.
    let records = fleet::sweep::read_records(&committed).unwrap();
    assert_eq!(records.len(), 8 * 12_600);
    for r in records.iter().step_by(389) {
        let again = fleet::sweep::run_in_process(&r.key, &manifest.params).unwrap();
        assert_eq!(&again, r, "a committed record is not what the code gives now");
    }
    // The report is the records': made again, it is the same, file by file.
    let dir = Dir::new("committed");
    for f in ["sweep.json", "runs.jsonl"] {
        std::fs::copy(committed.join(f), dir.path(f)).unwrap();
    }
    fleet(&["report", dir.s()], WATCHDOG).ok();
    let made = files(&dir.0);
    assert_eq!(files(&committed), made, "the committed report has other files than a new one");
    for f in &made {
        let (a, b) = (std::fs::read(committed.join(f)).unwrap(), std::fs::read(dir.0.join(f)).unwrap());
        assert!(a == b, "docs/results/paper/{} differs from the report made again", f.display());
    }
    // README shows its summary tables.
    let summary = std::fs::read_to_string(committed.join("tables/summary.md")).unwrap();
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    assert!(readme.contains(summary.trim()), "README.md does not show docs/results/paper/tables/summary.md");
}

#[test]
fn the_committed_sensitivity_report_is_the_sensitivity_preset() {
    let committed = repo("docs/results/sensitivity");
    let manifest = fleet::sweep::Manifest::read(&committed).unwrap();
    let grid = fleet::sweep::Grid::load(Some("sensitivity"), None).unwrap();
    assert_eq!(manifest.grid, grid, "the sensitivity preset changed");
    assert_eq!(manifest.params, fleet_core::params::Params::builtin(), "the parameter set changed");
    let runs = grid.expand(&manifest.params).unwrap().len();
    let md = std::fs::read_to_string(committed.join("REPORT.md")).unwrap();
    let all = format!("{} of the grid's {} runs are recorded", thousands(runs), thousands(runs));
    assert!(md.contains(&all), "{all}: {}", &md[..400]);
    let table = std::fs::read_to_string(committed.join("tables/sensitivity.md")).unwrap();
    assert!(md.contains(table.trim()), "REPORT.md does not hold tables/sensitivity.md");
    for (set, studies) in fleet::report::sensitivity::variants(&grid) {
        if !set.is_empty() {
            assert!(table.contains(&format!("| {} |", studies[0].name)), "no row for {}", studies[0].name);
        }
    }
}

#[test]
fn the_committed_fault_report_is_the_fault_preset() {
    let committed = repo("docs/results/faults");
    let manifest = fleet::sweep::Manifest::read(&committed).unwrap();
    assert_eq!(manifest.grid, fleet::sweep::Grid::load(Some("faults"), None).unwrap(), "the faults preset changed");
    let md = std::fs::read_to_string(committed.join("REPORT.md")).unwrap();
    assert!(md.contains("109,620 of the grid's 109,620 runs are recorded"), "{}", &md[..400]);
    assert!(md.contains("**6,300 of 6,300 identical**"));
    for f in fault_figures() {
        assert!(committed.join("figures").join(&f).exists(), "docs/results/faults/figures/{f} is missing");
    }
}

fn fault_figures() -> Vec<String> {
    let mut out = Vec::new();
    for study in ["drop_rate", "comm_range", "kills", "kills_restart"] {
        for task in ["forage", "consume", "graze"] {
            out.push(format!("{study}-{task}.svg"));
        }
    }
    out
}
