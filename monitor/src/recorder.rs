//! Writing a run into MCAP: chunked, compressed, indexed, with a summary,
//! statistics and a schema for every channel.
//!
//! The recorder takes the wire payloads (world states, commands, radio
//! messages) so that the monitor process and the in-process runner record
//! the same way. Log time is simulation time: step times the step period.

use crate::schema::{COMMAND, LOG, RADIO, RUN, SCENE_UPDATE, SchemaDef, WORLD};
use fleet_arena::scenario::Scenario;
use fleet_services::config::Setup;
use fleet_services::wire::{Command, RadioMsg, RobotState, WorldState};
use serde::Serialize;
use serde_json::{Value, json};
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

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write the recording: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("cannot encode a message: {0}")]
    Json(#[from] serde_json::Error),
}

/// The channels of a recording, in registration order.
pub const TOPICS: [&str; 6] = ["/run", "/world", "/scene", "/events", "/commands", "/radio"];
const DEFS: [&SchemaDef; 6] = [&RUN, &WORLD, &SCENE_UPDATE, &LOG, &COMMAND, &RADIO];
const RUN_CH: usize = 0;
const WORLD_CH: usize = 1;
const SCENE_CH: usize = 2;
const EVENTS_CH: usize = 3;
const COMMANDS_CH: usize = 4;
const RADIO_CH: usize = 5;

/// Points of each robot's trail in the scene.
const TRAIL_POINTS: usize = 60;
/// zstd worker threads: one, since the recorder shares the machine with a fleet.
const COMPRESSION_THREADS: u32 = 1;
/// Chunk size before compression.
const CHUNK_SIZE: u64 = 1 << 20;

/// An MCAP recording being written.
pub struct Recorder<W: Write + Seek> {
    w: mcap::Writer<W>,
    channel_ids: [u16; 6],
    sequence: [u32; 6],
    counts: [u64; 6],
    period_ns: u64,
    trails: Vec<Vec<[f32; 2]>>,
}

