//! The live view (`fleet run --live`), through a real WebSocket client that
//! speaks the Foxglove protocol (subprotocol `foxglove.sdk.v1`) written
//! here from the protocol's description, not the SDK's: it subscribes,
//! decodes scene updates and log lines, calls the services, and the steered
//! run's recording then replays equal.
//!
//! The view obeys only its own: a browser page of a foreign origin is
//! refused at the handshake, every service wants the token the launcher
//! prints, and an address other machines reach is refused unless the user
//! says `--live-expose`.
//!
//! The steered run is real time and without communication: a real-time
//! command that comes late is recorded and replayed (the robot keeps its
//! last command), but a late radio message may or may not have been heard
//! by the others, which no recording can tell.

use crate::harness::{Dir, assert_clean, fleet, fleet_bin, fleet_id};
use base64::Engine as _;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

const WATCHDOG: Duration = Duration::from_secs(120);

/// A `fleet run --live` in progress: its stderr line by line, its stdout
/// at the end. Killed if dropped while it runs.
struct LiveRun {
    child: Child,
    lines: Receiver<String>,
    stderr: Vec<String>,
    stdout: Receiver<String>,
    started: Instant,
    /// The services' token, once [`LiveRun::port`] read it.
    token: Option<String>,
}

impl LiveRun {
    fn start(args: &[&str]) -> LiveRun {
        let mut child = Command::new(fleet_bin())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start fleet");
        let (tx, lines) = channel();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let (tx, stdout) = channel();
        let mut out = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            let _ = tx.send(s);
        });
        LiveRun { child, lines, stderr: Vec::new(), stdout, started: Instant::now(), token: None }
    }

    /// The port the monitor says it serves on, and the token it says its
    /// services take (the line after).
    fn port(&mut self) -> u16 {
        let until = Instant::now() + Duration::from_secs(30);
        let mut port = None;
        while Instant::now() < until {
            let Ok(line) = self.lines.recv_timeout(Duration::from_millis(100)) else { continue };
            self.stderr.push(line.clone());
            if let Some((_, addr)) = line.split_once(" on ws://") {
                port = Some(addr.rsplit_once(':').unwrap().1.parse().unwrap());
            } else if let (Some(p), Some((_, rest))) = (port, line.split_once("take \"token\": \"")) {
                self.token = Some(rest.split('"').next().unwrap().to_string());
                return p;
            }
        }
        panic!("no live view address and token within 30 s; stderr: {:?}", self.stderr);
    }

    /// Wait for the end: exit code, stdout, and all of stderr.
    fn wait(mut self) -> (Option<i32>, String, Vec<String>) {
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            assert!(self.started.elapsed() < WATCHDOG, "watchdog: the live fleet still runs; {:?}", self.stderr);
            std::thread::sleep(Duration::from_millis(20));
        };
        let out = self.stdout.recv_timeout(Duration::from_secs(10)).expect("a child outlived fleet");
        self.stderr.extend(self.lines.try_iter());
        (status.code(), out, std::mem::take(&mut self.stderr))
    }
}

impl Drop for LiveRun {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// What the server sent.
#[derive(Debug)]
enum Got {
    /// A message on a subscribed channel: its topic, log time and JSON.
    Data {
        topic: String,
        log_time: u64,
        json: Value,
    },
    Time(u64),
    Response {
        call: u32,
        json: Value,
    },
    Failure {
        call: u32,
        message: String,
    },
    Other,
}

/// A client of the Foxglove WebSocket protocol.
struct Client {
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    /// Topic to channel id, from the advertisements.
    channels: BTreeMap<String, u64>,
    /// Topic to its advertised message encoding and schema (name, encoding, data).
    schemas: BTreeMap<String, (String, String, String, Vec<u8>)>,
    /// Reads the messages by their channel's encoding and schema.
    decoder: fleet_monitor::decode::Decoder,
    /// Service name to id.
    services: BTreeMap<String, u64>,
    /// Subscription id to topic.
    subscriptions: BTreeMap<u32, String>,
    capabilities: Vec<String>,
    next_call: u32,
    /// Added to every call's request, if set.
    token: Option<String>,
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

impl Client {
    /// Connect, and read the server's info and advertisements until the
    /// channels and services the test needs are known.
    fn connect(run: &mut LiveRun) -> Client {
        let port = run.port();
        let mut c = Client::open(port, None).expect("connect to the live view");
        c.token = run.token.clone();
        c
    }

