//! The live view (`fleet run --live`): the monitor serves the running fleet
//! over the Foxglove WebSocket protocol, through the Foxglove SDK's server,
//! so that the Foxglove app (or any client of the protocol) watches it and
//! steers it.
//!
//! **Channels**: those of the recording, with its encodings and schemas:
//! `/scene/static`, `/scene/attractors`, `/scene`, the trail's levels
//! `/scene/trail/1`, ..., `/tf`, `/world`, `/events`, `/faults`, `/radio`
//! and `/latency`. Events and faults come as they happen (a recording writes
//! them with their step; a paused run shows its pause at once). The world is shown
//! in frames, at most [`FRAMES_PER_SECOND`] a second, each the latest world
//! state the monitor has (so a lockstep fleet stepping thousands of times a
//! second is shown as it is now, and a real-time fleet at 30 Hz or less
//! frame by frame); a frame's `/radio` and `/latency` are its step's. The
//! server broadcasts each frame's simulation time, so Foxglove's timeline
//! follows the run. The SDK's server keeps no message for a client that
//! comes later (nothing is latched), so a client that subscribes to the
//! fixed scene, the free attractors, the frame or a trail level gets them
//! again at once: the last message of each, so that it sees the robots'
//! whole trails so far.
//!
//! **Services** (Foxglove's Service Call panel calls them, JSON in and
//! out): `kill` and `restart` (`{"robot": N}`), `set_drop_rate`
//! (`{"rate": R}`, 0-1), `set_comm_range` (`{"range": FT}`), `pause`,
//! `resume` and `stop` (`{}`). A handler checks the request against what
//! the monitor last saw (a kill of a robot that is down, or a restart of one
//! that is up, is refused with the reason) and hands it to the monitor's
//! loop, which sends it to the arena on the fleet's control service. The
//! arena applies it at the next step boundary and announces it on
//! `/events`; a kill is carried out, recorded and replayed as a planned one.
//! The answer says what was asked; `/events` says when it happened.
//!
//! **Who may**: every service steers the run, so each request carries the
//! view's token (`"token": "…"`, 32 hex digits drawn from the system's
//! random source when the view starts, printed with its address); one
//! without it, or with another, is refused and changes nothing. Watching
//! needs no token. The address the user names is served by [`gate`], which
//! refuses a browser page of a foreign `Origin` before the SDK sees it.
//! The token is a request field, not a part of the URL, because the SDK's
//! server shows its handlers neither the URL nor the headers of the
//! connection a request came on: only a field reaches the code that decides.
//!
//! Nothing here waits for a client: a slow or absent client loses frames
//! (the SDK's backlog drops the oldest), never holds the monitor, and the
//! monitor never holds a fleet it only watches.

pub mod gate;