fn time(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn color(state: RobotState) -> Value {
    let (r, g, b) = match state {
        RobotState::Wander => (0.55, 0.55, 0.55),
        RobotState::Acquire => (0.95, 0.65, 0.1),
        RobotState::Follow | RobotState::SeekGoal => (0.95, 0.85, 0.2),
        RobotState::Deliver => (0.2, 0.45, 0.95),
        RobotState::Consume => (0.85, 0.2, 0.75),
        RobotState::Graze => (0.2, 0.75, 0.3),
        RobotState::Failed => (0.9, 0.1, 0.1),
    };
    json!({"r": r, "g": g, "b": b, "a": 1.0})
}

fn pose(x: f32, y: f32, z: f32) -> Value {
    json!({"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}})
}

fn entity(id: &str, ts: u64, parts: Value) -> Value {
    let mut e = json!({
        "timestamp": time(ts), "frame_id": "arena", "id": id, "lifetime": time(0), "frame_locked": false,
        "metadata": [], "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": []
    });
    if let (Some(e), Some(p)) = (e.as_object_mut(), parts.as_object()) {
        for (k, v) in p {
            e.insert(k.clone(), v.clone());
        }
    }
    e
}

impl<W: Write + Seek> Recorder<W> {
    /// Start a recording of `setup` on `scenario`'s world.
    pub fn create(out: W, compression: Compression, setup: &Setup, scenario: &Scenario) -> Result<Self, RecordError> {
        let opts = mcap::WriteOptions::new()
            .compression(match compression {
                Compression::Zstd => Some(mcap::Compression::Zstd),
                Compression::Lz4 => Some(mcap::Compression::Lz4),
                Compression::None => None,
            })
            .compression_threads(COMPRESSION_THREADS)
            .chunk_size(Some(CHUNK_SIZE))
            .profile("fleet")
            .library(concat!("fleet ", env!("CARGO_PKG_VERSION")));
        let mut w = opts.create(out)?;
        let mut channel_ids = [0u16; 6];
        for (k, def) in DEFS.iter().enumerate() {
            let schema = w.add_schema(def.name, "jsonschema", def.text.as_bytes())?;
            channel_ids[k] = w.add_channel(schema, TOPICS[k], "json", &BTreeMap::new())?;
        }
        let setup_json = serde_json::to_value(setup)?;
        let mut meta = BTreeMap::new();
        meta.insert("setup".to_string(), setup_json.to_string());
        w.write_metadata(&mcap::records::Metadata { name: "fleet.setup".into(), metadata: meta })?;
        let period_ns = (setup.params.world.step_period.value as f64 * 1e9) as u64;
        let mut r = Recorder {
            w,
            channel_ids,
            sequence: [0; 6],
            counts: [0; 6],
            period_ns,
            trails: vec![Vec::with_capacity(TRAIL_POINTS); setup.config.robots],
        };
        r.write(RUN_CH, 0, &json!({"kind": "setup", "setup": setup_json}))?;
        r.static_scene(setup, scenario)?;
        Ok(r)
    }

    fn write<T: Serialize + ?Sized>(&mut self, ch: usize, step: u32, msg: &T) -> Result<(), RecordError> {
        let data = serde_json::to_vec(msg)?;
        let ts = step as u64 * self.period_ns;
        self.sequence[ch] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channel_ids[ch],
            sequence: self.sequence[ch],
            log_time: ts,
            publish_time: ts,
        };
        self.w.write_to_known_channel(&header, &data)?;
        self.counts[ch] += 1;
        Ok(())
    }

    /// Obstacles and home base: entities that never change.
    fn static_scene(&mut self, setup: &Setup, scenario: &Scenario) -> Result<(), RecordError> {
        let cylinders: Vec<Value> = scenario
            .obstacles
            .iter()
            .map(|o| {
                json!({"pose": pose(o.centre.x, o.centre.y, 0.5), "size": {"x": 2.0 * o.radius, "y": 2.0 * o.radius, "z": 1.0},
                       "bottom_scale": 1.0, "top_scale": 1.0, "color": {"r": 0.25, "g": 0.25, "b": 0.3, "a": 1.0}})
            })
            .collect();
        let [hx, hy] = setup.params.world.home.value;
        let r = setup.params.world.home_radius.value;
        let size = setup.params.world.arena_size.value;
        let home = json!({"pose": pose(hx, hy, 0.01), "size": {"x": 2.0 * r, "y": 2.0 * r, "z": 0.02},
                          "bottom_scale": 1.0, "top_scale": 1.0, "color": {"r": 0.2, "g": 0.8, "b": 0.9, "a": 0.5}});
        let border: Vec<Value> = [[0.0, 0.0], [size, 0.0], [size, size], [0.0, size]]
            .iter()
            .map(|p| json!({"x": p[0], "y": p[1], "z": 0.0}))
            .collect();
        let scene = json!({"deletions": [], "entities": [
            entity("obstacles", 0, json!({"cylinders": cylinders})),
            entity("home", 0, json!({"cylinders": [home]})),
            entity("arena", 0, json!({"lines": [{"type": 1, "pose": pose(0.0, 0.0, 0.0), "thickness": 0.1, "scale_invariant": false,
                                                 "points": border, "color": {"r": 1, "g": 1, "b": 1, "a": 1}, "colors": [], "indices": []}]})),
        ]});
        self.write(SCENE_CH, 0, &scene)
    }

    /// Record the world after a step: `/world` and the moving part of `/scene`.
    pub fn world(&mut self, s: &WorldState) -> Result<(), RecordError> {
        let n = s.n_robots as usize;
        let robots: Vec<Value> = s.robots[..n]
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let state = RobotState::from_u8(r.state).unwrap_or(RobotState::Wander);
                json!({"id": i, "x": r.position[0], "y": r.position[1], "heading": r.heading[1].atan2(r.heading[0]),
                       "state": state.name(), "failed": r.failed == 1, "attached": r.attached})
            })
            .collect();
        let attractors: Vec<Value> = s.attractors[..s.n_attractors as usize]
            .iter()
            .enumerate()
            .map(|(i, a)| {
                json!({"id": i, "x": a.position[0], "y": a.position[1], "mass": a.mass, "active": a.active == 1, "carriers": a.carriers})
            })
            .collect();
        let world = json!({"step": s.step, "digest": format!("{:016x}", s.digest), "completed": s.completed == 1,
                           "removed": s.removed, "grazed": s.grazed, "grazable": s.grazable,
                           "robots": robots, "attractors": attractors});
        self.write(WORLD_CH, s.step, &world)?;

        let ts = s.step as u64 * self.period_ns;
        let mut spheres = Vec::with_capacity(n);
        let mut lines = Vec::with_capacity(n);
        for (i, r) in s.robots[..n].iter().enumerate() {
            let state = RobotState::from_u8(r.state).unwrap_or(RobotState::Wander);
            spheres.push(json!({"pose": pose(r.position[0], r.position[1], 0.5), "size": {"x": 1.0, "y": 1.0, "z": 1.0}, "color": color(state)}));
            let trail = &mut self.trails[i];
            if trail.len() == TRAIL_POINTS {
                trail.remove(0);
            }
            trail.push(r.position);
            let points: Vec<Value> = trail.iter().map(|p| json!({"x": p[0], "y": p[1], "z": 0.05})).collect();
            lines.push(json!({"type": 0, "pose": pose(0.0, 0.0, 0.0), "thickness": 0.15, "scale_invariant": false,
                              "points": points, "color": color(state), "colors": [], "indices": []}));
        }
        let attr: Vec<Value> = s.attractors[..s.n_attractors as usize]
            .iter()
            .filter(|a| a.active == 1)
            .map(|a| {
                let d = 0.4 + 0.15 * a.mass;
                json!({"pose": pose(a.position[0], a.position[1], 0.3), "size": {"x": d, "y": d, "z": d},
                       "color": {"r": 1.0, "g": 0.85, "b": 0.0, "a": 1.0}})
            })
            .collect();
        let scene = json!({"deletions": [], "entities": [
            entity("robots", ts, json!({"spheres": spheres})),
            entity("trails", ts, json!({"lines": lines})),
            entity("attractors", ts, json!({"spheres": attr})),
        ]});
        self.write(SCENE_CH, s.step, &scene)
    }

    /// Record one motor command.
    pub fn command(&mut self, c: &Command) -> Result<(), RecordError> {
        let msg = json!({"step": c.step, "robot": c.robot, "vx": c.velocity[0], "vy": c.velocity[1],
                         "state": c.state().name(), "target": c.target});
        self.write(COMMANDS_CH, c.step, &msg)
    }

    /// Record one radio message and what became of it at every receiver.
    pub fn radio(
        &mut self,
        m: &RadioMsg,
        delivered: &[u32],
        dropped: &[u32],
        out_of_range: &[u32],
    ) -> Result<(), RecordError> {
        let goal = if m.has_goal == 1 { json!({"x": m.goal[0], "y": m.goal[1]}) } else { Value::Null };
        let msg = json!({"step": m.step, "sender": m.sender, "x": m.position[0], "y": m.position[1], "busy": m.busy == 1,
                         "goal": goal, "delivered": delivered, "dropped": dropped, "out_of_range": out_of_range});
        self.write(RADIO_CH, m.step, &msg)
    }

    /// Record a lifecycle or fault event as a log line (level: 2 info, 3 warning, 4 error).
    pub fn event(&mut self, step: u32, level: u8, name: &str, message: &str) -> Result<(), RecordError> {
        let ts = step as u64 * self.period_ns;
        let msg =
            json!({"timestamp": time(ts), "level": level, "message": message, "name": name, "file": "", "line": 0});
        self.write(EVENTS_CH, step, &msg)
    }

    /// Messages recorded so far, per topic.
    pub fn counts(&self) -> Vec<(&'static str, u64)> {
        TOPICS.iter().copied().zip(self.counts).collect()
    }

    /// Record the result, write the summary and close the file.
    pub fn finish<R: Serialize>(mut self, step: u32, result: &R) -> Result<Vec<(&'static str, u64)>, RecordError> {
        self.write(RUN_CH, step, &json!({"kind": "result", "result": result}))?;
        self.w.finish()?;
        Ok(self.counts())
    }
}
