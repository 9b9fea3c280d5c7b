//! Recording an in-process run (`fleet sim --record`) through the same
//! [`Recording`] feed the monitor process uses, so both record a run alike.

use crate::sim::{Sim, StepObserver};
use anyhow::{Context, Result};
use fleet_core::fault::Fault;
use fleet_core::result::RunResult;
use fleet_core::wire::{EventKind, FleetEvent, Perception, RadioMsg, WorldState};
use fleet_monitor::recorder::{Compression, RecordError};
use fleet_monitor::recording::{Recording, RecordingSummary};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

/// Feeds what happens inside a step into the recording, keeping the first error.
struct Feed<'a, W: Write + Seek> {
    rec: &'a mut Recording<W>,
    error: Option<RecordError>,
}

impl<W: Write + Seek> Feed<'_, W> {
    fn keep(&mut self, r: Result<(), RecordError>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            self.error = Some(e);
        }
    }
}

impl<W: Write + Seek> StepObserver for Feed<'_, W> {
    fn slice(&mut self, p: &Perception) {
        let r = self.rec.perception(p);
        self.keep(r);
    }
    fn radio(&mut self, m: &RadioMsg) {
        let r = self.rec.radio(m);
        self.keep(r);
    }
    fn fault(&mut self, f: &Fault) {
        // As the arena publishes it: its wire form.
        let r = self.rec.event(&f.event());
        self.keep(r);
    }
}

/// Run `sim` to its end, recording every step into `path` (the perception
/// slices too if `perception`).
pub fn run_recorded(
    mut sim: Sim,
    path: &Path,
    compression: Compression,
    perception: bool,
) -> Result<(RunResult, RecordingSummary)> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let out = BufWriter::new(file);
    let mut rec = Recording::create(out, compression, sim.setup(), sim.scenario(), true, "sim", perception)?;
    let mut state = Box::new(WorldState::EMPTY);
    rec.event(&FleetEvent::new(EventKind::Started, 0, 0, sim.setup().config.robots as u32, 0))?;
    sim.world().fill_state(&mut state);
    rec.world(&state)?;
    while !sim.finished() {
        let mut feed = Feed { rec: &mut rec, error: None };
        let out = sim.step_observed(&mut feed);
        if let Some(e) = feed.error {
            return Err(e.into());
        }
        for (i, c) in sim.commands().iter().enumerate() {
            if !sim.world().robots()[i].failed && c.step == out.step {
                rec.command(c)?;
            }
        }
        sim.world().fill_state(&mut state);
        rec.world(&state)?;
    }
    let result = sim.result();
    rec.event(&FleetEvent::new(EventKind::Finished, result.steps, 0, result.completed as u32, 0))?;
    let summary = rec.finish()?;
    Ok((result, summary))
}
