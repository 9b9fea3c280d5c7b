//! The sensitivity of the report's headline to the chosen values: for a
//! grid whose studies change parameters (`set`), the headline of each
//! variant of the model (the studies that change the same values alike)
//! beside the baseline's (the studies that change none), and per
//! conclusion whether it holds under every variant (robust) or which
//! values flip it (the value's, not the model's). Written as the report's
//! sensitivity section, `tables/sensitivity.md` and `.csv`, and
//! `fleet report --json`'s `sensitivity`.
//!
//! The headlines are [`Headline`]s made from each variant's records alone,
//! of its protocol (replicate 0); this module only lays them side by side.

use super::summary::Headline;
use crate::sweep::{Grid, Study};
use anyhow::Result;
use fleet_core::config::CommLevel;
use fleet_core::params::{Overrides, Params, show};
use serde::Serialize;
use std::fmt::Write as _;

/// The row name of the studies that change no value.
pub const BASELINE: &str = "baseline";

/// One variant of the model, or the baseline.
#[derive(Clone, Debug)]
pub struct Row {
    /// The name of its first study (`baseline` for the baseline).
    pub study: String,
    /// The values it changes (none for the baseline).
    pub set: Overrides,
    pub headline: Headline,
}

/// What one conclusion does across the rows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    pub id: char,
    pub claim: &'static str,
    /// Tested in some row, and the same in every row that tests it.
    pub robust: Option<bool>,
    /// The verdict of the reference row (the baseline, or the first row
    /// that tests it).
    pub holds: Option<bool>,
    /// The rows whose verdict differs from the reference's.
    pub flipped_by: Vec<String>,
}

/// The sensitivity section of a report.
#[derive(Clone, Debug)]
pub struct Sensitivity {
    /// The baseline first (if the grid has studies without `set`), then
    /// each variant in the grid's order.
    pub rows: Vec<Row>,
    /// The values the grid leaves alone on purpose, with the reason.
    pub not_run: Vec<(String, String)>,
    /// Each changed value's text in the sweep's parameter set, by name.
    baseline_values: Vec<(String, String)>,
    base_seed: u64,
}

/// The studies of `grid` by variant: its baseline studies (those that
/// change nothing) first, then one group per distinct `set`, in the
/// grid's order.
pub fn variants(grid: &Grid) -> Vec<(Overrides, Vec<&Study>)> {
    let mut out: Vec<(Overrides, Vec<&Study>)> = vec![(Overrides::new(), Vec::new())];
    for s in &grid.studies {
        match out.iter_mut().find(|(set, _)| *set == s.set) {
            Some((_, studies)) => studies.push(s),
            None => out.push((s.set.clone(), vec![s])),
        }
    }
    out.retain(|(_, studies)| !studies.is_empty());
    out
}

impl Sensitivity {
    /// The section of a grid with variants (`None` without), with each
    /// group's headline made by `headline` from its studies.
    pub fn build(
        grid: &Grid,
        params: &Params,
        baseline: &Headline,
        headline: impl Fn(&[&Study]) -> Result<Headline>,
    ) -> Result<Option<Sensitivity>> {
        if !grid.studies.iter().any(Study::is_variant) {
            return Ok(None);
        }
        let mut rows = Vec::new();
        let mut baseline_values = Vec::new();
        for (set, studies) in variants(grid) {
            if set.is_empty() {
                rows.push(Row { study: BASELINE.into(), set, headline: baseline.clone() });
                continue;
            }
            for name in set.keys() {
                if !baseline_values.iter().any(|(n, _)| n == name) {
                    let text = params.value(name).map_or("-".into(), |v| show(&v));
                    baseline_values.push((name.clone(), text));
                }
            }
            rows.push(Row { study: studies[0].name.clone(), set, headline: headline(&studies)? });
        }
        let not_run = grid.not_run.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        Ok(Some(Sensitivity { rows, not_run, baseline_values, base_seed: grid.seed }))
    }

    /// Every conclusion's verdict across the rows, in the order (a)-(j).
    pub fn verdicts(&self) -> Vec<Verdict> {
        let Some(first) = self.rows.first() else { return Vec::new() };
        first
            .headline
            .conclusions
            .iter()
            .map(|c| {
                let tested: Vec<(&Row, bool)> =
                    self.rows.iter().filter_map(|r| Some((r, r.headline.holds(c.id)?))).collect();
                let reference = tested.iter().find(|(r, _)| r.set.is_empty()).or(tested.first()).map(|&(_, v)| v);
                let flipped_by: Vec<String> = match reference {
                    Some(v) => tested.iter().filter(|(_, w)| *w != v).map(|(r, _)| r.study.clone()).collect(),
                    None => Vec::new(),
                };
                let robust = reference.map(|_| flipped_by.is_empty());
                Verdict { id: c.id, claim: c.claim, robust, holds: reference, flipped_by }
            })
            .collect()
    }

