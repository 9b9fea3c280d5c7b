//! The report's figures as values: cells summed up, heat-map panels of
//! cells by communication level, robots and work level, and the curves of
//! the fault studies.

use super::stats::{Estimate, Summary, ratio, speedup};
use crate::sweep::{Factor, Record, RunKey};
use fleet_core::config::{CommLevel, Task};
use serde::Serialize;
use std::collections::BTreeMap;

/// The pairs of communication levels compared, A vs B.
pub const PAIRS: [(CommLevel, CommLevel); 3] =
    [(CommLevel::State, CommLevel::None), (CommLevel::Goal, CommLevel::None), (CommLevel::Goal, CommLevel::State)];

pub fn pair_name(a: CommLevel, b: CommLevel) -> String {
    format!("{a}_vs_{b}")
}

/// The runs of one cell, summed up. A run in which every robot failed
/// counts as one that timed out: it could only have run to the timeout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CellStat {
    /// Performance `P`: the mean of the runs' steps (the timeout for a run
    /// that timed out), with its interval.
    pub p: Estimate,
    /// Share of the runs that timed out.
    pub timeouts: f64,
}

impl CellStat {
    pub fn of(records: &[&Record]) -> CellStat {
        let steps: Vec<f64> = records.iter().map(|r| r.performance_steps() as f64).collect();
        let timeouts = records.iter().filter(|r| r.failed()).count() as f64 / records.len() as f64;
        CellStat { p: Estimate::of(&steps), timeouts }
    }
}

/// Heat-map panels: one label (task and fixed setting), cells by
/// communication level, robots and work level.
#[derive(Clone, Debug)]
pub struct Panel {
    pub label: String,
    pub task: Task,
    pub comms: Vec<CommLevel>,
    pub robots: Vec<usize>,
    pub work: Vec<u32>,
    pub cells: BTreeMap<(CommLevel, usize, u32), CellStat>,
    /// The configuration of each cell (its run 0).
    pub specs: BTreeMap<(CommLevel, usize, u32), RunKey>,
}

impl Panel {
    pub fn p(&self, comm: CommLevel, robots: usize, work: u32) -> Option<f64> {
        self.cells.get(&(comm, robots, work)).map(|c| c.p.mean)
    }

    /// `S[i,j]`, where the one-robot cell of the same work level exists.
    pub fn speedup(&self, comm: CommLevel, robots: usize, work: u32) -> Option<f64> {
        Some(speedup(self.p(comm, 1, work)?, self.p(comm, robots, work)?, robots))
    }

    /// The performance ratio of `a` vs `b` in one cell.
    pub fn ratio(&self, a: CommLevel, b: CommLevel, robots: usize, work: u32) -> Option<f64> {
        Some(ratio(self.p(a, robots, work)?, self.p(b, robots, work)?))
    }

    /// The cell whose run 0 the report draws from above: the largest team
    /// at the middle work level.
    pub fn example(&self) -> Option<(usize, u32)> {
        Some((*self.robots.iter().max()?, self.work[self.work.len() / 2]))
    }

    /// The pairs both of whose levels this panel has.
    pub fn pairs(&self) -> Vec<(CommLevel, CommLevel)> {
        PAIRS.iter().copied().filter(|(a, b)| self.comms.contains(a) && self.comms.contains(b)).collect()
    }

    pub(crate) fn grid(&self) -> impl Iterator<Item = (usize, u32)> + '_ {
        self.robots.iter().flat_map(|&i| self.work.iter().map(move |&j| (i, j)))
    }

    /// The speedup over level `comm`'s cells with two robots or more (the
    /// paper's Table 2 is this at no communication; the levels are never
    /// pooled).
    pub fn speedup_summary(&self, comm: CommLevel) -> Option<Summary> {
        Summary::of(self.grid().filter(|&(i, _)| i >= 2).filter_map(|(i, j)| self.speedup(comm, i, j)))
    }

    /// The improvement (ratio - 1) of `a` vs `b` over the cells with at
    /// least `min_robots` robots: 1 for every cell (the paper's "all cases
    /// tested"), 2 for those where communication can act (with one robot
    /// every ratio is exactly 1).
    pub fn improvement_summary(&self, a: CommLevel, b: CommLevel, min_robots: usize) -> Option<Summary> {
        let cells = self.grid().filter(|&(i, _)| i >= min_robots);
        Summary::of(cells.filter_map(|(i, j)| self.ratio(a, b, i, j)).map(|r| r - 1.0))
    }
}

/// One point of a fault study's curve.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Point {
    /// The mean `P` over the cells, with its interval.
    pub p: Estimate,
    /// Share of all the runs at this point that timed out.
    pub timeouts: f64,
    pub cells: usize,
}

/// A fault study of one task: curves per communication level.
#[derive(Clone, Debug)]
pub struct Curves {
    pub study: String,
    pub factor: Factor,
    pub task: Task,
    pub values: Vec<f64>,
    pub comms: Vec<CommLevel>,
    /// By level and index into `values`.
    pub points: BTreeMap<(CommLevel, usize), Point>,
    /// What the study's cells share: robots and work levels.
    pub robots: Vec<usize>,
    pub work: Vec<u32>,
    pub restart: bool,
}

impl Curves {
    pub fn title(&self) -> String {
        if self.study == self.factor.name() {
            format!("{}: {}", self.task, self.factor.label())
        } else {
            format!("{}: {} ({})", self.task, self.factor.label(), self.study.replace('_', " "))
        }
    }
}
