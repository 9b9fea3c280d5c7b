//! Recordings read back with the `mcap` crate: of `fleet sim --record` and
//! of real fleets (`fleet run`, whose monitor process records), with faults
//! and a killed monitor or arena; and `fleet verify` / `fleet inspect` /
//! `fleet plot` on good, truncated, corrupt and bit-flipped files.

use crate::harness::{assert_clean, eventually, fleet, fleet_id, run_recorded, signal, start};
use fleet_core::channels::{Liveness, Role, liveness};
use fleet_monitor::check::VerifyError;
use fleet_monitor::plot::PlotError;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::PathBuf;
use std::time::Duration;

/// A file name in a folder of this test process, removed with the guard.
struct Temp(PathBuf);

impl Temp {
    fn new(test: &str) -> Temp {
        let dir = std::env::temp_dir().join(format!("fleet-rec-{}-{test}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Temp(dir)
    }
    fn file(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Record `fleet sim ARGS` to a file; its JSON result and the file's bytes.
fn record(dir: &Temp, name: &str, args: &[&str]) -> (serde_json::Value, Vec<u8>, PathBuf) {
    let path = dir.file(name);
    let mut all = vec!["sim", "--json", "--record", path.to_str().unwrap()];
    all.extend_from_slice(args);
    let v = fleet(&all, Duration::from_secs(120)).json();
    let bytes = std::fs::read(&path).unwrap();
    (v, bytes, path)
}

pub fn messages(bytes: &[u8]) -> BTreeMap<String, Vec<serde_json::Value>> {
    let mut by_topic: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut decoder = fleet_monitor::decode::Decoder::default();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let v = decoder.value(&m.channel, &m.data).unwrap_or_else(|e| panic!("{}: {e}", m.channel.topic));
        by_topic.entry(m.channel.topic.clone()).or_default().push(v);
    }
    by_topic
}

/// The channels whose messages are protobuf, each with its message's name:
/// fleet's bulk channels, and the Foxglove SDK's own types.
pub const PROTOBUF: [(&str, &str); 7] = [
    ("/world", "fleet.WorldState"),
    ("/commands", "fleet.Command"),
    ("/radio", "fleet.Radio"),
    ("/scene/static", "foxglove.SceneUpdate"),
    ("/scene/attractors", "foxglove.SceneUpdate"),
    ("/scene", "foxglove.SceneUpdate"),
    ("/events", "foxglove.Log"),
];

#[test]
fn a_recording_holds_every_channel_with_a_schema_and_the_run() {
    let dir = Temp::new("full");
    let (result, bytes, path) = record(&dir, "full.mcap", &["--comm", "goal", "--robots", "3", "--work", "2"]);
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.as_ref().unwrap();
    assert!(stats.chunk_count >= 1);
    for ch in summary.channels.values() {
        let schema = ch.schema.as_ref().unwrap_or_else(|| panic!("{} has no schema", ch.topic));
        if let Some((_, name)) = PROTOBUF.iter().find(|(t, _)| *t == ch.topic) {
            // The schema Foxglove reads a protobuf channel by: the message's
            // full name and a FileDescriptorSet that defines it.
            assert_eq!(
                (schema.encoding.as_str(), ch.message_encoding.as_str()),
                ("protobuf", "protobuf"),
                "{}",
                ch.topic
            );
            assert_eq!(schema.name, *name);
            let set = <prost_types::FileDescriptorSet as prost::Message>::decode(&schema.data[..]).unwrap();
            let (package, message) = name.split_once('.').unwrap();
            assert!(
                set.file.iter().any(|f| f.package() == package && f.message_type.iter().any(|m| m.name() == message)),
                "{name} is not in {}'s FileDescriptorSet",
                ch.topic
            );
        } else {
            assert_eq!(
                (schema.encoding.as_str(), ch.message_encoding.as_str()),
                ("jsonschema", "json"),
                "{}",
                ch.topic
            );
            let _: serde_json::Value = serde_json::from_slice(&schema.data).expect("the schema is JSON");
        }
    }
    let names: BTreeMap<&str, &str> =
        summary.channels.values().map(|c| (c.topic.as_str(), c.schema.as_ref().unwrap().name.as_str())).collect();
    assert_eq!(names["/scene"], "foxglove.SceneUpdate");
    assert_eq!(names["/scene/static"], "foxglove.SceneUpdate");
    assert_eq!(names["/events"], "foxglove.Log");

    let m = messages(&bytes);
    let steps = result["steps"].as_u64().unwrap();
    // One world state per step plus the start; three commands per step.
    assert_eq!(m["/world"].len() as u64, steps + 1);
    assert_eq!(m["/commands"].len() as u64, 3 * steps);
    for (id, &n) in &stats.channel_message_counts {
        assert_eq!(m[&summary.channels[id].topic].len() as u64, n, "statistics of {}", summary.channels[id].topic);
    }
    // The recorded end is the run's result.
    let last = m["/world"].last().unwrap();
    assert_eq!(last["step"].as_u64(), Some(steps));
    assert_eq!(last["digest"], result["digest"]);
    assert_eq!(last["completed"], result["completed"]);
    let run = &m["/run"];
    assert_eq!(run[0]["kind"], "setup");
    assert_eq!(run[1]["result"]["digest"], result["digest"]);
    // The scene decodes as foxglove.SceneUpdate: entities with an id and a frame.
    assert_eq!(m["/scene/static"].len(), 1);
    assert_eq!(m["/scene"].len() as u64, steps + 1);
    let first = &m["/scene/static"][0];
    let ids: Vec<&str> = first["entities"].as_array().unwrap().iter().map(|e| e["id"].as_str().unwrap()).collect();
    assert_eq!(ids, vec!["obstacles", "home", "arena"]);
    let moving = &m["/scene"][1]["entities"][0];
    assert_eq!(moving["id"], "robots");
    assert_eq!(moving["frame_id"], "arena");
    assert_eq!(moving["spheres"].as_array().unwrap().len(), 3, "one sphere per robot");
    // Every active attractor is drawn once in every step: lying free in
    // /scene/attractors (written when that changes), carried in /scene.
    let (mut active, mut free, mut carried_seen) = (usize::MAX, usize::MAX, false);
    let len = |v: &serde_json::Value| v.as_array().unwrap().len();
    let mut decoder = fleet_monitor::decode::Decoder::default();
    for msg in mcap::MessageStream::new(&bytes).unwrap() {
        let msg = msg.unwrap();
        let v = decoder.value(&msg.channel, &msg.data).unwrap();
        match msg.channel.topic.as_str() {
            "/world" => active = v["attractors"].as_array().unwrap().iter().filter(|a| a["active"] == true).count(),
            "/scene/attractors" => free = len(&v["entities"][0]["spheres"]),
            "/scene" => {
                let entities = v["entities"].as_array().unwrap();
                let carried = entities.iter().find(|e| e["id"] == "carried").map_or(0, |e| len(&e["spheres"]));
                carried_seen |= carried > 0;
                assert_eq!(free + carried, active, "attractors drawn at {} ns", msg.log_time);
            }
            _ => {}
        }
    }
    assert!(carried_seen, "no attractor was ever drawn as carried");
    assert!(m["/scene/attractors"].len() < m["/scene"].len() / 2, "the free attractors are written when they change");
    // Radio messages carry each receiver's fate.
    let radio = &m["/radio"][0];
    assert!(radio["delivered"].is_array() && radio["dropped"].is_array() && radio["out_of_range"].is_array());
    // Log time is simulation time: step times 0.1 s.
    assert!(
        (mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap().message_end_time as f64 / 1e8 - steps as f64)
            .abs()
            < 1.0
    );
    let v = fleet(&["verify", path.to_str().unwrap()], Duration::from_secs(60));
    v.ok();
    assert!(v.stdout.contains(": ok:"), "{}", v.stdout);
    let i = fleet(&["inspect", path.to_str().unwrap()], Duration::from_secs(60));
    i.ok();
    let ended = format!("ended: completed after {steps} steps");
    assert!(i.stdout.lines().any(|l| l == ended), "inspect does not say {ended:?}: {}", i.stdout);
}

/// A kill is a line on `/events` for people, and typed on `/faults`: the
/// kill asked, then the robot's failure.
#[test]
fn a_killed_robot_appears_on_events_and_as_typed_faults() {
    let dir = Temp::new("kill");
    let (_, bytes, _) = record(&dir, "kill.mcap", &["--robots", "3", "--work", "2", "--kill", "2@20"]);
    let m = messages(&bytes);
    assert_eq!(
        m["/faults"],
        [
            serde_json::json!({"fault": "kill", "step": 20, "robot": 2, "incarnation": 0, "source": "planned"}),
            serde_json::json!({"fault": "failed", "step": 20, "robot": 2, "incarnation": 0, "cause": "killed", "source": "planned"}),
        ]
    );
    let lines: Vec<&str> = m["/events"].iter().map(|e| e["message"].as_str().unwrap()).collect();
    assert!(lines.contains(&"robot 2 killed at step 20 (planned)"), "{lines:?}");
    let warn = m["/events"].iter().find(|e| e["message"] == "robot 2 killed at step 20 (planned)").unwrap();
    assert_eq!(warn["level"], 3);
    // foxglove.Log's timestamp is a google.protobuf.Timestamp in the SDK's schema.
    assert_eq!(warn["timestamp"]["seconds"], 2, "step 20 is 2 s of simulation time");
    let failed = m["/world"].iter().find(|w| w["step"] == 20).unwrap();
    assert_eq!(failed["robots"][2]["state"], "failed");
}

#[test]
fn verify_and_inspect_refuse_truncated_and_corrupt_files() {
    let dir = Temp::new("bad");
    let (_, bytes, _) = record(&dir, "good.mcap", &["--robots", "2", "--work", "2"]);
    let truncated = dir.file("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let mut flipped = bytes.clone();
    let mid = bytes.len() / 3;
    for b in &mut flipped[mid..mid + 64] {
        *b ^= 0x5a;
    }
    let corrupt = dir.file("corrupt.mcap");
    std::fs::write(&corrupt, &flipped).unwrap();
    let not_mcap = dir.file("text.mcap");
    std::fs::write(&not_mcap, "hello").unwrap();
    let missing = dir.file("missing.mcap");
    for (file, needle) in
        [(&truncated, "truncated"), (&corrupt, "corrupt"), (&not_mcap, "not an MCAP file"), (&missing, "cannot read")]
    {
        let picture = dir.file("never.svg");
        for cmd in ["verify", "inspect", "plot"] {
            let mut args = vec![cmd, file.to_str().unwrap()];
            if cmd == "plot" {
                args.extend(["-o", picture.to_str().unwrap()]);
            }
            let r = fleet(&args, Duration::from_secs(60));
            assert_eq!(r.code, Some(1), "{cmd} {}: {}", file.display(), r.stderr);
            assert!(r.stderr.contains(needle) && r.stderr.contains(file.to_str().unwrap()), "{cmd}: {}", r.stderr);
            assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        }
        assert!(!picture.exists(), "plot drew a refused file");
    }
}

/// `fleet plot` draws the paper's top-down picture, as SVG and as PNG: a
/// title naming the run, axes in feet, a legend, and a mark where robot 1
/// was killed and where it rejoined.
#[test]
fn plot_draws_a_recording_as_svg_and_png() {
    let dir = Temp::new("plot");
    let args = ["--comm", "state", "--robots", "3", "--work", "3", "--kill", "1@60", "--restart", "--seed", "4"];
    let (run, _, path) = record(&dir, "p.mcap", &args);
    let svg = dir.file("p.svg");
    let r = fleet(&["plot", path.to_str().unwrap(), "-o", svg.to_str().unwrap()], Duration::from_secs(60));
    r.ok();
    assert!(r.stdout.contains("3 robots"), "{}", r.stdout);
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg") && text.trim_end().ends_with("</svg>"));
    let obstacles = messages(&std::fs::read(&path).unwrap())["/scene/static"][0]["entities"][0]["cylinders"]
        .as_array()
        .unwrap()
        .len();
    // Filled circles: every obstacle, the robots' start marks; lines: paths.
    assert!(text.matches("<circle").count() >= obstacles + 3, "{obstacles} obstacles");
    assert!(text.matches("<polyline").count() >= 3, "a path per robot");
    let title = format!("Forage, state communication: 3 robots, work 3, seed 4, {} steps", run["steps"]);
    for label in
        [title.as_str(), "x (ft)", "y (ft)", "64", "robot 2", "wander", "home base", "killed 60", "rejoined 70"]
    {
        assert!(text.contains(&format!("\n{label}\n</text>")), "no {label:?} in the picture");
    }
    let png = dir.file("p.png");
    fleet(&["plot", path.to_str().unwrap(), "-o", png.to_str().unwrap(), "--size", "400"], Duration::from_secs(60))
        .ok();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert_eq!(width, 400);
    let r =
        fleet(&["plot", path.to_str().unwrap(), "-o", dir.file("p.gif").to_str().unwrap()], Duration::from_secs(60));
    assert_eq!(r.code, Some(1));
    assert!(r.stderr.contains("p.gif") && r.stderr.contains(".svg or .png"), "{}", r.stderr);
}

/// The messages of `topic`, each as JSON text, sorted: a multiset that does
/// not depend on the order a recorder took them in.
fn sorted(m: &BTreeMap<String, Vec<serde_json::Value>>, topic: &str) -> Vec<String> {
    let mut v: Vec<String> = m.get(topic).map_or(Vec::new(), |v| v.iter().map(|x| x.to_string()).collect());
    v.sort();
    v
}

/// A real fleet's monitor records exactly what the in-process runner
/// records for the same setup: every world state, scene update, slice,
/// command, radio message with its fates, event and the result; so the
/// monitor lost nothing the fleet published. With radio degradation, a
/// planned kill and a restart, in three tasks, and with a monitor that lags.
#[test]
fn a_fleet_run_records_what_fleet_sim_records() {
    let dir = Temp::new("same");
    let cases: [&[&str]; 4] = [
        &["--comm", "goal", "--robots", "4", "--work", "3", "--drop-rate", "0.3", "--comm-delay", "2"],
        // A monitor that looks only every 300 ms: the fleet runs a whole
        // window ahead of it, again and again, and waits.
        &["--comm", "goal", "--robots", "3", "--work", "3", "--comm-delay", "5", "--monitor-poll-ms", "300"],
        &["--task", "consume", "--comm", "state", "--robots", "3", "--work", "2", "--kill", "1@25", "--restart"],
        &["--task", "graze", "--comm", "goal", "--robots", "3", "--work", "1", "--comm-range", "20"],
    ];
    for (k, args) in cases.iter().enumerate() {
        let id = fleet_id(&format!("same{k}"));
        // Perception too, to hold the fleet's slices against the in-process run's.
        let (run, bytes) = run_recorded(&id, &[&args[..], &["--record-perception"]].concat());
        let hook = args.iter().position(|a| *a == "--monitor-poll-ms");
        let sim_args: Vec<&str> = args
            .iter()
            .enumerate()
            .filter(|(i, _)| hook.is_none_or(|h| *i != h && *i != h + 1))
            .map(|(_, a)| *a)
            .chain(["--record-perception"])
            .collect();
        let (sim, sim_bytes, _) = record(&dir, &format!("sim{k}.mcap"), &sim_args);
        assert_eq!(run["digest"], sim["digest"], "{args:?}");
        let (a, b) = (messages(&bytes), messages(&sim_bytes));
        for topic in [
            "/world",
            "/scene/static",
            "/scene/attractors",
            "/scene",
            "/perception",
            "/commands",
            "/radio",
            "/events",
            "/faults",
        ] {
            let (x, y) = (sorted(&a, topic), sorted(&b, topic));
            assert_eq!(x.len(), y.len(), "{args:?}: {topic} counts");
            assert!(x == y, "{args:?}: {topic} differs");
        }
        let steps = run["steps"].as_u64().unwrap() as usize;
        assert_eq!(a["/world"].len(), steps + 1, "{args:?}");
        // Written in log-time order, though the monitor takes several steps at once.
        let times: Vec<u64> = mcap::MessageStream::new(&bytes).unwrap().map(|m| m.unwrap().log_time).collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{args:?}: log times out of order");
        assert_eq!(a["/run"][1]["recorder"], "monitor");
        assert_eq!(a["/run"][1]["result"], b["/run"][1]["result"], "{args:?}");
        assert_eq!(a["/run"][1]["gaps"], 0);
        let counts: BTreeMap<String, u64> = serde_json::from_value(run["recording"]["messages"].clone()).unwrap();
        for (topic, msgs) in &a {
            assert_eq!(counts[topic], msgs.len() as u64, "{args:?}: the monitor's count of {topic}");
        }
    }
}

/// Faults of a real fleet are log lines of the recording, and typed on
/// `/faults`: a planned kill, and an agent that crashes by itself.
#[test]
fn a_fleet_run_records_its_faults_as_events() {
    let id = fleet_id("recfault");
    let args = ["--robots", "3", "--work", "7", "--kill", "1@30", "--misbehave", "2=crash@40"];
    let (run, bytes) = run_recorded(&id, &args);
    let m = messages(&bytes);
    let events: Vec<(&str, u64)> =
        m["/events"].iter().map(|e| (e["message"].as_str().unwrap(), e["level"].as_u64().unwrap())).collect();
    assert!(events.contains(&("robot 1 killed at step 30 (planned)", 3)), "{events:?}");
    let died = events.iter().find(|(t, _)| t.starts_with("robot 2 failed at step") && t.ends_with("died"));
    assert_eq!(died.map(|d| d.1), Some(4), "{events:?}");
    assert_eq!(run["faults"][1]["event"], "died");
    let step = run["faults"][1]["step"].as_u64().unwrap();
    let faults = &m["/faults"];
    assert_eq!(
        faults[0],
        serde_json::json!({"fault": "kill", "step": 30, "robot": 1, "incarnation": 0, "source": "planned"})
    );
    assert_eq!(faults[1]["fault"], "failed", "{faults:?}");
    let death = faults.iter().find(|f| f["cause"] == "died").unwrap_or_else(|| panic!("{faults:?}"));
    assert_eq!(
        *death,
        serde_json::json!({"fault": "failed", "step": step, "robot": 2, "incarnation": 0, "cause": "died", "source": "arena"})
    );
    let world = m["/world"].iter().find(|w| w["step"] == step).unwrap();
    assert_eq!(world["robots"][2]["failed"], true);
    assert_eq!(world["robots"][1]["state"], "failed");
}

/// SIGKILL the monitor in the middle of a run: the fleet carries on to its
/// end, says the recording is incomplete, and the file reads, from the
/// start and in order, up to its last complete chunk.
#[test]
fn a_killed_monitor_leaves_a_readable_file_and_the_fleet_carries_on() {
    let id = fleet_id("monkill");
    let dir = Temp::new("monkill");
    let path = dir.file("cut.mcap");
    let p = path.to_str().unwrap();
    // About 3100 steps at 500 Hz: six seconds.
    let args = ["run", "--json", "--fleet-id", &id, "--robots", "1", "--work", "7", "--rate", "500", "--record", p];
    let running = start(&args, Duration::from_secs(120));
    let pid = || match liveness(&id, Role::Monitor).unwrap() {
        Liveness::Alive { pid } => Some(pid),
        _ => None,
    };
    assert!(eventually(Duration::from_secs(60), || pid().is_some()), "no monitor");
    // The monitor closes a chunk every second.
    std::thread::sleep(Duration::from_millis(2500));
    signal(pid().unwrap(), "KILL");
    let run = running.wait();
    let v = run.json();
    let rec = &v["recording"];
    assert_eq!(rec["complete"], false, "{rec}");
    assert!(rec["problem"].as_str().unwrap().contains("monitor died"), "{rec}");
    assert!(v["completed"] == true || v["timed_out"] == true, "the fleet ran to its end: {v}");
    let bytes = std::fs::read(&path).unwrap();
    let mut steps = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let Ok(m) = m else { break };
        if m.channel.topic == "/world" {
            let w = fleet_monitor::decode::value(&m.channel, &m.data).unwrap();
            steps.push(w["step"].as_u64().unwrap());
        }
    }
    assert!(steps.len() > 100, "only {} world states readable", steps.len());
    assert_eq!(steps, (0..steps.len() as u64).collect::<Vec<_>>(), "world states in order from the start");
    assert!((steps.len() as u64) < v["steps"].as_u64().unwrap(), "the file ends before the run did");
    assert_clean(&id);
    // Every reader of fleet's reads it up to its last whole chunk.
    let last = *steps.last().unwrap();
    let died = format!("ends at step {last}: the monitor died before closing the file");
    let r = fleet(&["verify", p], Duration::from_secs(60));
    r.ok();
    assert!(r.stdout.starts_with(&format!("{p}: {died}")), "{}", r.stdout);
    let j = fleet(&["verify", "--json", p], Duration::from_secs(60)).json();
    assert_eq!(j["ended"], serde_json::json!({"how": "died", "step": last}), "{j}");
    assert_eq!(j["closed"], false, "{j}");
    assert!(j["read_bytes"].as_u64() <= j["bytes"].as_u64() && j["messages"].as_u64() > Some(100), "{j}");
    let i = fleet(&["inspect", p], Duration::from_secs(60));
    i.ok();
    assert!(i.stdout.lines().any(|l| l.starts_with(&format!("ended: {died}"))), "{}", i.stdout);
    let svg = dir.file("cut.svg");
    let drawn = fleet(&["plot", p, "-o", svg.to_str().unwrap()], Duration::from_secs(60));
    drawn.ok();
    assert!(drawn.stdout.contains(&format!("(1 robot, {last} steps)")), "{}", drawn.stdout);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"), "a picture");
    let replayed = fleet(&["replay", p], Duration::from_secs(120));
    replayed.ok();
    assert!(replayed.stdout.trim().ends_with(&format!("all {last} steps match")), "{}", replayed.stdout);
}

/// What no reader takes: a file that is not a regular one (a FIFO, which
/// must not block the reader, a device that never ends, a folder), and a
/// 2 GB file that is not MCAP, refused after its first bytes, within 64 MB
/// of memory.
#[test]
fn readers_refuse_what_is_no_recording_without_reading_it() {
    let dir = Temp::new("notafile");
    let fifo = dir.file("fifo.mcap");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let big = dir.file("big.mcap");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(2 << 30).unwrap();
    drop(f);
    let (fifo_s, big_s, dir_s) = (fifo.to_str().unwrap(), big.to_str().unwrap(), dir.0.to_str().unwrap());
    let picture = dir.file("never.svg");
    for (file, needle) in [
        (fifo_s, "is not a regular file but a FIFO"),
        ("/dev/zero", "is not a regular file but a character device"),
        (dir_s, "is not a regular file but a directory"),
        (big_s, "is not an MCAP file: the MCAP magic is missing at its start"),
    ] {
        for cmd in ["verify", "inspect", "plot", "replay"] {
            let mut args = vec![cmd, file];
            if cmd == "plot" {
                args.extend(["-o", picture.to_str().unwrap()]);
            }
            let r = fleet(&args, Duration::from_secs(30));
            assert_eq!(r.code, Some(1), "{cmd} {file}: {}", r.stderr);
            assert!(r.stderr.contains(&format!("{file} {needle}")), "{cmd} {file}: {}", r.stderr);
        }
    }
    // At most 64 MB: verify runs with its data (heap and private
    // writable mappings) limited to that, so reading the file into memory
    // fails it, where the refusal does not. Not the child's `ru_maxrss`:
    // Linux carries the forking test process's peak resident size into it
    // across the exec, whatever the child uses.
    use std::os::unix::process::CommandExt;
    let mut verify = std::process::Command::new(crate::harness::fleet_bin());
    verify.args(["verify", big_s]);
    // SAFETY: setrlimit is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        verify.pre_exec(|| {
            let limit = libc::rlimit { rlim_cur: 64 << 20, rlim_max: 64 << 20 };
            if libc::setrlimit(libc::RLIMIT_DATA, &limit) == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
        });
    }
    let out = verify.output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "verify of the 2 GB file within 64 MB: {:?} {err}", out.status);
    assert!(err.contains("is not an MCAP file"), "{err}");
}

