//! The docs stay true to the code.
//!
//! Every deterministic line that README.md and docs/*.md show (summaries,
//! digests, message counts, key lists, option tables) is compared with what
//! the real `fleet` binary prints, so a change of behaviour fails here until
//! the docs say it too. A shown output is compared line by line, as
//! whitespace-separated words (so column widths do not matter); a line that
//! depends on the machine (a time, a rate, a fleet id) is listed in its test
//! as [`Machine`], naming the words of it that are not compared and why. A
//! shown line `...` ends the comparison of its block: the rest is elided.
//! The README's results tables are checked against the committed report by
//! `sweep::the_committed_paper_report_is_the_paper_x8_preset`.

use crate::harness::{Dir, Opts, Run};
use fleet::report::format::thousands;
use fleet_core::params::Params;
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::time::Duration;

fn repo_file(rel: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join(rel);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

const WATCHDOG: Duration = Duration::from_secs(240);

/// A fenced block of a doc: its info string (`sh`, `text`, ...), the
/// 1-based line number of its first content line, and its lines.
struct Block {
    info: String,
    first: usize,
    lines: Vec<String>,
}

fn blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<Block> = None;
    for (i, line) in text.lines().enumerate() {
        match (&mut open, line.trim_start().strip_prefix("```")) {
            (None, Some(info)) => open = Some(Block { info: info.trim().to_string(), first: i + 2, lines: vec![] }),
            (Some(_), Some(_)) => out.push(open.take().unwrap()),
            (Some(b), None) => b.lines.push(line.to_string()),
            (None, None) => {}
        }
    }
    out
}

/// The `text` block shown after the `sh` block that holds `command`.
fn shown_output(doc: &str, command: &str) -> Block {
    let all = blocks(&repo_file(doc));
    let at = all
        .iter()
        .position(|b| b.info == "sh" && b.lines.iter().any(|l| l.trim() == command))
        .unwrap_or_else(|| panic!("{doc} has no ```sh block with `{command}`"));
    all.into_iter()
        .skip(at + 1)
        .find(|b| b.info == "text")
        .unwrap_or_else(|| panic!("{doc} shows no output after `{command}`"))
}

/// A doc's `command` as the environment it sets and the arguments of
/// `fleet`: `NAME=VALUE ... fleet ARGS`, or the README's `cargo run
/// --release -- ARGS`, which is the same.
fn command(command: &str) -> (Vec<(&str, &str)>, Vec<&str>) {
    if let Some(rest) = command.strip_prefix("cargo run --release -- ") {
        return (Vec::new(), rest.split_whitespace().collect());
    }
    let mut words = command.split_whitespace().peekable();
    let mut env = Vec::new();
    while let Some((name, value)) = words.peek().and_then(|w| w.split_once('=')) {
        env.push((name, value));
        words.next();
    }
    assert_eq!(words.next(), Some("fleet"), "`{command}` is not a fleet command");
    (env, words.collect())
}

/// The arguments of `fleet` of a doc's `command`, which sets no variables.
fn args(c: &str) -> Vec<&str> {
    let (env, args) = command(c);
    assert!(env.is_empty(), "`{c}` sets variables");
    args
}

/// A shown line that depends on the machine: the one that starts with
/// `starts_with` (after leading spaces), or whose second word is `second`
/// when `starts_with` is empty. Its words at the positions `skip` (from 0)
/// are not compared, for the reason `why`; the others are.
struct Machine {
    starts_with: &'static str,
    second: &'static str,
    skip: &'static [usize],
    why: &'static str,
}

impl Machine {
    const fn starting(starts_with: &'static str, skip: &'static [usize], why: &'static str) -> Machine {
        Machine { starts_with, second: "", skip, why }
    }

    fn matches(&self, line: &str) -> bool {
        if self.starts_with.is_empty() {
            line.split_whitespace().nth(1) == Some(self.second)
        } else {
            line.trim_start().starts_with(self.starts_with)
        }
    }
}

