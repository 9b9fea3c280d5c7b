//! Recording an in-process run (`fleet sim --record`) with the same
//! recorder the monitor process uses.

use crate::sim::{RunResult, Sim};
use anyhow::{Context, Result};
use fleet_arena::node::fill_world_state;
use fleet_monitor::recorder::{Compression, Recorder};
use fleet_services::wire::WorldState;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Run `sim` to its end, recording every step into `path`.
pub fn run_recorded(
    mut sim: Sim,
    path: &Path,
    compression: Compression,
) -> Result<(RunResult, Vec<(&'static str, u64)>)> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut rec = Recorder::create(BufWriter::new(file), compression, sim.setup(), sim.scenario())?;
    let mut state = Box::new(WorldState::EMPTY);
    fill_world_state(sim.world(), &mut state);
    rec.world(&state)?;
    rec.event(0, 2, "fleet", &format!("started: {} robots", sim.setup().config.robots))?;
    let mut faults_seen = 0;
    while !sim.finished() {
        let fates = sim.radio_fates();
        let out = sim.step();
        for (m, [delivered, dropped, out_of_range]) in &fates {
            rec.radio(m, delivered, dropped, out_of_range)?;
        }
        for (i, c) in sim.commands().iter().enumerate() {
            if !sim.world().robots()[i].failed && c.step == out.step {
                rec.command(c)?;
            }
        }
        for f in &sim.faults()[faults_seen..] {
            let level = if f.event == "rejoined" { 2 } else { 3 };
            rec.event(f.step, level, "fleet", &format!("robot {} {} at step {}", f.robot, f.event, f.step))?;
        }
        faults_seen = sim.faults().len();
        fill_world_state(sim.world(), &mut state);
        rec.world(&state)?;
    }
    let result = sim.result();
    let end = if result.completed { "completed" } else { "timed out" };
    rec.event(result.steps, 2, "fleet", &format!("{end} after {} steps", result.steps))?;
    let counts = rec.finish(result.steps, &result)?;
    Ok((result, counts))
}
