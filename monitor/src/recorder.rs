//! Writing the channels of a recording into MCAP: chunked, compressed,
//! indexed, with a summary, statistics and a schema for every channel.
//!
//! [`Recorder`] knows the channels and how each message is encoded (JSON,
//! from typed structs, into one reused buffer: the messages of every step
//! through [`crate::json`], which writes exactly what serde_json would, the
//! run's setup and result through serde_json); what to record when is
//! [`crate::recording::Recording`]'s business. Log time is simulation time:
//! step times the step period.

use crate::json::{self, json_object};
use crate::schema::{COMMAND, LATENCY, LOG, PERCEPTION, RADIO, RUN, SCENE_UPDATE, SchemaDef, WORLD};
use fleet_arena::scenario::Scenario;
use fleet_core::config::Setup;
use fleet_core::wire::{Command, FleetEvent, Perception, RadioMsg, RobotState, StepLatency, WorldState};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{Seek, Write};

/// Chunk compression of a recording.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    Zstd,
    Lz4,
    None,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Compression, String> {
        match s {
            "zstd" => Ok(Compression::Zstd),
            "lz4" => Ok(Compression::Lz4),
            "none" => Ok(Compression::None),
            _ => Err(format!("compression '{s}' is not zstd, lz4 or none")),
        }
    }
}

impl std::fmt::Display for Compression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Compression::Zstd => "zstd",
            Compression::Lz4 => "lz4",
            Compression::None => "none",
        })
    }
}

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write the recording: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("cannot encode a message: {0}")]
    Json(#[from] serde_json::Error),
}

/// A recording's channels, in registration order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Topic {
    Run = 0,
    World = 1,
    StaticScene = 2,
    SceneAttractors = 3,
    Scene = 4,
    Events = 5,
    Perception = 6,
    Commands = 7,
    Radio = 8,
    Latency = 9,
}

const N_TOPICS: usize = 10;

/// The channels of a recording, in registration order. The scene comes in
/// three topics: its fixed part (obstacles, home base, border), written
/// once; the attractors lying free, written when they change; and, written
/// every step, the robots, the attractors being carried or consumed (they
/// move or shrink every step) and the step's trail segments. A player that seeks shows the
/// last message of each topic, so all three stay in view wherever one seeks.
pub const TOPICS: [&str; N_TOPICS] = [
    "/run",
    "/world",
    "/scene/static",
    "/scene/attractors",
    "/scene",
    "/events",
    "/perception",
    "/commands",
    "/radio",
    "/latency",
];
const DEFS: [&SchemaDef; N_TOPICS] =
    [&RUN, &WORLD, &SCENE_UPDATE, &SCENE_UPDATE, &SCENE_UPDATE, &LOG, &PERCEPTION, &COMMAND, &RADIO, &LATENCY];

/// Scene coordinates and sizes are drawn to a hundredth of a foot (the
/// exact values are in `/world`): shorter to write, to compress and to read.
fn r2(v: f32) -> f32 {
    (v * 100.0).round() / 100.0
}

/// Steps a trail segment stays in the scene (Foxglove removes it after its
/// lifetime): long enough to see where a robot came from, short enough to
/// keep the scene readable.
pub const TRAIL_STEPS: u64 = 100;
/// zstd worker threads: none; the recorder compresses on its own thread
/// (the machine's cores belong to the fleet, and a worker would cost a copy
/// and a hand-off per chunk segment).
const COMPRESSION_THREADS: u32 = 0;
/// zstd level: 1, the fastest; recordings are JSON and compress well anyway.
const ZSTD_LEVEL: u32 = 1;
/// Chunk size before compression.
pub(crate) const CHUNK_SIZE: u64 = 1 << 20;

// The message shapes: well-known Foxglove types (a subset of their fields)
// and fleet's own.

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Time {
    sec: u64,
    nsec: u32,
}
json_object!(Time { sec, nsec });

