//! Writing the channels of a recording into MCAP: chunked, compressed,
//! indexed, with a summary, statistics and a schema for every channel.
//!
//! [`Recorder`] knows the channels and how each message is encoded, into
//! one reused buffer: `/world`, `/commands` and `/radio` in protobuf
//! (`proto`, through `prost`, every message reused), the scene and
//! `/events` as the Foxglove SDK's own `foxglove.SceneUpdate` and
//! `foxglove.Log` in protobuf (`scene`, `records`), `/latency` and
//! `/perception` in JSON through [`crate::json`], which writes exactly what
//! serde_json would, and the run's setup and result and its faults
//! (`/faults`, a few a run) through serde_json; what to record when is
//! [`crate::recording::Recording`]'s business. Log time is simulation time:
//! step times the step period.
//!
//! Its parts: `scene` draws the Foxglove scene (entities, poses, colours),
//! `records` holds the shapes of the other channels' messages, and
//! `writer` the MCAP file (options, channels, headers, the order messages
//! are written in, the summary).

mod live;
mod proto;
mod records;
mod scene;
mod trail;
mod writer;

pub use live::{Frames, Sent};
pub use records::describe;
pub use scene::{FRAME, HOME_FRAME, state_rgb};
pub use trail::{PATH_RGB, TRAIL_TOPICS, path_rgb, topics_for};
pub(crate) use writer::CHUNK_SIZE;
pub use writer::{Compression, DEFS, Def, RecordError, Sdk, TOPICS, TRAIL_DEF, Tap, Topic, period_ns, write_options};

use fleet_arena::scenario::Scenario;
use fleet_core::config::Setup;
use fleet_core::fault::Fault;
use fleet_core::wire::{Command, Perception, RadioMsg, StepLatency, WorldState};
use records::Records;
use scene::Scene;
use serde::Serialize;
use std::io::{Seek, Write};
use writer::Channels;

/// An encoding of a bulk channel's messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// The recorder's JSON writer (what these channels were before).
    Json,
    /// Protobuf through `prost`, the same fields under the same names
    /// (what recordings hold).
    Protobuf,
}

/// The bulk channels' messages (`/world`, `/commands`, `/radio`) in either
/// encoding, each into a buffer reused from message to message: what
/// `fleet bench --only recording` holds the two encodings against each
/// other with.
#[derive(Default)]
pub struct Encodings {
    records: Records,
    proto: proto::Encoder,
    out: Vec<u8>,
}

impl Encodings {
    /// `/world`: the world after a step.
    pub fn world(&mut self, e: Encoding, s: &WorldState) -> &[u8] {
        match e {
            Encoding::Json => self.records.world(&mut self.out, s),
            Encoding::Protobuf => self.proto.world(&mut self.out, s),
        }
        &self.out
    }

    /// `/commands`: one motor command.
    pub fn command(&mut self, e: Encoding, c: &Command) -> &[u8] {
        match e {
            Encoding::Json => records::command(&mut self.out, c),
            Encoding::Protobuf => self.proto.command(&mut self.out, c),
        }
        &self.out
    }

    /// `/radio`: one message and its fates (delivered, dropped, out of range).
    pub fn radio(&mut self, e: Encoding, m: &RadioMsg, read_step: Option<u32>, fates: [&[u32]; 3]) -> &[u8] {
        match e {
            Encoding::Json => records::radio(&mut self.out, m, read_step, fates[0], fates[1], fates[2]),
            Encoding::Protobuf => self.proto.radio(&mut self.out, m, read_step, fates),
        }
        &self.out
    }
}

/// The size of `data` compressed as the recorder compresses a chunk
/// (zstd at its level), in bytes.
pub fn zstd_len(data: &[u8]) -> std::io::Result<usize> {
    Ok(zstd::bulk::compress(data, writer::ZSTD_LEVEL as i32)?.len())
}

/// An MCAP recording being written.
///
/// Messages are written in log-time order: one whose step is later than the
/// last world state recorded waits until that step's world state comes
/// (a monitor that lags takes messages of several steps at once).
pub struct Recorder<W: Write + Seek> {
    out: Channels<W>,
    /// The message being written, reused from message to message.
    json: Vec<u8>,
    records: Records,
    /// The bulk channels' protobuf messages, reused.
    proto: proto::Encoder,
    scene: Scene,
    /// `/perception` is recorded (`--record-perception`); otherwise it has
    /// no channel, and [`Recorder::perception`] writes nothing.
    perception: bool,
    /// Encoded slices of steps not closed yet: (step, robot, message). They
    /// are written in step and robot order when their step closes, whatever
    /// order they came in, so that a recording's `/perception` is the same
    /// message for message (sequence numbers too) as one derived later.
    slices: Vec<(u32, u32, Vec<u8>)>,
    /// Buffers of written slices, for reuse.
    spare: Vec<Vec<u8>>,
}