/// Compares `shown` (lines of `doc` from line `block.first`) with `real`,
/// word by word, and fails naming every line that differs, the doc's and
/// the real one.
fn compare(doc: &str, block: &Block, real: &str, machine: &[Machine]) {
    let real: Vec<&str> = real.lines().collect();
    let mut wrong = Vec::new();
    let mut elided = false;
    for (i, shown) in block.lines.iter().enumerate() {
        let at = block.first + i;
        if shown.trim() == "..." {
            elided = true;
            break;
        }
        let Some(got) = real.get(i) else {
            wrong.push(format!("{doc}:{at} shows\n    {shown}\n  fleet printed nothing more"));
            continue;
        };
        let (a, b): (Vec<&str>, Vec<&str>) = (shown.split_whitespace().collect(), got.split_whitespace().collect());
        let m = machine.iter().find(|m| m.matches(shown));
        let same = match m {
            Some(m) => {
                m.matches(got)
                    && a.len() == b.len()
                    && a.iter().zip(&b).enumerate().all(|(k, (x, y))| x == y || m.skip.contains(&k))
            }
            None => a == b,
        };
        if !same {
            let skipped = m.map(|m| format!("\n  (words {:?} not compared: {})", m.skip, m.why)).unwrap_or_default();
            wrong.push(format!(
                "{doc}:{at} shows\n    {shown}\n  fleet printed (its line {})\n    {got}{skipped}",
                i + 1
            ));
        }
    }
    if !elided {
        for (i, extra) in real.iter().enumerate().skip(block.lines.len()) {
            wrong.push(format!(
                "{doc}:{} ends its block; fleet printed (its line {})\n    {extra}",
                block.first + block.lines.len(),
                i + 1
            ));
        }
    }
    assert!(wrong.is_empty(), "the shown output is not what fleet prints:\n{}", wrong.join("\n"));
}

/// `fleet ARGS` run in a folder of its own (where `fleet run` records by
/// default), with what it printed.
fn run_in(dir: &Dir, args: &[&str]) -> Run {
    let opts = Opts { cwd: Some(&dir.0), default_recording: true, ..Opts::default() };
    crate::harness::start_with(args, &opts, WATCHDOG).wait()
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
    // CI adds only `--locked`: a clean clone builds what Cargo.lock says.
    let locked = format!("{command} --locked");
    assert!(ci.lines().any(|l| l.trim() == command || l.trim() == locked), ".ci/run does not run `{command}`");
}

const DOCS: [&str; 8] = [
    "README.md",
    "docs/model.md",
    "docs/runtime.md",
    "docs/experiments.md",
    "docs/performance.md",
    "docs/behaviours.md",
    "docs/wire.md",
    "docs/worlds.md",
];

/// The README's commands, after its set-up, are `fleet ...` throughout,
/// and so are the docs': `cargo run --release -- ...` appears only in the
/// README's set-up (its part before the first section), which says what it is.
#[test]
fn docs_write_commands_one_way() {
    for doc in DOCS {
        let text = repo_file(doc);
        let setup = if doc == "README.md" { text[..text.find("\n## ").unwrap()].lines().count() } else { 0 };
        for (i, line) in text.lines().enumerate() {
            let cargo_run =
                line.contains("cargo run --release -- ") || line.trim_end().ends_with("cargo run --release --");
            assert!(
                !cargo_run || i < setup,
                "{doc}:{} writes a fleet command as `cargo run`; the docs write `fleet ...`:\n    {line}",
                i + 1
            );
            assert!(
                !line.contains("target/release/fleet") || i < setup,
                "{doc}:{}: write `fleet`, not its path:\n    {line}",
                i + 1
            );
        }
    }
}

/// The docs name nothing a user of the repository does not have.
#[test]
fn docs_stand_alone() {
    for doc in DOCS {
        let text = repo_file(doc);
        for (i, line) in text.lines().enumerate() {
            let lower = line.to_lowercase();
            for word in ["shared/spec", "spec/", "specification", "the spec", "issue "] {
                assert!(
                    !lower.contains(word),
                    "{doc}:{} cites `{word}`, which the repository does not hold:\n    {line}",
                    i + 1
                );
            }
        }
    }
}

/// A summary's runtime line, `fleet ID: N processes (N agents started),
/// lockstep, event wait, R steps/s, N missed deadlines, 0 late commands`.
const FLEET_LINE: Machine = Machine::starting(
    "fleet f",
    &[1, 10, 12],
    "the fleet id is the launcher's pid; the step rate and missed deadlines are the machine's",
);

/// `recorded N messages (S MB) to PATH, N gaps`: all but the size.
const RECORDED_LINE: Machine = Machine::starting(
    "recorded ",
    &[3],
    "the size holds wall-clock stamps, which compress differently from run to run",
);

/// The README's main job, `cargo run --release -- run`, recorded to `runs/`.
#[test]
fn readme_main_job_is_real_output() {
    let _alone = crate::harness::exclusive();
    let main = "cargo run --release -- run";
    let shown = shown_output("README.md", main);
    let dir = Dir::new("readme-main");
    let run = run_in(&dir, &args(main));
    run.ok();
    compare("README.md", &shown, &run.stdout, &[FLEET_LINE, RECORDED_LINE]);
}

