//! `fleet sim` as a user runs it: output, determinism, pairing, bad input.

use crate::harness::{
    Dir, FOLLOWER_BIT_1, GRAZE_AREA_2, SPHERE_FROM_SURFACE, assert_refused, fleet, params_file, sim_json, sim_json_exit,
};
use std::time::Duration;

#[test]
fn json_has_the_documented_keys() {
    let v = sim_json(&[
        "--task", "consume", "--comm", "state", "--robots", "2", "--work", "2", "--seed", "4", "--run", "1",
    ]);
    for key in ["task", "comm", "robots", "work", "seed", "run", "steps", "completed", "timed_out", "digest"] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["task"], "consume");
    assert_eq!(v["comm"], "state");
    assert_eq!(v["robots"], 2);
    assert_eq!(v["work"], 2);
    assert_eq!(v["seed"], 4);
    assert_eq!(v["run"], 1);
    assert_eq!(v["digest"].as_str().unwrap().len(), 16);
}

#[test]
fn same_arguments_give_byte_identical_json() {
    let args = [
        "sim",
        "--json",
        "--task",
        "forage",
        "--comm",
        "goal",
        "--robots",
        "4",
        "--work",
        "3",
        "--seed",
        "9",
        "--drop-rate",
        "0.3",
    ];
    let a = fleet(&args, Duration::from_secs(120));
    let b = fleet(&args, Duration::from_secs(120));
    a.ok();
    assert_eq!(a.stdout, b.stdout);
}

#[test]
fn another_run_index_gives_another_world_and_robots_or_comm_do_not() {
    let base = sim_json(&["--seed", "3", "--run", "0"]);
    let other_run = sim_json(&["--seed", "3", "--run", "1"]);
    assert_ne!(base["world"], other_run["world"]);
    assert_ne!(base["digest"], other_run["digest"]);
    for args in [["--robots", "5"], ["--comm", "goal"], ["--robots", "1"]] {
        let mut a = vec!["--seed", "3", "--run", "0"];
        a.extend_from_slice(&args);
        let v = sim_json(&a);
        assert_eq!(v["world"], base["world"], "{args:?} changed the world");
    }
    // The graze world has the same obstacles, hence the same obstacle count.
    let graze = sim_json(&["--seed", "3", "--run", "0", "--task", "graze"]);
    assert_eq!(graze["obstacles"], base["obstacles"]);
}

#[test]
fn drop_rate_one_equals_no_communication() {
    for task in ["forage", "consume", "graze"] {
        let none = sim_json(&["--task", task, "--comm", "none", "--robots", "4", "--seed", "2"]);
        for comm in ["state", "goal"] {
            let deaf =
                sim_json(&["--task", task, "--comm", comm, "--robots", "4", "--seed", "2", "--drop-rate", "1.0"]);
            assert_eq!(deaf["steps"], none["steps"], "{task}/{comm}");
            assert_eq!(deaf["digest"], none["digest"], "{task}/{comm}");
        }
    }
}

#[test]
fn typical_runs_complete_well_before_the_timeout() {
    for task in ["forage", "consume", "graze"] {
        for comm in ["none", "state", "goal"] {
            let v = sim_json(&["--task", task, "--comm", comm, "--robots", "3", "--work", "3"]);
            assert_eq!(v["completed"], true, "{task}/{comm}: {v}");
            assert!(v["steps"].as_u64().unwrap() < 4000, "{task}/{comm} took {}", v["steps"]);
        }
    }
}

#[test]
fn summary_names_what_was_achieved() {
    let r = fleet(&["sim", "--task", "forage", "--work", "2"], Duration::from_secs(120));
    r.ok();
    assert!(r.stdout.contains("completed in"), "{}", r.stdout);
    assert!(r.stdout.contains("2/2 attractors delivered"), "{}", r.stdout);
    let r = fleet(&["sim", "--task", "graze", "--work", "1"], Duration::from_secs(120));
    assert!(r.stdout.contains("grazable cells grazed"), "{}", r.stdout);
}

#[test]
fn timeout_is_reported_as_max_steps() {
    let v = sim_json(&["--task", "consume", "--work", "7", "--robots", "1", "--max-steps", "50"]);
    assert_eq!(v["completed"], false);
    assert_eq!(v["timed_out"], true);
    assert_eq!(v["steps"], 50);
}

#[test]
fn a_run_whose_robots_all_fail_ends_there_with_exit_3() {
    let kills = ["--robots", "2", "--kill", "0@10", "--kill", "1@20"];
    let v = sim_json_exit(&kills, 3);
    assert_eq!((&v["steps"], &v["all_failed_at"]), (&20.into(), &20.into()), "{v}");
    assert_eq!((&v["completed"], &v["timed_out"]), (&false.into(), &false.into()), "{v}");
    let r = fleet(&["sim", "--robots", "2", "--kill", "0@10", "--kill", "1@20"], Duration::from_secs(120));
    assert_eq!(r.code, Some(3), "{}", r.stderr);
    assert!(r.stdout.contains("\nevery robot has failed at step 20: 0/3 attractors delivered\n"), "{}", r.stdout);
    // Both down at step 20 but restarted: they come back at 30 and the run goes on.
    let v = sim_json(&["--robots", "2", "--kill", "0@20", "--kill", "1@20", "--restart"]);
    assert!(v.get("all_failed_at").is_none(), "{v}");
    assert!(v["steps"].as_u64().unwrap() > 30, "{v}");
    // Other runs have no such key.
    assert!(sim_json(&["--robots", "2", "--kill", "0@10"]).get("all_failed_at").is_none());
    let help = fleet(&["sim", "--help"], Duration::from_secs(60));
    assert!(help.stdout.contains("3 when every robot had failed"), "{}", help.stdout);
}