/// SIGKILL the arena of a recorded fleet in the middle of its run: the
/// monitor closes the file with what it has, and `fleet inspect` says that
/// the arena died, and after which step (the last one recorded).
#[test]
fn inspect_says_when_the_arena_died() {
    let id = fleet_id("arenadied");
    let dir = Temp::new("arenadied");
    let path = dir.file("died.mcap");
    let p = path.to_str().unwrap();
    // Real time at 50 Hz with work 7: minutes of steps, far more than it runs.
    let args = ["run", "--fleet-id", &id, "--robots", "2", "--work", "7", "--rate", "50", "--record", p];
    let running = start(&args, Duration::from_secs(120));
    let pid = || match liveness(&id, Role::Arena).unwrap() {
        Liveness::Alive { pid } => Some(pid),
        _ => None,
    };
    assert!(eventually(Duration::from_secs(60), || pid().is_some()), "no arena");
    // Let it step for a while: the arena dies in the middle of the run.
    std::thread::sleep(Duration::from_millis(1500));
    signal(pid().unwrap(), "KILL");
    let run = running.wait();
    assert_ne!(run.code, Some(0), "the launcher reports the arena's death");
    assert_clean(&id);

    let m = messages(&std::fs::read(&path).unwrap());
    let last = m["/world"].last().unwrap()["step"].as_u64().unwrap();
    assert!(last > 0, "no step recorded before the arena died");
    let i = fleet(&["inspect", p], Duration::from_secs(60));
    i.ok();
    let ended = format!("ended: the arena died after step {last} (the recording stops there)");
    assert!(i.stdout.lines().any(|l| l == ended), "inspect does not say {ended:?}: {}", i.stdout);
    let v = fleet(&["inspect", "--json", p], Duration::from_secs(60)).json();
    assert_eq!(v["ended"], serde_json::json!({"how": "cut_short", "why": "the arena died", "step": last}), "{v}");
}