#[test]
fn readme_sim_example_is_real_output() {
    let c = "fleet sim --task consume --comm state --robots 3 --work 5 --seed 7";
    let shown = shown_output("README.md", c);
    let run = crate::harness::fleet(&args(c), WATCHDOG);
    run.ok();
    compare("README.md", &shown, &run.stdout, &[]);
}

/// The README's `fleet run` with a kill and a restart, recorded to `runs/`.
#[test]
fn readme_run_example_is_real_output() {
    let _alone = crate::harness::exclusive();
    let c = "fleet run --task consume --comm goal --robots 5 --work 5 --kill 2@100 --restart";
    let shown = shown_output("README.md", c);
    let dir = Dir::new("readme-run");
    let run = run_in(&dir, &args(c));
    run.ok();
    compare("README.md", &shown, &run.stdout, &[FLEET_LINE, RECORDED_LINE]);
}

/// The README's recording, checked, inspected, drawn and replayed, one after the
/// other in one folder.
#[test]
fn readme_recording_examples_are_real_output() {
    let _alone = crate::harness::exclusive();
    let dir = Dir::new("readme-recording");
    let size = "the size in bytes and the chunks are the machine's: wall-clock stamps, a chunk at least every second";
    let steps: [(&str, &[Machine]); 6] = [
        (
            "fleet run --comm goal --robots 5 --work 7 --kill 1@100 --record runs/forage.mcap",
            &[FLEET_LINE, RECORDED_LINE],
        ),
        ("fleet verify runs/forage.mcap", &[Machine::starting("runs/forage.mcap: ok:", &[8, 10], size)]),
        // Its second line: `B bytes, N messages in C chunks, simulation time T`.
        ("fleet inspect runs/forage.mcap", &[Machine { starts_with: "", second: "bytes,", skip: &[0, 5], why: size }]),
        ("fleet plot runs/forage.mcap -o runs/forage.svg", &[]),
        ("fleet replay runs/forage.mcap", &[]),
        ("fleet replay runs/forage.mcap --perception", &[]),
    ];
    for (c, machine) in steps {
        let shown = shown_output("README.md", c);
        let run = run_in(&dir, &args(c));
        run.ok();
        compare("README.md", &shown, &run.stdout, machine);
    }
}

/// The README's latency table: its rows and sample counts; the figures are
/// the machine's.
#[test]
fn readme_latency_example_has_the_real_rows() {
    let _alone = crate::harness::exclusive();
    let c = "fleet run --robots 5 --work 5 --comm goal --latency --no-record";
    let shown = shown_output("README.md", c);
    let run = crate::harness::fleet(&args(c), WATCHDOG);
    run.ok();
    let from = run.stdout.find("latency (us)").unwrap_or_else(|| panic!("no latency table:\n{}", run.stdout));
    let figures = "the latencies are the machine's";
    compare(
        "README.md",
        &shown,
        &run.stdout[from..],
        &[
            Machine::starting("step ", &[1, 2, 3, 4, 5], figures),
            Machine::starting("perception ", &[1, 2, 3, 4, 5], figures),
            Machine::starting("compute ", &[1, 2, 3, 4, 5], figures),
            Machine::starting("command ", &[1, 2, 3, 4, 5], figures),
            Machine::starting("round_trip ", &[1, 2, 3, 4, 5], figures),
            Machine::starting("robot ", &[2, 3, 4, 5], "latencies and missed deadlines are the machine's"),
        ],
    );
}

/// The README's error example, `$ fleet ...` and what it prints.
#[test]
fn readme_error_example_is_real_output() {
    let readme = repo_file("README.md");
    let block = blocks(&readme)
        .into_iter()
        .find(|b| b.info == "text" && b.lines.first().is_some_and(|l| l.starts_with("$ fleet ")))
        .expect("README.md shows a refused command");
    let c = block.lines[0].trim_start_matches("$ ").to_string();
    let run = crate::harness::fleet(&args(&c), WATCHDOG);
    assert_eq!(run.code, Some(1), "`{c}` is refused with exit 1");
    let shown = Block { info: block.info.clone(), first: block.first + 1, lines: block.lines[1..].to_vec() };
    compare("README.md", &shown, &format!("{}{}", run.stdout, run.stderr), &[]);
}

