//! `fleet report DIR`: the figures of experiments.md from a sweep folder's
//! records (all shards found there, merged): per cell the performance `P`
//! with its 95 % confidence interval, timeouts, speedup, cost-aware
//! performance and performance ratios; the summaries over cells; curves of
//! the fault studies. Written as `REPORT.md`, CSV and Markdown tables and
//! SVG figures in the folder.
//!
//! A study without a `factor` is a set of heat-map panels, one per task and
//! fixed setting: its label is the task, followed by what differs from the
//! baseline (`consume_low_mass`). A study with a factor gives curves: for
//! each task, communication level and value of the factor, the mean `P`
//! over the study's cells (each cell weighing the same) and the share of
//! runs that timed out.

pub mod conclusions;
mod csv;
pub mod figures;
pub mod format;
mod markdown;
pub mod panel;
pub mod published;
pub mod sensitivity;
pub mod stats;
pub mod summary;

use self::figures::{Chart, Heatmap, Scale, Series, curves, heatmap};
use self::format::pct0;
use self::panel::{CellStat, Curves, Panel, Point, pair_name};
use self::sensitivity::Sensitivity;
use self::stats::{Estimate, cost_aware};
use self::summary::Headline;
use crate::sweep::{Factor, Grid, Manifest, Record, RunKey, Study, read_records};
use anyhow::{Context, Result, bail};
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A figure by robots (rows) and work levels (columns).
type Values = Vec<Vec<Option<f64>>>;

/// A fault study's cells, by level and index of the factor's value.
type PointCells = BTreeMap<(CommLevel, usize), Vec<CellStat>>;

/// Does a drop rate of 1.0 give exactly the runs without communication?
#[derive(Clone, Debug, Default, Serialize)]
pub struct DropCheck {
    pub compared: usize,
    pub identical: usize,
    /// The first runs that differ.
    pub differing: Vec<String>,
}

/// Everything the report says.
#[derive(Clone, Debug)]
pub struct Report {
    pub dir: PathBuf,
    pub params: Params,
    pub grid: String,
    pub description: String,
    pub expected: usize,
    pub recorded: usize,
    /// Per shard of the folder's split (its `shards.json`, or the shards
    /// its records files name; the whole, without either): runs expected
    /// and recorded.
    pub shards: Vec<ShardCount>,
    /// The base seed of the protocol (replicate 0).
    pub base_seed: u64,
    pub panels: Vec<Panel>,
    pub curves: Vec<Curves>,
    pub drop_check: Option<DropCheck>,
    /// The headline figures of `panels`.
    pub headline: Headline,
    /// Each replicate's headline, with more than one (else none).
    pub replicates: Vec<Headline>,
    /// The variants' headlines, for a grid whose studies change parameters.
    pub sensitivity: Option<Sensitivity>,
}

/// What one shard of a folder holds.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct ShardCount {
    #[serde(serialize_with = "crate::sweep::as_text")]
    pub shard: crate::sweep::Shard,
    pub expected: usize,
    pub recorded: usize,
    pub missing: usize,
}

/// The runs each shard of the folder's split should hold and does: the
/// split of `layout`, else the one its records files name (`runs-K-of-N`),
/// else the whole.
fn shard_counts(dir: &Path, expected: &[RunKey], runs: &BTreeMap<String, Record>) -> Result<Vec<ShardCount>> {
    let from_files = || -> Result<Option<usize>> {
        let mut n = None;
        for e in std::fs::read_dir(dir).with_context(|| format!("cannot read sweep folder {}", dir.display()))? {
            let name = e?.file_name();
            let name = name.to_string_lossy();
            let of =
                name.strip_prefix("runs-").and_then(|r| r.strip_suffix(".jsonl")).and_then(|r| r.split_once("-of-"));
            if let Some(found) = of.and_then(|(_, n)| n.parse::<usize>().ok()) {
                n = Some(n.map_or(found, |m: usize| m.max(found)));
            }
        }
        Ok(n)
    };
    let n = match crate::sweep::Layout::read(dir)? {
        Some(l) => l.shards,
        None => from_files()?.unwrap_or(1),
    };
    Ok((1..=n)
        .map(|k| {
            let shard = crate::sweep::Shard { k, n };
            let mine: Vec<&RunKey> =
                expected.iter().enumerate().filter(|(i, _)| shard.takes(*i)).map(|(_, r)| r).collect();
            let recorded = mine.iter().filter(|r| runs.contains_key(&r.id())).count();
            ShardCount { shard, expected: mine.len(), recorded, missing: mine.len() - recorded }
        })
        .collect())
}

/// Where `x` is in `v`, pushed at the end if it was not there yet.
fn index_of<T: PartialEq>(v: &mut Vec<T>, x: T) -> usize {
    match v.iter().position(|y| *y == x) {
        Some(at) => at,
        None => {
            v.push(x);
            v.len() - 1
        }
    }
}

