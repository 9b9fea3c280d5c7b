//! REPORT.md: the introduction, the summaries, each panel's tables and
//! figures, the fault curves.

use super::Report;
use super::format::{p_text, thousands, value};
use super::panel::{Panel, pair_name};
use crate::sweep::Factor;
use std::collections::BTreeMap;
use std::fmt::Write as _;

impl Report {
    /// REPORT.md, with the figures drawn and the summary tables.
    pub(super) fn markdown(&self, figs: &BTreeMap<String, String>, summary: &str) -> String {
        let mut s = self.intro();
        if !self.panels.is_empty() {
            s += "## Summary\n\nThe reproduction's summaries beside those Balch and Arkin (1994) published (`params/published.toml`; shown for comparison only: no parameter is chosen from them).\n\n";
            s += summary;
            s += "\n";
        }
        if let Some(sens) = &self.sensitivity {
            s += "## Sensitivity of the chosen values\n\n";
            s += &sens.markdown();
            s += "\n";
        }
        for p in &self.panels {
            s += &self.panel_markdown(p, figs);
        }
        s += &self.curves_markdown(figs);
        match self.partial_note() {
            None => s,
            Some(note) => mark_partial(&s, &note),
        }
    }

    /// The title, what the folder holds, and the definitions.
    pub(super) fn intro(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Report: sweep `{}`\n", self.grid);
        if !self.description.is_empty() {
            let _ = writeln!(s, "{}\n", self.description);
        }
        let missing = self.missing();
        let _ = writeln!(
            s,
            "{} of the grid's {} runs are recorded{}. Made by `fleet report` from the records in this folder (`runs*.jsonl`); the grid and the parameter set are in `sweep.json`. Tables: `tables/` (CSV{}); figures: `figures/` (SVG).\n",
            thousands(self.recorded),
            thousands(self.expected),
            if missing > 0 {
                format!(" (**{} missing**: the figures below use what there is)", thousands(missing))
            } else {
                String::new()
            },
            match (self.panels.is_empty(), self.sensitivity.is_some()) {
                (true, false) => "",
                (false, false) => "; the summaries also as Markdown, `summary.md`",
                (true, true) => "; the sensitivity table also as Markdown, `sensitivity.md`",
                (false, true) =>
                    "; the summaries and the sensitivity table also as Markdown, `summary.md` and `sensitivity.md`",
            }
        );
        let _ = writeln!(
            s,
            "Definitions (experiments.md): `P` is the mean of a cell's steps ({} for a run that timed out), with the half-width of its 95 % confidence interval (Student's t); speedup `S[i,j] = P[1,j] / (i P[i,j])` (1: linear); cost-aware performance `{} N + P`; the performance ratio of A vs B is `P_B / P_A`, and the improvement is the ratio minus one. Lower `P` is better.\n",
            self.params.world.max_steps.value,
            crate::report::stats::COST_PER_ROBOT
        );
        s
    }

    /// One panel's tables and figures.
    pub(super) fn panel_markdown(&self, p: &Panel, figs: &BTreeMap<String, String>) -> String {
        let mut s = String::new();
        {
            let _ = writeln!(s, "## {}\n", p.label);
            for &c in &p.comms {
                let _ = writeln!(s, "### {}, communication {c}\n", p.label);
                s += "Performance `P` ± 95 % interval (runs timed out, if any):\n\n";
                s += &self.table(p, |i, j| {
                    let cell = p.cells.get(&(c, i, j))?;
                    Some(p_text(&cell.p, cell.timeouts))
                });
                s += "\nSpeedup `S`:\n\n";
                s += &self.table(p, |i, j| p.speedup(c, i, j).map(|v| format!("{v:.2}")));
                s += "\n";
                for what in ["performance", "speedup", "timeouts", "cost"] {
                    if let Some(f) = figs.get(&format!("{}/{c}/{what}", p.label)) {
                        let _ = write!(s, "![{what}](figures/{f}) ");
                    }
                }
                s += "\n\n";
                if let (Some(f), Some((i, j))) = (figs.get(&format!("{}/{c}/trajectory", p.label)), p.example()) {
                    let _ = writeln!(
                        s,
                        "Run 0 of {i} robots at work level {j}, from above: obstacles, attractors where they started, home base, each robot's path, dashed while it wanders:\n\n![trajectory](figures/{f})\n"
                    );
                }
            }
            for (a, b) in p.pairs() {
                let pair = pair_name(a, b);
                let _ = writeln!(
                    s,
                    "### {}, {a} vs {b}\n\nPerformance ratio `P_{b} / P_{a}` (above 1: {a} is better):\n",
                    p.label
                );
                s += &self.table(p, |i, j| p.ratio(a, b, i, j).map(|v| format!("{v:.2}")));
                if let Some(f) = figs.get(&format!("{}/{pair}", p.label)) {
                    let _ = writeln!(s, "\n![{pair}](figures/{f})");
                }
                s += "\n";
            }
        }
        s
    }