/// Where a recording's bytes lie, from its chunk indexes and its footer:
/// the chunk records, the message indexes after each (the data section
/// outside the chunks), and the summary with the footer.
struct Layout {
    chunks: Vec<Range<usize>>,
    message_indexes: Vec<Range<usize>>,
    summary: Range<usize>,
}

fn layout(bytes: &[u8]) -> Layout {
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    let footer = mcap::read::footer(bytes).unwrap();
    let (mut chunks, mut message_indexes) = (Vec::new(), Vec::new());
    for ix in &summary.chunk_indexes {
        let start = ix.chunk_start_offset as usize;
        let end = start + ix.chunk_length as usize;
        chunks.push(start..end);
        message_indexes.push(end..end + ix.message_index_length as usize);
    }
    Layout { chunks, message_indexes, summary: footer.summary_start as usize..bytes.len() - mcap::MAGIC.len() }
}

/// `n` byte positions spread evenly over `ranges`, each in the middle of its share.
fn spread(ranges: &[Range<usize>], n: usize) -> Vec<usize> {
    let total: usize = ranges.iter().map(|r| r.len()).sum();
    (0..n)
        .map(|i| {
            let mut k = (2 * i + 1) * total / (2 * n);
            for r in ranges {
                if k < r.len() {
                    return r.start + k;
                }
                k -= r.len();
            }
            panic!("position {k} past {ranges:?}")
        })
        .collect()
}