fn push_unique<T: PartialEq>(v: &mut Vec<T>, x: T) {
    index_of(v, x);
}

/// The label of a heat-map cell: its task and what differs from the
/// baseline.
pub fn label(spec: &RunKey, params: &Params) -> String {
    let base = RunKey::of(&RunConfig::new(params, spec.task, spec.comm, spec.robots, spec.work, spec.seed, spec.run));
    let mut s = spec.task.to_string();
    if spec.mass != base.mass {
        s += "_low_mass";
    }
    if spec.obstacles != base.obstacles {
        s += &format!("_obstacles_{}", spec.obstacles);
    }
    if spec.drop_rate != base.drop_rate {
        s += &format!("_drop_{}", spec.drop_rate);
    }
    if spec.comm_range != base.comm_range {
        s += &format!("_range_{}", spec.comm_range);
    }
    if spec.comm_delay != base.comm_delay {
        s += &format!("_delay_{}", spec.comm_delay);
    }
    if spec.kills > 0 {
        s += &format!("_kills_{}", spec.kills);
        if let Some(at) = spec.kill_step {
            s += &format!("_at_{at}");
        }
        if spec.restart {
            s += "_restart";
        }
    }
    if spec.max_steps != base.max_steps {
        s += &format!("_timeout_{}", spec.max_steps);
    }
    s
}

/// The figures of every recorded cell, by the cell's key.
type CellStats = BTreeMap<String, CellStat>;

/// The records of sweep folder `dir`, once each, by run key: every one a
/// run of `expected`, and two records of one run the same.
fn read_runs(dir: &Path, grid: &Grid, expected: &[RunKey]) -> Result<BTreeMap<String, Record>> {
    let expected_keys: BTreeSet<String> = expected.iter().map(RunKey::id).collect();
    let mut runs: BTreeMap<String, Record> = BTreeMap::new();
    for r in read_records(dir)? {
        let key = r.key.id();
        if !expected_keys.contains(&key) {
            bail!("{}: a record is not a run of grid '{}': {key}", dir.display(), grid.name);
        }
        match runs.get(&key) {
            Some(prev) if prev != &r => bail!(
                "{}: two records of run {key} disagree ({} steps, digest {} and {} steps, digest {})",
                dir.display(),
                prev.steps,
                prev.digest,
                r.steps,
                r.digest
            ),
            Some(_) => {}
            None => {
                runs.insert(key, r);
            }
        }
    }
    Ok(runs)
}

/// Each cell's figures, from its runs in key order.
fn cell_stats(runs: &BTreeMap<String, Record>) -> CellStats {
    let mut by_cell: BTreeMap<String, Vec<&Record>> = BTreeMap::new();
    for r in runs.values() {
        by_cell.entry(r.key.cell().id()).or_default().push(r);
    }
    by_cell.into_iter().map(|(k, rs)| (k, CellStat::of(&rs))).collect()
}

/// The heat-map panels and the fault studies' curves of `studies` in
/// replicate `replicate`, from the cells recorded.
pub fn figures(
    grid: &Grid,
    studies: &[&Study],
    params: &Params,
    replicate: u32,
    cells: &CellStats,
) -> Result<(Vec<Panel>, Vec<Curves>)> {
    let mut panels: Vec<Panel> = Vec::new();
    let mut curves: Vec<Curves> = Vec::new();
    for study in studies {
        let study_params = grid.study_params(study, params)?;
        let specs = grid.study_runs(study, params, replicate)?.into_iter().filter(|s| s.run == 0);
        match study.factor {
            None => specs.for_each(|spec| add_to_panels(&mut panels, spec, &study_params, cells)),
            Some(factor) => curves.extend(study_curves(study, factor, specs, cells)),
        }
    }
    panels.sort_by(|a, b| (a.task, &a.label).cmp(&(b.task, &b.label)));
    Ok((panels, curves))
}

/// Put the cell of `spec` (a run 0) into the panel of its label.
fn add_to_panels(panels: &mut Vec<Panel>, spec: RunKey, params: &Params, cells: &CellStats) {
    let label = label(&spec, params);
    let at = match panels.iter().position(|p| p.label == label) {
        Some(at) => at,
        None => {
            let task = spec.task;
            let (comms, robots, work) = (Vec::new(), Vec::new(), Vec::new());
            let (cells, specs) = (BTreeMap::new(), BTreeMap::new());
            panels.push(Panel { label, task, comms, robots, work, cells, specs });
            panels.len() - 1
        }
    };
    let p = &mut panels[at];
    push_unique(&mut p.comms, spec.comm);
    push_unique(&mut p.robots, spec.robots);
    push_unique(&mut p.work, spec.work);
    if let Some(s) = cells.get(&spec.cell().id()) {
        p.cells.insert((spec.comm, spec.robots, spec.work), *s);
    }
    p.specs.insert((spec.comm, spec.robots, spec.work), spec);
}