#[test]
fn print_params_lists_every_value_with_its_source() {
    let r = fleet(&["sim", "--print-params"], Duration::from_secs(60));
    r.ok();
    assert!(r.stdout.lines().count() > 40);
    for needle in ["world.max_steps", "8000", "paper", "chosen", "schema.noise_gain_wander", "task.carry_mass_factor"] {
        assert!(r.stdout.contains(needle), "{needle} missing");
    }
}

#[test]
fn profiles_by_name_list_and_path() {
    let v = sim_json(&["--profile", "drv1,mrv2,mrv2", "--robots", "3", "--work", "1"]);
    assert_eq!(v["profiles"], serde_json::json!(["drv1", "mrv2", "mrv2"]));
    let dir = std::env::temp_dir().join(format!("fleet-profile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("slow.toml");
    std::fs::write(&path, "name = \"slow\"\nmax_velocity = 1.0\n").unwrap();
    let v = sim_json(&["--profile", path.to_str().unwrap(), "--work", "1"]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(v["profiles"][0], "slow");
}

/// Every invalid value gets an error that names it, and a non-zero exit.
#[test]
fn bad_input_is_named_and_fails() {
    let cases: &[(&[&str], &str)] = &[
        (&["--task", "fly"], "fly"),
        (&["--comm", "telepathy"], "telepathy"),
        (&["--robots", "0"], "0"),
        (&["--robots", "500"], "500"),
        (&["--robots", "-1"], "-1"),
        (&["--work", "8"], "8"),
        (&["--work", "0"], "work level 0"),
        (&["--seed", "abc"], "abc"),
        (&["--run", "x"], "x"),
        (&["--profile", "nosuch"], "nosuch"),
        (&["--profile", "drv1,mrv2", "--robots", "3"], "2 device profiles"),
        (&["--obstacles", "90"], "90 %"),
        (&["--obstacles", "-5"], "-5"),
        (&["--mass", "heavy"], "heavy"),
        (&["--drop-rate", "1.5"], "1.5"),
        (&["--drop-rate", "-0.1"], "-0.1"),
        (&["--comm-range", "-3"], "-3"),
        (&["--comm-delay", "99"], "99"),
        (&["--max-steps", "0"], "max steps 0"),
        (&["--params", "/nonexistent/params.toml"], "/nonexistent/params.toml"),
    ];
    assert_refused("sim", cases);
}

/// Each reading of the specification that the sensitivity study moves is
/// wired through: moved in a parameter file, it runs, in the same world,
/// and the run is another.
#[test]
fn each_reading_moved_in_a_parameter_file_changes_the_run() {
    let dir = Dir::new("readings");
    let cases: [(_, &[&str]); 3] = [
        // At level 1 the robots graze from the start to the end; at 3 they
        // wander and look for areas.
        (GRAZE_AREA_2, &["--task", "graze", "--comm", "state", "--robots", "3", "--work", "3"]),
        // With bit 1 this run never ends: followers follow each other.
        (
            FOLLOWER_BIT_1,
            &["--task", "forage", "--comm", "state", "--robots", "4", "--work", "3", "--max-steps", "1000"],
        ),
        (SPHERE_FROM_SURFACE, &["--task", "forage", "--obstacles", "25", "--robots", "2", "--work", "2"]),
    ];
    for (i, (edit, args)) in cases.into_iter().enumerate() {
        let path = params_file(&dir, &format!("moved-{i}.toml"), &[edit]);
        let base = sim_json(args);
        let moved = sim_json(&[args, &["--params", &path]].concat());
        assert_eq!(moved["world"], base["world"], "{edit:?}");
        assert_ne!(moved["digest"], base["digest"], "{edit:?} did not change the run {args:?}");
    }
}

#[test]
fn a_reading_out_of_range_is_named() {
    let dir = Dir::new("readings-refused");
    for (edit, name) in [
        (("[task.graze_area_cells]\nvalue = 1\n", "[task.graze_area_cells]\nvalue = 0\n"), "task.graze_area_cells = 0"),
        (
            ("[task.follower_state_bit]\nvalue = 0\n", "[task.follower_state_bit]\nvalue = 2\n"),
            "task.follower_state_bit = 2",
        ),
        (
            (
                "[schema.obstacle_sphere_from]\nvalue = \"centre\"\n",
                "[schema.obstacle_sphere_from]\nvalue = \"edge\"\n",
            ),
            "schema.obstacle_sphere_from = \"edge\"",
        ),
    ] {
        let path = params_file(&dir, "refused.toml", &[edit]);
        let r = fleet(&["sim", "--params", &path], Duration::from_secs(60));
        assert_ne!(r.code, Some(0), "{name} was accepted");
        assert!(r.stderr.contains(name), "{name} not named: {}", r.stderr);
    }
}

#[test]
fn corrupt_params_file_is_refused() {
    let dir = std::env::temp_dir().join(format!("fleet-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("params.toml");
    std::fs::write(&path, "this is [not toml").unwrap();
    let r = fleet(&["sim", "--params", path.to_str().unwrap()], Duration::from_secs(60));
    std::fs::remove_dir_all(&dir).unwrap();
    assert_ne!(r.code, Some(0));
    assert!(r.stderr.contains("params.toml"), "{}", r.stderr);
}