use crate::recorder::{DEFS, Frames, Sent, TOPICS, TRAIL_DEF, TRAIL_TOPICS, Tap, Topic};
use anyhow::{Context as _, Result, anyhow};
use fleet_core::config::FaultPlan;
use fleet_core::wire::{Control, ControlKind, EventKind, FleetEvent, WorldState};
use foxglove::websocket::service::{Request, Service, ServiceSchema};
use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use serde::Deserialize;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Most frames a second the live view shows (chosen: smooth to the eye,
/// and what the Foxglove app draws; a faster fleet is shown as it is now).
pub const FRAMES_PER_SECOND: u32 = 30;

/// The topics served live, in [`TOPICS`]' order.
const LIVE_TOPICS: [Topic; 9] = [
    Topic::World,
    Topic::StaticScene,
    Topic::SceneAttractors,
    Topic::Scene,
    Topic::Events,
    Topic::Radio,
    Topic::Latency,
    Topic::Faults,
    Topic::Tf,
];

/// No frame step yet ([`Shared::frame_step`]).
const NO_FRAME: u32 = u32::MAX;

/// The live channels, by topic.
struct Channels {
    by_topic: Vec<Option<Arc<RawChannel>>>,
    /// The trail's levels 1 and up (index level - 1).
    trails: Vec<Arc<RawChannel>>,
    period_ns: u64,
}

impl Channels {
    fn open(ctx: &Arc<Context>, period_ns: u64, trail_topics: usize) -> Result<Channels> {
        let open = |topic: &str, def: crate::recorder::Def| {
            ChannelBuilder::new(topic)
                .context(ctx)
                .message_encoding(def.message_encoding())
                .schema(Schema::new(def.schema_name(), def.schema_encoding(), def.schema_data()))
                .build_raw()
                .with_context(|| format!("cannot open the live channel {topic}"))
        };
        let mut by_topic = vec![None; TOPICS.len()];
        for t in LIVE_TOPICS {
            by_topic[t as usize] = Some(open(TOPICS[t as usize], DEFS[t as usize])?);
        }
        let trails = TRAIL_TOPICS[..trail_topics.min(TRAIL_TOPICS.len())]
            .iter()
            .map(|topic| open(topic, TRAIL_DEF))
            .collect::<Result<_>>()?;
        Ok(Channels { by_topic, trails, period_ns })
    }

    /// Send `data` on `topic`'s channel, logged at `step`'s simulation time.
    fn log(&self, topic: Topic, step: u32, data: &[u8]) {
        if let Some(Some(ch)) = self.by_topic.get(topic as usize) {
            ch.log_with_meta(data, PartialMetadata { log_time: Some(step as u64 * self.period_ns) });
        }
    }

    /// Send `data` on trail level `level`'s channel (1 and up), logged at `step`'s time.
    fn log_trail(&self, level: usize, step: u32, data: &[u8]) {
        if let Some(ch) = level.checked_sub(1).and_then(|k| self.trails.get(k)) {
            ch.log_with_meta(data, PartialMetadata { log_time: Some(step as u64 * self.period_ns) });
        }
    }
}

/// What the service handlers check requests against, kept by the loop.
struct Seen {
    /// Per robot: down in the last world state seen.
    down: Vec<bool>,
    /// Per robot: down, and coming back by itself (its restarted agent is on its way).
    returning: Vec<bool>,
    /// The run's end was seen.
    over: bool,
}

/// What the loop, the tap and the server's threads share.
struct Shared {
    channels: Channels,
    /// The step of the frame being shown: its radio and latency go live.
    frame_step: AtomicU32,
    /// A client subscribed to the fixed scene or the free attractors:
    /// send them again.
    resend: AtomicBool,
    seen: Mutex<Seen>,
    /// What every service request must carry.
    token: String,
}

/// The recording's messages the live view shows as they are written: the
/// radio and latency of the frame's step.
struct LiveTap(Arc<Shared>);

impl Tap for LiveTap {
    fn message(&mut self, topic: Topic, log_step: u32, data: &[u8]) {
        let frame = self.0.frame_step.load(Ordering::Relaxed);
        match topic {
            Topic::Radio | Topic::Latency if log_step == frame => self.0.channels.log(topic, log_step, data),
            _ => {}
        }
    }
}

/// Sends the fixed scene, the free attractors, the frame and the trail's
/// levels again when a client subscribes to one of them.
struct Listener(Arc<Shared>);

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        let t = channel.topic();
        if matches!(t, "/scene/static" | "/scene/attractors" | "/tf") || t.starts_with("/scene/trail/") {
            self.0.resend.store(true, Ordering::Relaxed);
        }
    }
}

/// The live view of one fleet, served while the monitor runs.
pub struct Live {
    shared: Arc<Shared>,
    server: WebSocketServerHandle,
    /// The channels' and the server's context: the server holds it weakly.
    _context: Arc<Context>,
    /// The server's runtime, one thread (the fleet's cores are the fleet's).
    _runtime: tokio::runtime::Runtime,
    requests: mpsc::Receiver<Control>,
    frames: Frames,
    last_frame: Option<Instant>,
    /// The last world state seen (allocated once), and whether it is yet
    /// to be shown.
    latest: Box<WorldState>,
    pending: bool,
    static_scene: Vec<u8>,
    /// The arena's frame (`/tf`).
    frame_transform: Vec<u8>,
    /// The free attractors as last sent.
    attractors: Vec<u8>,
    plan: FaultPlan,
    /// Where the gate serves (the port chosen, for port 0).
    addr: SocketAddr,
}

