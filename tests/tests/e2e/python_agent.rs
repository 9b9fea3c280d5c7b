//! The Python agent of `examples/python/` and the wire it speaks: its ctypes
//! structures and service settings, and docs/wire.md, against the Rust
//! layout (`core/src/wire.rs`, `core/src/channels.rs`); its controller
//! against the built-in one; and a real fleet in which it drives one robot
//! beside the built-in agents.
//!
//! The layout tests need any CPython 3 (`wire.py` imports only ctypes); the
//! fleet test needs the Python that has the pinned `iceoryx2` package
//! (`examples/python/requirements.txt`). Both take the Python named by
//! `FLEET_PYTHON`, else the repository's virtual environment
//! `.venv/bin/python`, which the first test that needs it makes (a virtual
//! environment with `requirements.txt` from PyPI); the layout tests fall
//! back to `python3` on the path. A Python that cannot be made fails the
//! test with the commands that make it, never skips it.

use crate::harness::{fleet, fleet_id, fleet_processes, run_json, run_recorded, sim_json};
use fleet_core::channels::{self, Role};
use fleet_core::wire::{
    AgentRoster, AttractorSeen, Command, Hello, NONE, ObstacleSeen, PROTOCOL_VERSION, Perception, RadioMsg, RobotSeen,
    RobotState,
};
use iceoryx2::prelude::PortFactory;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command as Process;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// How the tests make the Python they use, for their failure messages.
const MAKE_VENV: &str = "python3 -m venv .venv && .venv/bin/pip install -r examples/python/requirements.txt \
     (in the repository's root; or set FLEET_PYTHON to a Python that has it)";

/// `FLEET_PYTHON`, else `.venv/bin/python` if it exists.
fn configured_python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("FLEET_PYTHON") {
        let p = PathBuf::from(p);
        assert!(p.exists(), "FLEET_PYTHON={} does not exist; make it with: {MAKE_VENV}", p.display());
        return Some(p);
    }
    let venv = repo().join(".venv/bin/python");
    venv.exists().then_some(venv)
}

/// The iceoryx2 version `python` has, or why it has none.
fn iceoryx2_of(python: &std::path::Path) -> Result<String, String> {
    let out = Process::new(python)
        .args(["-c", "import importlib.metadata as m; print(m.version('iceoryx2'))"])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", python.display()))?;
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).trim().to_string());
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The pinned iceoryx2 version of `examples/python/requirements.txt`.
fn pinned() -> String {
    let text = std::fs::read_to_string(repo().join("examples/python/requirements.txt")).unwrap();
    text.lines().find_map(|l| l.trim().strip_prefix("iceoryx2==")).expect("requirements.txt pins iceoryx2").into()
}