/// docs/runtime.md's allocation counts, one line per process (sorted: the
/// processes end in any order).
#[test]
fn runtime_doc_allocation_lines_are_real() {
    let _alone = crate::harness::exclusive();
    let c = "FLEET_COUNT_ALLOCATIONS=1 fleet run --task consume --comm goal --robots 3 --work 5 --latency --no-record";
    let mut shown = shown_output("docs/runtime.md", c);
    shown.lines.sort();
    let (env, args) = command(c);
    let run = crate::harness::start_with_env(&args, &env, WATCHDOG).wait();
    run.ok();
    let mut counts: Vec<&str> = run.stderr.lines().filter(|l| l.contains(" allocations in ")).collect();
    counts.sort();
    let before = "what start-up allocates differs from run to run";
    compare(
        "docs/runtime.md",
        &shown,
        &counts.join("\n"),
        &[Machine::starting("arena:", &[6], before), Machine::starting("robot-agent ", &[7], before)],
    );
}

/// The backticked names of the paragraph of `doc` that starts with `start`.
fn names_in_paragraph(doc: &str, start: &str) -> BTreeSet<String> {
    let text = repo_file(doc);
    let at = text.find(start).unwrap_or_else(|| panic!("{doc} has no paragraph starting `{start}`"));
    let para = &text[at + start.len()..];
    let para = &para[..para.find("\n\n").unwrap_or(para.len())];
    para.split('`')
        .skip(1)
        .step_by(2)
        .filter(|w| !w.is_empty() && w.chars().all(|c| c.is_ascii_lowercase() || c == '_'))
        .map(str::to_string)
        .collect()
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object().unwrap_or_else(|| panic!("not a JSON object: {v}")).keys().cloned().collect()
}

fn assert_same(doc: &str, what: &str, listed: &BTreeSet<String>, real: &BTreeSet<String>) {
    assert_eq!(
        listed,
        real,
        "{doc} lists {what} wrongly: it lacks {:?} and lists {:?}, which fleet does not print",
        real.difference(listed).collect::<Vec<_>>(),
        listed.difference(real).collect::<Vec<_>>()
    );
}

/// The keys of a fault record.
const FAULT_KEYS: [&str; 3] = ["robot", "step", "event"];

/// README's key list of `fleet sim --json` is the real one, `all_failed_at`
/// (a run in which every robot fails, exit 3) and a fault's keys included.
#[test]
fn readme_json_keys_are_the_real_keys() {
    let listed = names_in_paragraph("README.md", "With `--json`, `fleet sim` prints one object with the keys");
    let killed = crate::harness::sim_json(&["--robots", "2", "--work", "1", "--kill", "1@3"]);
    let failed = crate::harness::sim_json_exit(&["--robots", "1", "--kill", "0@5"], 3);
    assert!(failed.get("all_failed_at").is_some(), "{failed}");
    let mut real = keys(&killed);
    real.extend(keys(&failed));
    let fault = keys(&killed["faults"][0]);
    real.extend(fault.iter().cloned());
    assert_eq!(fault, FAULT_KEYS.iter().map(|k| k.to_string()).collect(), "{killed}");
    assert_same("README.md", "the keys of `fleet sim --json`", &listed, &real);
}

/// docs/runtime.md's lists of what `fleet run --json` adds to `fleet sim`'s
/// keys, of the recording's keys, and of a fault's.
#[test]
fn runtime_doc_json_keys_are_the_real_keys() {
    let _alone = crate::harness::exclusive();
    let doc = "docs/runtime.md";
    let id = crate::harness::fleet_id("docs-keys");
    let faults = ["--robots", "2", "--work", "1", "--kill", "1@3", "--restart"];
    let run = crate::harness::run_json(&id, &[&faults[..], &["--latency"]].concat());
    let sim = crate::harness::sim_json(&faults);
    let added: BTreeSet<String> = keys(&run).difference(&keys(&sim)).cloned().collect();
    let listed = names_in_paragraph(doc, "and its `--json` has these keys\nbesides:");
    assert_same(doc, "what `fleet run --json` adds", &listed, &added);
    let listed =
        names_in_paragraph(doc, "`recording` is null with `--no-record`, and otherwise an object with the\nkeys");
    assert_same(doc, "the keys of `recording`", &listed, &keys(&run["recording"]));
    let listed = names_in_paragraph(
        doc,
        "`faults` (in `fleet sim` too) lists the faults in step order, each an\nobject with the keys",
    );
    let events: BTreeSet<String> =
        ["killed", "died", "hung", "never_started", "rejoined"].iter().map(|e| e.to_string()).collect();
    let mut real: BTreeSet<String> = FAULT_KEYS.iter().map(|k| k.to_string()).collect();
    real.extend(events.iter().cloned());
    assert_same(doc, "a fault's keys and events", &listed, &real);
    for f in run["faults"].as_array().expect("faults") {
        assert_eq!(keys(f), FAULT_KEYS.iter().map(|k| k.to_string()).collect(), "{run}");
        assert!(events.contains(f["event"].as_str().unwrap()), "{doc} does not name the event of {f}");
    }
}