    /// Connect as a page of `origin` would (none: as a program), without the token.
    fn open(port: u16, origin: Option<&str>) -> Result<Client, tungstenite::Error> {
        let mut req = format!("ws://127.0.0.1:{port}").into_client_request().unwrap();
        req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
        if let Some(o) = origin {
            req.headers_mut().insert("Origin", o.parse().unwrap());
        }
        let (mut ws, response) = tungstenite::connect(req)?;
        let proto = response.headers().get("Sec-WebSocket-Protocol").map(|v| v.to_str().unwrap().to_string());
        assert_eq!(proto.as_deref(), Some("foxglove.sdk.v1"), "the server speaks the subprotocol asked for");
        if let MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        }
        let mut c = Client {
            ws,
            channels: BTreeMap::new(),
            schemas: BTreeMap::new(),
            decoder: Default::default(),
            services: BTreeMap::new(),
            subscriptions: BTreeMap::new(),
            capabilities: Vec::new(),
            next_call: 1,
            token: None,
        };
        let until = Instant::now() + Duration::from_secs(20);
        while !(c.channels.contains_key("/events") && c.services.contains_key("stop") && !c.capabilities.is_empty()) {
            assert!(Instant::now() < until, "no advertisements within 20 s: {:?} {:?}", c.channels, c.services);
            c.next();
        }
        Ok(c)
    }

    /// Read one message (none within the read timeout: `Other`).
    fn next(&mut self) -> Got {
        let msg = match self.ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                return Got::Other;
            }
            Err(e) => panic!("the live view's connection failed: {e}"),
        };
        match msg {
            Message::Text(t) => self.control(serde_json::from_str(t.as_str()).unwrap()),
            Message::Binary(b) => match b[0] {
                // Message data: subscription id, log time, payload.
                0x01 => {
                    let topic = self.subscriptions[&u32_at(&b, 1)].clone();
                    let (encoding, name, schema_encoding, schema) = &self.schemas[&topic];
                    let id = self.channels[&topic] as u16;
                    let json = self
                        .decoder
                        .decode(encoding, Some((id, name, schema_encoding, schema)), &b[13..])
                        .unwrap_or_else(|e| panic!("a {encoding} message on {topic} cannot be read: {e}"));
                    Got::Data { topic, log_time: u64_at(&b, 5), json }
                }
                0x02 => Got::Time(u64_at(&b, 1)),
                // Service call response: service id, call id, encoding, payload.
                0x03 => {
                    let n = u32_at(&b, 9) as usize;
                    assert_eq!(&b[13..13 + n], b"json");
                    Got::Response { call: u32_at(&b, 5), json: serde_json::from_slice(&b[13 + n..]).unwrap() }
                }
                op => panic!("unknown binary opcode {op}"),
            },
            _ => Got::Other,
        }
    }

    fn control(&mut self, v: Value) -> Got {
        match v["op"].as_str().unwrap_or_default() {
            "serverInfo" => {
                self.capabilities = v["capabilities"].as_array().unwrap().iter().map(|c| c.to_string()).collect();
            }
            "advertise" => {
                for ch in v["channels"].as_array().unwrap() {
                    let topic = ch["topic"].as_str().unwrap();
                    let schema = ch["schema"].as_str().unwrap();
                    assert!(!schema.is_empty(), "v1 advertises schemas inline: {ch}");
                    // The bulk channels, the scene and /events in protobuf, their
                    // FileDescriptorSet in base64; the rest JSON.
                    let protobuf =
                        ["/world", "/radio", "/commands", "/scene", "/scene/static", "/scene/attractors", "/events"]
                            .contains(&topic);
                    let (encoding, schema_encoding) =
                        if protobuf { ("protobuf", "protobuf") } else { ("json", "jsonschema") };
                    assert_eq!(
                        (ch["encoding"].as_str(), ch["schemaEncoding"].as_str()),
                        (Some(encoding), Some(schema_encoding)),
                        "{ch}"
                    );
                    let schema = if protobuf {
                        base64::engine::general_purpose::STANDARD.decode(schema).expect("a base64 schema")
                    } else {
                        schema.as_bytes().to_vec()
                    };
                    let name = ch["schemaName"].as_str().unwrap().to_string();
                    self.schemas.insert(topic.into(), (encoding.into(), name, schema_encoding.into(), schema));
                    self.channels.insert(topic.into(), ch["id"].as_u64().unwrap());
                }
            }
            "advertiseServices" => {
                for s in v["services"].as_array().unwrap() {
                    self.services.insert(s["name"].as_str().unwrap().into(), s["id"].as_u64().unwrap());
                }
            }
            "serviceCallFailure" => {
                return Got::Failure {
                    call: v["callId"].as_u64().unwrap() as u32,
                    message: v["message"].as_str().unwrap().into(),
                };
            }
            _ => {}
        }
        Got::Other
    }

    fn subscribe(&mut self, topics: &[&str]) {
        let subs: Vec<Value> = topics
            .iter()
            .map(|t| {
                let id = self.subscriptions.len() as u32 + 1;
                self.subscriptions.insert(id, t.to_string());
                json!({"id": id, "channelId": self.channels[*t]})
            })
            .collect();
        self.ws.send(Message::text(json!({"op": "subscribe", "subscriptions": subs}).to_string())).unwrap();
    }

    /// Call service `name` with `request`; returns the call id.
    fn call(&mut self, name: &str, mut request: Value) -> u32 {
        if let Some(t) = &self.token {
            request["token"] = json!(t);
        }
        let call = self.next_call;
        self.next_call += 1;
        let mut b = vec![0x02];
        b.extend((self.services[name] as u32).to_le_bytes());
        b.extend(call.to_le_bytes());
        b.extend(4u32.to_le_bytes());
        b.extend(b"json");
        b.extend(request.to_string().into_bytes());
        self.ws.send(Message::binary(b)).unwrap();
        call
    }

    /// Read until `f` picks something out of a message (within `limit`).
    fn until<T>(&mut self, limit: Duration, what: &str, mut f: impl FnMut(&Got) -> Option<T>) -> T {
        let end = Instant::now() + limit;
        while Instant::now() < end {
            let got = self.next();
            if let Some(t) = f(&got) {
                return t;
            }
        }
        panic!("no {what} within {limit:?}");
    }

    /// The answer to call `call`: Ok(JSON) or Err(the failure's message).
    fn answer(&mut self, call: u32) -> Result<Value, String> {
        self.until(Duration::from_secs(10), "service answer", |g| match g {
            Got::Response { call: c, json } if *c == call => Some(Ok(json.clone())),
            Got::Failure { call: c, message } if *c == call => Some(Err(message.clone())),
            _ => None,
        })
    }

    /// Wait for an `/events` line containing `text`; returns the line.
    fn event(&mut self, text: &str) -> String {
        self.until(Duration::from_secs(20), text, |g| match g {
            Got::Data { topic, json, .. } if topic == "/events" => {
                json["message"].as_str().filter(|m| m.contains(text)).map(str::to_string)
            }
            _ => None,
        })
    }
}

