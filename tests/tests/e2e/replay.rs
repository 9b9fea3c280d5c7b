//! `fleet replay`: recordings of `fleet sim` and `fleet run` with a kill
//! and a restart replay equal, in-process and as a fleet; a recording
//! altered in one robot's position in one step is caught there; a run in a
//! world file replays from its recorded setup; files that cannot be
//! replayed are refused, named; the perception slices a recording leaves
//! out are derived from it, message for message those a recording with
//! `--record-perception` holds; a replay SIGKILLed mid-way leaves no
//! folder once the next fleet command has run.

use crate::harness::{Dir, assert_clean, fleet, fleet_bin, fleet_id};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

const WATCHDOG: Duration = Duration::from_secs(240);

/// What [`rewrite`] does with one message.
enum Edit {
    Keep,
    Drop,
    Replace(Value),
}

/// Copy the recording `from` to `to` with the `mcap` crate, message by
/// message (schemas and channels with them), as `edit` says of each
/// (given its topic and its value). fleet's protobuf channels come out
/// JSON, with their JSON Schemas, as recordings were before the bulk
/// channels were protobuf: a replay reads those too. Untouched JSON
/// messages, and the Foxglove SDK's (the scene, `/events`), keep their
/// bytes.
fn rewrite(from: &Path, to: &Path, mut edit: impl FnMut(&str, &Value) -> Edit) {
    use std::borrow::Cow;
    use std::sync::Arc;
    let bytes = std::fs::read(from).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let mut decoder = fleet_monitor::decode::Decoder::default();
    // The JSON channel standing for each protobuf one, by the latter's id.
    let mut json: BTreeMap<u16, Arc<mcap::Channel<'static>>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let mut m = m.unwrap();
        let v = decoder.value(&m.channel, &m.data).unwrap();
        let edit = edit(&m.channel.topic, &v);
        if matches!(edit, Edit::Drop) {
            continue;
        }
        let sdk = m.channel.schema.as_ref().is_some_and(|s| s.name.starts_with("foxglove."));
        if m.channel.message_encoding == "protobuf" && !sdk {
            let c = &m.channel;
            let twin = json.entry(c.id).or_insert_with(|| {
                let name = &c.schema.as_ref().unwrap().name;
                let text = fleet_monitor::schema::bulk_json_schema(name).unwrap();
                let schema = mcap::Schema {
                    id: 100 + c.id,
                    name: name.clone(),
                    encoding: "jsonschema".into(),
                    data: Cow::Owned(text.into_bytes()),
                };
                Arc::new(mcap::Channel {
                    id: 100 + c.id,
                    topic: c.topic.clone(),
                    schema: Some(Arc::new(schema)),
                    message_encoding: "json".into(),
                    metadata: c.metadata.clone(),
                })
            });
            m.channel = twin.clone();
            m.data = Cow::Owned(serde_json::to_vec(&v).unwrap());
        }
        if let Edit::Replace(v) = edit {
            m.data = Cow::Owned(if sdk {
                // The SDK's `Log`: its text fields replaced, in its protobuf.
                assert_eq!(m.channel.schema.as_ref().unwrap().name, "foxglove.Log", "only /events is edited");
                let mut log = <foxglove::schemas::Log as prost::Message>::decode(&m.data[..]).unwrap();
                log.name = v["name"].as_str().unwrap().to_string();
                log.message = v["message"].as_str().unwrap().to_string();
                prost::Message::encode_to_vec(&log)
            } else {
                serde_json::to_vec(&v).unwrap()
            });
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
}

/// `fleet replay FILE ARGS`: its exit status, stdout and stderr.
fn replay(file: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let mut all = vec!["replay", file.to_str().unwrap()];
    all.extend_from_slice(args);
    let r = fleet(&all, WATCHDOG);
    (r.code, r.stdout.trim().to_string(), r.stderr.trim().to_string())
}

/// Replay `file` in-process and as fleet `id`: all `steps` steps match.
fn replays_equal(file: &Path, id: &str, steps: u64) {
    let head = format!("{}: replayed in-process with kills 1@30, restarted", file.display());
    let all = format!("all {steps} steps match");
    assert_eq!(replay(file, &[]), (Some(0), format!("{head}: {all}"), String::new()));
    let (code, out, err) = replay(file, &["--transport", "ipc", "--fleet-id", id]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.ends_with(&format!("as a fleet of processes with kills 1@30, restarted: {all}")), "{out}");
    assert_clean(id);
}

#[test]
fn recorded_runs_with_a_kill_and_a_restart_replay_equal_in_process_and_as_a_fleet() {
    let dir = Dir::new("replay-equal");
    let faults = ["--robots", "3", "--work", "2", "--kill", "1@30", "--restart"];
    let sim = dir.path("sim.mcap");
    let mut args = vec!["sim", "--json", "--record", sim.to_str().unwrap()];
    args.extend_from_slice(&faults);
    let v = fleet(&args, WATCHDOG).json();
    let steps = v["steps"].as_u64().unwrap();
    assert!(v["faults"].as_array().unwrap().len() == 2 && steps > 40, "the kill and the rejoin happen: {v}");
    replays_equal(&sim, &fleet_id("replay-sim"), steps);

    let id = fleet_id("replay-run");
    let run = dir.path("run.mcap");
    let mut args = vec!["run", "--json", "--fleet-id", &id, "--record", run.to_str().unwrap()];
    args.extend_from_slice(&faults);
    let v = fleet(&args, WATCHDOG).json();
    assert_clean(&id);
    assert_eq!(v["steps"].as_u64(), Some(steps), "the fleet runs the in-process run");
    replays_equal(&run, &fleet_id("replay-run-ipc"), steps);
}

/// A run in a world file (`--world`) replays from the world text its
/// recorded setup carries, in-process and as a fleet.
#[test]
fn a_recorded_run_in_a_world_file_replays_equal() {
    let dir = Dir::new("replay-world");
    let world = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worlds/lab-forage.toml");
    let (id, file) = (fleet_id("replay-world"), dir.path("lab.mcap"));
    let scene = ["--world", world.to_str().unwrap(), "--profile", "drv1,mrv2", "--comm", "goal"];
    let args = [&["run", "--json", "--fleet-id", &id, "--record", file.to_str().unwrap()][..], &scene].concat();
    let v = fleet(&args, WATCHDOG).json();
    assert_clean(&id);
    assert_eq!(v["completed"], true, "the lab scene completes: {v}");
    let all = format!("all {} steps match", v["steps"].as_u64().unwrap());
    assert_eq!(replay(&file, &[]), (Some(0), format!("{}: replayed in-process: {all}", file.display()), String::new()));
    let ipc = fleet_id("replay-world-ipc");
    let (code, out, err) = replay(&file, &["--transport", "ipc", "--fleet-id", &ipc]);
    assert_eq!((code, out.ends_with(&format!("as a fleet of processes: {all}"))), (Some(0), true), "{out}\n{err}");
    assert_clean(&ipc);
}

#[test]
fn a_recording_altered_in_one_robots_position_is_caught_at_that_step_and_robot() {
    let dir = Dir::new("replay-altered");
    let good = dir.path("good.mcap");
    let v =
        fleet(&["sim", "--json", "--record", good.to_str().unwrap(), "--comm", "goal", "--work", "2"], WATCHDOG).json();
    assert!(v["steps"].as_u64().unwrap() > 100, "{v}");
    let mut seen = None;
    let altered = dir.path("altered.mcap");
    rewrite(&good, &altered, |topic, v| {
        let (step, robot) = match (topic, v["step"].as_u64()) {
            ("/world", Some(60)) => (60, 1),
            // A later change too: the first is the one named.
            ("/world", Some(100)) => (100, 0),
            _ => return Edit::Keep,
        };
        let (x, y) = (v["robots"][robot]["x"].as_f64().unwrap() as f32, v["robots"][robot]["y"].as_f64().unwrap());
        if step == 60 {
            seen = Some((x, y as f32));
        }
        let mut v = v.clone();
        v["robots"][robot]["x"] = serde_json::json!(x + 0.5);
        Edit::Replace(v)
    });
    // Still a sound MCAP file: the replay, not the verifier, finds the change.
    fleet(&["verify", altered.to_str().unwrap()], WATCHDOG).ok();
    let (x, y) = seen.expect("the world of step 60 is recorded");
    let (code, out, _) = replay(&altered, &[]);
    assert_eq!(code, Some(4), "{out}");
    let want = format!("step 60 differs: robot 1's position: recorded ({}, {y}), replayed ({x}, {y})", x + 0.5);
    assert!(out.ends_with(&want), "{out}\nwants {want}");
    let (code, out, _) = replay(&altered, &["--json"]);
    assert_eq!(code, Some(4));
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((v["difference"]["step"].as_u64(), v["difference"]["robot"].as_u64()), (Some(60), Some(1)), "{v}");
    assert_eq!(replay(&good, &[]).0, Some(0), "the unaltered recording replays equal");
}

#[test]
fn files_that_cannot_be_replayed_are_refused_named() {
    let dir = Dir::new("replay-refused");
    let (code, _, err) = replay(&dir.path("missing.mcap"), &[]);
    assert_eq!(code, Some(1));
    assert!(err.contains("missing.mcap") && err.contains("No such file"), "{err}");
    let text = dir.path("text.mcap");
    std::fs::write(&text, "not a recording\n").unwrap();
    let (code, _, err) = replay(&text, &[]);
    assert_eq!(code, Some(1));
    assert!(err.contains("is not an MCAP file"), "{err}");

    let good = dir.path("good.mcap");
    fleet(&["sim", "--record", good.to_str().unwrap(), "--robots", "2", "--work", "1", "--kill", "0@5"], WATCHDOG).ok();
    let bare = dir.path("bare.mcap");
    rewrite(&good, &bare, |topic, v| if topic == "/run" && v["kind"] == "setup" { Edit::Drop } else { Edit::Keep });
    let (code, _, err) = replay(&bare, &[]);
    assert_eq!(code, Some(1));
    assert!(err.contains("holds no run setup"), "{err}");

    // A tampered fault: robot 999's late command, in a fleet of two.
    let tampered = dir.path("tampered.mcap");
    let late = r#"{"fault":"late","step":3,"robot":999,"incarnation":0,"source":"arena"}"#;
    let mut once = true;
    rewrite(&good, &tampered, |topic, _| match topic {
        "/faults" if std::mem::take(&mut once) => Edit::Replace(serde_json::from_str(late).unwrap()),
        _ => Edit::Keep,
    });
    assert!(!once, "the recording holds a fault");
    let (code, _, err) = replay(&tampered, &[]);
    assert_eq!(code, Some(1));
    let names = "names robot 999, but the recorded run has robots 0..2";
    assert!(err.contains(&format!("its fault '{late}' {names}")), "{err}");
    assert!(!err.contains("--kill"), "{err}");
    // A fault of no kind the schema has is refused, named.
    let unknown = dir.path("unknown.mcap");
    let mut once = true;
    rewrite(&good, &unknown, |topic, _| match topic {
        "/faults" if std::mem::take(&mut once) => {
            Edit::Replace(serde_json::json!({"fault": "meteor", "step": 3, "source": "arena"}))
        }
        _ => Edit::Keep,
    });
    let (code, _, err) = replay(&unknown, &[]);
    assert_eq!(code, Some(1));
    assert!(err.contains("a /faults message cannot be read as a fault") && err.contains("meteor"), "{err}");
    // In a recording from before /faults, the event's words are what is refused.
    let old = dir.path("old.mcap");
    let mut once = true;
    rewrite(&old_recording("sim"), &old, |topic, v| match topic {
        "/events" if v["message"].as_str().is_some_and(|m| m.contains("killed")) && std::mem::take(&mut once) => {
            let mut v = v.clone();
            v["message"] = "robot 999's command for step 3 came late".into();
            Edit::Replace(v)
        }
        _ => Edit::Keep,
    });
    let (code, _, err) = replay(&old, &[]);
    assert_eq!(code, Some(1));
    assert!(err.contains(&format!("its event 'robot 999's command for step 3 came late' {names}")), "{err}");

    // A robot of a fleet ran an agent of its own: its recording says so,
    // and a replay (which would run the built-in controller) refuses it.
    let id = fleet_id("replay-own");
    let own = dir.path("own.mcap");
    let agent = format!("1={} robot-agent", fleet_bin().display());
    let args = ["run", "--fleet-id", &id, "--record", own.to_str().unwrap(), "--robots", "2", "--work", "1"];
    fleet(&[&args[..], &["--agent-command", &agent]].concat(), WATCHDOG).ok();
    assert_clean(&id);
    let setup = crate::recording::messages(&std::fs::read(&own).unwrap())["/run"][0]["setup"].clone();
    assert_eq!(setup["own_agents"], serde_json::json!([{"robot": 1, "command": agent[2..]}]), "{setup}");
    let (code, _, err) = replay(&own, &[]);
    assert_eq!(code, Some(1));
    assert!(err.contains(&format!("robot 1 ('{}') ran an agent of its own", &agent[2..])), "{err}");
    // Nor can its perception be derived, and nothing is written.
    let out = dir.path("own.perception.mcap");
    let (code, _, err) = replay(&own, &["--perception"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("cannot derive the perception of") && err.contains("ran an agent of its own"), "{err}");
    assert!(!out.exists(), "a refused derivation writes nothing");
}

/// A recording made before faults were recorded typed (no `/faults`: its
/// faults are the words of its `/events` lines), committed in `tests/data/`
/// and made at commit d080e8a: `run` by `fleet run --robots 3 --work 1
/// --seed 3 --kill 1@20 --kill 2@0 --restart --restart-delay 8 --max-steps
/// 150`, `sim` by `fleet sim --robots 2 --work 1 --seed 4 --kill 0@15 --kill
/// 1@0 --restart --restart-delay 6 --max-steps 80`, and `live` by the test
/// `live::a_foxglove_client_watches_a_fleet_kills_a_robot_and_the_steered_run_replays_equal`
/// (a drop rate and a range set, a kill and a restart asked from the live
/// view, then a stop).
fn old_recording(which: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("data/text-faults-d080e8a-{which}.mcap"))
}

/// The recordings from before `/faults` replay equal, their faults read
/// from their words by the legacy reader: planned kills at start-up and
/// later with restarts, in-process and as a fleet, and a run steered from
/// the live view.
#[test]
fn recordings_from_before_typed_faults_replay_equal() {
    for (which, faults, steps) in [
        ("run", " with kills 2@0, 1@20, restarted", 150),
        ("sim", " with kills 1@0, 0@15, restarted", 80),
        ("live", " with kills 1@5", 6),
    ] {
        let file = old_recording(which);
        let bytes = std::fs::read(&file).unwrap();
        assert!(!crate::recording::messages(&bytes).contains_key("/faults"), "{which} is from before /faults");
        let (code, out, err) = replay(&file, &[]);
        assert_eq!(code, Some(0), "{which}: {out}\n{err}");
        assert_eq!(out, format!("{}: replayed in-process{faults}: all {steps} steps match", file.display()), "{which}");
    }
    let id = fleet_id("replay-old-ipc");
    let (code, out, err) = replay(&old_recording("run"), &["--transport", "ipc", "--fleet-id", &id]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.ends_with("as a fleet of processes with kills 2@0, 1@20, restarted: all 150 steps match"), "{out}");
    assert_clean(&id);
}

/// Rewording every line of a new recording's `/events` changes nothing of
/// its replay: its faults are read from `/faults`, typed.
#[test]
fn a_recording_whose_event_lines_are_all_reworded_replays_equal() {
    let dir = Dir::new("replay-reworded");
    let (file, reworded) = (dir.path("run.mcap"), dir.path("reworded.mcap"));
    let args = ["sim", "--json", "--record", file.to_str().unwrap(), "--robots", "3", "--work", "2"];
    let faults = ["--kill", "1@30", "--kill", "2@0", "--restart"];
    let v = fleet(&[&args[..], &faults].concat(), WATCHDOG).json();
    let steps = v["steps"].as_u64().unwrap();
    assert_eq!(v["faults"].as_array().unwrap().len(), 4, "two kills, two rejoins: {v}");
    let mut lines = 0;
    rewrite(&file, &reworded, |topic, v| match topic {
        "/events" => {
            lines += 1;
            let mut v = v.clone();
            v["message"] = format!("line {lines}, in other words").into();
            Edit::Replace(v)
        }
        _ => Edit::Keep,
    });
    let m = crate::recording::messages(&std::fs::read(&reworded).unwrap());
    let words: Vec<&str> = m["/events"].iter().map(|e| e["message"].as_str().unwrap()).collect();
    assert!(lines >= 6 && words.iter().all(|w| w.ends_with("in other words")), "{words:?}");
    assert_eq!(
        m["/faults"].len(),
        6,
        "two kills, the failure of the robot that was up, two rejoins: {:?}",
        m["/faults"]
    );
    let head = format!("{}: replayed in-process with kills 2@0, 1@30, restarted", reworded.display());
    assert_eq!(replay(&reworded, &[]), (Some(0), format!("{head}: all {steps} steps match"), String::new()));
}

/// A message as a recording holds it: sequence, log time, publish time, bytes.
type Row = (u32, u64, u64, Vec<u8>);

/// Every message of `topic` in `file`, in file order.
fn channel(file: &Path, topic: &str) -> Vec<Row> {
    let bytes = std::fs::read(file).unwrap();
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == topic {
            out.push((m.sequence, m.log_time, m.publish_time, m.data.into_owned()));
        }
    }
    out
}