/// The long options of `fleet SUBCOMMAND --help`, with their defaults.
fn help_options(subcommand: &str) -> std::collections::BTreeMap<String, Option<String>> {
    let run = crate::harness::fleet(&[subcommand, "--help"], WATCHDOG);
    run.ok();
    let mut options = std::collections::BTreeMap::new();
    let mut current: Option<(String, String)> = None;
    let finish = |c: Option<(String, String)>, options: &mut std::collections::BTreeMap<String, Option<String>>| {
        if let Some((name, text)) = c {
            let default = text.split("[default: ").nth(1).map(|d| d[..d.find(']').unwrap()].to_string());
            options.insert(name, default);
        }
    };
    for line in run.stdout.lines() {
        let l = line.trim_start();
        let l = if l.starts_with('-') && !l.starts_with("--") { l.split_once(", ").map_or(l, |(_, r)| r) } else { l };
        if let Some(o) = l.strip_prefix("--") {
            finish(current.take(), &mut options);
            current = Some((format!("--{}", o.split([' ', '=']).next().unwrap()), l.to_string()));
        } else if let Some((_, text)) = &mut current {
            text.push(' ');
            text.push_str(l);
        }
    }
    finish(current, &mut options);
    options.remove("--help");
    options.remove("--version");
    options
}

/// The options of the table of `doc` that follows the line `after`, with
/// their default cells.
fn table_options(doc: &str, after: &str) -> std::collections::BTreeMap<String, (usize, String)> {
    let text = repo_file(doc);
    let at = text.find(after).unwrap_or_else(|| panic!("{doc} has no `{after}`"));
    let first = text[..at].lines().count();
    text[at..]
        .lines()
        .enumerate()
        .skip_while(|(_, l)| !l.starts_with("| option |"))
        .skip(2)
        .take_while(|(_, l)| l.starts_with('|'))
        .map(|(i, l)| {
            let cells: Vec<&str> = l.split(" | ").collect();
            let option = cells[0].trim_start_matches("| ").trim_matches('`');
            let default = cells.last().unwrap().trim_end_matches('|').trim().trim_matches('`');
            (option.split(' ').next().unwrap().to_string(), (first + i + 1, default.to_string()))
        })
        .collect()
}

/// README's option tables are `fleet sim --help`'s and `fleet run --help`'s,
/// and a default the table gives is the one `--help` gives.
#[test]
fn readme_option_tables_are_the_real_options() {
    let doc = "README.md";
    let sim_table = table_options(doc, "## One simulation: `fleet sim`");
    let mut run_shown: std::collections::BTreeMap<String, (usize, String)> = sim_table
        .iter()
        .filter(|(o, _)| *o != "--print-params" && *o != "--dump-world")
        .map(|(o, d)| (o.clone(), d.clone()))
        .collect();
    run_shown.extend(table_options(doc, "## A fleet of processes: `fleet run`"));
    for (what, shown, real) in [
        ("table of `fleet sim` options", &sim_table, help_options("sim")),
        (
            "`fleet run` options (its table and the `fleet sim` table but --print-params)",
            &run_shown,
            help_options("run"),
        ),
    ] {
        let names = |m: &dyn Fn() -> Vec<String>| m().into_iter().collect::<BTreeSet<String>>();
        assert_same(doc, what, &names(&|| shown.keys().cloned().collect()), &names(&|| real.keys().cloned().collect()));
        for (option, (line, cell)) in shown {
            if let (Some(default), false) = (&real[option], cell.is_empty()) {
                // `--help` may say where a default comes from: "the parameter set's, 15".
                let value = default.rsplit(", ").next().unwrap();
                assert!(
                    cell == default || cell == value,
                    "{doc}:{line} gives {option}'s default as `{cell}`, `fleet --help` as `{default}`"
                );
            }
        }
    }
}

/// `fleet --help` lists the subcommands the README's row for `fleet/`
/// names, besides the process roles only the launcher starts (to be hidden
/// from `--help`, as `floor-peer` and `uds-agent` are).
#[test]
fn readme_subcommands_are_the_real_ones() {
    let readme = repo_file("README.md");
    let row = readme.lines().find(|l| l.starts_with("| `fleet/` |")).expect("README.md has a row for fleet/");
    let shown: BTreeSet<String> = row
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|w| *w != "fleet" && w.chars().all(|c| c.is_ascii_lowercase()))
        .map(String::from)
        .collect();
    let run = crate::harness::fleet(&["--help"], WATCHDOG);
    run.ok();
    let roles = ["arena", "robot-agent", "monitor"];
    let listed: BTreeSet<String> = run
        .stdout
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help" && !roles.contains(c))
        .map(String::from)
        .collect();
    assert_same("README.md", "the subcommands of `fleet` (the row for fleet/)", &shown, &listed);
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