    /// The panel labels and pairs the rows have, in order of appearance.
    fn columns(&self) -> (Vec<String>, Vec<(String, String)>) {
        let (mut labels, mut pairs) = (Vec::new(), Vec::new());
        for r in &self.rows {
            for p in &r.headline.panels {
                if p.speedup(CommLevel::None).is_some() && !labels.contains(&p.label) {
                    labels.push(p.label.clone());
                }
                for pair in &p.pairs {
                    let key = (p.label.clone(), pair.name());
                    if !pairs.contains(&key) {
                        pairs.push(key);
                    }
                }
            }
        }
        (labels, pairs)
    }

    /// A row's changed names, their baseline values and its values.
    fn described(&self, r: &Row) -> [String; 3] {
        if r.set.is_empty() {
            return ["-".into(), "-".into(), "-".into()];
        }
        let base =
            |name: &String| self.baseline_values.iter().find(|(n, _)| n == name).map_or("-".into(), |(_, v)| v.clone());
        [
            r.set.keys().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", "),
            r.set.keys().map(base).collect::<Vec<_>>().join(", "),
            r.set.values().map(show).collect::<Vec<_>>().join(", "),
        ]
    }

    /// A row's headline figures, in the order of `columns`.
    fn figures(r: &Row, labels: &[String], pairs: &[(String, String)]) -> Vec<Option<f64>> {
        let h = &r.headline;
        let speedups = labels.iter().map(|l| Some(h.panel(l)?.speedup(CommLevel::None)?.avg));
        let gains = pairs.iter().map(|(l, p)| Some(h.panel(l)?.pair(p)?.all.avg));
        speedups.chain(gains).collect()
    }

    /// The section, in Markdown (REPORT.md and `tables/sensitivity.md`).
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "Each row is the protocol (base seed {}) with the values in `set` moved and everything else at baseline: the no-communication speedup average over the cells with two robots or more (`S`), and each improvement's average over every cell. Figures and per-cell tables elsewhere in this report are the baseline's alone: none is drawn for the variants.\n\n",
            self.base_seed
        );
        let (labels, pairs) = self.columns();
        let head: Vec<String> = labels
            .iter()
            .map(|l| format!("S {l}"))
            .chain(pairs.iter().map(|(l, p)| format!("{l} {}", p.replace('_', " "))))
            .collect();
        let _ = writeln!(s, "| study | value | baseline | alternative | {} |", head.join(" | "));
        let _ = writeln!(s, "| --- | --- | ---: | ---: |{}", " ---: |".repeat(head.len()));
        for r in &self.rows {
            let [names, base, alt] = self.described(r);
            let cells: Vec<String> = Self::figures(r, &labels, &pairs)
                .into_iter()
                .enumerate()
                .map(|(k, v)| match v {
                    None => "-".into(),
                    Some(v) if k < labels.len() => format!("{v:.2}"),
                    Some(v) => super::format::pct(v),
                })
                .collect();
            let _ = writeln!(s, "| {} | {names} | {base} | {alt} | {} |", r.study, cells.join(" | "));
        }
        s += &self.conclusions_markdown();
        if !self.not_run.is_empty() {
            s += "\nValues not run, each with the reason:\n\n";
            for (name, why) in &self.not_run {
                let _ = writeln!(s, "- `{name}`: {why}");
            }
        }
        s
    }

    fn conclusions_markdown(&self) -> String {
        let verdicts = self.verdicts();
        let ids: Vec<String> = verdicts.iter().map(|v| format!("({})", v.id)).collect();
        let mut s = String::from("\nThe paper's conclusions under each (✓ holds, ✗ does not hold, – not tested):\n\n");
        let _ = writeln!(s, "| study | {} |", ids.join(" | "));
        let _ = writeln!(s, "| --- |{}", " :---: |".repeat(ids.len()));
        for r in &self.rows {
            let marks: Vec<&str> = verdicts
                .iter()
                .map(|v| match r.headline.holds(v.id) {
                    Some(true) => "✓",
                    Some(false) => "✗",
                    None => "–",
                })
                .collect();
            let _ = writeln!(s, "| {} | {} |", r.study, marks.join(" | "));
        }
        s += "\n";
        for v in &verdicts {
            let _ = writeln!(s, "- ({}) {}: {}", v.id, v.claim, self.verdict_text(v));
        }
        s
    }

    fn verdict_text(&self, v: &Verdict) -> String {
        let word = |holds: bool| if holds { "holds" } else { "does not hold" };
        match (v.robust, v.holds) {
            (Some(true), Some(true)) => "robust: holds under every alternative.".into(),
            (Some(true), Some(false)) => "robust: does not hold under any alternative.".into(),
            (Some(false), Some(h)) => {
                let at = if self.rows.first().is_some_and(|r| r.set.is_empty()) {
                    "at baseline"
                } else {
                    "in the first row"
                };
                let by: Vec<String> = v
                    .flipped_by
                    .iter()
                    .map(|name| {
                        let r = self.rows.iter().find(|r| &r.study == name).expect("a row of the table");
                        let set: Vec<String> = r.set.iter().map(|(k, x)| format!("{k} = {}", show(x))).collect();
                        format!("{name} ({})", set.join(", "))
                    })
                    .collect();
                format!("the value's, not the model's: {} {at}, {} under {}.", word(h), word(!h), by.join(", "))
            }
            _ => "not tested.".into(),
        }
    }

    /// `tables/sensitivity.csv`: one row per row of the table; a
    /// conclusion is 1 (holds), 0 (does not) or empty (not tested).
    pub fn csv(&self) -> String {
        let (labels, pairs) = self.columns();
        let verdicts = self.verdicts();
        let mut s = String::from("study,value,baseline,alternative");
        for l in &labels {
            let _ = write!(s, ",speedup_{l}");
        }
        for (l, p) in &pairs {
            let _ = write!(s, ",{l}_{p}");
        }
        for v in &verdicts {
            let _ = write!(s, ",{}", v.id);
        }
        s += "\n";
        for r in &self.rows {
            let [names, base, alt] = self.described(r).map(|t| csv_field(&t.replace('`', "")));
            let _ = write!(s, "{},{names},{base},{alt}", r.study);
            for v in Self::figures(r, &labels, &pairs) {
                let _ = write!(s, ",{}", v.map(|v| format!("{v:.4}")).unwrap_or_default());
            }
            for v in &verdicts {
                let _ = write!(s, ",{}", r.headline.holds(v.id).map_or("", |h| if h { "1" } else { "0" }));
            }
            s += "\n";
        }
        s
    }

    /// `fleet report --json`'s `sensitivity`.
    pub fn json(&self) -> serde_json::Value {
        let (labels, pairs) = self.columns();
        let rows: Vec<serde_json::Value> = self
            .rows
            .iter()
            .map(|r| {
                let h = &r.headline;
                let speedup: serde_json::Map<String, serde_json::Value> = labels
                    .iter()
                    .filter_map(|l| Some((l.clone(), h.panel(l)?.speedup(CommLevel::None)?.avg.into())))
                    .collect();
                let mut improvement = serde_json::Map::new();
                for (l, p) in &pairs {
                    if let Some(pair) = h.panel(l).and_then(|x| x.pair(p)) {
                        let entry = improvement.entry(l.clone()).or_insert_with(|| serde_json::json!({}));
                        entry[p] = pair.all.avg.into();
                    }
                }
                let conclusions: serde_json::Map<String, serde_json::Value> =
                    h.conclusions.iter().map(|c| (c.id.to_string(), c.holds.into())).collect();
                serde_json::json!({
                    "study": r.study,
                    "set": r.set,
                    "speedup": speedup,
                    "improvement": improvement,
                    "conclusions": conclusions,
                })
            })
            .collect();
        let not_run: serde_json::Map<String, serde_json::Value> =
            self.not_run.iter().map(|(k, v)| (k.clone(), v.clone().into())).collect();
        serde_json::json!({ "rows": rows, "conclusions": self.verdicts(), "not_run": not_run })
    }
}

