//! The one typed reader of a recording: what `fleet verify`, `inspect`,
//! `plot` and `replay` read from a file, each channel of fleet's own as
//! the type that writes it.
//!
//! Each message is read by [`crate::typed::decode`], as the type that
//! writes it ([`crate::check`] reads `/run` and `/world` through it too, as
//! it verifies).
//!
//! [`read`] verifies a file ([`crate::check::verify`]: a truncated or
//! corrupt one is refused with the verifier's words), then reads it as a
//! stream, up to the last whole chunk of a file whose monitor died, into a
//! [`Recorded`]: the typed setup, every world state, the run's faults
//! (typed on `/faults`; in a recording made before that channel, what
//! [`crate::legacy`] reads from the words of its `/events` lines), the
//! latency rows, the radio messages with their fates, and the obstacles of
//! the fixed scene.

use crate::check::{Report, VerifyError};
pub use crate::messages::{Radio, World};
pub use crate::recorder::LatencyRecord;
use crate::typed::{Typed, decode};
use fleet_core::config::Setup;
use fleet_core::fault::Fault;
use serde::Deserialize;
use serde_json::Value;
use std::path::Path;

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// It fails verification (missing, not MCAP, truncated, corrupt).
    #[error(transparent)]
    Recording(#[from] VerifyError),
    /// It verifies, but what it holds is not what a recording of fleet's holds.
    #[error("{path}: {what}")]
    Content { path: String, what: String },
}

/// A fault of the run, and the `/events` line it was read from (a
/// recording made before `/faults`).
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedFault {
    pub fault: Fault,
    pub line: Option<String>,
}

/// What a recording holds, read as the types that wrote it.
pub struct Recorded {
    /// What verification found (channels, counts, how the run ended).
    pub report: Report,
    pub setup: Setup,
    /// Every world state, in the file's order.
    pub worlds: Vec<World>,
    /// The run's faults, in order.
    pub faults: Vec<RecordedFault>,
    /// Every step's latencies (`fleet run --latency`).
    pub latency: Vec<LatencyRecord>,
    /// Every radio message, with its fates.
    pub radio: Vec<Radio>,
    /// The fixed scene's obstacles: centre and radius.
    pub obstacles: Vec<(f32, f32, f32)>,
}

impl Recorded {
    /// The `/perception` messages it holds (none: no such channel).
    pub fn perception(&self) -> Option<u64> {
        self.report.channels.iter().find(|c| c.topic == "/perception").map(|c| c.messages)
    }
}

/// The obstacles of a `/scene/static` message (a `foxglove.SceneUpdate`,
/// protobuf or the JSON of older recordings), read through its channel's
/// schema: the entity `obstacles`' cylinders.
fn obstacles(value: Value) -> Result<Vec<(f32, f32, f32)>, String> {
    #[derive(Deserialize)]
    struct Xyz {
        x: f32,
        y: f32,
    }
    #[derive(Deserialize)]
    struct Pose {
        position: Xyz,
    }
    #[derive(Deserialize)]
    struct Cylinder {
        pose: Pose,
        size: Xyz,
    }
    #[derive(Deserialize)]
    struct Entity {
        id: String,
        #[serde(default)]
        cylinders: Vec<Cylinder>,
    }
    #[derive(Deserialize)]
    struct Scene {
        entities: Vec<Entity>,
    }
    let scene: Scene = serde_json::from_value(value).map_err(|e| e.to_string())?;
    let obstacles = scene.entities.iter().filter(|e| e.id == "obstacles");
    Ok(obstacles
        .flat_map(|e| e.cylinders.iter().map(|c| (c.pose.position.x, c.pose.position.y, c.size.x / 2.0)))
        .collect())
}

/// Read `path`: verified first, then every message of fleet's channels as
/// its type (see the module's docs).
pub fn read(path: &Path) -> Result<Recorded, ReadError> {
    let report = crate::check::verify(path)?;
    let p = path.display().to_string();
    let content = |what: String| ReadError::Content { path: p.clone(), what };
    let value =
        report.setup.clone().ok_or_else(|| content("it holds no run setup (no `setup` record on /run)".into()))?;
    let setup: Setup =
        serde_json::from_value(value).map_err(|e| content(format!("its run setup cannot be read: {e}")))?;
    // Typed on `/faults`; a recording made before that channel tells them in words only.
    let typed = report.channels.iter().any(|c| c.topic == "/faults");
    let (mut worlds, mut faults, mut legacy) = (Vec::new(), Vec::new(), Vec::new());
    let (mut latency, mut radio, mut obstacles_seen) = (Vec::new(), Vec::new(), None);
    // The scene is the Foxglove SDK's, read through its channel's schema.
    let mut decoder = crate::decode::Decoder::default();
    for m in crate::read::Messages::of(path, (!report.closed).then_some(report.read_bytes))? {
        let m = m?;
        if m.channel.topic == "/scene/static" && obstacles_seen.is_none() {
            let scene = decoder.value(&m.channel, &m.data).map_err(|e| e.to_string()).and_then(obstacles);
            obstacles_seen = Some(scene.map_err(|e| content(format!("/scene/static: {e}")))?);
            continue;
        }
        match decode(&m.channel.topic, &m.channel.message_encoding, &m.data).map_err(content)? {
            Typed::World(w) => worlds.push(w),
            Typed::Fault(fault) => faults.push(RecordedFault { fault, line: None }),
            Typed::Line(line) if !typed => {
                if let Some(fault) = crate::legacy::read_line(&line.name, &line.message) {
                    legacy.push(RecordedFault { fault, line: Some(line.message) });
                }
            }
            Typed::Latency(l) => latency.push(l),
            Typed::Radio(r) => radio.push(r),
            _ => {}
        }
    }
    faults.append(&mut legacy);
    Ok(Recorded { report, setup, worlds, faults, latency, radio, obstacles: obstacles_seen.unwrap_or_default() })
}