impl Live {
    /// Serve fleet `fleet` (of `setup`, on `scenario`'s world) at `addr`,
    /// to whom `access` lets in: bound before this returns, or an error
    /// naming the address.
    pub fn serve(
        addr: SocketAddr,
        access: gate::Access,
        fleet: &str,
        setup: &fleet_core::config::Setup,
        scenario: &fleet_arena::scenario::Scenario,
    ) -> Result<Live> {
        if let Some(why) = gate::refuse_address(addr, access.expose) {
            return Err(anyhow!(why));
        }
        let door = std::net::TcpListener::bind(addr)
            .and_then(|l| l.set_nonblocking(true).map(|()| l))
            .with_context(|| format!("cannot serve the live view on {addr}"))?;
        let addr = door.local_addr().with_context(|| format!("cannot serve the live view on {addr}"))?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("live-view")
            .enable_all()
            .build()
            .context("cannot start the live view's runtime")?;
        let ctx = Context::new();
        let n = setup.config.robots;
        let shared = Arc::new(Shared {
            channels: Channels::open(
                &ctx,
                crate::recorder::period_ns(setup),
                crate::recorder::topics_for(setup.config.max_steps),
            )?,
            frame_step: AtomicU32::new(NO_FRAME),
            resend: AtomicBool::new(false),
            seen: Mutex::new(Seen { down: vec![false; n], returning: vec![false; n], over: false }),
            token: new_token()?,
        });
        let (tx, requests) = mpsc::channel();
        let server = WebSocketServer::new()
            .name(format!("fleet {fleet}"))
            .bind("127.0.0.1", 0)
            .context(&ctx)
            .tokio_runtime(runtime.handle())
            .capabilities([Capability::Time, Capability::Services])
            .supported_encodings(["json"])
            .services(services(&shared, n, &tx))
            .listener(Arc::new(Listener(shared.clone())))
            .start_blocking()
            .map_err(|e| anyhow!("cannot start the live view's server on 127.0.0.1: {e}"))?;
        let inner = SocketAddr::from(([127, 0, 0, 1], server.port()));
        let door = {
            let _in_runtime = runtime.enter();
            tokio::net::TcpListener::from_std(door).with_context(|| format!("cannot serve the live view on {addr}"))?
        };
        runtime.spawn(gate::serve(door, inner, Arc::new(access)));
        let static_scene = Frames::static_scene(setup, scenario);
        shared.channels.log(Topic::StaticScene, 0, &static_scene);
        let frame_transform = Frames::frame_transform(setup);
        shared.channels.log(Topic::Tf, 0, &frame_transform);
        Ok(Live {
            shared,
            server,
            _context: ctx,
            _runtime: runtime,
            requests,
            frames: Frames::new(setup),
            last_frame: None,
            latest: Box::new(WorldState::EMPTY),
            pending: false,
            static_scene,
            frame_transform,
            attractors: Vec::new(),
            plan: setup.config.faults.clone(),
            addr,
        })
    }

    /// The address the view is served at (the port chosen, for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// What every service request must carry as `"token"`.
    pub fn token(&self) -> &str {
        &self.shared.token
    }

    /// The tap that shows the recording's events, radio and latency live.
    pub fn tap(&self) -> Box<dyn Tap> {
        Box::new(LiveTap(self.shared.clone()))
    }

    /// Before a round's world states are recorded: if a frame is due, the
    /// last of them is its step (its radio and latency go live as they are
    /// written).
    pub fn pick(&mut self, worlds: &[WorldState], now: Instant) {
        let Some(last) = worlds.last() else { return };
        *self.latest = *last;
        self.pending = true;
        if self.due(now) {
            self.shared.frame_step.store(last.step, Ordering::Relaxed);
        }
    }