/// The run counts of the presets that README.md and docs/experiments.md
/// give are the grids' own.
#[test]
fn docs_give_the_presets_run_counts() {
    let params = Params::builtin();
    let runs = |preset: &str| {
        let grid = fleet::sweep::Grid::load(Some(preset), None).unwrap();
        thousands(grid.expand(&params).unwrap().len())
    };
    let (paper, x8, faults, sensitivity) = (runs("paper"), runs("paper-x8"), runs("faults"), runs("sensitivity"));
    for (doc, shown) in [
        ("README.md", format!("({} runs", x8)),
        ("README.md", format!("({} runs", faults)),
        ("docs/experiments.md", format!("({} runs", paper)),
        ("docs/experiments.md", format!("({} runs)", faults)),
        ("docs/experiments.md", format!("runs ({})", x8)),
        ("docs/experiments.md", format!("({} runs)", sensitivity)),
    ] {
        assert!(repo_file(doc).contains(&shown), "{doc} does not give `{shown}`, the preset's count");
    }
    // README splits the paper's protocol into its two studies.
    let grid = fleet::sweep::Grid::load(Some("paper"), None).unwrap();
    let specs = grid.expand(&params).unwrap();
    let low = specs.iter().filter(|s| s.mass == fleet_core::config::MassVariant::Low).count();
    let (main, low) = (format!("({} runs)", thousands(specs.len() - low)), format!("({} more)", thousands(low)));
    let readme = repo_file("README.md");
    assert!(readme.contains(&main) && readme.contains(&low), "README.md does not give {main} and {low}");
}

/// docs/model.md's table of the trap test (what `cargo run --release
/// --example trap_scan` prints, row for row) is what `fleet::trap` gives.
#[test]
fn model_doc_trap_table_is_real() {
    let doc = "docs/model.md";
    let text = repo_file(doc);
    let header = "| radius | gain | lone, centred | lone, offset 1 ft | carriers, centred | carriers, offset 1 ft |";
    let at = text.find(header).unwrap_or_else(|| panic!("{doc} has no trap table `{header}`"));
    let first = text[..at].lines().count() + 3;
    let base = Params::builtin();
    let rows: Vec<&str> = text[at..].lines().skip(2).take_while(|l| l.starts_with('|')).collect();
    assert!(rows.len() >= 5, "{doc}: the trap table has {} rows", rows.len());
    for (i, row) in rows.iter().enumerate() {
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(|c| c.trim().trim_matches('*')).collect();
        let radius: f32 = cells[0].trim_end_matches(" ft").parse().unwrap();
        let gain: f32 = cells[1].parse().unwrap();
        let k = (gain / fleet::trap::GAIN_STEP).round() as u32;
        let real =
            fleet::trap::successes(radius, &fleet::trap::with_busy_gain(&base, fleet::trap::multiple(k))).unwrap();
        let shown: Vec<u32> = cells[2..].iter().map(|c| c.parse().unwrap()).collect();
        assert_eq!(shown, real, "{doc}:{} shows {row}; the trap test gives {real:?}", first + i);
    }
}

/// A JSON excerpt as the docs write it: JSON in which `...` stands for
/// entries or elements left out (and `"..."` for a string left out).
#[derive(Debug)]
enum Excerpt {
    Obj(Vec<(String, Excerpt)>),
    Arr(Vec<Excerpt>),
    /// A number as written, so it is compared to as many decimals.
    Num(String),
    Str(String),
    Lit(String),
    Elided,
}

