//! The docs stay true to the code.

use fleet_core::params::Params;
use std::path::PathBuf;

fn repo_file(rel: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn docs_list_every_parameter() {
    let doc = repo_file("docs/model.md");
    for line in Params::builtin().lines() {
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", line.name)))
            .unwrap_or_else(|| panic!("docs/model.md has no row for {}", line.name));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let value = line.value.trim_matches('"');
        assert_eq!(
            cells[2], value,
            "docs/model.md gives {} as {}, the parameter file as {}",
            line.name, cells[2], value
        );
        assert_eq!(cells[4], line.source.to_string(), "source of {}", line.name);
    }
}

#[test]
fn readme_test_command_is_what_ci_runs() {
    let readme = repo_file("README.md");
    let ci = repo_file(".ci/run");
    let command = readme
        .lines()
        .find(|l| l.trim_start().starts_with("cargo test"))
        .expect("README.md gives a cargo test command")
        .trim();
    assert!(ci.contains(command), ".ci/run does not run `{command}`");
}

#[test]
fn readme_sim_example_is_real_output() {
    let readme = repo_file("README.md");
    let start =
        readme.find("```text\nconsume with comm state").expect("README shows a fleet sim summary") + "```text\n".len();
    let shown = &readme[start..start + readme[start..].find("```").unwrap()];
    let run = crate::harness::fleet(
        &["sim", "--task", "consume", "--comm", "state", "--robots", "3", "--work", "5", "--seed", "7"],
        std::time::Duration::from_secs(120),
    );
    run.ok();
    assert_eq!(run.stdout, shown, "README's example output is stale");
}

/// The scheduler examples run what `--shard auto` reads: a Slurm array
/// without a step, and an Indexed Job whose FLEET_SHARDS is its completions.
#[test]
fn the_batch_examples_give_fleet_its_shard() {
    let slurm = repo_file("examples/slurm/sweep.sbatch");
    assert!(slurm.contains("--shard auto"), "{slurm}");
    let array = slurm.lines().find_map(|l| l.strip_prefix("#SBATCH --array=")).expect("an array");
    assert!(!array.contains(':'), "an array with a step cannot be mapped onto shards: {array}");
    let k8s = repo_file("examples/k8s/sweep-job.yaml");
    assert!(k8s.contains("completionMode: Indexed") && k8s.contains("\"--shard\", \"auto\""), "{k8s}");
    let completions = k8s.lines().find_map(|l| l.trim().strip_prefix("completions:")).expect("completions").trim();
    let after = k8s.split("name: FLEET_SHARDS").nth(1).expect("FLEET_SHARDS is set");
    let shards =
        after.lines().find_map(|l| l.trim().strip_prefix("value:")).expect("its value").trim().trim_matches('"');
    assert_eq!(shards, completions, "FLEET_SHARDS must equal the job's completions");
}