impl Time {
    fn ns(ns: u64) -> Time {
        Time { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
    }
}

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Vec3 {
    x: f32,
    y: f32,
    z: f32,
}
json_object!(Vec3 { x, y, z });

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Quat {
    x: f32,
    y: f32,
    z: f32,
    w: f32,
}
json_object!(Quat { x, y, z, w });

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Pose {
    position: Vec3,
    orientation: Quat,
}
json_object!(Pose { position, orientation });

fn at(x: f32, y: f32, z: f32) -> Pose {
    Pose { position: Vec3 { x, y, z }, orientation: Quat { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } }
}

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Color {
    r: f32,
    g: f32,
    b: f32,
    a: f32,
}
json_object!(Color { r, g, b, a });

const fn rgb(r: f32, g: f32, b: f32) -> Color {
    Color { r, g, b, a: 1.0 }
}

/// The colour of a robot in each state, in the scene and in plots.
pub fn state_rgb(state: RobotState) -> [f32; 3] {
    match state {
        RobotState::Wander => [0.55, 0.55, 0.55],
        RobotState::Acquire => [0.95, 0.55, 0.1],
        RobotState::Follow | RobotState::SeekGoal => [0.9, 0.8, 0.1],
        RobotState::Deliver => [0.2, 0.45, 0.95],
        RobotState::Consume => [0.8, 0.2, 0.75],
        RobotState::Graze => [0.2, 0.7, 0.3],
        RobotState::Failed => [0.9, 0.1, 0.1],
    }
}

fn color(state: RobotState) -> Color {
    let [r, g, b] = state_rgb(state);
    rgb(r, g, b)
}

#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(test, derive(Serialize))]
struct Sphere {
    pose: Pose,
    size: Vec3,
    color: Color,
}
json_object!(Sphere { pose, size, color });

#[cfg_attr(test, derive(Serialize))]
struct Cylinder {
    pose: Pose,
    size: Vec3,
    bottom_scale: f32,
    top_scale: f32,
    color: Color,
}
json_object!(Cylinder { pose, size, bottom_scale, top_scale, color });

#[cfg_attr(test, derive(Serialize))]
struct Line<'a> {
    /// 0 line strip, 1 line loop, 2 line list.
    #[cfg_attr(test, serde(rename = "type"))]
    kind: u8,
    pose: Pose,
    thickness: f32,
    scale_invariant: bool,
    points: &'a [Vec3],
    color: Color,
    colors: &'a [Color],
    indices: [u32; 0],
}
json_object!(Line<'a> { kind as "type", pose, thickness, scale_invariant, points, color, colors, indices });

#[cfg_attr(test, derive(Serialize))]
struct Entity<'a> {
    timestamp: Time,
    frame_id: &'static str,
    id: &'a str,
    lifetime: Time,
    frame_locked: bool,
    metadata: [u8; 0],
    arrows: [u8; 0],
    cubes: [u8; 0],
    spheres: &'a [Sphere],
    cylinders: &'a [Cylinder],
    lines: &'a [Line<'a>],
    triangles: [u8; 0],
    texts: [u8; 0],
    models: [u8; 0],
}
json_object!(Entity<'a> { timestamp, frame_id, id, lifetime, frame_locked, metadata, arrows, cubes, spheres, cylinders, lines, triangles, texts, models });

impl<'a> Entity<'a> {
    fn new(id: &'a str, ts: u64) -> Entity<'a> {
        Entity {
            timestamp: Time::ns(ts),
            frame_id: "arena",
            id,
            lifetime: Time::ns(0),
            frame_locked: false,
            metadata: [],
            arrows: [],
            cubes: [],
            spheres: &[],
            cylinders: &[],
            lines: &[],
            triangles: [],
            texts: [],
            models: [],
        }
    }
}

#[cfg_attr(test, derive(Serialize))]
struct SceneUpdate<'a> {
    deletions: [u8; 0],
    entities: &'a [Entity<'a>],
}
json_object!(SceneUpdate<'a> { deletions, entities });

#[cfg_attr(test, derive(Serialize))]
struct Log<'a> {
    timestamp: Time,
    level: u8,
    message: &'a str,
    name: &'a str,
    file: &'static str,
    line: u32,
}
json_object!(Log<'a> { timestamp, level, message, name, file, line });

#[cfg_attr(test, derive(Serialize))]
struct RobotRecord {
    id: usize,
    x: f32,
    y: f32,
    heading: f32,
    state: &'static str,
    failed: bool,
    attached: i32,
}
json_object!(RobotRecord { id, x, y, heading, state, failed, attached });

#[cfg_attr(test, derive(Serialize))]
struct AttractorRecord {
    id: usize,
    x: f32,
    y: f32,
    mass: f32,
    active: bool,
    carriers: u32,
}
json_object!(AttractorRecord { id, x, y, mass, active, carriers });

#[cfg_attr(test, derive(Serialize))]
struct WorldRecord<'a> {
    step: u32,
    digest: &'a str,
    completed: bool,
    removed: u32,
    grazed: u32,
    grazable: u32,
    robots: &'a [RobotRecord],
    attractors: &'a [AttractorRecord],
}
json_object!(WorldRecord<'a> { step, digest, completed, removed, grazed, grazable, robots, attractors });

#[cfg_attr(test, derive(Serialize))]
struct Latency {
    published: u64,
    received: u64,
    computed: u64,
    sent: u64,
}
json_object!(Latency { published, received, computed, sent });

#[cfg_attr(test, derive(Serialize))]
struct CommandRecord {
    step: u32,
    robot: u32,
    vx: f32,
    vy: f32,
    state: &'static str,
    target: i32,
    radio: bool,
    /// Monotonic timestamps (ns) when latency profiling was on.
    #[cfg_attr(test, serde(skip_serializing_if = "Option::is_none"))]
    latency: Option<Latency>,
}
json_object!(CommandRecord { step, robot, vx, vy, state, target, radio } skip_none { latency });

#[cfg_attr(test, derive(Serialize))]
struct RobotLatencyRecord {
    robot: usize,
    perception_us: f64,
    compute_us: f64,
    command_us: f64,
    round_trip_us: f64,
}
json_object!(RobotLatencyRecord { robot, perception_us, compute_us, command_us, round_trip_us });

#[cfg_attr(test, derive(Serialize))]
struct LatencyRecord<'a> {
    step: u32,
    step_us: f64,
    /// The robots that answered in the step.
    robots: &'a [RobotLatencyRecord],
}
json_object!(LatencyRecord<'a> { step, step_us, robots });

#[cfg_attr(test, derive(Serialize))]
struct Xy {
    x: f32,
    y: f32,
}
json_object!(Xy { x, y });

#[cfg_attr(test, derive(Serialize))]
struct PerceptionRecord<'a> {
    step: u32,
    robot: u32,
    x: f32,
    y: f32,
    heading: f32,
    attached: i32,
    obstacles: u32,
    /// Ids of the attractors and robots in view (their positions are in `/world`).
    attractors: &'a [i32],
    robots: &'a [u32],
    sonar: &'a [f32],
    /// Ungrazed cells in the graze window.
    ungrazed: u32,
}
json_object!(PerceptionRecord<'a> { step, robot, x, y, heading, attached, obstacles, attractors, robots, sonar, ungrazed });

#[cfg_attr(test, derive(Serialize))]
struct RadioRecord<'a> {
    step: u32,
    /// The step its receivers read it in; null if the run ended first.
    read_step: Option<u32>,
    sender: u32,
    x: f32,
    y: f32,
    busy: bool,
    goal: Option<Xy>,
    delivered: &'a [u32],
    dropped: &'a [u32],
    out_of_range: &'a [u32],
}
json_object!(RadioRecord<'a> { step, read_step, sender, x, y, busy, goal, delivered, dropped, out_of_range });

#[derive(Serialize)]
struct RunRecord<'a, T: Serialize> {
    kind: &'static str,
    #[serde(flatten)]
    body: &'a T,
}