fn parse_excerpt(s: &mut std::iter::Peekable<std::str::Chars>) -> Excerpt {
    let skip_ws = |s: &mut std::iter::Peekable<std::str::Chars>| {
        while s.peek().is_some_and(|c| c.is_whitespace() || *c == ',') {
            s.next();
        }
    };
    skip_ws(s);
    let string = |s: &mut std::iter::Peekable<std::str::Chars>| {
        s.next();
        let mut out = String::new();
        for c in s.by_ref() {
            if c == '"' {
                break;
            }
            out.push(c);
        }
        out
    };
    match *s.peek().expect("more of the excerpt") {
        '{' | '[' => {
            let close = if s.next() == Some('{') { '}' } else { ']' };
            let (mut entries, mut elements) = (Vec::new(), Vec::new());
            loop {
                skip_ws(s);
                if s.peek() == Some(&close) {
                    s.next();
                    break;
                }
                if close == '}' && s.peek() == Some(&'"') {
                    let key = string(s);
                    skip_ws(s);
                    assert_eq!(s.next(), Some(':'), "a key without a value: {key}");
                    entries.push((key, parse_excerpt(s)));
                } else {
                    let v = parse_excerpt(s);
                    if close == ']' {
                        elements.push(v);
                    }
                }
            }
            if close == '}' { Excerpt::Obj(entries) } else { Excerpt::Arr(elements) }
        }
        '"' => match string(s) {
            dots if dots == "..." => Excerpt::Elided,
            text => Excerpt::Str(text),
        },
        '.' => {
            while s.peek() == Some(&'.') {
                s.next();
            }
            Excerpt::Elided
        }
        _ => {
            let mut word = String::new();
            while let Some(c) = s.peek().copied().filter(|c| !",]} \n".contains(*c)) {
                word.push(c);
                s.next();
            }
            if word.parse::<f64>().is_ok() { Excerpt::Num(word) } else { Excerpt::Lit(word) }
        }
    }
}

/// Every value the excerpt shows, compared with `real` at the same place;
/// an array of objects with an `id` is matched by id.
fn compare_excerpt(path: &str, shown: &Excerpt, real: &serde_json::Value, wrong: &mut Vec<String>) {
    match shown {
        Excerpt::Elided => {}
        Excerpt::Obj(entries) => {
            for (k, v) in entries {
                match real.get(k) {
                    Some(r) => compare_excerpt(&format!("{path}.{k}"), v, r, wrong),
                    // `"claim": "..."`: a value left out, of a key rebuilt without it.
                    None if matches!(v, Excerpt::Elided) => {}
                    None => wrong.push(format!("{path}.{k}: not in the real output")),
                }
            }
        }
        Excerpt::Arr(elements) => {
            let real = real.as_array().map(Vec::as_slice).unwrap_or_default();
            for (i, e) in elements.iter().enumerate() {
                let id = match e {
                    Excerpt::Obj(entries) => {
                        entries.iter().find(|(k, _)| k == "id" || k == "study").and_then(|(_, v)| match v {
                            Excerpt::Str(s) => Some(s.clone()),
                            _ => None,
                        })
                    }
                    _ => None,
                };
                let r = match &id {
                    Some(id) => real.iter().find(|r| r["id"] == id.as_str() || r["study"] == id.as_str()),
                    None => real.get(i),
                };
                match r {
                    Some(r) => compare_excerpt(&format!("{path}[{}]", id.unwrap_or(i.to_string())), e, r, wrong),
                    None if matches!(e, Excerpt::Elided) => {}
                    None => wrong.push(format!("{path}[{i}]: not in the real output")),
                }
            }
        }
        Excerpt::Num(n) => {
            let decimals = n.split_once('.').map_or(0, |(_, d)| d.len());
            let got = real.as_f64().map(|r| format!("{r:.decimals$}"));
            if got.as_deref() != Some(n.as_str()) {
                wrong.push(format!("{path}: shows {n}, the report gives {real}"));
            }
        }
        Excerpt::Str(s) => {
            let same = match s.strip_suffix("...") {
                Some(start) => real.as_str().is_some_and(|r| r.starts_with(start)),
                None => real.as_str() == Some(s),
            };
            if !same {
                wrong.push(format!("{path}: shows {s:?}, the report gives {real}"));
            }
        }
        Excerpt::Lit(l) => {
            if serde_json::from_str::<serde_json::Value>(l).ok().as_ref() != Some(real) {
                wrong.push(format!("{path}: shows {l}, the report gives {real}"));
            }
        }
    }
}