/// One bit flipped, and where.
struct Flip {
    /// The byte and the bit in it.
    at: usize,
    bit: u32,
    /// The part of the file it is in, and what the refusal must name.
    part: &'static str,
    named: String,
}

/// Bit flips spread over the chunk records (each refusal names the chunk),
/// over the message indexes and the summary; and in the fields of the first
/// chunk's header: its decompressed size (by one, and far out), its CRC,
/// its stored size and its start time (which no chunk CRC covers).
fn flips(bytes: &[u8]) -> Vec<Flip> {
    const IN_CHUNKS: usize = 20;
    const OUTSIDE: usize = 5;
    // Offsets in a chunk's body: start and end time, decompressed size, CRC,
    // then the compression's name (length first) and the stored size.
    const UNCOMPRESSED_SIZE_AT: usize = 16;
    const CRC_AT: usize = 24;
    const COMPRESSION_AT: usize = 28;
    let l = layout(bytes);
    let chunk_of = |at: usize| l.chunks.iter().position(|c| c.contains(&at)).unwrap();
    let mut out: Vec<Flip> = spread(&l.chunks, IN_CHUNKS)
        .into_iter()
        .enumerate()
        .map(|(i, at)| {
            let k = chunk_of(at);
            Flip {
                at,
                bit: i as u32 % 8,
                part: "chunk",
                named: format!("chunk {} (at byte {}", k + 1, l.chunks[k].start),
            }
        })
        .collect();
    let body = l.chunks[0].start + 1 + 8;
    let name_len = u32::from_le_bytes(bytes[body + COMPRESSION_AT..][..4].try_into().unwrap()) as usize;
    let first = format!("chunk 1 (at byte {}", l.chunks[0].start);
    for (at, bit, part) in [
        (body + UNCOMPRESSED_SIZE_AT, 0, "chunk header: decompressed size"),
        (body + UNCOMPRESSED_SIZE_AT + 5, 0, "chunk header: decompressed size"),
        (body + CRC_AT, 3, "chunk header: CRC"),
        (body + COMPRESSION_AT + 4 + name_len, 0, "chunk header: stored size"),
        (body, 5, "chunk header: start time"),
    ] {
        out.push(Flip { at, bit, part, named: first.clone() });
    }
    for (i, at) in spread(&l.message_indexes, OUTSIDE).into_iter().enumerate() {
        out.push(Flip { at, bit: i as u32 % 8, part: "message index", named: "data section".into() });
    }
    for (i, at) in spread(std::slice::from_ref(&l.summary), OUTSIDE).into_iter().enumerate() {
        out.push(Flip { at, bit: i as u32 % 8, part: "summary", named: "summary".into() });
    }
    out
}