#[test]
fn a_foxglove_client_watches_a_fleet_kills_a_robot_and_the_steered_run_replays_equal() {
    let dir = Dir::new("live-steer");
    let id = fleet_id("live-steer");
    let file = dir.path("steered.mcap");
    let mut run = LiveRun::start(&[
        "run",
        "--fleet-id",
        &id,
        "--record",
        file.to_str().unwrap(),
        "--live",
        "127.0.0.1:0",
        "--rate",
        "20",
        "--task",
        "forage",
        "--robots",
        "3",
        "--work",
        "2",
    ]);
    let mut c = Client::connect(&mut run);
    for cap in ["\"services\"", "\"time\""] {
        assert!(c.capabilities.iter().any(|x| x == cap), "{cap} in {:?}", c.capabilities);
    }
    for topic in ["/scene", "/scene/attractors", "/scene/static", "/events", "/faults", "/world", "/radio"] {
        assert!(c.channels.contains_key(topic), "{topic} is served");
    }
    for s in ["kill", "restart", "set_drop_rate", "set_comm_range", "pause", "resume", "stop"] {
        assert!(c.services.contains_key(s), "service {s} is offered");
    }
    c.subscribe(&["/scene", "/events", "/faults"]);
    // A scene update: the robots, one sphere each, at the frame's time.
    let (robots, at) = c.until(Duration::from_secs(20), "scene update", |g| match g {
        Got::Data { topic, json, log_time } if topic == "/scene" => {
            let e = json["entities"].as_array()?.iter().find(|e| e["id"] == "robots")?;
            Some((e["spheres"].as_array()?.len(), *log_time))
        }
        _ => None,
    });
    assert_eq!(robots, 3);
    assert_eq!(at % 100_000_000, 0, "log time is simulation time, a whole step (0.1 s): {at}");
    c.until(Duration::from_secs(5), "time broadcast", |g| matches!(g, Got::Time(t) if *t > 0).then_some(()));

    // Refused, with the reason: a robot the fleet lacks, a rate out of range, a restart of a robot that is up.
    let bad = c.call("kill", json!({"robot": 7}));
    assert_eq!(c.answer(bad), Err("robot 7 is not one of the fleet's robots 0..3".into()));
    let bad = c.call("set_drop_rate", json!({"rate": 1.5}));
    assert_eq!(c.answer(bad), Err("drop rate 1.5 is outside 0..=1".into()));
    let bad = c.call("restart", json!({"robot": 1}));
    assert_eq!(c.answer(bad), Err("robot 1 is up: kill it first".into()));

    let rate = c.call("set_drop_rate", json!({"rate": 0.25}));
    assert_eq!(c.answer(rate).unwrap()["accepted"], "drop rate 0.25, at the next step boundary");
    c.event("drop rate set to 0.25 from step");
    let range = c.call("set_comm_range", json!({"range": 12.5}));
    assert_eq!(c.answer(range).unwrap()["accepted"], "radio range 12.5 ft, at the next step boundary");
    c.event("radio range set to 12.5 ft from step");
    let kill = c.call("kill", json!({"robot": 1}));
    assert!(c.answer(kill).unwrap()["accepted"].as_str().unwrap().starts_with("kill robot 1"));
    let line = c.event("robot 1 killed at step");
    assert!(line.ends_with("(live view)"), "{line}");
    // The same kill, typed, as it is recorded.
    let kill = c.until(Duration::from_secs(10), "the kill on /faults", |g| match g {
        Got::Data { topic, json, .. } if topic == "/faults" && json["fault"] == "kill" => Some(json.clone()),
        _ => None,
    });
    assert_eq!(
        (&kill["robot"], &kill["incarnation"], &kill["source"]),
        (&json!(1), &json!(0), &json!("live")),
        "{kill}"
    );
    let again = c.call("kill", json!({"robot": 1}));
    assert_eq!(c.answer(again), Err("robot 1 is down already".into()));
    let restart = c.call("restart", json!({"robot": 1}));
    c.answer(restart).unwrap();
    c.event("robot 1 rejoined at step");
    let stop = c.call("stop", json!({}));
    c.answer(stop).unwrap();
    let (code, out, err) = run.wait();
    assert_eq!(code, Some(130), "stopped: {out}\n{err:?}");
    assert_clean(&id);

    // The recording holds the whole plan, typed, each change as asked from
    // the live view, the stop as the launcher's: the replay is the run, step for step.
    let faults = crate::recording::messages(&std::fs::read(&file).unwrap())["/faults"].clone();
    let told: Vec<(&str, &str)> =
        faults.iter().map(|f| (f["fault"].as_str().unwrap(), f["source"].as_str().unwrap())).collect();
    let want = [("drop_rate", "live"), ("range", "live"), ("kill", "live"), ("failed", "live")];
    assert_eq!(told[..4], want, "{faults:?}");
    // The stop is of the last step finished; the rejoin may be of the step it cut short.
    let mut last = told[4..].to_vec();
    last.sort();
    assert_eq!(last, [("rejoined", "live"), ("restart", "live"), ("stop", "launcher")], "{faults:?}");
    assert_eq!((faults[0]["rate"].as_f64(), faults[1]["range"].as_f64()), (Some(0.25), Some(12.5)));
    let back = faults.iter().find(|f| f["fault"] == "rejoined").unwrap();
    assert_eq!((&back["robot"], &back["incarnation"]), (&json!(1), &json!(1)), "{faults:?}");
    let r = fleet(&["replay", file.to_str().unwrap()], WATCHDOG);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("with kills 1@") && r.stdout.contains("steps match"), "{}", r.stdout);
    let ipc = fleet_id("live-replay");
    let r = fleet(&["replay", file.to_str().unwrap(), "--transport", "ipc", "--fleet-id", &ipc], WATCHDOG);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("steps match"), "{}", r.stdout);
    assert_clean(&ipc);
}