/// Buffers reused from message to message, so that recording a step does
/// not allocate once they have grown.
#[derive(Default)]
struct Scratch {
    json: Vec<u8>,
    latencies: Vec<RobotLatencyRecord>,
    robots: Vec<RobotRecord>,
    attractors: Vec<AttractorRecord>,
    spheres: Vec<Sphere>,
    /// Attractors lying free, and being carried or consumed.
    free: Vec<Sphere>,
    carried: Vec<Sphere>,
    points: Vec<Vec3>,
    colors: Vec<Color>,
    seen_attractors: Vec<i32>,
    seen_robots: Vec<u32>,
    text: String,
}

/// A message held back until its step is closed.
struct Held {
    topic: Topic,
    log_step: u32,
    publish_step: u32,
    data: Vec<u8>,
}

/// An MCAP recording being written.
///
/// Messages are written in log-time order: one whose step is later than the
/// last world state recorded waits until that step's world state comes
/// (a monitor that lags takes messages of several steps at once).
pub struct Recorder<W: Write + Seek> {
    w: mcap::Writer<W>,
    channel_ids: [u16; N_TOPICS],
    sequence: [u32; N_TOPICS],
    counts: [u64; N_TOPICS],
    period_ns: u64,
    /// The step of the last world state written.
    closed: Option<u32>,
    held: Vec<Held>,
    /// Buffers of written held messages, for reuse.
    spare: Vec<Vec<u8>>,
    /// Each robot's position in the last world state (trail segments start there).
    last_positions: Vec<Option<[f32; 2]>>,
    /// The free attractors as last drawn.
    last_free: Vec<Sphere>,
    /// The last scene drew carried attractors.
    carried_shown: bool,
    scratch: Scratch,
}