/// Make `.venv` with the pinned packages (the README's test command needs
/// nothing else: the first test that needs it makes it, from PyPI).
fn make_venv() -> Result<(), String> {
    let run = |program: &str, args: &[&str]| -> Result<(), String> {
        let out = Process::new(program)
            .args(args)
            .current_dir(repo())
            .output()
            .map_err(|e| format!("cannot run {program}: {e}"))?;
        if out.status.success() {
            Ok(())
        } else {
            Err(format!("{program} {} failed: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
        }
    };
    run("python3", &["-m", "venv", ".venv"])?;
    let pip = repo().join(".venv/bin/pip");
    let pip = pip.to_str().expect("a UTF-8 path");
    run(pip, &["install", "--quiet", "--disable-pip-version-check", "-r", "examples/python/requirements.txt"])
}

/// The Python with the pinned iceoryx2 package: `FLEET_PYTHON`, else the
/// repository's `.venv`, made (once per test run) when it is missing or has
/// another version.
pub fn agent_python() -> PathBuf {
    static MADE: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    let want = pinned();
    let found = MADE.get_or_init(|| {
        if std::env::var_os("FLEET_PYTHON").is_none()
            && configured_python().is_none_or(|p| iceoryx2_of(&p) != Ok(want.clone()))
        {
            make_venv()?;
        }
        let python = configured_python().ok_or("no .venv/bin/python after making it")?;
        match iceoryx2_of(&python) {
            Ok(v) if v == want => Ok(python),
            Ok(v) => Err(format!("{} has iceoryx2 '{v}', not the pinned {want}", python.display())),
            Err(e) => Err(format!("{} has no iceoryx2: {e}", python.display())),
        }
    });
    match found {
        Ok(p) => p.clone(),
        Err(e) => panic!("no Python for the Python agent: {e}; make it with: {MAKE_VENV}"),
    }
}

/// `examples/python/wire.py`'s layout, as JSON.
fn python_layout() -> Value {
    let python = configured_python().unwrap_or_else(|| PathBuf::from("python3"));
    let out = Process::new(&python)
        .arg(repo().join("examples/python/wire.py"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run {} ({e}); make a Python with: {MAKE_VENV}", python.display()));
    assert!(out.status.success(), "wire.py failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("wire.py prints JSON")
}

/// One field of a Rust payload.
#[derive(Debug, PartialEq)]
struct Field {
    name: String,
    offset: usize,
    size: usize,
}

/// A Rust payload as iceoryx2 sees it, and its fields.
#[derive(Debug)]
struct Layout {
    name: &'static str,
    type_name: String,
    size: usize,
    align: usize,
    fields: Vec<Field>,
}

/// The layout of payload `$t` (a value of it: `$zero`), fields in order.
macro_rules! layout {
    ($t:ident = $zero:expr; $($f:ident),+ $(,)?) => {{
        let v: $t = $zero;
        let d = TypeDetail::new::<$t>(TypeVariant::FixedSize);
        Layout {
            name: stringify!($t),
            type_name: d.type_name().to_string(),
            size: d.size(),
            align: d.alignment(),
            fields: vec![$(Field {
                name: stringify!($f).to_string(),
                offset: std::mem::offset_of!($t, $f),
                size: std::mem::size_of_val(&v.$f),
            }),+],
        }
    }};
}

/// Every payload an agent reads or writes.
fn rust_layouts() -> Vec<Layout> {
    let hello = Hello { robot: 0, incarnation: 0, pid: 0, protocol: 0, flags: 0 };
    vec![
        layout!(ObstacleSeen = ObstacleSeen::default(); centre, radius),
        layout!(AttractorSeen = AttractorSeen::default(); id, position, mass, carried),
        layout!(RobotSeen = RobotSeen::default(); id, position),
        layout!(Perception = Perception::EMPTY;
            t_published, step, robot, position, heading, home, attached, n_obstacles, n_attractors, n_robots,
            n_sonar, n_graze_rows, graze_origin, graze_cell, radio_drop_rate, radio_range, obstacles, attractors, robots, sonar, sonar_max_range,
            graze),
        layout!(Command = Command::IDLE;
            t_published, t_received, t_computed, t_sent, step, robot, velocity, state, radio, _pad, target),
        layout!(RadioMsg = RadioMsg::default(); step, sender, position, goal, busy, has_goal, _pad),
        layout!(Hello = hello; robot, incarnation, pid, protocol, flags),
    ]
}

/// Every payload of docs/wire.md: an agent's, and the roster, which the
/// Python agent does not read yet (the built-in agent does).
fn doc_layouts() -> Vec<Layout> {
    let mut all = rust_layouts();
    all.push(layout!(AgentRoster = AgentRoster::EMPTY; n_robots, _pad, session, incarnation));
    all
}

/// The lists above name every field: in order, they tile their struct with
/// no gap as wide as its alignment (a field left out would leave one).
#[test]
fn the_rust_field_lists_are_whole() {
    for l in rust_layouts() {
        let mut end = 0;
        for f in &l.fields {
            assert!(f.offset >= end && f.offset - end < l.align, "{}: a field is missing before {}", l.name, f.name);
            end = f.offset + f.size;
        }
        assert!(l.size - end < l.align, "{}: a field is missing after the last", l.name);
    }
}

#[test]
fn the_python_structures_match_the_rust_layout() {
    let py = python_layout();
    let structures = py["structures"].as_object().unwrap();
    let rust = rust_layouts();
    let names: Vec<&str> = rust.iter().map(|l| l.name).collect();
    let listed: Vec<&str> = structures.keys().map(String::as_str).collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(listed, sorted, "wire.py's structures");
    for l in &rust {
        let s = &structures[l.name];
        assert_eq!(s["type_name"], l.type_name, "{}: iceoryx2 type name", l.name);
        assert_eq!(
            (s["size"].as_u64(), s["align"].as_u64()),
            (Some(l.size as u64), Some(l.align as u64)),
            "{}",
            l.name
        );
        let fields: Vec<Field> = s["fields"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(name, f)| Field {
                name: name.clone(),
                offset: f["offset"].as_u64().unwrap() as usize,
                size: f["size"].as_u64().unwrap() as usize,
            })
            .collect();
        let mut by_offset = fields;
        by_offset.sort_by_key(|f| f.offset);
        assert_eq!(by_offset, l.fields, "{}: fields (offset, size)", l.name);
    }
    assert_eq!(py["protocol"], PROTOCOL_VERSION);
    assert_eq!(py["none"], NONE);
    assert_eq!(py["events"]["tick"], channels::TICK_EVENT);
    assert_eq!(py["events"]["shutdown"], channels::SHUTDOWN_EVENT);
    let states = py["states"].as_object().unwrap();
    assert_eq!(states.len(), RobotState::ALL.len());
    for s in RobotState::ALL {
        assert_eq!(states[s.name()], s as u8, "state {}", s.name());
    }
}

/// The settings of one service as its static config holds them; `None`
/// where its kind has no such setting.
#[derive(Debug, PartialEq)]
struct Settings {
    kind: &'static str,
    payload: Option<(String, usize, usize)>,
    publishers: usize,
    subscribers: usize,
    buffer: Option<usize>,
    history: Option<usize>,
    max_nodes: usize,
    event_id_max: Option<usize>,
}

/// The services an agent opens, by their name after `fleet/ID/`
/// (`perception/I`), as the Rust processes create them: opened in a fleet
/// of this test's own, then removed.
fn rust_services(test: &str) -> BTreeMap<String, Settings> {
    let fleet = fleet_id(test);
    let claim = fleet_core::isolation::Claim::take(&fleet, std::time::Duration::from_secs(5)).unwrap();
    let mut out = BTreeMap::new();
    {
        let node = channels::node(&fleet, Role::Launcher).unwrap();
        fn pubsub<T: std::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(s: &channels::PubSub<T>) -> Settings {
            let c = s.static_config();
            let d = &c.message_type_details();
            assert_eq!(
                (d.user_header.type_name().to_string(), d.user_header.size(), d.user_header.alignment()),
                ("()".to_string(), 0, 1),
                "no user header"
            );
            Settings {
                kind: "publish_subscribe",
                payload: Some((d.payload.type_name().to_string(), d.payload.size(), d.payload.alignment())),
                publishers: c.max_publishers(),
                subscribers: c.max_subscribers(),
                buffer: Some(c.subscriber_max_buffer_size()),
                history: Some(c.history_size()),
                max_nodes: c.max_nodes(),
                event_id_max: None,
            }
        }
        fn event(s: &channels::Event) -> Settings {
            let c = s.static_config();
            Settings {
                kind: "event",
                payload: None,
                publishers: c.max_notifiers(),
                subscribers: c.max_listeners(),
                buffer: None,
                history: None,
                max_nodes: c.max_nodes(),
                event_id_max: Some(c.event_id_max_value()),
            }
        }
        out.insert("perception/I".into(), pubsub(&channels::perception(&node, &fleet, 0).unwrap()));
        out.insert("command".into(), pubsub(&channels::commands(&node, &fleet).unwrap()));
        out.insert("radio".into(), pubsub(&channels::radio(&node, &fleet).unwrap()));
        out.insert("hello".into(), pubsub(&channels::hello(&node, &fleet).unwrap()));
        out.insert("roster".into(), pubsub(&channels::roster(&node, &fleet).unwrap()));
        out.insert("tick".into(), event(&channels::tick(&node, &fleet).unwrap()));
        out.insert("to-arena".into(), event(&channels::to_arena(&node, &fleet).unwrap()));
    }
    claim.wipe();
    drop(claim);
    crate::harness::assert_clean(&fleet);
    out
}

#[test]
fn the_python_services_match_the_rust_services() {
    let py = python_layout();
    let structures = &py["structures"];
    let services = py["services"].as_object().unwrap();
    let mut rust = rust_services("py-services");
    // The Python agent does not read the roster yet: it hears the radio of
    // every publisher (docs/runtime.md, "Trust").
    rust.remove("roster");
    assert_eq!(services.keys().collect::<Vec<_>>(), rust.keys().collect::<Vec<_>>(), "wire.py's services");
    let n = |v: &Value| v.as_u64().map(|x| x as usize);
    for (name, want) in &rust {
        let s = &services[name];
        let payload = s["payload"].as_str().map(|p| {
            let t = &structures[p];
            (t["type_name"].as_str().unwrap().to_string(), n(&t["size"]).unwrap(), n(&t["align"]).unwrap())
        });
        let pubsub = s["kind"] == "publish_subscribe";
        let (ports, other) =
            if pubsub { ("max_publishers", "max_subscribers") } else { ("max_notifiers", "max_listeners") };
        let got = Settings {
            kind: if pubsub { "publish_subscribe" } else { "event" },
            payload,
            publishers: n(&s[ports]).unwrap(),
            subscribers: n(&s[other]).unwrap(),
            buffer: n(&s["subscriber_max_buffer_size"]),
            history: n(&s["history_size"]),
            max_nodes: n(&s["max_nodes"]).unwrap(),
            event_id_max: n(&s["event_id_max_value"]),
        };
        assert_eq!(&got, want, "service {name}: wire.py against core/src/channels.rs");
    }
}

/// The rows of the markdown table whose header row is `header`, in the
/// text after `from`: each row's cells, trimmed, backticks removed.
fn table_after(text: &str, from: usize, header: &str) -> Vec<Vec<String>> {
    let rest = &text[from..];
    let at = rest.find(header).unwrap_or_else(|| panic!("no table `{header}` after byte {from}"));
    rest[at..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().replace('`', "")).collect())
        .collect()
}

#[test]
fn the_wire_doc_matches_the_rust_layout() {
    let doc = std::fs::read_to_string(repo().join("docs/wire.md")).unwrap();
    let words = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    for l in doc_layouts() {
        let heading = format!("### `{}`: `{}`, {} bytes, alignment {}\n", l.name, l.type_name, l.size, l.align);
        let at = doc.find(&heading).unwrap_or_else(|| panic!("docs/wire.md has no heading {heading:?}"));
        let rows = table_after(&doc, at, "| offset | size | field | type | meaning |");
        let shown: Vec<Field> = rows
            .iter()
            .map(|r| Field { name: r[2].clone(), offset: r[0].parse().unwrap(), size: r[1].parse().unwrap() })
            .collect();
        assert_eq!(shown, l.fields, "docs/wire.md's table of {}", l.name);
    }
    assert!(words.contains(&format!("**Protocol version {PROTOCOL_VERSION}.**")), "docs/wire.md's protocol version");
    assert!(words.contains(&format!("`fleet-protocol` = `{PROTOCOL_VERSION}`")), "docs/wire.md's protocol attribute");

    let rust = rust_services("py-doc");
    let rows = table_after(&doc, 0, "| service | kind | payload |");
    let mut shown = BTreeMap::new();
    for r in &rows {
        let num = |k: usize| (!r[k].is_empty()).then(|| r[k].parse::<usize>().unwrap());
        let name = r[0].replace("/N", "/I");
        let want = rust.get(&name).unwrap_or_else(|| panic!("docs/wire.md lists a service {} no agent opens", r[0]));
        let kind = if r[1] == "publish-subscribe" { "publish_subscribe" } else { "event" };
        assert_eq!(kind, want.kind, "{name}: kind");
        assert_eq!(r[2].is_empty(), want.payload.is_none(), "{name}: payload");
        if let Some((type_name, _, _)) = &want.payload {
            let layout = doc_layouts().into_iter().find(|l| l.name == r[2]).expect("a payload of the doc");
            assert_eq!(&layout.type_name, type_name, "{name}: payload");
        }
        assert_eq!((num(3), num(4)), (Some(want.publishers), Some(want.subscribers)), "{name}: ports");
        assert_eq!((num(5), num(6)), (want.buffer, want.history), "{name}: buffer and history");
        assert!(words.contains(&format!("allows at most {} nodes", want.max_nodes)), "{name}: max nodes");
        if let Some(max) = want.event_id_max {
            assert!(words.contains(&format!("event ids up to {max}")), "{name}: event ids");
        }
        shown.insert(name, ());
    }
    assert_eq!(shown.keys().collect::<Vec<_>>(), rust.keys().collect::<Vec<_>>(), "docs/wire.md's services");
    let events = table_after(&doc, 0, "| service | id | meaning |");
    let ids: Vec<(&str, &str)> = events.iter().map(|r| (r[0].as_str(), r[1].as_str())).collect();
    let tick = channels::TICK_EVENT.to_string();
    let shutdown = channels::SHUTDOWN_EVENT.to_string();
    assert_eq!(ids, [("tick", tick.as_str()), ("tick", shutdown.as_str()), ("to-arena", "N")], "event ids");
}

/// `ROBOT=CMD` for `--agent-command`: the Python agent as robot `robot`.
fn python_agent_command(robot: usize) -> String {
    let agent = repo().join("examples/python/agent.py");
    format!("{robot}='{}' '{}'", agent_python().display(), agent.display())
}

/// Robot 1 runs the Python agent beside two built-in agents, is killed at
/// step 40 and restarted: the fleet completes Forage, the restarted Python
/// robot carries an attractor, and the report has its latency profile.
#[test]
fn a_python_agent_forages_beside_rust_agents() {
    let id = fleet_id("py-forage");
    let agent = python_agent_command(1);
    let mut args: Vec<&str> = "--task forage --comm none --robots 3 --work 3 --seed 1".split(' ').collect();
    args.extend(["--agent-command", &agent, "--kill", "1@40", "--restart", "--latency"]);
    let (v, bytes) = run_recorded(&id, &args);
    assert!(fleet_processes(&id).is_empty(), "processes of {id} outlived the run");
    assert_eq!(v["completed"], true, "{v}");
    assert_eq!(v["agents_started"], 4, "three agents and one restart: {v}");
    let faults: Vec<(u64, u64, &str)> = v["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| (f["robot"].as_u64().unwrap(), f["step"].as_u64().unwrap(), f["event"].as_str().unwrap()))
        .collect();
    assert_eq!(faults, [(1, 40, "killed"), (1, 50, "rejoined")], "{v}");

    // The Python robot answered steps 1-39 and 50 on; its stamps are whole.
    let steps = v["steps"].as_u64().unwrap();
    let python = &v["latency"]["robots"][1];
    assert_eq!(python["robot"], 1);
    assert_eq!(python["round_trip"]["count"].as_u64(), Some(steps - 10), "{python}");
    for stage in ["perception", "compute", "command", "round_trip"] {
        let q = &python[stage];
        assert!(q["p50_us"].as_f64().unwrap() > 0.0 && q["p99_us"].as_f64() <= q["max_us"].as_f64(), "{stage}: {q}");
    }
    assert_eq!(python["missed_deadlines"], 0, "{python}");

    // Its commands, as recorded: every step it was up, stamped in order,
    // within its speed, in the states of Forage, and it carried work home.
    let m = crate::recording::messages(&bytes);
    let mine: Vec<&Value> = m["/commands"].iter().filter(|c| c["robot"] == 1).collect();
    assert_eq!(mine.len() as u64, steps - 10);
    let mut states = std::collections::BTreeSet::new();
    for c in &mine {
        let t = |k: &str| c["latency"][k].as_u64().unwrap_or_else(|| panic!("{c}"));
        assert!(t("published") < t("received") && t("received") <= t("computed") && t("computed") <= t("sent"), "{c}");
        let (vx, vy) = (c["vx"].as_f64().unwrap(), c["vy"].as_f64().unwrap());
        assert!((vx * vx + vy * vy).sqrt() <= 2.0 + 1e-4, "{c}");
        states.insert(c["state"].as_str().unwrap().to_string());
    }
    let forage: std::collections::BTreeSet<String> =
        ["wander", "acquire", "deliver"].iter().map(|s| s.to_string()).collect();
    assert_eq!(states, forage, "the Python robot's states");
    let carried = mine.iter().any(|c| c["step"].as_u64().unwrap() >= 50 && c["state"] == "deliver");
    assert!(carried, "the restarted Python agent never carried an attractor");

    // A lockstep run with it is a function of its seed, as any is; and it
    // is the Python controller's run, not the built-in one's.
    let again = run_json(&id, &args[..args.len() - 1]);
    assert_eq!((&again["digest"], &again["steps"]), (&v["digest"], &v["steps"]), "the same run twice");
    let builtin = sim_json(&[&args[..10], &args[12..args.len() - 1]].concat());
    assert_ne!(builtin["digest"], v["digest"], "robot 1 ran the built-in controller");
}

/// The Python agent refuses a run it does not implement, named, and the
/// launch fails with its reason; nothing is left behind.
#[test]
fn the_python_agent_refuses_a_run_it_does_not_implement() {
    let id = fleet_id("py-refuse");
    let agent = python_agent_command(0);
    let args = ["run", "--fleet-id", &id, "--no-record", "--comm", "state", "--robots", "2", "--agent-command", &agent];
    let r = fleet(&args, std::time::Duration::from_secs(120));
    assert_ne!(r.code, Some(0), "{}", r.stderr);
    assert!(
        r.stderr.contains("implements Forage without communication; the run is forage with comm state"),
        "{}",
        r.stderr
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    crate::harness::assert_clean(&id);
}

/// forage.py is the paper's Forage controller: with the noise turned off
/// (its generator is Python's own, not the built-in one's), it picks the
/// same state and target and commands the same velocity as the built-in
/// controller, on slices of every kind, for a robot of ideal perception
/// (`baseline`) and one of sonar (`drv1`).
#[test]
fn the_python_controller_moves_as_the_built_in_one() {
    use fleet_agent::brain::Brain;
    use fleet_agent::control::Control;
    use fleet_core::config::{CommLevel, RunConfig, Setup, Task};
    use fleet_core::params::Params;

    let mut params = Params::builtin();
    params.schema.noise_gain_wander.value = 0.0;
    params.schema.noise_gain_busy.value = 0.0;
    let config = RunConfig::new(&params, Task::Forage, CommLevel::None, 2, 3, 1, 0);
    let setup = Setup::new(config, params, &["baseline".into(), "drv1".into()]).unwrap();

    // Slices from a fixed little generator: positions over the arena,
    // obstacles (some larger than a world's, so that the margin rule acts),
    // attractors and robots about the robot, some attached.
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut uniform = |lo: f32, hi: f32| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        lo + (hi - lo) * (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let mut cases = Vec::new();
    for k in 0..200 {
        let robot = k % 2;
        let mut p = Box::new(Perception::EMPTY);
        p.step = 1;
        p.robot = robot as u32;
        p.position = [uniform(4.0, 60.0), uniform(4.0, 60.0)];
        p.home = [32.0, 32.0];
        let near = |u: &mut dyn FnMut(f32, f32) -> f32, at: [f32; 2], r: f32| [at[0] + u(-r, r), at[1] + u(-r, r)];
        p.n_obstacles = uniform(0.0, 6.0) as u32;
        for o in 0..p.n_obstacles as usize {
            p.obstacles[o] = ObstacleSeen { centre: near(&mut uniform, p.position, 8.0), radius: uniform(1.0, 6.0) };
        }
        p.n_attractors = uniform(0.0, 4.0) as u32;
        for a in 0..p.n_attractors as usize {
            let id = a as i32 * 3 + 1;
            p.attractors[a] =
                AttractorSeen { id, position: near(&mut uniform, p.position, 15.0), mass: 4.0, carried: 0 };
        }
        p.n_robots = uniform(0.0, 4.0) as u32;
        for r in 0..p.n_robots as usize {
            p.robots[r] = RobotSeen { id: r as u32 + 2, position: near(&mut uniform, p.position, 20.0) };
        }
        if robot == 1 {
            p.n_sonar = fleet_core::wire::SONAR_RAYS as u32;
            p.sonar_max_range = setup.profiles[1].sonar_max_range;
            for s in p.sonar.iter_mut() {
                *s = if uniform(0.0, 1.0) < 0.5 { p.sonar_max_range } else { uniform(0.5, p.sonar_max_range) };
            }
        }
        if p.n_attractors > 0 && uniform(0.0, 1.0) < 0.25 {
            p.attached = p.attractors[0].id;
        }
        let out = Brain::for_robot(&setup, robot, 0).tick(&p, &[]).command;
        cases.push((p, out));
    }

    let slices: Vec<Value> = cases
        .iter()
        .map(|(p, _)| {
            serde_json::json!({
                "robot": p.robot, "position": p.position, "home": p.home, "attached": p.attached,
                "obstacles": p.obstacles().iter().map(|o| (o.centre, o.radius)).collect::<Vec<_>>(),
                "attractors": p.attractors().iter().map(|a| (a.id, a.position)).collect::<Vec<_>>(),
                "robots": p.robots().iter().map(|r| (r.id, r.position)).collect::<Vec<_>>(),
                "sonar": p.sonar(), "sonar_max_range": p.sonar_max_range,
            })
        })
        .collect();
    let input =
        serde_json::json!({ "setup": serde_json::from_str::<Value>(&setup.to_json()).unwrap(), "slices": slices });
    let got = run_python(CONTROLLER_SCRIPT, &input.to_string());
    let got = got.as_array().unwrap();
    assert_eq!(got.len(), cases.len());
    for (k, ((p, want), got)) in cases.iter().zip(got).enumerate() {
        let (vx, vy) = (got[0].as_f64().unwrap() as f32, got[1].as_f64().unwrap() as f32);
        let what = format!(
            "case {k} (robot {}, {} obstacles, {} attractors, {} robots, attached {}): python {got}, rust {want:?}",
            p.robot, p.n_obstacles, p.n_attractors, p.n_robots, p.attached
        );
        assert_eq!((got[2].as_u64(), got[3].as_i64()), (Some(want.state as u64), Some(want.target as i64)), "{what}");
        let err = (vx - want.velocity[0]).hypot(vy - want.velocity[1]);
        assert!(err < 1e-3, "{what}: velocity off by {err}");
    }
    let states: std::collections::BTreeSet<u8> = cases.iter().map(|(_, c)| c.state).collect();
    assert_eq!(states.len(), 3, "the cases reach wander, acquire and deliver: {states:?}");
}

/// Ticks a fresh forage.py controller on each slice of the JSON on stdin
/// and prints each command as `[vx, vy, state, target]`.
const CONTROLLER_SCRIPT: &str = r#"
import json, sys
sys.path.insert(0, sys.argv[1])
import wire, forage
data = json.load(sys.stdin)
out = []
for s in data["slices"]:
    p = wire.Perception(robot=s["robot"], step=1, attached=s["attached"])
    p.position[:] = s["position"]
    p.home[:] = s["home"]
    p.n_obstacles, p.n_attractors, p.n_robots = len(s["obstacles"]), len(s["attractors"]), len(s["robots"])
    for k, (centre, radius) in enumerate(s["obstacles"]):
        p.obstacles[k].centre[:], p.obstacles[k].radius = centre, radius
    for k, (ident, position) in enumerate(s["attractors"]):
        p.attractors[k].id, p.attractors[k].position[:] = ident, position
    for k, (ident, position) in enumerate(s["robots"]):
        p.robots[k].id, p.robots[k].position[:] = ident, position
    p.n_sonar = len(s["sonar"])
    p.sonar[:len(s["sonar"])] = s["sonar"]
    p.sonar_max_range = s["sonar_max_range"]
    c = forage.Forage(data["setup"], s["robot"], 0)
    out.append(list(c.tick(p)))
print(json.dumps(out))
"#;

/// Run `script` (with examples/python as its argument) on `input`; its JSON output.
fn run_python(script: &str, input: &str) -> Value {
    use std::io::Write;
    let python = configured_python().unwrap_or_else(|| PathBuf::from("python3"));
    let mut child = Process::new(&python)
        .args(["-c", script])
        .arg(repo().join("examples/python"))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot run {} ({e}); make a Python with: {MAKE_VENV}", python.display()));
    child.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "python failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("the script prints JSON")
}