#[test]
fn a_live_view_without_a_recording_shows_at_most_30_frames_a_second_and_pauses() {
    let id = fleet_id("live-watch");
    let mut run = LiveRun::start(&[
        "run",
        "--fleet-id",
        &id,
        "--no-record",
        "--live",
        "127.0.0.1:0",
        "--rate",
        "100",
        "--task",
        "forage",
        "--robots",
        "3",
        "--work",
        "7",
        "--max-steps",
        "600",
    ]);
    let mut c = Client::connect(&mut run);
    c.subscribe(&["/world", "/scene/static", "/events"]);
    // The fixed scene comes to a client that subscribes late.
    c.until(Duration::from_secs(10), "the fixed scene", |g| match g {
        Got::Data { topic, json, .. } if topic == "/scene/static" => {
            json["entities"].as_array()?.iter().any(|e| e["id"] == "obstacles").then_some(())
        }
        _ => None,
    });
    // Frames of a fleet stepping 100 times a second: at most 30 a second.
    let world_step = |g: &Got| match g {
        Got::Data { topic, json, .. } if topic == "/world" => json["step"].as_u64(),
        _ => None,
    };
    let first = c.until(Duration::from_secs(10), "a world state", world_step);
    let start = Instant::now();
    let mut frames = Vec::new();
    while start.elapsed() < Duration::from_secs(2) {
        frames.extend(world_step(&c.next()));
    }
    let elapsed = start.elapsed().as_secs_f64();
    assert!(frames.len() >= 10, "frames keep coming: {frames:?}");
    assert!(frames.len() as f64 <= 30.0 * elapsed + 2.0, "{} frames in {elapsed:.2} s", frames.len());
    assert!(frames.windows(2).all(|w| w[1] > w[0]) && frames[0] > first, "{frames:?}");
    assert!(frames.last().unwrap() - first >= 100, "the fleet ran on at 100 Hz meanwhile: {first} {frames:?}");

    let pause = c.call("pause", json!({}));
    c.answer(pause).unwrap();
    let line = c.event("paused before step");
    let at: u64 = line.split_whitespace().nth(3).unwrap().parse().unwrap();
    let t = Instant::now();
    let mut held = Vec::new();
    while t.elapsed() < Duration::from_millis(800) {
        held.extend(world_step(&c.next()));
    }
    assert!(held.iter().all(|&s| s < at), "paused before step {at}, no later world is shown: {held:?}");
    let resume = c.call("resume", json!({}));
    c.answer(resume).unwrap();
    c.event(&format!("resumed at step {at}"));
    let on = c.until(Duration::from_secs(10), "a world after the pause", |g| world_step(g).filter(|&s| s >= at));
    assert!(on >= at);
    let stop = c.call("stop", json!({}));
    c.answer(stop).unwrap();
    let (code, out, err) = run.wait();
    assert_eq!(code, Some(130), "stopped: {out}\n{err:?}");
    assert_clean(&id);
}