/// The curves of a fault study, one per task, from its cells (runs 0).
fn study_curves(study: &Study, factor: Factor, specs: impl Iterator<Item = RunKey>, cells: &CellStats) -> Vec<Curves> {
    let mut per_task: BTreeMap<Task, (Curves, PointCells)> = BTreeMap::new();
    for spec in specs {
        let (c, stats) = per_task.entry(spec.task).or_insert_with(|| {
            let c = Curves {
                study: study.name.clone(),
                factor,
                task: spec.task,
                values: Vec::new(),
                comms: Vec::new(),
                points: BTreeMap::new(),
                robots: Vec::new(),
                work: Vec::new(),
                restart: study.restart,
            };
            (c, BTreeMap::new())
        });
        let v = factor.of(&spec);
        let vi = index_of(&mut c.values, v);
        push_unique(&mut c.comms, spec.comm);
        push_unique(&mut c.robots, spec.robots);
        push_unique(&mut c.work, spec.work);
        if let Some(s) = cells.get(&spec.cell().id()) {
            stats.entry((spec.comm, vi)).or_default().push(*s);
        }
    }
    let mut out = Vec::new();
    for (_, (mut c, stats)) in per_task {
        for (k, cells) in stats {
            let est: Vec<Estimate> = cells.iter().map(|s| s.p).collect();
            let timeouts = cells.iter().map(|s| s.timeouts * s.p.n as f64).sum::<f64>()
                / cells.iter().map(|s| s.p.n as f64).sum::<f64>();
            c.points.insert(k, Point { p: Estimate::pooled(&est), timeouts, cells: cells.len() });
        }
        out.push(c);
    }
    out
}

impl Report {
    /// Read a sweep folder and work out every figure: the panels and curves
    /// of the protocol (replicate 0) of the studies that change no
    /// parameter, their headline, each replicate's headline (with more than
    /// one), and each variant's (with studies that change parameters).
    pub fn build(dir: &Path) -> Result<Report> {
        let manifest = Manifest::read(dir)?;
        let (grid, params) = (&manifest.grid, &manifest.params);
        let expected = grid.expand(params)?;
        let runs = read_runs(dir, grid, &expected)?;
        let cells = cell_stats(&runs);
        let baseline: Vec<&Study> = grid.studies.iter().filter(|s| !s.is_variant()).collect();
        let (panels, curves) = figures(grid, &baseline, params, 0, &cells)?;
        let headline = Headline::of(&panels);
        let replicates = match grid.replicates {
            1 => Vec::new(),
            n => (0..n)
                .map(|r| Ok(Headline::of(&figures(grid, &baseline, params, r, &cells)?.0)))
                .collect::<Result<Vec<_>>>()?,
        };
        let sensitivity = Sensitivity::build(grid, params, &headline, |studies| {
            Ok(Headline::of(&figures(grid, studies, params, 0, &cells)?.0))
        })?;
        let drop_check = drop_check(&runs);
        let shards = shard_counts(dir, &expected, &runs)?;
        Ok(Report {
            dir: dir.to_path_buf(),
            params: params.clone(),
            grid: grid.name.clone(),
            description: grid.description.clone(),
            base_seed: grid.seed,
            expected: expected.len(),
            recorded: runs.len(),
            shards,
            panels,
            curves,
            drop_check,
            headline,
            replicates,
            sensitivity,
        })
    }

    /// The summaries, as `fleet report --json` prints them: the headline
    /// ([`crate::report::summary::json`]) and, for a grid with variants,
    /// `sensitivity` ([`Sensitivity::json`]).
    ///
    /// It says `recorded` and `missing`; on partial data (runs missing) it
    /// also has `partial: true`, each shard's `expected`, `recorded` and
    /// `missing` (`shards`), and every conclusion `partial: true`, so that
    /// a complete folder's report is the same however it was sharded.
    pub fn json(&self) -> serde_json::Value {
        let mut out = serde_json::Map::new();
        out.insert("recorded".into(), self.recorded.into());
        out.insert("missing".into(), self.missing().into());
        if self.missing() > 0 {
            out.insert("partial".into(), true.into());
            out.insert("shards".into(), serde_json::to_value(&self.shards).expect("shard counts serialize"));
        }
        out.extend(crate::report::summary::json(&self.headline, &self.replicates));
        if self.missing() > 0
            && let Some(cs) = out.get_mut("conclusions").and_then(|c| c.as_array_mut())
        {
            for c in cs {
                c["partial"] = true.into();
            }
        }
        if let Some(s) = &self.sensitivity {
            out.insert("sensitivity".into(), s.json());
        }
        out.into()
    }

