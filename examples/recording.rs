//! Reading a recording: a short in-process run recorded to an MCAP file
//! as `fleet sim --record` records it, read back twice: verified with
//! fleet-monitor (the channels and their counts, as `fleet inspect` shows
//! them), and message by message with the `mcap` crate, as any MCAP
//! reader would.
//!
//! ```text
//! cargo run -p fleet-examples --example recording
//! ```

use anyhow::Result;
use fleet::sim::{Setup, Sim};
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;
use fleet_monitor::check::Report;
use fleet_monitor::recorder::Compression;
use std::collections::BTreeMap;
use std::path::Path;

fn main() -> Result<()> {
    let path = std::env::temp_dir().join(format!("fleet-example-{}.mcap", std::process::id()));
    let params = Params::builtin();
    let read = run(RunConfig::new(&params, Task::Forage, CommLevel::Goal, 2, 1, 7, 0), params, &path);
    let _ = std::fs::remove_file(&path);
    let (report, counts) = read?;
    println!("{}", report.inspection());
    println!("\nread with the mcap crate:");
    for (topic, n) in counts {
        println!("  {topic:18} {n:>8} messages");
    }
    Ok(())
}

/// Record `config` (on the parameter set `params`) to `path`, then read it back: the verified report, and
/// the messages per topic as the `mcap` crate reads them.
fn run(config: RunConfig, params: Params, path: &Path) -> Result<(Report, BTreeMap<String, u64>)> {
    let sim = Sim::new(Setup::new(config, params, &[])?)?;
    let (result, _) = fleet::record::run_recorded(sim, path, Compression::Zstd, false)?;
    println!("{}", result.summary());
    let report = fleet_monitor::check::verify(path)?;
    let bytes = std::fs::read(path)?;
    let mut counts = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes)? {
        *counts.entry(message?.channel.topic.clone()).or_insert(0) += 1;
    }
    Ok((report, counts))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_recording_reads_back() {
        let path = std::env::temp_dir().join(format!("fleet-example-test-{}.mcap", std::process::id()));
        let params = Params::builtin();
        let read = run(RunConfig::new(&params, Task::Forage, CommLevel::None, 1, 1, 1, 0), params, &path);
        let _ = std::fs::remove_file(&path);
        let (report, counts) = read.unwrap();
        for c in &report.channels {
            assert_eq!(counts.get(&c.topic).copied().unwrap_or(0), c.messages, "{}", c.topic);
        }
        assert!(counts["/world"] > 1);
    }
}