/// Two clicks on `kill` before the next step are one kill (issue 31): one
/// agent restarted, one kill recorded, a stop honoured at once whatever the
/// arena waits for, and the recording replays equal.
#[test]
fn a_double_kill_is_one_kill_and_a_stop_ends_the_fleet_at_once() {
    let dir = Dir::new("live-double-kill");
    let id = fleet_id("live-double-kill");
    let file = dir.path("double.mcap");
    let mut run = LiveRun::start(&[
        "run",
        "--fleet-id",
        &id,
        "--record",
        file.to_str().unwrap(),
        "--live",
        "127.0.0.1:0",
        "--rate",
        "20",
        "--robots",
        "3",
        "--work",
        "3",
        "--restart",
        "--restart-delay",
        "5",
        "--json",
    ]);
    let mut c = Client::connect(&mut run);
    c.subscribe(&["/events", "/world"]);
    c.until(Duration::from_secs(20), "a step", |g| match g {
        Got::Data { topic, json, .. } if topic == "/world" => json["step"].as_u64().filter(|&s| s > 2),
        _ => None,
    });
    // Both before the next step boundary (a step takes 50 ms).
    let (first, second) = (c.call("kill", json!({"robot": 1})), c.call("kill", json!({"robot": 1})));
    c.answer(first).unwrap();
    let _ = c.answer(second);
    c.event("robot 1 killed at step");
    // Back after the restart delay (on main the second kill took the new
    // agent too, and the arena waited out --startup-timeout for a third).
    let rejoined = Instant::now() + Duration::from_secs(5);
    let mut lines = Vec::new();
    while Instant::now() < rejoined {
        if let Got::Data { topic, json, .. } = c.next()
            && topic == "/events"
        {
            lines.push(json["message"].as_str().unwrap_or_default().to_string());
            if lines.last().is_some_and(|l| l.contains("robot 1 rejoined")) {
                break;
            }
        }
    }
    let stop = c.call("stop", json!({}));
    c.answer(stop).unwrap();
    let asked = Instant::now();
    let (code, out, err) = run.wait();
    let took = asked.elapsed();
    assert_eq!(code, Some(130), "stopped: {out}\n{err:?}");
    assert!(took < Duration::from_secs(1), "the fleet stopped {took:?} after the stop: {err:?}");
    let report: Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(report["agents_started"], 4, "one restart: {report}");
    assert!(lines.iter().any(|l| l.contains("robot 1 rejoined")), "{lines:?}\n{err:?}");
    assert_clean(&id);
    let kills = crate::recording::messages(&std::fs::read(&file).unwrap())["/events"]
        .iter()
        .filter(|e| e["message"].as_str().is_some_and(|m| m.starts_with("robot 1 killed at step")))
        .count();
    assert_eq!(kills, 1, "one kill recorded");
    let r = fleet(&["replay", file.to_str().unwrap()], WATCHDOG);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("steps match"), "{}", r.stdout);
}