impl<W: Write + Seek> Recorder<W> {
    /// Start a recording of `setup` on `scenario`'s world: the channels, the
    /// setup (as metadata and as the first `/run` message) and the scene's
    /// fixed part. `perception`: record the perception slices too.
    pub fn create(
        out: W,
        compression: Compression,
        setup: &Setup,
        scenario: &Scenario,
        perception: bool,
    ) -> Result<Self, RecordError> {
        let trail_topics = topics_for(setup.config.max_steps);
        let mut r = Recorder {
            out: Channels::create(out, compression, setup, perception, trail_topics)?,
            json: Vec::new(),
            records: Records::default(),
            proto: proto::Encoder::default(),
            scene: Scene::new(setup.config.robots, trail_topics),
            perception,
            slices: Vec::new(),
            spare: Vec::new(),
        };
        #[derive(Serialize)]
        struct SetupBody<'a> {
            setup: &'a Setup,
        }
        r.run_record(0, "setup", &SetupBody { setup })?;
        scene::encode_static(&mut r.json, setup, scenario);
        r.out.put(Topic::StaticScene, 0, 0, &r.json)?;
        scene::encode_frame(&mut r.json, setup);
        r.out.put(Topic::Tf, 0, 0, &r.json)?;
        Ok(r)
    }

    /// Simulation time of `step`, in ns.
    pub fn time_ns(&self, step: u32) -> u64 {
        self.out.time_ns(step)
    }

    /// From now on, show `tap` every message as it is written.
    pub fn set_tap(&mut self, tap: Box<dyn Tap>) {
        self.out.set_tap(tap);
    }

    /// Write the message just encoded now, or hold it until its step is closed.
    fn put(&mut self, topic: Topic, log_step: u32, publish_step: u32) -> Result<(), RecordError> {
        self.out.put(topic, log_step, publish_step, &self.json)
    }

    /// A `/run` message: `{"kind": KIND, ...body}`.
    pub fn run_record<T: Serialize>(&mut self, step: u32, kind: &'static str, body: &T) -> Result<(), RecordError> {
        records::run(&mut self.json, kind, body)?;
        self.put(Topic::Run, step, step)
    }

    /// Record the world after a step: `/world`; `/scene` with the robots
    /// coloured by state, the attractors being carried or consumed, and the
    /// trail's level 0; the trail's levels this step changed
    /// (`/scene/trail/K`); and `/scene/attractors` if those lying free
    /// changed.
    pub fn world(&mut self, s: &WorldState) -> Result<(), RecordError> {
        self.put_slices(Some(s.step))?;
        self.out.close(s.step)?;
        self.proto.world(&mut self.json, s);
        self.put(Topic::World, s.step, s.step)?;
        let ts = self.out.time_ns(s.step);
        if self.scene.attractors(&mut self.json, s, ts) {
            self.put(Topic::SceneAttractors, s.step, s.step)?;
        }
        self.scene.robots(&mut self.json, s, ts);
        self.put(Topic::Scene, s.step, s.step)?;
        // The levels changed, lowest first (one on average).
        for k in 0..self.scene.trail_changed().len() {
            let level = self.scene.trail_changed()[k];
            self.scene.trail(&mut self.json, level, ts);
            self.out.put_trail(level, s.step, &self.json)?;
        }
        Ok(())
    }

    /// Record what one robot perceived in a step (if `/perception` is
    /// recorded): held until its step closes.
    pub fn perception(&mut self, p: &Perception) {
        if !self.perception {
            return;
        }
        let mut data = self.spare.pop().unwrap_or_default();
        self.records.perception(&mut data, p);
        self.slices.push((p.step, p.robot, data));
    }

    /// Write the slices held for steps up to `step` (all: `None`), in step
    /// and robot order.
    fn put_slices(&mut self, step: Option<u32>) -> Result<(), RecordError> {
        if self.slices.is_empty() {
            return Ok(());
        }
        // Stable and in place; the slices of later steps go to the end.
        let due = |s: u32| step.is_none_or(|t| s <= t);
        self.slices.sort_by_key(|&(s, robot, _)| (!due(s), s, robot));
        let n = self.slices.iter().take_while(|(s, _, _)| due(*s)).count();
        for (s, _, data) in self.slices.drain(..n) {
            self.out.put(Topic::Perception, s, s, &data)?;
            self.spare.push(data);
        }
        Ok(())
    }

    /// Record one motor command.
    pub fn command(&mut self, c: &Command) -> Result<(), RecordError> {
        self.proto.command(&mut self.json, c);
        self.put(Topic::Commands, c.step, c.step)
    }

    /// Record one step's latency samples (`fleet run --latency`).
    pub fn latency(&mut self, l: &StepLatency) -> Result<(), RecordError> {
        self.records.latency(&mut self.json, l);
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
        self.proto.radio(&mut self.json, m, read_step, [delivered, dropped, out_of_range]);
        // Unread: logged at the end of the run, when that became certain.
        let log_step = read_step.unwrap_or_else(|| self.out.closed().map_or(m.step, |c| c.max(m.step)));
        self.put(Topic::Radio, log_step, m.step)
    }

    /// Record a lifecycle or fault event as a log line (level: 2 info, 3
    /// warning, 4 error); `source` names who saw it.
    pub fn log(&mut self, step: u32, level: u8, source: &str, message: &str) -> Result<(), RecordError> {
        records::log(&mut self.json, self.out.time_ns(step), level, source, message);
        self.put(Topic::Events, step, step)
    }

    /// Record a fault as typed data (`/faults`), at the step it takes effect in.
    pub fn fault(&mut self, f: &Fault) -> Result<(), RecordError> {
        records::fault(&mut self.json, f)?;
        self.put(Topic::Faults, f.step(), f.step())
    }

    /// Close the current chunk and write it out, so that a reader of a file
    /// whose writer dies later gets everything up to here.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.out.flush()
    }

    /// Messages recorded so far, per topic.
    pub fn counts(&self) -> Vec<(&'static str, u64)> {
        self.out.counts()
    }

    /// Write every held message now (the run is over: no later world state comes).
    pub fn release_all(&mut self) -> Result<(), RecordError> {
        self.put_slices(None)?;
        self.out.release(None)
    }

    /// Write what is held, the summary, and close the file.
    pub fn finish(mut self) -> Result<Vec<(&'static str, u64)>, RecordError> {
        self.put_slices(None)?;
        self.out.finish()
    }
}