impl<W: Write + Seek> Recorder<W> {
    /// Start a recording of `setup` on `scenario`'s world: the channels, the
    /// setup (as metadata and as the first `/run` message) and the scene's
    /// fixed part.
    pub fn create(out: W, compression: Compression, setup: &Setup, scenario: &Scenario) -> Result<Self, RecordError> {
        let opts = mcap::WriteOptions::new()
            .compression(match compression {
                Compression::Zstd => Some(mcap::Compression::Zstd),
                Compression::Lz4 => Some(mcap::Compression::Lz4),
                Compression::None => None,
            })
            .compression_level(ZSTD_LEVEL)
            .compression_threads(COMPRESSION_THREADS)
            .chunk_size(Some(CHUNK_SIZE))
            .profile("fleet")
            .library(concat!("fleet ", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(out)?;
        // Metadata first: written later, it would close a chunk holding only
        // the schema and channel records.
        let mut meta = BTreeMap::new();
        meta.insert("setup".to_string(), serde_json::to_string(setup)?);
        w.write_metadata(&mcap::records::Metadata { name: "fleet.setup".into(), metadata: meta })?;
        let mut channel_ids = [0u16; N_TOPICS];
        for (k, def) in DEFS.iter().enumerate() {
            let schema = w.add_schema(def.name, "jsonschema", def.text.as_bytes())?;
            channel_ids[k] = w.add_channel(schema, TOPICS[k], "json", &BTreeMap::new())?;
        }
        // Through the value's shortest decimal form: 0.1 (an f32) is 0.1 s, not 0.100000001 s.
        let period = setup.params.world.step_period.value;
        let period_ns = (period.to_string().parse::<f64>().unwrap_or(period as f64) * 1e9).round() as u64;
        let mut r = Recorder {
            w,
            channel_ids,
            sequence: [0; N_TOPICS],
            counts: [0; N_TOPICS],
            period_ns,
            closed: None,
            held: Vec::new(),
            spare: Vec::new(),
            last_positions: vec![None; setup.config.robots],
            last_free: Vec::new(),
            carried_shown: false,
            scratch: Scratch::default(),
        };
        #[derive(Serialize)]
        struct SetupBody<'a> {
            setup: &'a Setup,
        }
        r.run_record(0, "setup", &SetupBody { setup })?;
        r.static_scene(setup, scenario)?;
        Ok(r)
    }

    /// Simulation time of `step`, in ns.
    pub fn time_ns(&self, step: u32) -> u64 {
        step as u64 * self.period_ns
    }

    /// Write the message in `scratch.json` now, or hold it until its step is closed.
    fn put(&mut self, topic: Topic, log_step: u32, publish_step: u32) -> Result<(), RecordError> {
        if self.closed.is_none_or(|c| log_step > c)
            && !matches!(topic, Topic::World | Topic::Scene | Topic::StaticScene | Topic::SceneAttractors)
        {
            let mut data = self.spare.pop().unwrap_or_default();
            data.clear();
            data.extend_from_slice(&self.scratch.json);
            self.held.push(Held { topic, log_step, publish_step, data });
            return Ok(());
        }
        let header = self.header(topic, log_step, publish_step);
        self.w.write_to_known_channel(&header, &self.scratch.json)?;
        Ok(())
    }

    fn header(&mut self, topic: Topic, log_step: u32, publish_step: u32) -> mcap::records::MessageHeader {
        let ch = topic as usize;
        self.sequence[ch] = self.sequence[ch].wrapping_add(1);
        self.counts[ch] += 1;
        mcap::records::MessageHeader {
            channel_id: self.channel_ids[ch],
            sequence: self.sequence[ch],
            log_time: self.time_ns(log_step),
            publish_time: self.time_ns(publish_step),
        }
    }

    /// Write the held messages of steps up to `step` (all: `None`), in the
    /// order they came.
    fn release(&mut self, step: Option<u32>) -> Result<(), RecordError> {
        if self.held.is_empty() {
            return Ok(());
        }
        let held = std::mem::take(&mut self.held);
        for h in held {
            if step.is_none_or(|s| h.log_step <= s) {
                let header = self.header(h.topic, h.log_step, h.publish_step);
                self.w.write_to_known_channel(&header, &h.data)?;
                self.spare.push(h.data);
            } else {
                self.held.push(h);
            }
        }
        Ok(())
    }

    /// A `/run` message: `{"kind": KIND, ...body}`.
    pub fn run_record<T: Serialize>(&mut self, step: u32, kind: &'static str, body: &T) -> Result<(), RecordError> {
        self.scratch.json.clear();
        serde_json::to_writer(&mut self.scratch.json, &RunRecord { kind, body })?;
        self.put(Topic::Run, step, step)
    }

    /// Obstacles, home base and the arena's border: entities that never change.
    fn static_scene(&mut self, setup: &Setup, scenario: &Scenario) -> Result<(), RecordError> {
        let cylinders: Vec<Cylinder> = scenario
            .obstacles
            .iter()
            .map(|o| Cylinder {
                pose: at(o.centre.x, o.centre.y, 0.5),
                size: Vec3 { x: 2.0 * o.radius, y: 2.0 * o.radius, z: 1.0 },
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: rgb(0.25, 0.25, 0.3),
            })
            .collect();
        let [hx, hy] = setup.params.world.home.value;
        let r = setup.params.world.home_radius.value;
        let size = setup.params.world.arena_size.value;
        let home = [Cylinder {
            pose: at(hx, hy, 0.01),
            size: Vec3 { x: 2.0 * r, y: 2.0 * r, z: 0.02 },
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: Color { r: 0.2, g: 0.8, b: 0.9, a: 0.5 },
        }];
        let border: Vec<Vec3> = [[0.0, 0.0], [size, 0.0], [size, size], [0.0, size]]
            .iter()
            .map(|p| Vec3 { x: p[0], y: p[1], z: 0.0 })
            .collect();
        let lines = [Line {
            kind: 1,
            pose: at(0.0, 0.0, 0.0),
            thickness: 0.1,
            scale_invariant: false,
            points: &border,
            color: rgb(1.0, 1.0, 1.0),
            colors: &[],
            indices: [],
        }];
        let entities = [
            Entity { cylinders: &cylinders, ..Entity::new("obstacles", 0) },
            Entity { cylinders: &home, ..Entity::new("home", 0) },
            Entity { lines: &lines, ..Entity::new("arena", 0) },
        ];
        json::encode(&mut self.scratch.json, &SceneUpdate { deletions: [], entities: &entities });
        self.put(Topic::StaticScene, 0, 0)
    }

    /// Record the world after a step: `/world`; `/scene` with the robots
    /// coloured by state, the attractors being carried or consumed, and the
    /// step's trail segments (they fade after [`TRAIL_STEPS`]); and
    /// `/scene/attractors` if those lying free changed.
    pub fn world(&mut self, s: &WorldState) -> Result<(), RecordError> {
        self.release(Some(s.step))?;
        self.closed = Some(s.step);
        let n = s.n_robots as usize;
        let na = s.n_attractors as usize;
        let sc = &mut self.scratch;
        sc.robots.clear();
        for (i, r) in s.robots[..n].iter().enumerate() {
            sc.robots.push(RobotRecord {
                id: i,
                x: r.position[0],
                y: r.position[1],
                heading: r.heading[1].atan2(r.heading[0]),
                state: RobotState::from_u8(r.state).unwrap_or(RobotState::Wander).name(),
                failed: r.failed == 1,
                attached: r.attached,
            });
        }
        sc.attractors.clear();
        for (i, a) in s.attractors[..na].iter().enumerate() {
            sc.attractors.push(AttractorRecord {
                id: i,
                x: a.position[0],
                y: a.position[1],
                mass: a.mass,
                active: a.active == 1,
                carriers: a.carriers,
            });
        }
        sc.text.clear();
        use std::fmt::Write as _;
        let _ = write!(sc.text, "{:016x}", s.digest);
        let world = WorldRecord {
            step: s.step,
            digest: &sc.text,
            completed: s.completed == 1,
            removed: s.removed,
            grazed: s.grazed,
            grazable: s.grazable,
            robots: &sc.robots,
            attractors: &sc.attractors,
        };
        json::encode(&mut sc.json, &world);
        self.put(Topic::World, s.step, s.step)?;

        let ts = self.time_ns(s.step);
        let sc = &mut self.scratch;
        sc.spheres.clear();
        sc.points.clear();
        sc.colors.clear();
        for (i, r) in s.robots[..n].iter().enumerate() {
            let state = if r.failed == 1 {
                RobotState::Failed
            } else {
                RobotState::from_u8(r.state).unwrap_or(RobotState::Wander)
            };
            sc.spheres.push(Sphere {
                pose: at(r2(r.position[0]), r2(r.position[1]), 0.5),
                size: Vec3 { x: 1.0, y: 1.0, z: 1.0 },
                color: color(state),
            });
            if let Some(p) = self.last_positions[i]
                && p != r.position
            {
                sc.points.push(Vec3 { x: r2(p[0]), y: r2(p[1]), z: 0.05 });
                sc.points.push(Vec3 { x: r2(r.position[0]), y: r2(r.position[1]), z: 0.05 });
                sc.colors.push(color(state));
                sc.colors.push(color(state));
            }
            self.last_positions[i] = Some(r.position);
        }
        // Attractors lying free change seldom and have a topic of their
        // own; those being carried or consumed move or shrink every step
        // and are drawn with the robots.
        sc.free.clear();
        sc.carried.clear();
        for a in s.attractors[..na].iter().filter(|a| a.active == 1) {
            let d = r2(0.4 + 0.15 * a.mass);
            let (list, c) = match a.carriers {
                0 => (&mut sc.free, rgb(1.0, 0.85, 0.0)),
                _ => (&mut sc.carried, rgb(1.0, 0.55, 0.0)),
            };
            list.push(Sphere {
                pose: at(r2(a.position[0]), r2(a.position[1]), 0.3),
                size: Vec3 { x: d, y: d, z: d },
                color: c,
            });
        }
        if s.step == 0 || self.last_free != sc.free {
            std::mem::swap(&mut self.last_free, &mut sc.free);
            let entities = [Entity { spheres: &self.last_free, ..Entity::new("attractors", ts) }];
            json::encode(&mut sc.json, &SceneUpdate { deletions: [], entities: &entities });
            self.put(Topic::SceneAttractors, s.step, s.step)?;
        }
        let sc = &mut self.scratch;
        sc.text.clear();
        let _ = write!(sc.text, "trail-{}", s.step);
        let trail = [Line {
            kind: 2,
            pose: at(0.0, 0.0, 0.0),
            thickness: 0.15,
            scale_invariant: false,
            points: &sc.points,
            color: rgb(0.55, 0.55, 0.55),
            colors: &sc.colors,
            indices: [],
        }];
        let robots = Entity { spheres: &sc.spheres, ..Entity::new("robots", ts) };
        // Written while any is carried, and once more, empty, to clear the last.
        let carried = (!sc.carried.is_empty() || self.carried_shown)
            .then(|| Entity { spheres: &sc.carried, ..Entity::new("carried", ts) });
        self.carried_shown = !sc.carried.is_empty();
        let trail = (!sc.points.is_empty()).then(|| Entity {
            lines: &trail,
            lifetime: Time::ns(TRAIL_STEPS * self.period_ns),
            ..Entity::new(&sc.text, ts)
        });
        // At most three, in an array: no allocation per step.
        let mut entities = [robots, Entity::new("", 0), Entity::new("", 0)];
        let mut k = 1;
        for e in [carried, trail].into_iter().flatten() {
            entities[k] = e;
            k += 1;
        }
        json::encode(&mut sc.json, &SceneUpdate { deletions: [], entities: &entities[..k] });
        self.put(Topic::Scene, s.step, s.step)
    }

    /// Record what one robot perceived in a step.
    pub fn perception(&mut self, p: &Perception) -> Result<(), RecordError> {
        let sc = &mut self.scratch;
        sc.seen_attractors.clear();
        sc.seen_attractors.extend(p.attractors().iter().map(|a| a.id));
        sc.seen_robots.clear();
        sc.seen_robots.extend(p.robots().iter().map(|r| r.id));
        let rows = (p.n_graze_rows as usize).min(p.graze.len());
        let ungrazed = p.graze[..rows].iter().map(|r| r[0].count_ones() + r[1].count_ones()).sum();
        let rec = PerceptionRecord {
            step: p.step,
            robot: p.robot,
            x: p.position[0],
            y: p.position[1],
            heading: p.heading[1].atan2(p.heading[0]),
            attached: p.attached,
            obstacles: p.n_obstacles,
            attractors: &sc.seen_attractors,
            robots: &sc.seen_robots,
            sonar: p.sonar(),
            ungrazed,
        };
        json::encode(&mut sc.json, &rec);
        self.put(Topic::Perception, p.step, p.step)
    }

    /// Record one motor command.
    pub fn command(&mut self, c: &Command) -> Result<(), RecordError> {
        let latency = (c.t_published != 0).then_some(Latency {
            published: c.t_published,
            received: c.t_received,
            computed: c.t_computed,
            sent: c.t_sent,
        });
        let rec = CommandRecord {
            step: c.step,
            robot: c.robot,
            vx: c.velocity[0],
            vy: c.velocity[1],
            state: c.state().name(),
            target: c.target,
            radio: c.radio == 1,
            latency,
        };
        json::encode(&mut self.scratch.json, &rec);
        self.put(Topic::Commands, c.step, c.step)
    }

    /// Record one step's latency samples (`fleet run --latency`).
    pub fn latency(&mut self, l: &StepLatency) -> Result<(), RecordError> {
        let sc = &mut self.scratch;
        let us = |ns: u64| ns as f64 / 1000.0;
        sc.latencies.clear();
        for (robot, stamps) in l.robots.iter().enumerate().take(l.n_robots as usize) {
            if let Some([perception, compute, command, round_trip]) = stamps.stages() {
                sc.latencies.push(RobotLatencyRecord {
                    robot,
                    perception_us: us(perception),
                    compute_us: us(compute),
                    command_us: us(command),
                    round_trip_us: us(round_trip),
                });
            }
        }
        let rec =
            LatencyRecord { step: l.step, step_us: us(l.t_applied.saturating_sub(l.t_begin)), robots: &sc.latencies };
        json::encode(&mut sc.json, &rec);
        self.put(Topic::Latency, l.step, l.step)
    }

    /// Record one radio message and what became of it at every receiver when
    /// it was read (`read_step`; `None` if the run ended first). Log time is
    /// the read step (unread: the last step), publish time the step it was
    /// sent in.
    pub fn radio(
        &mut self,
        m: &RadioMsg,
        read_step: Option<u32>,
        delivered: &[u32],
        dropped: &[u32],
        out_of_range: &[u32],
    ) -> Result<(), RecordError> {
        let rec = RadioRecord {
            step: m.step,
            read_step,
            sender: m.sender,
            x: m.position[0],
            y: m.position[1],
            busy: m.busy == 1,
            goal: (m.has_goal == 1).then_some(Xy { x: m.goal[0], y: m.goal[1] }),
            delivered,
            dropped,
            out_of_range,
        };
        json::encode(&mut self.scratch.json, &rec);
        // Unread: logged at the end of the run, when that became certain.
        let log_step = read_step.unwrap_or_else(|| self.closed.map_or(m.step, |c| c.max(m.step)));
        self.put(Topic::Radio, log_step, m.step)
    }

    /// Record a lifecycle or fault event as a log line (level: 2 info, 3
    /// warning, 4 error); `source` names who saw it.
    pub fn log(&mut self, step: u32, level: u8, source: &str, message: &str) -> Result<(), RecordError> {
        let log = Log { timestamp: Time::ns(self.time_ns(step)), level, message, name: source, file: "", line: 0 };
        json::encode(&mut self.scratch.json, &log);
        self.put(Topic::Events, step, step)
    }

    /// Close the current chunk and write it out, so that a reader of a file
    /// whose writer dies later gets everything up to here.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.w.flush()?;
        Ok(())
    }