/// A single flipped bit anywhere in a chunk, a message index or the
/// summary is refused by `verify` (so by `fleet inspect` and `fleet plot`,
/// which go through it: checked for a few), with an error naming the
/// problem and where it is; for every compression.
#[test]
fn verify_inspect_and_plot_refuse_a_single_flipped_bit() {
    let dir = Temp::new("flip");
    let picture = dir.file("never.svg");
    let mut passed = Vec::new();
    let mut flipped_files = 0;
    for compression in ["zstd", "lz4", "none"] {
        let (_, bytes, good) = record(
            &dir,
            &format!("{compression}.mcap"),
            &["--robots", "3", "--work", "3", "--compression", compression],
        );
        fleet_monitor::check::verify(&good).unwrap_or_else(|e| panic!("{compression}: the good file: {e}"));
        let file = dir.file(&format!("{compression}-flipped.mcap"));
        let f = file.to_str().unwrap();
        let all = flips(&bytes);
        // The flips checked through the processes too: one in a chunk, one in
        // the first chunk's header, one in a message index, one in the summary.
        let by_process = ["chunk", "chunk header: decompressed size", "message index", "summary"]
            .map(|part| all.iter().position(|x| x.part == part).unwrap());
        for (i, flip) in all.iter().enumerate() {
            let mut b = bytes.clone();
            b[flip.at] ^= 1 << flip.bit;
            std::fs::write(&file, &b).unwrap();
            flipped_files += 1;
            let what = format!("{compression}: bit {} of byte {} ({})", flip.bit, flip.at, flip.part);
            let error = match fleet_monitor::check::verify(&file) {
                Ok(_) => {
                    passed.push(what);
                    continue;
                }
                Err(e) => e,
            };
            assert!(matches!(error, VerifyError::Corrupt { .. } | VerifyError::Truncated { .. }), "{what}: {error:?}");
            let message = error.to_string();
            assert!(message.contains(&flip.named), "{what}: the refusal does not name {:?}: {message}", flip.named);
            match fleet_monitor::plot::plot(&file, &picture, 100) {
                Err(PlotError::Recording(e)) => assert_eq!(e.to_string(), message, "{what}: plot"),
                other => panic!("{what}: plot did not refuse it as verify does: {other:?}"),
            }
            if by_process.contains(&i) {
                for cmd in ["verify", "inspect", "plot"] {
                    let mut args = vec![cmd, f];
                    if cmd == "plot" {
                        args.extend(["-o", picture.to_str().unwrap()]);
                    }
                    let r = fleet(&args, Duration::from_secs(60));
                    assert_eq!(r.code, Some(1), "{what}: {cmd}: {}", r.stderr);
                    assert!(r.stderr.contains(&message), "{what}: {cmd} does not say {message:?}: {}", r.stderr);
                    assert!(!r.stderr.contains("panicked"), "{what}: {cmd}: {}", r.stderr);
                }
            }
            assert!(!picture.exists(), "{what}: plot drew a refused file");
        }
    }
    assert!(
        passed.is_empty(),
        "{} of {flipped_files} flipped files passed verify:\n{}",
        passed.len(),
        passed.join("\n")
    );
}

