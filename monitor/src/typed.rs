//! One message of a channel of fleet's, read as the type that writes it,
//! by its topic and its channel's encoding: `/world`, `/commands` and
//! `/radio` as [`crate::messages`]' one definition (from protobuf, or from
//! the JSON of recordings made before they were protobuf), `/run` as
//! [`RunMessage`], `/faults` as `fleet_core::fault::Fault`, `/latency` as
//! [`LatencyRecord`] (the recorder's own record), `/events` as its log line
//! (the Foxglove SDK's `Log`, or older recordings' JSON). What every reader
//! of a recording goes through ([`crate::recorded`], [`crate::check`]).

pub use crate::messages::{CommandMsg, Radio, World};
pub use crate::recorder::{LatencyRecord, RunMessage};
use fleet_core::fault::Fault;
use serde::Deserialize;

/// An `/events` message: a log line and who wrote it.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default)]
pub struct Line {
    pub name: String,
    pub message: String,
}

/// One message of a channel of fleet's, read as its type.
#[derive(Clone, Debug, PartialEq)]
pub enum Typed {
    Run(RunMessage),
    World(World),
    Command(CommandMsg),
    Radio(Radio),
    Fault(Fault),
    Latency(LatencyRecord),
    Line(Line),
    /// A channel read otherwise (the scene, `/perception`) or not ours.
    Other,
}

/// The message `data` of `topic`, whose channel's message encoding is
/// `encoding`, as its type; what it is not is named.
pub fn decode(topic: &str, encoding: &str, data: &[u8]) -> Result<Typed, String> {
    fn either<T: prost::Message + Default + serde::de::DeserializeOwned>(
        encoding: &str,
        data: &[u8],
    ) -> Result<T, String> {
        match encoding {
            "protobuf" => T::decode(data).map_err(|e| e.to_string()),
            _ => serde_json::from_slice(data).map_err(|e| e.to_string()),
        }
    }
    fn json<T: serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, String> {
        serde_json::from_slice(data).map_err(|e| e.to_string())
    }
    let what = |kind: &'static str| move |e: String| format!("a {topic} message cannot be read as {kind}: {e}");
    Ok(match topic {
        "/world" => Typed::World(either(encoding, data).map_err(what("a world state"))?),
        "/commands" => Typed::Command(either(encoding, data).map_err(what("a motor command"))?),
        "/radio" => Typed::Radio(either(encoding, data).map_err(what("a radio message"))?),
        "/run" => Typed::Run(json(data).map_err(what("a run's setup or result"))?),
        "/faults" => Typed::Fault(json(data).map_err(what("a fault"))?),
        "/latency" => Typed::Latency(json(data).map_err(what("a step's latencies"))?),
        "/events" => {
            let line = match encoding {
                "protobuf" => <foxglove::schemas::Log as prost::Message>::decode(data)
                    .map(|log| Line { name: log.name, message: log.message })
                    .map_err(|e| e.to_string()),
                _ => json(data),
            };
            Typed::Line(line.map_err(|e| format!("an /events message cannot be read as a log line: {e}"))?)
        }
        _ => Typed::Other,
    })
}