/// docs/experiments.md's `fleet report --json` excerpts show what the
/// report of the committed paper-x8 records gives, and under `sensitivity`
/// what the committed sensitivity report says (its records are not
/// committed: its table and grid stand for them, and
/// `sweep::the_committed_sensitivity_report_is_the_sensitivity_preset`
/// checks that report).
#[test]
fn experiments_doc_report_json_is_real() {
    let doc = "docs/experiments.md";
    let committed = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/results/paper");
    let dir = Dir::new("docs-report");
    for f in ["sweep.json", "runs.jsonl"] {
        std::fs::copy(committed.join(f), dir.path(f)).unwrap();
    }
    let run = crate::harness::fleet(&["report", dir.s(), "--json"], WATCHDOG);
    let real = run.json();
    let all = blocks(&repo_file(doc));
    let shown: Vec<&Block> = all.iter().filter(|b| b.info == "json").collect();
    assert_eq!(shown.len(), 2, "{doc} shows two report excerpts");
    let mut wrong = Vec::new();
    for block in shown {
        let text = block.lines.join("\n");
        let mut excerpt = match parse_excerpt(&mut text.chars().peekable()) {
            Excerpt::Obj(entries) => entries,
            other => panic!("{doc}:{}: not an object: {other:?}", block.first),
        };
        let before = wrong.len();
        if let Some(at) = excerpt.iter().position(|(k, _)| k == "sensitivity") {
            let (_, sensitivity) = excerpt.remove(at);
            compare_excerpt(".sensitivity", &sensitivity, &committed_sensitivity(), &mut wrong);
        }
        compare_excerpt("", &Excerpt::Obj(excerpt), &real, &mut wrong);
        for w in &mut wrong[before..] {
            *w = format!("{doc}:{} (the block): {w}", block.first);
        }
    }
    assert!(wrong.is_empty(), "{doc}'s report excerpts are not the report's:\n{}", wrong.join("\n"));
    // The Replicates section's example, in words.
    let r = &real["ratios"]["forage"]["state_vs_none"];
    let (avg, rep) = (r["avg"].as_f64().unwrap(), &r["replicates"]["avg"]);
    let (lo, hi) = (rep["ci95"][0].as_f64().unwrap(), rep["ci95"][1].as_f64().unwrap());
    let words = format!(
        "+{:.1} % with base seed 1, and its mean over base seeds 1-8 is +{:.1} %, with a 95 % interval of ± {:.1} %",
        100.0 * avg,
        100.0 * rep["mean"].as_f64().unwrap(),
        100.0 * (hi - lo) / 2.0
    );
    let text = repo_file(doc).split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(text.contains(&words), "{doc} does not say `{words}`");
    assert!(avg < lo || avg > hi, "{doc} says the seed-1 figure lies outside the interval");
}

/// The `sensitivity` of the committed sensitivity report, as `fleet report
/// --json` gives it, rebuilt from its committed table and grid (its
/// records are not committed): the rows and `not_run`.
fn committed_sensitivity() -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let dir = "docs/results/sensitivity";
    let csv = repo_file(&format!("{dir}/tables/sensitivity.csv"));
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let rows: Vec<Value> = lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            let cell = |name: &str| cells[header.iter().position(|h| *h == name).unwrap()];
            let (mut speedup, mut improvement, mut conclusions) = (Map::new(), Map::new(), Map::new());
            for (h, c) in header.iter().zip(&cells) {
                let number = || Value::from(c.parse::<f64>().unwrap());
                if let Some(task) = h.strip_prefix("speedup_") {
                    speedup.insert(task.into(), number());
                } else if let Some(pair) = ["state_vs_none", "goal_vs_none", "goal_vs_state"].iter().find(|p| h.ends_with(*p)) {
                    let task = h[..h.len() - pair.len() - 1].to_string();
                    let entry = improvement.entry(task).or_insert_with(|| json!({}));
                    entry[*pair] = number();
                } else if h.len() == 1 {
                    conclusions.insert(h.to_string(), Value::from(*c == "1"));
                }
            }
            let set = if cell("value") == "-" {
                json!({})
            } else {
                let alternative: Value = serde_json::from_str(cell("alternative")).unwrap_or(Value::from(cell("alternative")));
                json!({ cell("value"): alternative })
            };
            json!({"study": cell("study"), "set": set, "speedup": speedup, "improvement": improvement, "conclusions": conclusions})
        })
        .collect();
    // Per conclusion: robust when no row that tests it (0 or 1) differs
    // from the baseline's, which it holds as; the rows that differ flip it.
    let verdicts: Vec<Value> = ('a'..='j')
        .map(|id| {
            let id = id.to_string();
            let holds = &rows[0]["conclusions"][&id];
            let flipped_by: Vec<&Value> =
                rows.iter().filter(|r| r["conclusions"][&id] != *holds).map(|r| &r["study"]).collect();
            json!({"id": id, "robust": flipped_by.is_empty(), "holds": holds, "flipped_by": flipped_by})
        })
        .collect();
    let manifest: Value = serde_json::from_str(&repo_file(&format!("{dir}/sweep.json"))).unwrap();
    json!({"rows": rows, "conclusions": verdicts, "not_run": manifest["grid"]["not_run"]})
}