/// A CSV field, quoted when it holds a comma or a quote.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::conclusions::Conclusion;
    use crate::report::stats::Summary;
    use crate::report::summary::{PairFigures, PanelFigures};

    /// A headline of one panel: forage speedup `s`, conclusions (a) and (b).
    fn headline(s: f64, a: Option<bool>, b: Option<bool>) -> Headline {
        let x = Summary { avg: s, best: s, worst: s };
        let pair = PairFigures { a: CommLevel::Goal, b: CommLevel::None, all: x, i2: Some(x) };
        let panel = PanelFigures { label: "forage".into(), speedup: vec![(CommLevel::None, x)], pairs: vec![pair] };
        let c = |id, holds| Conclusion { id, claim: "claim", holds, figure: String::new() };
        Headline { panels: vec![panel], conclusions: vec![c('a', a), c('b', b)] }
    }

    #[test]
    fn a_conclusion_is_robust_or_the_values_that_flip_it_are_named() {
        let grid = Grid::parse(
            r#"
name = "s"
seed = 1
runs = 1
[not_run]
"world.step_period" = "no effect in the baseline protocol: time stamps only"
[[study]]
name = "paper"
task = ["forage"]
comm = ["none", "goal"]
robots = [1, 2]
work = [1]
[[study]]
name = "gain-half"
set = { "schema.noise_gain_busy" = 0.05 }
task = ["forage"]
comm = ["none", "goal"]
robots = [1, 2]
work = [1]
[[study]]
name = "gain-half-again"
set = { schema = { noise_gain_busy = 0.05 } }
task = ["forage"]
comm = ["none"]
robots = [1]
work = [1]
[[study]]
name = "persistence-double"
set = { "schema.noise_persistence_busy" = 10 }
task = ["forage"]
comm = ["none", "goal"]
robots = [1, 2]
work = [1]
"#,
            "s.toml",
        )
        .unwrap();
        // Equal sets, however written, are one variant.
        let groups = variants(&grid);
        assert_eq!(groups.iter().map(|(_, s)| s.len()).collect::<Vec<_>>(), [1, 2, 1]);
        let made = |studies: &[&Study]| {
            Ok(match studies[0].name.as_str() {
                "gain-half" => headline(0.7, Some(true), Some(false)),
                _ => headline(0.9, Some(false), None),
            })
        };
        let base = headline(0.8, Some(true), None);
        let s = Sensitivity::build(&grid, &Params::builtin(), &base, made).unwrap().unwrap();
        let study: Vec<&str> = s.rows.iter().map(|r| r.study.as_str()).collect();
        assert_eq!(study, ["baseline", "gain-half", "persistence-double"]);
        let v = s.verdicts();
        assert_eq!(
            (v[0].robust, v[0].holds, &v[0].flipped_by[..]),
            (Some(false), Some(true), &["persistence-double".to_string()][..])
        );
        // Tested only where the gain is halved: nothing to compare, robust.
        assert_eq!((v[1].robust, v[1].holds), (Some(true), Some(false)));
        let md = s.markdown();
        assert!(md.contains("| study | value | baseline | alternative | S forage | forage goal vs none |"), "{md}");
        assert!(md.contains("| gain-half | `schema.noise_gain_busy` | 0.4 | 0.05 | 0.70 | +70.0 % |"), "{md}");
        assert!(md.contains("| persistence-double | `schema.noise_persistence_busy` | 5 | 10 | 0.90 |"), "{md}");
        assert!(md.contains("| baseline | ✓ | – |") && md.contains("| persistence-double | ✗ | – |"), "{md}");
        assert!(md.contains("- (a) claim: the value's, not the model's: holds at baseline, does not hold under persistence-double (schema.noise_persistence_busy = 10)."), "{md}");
        assert!(md.contains("- (b) claim: robust: does not hold under any alternative."), "{md}");
        assert!(md.contains("- `world.step_period`: no effect in the baseline protocol: time stamps only"), "{md}");
        let csv = s.csv();
        assert!(csv.starts_with("study,value,baseline,alternative,speedup_forage,forage_goal_vs_none,a,b\n"), "{csv}");
        assert!(csv.contains("\ngain-half,schema.noise_gain_busy,0.4,0.05,0.7000,0.7000,1,0\n"), "{csv}");
        let json = s.json();
        assert_eq!(json["rows"][1]["set"]["schema.noise_gain_busy"], 0.05);
        assert_eq!(json["rows"][2]["speedup"]["forage"], 0.9);
        assert_eq!(json["rows"][0]["conclusions"]["b"], serde_json::Value::Null);
        assert_eq!(json["conclusions"][0]["flipped_by"][0], "persistence-double");
        assert_eq!(json["not_run"]["world.step_period"], "no effect in the baseline protocol: time stamps only");
        // A grid without variants has no section.
        let plain = Grid { studies: grid.studies[..1].to_vec(), ..grid.clone() };
        assert!(Sensitivity::build(&plain, &Params::builtin(), &base, made).unwrap().is_none());
    }
}