    /// Messages recorded so far, per topic.
    pub fn counts(&self) -> Vec<(&'static str, u64)> {
        TOPICS.iter().copied().zip(self.counts).collect()
    }

    /// Write every held message now (the run is over: no later world state comes).
    pub fn release_all(&mut self) -> Result<(), RecordError> {
        self.release(None)
    }

    /// Write what is held, the summary, and close the file.
    pub fn finish(mut self) -> Result<Vec<(&'static str, u64)>, RecordError> {
        self.release(None)?;
        self.w.finish()?;
        Ok(self.counts())
    }
}

/// The log line of a fleet event: level and text.
pub fn describe(ev: &FleetEvent) -> (u8, String) {
    use fleet_core::wire::{EventKind, FailReason};
    let (r, s) = (ev.robot, ev.step);
    match EventKind::from_u8(ev.kind) {
        Some(EventKind::Started) => (2, format!("started with {} robots", ev.value)),
        Some(EventKind::AgentReady) => (2, format!("robot {r}'s agent is ready (incarnation {})", ev.value)),
        Some(EventKind::KillRequest) => (3, format!("robot {r} killed at step {s} (planned)")),
        Some(EventKind::RobotFailed) => {
            let why = FailReason::from_u8(ev.reason).map_or("failed", FailReason::name);
            (if why == "killed" { 3 } else { 4 }, format!("robot {r} failed at step {s}: {why}"))
        }
        Some(EventKind::RobotRejoined) => (2, format!("robot {r} rejoined at step {s} (incarnation {})", ev.value)),
        Some(EventKind::DeadlineMissed) => {
            (3, format!("robot {r} missed the deadline of step {s} ({} so far)", ev.value))
        }
        Some(EventKind::LateCommand) => (3, format!("robot {r}'s command for step {s} came late")),
        Some(EventKind::Finished) => {
            let end = if ev.value == 1 { "completed" } else { "timed out" };
            (2, format!("{end} after {s} steps"))
        }
        Some(EventKind::Stopped) => (3, format!("stopped at step {s}")),
        Some(EventKind::MonitorLost) => (4, format!("the monitor was lost at step {s}")),
        None => (3, format!("unknown event {} at step {s}", ev.kind)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::json::same;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_message_is_written_as_serde_json_writes_it(
            f in proptest::array::uniform8(-100.0f32..100.0),
            k in any::<u32>(),
            id in -1i32..20,
            flag in any::<bool>(),
        ) {
            let ts = Time::ns(k as u64 * 100_000_000 + 7);
            let pose = at(f[0], r2(f[1]), 0.5);
            let sphere = Sphere { pose, size: Vec3 { x: f[2], y: 1.0, z: 1.0 }, color: color(RobotState::Deliver) };
            let cylinder =
                Cylinder { pose, size: Vec3 { x: f[3], y: f[3], z: 1.0 }, bottom_scale: 1.0, top_scale: 0.5, color: rgb(f[4], 0.25, 0.3) };
            let points = [Vec3 { x: f[5], y: f[6], z: 0.05 }, Vec3 { x: r2(f[7]), y: 0.0, z: -0.0 }];
            let colors = [color(RobotState::Wander), Color { r: 0.2, g: 0.8, b: 0.9, a: 0.5 }];
            let lines = [Line {
                kind: 2,
                pose,
                thickness: 0.15,
                scale_invariant: flag,
                points: &points,
                color: rgb(1.0, 1.0, 1.0),
                colors: &colors,
                indices: [],
            }];
            let spheres = [sphere, sphere];
            let cylinders = [cylinder];
            let entities = [
                Entity { spheres: &spheres, cylinders: &cylinders, ..Entity::new("robots", k as u64) },
                Entity { lines: &lines, lifetime: ts, frame_locked: flag, ..Entity::new("trail-3", 0) },
            ];
            same(&SceneUpdate { deletions: [], entities: &entities });
            same(&Log { timestamp: ts, level: 3, message: "robot 2 failed at step 9: \"killed\"", name: "monitor", file: "", line: 0 });

            let robots = [RobotRecord { id: 3, x: f[0], y: f[1], heading: f[2], state: "acquire", failed: flag, attached: id }];
            let attractors =
                [AttractorRecord { id: 0, x: f[3], y: f[4], mass: f[5], active: !flag, carriers: k % 3 }];
            same(&WorldRecord {
                step: k,
                digest: "00ff00ff00ff00ff",
                completed: flag,
                removed: k % 7,
                grazed: k,
                grazable: k / 2,
                robots: &robots,
                attractors: &attractors,
            });
            for latency in [None, Some(Latency { published: k as u64, received: 2, computed: u64::MAX, sent: 0 })] {
                same(&CommandRecord {
                    step: k, robot: 4, vx: f[6], vy: f[7], state: "deliver", target: id, radio: flag, latency,
                });
            }
            let samples = [RobotLatencyRecord {
                robot: 1, perception_us: f[0] as f64, compute_us: 0.125, command_us: 1e-7, round_trip_us: k as f64,
            }];
            same(&LatencyRecord { step: k, step_us: f[1] as f64 * 3.0, robots: &samples });
            same(&PerceptionRecord {
                step: k,
                robot: 2,
                x: f[0],
                y: f[1],
                heading: f[2],
                attached: id,
                obstacles: 17,
                attractors: &[1, id, 4],
                robots: &[0, k],
                sonar: &f,
                ungrazed: k % 100,
            });
            for (read_step, goal) in [(Some(k), Some(Xy { x: f[3], y: f[4] })), (None, None)] {
                same(&RadioRecord {
                    step: k,
                    read_step,
                    sender: 1,
                    x: f[5],
                    y: f[6],
                    busy: flag,
                    goal,
                    delivered: &[0, 2],
                    dropped: &[],
                    out_of_range: &[k],
                });
            }
        }
    }
}