    fn due(&self, now: Instant) -> bool {
        let interval = Duration::from_secs(1) / FRAMES_PER_SECOND;
        self.last_frame.is_none_or(|t| now.duration_since(t) >= interval)
    }

    /// An event of the fleet: shown at once, and what the services check
    /// requests against.
    pub fn event(&mut self, ev: &FleetEvent) {
        self.shared.channels.log(Topic::Events, ev.step, self.frames.event(ev));
        if let Some(f) = fleet_core::fault::Fault::of(ev) {
            // As recorded: the value the arena published, typed.
            self.shared.channels.log(Topic::Faults, f.step(), serde_json::to_string(&f).unwrap_or_default().as_bytes());
        }
        let mut seen = self.shared.seen.lock().unwrap_or_else(|p| p.into_inner());
        let i = ev.robot as usize;
        match EventKind::from_u8(ev.kind) {
            Some(EventKind::KillRequest) if i < seen.down.len() => {
                (seen.down[i], seen.returning[i]) = (true, self.plan.restarts(i, ev.step))
            }
            Some(EventKind::RobotFailed) if i < seen.down.len() => {
                seen.down[i] = true;
                seen.returning[i] |= self.plan.restart;
            }
            Some(EventKind::RobotRejoined) if i < seen.down.len() => (seen.down[i], seen.returning[i]) = (false, false),
            Some(EventKind::RestartRequest) if i < seen.down.len() => seen.returning[i] = true,
            Some(EventKind::Finished | EventKind::Stopped) => seen.over = true,
            _ => {}
        }
    }

    /// After a round: show a frame if one is due (or the run is over, so
    /// that the last frame is its end), and send again what a new client
    /// asked for.
    pub fn show(&mut self, now: Instant, ended: bool) {
        let ch = &self.shared.channels;
        if self.shared.resend.swap(false, Ordering::Relaxed) {
            ch.log(Topic::StaticScene, 0, &self.static_scene);
            ch.log(Topic::Tf, 0, &self.frame_transform);
            if !self.attractors.is_empty() {
                ch.log(Topic::SceneAttractors, 0, &self.attractors);
            }
            for (level, step, data) in self.frames.trail_last() {
                ch.log_trail(level, step, data);
            }
        }
        if !(self.due(now) || ended) {
            return;
        }
        if !std::mem::take(&mut self.pending) {
            return;
        }
        let s = &*self.latest;
        self.last_frame = Some(now);
        let attractors = &mut self.attractors;
        self.frames.frame(s, |sent, data| match sent {
            Sent::Topic(topic) => {
                if topic == Topic::SceneAttractors {
                    attractors.clear();
                    attractors.extend_from_slice(data);
                }
                ch.log(topic, s.step, data);
            }
            Sent::Trail(level) => ch.log_trail(level, s.step, data),
        });
        self.server.broadcast_time(self.frames.time_ns(s.step));
        let mut seen = self.shared.seen.lock().unwrap_or_else(|p| p.into_inner());
        for (i, r) in s.robots[..(s.n_robots as usize).min(seen.down.len())].iter().enumerate() {
            seen.down[i] = r.failed == 1;
        }
    }

    /// The requests the services accepted since the last call, in order.
    pub fn requests(&self) -> impl Iterator<Item = Control> + '_ {
        self.requests.try_iter()
    }
}

/// 16 bytes of the system's random source, in hex.
fn new_token() -> Result<String> {
    use std::io::Read as _;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("cannot draw the live view's token from /dev/urandom")?;
    const HEX: &[u8; 16] = b"0123456789abcdef";
    Ok(bytes.iter().flat_map(|b| [HEX[(b >> 4) as usize] as char, HEX[(b & 15) as usize] as char]).collect())
}