    /// "partial data: R of E runs", for what is computed on a folder with
    /// runs missing (none for a whole one).
    pub fn partial_note(&self) -> Option<String> {
        (self.missing() > 0).then(|| {
            format!(
                "partial data: {} of {} runs",
                crate::report::format::thousands(self.recorded),
                crate::report::format::thousands(self.expected)
            )
        })
    }

    /// The summary tables, in Markdown: ours beside the paper's.
    pub fn summary_markdown(&self) -> String {
        crate::report::summary::markdown(&self.headline, &self.replicates, self.base_seed)
    }

    /// Write REPORT.md, the tables and the figures into the folder (with
    /// `png`, each figure also as PNG).
    pub fn write(&self, png: bool) -> Result<Written> {
        let fonts = if png { Some(crate::report::figures::Fonts::system()?) } else { None };
        let dir = &self.dir;
        let (tables, figures) = (dir.join("tables"), dir.join("figures"));
        for d in [&tables, &figures] {
            std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
        }
        let mut written = Written { summary: self.summary_markdown(), ..Written::default() };
        let put = |path: PathBuf, text: String, w: &mut Written| -> Result<()> {
            std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
            w.tables += 1;
            Ok(())
        };
        if !self.panels.is_empty() {
            put(tables.join("cells.csv"), self.cells_csv(), &mut written)?;
            put(tables.join("ratios.csv"), self.ratios_csv(), &mut written)?;
            put(
                tables.join("summary.csv"),
                crate::report::summary::csv(&self.headline, &self.replicates),
                &mut written,
            )?;
            put(tables.join("summary.md"), written.summary.clone(), &mut written)?;
        }
        if !self.curves.is_empty() {
            put(tables.join("faults.csv"), self.faults_csv(), &mut written)?;
        }
        if let Some(sens) = &self.sensitivity {
            put(tables.join("sensitivity.md"), sens.markdown(), &mut written)?;
            put(tables.join("sensitivity.csv"), sens.csv(), &mut written)?;
        }
        let figs = self.draw(&figures)?;
        written.figures = figs.len();
        if let Some(fonts) = &fonts {
            for name in figs.values() {
                crate::report::figures::png(&figures.join(name), fonts)?;
            }
        }
        let md = self.markdown(&figs, &written.summary);
        let path = dir.join("REPORT.md");
        std::fs::write(&path, md).with_context(|| format!("cannot write {}", path.display()))?;
        written.report = path;
        Ok(written)
    }

    /// Draw every figure; returns their names, by what they show.
    fn draw(&self, dir: &Path) -> Result<BTreeMap<String, String>> {
        let mut out = BTreeMap::new();
        for p in &self.panels {
            let values = |f: &dyn Fn(usize, u32) -> Option<f64>| -> Values {
                p.robots.iter().map(|&i| p.work.iter().map(|&j| f(i, j)).collect()).collect()
            };
            for &c in &p.comms {
                let cell = |i, j| p.cells.get(&(c, i, j));
                let map = |title: String, values, scale, format| Heatmap {
                    title: format!("{}, {c}: {title}", p.label),
                    robots: &p.robots,
                    work: &p.work,
                    values,
                    scale,
                    format,
                };
                let maps = [
                    (
                        "performance",
                        map(
                            "performance P (mean steps)".into(),
                            values(&|i, j| cell(i, j).map(|s| s.p.mean)),
                            Scale::Sequential,
                            |v| format!("{v:.0}"),
                        ),
                    ),
                    (
                        "speedup",
                        map(
                            "speedup S = P[1,j] / (i P[i,j])".into(),
                            values(&|i, j| p.speedup(c, i, j)),
                            Scale::AroundOne,
                            |v| format!("{v:.2}"),
                        ),
                    ),
                    (
                        "timeouts",
                        map(
                            "runs timed out".into(),
                            values(&|i, j| cell(i, j).map(|s| s.timeouts)),
                            Scale::Sequential,
                            pct0,
                        ),
                    ),
                    (
                        "cost",
                        map(
                            format!("cost-aware performance {} N + P", crate::report::stats::COST_PER_ROBOT),
                            values(&|i, j| cell(i, j).map(|s| cost_aware(i, s.p.mean))),
                            Scale::Sequential,
                            |v| format!("{v:.0}"),
                        ),
                    ),
                ];
                for (what, map) in maps {
                    let name = format!("{}-{c}-{what}.svg", p.label);
                    heatmap(&dir.join(&name), &map)?;
                    out.insert(format!("{}/{c}/{what}", p.label), name);
                }
            }
            if let Some((i, j)) = p.example() {
                for &c in &p.comms {
                    let Some(spec) = p.specs.get(&(c, i, j)) else { continue };
                    let name = format!("{}-{c}-trajectory.svg", p.label);
                    trajectory(spec, &self.params, &dir.join(&name))?;
                    out.insert(format!("{}/{c}/trajectory", p.label), name);
                }
            }
            for (a, b) in p.pairs() {
                let pair = pair_name(a, b);
                let name = format!("{}-{pair}.svg", p.label);
                let map = Heatmap {
                    title: format!("{}: performance ratio {a} vs {b} (P_{b} / P_{a})", p.label),
                    robots: &p.robots,
                    work: &p.work,
                    values: values(&|i, j| p.ratio(a, b, i, j)),
                    scale: Scale::AroundOne,
                    format: |v| format!("{v:.2}"),
                };
                heatmap(&dir.join(&name), &map)?;
                out.insert(format!("{}/{pair}", p.label), name);
            }
        }
        for c in &self.curves {
            let series = |f: &dyn Fn(&Point) -> (f64, f64)| -> Vec<Series> {
                c.comms
                    .iter()
                    .map(|&comm| Series {
                        name: comm.to_string(),
                        points: c
                            .values
                            .iter()
                            .enumerate()
                            .filter_map(|(vi, &x)| {
                                c.points.get(&(comm, vi)).map(|pt| {
                                    let (y, e) = f(pt);
                                    (x, y, e)
                                })
                            })
                            .collect(),
                    })
                    .collect()
            };
            let charts = [
                Chart { y_label: "P (mean steps)".into(), series: series(&|pt| (pt.p.mean, pt.p.ci95)) },
                Chart { y_label: "runs timed out (%)".into(), series: series(&|pt| (pt.timeouts * 100.0, 0.0)) },
            ];
            let name = format!("{}-{}.svg", c.study, c.task);
            let title = c.title();
            curves(&dir.join(&name), &title, c.factor.label(), &charts)?;
            out.insert(format!("{}/{}", c.study, c.task), name);
        }
        Ok(out)
    }