#[test]
fn a_foreign_origin_is_refused_and_steering_wants_the_token() {
    let id = fleet_id("live-trust");
    let mut run = LiveRun::start(&[
        "run",
        "--fleet-id",
        &id,
        "--no-record",
        "--live",
        "127.0.0.1:0",
        "--rate",
        "50",
        "--task",
        "forage",
        "--robots",
        "2",
        "--max-steps",
        "3000",
        "-q",
        "--json",
    ]);
    // Said although -q: without it nobody can connect.
    let port = run.port();
    let token = run.token.clone().expect("the token is printed");
    assert_eq!(token.len(), 32, "{token}");

    // A page of another site is refused at the handshake, with the reason.
    match Client::open(port, Some("http://evil.example.com")) {
        Err(tungstenite::Error::Http(r)) => {
            assert_eq!(r.status(), 403);
            let body = String::from_utf8_lossy(r.body().as_deref().unwrap_or_default()).to_string();
            assert!(body.contains("origin http://evil.example.com may not connect"), "{body}");
        }
        Err(e) => panic!("refused otherwise than with 403: {e}"),
        Ok(_) => panic!("a page of http://evil.example.com connected to the live view"),
    }
    // The web app watches without the token, and steers only with it.
    let mut c = Client::open(port, Some("https://app.foxglove.dev")).expect("the Foxglove app connects");
    c.subscribe(&["/world", "/events"]);
    let world_step = |g: &Got| match g {
        Got::Data { topic, json, .. } if topic == "/world" => json["step"].as_u64(),
        _ => None,
    };
    let before = c.until(Duration::from_secs(10), "a world state", world_step);
    for (request, why) in [(json!({}), "has no token"), (json!({"token": "0".repeat(32)}), "carries a wrong token")] {
        for name in ["pause", "stop"] {
            let call = c.call(name, request.clone());
            let e = c.answer(call).unwrap_err();
            assert!(e.starts_with(&format!("{name}: the request {why}")) && !e.contains(&token), "{e}");
        }
        let call = c.call("kill", json!({"robot": 0, "token": request.get("token")}));
        assert!(c.answer(call).unwrap_err().contains("token"));
    }
    // Refused means nothing happened: the fleet steps on, nobody was killed.
    let later = c.until(Duration::from_secs(10), "a later world state", |g| world_step(g).filter(|&s| s > before + 20));
    assert!(later > before);
    c.token = Some(token.clone());
    let stop = c.call("stop", json!({}));
    c.answer(stop).unwrap();
    let (code, out, err) = run.wait();
    assert_eq!(code, Some(130), "stopped: {out}\n{err:?}");
    assert!(!err.iter().any(|l| l.contains("killed")), "{err:?}");
    let report: Value = serde_json::from_str(out.trim()).expect("one JSON report");
    assert_eq!(report["live"]["url"], format!("ws://127.0.0.1:{port}"));
    assert_eq!(report["live"]["token"], token);
    assert_clean(&id);
}

#[test]
fn an_address_other_machines_reach_is_refused_without_live_expose() {
    let id = fleet_id("live-expose");
    let r = fleet(&["run", "--fleet-id", &id, "--no-record", "--live", "0.0.0.0:0", "--robots", "2"], WATCHDOG);
    assert_ne!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stderr.contains("--live 0.0.0.0:0") && r.stderr.contains("--live-expose"), "{}", r.stderr);
    assert!(r.stdout.is_empty(), "nothing ran: {}", r.stdout);
    // A bad origin is named.
    let r = fleet(&["run", "--fleet-id", &id, "--live", "0", "--live-origin", "evil.example.com"], WATCHDOG);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("'evil.example.com' is not an origin"), "{}", r.stderr);
    assert_clean(&id);
}