/// Whether `given` is `token`, compared in a time that does not depend on
/// where they differ.
fn token_matches(given: &str, token: &str) -> bool {
    given.len() == token.len() && given.bytes().zip(token.bytes()).fold(0u8, |acc, (a, b)| acc | (a ^ b)) == 0
}

/// A request body: `{"robot": N}`, `{"rate": R}`, `{"range": FT}` or `{}`,
/// each with `"token"`.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Body {
    token: Option<String>,
    robot: Option<i64>,
    rate: Option<f64>,
    range: Option<f64>,
}

/// What a service takes: its name, what it does, the field it needs.
struct Spec {
    name: &'static str,
    kind: ControlKind,
    field: Option<&'static str>,
    doc: &'static str,
}

static SPECS: [Spec; 7] = [
    Spec { name: "kill", kind: ControlKind::Kill, field: Some("robot"), doc: "kill robot N's agent (SIGKILL)" },
    Spec { name: "restart", kind: ControlKind::Restart, field: Some("robot"), doc: "start robot N's next agent" },
    Spec { name: "set_drop_rate", kind: ControlKind::SetDropRate, field: Some("rate"), doc: "drop rate, 0-1" },
    Spec { name: "set_comm_range", kind: ControlKind::SetRange, field: Some("range"), doc: "radio range, ft" },
    Spec { name: "pause", kind: ControlKind::Pause, field: None, doc: "step no further" },
    Spec { name: "resume", kind: ControlKind::Resume, field: None, doc: "step on" },
    Spec { name: "stop", kind: ControlKind::Stop, field: None, doc: "stop the run" },
];