/// Every scene message of a recording is the Foxglove SDK's own
/// `foxglove.SceneUpdate`, in protobuf, with the SDK's schema byte for
/// byte, and every entity is drawn in the arena's frame; `/events` is the
/// SDK's `foxglove.Log` the same way.
#[test]
fn every_scene_and_log_message_is_the_foxglove_sdks_own_type() {
    use foxglove::Encode;
    use foxglove::messages::{Log, SceneUpdate};
    use prost::Message;
    let dir = Temp::new("official");
    let args = ["--task", "consume", "--comm", "goal", "--robots", "3", "--work", "2"];
    let (_, bytes, _) = record(&dir, "scene.mcap", &args);
    let mut read = BTreeMap::<String, u64>::new();
    let (scene, log) = (SceneUpdate::get_schema().unwrap(), Log::get_schema().unwrap());
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.as_str();
        let want = match topic {
            t if t.starts_with("/scene") => &scene,
            "/events" => &log,
            _ => continue,
        };
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str(), &schema.data[..], m.channel.message_encoding.as_str()),
            (want.name.as_str(), want.encoding.as_str(), &want.data[..], "protobuf"),
            "{topic}"
        );
        if topic == "/events" {
            let line = Log::decode(&m.data[..]).unwrap_or_else(|e| panic!("{topic} at {} ns: {e}", m.log_time));
            assert!(!line.message.is_empty() && line.level > 0, "{line:?}");
        } else {
            let update =
                SceneUpdate::decode(&m.data[..]).unwrap_or_else(|e| panic!("{topic} at {} ns: {e}", m.log_time));
            assert!(!update.entities.is_empty(), "{topic}");
            assert!(update.entities.iter().all(|e| e.frame_id == "arena"), "{topic}");
        }
        *read.entry(topic.to_string()).or_default() += 1;
    }
    assert_eq!(read.keys().collect::<Vec<_>>(), ["/events", "/scene", "/scene/attractors", "/scene/static"]);
}