    /// The fault studies' tables and figures.
    pub(super) fn curves_markdown(&self, figs: &BTreeMap<String, String>) -> String {
        let mut s = String::new();
        if !self.curves.is_empty() {
            s += "## Fault studies\n\n";
            s += "Each point: the mean `P` over the study's cells (each cell weighing the same) ± its 95 % interval, and the share of all its runs that timed out.\n\n";
            if let Some(d) = &self.drop_check {
                let _ = writeln!(
                    s,
                    "Drop rate 1.0 against no communication, run by run (steps and trajectory digest): **{} of {} identical**.{}\n",
                    thousands(d.identical),
                    thousands(d.compared),
                    if d.differing.is_empty() {
                        String::new()
                    } else {
                        format!(" Differing: {}", d.differing.join("; "))
                    }
                );
            }
        }
        for c in &self.curves {
            let robots: Vec<String> = c.robots.iter().map(|r| r.to_string()).collect();
            let work: Vec<String> = c.work.iter().map(|r| r.to_string()).collect();
            let _ = writeln!(
                s,
                "### {}\n\nCells: robots {}, work levels {}{}.\n",
                c.title(),
                robots.join(", "),
                work.join(", "),
                if c.factor == Factor::Kills {
                    if c.restart { "; killed agents restart" } else { "; killed agents stay dead" }
                } else {
                    ""
                }
            );
            let head: Vec<String> = c.values.iter().map(|&v| value(v)).collect();
            let _ = writeln!(s, "| comm | {} |\n| --- |{}", head.join(" | "), " ---: |".repeat(head.len()));
            for &comm in &c.comms {
                let row: Vec<String> = (0..c.values.len())
                    .map(|vi| match c.points.get(&(comm, vi)) {
                        Some(pt) => p_text(&pt.p, pt.timeouts),
                        None => "-".into(),
                    })
                    .collect();
                let _ = writeln!(s, "| {comm} | {} |", row.join(" | "));
            }
            if let Some(f) = figs.get(&format!("{}/{}", c.study, c.task)) {
                let _ = writeln!(s, "\n![{} {}](figures/{f})", c.study, c.task);
            }
            s += "\n";
        }
        s
    }

    /// A Markdown table robots x work levels.
    pub(super) fn table(&self, p: &Panel, cell: impl Fn(usize, u32) -> Option<String>) -> String {
        let head: Vec<String> = p.work.iter().map(|j| format!("j={j}")).collect();
        let mut s = format!("| robots | {} |\n| ---: |{}\n", head.join(" | "), " ---: |".repeat(head.len()));
        for &i in &p.robots {
            let row: Vec<String> = p.work.iter().map(|&j| cell(i, j).unwrap_or_else(|| "-".into())).collect();
            let _ = writeln!(s, "| {i} | {} |", row.join(" | "));
        }
        s
    }
}

/// `md` with every figure, and the conclusions' table, marked as computed
/// on partial data (`note`).
fn mark_partial(md: &str, note: &str) -> String {
    let mut out = String::with_capacity(md.len() + 4096);
    let mut in_conclusions = false;
    for line in md.lines() {
        let conclusions_header = line.starts_with("| | the paper's conclusion |");
        if conclusions_header && !in_conclusions {
            let _ = writeln!(out, "**On {note}**: a conclusion may turn when the missing runs are in.\n");
        }
        in_conclusions = conclusions_header || (in_conclusions && line.starts_with('|'));
        out += line;
        if line.contains("](figures/") {
            let _ = write!(out, " *({note})*");
        }
        out += "\n";
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn partial_data_marks_every_figure_and_the_conclusions() {
        let md = "intro\n\n![a](figures/a.svg) ![b](figures/b.svg)\n\n| | the paper's conclusion | here |\n| --- | --- | --- |\n| (a) | x | holds |\n\nafter\n";
        let out = super::mark_partial(md, "partial data: 1 of 2 runs");
        assert_eq!(out.matches("*(partial data: 1 of 2 runs)*").count(), 1, "{out}");
        assert!(out.contains("**On partial data: 1 of 2 runs**: a conclusion may turn"), "{out}");
        assert!(out.find("**On partial").unwrap() < out.find("| | the paper's").unwrap());
    }
}