/// The JSON Schema of a service's request.
fn request_schema(spec: &Spec) -> Schema {
    let props = match spec.field {
        Some("robot") => r#""robot":{"type":"integer","minimum":0,"description":"the robot's index"}"#,
        Some("rate") => r#""rate":{"type":"number","minimum":0,"maximum":1,"description":"the drop rate"}"#,
        Some(_) => r#""range":{"type":"number","minimum":0,"description":"the radio's range, in feet"}"#,
        None => "",
    };
    const TOKEN: &str = r#""token":{"type":"string","description":"the live view's token, as fleet run printed it"}"#;
    let props = if props.is_empty() { TOKEN.to_string() } else { format!("{TOKEN},{props}") };
    let required = spec.field.map_or(String::new(), |f| format!(r#","{f}""#));
    let text = format!(
        r#"{{"title":"fleet.{}","description":"{}","type":"object","properties":{{{props}}},"required":["token"{required}]}}"#,
        spec.name, spec.doc
    );
    Schema::new(format!("fleet.{}", spec.name), "jsonschema", text.into_bytes())
}

/// The services of the live view, each handing accepted requests to `tx`.
fn services(shared: &Arc<Shared>, robots: usize, tx: &mpsc::Sender<Control>) -> Vec<Service> {
    const RESPONSE: &str = r#"{"title":"fleet.Accepted","type":"object","properties":{"accepted":{"type":"string"}}}"#;
    SPECS
        .iter()
        .map(|spec| {
            let schema = ServiceSchema::new(format!("fleet.{}", spec.name))
                .with_request("json", request_schema(spec))
                .with_response("json", Schema::new("fleet.Accepted", "jsonschema", RESPONSE.as_bytes()));
            let (shared, tx, spec) = (shared.clone(), tx.clone(), spec);
            Service::builder(spec.name, schema).handler_fn(move |req: Request| {
                let (control, what) = accept(spec, req.payload(), robots, &shared)?;
                tx.send(control).map_err(|_| "the monitor is closing".to_string())?;
                let answer = serde_json::json!({ "accepted": format!("{what}, at the next step boundary") });
                Ok::<Vec<u8>, String>(answer.to_string().into_bytes())
            })
        })
        .collect()
}

/// Check a request of service `spec` against what was seen: the control
/// for the arena and what it asks, or why it is refused.
fn accept(spec: &Spec, payload: &[u8], robots: usize, shared: &Shared) -> Result<(Control, String), String> {
    let body: Body = if payload.iter().all(u8::is_ascii_whitespace) {
        Body::default()
    } else {
        serde_json::from_slice(payload).map_err(|e| format!("{}: the request is not valid: {e}", spec.name))?
    };
    if !body.token.as_deref().is_some_and(|t| token_matches(t, &shared.token)) {
        let why = if body.token.is_some() { "carries a wrong token" } else { "has no token" };
        return Err(format!(
            "{}: the request {why}; each request to the live view's services carries {{\"token\": \"…\"}}, \
             as fleet run printed it",
            spec.name
        ));
    }
    let seen = shared.seen.lock().unwrap_or_else(|p| p.into_inner());
    if seen.over {
        return Err("the run is over".into());
    }
    let mut control = Control { robot: 0, step: 0, value: 0.0, kind: spec.kind as u8, _pad: [0; 3] };
    let what = match spec.field {
        Some("robot") => {
            let r = body.robot.ok_or_else(|| format!("{} needs {{\"robot\": N}}", spec.name))?;
            if !(0..robots as i64).contains(&r) {
                return Err(format!("robot {r} is not one of the fleet's robots 0..{robots}"));
            }
            let i = r as usize;
            match spec.kind {
                ControlKind::Kill if seen.down[i] => return Err(format!("robot {i} is down already")),
                ControlKind::Restart if !seen.down[i] => return Err(format!("robot {i} is up: kill it first")),
                ControlKind::Restart if seen.returning[i] => {
                    return Err(format!("robot {i} is coming back by itself (its restarted agent is on its way)"));
                }
                _ => {}
            }
            control.robot = i as u32;
            format!("{} robot {i}", spec.name)
        }
        Some("rate") => {
            let rate = body.rate.ok_or("set_drop_rate needs {\"rate\": R}")?;
            if !(0.0..=1.0).contains(&rate) {
                return Err(format!("drop rate {rate} is outside 0..=1"));
            }
            control.value = rate as f32;
            format!("drop rate {}", control.value)
        }
        Some(_) => {
            let range = body.range.ok_or("set_comm_range needs {\"range\": FT}")?;
            if !(range.is_finite() && range >= 0.0) || range > f32::MAX as f64 {
                return Err(format!("communication range {range} ft must be a non-negative number of feet"));
            }
            control.value = range as f32;
            format!("radio range {} ft", control.value)
        }
        None => spec.name.to_string(),
    };
    Ok((control, what))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared(n: usize) -> Shared {
        Shared {
            channels: Channels { by_topic: Vec::new(), trails: Vec::new(), period_ns: 100_000_000 },
            frame_step: AtomicU32::new(NO_FRAME),
            resend: AtomicBool::new(false),
            seen: Mutex::new(Seen { down: vec![false; n], returning: vec![false; n], over: false }),
            token: TOKEN.to_string(),
        }
    }

    const TOKEN: &str = "0123456789abcdef0123456789abcdef";

    /// `body` with the token added as its first field.
    fn signed(body: &str) -> String {
        match body.trim() {
            "" | "{}" => format!(r#"{{"token":"{TOKEN}"}}"#),
            b => b.replacen('{', &format!(r#"{{"token":"{TOKEN}","#), 1),
        }
    }

    fn spec(name: &str) -> &'static Spec {
        SPECS.iter().find(|s| s.name == name).unwrap()
    }

    #[test]
    fn requests_are_checked_against_what_was_seen() {
        let s = shared(3);
        let ok = |name, body: &str| accept(spec(name), signed(body).as_bytes(), 3, &s);
        let (c, what) = ok("kill", r#"{"robot": 2}"#).unwrap();
        assert_eq!((c.kind, c.robot, what.as_str()), (ControlKind::Kill as u8, 2, "kill robot 2"));
        assert_eq!(ok("kill", r#"{"robot": 3}"#).unwrap_err(), "robot 3 is not one of the fleet's robots 0..3");
        assert_eq!(ok("kill", r#"{"robot": -1}"#).unwrap_err(), "robot -1 is not one of the fleet's robots 0..3");
        assert_eq!(ok("kill", "{}").unwrap_err(), "kill needs {\"robot\": N}");
        assert!(ok("kill", r#"{"robbot": 1}"#).unwrap_err().starts_with("kill: the request is not valid"));
        assert_eq!(ok("restart", r#"{"robot": 1}"#).unwrap_err(), "robot 1 is up: kill it first");
        s.seen.lock().unwrap().down[1] = true;
        assert_eq!(ok("kill", r#"{"robot": 1}"#).unwrap_err(), "robot 1 is down already");
        assert_eq!(ok("restart", r#"{"robot": 1}"#).unwrap().1, "restart robot 1");
        s.seen.lock().unwrap().returning[1] = true;
        assert!(ok("restart", r#"{"robot": 1}"#).unwrap_err().contains("coming back by itself"));
        let (c, what) = ok("set_drop_rate", r#"{"rate": 0.3}"#).unwrap();
        assert_eq!((c.value, what.as_str()), (0.3, "drop rate 0.3"));
        assert_eq!(ok("set_drop_rate", r#"{"rate": 1.5}"#).unwrap_err(), "drop rate 1.5 is outside 0..=1");
        assert_eq!(ok("set_comm_range", r#"{"range": 12}"#).unwrap().1, "radio range 12 ft");
        assert!(ok("set_comm_range", r#"{"range": -2}"#).unwrap_err().contains("non-negative"));
        assert!(ok("set_comm_range", r#"{"range": 1e300}"#).is_err());
        for name in ["pause", "resume", "stop"] {
            assert_eq!(ok(name, "{}").unwrap().1, name);
        }
        s.seen.lock().unwrap().over = true;
        assert_eq!(ok("pause", "{}").unwrap_err(), "the run is over");
    }

    #[test]
    fn every_service_wants_the_token() {
        let s = shared(3);
        for spec in &SPECS {
            let body = match spec.field {
                Some("robot") => r#"{"robot": 0"#,
                Some("rate") => r#"{"rate": 0.5"#,
                Some(_) => r#"{"range": 10"#,
                None => "{",
            };
            let close = |extra: &str| {
                let sep = if body == "{" || extra.is_empty() { "" } else { "," };
                format!("{body}{sep}{extra}}}")
            };
            let none = accept(spec, close("").as_bytes(), 3, &s).unwrap_err();
            assert!(none.contains("has no token"), "{}: {none}", spec.name);
            let wrong = close(r#""token": "0123456789abcdef0123456789abcdee""#);
            let e = accept(spec, wrong.as_bytes(), 3, &s).unwrap_err();
            assert!(e.contains("wrong token") && !e.contains(TOKEN), "{}: {e}", spec.name);
            assert!(accept(spec, b"", 3, &s).unwrap_err().contains("has no token"));
            let right = close(&format!(r#""token": "{TOKEN}""#));
            // Past the token, a request is checked as before (a restart of a robot that is up is refused).
            let past = accept(spec, right.as_bytes(), 3, &s);
            assert!(past.as_ref().map_or_else(|e| !e.contains("token"), |_| true), "{}: {past:?}", spec.name);
        }
        assert!(!token_matches("", TOKEN) && !token_matches(&TOKEN[1..], TOKEN) && token_matches(TOKEN, TOKEN));
        let (a, b) = (new_token().unwrap(), new_token().unwrap());
        assert!(
            a.len() == 32 && a.bytes().all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()) && a != b,
            "{a} {b}"
        );
    }

    #[test]
    fn every_request_schema_is_json() {
        for spec in &SPECS {
            let schema = request_schema(spec);
            let v: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(v["type"], "object", "{}", spec.name);
            assert_eq!(v["required"][0], "token");
            assert!(v["properties"]["token"].is_object());
            if let Some(field) = spec.field {
                assert_eq!(v["required"][1], field);
                assert!(v["properties"][field].is_object());
            }
        }
    }
}