/// A recording made before the scene and `/events` were the Foxglove SDK's
/// protobuf types (all JSON but the bulk channels: `fleet run --robots 2
/// --work 1 --seed 2 --kill 1@30` at commit 4b05011, kept in `tests/data/`)
/// still verifies, inspects, plots and replays.
#[test]
fn a_recording_from_before_the_sdk_scene_still_verifies_inspects_plots_and_replays() {
    let dir = Temp::new("old-json-scene");
    let old = dir.file("old.mcap");
    std::fs::copy(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/json-scene-4b05011.mcap"), &old).unwrap();
    let old = old.to_str().unwrap();
    let watchdog = Duration::from_secs(60);
    let verified = fleet(&["verify", old], watchdog).ok().stdout.clone();
    assert!(verified.contains(": ok: 400 messages on 9 channels"), "{verified}");
    assert!(verified.contains("/scene foxglove.SceneUpdate (jsonschema)"), "{verified}");
    assert!(verified.contains("/events foxglove.Log (jsonschema)"), "{verified}");
    let inspected = fleet(&["inspect", old], watchdog).ok().stdout.clone();
    assert!(inspected.contains("ended: completed after 120 steps"), "{inspected}");
    let svg = dir.file("old.svg");
    let plotted = fleet(&["plot", old, "-o", svg.to_str().unwrap()], watchdog).ok().stdout.clone();
    assert!(plotted.contains("(2 robots, 120 steps)"), "{plotted}");
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.matches("<circle").count() > 30, "the obstacles of /scene/static are drawn");
    let replayed = fleet(&["replay", old], watchdog).ok().stdout.clone();
    assert!(replayed.contains("with kills 1@30: all 120 steps match"), "{replayed}");
}