/// Every topic of `file` but `except`, each with its messages in order.
fn all_but(file: &Path, except: &str) -> BTreeMap<String, Vec<Row>> {
    let bytes = std::fs::read(file).unwrap();
    let mut out: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != except {
            let row = (m.sequence, m.log_time, m.publish_time, m.data.into_owned());
            out.entry(m.channel.topic.clone()).or_default().push(row);
        }
    }
    out
}

/// A fleet's lockstep run recorded as by default (no perception) and the
/// same run recorded with `--record-perception`: the slices `fleet replay
/// --perception` derives from the first are the second's, message for
/// message (sequence, log and publish time, bytes), through a kill, a
/// restart and a lossy radio; the derived file holds everything the first
/// does as it was, verifies, and replays equal. Deriving again, deriving
/// from a file that has its perception, and a bad --out are refused.
#[test]
fn perception_derived_from_a_recording_is_the_recorded_perception_message_for_message() {
    let dir = Dir::new("derive");
    let faults =
        ["--robots", "3", "--work", "2", "--comm", "goal", "--drop-rate", "0.2", "--kill", "1@30", "--restart"];
    let (plain, full) = (dir.path("plain.mcap"), dir.path("full.mcap"));
    // The two must be the same run. A command that misses the step's
    // deadline (a loaded machine) is held and the runs part: such a pair
    // says nothing about deriving, and is made again (at most twice more).
    let mut reports = Vec::new();
    for attempt in 0..3 {
        reports.clear();
        for (file, extra, name) in
            [(&plain, &[][..], "derive-plain"), (&full, &["--record-perception"][..], "derive-full")]
        {
            let id = fleet_id(&format!("{name}-{attempt}"));
            let mut args = vec!["run", "--json", "--fleet-id", &id, "--record", file.to_str().unwrap()];
            args.extend_from_slice(&faults);
            args.extend_from_slice(extra);
            let v = fleet(&args, WATCHDOG).json();
            assert_clean(&id);
            assert_eq!(v["recording"]["gaps"], 0, "{v}");
            reports.push(v);
        }
        let held = |v: &serde_json::Value| v["missed_deadlines"].as_u64().unwrap_or(0) > 0;
        if reports[0]["digest"] == reports[1]["digest"] || !reports.iter().any(held) {
            break;
        }
        eprintln!("attempt {attempt}: a deadline was missed and the runs parted; again");
    }
    assert_eq!(reports[0]["digest"], reports[1]["digest"], "the same run twice: {} {}", reports[0], reports[1]);
    let summary = mcap::Summary::read(&std::fs::read(&plain).unwrap()).unwrap().unwrap();
    assert!(summary.channels.values().all(|c| c.topic != "/perception"), "no /perception channel by default");
    assert!(std::fs::metadata(&plain).unwrap().len() < std::fs::metadata(&full).unwrap().len());

    let derived = dir.path("derived.mcap");
    let (code, out, err) = replay(&plain, &["--perception", "--out", derived.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    let recorded = channel(&full, "/perception");
    assert!(recorded.len() > 3 * 60, "slices of every step: {}", recorded.len());
    assert!(
        out.ends_with(&format!(
            "derived {} perception slices: wrote {} (all of {}, plus /perception)",
            recorded.len(),
            derived.display(),
            plain.display()
        )),
        "{out}"
    );
    let got = channel(&derived, "/perception");
    assert_eq!(got.len(), recorded.len());
    for (k, (a, b)) in recorded.iter().zip(&got).enumerate() {
        assert!(
            a == b,
            "slice {k} differs: recorded (seq {}, log {}, publish {}) {}, derived (seq {}, log {}, \
            publish {}) {}",
            a.0,
            a.1,
            a.2,
            String::from_utf8_lossy(&a.3),
            b.0,
            b.1,
            b.2,
            String::from_utf8_lossy(&b.3)
        );
    }
    assert!(all_but(&derived, "/perception") == all_but(&plain, "/perception"), "the rest is kept as it was");
    let report = fleet_monitor::check::verify(&derived).unwrap();
    let schema = report.channels.iter().find(|c| c.topic == "/perception").unwrap();
    assert_eq!((schema.schema.as_str(), schema.messages), ("fleet.Perception", recorded.len() as u64));
    let times: Vec<u64> =
        mcap::MessageStream::new(&std::fs::read(&derived).unwrap()).unwrap().map(|m| m.unwrap().log_time).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "the derived file is in log-time order");
    let (code, out, _) = replay(&derived, &[]);
    assert_eq!(code, Some(0), "{out}");

    for (file, args, says) in [
        (&plain, vec!["--perception", "--out", derived.to_str().unwrap()], "exists already"),
        (&full, vec!["--perception"], "holds its perception slices already (/perception, "),
        (&derived, vec!["--perception", "--out", dir.path("again.mcap").to_str().unwrap()], "holds its perception"),
    ] {
        let (code, _, err) = replay(file, &args);
        assert_eq!(code, Some(1), "{args:?}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let (code, _, err) = replay(&plain, &["--out", "x.mcap"]);
    assert_eq!(code, Some(2), "--out wants --perception: {err}");
}

/// The replay scratch folders of process `pid` (`fleet.replayPID.XXXXXX`
/// in the temporary folder).
fn replay_folders(pid: u32) -> Vec<std::path::PathBuf> {
    let prefix = format!("fleet.replay{pid}.");
    let mut found: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_str().is_some_and(|n| n.starts_with(&prefix)))
        .map(|e| e.path())
        .collect();
    found.sort();
    found
}

/// A `fleet replay` SIGKILLed while it writes its own recording leaves its
/// folder (nothing of it can run then), which the next fleet command
/// removes: a `fleet run`, and another `fleet replay`.
#[test]
fn a_killed_replay_leaves_no_folder_once_the_next_fleet_command_has_run() {
    let dir = Dir::new("replay-killed");
    let file = dir.path("long.mcap");
    // Long enough that its replay records for seconds.
    let r = fleet(
        &["sim", "--robots", "5", "--work", "7", "--max-steps", "8000", "--record", file.to_str().unwrap()],
        WATCHDOG,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let next_run = fleet_id("after-replay");
    let next_commands: [Vec<&str>; 2] = [
        vec!["run", "--fleet-id", &next_run, "--robots", "1", "--max-steps", "5", "--no-record"],
        vec!["replay", file.to_str().unwrap()],
    ];
    for next in next_commands {
        let replaying = crate::harness::start(&["replay", file.to_str().unwrap()], WATCHDOG);
        let pid = replaying.pid();
        // Mid-way: its folder made and its recording begun.
        let begun = crate::harness::eventually(Duration::from_secs(60), || {
            replay_folders(pid).iter().any(|d| {
                std::fs::read_dir(d).into_iter().flatten().flatten().any(|f| f.metadata().is_ok_and(|m| m.len() > 0))
            })
        });
        assert!(begun, "the replay made no folder with a recording in it within 60 s");
        crate::harness::signal(pid, "KILL");
        let killed = replaying.wait();
        assert_eq!(killed.code, None, "the replay ended before it was killed: {}", killed.stdout);
        assert_eq!(replay_folders(pid).len(), 1, "the killed replay's folder is there until the next command");
        let r = fleet(&next, WATCHDOG);
        assert_eq!(r.code, Some(0), "{next:?}: {}\n{}", r.stdout, r.stderr);
        assert_eq!(replay_folders(pid), Vec::<std::path::PathBuf>::new(), "after {next:?}");
        let files = fleet_core::isolation::files(&format!("replay{pid}"));
        assert!(files.is_empty(), "after {next:?}: replay{pid}'s files are left: {files:?}");
    }
    assert_clean(&next_run);
}