    /// Runs of the grid without a record.
    pub fn missing(&self) -> usize {
        self.expected - self.recorded
    }
}

/// What `Report::write` wrote.
#[derive(Debug, Default, Serialize)]
pub struct Written {
    pub report: PathBuf,
    pub tables: usize,
    pub figures: usize,
    /// The summary tables (Markdown; empty without heat-map panels).
    pub summary: String,
}

/// Run `spec` again, recorded to a scratch file beside `out`, and draw it
/// from above.
fn trajectory(spec: &RunKey, params: &Params, out: &Path) -> Result<()> {
    let scratch = out.with_extension("mcap.part");
    let setup = crate::sim::Setup::new(spec.config()?, params.clone(), &[])?;
    let drawn = crate::record::run_recorded(
        crate::sim::Sim::new(setup)?,
        &scratch,
        fleet_monitor::recorder::Compression::Zstd,
        false,
    )
    .and_then(|_| Ok(fleet_monitor::plot::plot(&scratch, out, 640)?));
    let _ = std::fs::remove_file(&scratch);
    drawn.map(|_| ()).with_context(|| format!("cannot draw run {}", spec.id()))
}

/// Compare every run with drop rate 1.0 and communication with the same
/// run without communication (at drop rate 1.0 if the folder has it, else
/// at 0).
fn drop_check(runs: &BTreeMap<String, Record>) -> Option<DropCheck> {
    let mut check = DropCheck::default();
    for r in runs.values().filter(|r| r.key.drop_rate == 1.0 && r.key.comm != CommLevel::None) {
        let none = RunKey { comm: CommLevel::None, ..r.key.clone() };
        let reference = runs.get(&none.id()).or_else(|| runs.get(&RunKey { drop_rate: 0.0, ..none }.id()));
        let Some(reference) = reference else { continue };
        check.compared += 1;
        if reference.steps == r.steps && reference.digest == r.digest {
            check.identical += 1;
        } else if check.differing.len() < 5 {
            check.differing.push(format!("{} ({} vs {} steps)", r.key.id(), r.steps, reference.steps));
        }
    }
    (check.compared > 0).then_some(check)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::{Grid, MANIFEST};

    const GRID: &str = r#"
name = "hand"
seed = 1
runs = 2
[[study]]
name = "cells"
task = ["forage"]
comm = ["none", "goal"]
robots = [1, 2]
work = [1]
"#;

    /// A sweep folder holding hand-made records of `GRID`: steps by
    /// (comm, robots), two runs each.
    fn folder(name: &str, steps: &[(CommLevel, usize, [u32; 2])]) -> PathBuf {
        folder_of(name, GRID, |spec| {
            let (_, _, runs) = steps.iter().find(|(c, r, _)| *c == spec.comm && *r == spec.robots).unwrap();
            runs[spec.run as usize]
        })
    }

    /// A sweep folder of grid `text` whose every run took `steps(run)`.
    fn folder_of(name: &str, text: &str, steps: impl Fn(&RunKey) -> u32) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("fleet-report-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let grid = Grid::parse(text, "test").unwrap();
        let params = Params::builtin();
        let manifest = Manifest { fleet_version: "test".into(), grid: grid.clone(), params: params.clone() };
        std::fs::write(dir.join(MANIFEST), serde_json::to_string(&manifest).unwrap()).unwrap();
        let mut lines = String::new();
        for spec in grid.expand(&params).unwrap() {
            let steps = steps(&spec);
            let (completed, timed_out) = (steps < 8000, steps >= 8000);
            let r = Record { key: spec, steps, completed, timed_out, all_failed_at: None, digest: "0".into() };
            lines += &(serde_json::to_string(&r).unwrap() + "\n");
        }
        std::fs::write(dir.join("runs.jsonl"), lines).unwrap();
        dir
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn a_hand_made_sweep_gives_the_known_figures() {
        use CommLevel::{Goal, None};
        // P: none 1 robot 1100, 2 robots 600; goal 1100 and 440.
        let dir = folder(
            "known",
            &[(None, 1, [1000, 1200]), (None, 2, [500, 700]), (Goal, 1, [1000, 1200]), (Goal, 2, [400, 480])],
        );
        let report = Report::build(&dir).unwrap();
        assert_eq!((report.expected, report.recorded), (8, 8));
        let p = &report.panels[0];
        assert_eq!(p.label, "forage");
        let cell = p.cells[&(None, 1, 1)];
        assert_eq!(cell.p.mean, 1100.0);
        // sd of 1000, 1200 is 141.42; t(0.975, 1) = 12.7062.
        assert!(close(cell.p.ci95, 12.7062 * 20000f64.sqrt() / 2f64.sqrt()), "{}", cell.p.ci95);
        assert_eq!(cell.timeouts, 0.0);
        // S = P[1] / (i P[i]): none 1100 / 1200, goal 1100 / 880.
        assert!(close(p.speedup(None, 2, 1).unwrap(), 1100.0 / 1200.0));
        assert!(close(p.speedup(Goal, 2, 1).unwrap(), 1.25));
        // Goal vs none: 1100 / 1100 with one robot, 600 / 440 with two.
        assert!(close(p.ratio(Goal, None, 2, 1).unwrap(), 600.0 / 440.0));
        let json = report.json();
        // The speedup is no communication's alone (the paper's Table 2):
        // the goal level's 1.25 is beside it, never pooled into it.
        let s = &json["speedup"]["forage"];
        assert!(close(s["avg"].as_f64().unwrap(), 1100.0 / 1200.0), "{s}");
        assert!(close(s["best"].as_f64().unwrap(), 1100.0 / 1200.0));
        assert!(close(s["worst"].as_f64().unwrap(), 1100.0 / 1200.0));
        assert!(close(s["levels"]["goal"]["avg"].as_f64().unwrap(), 1.25), "{s}");
        assert_eq!(s["paper"]["avg"], 0.93, "{s}");
        // Over every cell, the one-robot cells' 0 dilutes the average; over
        // the cells with two robots or more it does not.
        let r = &json["ratios"]["forage"]["goal_vs_none"];
        assert!(close(r["avg"].as_f64().unwrap(), (600.0 / 440.0 - 1.0) / 2.0), "{r}");
        assert!(close(r["best"].as_f64().unwrap(), 600.0 / 440.0 - 1.0));
        assert!(close(r["worst"].as_f64().unwrap(), 0.0));
        assert!(close(r["avg_i2"].as_f64().unwrap(), 600.0 / 440.0 - 1.0), "{r}");
        assert!(close(r["worst_i2"].as_f64().unwrap(), 600.0 / 440.0 - 1.0), "{r}");
        assert!(close(r["paper"]["avg"].as_f64().unwrap(), 0.19), "{r}");
        // Only the pairs whose levels were run.
        assert_eq!(json["ratios"]["forage"].as_object().unwrap().len(), 1);
        let written = report.write(false).unwrap();
        let md = std::fs::read_to_string(&written.report).unwrap();
        assert!(md.contains("| forage | 0.92 | 0.92 | 0.92 | 0.93 / 1.15 / 0.64 | - | 1.25 |"), "{md}");
        assert!(
            md.contains("| forage | goal vs none | +18.2 % | +36.4 % | 0.0 % | +19 % / +59 % / -7 % | +36.4 % |"),
            "{md}"
        );
        let csv = std::fs::read_to_string(dir.join("tables/cells.csv")).unwrap();
        assert!(csv.contains("forage,forage,goal,2,1,2,440.00,"), "{csv}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn each_replicate_is_summed_up_from_its_own_records_and_the_first_is_the_protocol() {
        // No communication: one robot 1100 steps; two robots 600, 700, 800
        // in replicates 1-3 (seeds 1-3); goal always 10 % faster with two.
        let text = GRID.replace("runs = 2", "runs = 2\nreplicates = 3");
        let dir = folder_of("replicates", &text, |spec| match (spec.robots, spec.comm) {
            (1, _) => [1000, 1200][spec.run as usize],
            (_, CommLevel::None) => 500 + 100 * spec.seed as u32,
            _ => ((500 + 100 * spec.seed as u32) as f64 / 1.1).round() as u32,
        });
        let report = Report::build(&dir).unwrap();
        assert_eq!((report.expected, report.recorded, report.replicates.len()), (24, 24, 3));
        let speedups: Vec<f64> = [600.0, 700.0, 800.0].iter().map(|p| 1100.0 / (2.0 * p)).collect();
        let e = Estimate::of(&speedups);
        let json = report.json();
        let s = &json["speedup"]["forage"];
        assert!(close(s["avg"].as_f64().unwrap(), speedups[0]), "the first column is the protocol's: {s}");
        let avg = &s["replicates"]["avg"];
        assert_eq!(avg["n"], 3);
        assert!(close(avg["mean"].as_f64().unwrap(), e.mean), "{avg}");
        assert!(close(avg["ci95"][0].as_f64().unwrap(), e.mean - e.ci95), "{avg}");
        assert!(close(avg["ci95"][1].as_f64().unwrap(), e.mean + e.ci95), "{avg}");
        assert!(close(s["levels"]["none"]["replicates"]["best"]["mean"].as_f64().unwrap(), e.mean));
        let g = &json["ratios"]["forage"]["goal_vs_none"]["replicates"];
        assert!((g["avg_i2"]["mean"].as_f64().unwrap() - 0.1).abs() < 1e-3, "{g}");
        assert_eq!(
            (&json["conclusions"][0]["replicates_holding"], &json["conclusions"][0]["replicates"]),
            (&3.into(), &3.into())
        );
        let written = report.write(false).unwrap();
        let md = std::fs::read_to_string(&written.report).unwrap();
        assert!(
            md.contains("base seeds 1-3") && md.contains("mean of 3 replicates (95 % CI): average / best / worst"),
            "{md}"
        );
        assert!(md.contains(&format!("| forage | 0.92 | 0.92 | 0.92 | {:.2} ± {:.2} /", e.mean, e.ci95)), "{md}");
        assert!(md.contains("| holds | 3 of 3 |"), "{md}");
        let csv = std::fs::read_to_string(dir.join("tables/summary.csv")).unwrap();
        assert!(
            csv.contains(&format!(
                "forage,speedup_none,i>=2,0.9167,0.9167,0.9167,0.9300,1.1500,0.6400,3,{:.4},",
                e.mean
            )),
            "{csv}"
        );
        // The per-cell tables are the protocol's: seed 1's 600 steps.
        let cells = std::fs::read_to_string(dir.join("tables/cells.csv")).unwrap();
        assert!(cells.contains("forage,forage,none,2,1,2,600.00,") && !cells.contains(",700.00,"), "{cells}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_variant_gets_its_own_headline_and_no_figures() {
        // Baseline: two robots twice as fast as one; the variant: slower.
        let text = format!(
            "{GRID}[[study]]\nname = \"gain-double\"\nset = {{ \"schema.noise_gain_busy\" = 0.2 }}\ntask = [\"forage\"]\ncomm = [\"none\", \"goal\"]\nrobots = [1, 2]\nwork = [1]\n"
        );
        let dir = folder_of("variant", &text, |spec| match (spec.robots, spec.set.is_empty()) {
            (1, _) => 1000,
            (_, true) => 500,
            (_, false) => 1500,
        });
        let report = Report::build(&dir).unwrap();
        assert_eq!((report.expected, report.panels.len()), (16, 1));
        let json = report.json();
        assert!(close(json["speedup"]["forage"]["avg"].as_f64().unwrap(), 1.0), "the baseline's: {json}");
        let sens = &json["sensitivity"];
        assert_eq!(sens["rows"][0]["study"], "baseline");
        assert_eq!(sens["rows"][1]["study"], "gain-double");
        assert!(close(sens["rows"][1]["speedup"]["forage"].as_f64().unwrap(), 1000.0 / 3000.0), "{sens}");
        assert_eq!(sens["conclusions"][0]["robust"], false);
        assert_eq!(sens["conclusions"][0]["flipped_by"][0], "gain-double");
        let written = report.write(false).unwrap();
        let md = std::fs::read_to_string(&written.report).unwrap();
        assert!(md.contains("## Sensitivity of the chosen values"), "{md}");
        assert!(
            md.contains("holds at baseline, does not hold under gain-double (schema.noise_gain_busy = 0.2)"),
            "{md}"
        );
        assert!(dir.join("tables/sensitivity.md").exists() && dir.join("tables/sensitivity.csv").exists());
        // The figures are the baseline panel's alone.
        let svgs = std::fs::read_dir(dir.join("figures")).unwrap().count();
        assert_eq!(
            (svgs, written.figures),
            (2 * 5 + 1, 2 * 5 + 1),
            "none, goal: 4 maps and a trajectory each; one ratio"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn conclusions_are_read_from_the_figures_and_untested_without_their_panels() {
        use CommLevel::{Goal, None};
        let dir = folder(
            "conclusions",
            &[(None, 1, [1000, 1200]), (None, 2, [500, 700]), (Goal, 1, [1000, 1200]), (Goal, 2, [400, 480])],
        );
        let report = Report::build(&dir).unwrap();
        let c = crate::report::conclusions::check(&report.panels);
        let ids: String = c.iter().map(|c| c.id).collect();
        assert_eq!(ids, "abcdefghij");
        // (a): from one robot to two, P falls at both levels.
        assert_eq!(c[0].holds, Some(true), "{:?}", c[0]);
        assert!(c[0].figure.contains("100 % of 2 steps"), "{:?}", c[0]);
        // One work level: (b) has nothing to compare; and this sweep has
        // no consume, graze, low-mass panel nor the state level.
        for untested in &c[1..] {
            assert_eq!(untested.holds, Option::None, "{untested:?}");
        }
        let json = report.json();
        assert_eq!(json["conclusions"][0]["holds"], true);
        assert_eq!(json["conclusions"][9]["id"], "j");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn timeouts_count_at_the_timeout_and_as_a_share() {
        use CommLevel::{Goal, None};
        let dir = folder(
            "timeouts",
            &[(None, 1, [8000, 1000]), (None, 2, [500, 700]), (Goal, 1, [8000, 8000]), (Goal, 2, [400, 480])],
        );
        let report = Report::build(&dir).unwrap();
        let p = &report.panels[0];
        assert_eq!(p.cells[&(None, 1, 1)].p.mean, 4500.0);
        assert_eq!(p.cells[&(None, 1, 1)].timeouts, 0.5);
        assert_eq!(p.cells[&(Goal, 1, 1)].timeouts, 1.0);
        // Two equal values: no spread.
        assert_eq!(p.cells[&(Goal, 1, 1)].p.ci95, 0.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_run_whose_robots_all_failed_counts_as_a_timeout() {
        let spec = RunKey::of(&RunConfig::new(&Params::builtin(), Task::Forage, CommLevel::None, 2, 1, 1, 0));
        let done = Record {
            key: spec.clone(),
            steps: 1000,
            completed: true,
            timed_out: false,
            all_failed_at: None,
            digest: "0".into(),
        };
        let lost = Record { steps: 20, completed: false, all_failed_at: Some(20), ..done.clone() };
        assert!(lost.failed() && !done.failed());
        assert_eq!((lost.performance_steps(), done.performance_steps()), (spec.max_steps, 1000));
        let cell = CellStat::of(&[&done, &lost]);
        assert_eq!(cell.p.mean, (1000 + spec.max_steps) as f64 / 2.0);
        assert_eq!(cell.timeouts, 0.5);
        // Its record has the key; the others do not.
        let json = |r: &Record| serde_json::to_string(r).unwrap();
        assert!(json(&lost).contains(r#""timed_out":false,"all_failed_at":20,"digest""#), "{}", json(&lost));
        assert!(!json(&done).contains("all_failed_at"));
        assert_eq!(serde_json::from_str::<Record>(&json(&lost)).unwrap(), lost);
    }

    #[test]
    fn records_that_disagree_or_belong_elsewhere_are_refused() {
        use CommLevel::{Goal, None};
        let dir = folder(
            "refused",
            &[(None, 1, [1000, 1200]), (None, 2, [500, 700]), (Goal, 1, [1000, 1200]), (Goal, 2, [400, 480])],
        );
        let text = std::fs::read_to_string(dir.join("runs.jsonl")).unwrap();
        let first = text.lines().next().unwrap();
        // The same run again, with another result, in another shard's file.
        std::fs::write(dir.join("runs-2-of-2.jsonl"), first.replace("\"steps\":1000", "\"steps\":999") + "\n").unwrap();
        let e = format!("{:#}", Report::build(&dir).unwrap_err());
        assert!(e.contains("disagree") && e.contains("999"), "{e}");
        // A run of another grid.
        std::fs::write(dir.join("runs-2-of-2.jsonl"), first.replace("\"work\":1", "\"work\":5") + "\n").unwrap();
        let e = format!("{:#}", Report::build(&dir).unwrap_err());
        assert!(e.contains("not a run of grid 'hand'"), "{e}");
        // The same record twice is one run.
        std::fs::write(dir.join("runs-2-of-2.jsonl"), first.to_string() + "\n").unwrap();
        assert_eq!(Report::build(&dir).unwrap().recorded, 8);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
