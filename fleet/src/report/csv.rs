//! The report's CSV tables: every cell, every ratio, every point of the
//! fault curves.

use super::Report;
use super::format::{finite, value};
use super::panel::pair_name;
use super::stats::cost_aware;
use std::fmt::Write as _;

impl Report {
    pub(super) fn cells_csv(&self) -> String {
        let mut s = String::from("label,task,comm,robots,work,runs,P,ci95,sd,timeouts,speedup,cost_aware\n");
        for p in &self.panels {
            for &c in &p.comms {
                for (i, j) in p.grid() {
                    let Some(cell) = p.cells.get(&(c, i, j)) else { continue };
                    let sp = p.speedup(c, i, j).map(|v| format!("{v:.4}")).unwrap_or_default();
                    let _ = writeln!(
                        s,
                        "{},{},{c},{i},{j},{},{:.2},{},{:.2},{:.4},{sp},{:.2}",
                        p.label,
                        p.task,
                        cell.p.n,
                        cell.p.mean,
                        finite(cell.p.ci95, 2),
                        cell.p.sd,
                        cell.timeouts,
                        cost_aware(i, cell.p.mean)
                    );
                }
            }
        }
        s
    }

    pub(super) fn ratios_csv(&self) -> String {
        let mut s = String::from("label,pair,robots,work,ratio,improvement\n");
        for p in &self.panels {
            for (a, b) in p.pairs() {
                for (i, j) in p.grid() {
                    if let Some(r) = p.ratio(a, b, i, j) {
                        let _ = writeln!(s, "{},{},{i},{j},{r:.4},{:.4}", p.label, pair_name(a, b), r - 1.0);
                    }
                }
            }
        }
        s
    }

    pub(super) fn faults_csv(&self) -> String {
        let mut s = String::from("study,factor,task,comm,value,cells,runs,P,ci95,timeouts\n");
        for c in &self.curves {
            for &comm in &c.comms {
                for (vi, v) in c.values.iter().enumerate() {
                    let Some(pt) = c.points.get(&(comm, vi)) else { continue };
                    let _ = writeln!(
                        s,
                        "{},{},{},{comm},{},{},{},{:.2},{},{:.4}",
                        c.study,
                        c.factor.name(),
                        c.task,
                        value(*v),
                        pt.cells,
                        pt.p.n,
                        pt.p.mean,
                        finite(pt.p.ci95, 2),
                        pt.timeouts
                    );
                }
            }
        }
        s
    }
}
