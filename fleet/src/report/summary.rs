//! The headline figures of a set of heat-map panels: per panel the speedup
//! summary of each communication level and the improvement summaries of
//! each pair, and the paper's conclusions read on them ([`Headline`]);
//! their mean and 95 % interval over the replicates of a protocol
//! ([`Spread`]); and the summary tables written from them, as Markdown,
//! CSV and `fleet report --json`'s `speedup`, `ratios` and `conclusions`.
//!
//! A report's headline is that of its protocol (replicate 0, the paper's
//! one base seed); with replicates, each replicate's headline is made the
//! same way from its own records alone, and the tables give their mean
//! beside the protocol's figure. The cells' figures are the report's
//! ([`crate::report::Panel`]); this module only sums them up.

use super::conclusions::{self, Conclusion};
use super::format::{finite, pct, pct_whole};
use super::panel::{Panel, pair_name};
use super::published::Published;
use super::stats::{Estimate, Summary};
use fleet_core::config::CommLevel;
use serde::Serialize;
use std::fmt::Write as _;

/// The improvement of A over B in one panel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairFigures {
    pub a: CommLevel,
    pub b: CommLevel,
    /// Over every cell (the paper's "all cases tested").
    pub all: Summary,
    /// Over the cells with two robots or more.
    pub i2: Option<Summary>,
}

impl PairFigures {
    pub fn name(&self) -> String {
        pair_name(self.a, self.b)
    }
}

/// The summaries of one panel.
#[derive(Clone, Debug, PartialEq)]
pub struct PanelFigures {
    pub label: String,
    /// The speedup over the cells with two robots or more, per level, in
    /// the panel's order of levels.
    pub speedup: Vec<(CommLevel, Summary)>,
    /// Per pair both of whose levels the panel has, in [`crate::report::PAIRS`] order.
    pub pairs: Vec<PairFigures>,
}

impl PanelFigures {
    pub fn of(p: &Panel) -> PanelFigures {
        PanelFigures {
            label: p.label.clone(),
            speedup: p.comms.iter().filter_map(|&c| Some((c, p.speedup_summary(c)?))).collect(),
            pairs: p
                .pairs()
                .into_iter()
                .filter_map(|(a, b)| {
                    let all = p.improvement_summary(a, b, 1)?;
                    Some(PairFigures { a, b, all, i2: p.improvement_summary(a, b, 2) })
                })
                .collect(),
        }
    }

    /// The speedup summary of level `comm`.
    pub fn speedup(&self, comm: CommLevel) -> Option<Summary> {
        self.speedup.iter().find(|(c, _)| *c == comm).map(|(_, s)| *s)
    }

    /// The improvement of pair `name` (`goal_vs_none`).
    pub fn pair(&self, name: &str) -> Option<&PairFigures> {
        self.pairs.iter().find(|p| p.name() == name)
    }
}

/// The headline figures of a set of panels (one replicate of a protocol,
/// or one variant of the model): every summary and every conclusion.
#[derive(Clone, Debug)]
pub struct Headline {
    pub panels: Vec<PanelFigures>,
    pub conclusions: Vec<Conclusion>,
}

impl Headline {
    pub fn of(panels: &[Panel]) -> Headline {
        Headline { panels: panels.iter().map(PanelFigures::of).collect(), conclusions: conclusions::check(panels) }
    }

    pub fn panel(&self, label: &str) -> Option<&PanelFigures> {
        self.panels.iter().find(|p| p.label == label)
    }

    /// The verdict of conclusion `id`.
    pub fn holds(&self, id: char) -> Option<bool> {
        self.conclusions.iter().find(|c| c.id == id).and_then(|c| c.holds)
    }
}

/// One headline figure over the replicates that have it: their mean and
/// the 95 % interval of that mean (Student's t over the replicates'
/// values; unbounded for a single replicate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    pub n: usize,
    pub mean: f64,
    /// Half-width of the interval.
    pub half: f64,
}

impl Serialize for Spread {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("Spread", 3)?;
        st.serialize_field("n", &self.n)?;
        st.serialize_field("mean", &self.mean)?;
        st.serialize_field("ci95", &[self.mean - self.half, self.mean + self.half])?;
        st.end()
    }
}

impl Spread {
    /// The spread of `figure` over `replicates` (`None` if none has it).
    pub fn of(replicates: &[Headline], figure: impl Fn(&Headline) -> Option<f64>) -> Option<Spread> {
        let values: Vec<f64> = replicates.iter().filter_map(figure).collect();
        if values.is_empty() {
            return None;
        }
        let e = Estimate::of(&values);
        Some(Spread { n: values.len(), mean: e.mean, half: e.ci95 })
    }

    /// `0.89 ± 0.02`.
    fn number(&self) -> String {
        format!("{:.2} ± {}", self.mean, finite(self.half, 2))
    }

    /// `+9.4 % ± 2.1 %`.
    fn percent(&self) -> String {
        let half = if self.half.is_finite() { format!("{:.1} %", self.half * 100.0) } else { "inf".into() };
        format!("{} ± {half}", pct(self.mean))
    }
}

/// The spreads of a summary's average, best and worst.
fn summary_spreads(replicates: &[Headline], summary: impl Fn(&Headline) -> Option<Summary>) -> [Option<Spread>; 3] {
    [
        Spread::of(replicates, |h| summary(h).map(|s| s.avg)),
        Spread::of(replicates, |h| summary(h).map(|s| s.best)),
        Spread::of(replicates, |h| summary(h).map(|s| s.worst)),
    ]
}

/// `{"avg": .., "best": .., "worst": ..}` of spreads, keyed with `suffix`.
fn spreads_json(spreads: &[Option<Spread>; 3], suffix: &str, into: &mut serde_json::Map<String, serde_json::Value>) {
    for (name, s) in ["avg", "best", "worst"].iter().zip(spreads) {
        if let Some(s) = s {
            into.insert(format!("{name}{suffix}"), serde_json::to_value(s).expect("a spread serializes"));
        }
    }
}

/// The headline as `fleet report --json` gives it: `speedup` (no
/// communication, with `paper` and the other levels under `levels`),
/// per pair `ratios` (`avg`, `best`, `worst` over every cell, the same
/// `_i2` over the cells with two robots or more, and `paper`) and
/// `conclusions`; a published value the paper does not have is null.
/// With more than one replicate, every figure also has `replicates`
/// (the [`Spread`] of each) and every conclusion the replicates it holds in.
pub fn json(h: &Headline, replicates: &[Headline]) -> serde_json::Map<String, serde_json::Value> {
    let published = Published::builtin();
    let mut speedups = serde_json::Map::new();
    let mut ratios = serde_json::Map::new();
    for p in &h.panels {
        let label = p.label.as_str();
        if let Some(s) = p.speedup(CommLevel::None) {
            let levels: serde_json::Map<String, serde_json::Value> = p
                .speedup
                .iter()
                .map(|&(c, x)| {
                    let mut v = serde_json::to_value(x).expect("a summary serializes");
                    if !replicates.is_empty() {
                        let spreads = summary_spreads(replicates, |r| r.panel(label)?.speedup(c));
                        let mut m = serde_json::Map::new();
                        spreads_json(&spreads, "", &mut m);
                        v["replicates"] = m.into();
                    }
                    (c.to_string(), v)
                })
                .collect();
            let mut value = serde_json::json!({
                "avg": s.avg, "best": s.best, "worst": s.worst,
                "paper": published.speedup(label),
                "levels": levels,
            });
            if !replicates.is_empty() {
                let spreads = summary_spreads(replicates, |r| r.panel(label)?.speedup(CommLevel::None));
                let mut m = serde_json::Map::new();
                spreads_json(&spreads, "", &mut m);
                value["replicates"] = m.into();
            }
            speedups.insert(p.label.clone(), value);
        }
        let mut pairs = serde_json::Map::new();
        for pair in &p.pairs {
            let Some(i2) = pair.i2 else { continue };
            let (all, name) = (pair.all, pair.name());
            let mut value = serde_json::json!({
                "avg": all.avg, "best": all.best, "worst": all.worst,
                "avg_i2": i2.avg, "best_i2": i2.best, "worst_i2": i2.worst,
                "paper": published.improvement(label, &name),
            });
            if !replicates.is_empty() {
                let mut m = serde_json::Map::new();
                spreads_json(&summary_spreads(replicates, |r| Some(r.panel(label)?.pair(&name)?.all)), "", &mut m);
                spreads_json(&summary_spreads(replicates, |r| r.panel(label)?.pair(&name)?.i2), "_i2", &mut m);
                value["replicates"] = m.into();
            }
            pairs.insert(name, value);
        }
        if !pairs.is_empty() {
            ratios.insert(p.label.clone(), pairs.into());
        }
    }
    let mut out = serde_json::Map::new();
    out.insert("speedup".into(), speedups.into());
    out.insert("ratios".into(), ratios.into());
    out.insert("conclusions".into(), conclusions_json(h, replicates));
    out
}

/// How many of the replicates test conclusion `id`, and how many of them
/// find that it holds.
pub fn holding(replicates: &[Headline], id: char) -> (usize, usize) {
    let verdicts: Vec<bool> = replicates.iter().filter_map(|r| r.holds(id)).collect();
    (verdicts.iter().filter(|&&v| v).count(), verdicts.len())
}

fn conclusions_json(h: &Headline, replicates: &[Headline]) -> serde_json::Value {
    let mut v = serde_json::to_value(&h.conclusions).expect("conclusions serialize");
    if !replicates.is_empty() {
        for (c, out) in h.conclusions.iter().zip(v.as_array_mut().expect("a list")) {
            let (holds, tested) = holding(replicates, c.id);
            out["replicates_holding"] = holds.into();
            out["replicates"] = tested.into();
        }
    }
    v
}

/// The summary tables, in Markdown: ours beside the paper's, and with
/// replicates their mean beside ours.
pub fn markdown(h: &Headline, replicates: &[Headline], base_seed: u64) -> String {
    let mut s = String::new();
    if h.panels.is_empty() {
        return s;
    }
    if !replicates.is_empty() {
        let n = replicates.len();
        let _ = writeln!(
            s,
            "Each figure is the paper's protocol's (base seed {base_seed}), and beside it the mean of the same figure over the {n} replicates of the whole protocol (base seeds {base_seed}-{}) with its 95 % interval (Student's t over the {n} values).\n",
            base_seed + n as u64 - 1
        );
    }
    s += &speedup_table(h, replicates);
    s += &improvement_table(h, replicates);
    s += "\nThe paper's conclusions, each read as a rule on these figures (docs/experiments.md):\n\n";
    let counts: Vec<(usize, usize)> = h.conclusions.iter().map(|c| holding(replicates, c.id)).collect();
    s += &conclusions::markdown(&h.conclusions, (!replicates.is_empty()).then_some(&counts[..]));
    s
}

/// `mean of 8 replicates (95 % CI)`.
fn spread_head(replicates: &[Headline]) -> String {
    format!("mean of {} replicates (95 % CI)", replicates.len())
}

fn joined(spreads: &[Option<Spread>], show: fn(&Spread) -> String) -> String {
    spreads.iter().map(|s| s.as_ref().map_or("-".into(), show)).collect::<Vec<_>>().join(" / ")
}

fn speedup_table(h: &Headline, replicates: &[Headline]) -> String {
    let published = Published::builtin();
    let reps = !replicates.is_empty();
    let mut s = String::from(
        "Speedup S over the cells with two robots or more, no communication (the paper's Table 2), and the average at the other levels beside it:\n\n",
    );
    if reps {
        let head = spread_head(replicates);
        let _ = writeln!(
            s,
            "| task | average | best | worst | {head}: average / best / worst | paper: average / best / worst | state: average | goal: average | {head}: state / goal |"
        );
        s += "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    } else {
        s += "| task | average | best | worst | paper: average / best / worst | state: average | goal: average |\n";
        s += "| --- | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    }
    for p in &h.panels {
        let Some(x) = p.speedup(CommLevel::None) else { continue };
        let label = p.label.as_str();
        let paper =
            published.speedup(label).map_or("-".into(), |y| format!("{:.2} / {:.2} / {:.2}", y.avg, y.best, y.worst));
        let level = |c| p.speedup(c).map_or("-".into(), |x| format!("{:.2}", x.avg));
        let (state, goal) = (level(CommLevel::State), level(CommLevel::Goal));
        let _ = write!(s, "| {label} | {:.2} | {:.2} | {:.2} |", x.avg, x.best, x.worst);
        if reps {
            let none = summary_spreads(replicates, |r| r.panel(label)?.speedup(CommLevel::None));
            let _ = write!(s, " {} |", joined(&none, Spread::number));
        }
        let _ = write!(s, " {paper} | {state} | {goal} |");
        if reps {
            let avg = |c| Spread::of(replicates, |r| Some(r.panel(label)?.speedup(c)?.avg));
            let _ = write!(s, " {} |", joined(&[avg(CommLevel::State), avg(CommLevel::Goal)], Spread::number));
        }
        s += "\n";
    }
    s
}

fn improvement_table(h: &Headline, replicates: &[Headline]) -> String {
    let published = Published::builtin();
    let reps = !replicates.is_empty();
    let mut s = String::from(
        "\nImprovement of A over B (the performance ratio minus one) over all 35 cells (the paper's Table 3, \"all cases tested\"), and the average over the 28 cells with two robots or more (with one robot communication cannot act):\n\n",
    );
    if reps {
        let head = spread_head(replicates);
        let _ = writeln!(
            s,
            "| task | A vs B | average | best | worst | {head}: average / best / worst | paper: average / best / worst | average, 2-5 robots | {head}: average, 2-5 robots |"
        );
        s += "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
    } else {
        s += "| task | A vs B | average | best | worst | paper: average / best / worst | average, 2-5 robots |\n";
        s += "| --- | --- | ---: | ---: | ---: | ---: | ---: |\n";
    }
    for p in &h.panels {
        let label = p.label.as_str();
        for pair in &p.pairs {
            let (Some(y), x, name) = (pair.i2, pair.all, pair.name()) else { continue };
            let paper = published.improvement(label, &name).map_or("-".into(), |z| {
                format!("{} / {} / {}", pct_whole(z.avg), pct_whole(z.best), pct_whole(z.worst))
            });
            let (a, b) = (pair.a, pair.b);
            let _ = write!(s, "| {label} | {a} vs {b} | {} | {} | {} |", pct(x.avg), pct(x.best), pct(x.worst));
            if reps {
                let all = summary_spreads(replicates, |r| Some(r.panel(label)?.pair(&name)?.all));
                let _ = write!(s, " {} |", joined(&all, Spread::percent));
            }
            let _ = write!(s, " {paper} | {} |", pct(y.avg));
            if reps {
                let i2 = Spread::of(replicates, |r| Some(r.panel(label)?.pair(&name)?.i2?.avg));
                let _ = write!(s, " {} |", joined(&[i2], Spread::percent));
            }
            s += "\n";
        }
    }
    s
}

/// `tables/summary.csv`: one row per panel and figure; with replicates,
/// the mean and interval bounds of each figure over them.
pub fn csv(h: &Headline, replicates: &[Headline]) -> String {
    let published = Published::builtin();
    let reps = !replicates.is_empty();
    let mut s = String::from("label,figure,cells,avg,best,worst,paper_avg,paper_best,paper_worst");
    if reps {
        s += ",replicates,avg_mean,avg_lo,avg_hi,best_mean,best_lo,best_hi,worst_mean,worst_lo,worst_hi";
    }
    s += "\n";
    type Of = Box<dyn Fn(&Headline) -> Option<Summary>>;
    for p in &h.panels {
        let mut rows: Vec<(String, &str, Summary, Option<Summary>, Of)> = Vec::new();
        for &(c, x) in &p.speedup {
            let paper = if c == CommLevel::None { published.speedup(&p.label) } else { None };
            let label = p.label.clone();
            rows.push((format!("speedup_{c}"), "i>=2", x, paper, Box::new(move |r| r.panel(&label)?.speedup(c))));
        }
        for pair in &p.pairs {
            let name = pair.name();
            let paper = published.improvement(&p.label, &name);
            let (label, n) = (p.label.clone(), name.clone());
            rows.push((name.clone(), "all", pair.all, paper, Box::new(move |r| Some(r.panel(&label)?.pair(&n)?.all))));
            if let Some(i2) = pair.i2 {
                let (label, n) = (p.label.clone(), name.clone());
                rows.push((name, "i>=2", i2, None, Box::new(move |r| r.panel(&label)?.pair(&n)?.i2)));
            }
        }
        for (fig, cells, x, paper, of) in rows {
            let paper = paper.map_or(",,".into(), |y| format!("{:.4},{:.4},{:.4}", y.avg, y.best, y.worst));
            let _ = write!(s, "{},{fig},{cells},{:.4},{:.4},{:.4},{paper}", p.label, x.avg, x.best, x.worst);
            if reps {
                let spreads = summary_spreads(replicates, of);
                let n = spreads.iter().flatten().map(|s| s.n).max().unwrap_or(0);
                let _ = write!(s, ",{n}");
                for sp in spreads {
                    let _ = match sp {
                        Some(sp) => write!(
                            s,
                            ",{:.4},{},{}",
                            sp.mean,
                            finite(sp.mean - sp.half, 4),
                            finite(sp.mean + sp.half, 4)
                        ),
                        None => write!(s, ",,,"),
                    };
                }
            }
            s += "\n";
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A headline of one panel with the given no-communication speedup
    /// average and goal-vs-none improvement average.
    fn headline(speedup: f64, improvement: f64, holds: bool) -> Headline {
        let s = |v: f64| Summary { avg: v, best: v + 0.1, worst: v - 0.1 };
        let pair =
            PairFigures { a: CommLevel::Goal, b: CommLevel::None, all: s(improvement), i2: Some(s(improvement)) };
        let panel =
            PanelFigures { label: "forage".into(), speedup: vec![(CommLevel::None, s(speedup))], pairs: vec![pair] };
        let c = Conclusion { id: 'a', claim: "test", holds: Some(holds), figure: String::new() };
        Headline { panels: vec![panel], conclusions: vec![c] }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn replicates_give_the_mean_and_the_t_interval_of_each_figure() {
        // Speedups 0.8, 0.9, 1.0: mean 0.9, sd 0.1, t(0.975, 2) = 4.3027.
        let reps = [headline(0.8, 0.05, true), headline(0.9, 0.10, false), headline(1.0, 0.15, true)];
        let half = 4.3027 * 0.1 / 3f64.sqrt();
        let s = Spread::of(&reps, |h| Some(h.panel("forage")?.speedup(CommLevel::None)?.avg)).unwrap();
        assert_eq!(s.n, 3);
        assert!(close(s.mean, 0.9) && close(s.half, half), "{s:?}");
        let v = serde_json::to_value(s).unwrap();
        assert_eq!(v["n"], 3);
        assert!(close(v["ci95"][0].as_f64().unwrap(), 0.9 - half) && close(v["ci95"][1].as_f64().unwrap(), 0.9 + half));
        // A figure no replicate has; one that only one has (no interval).
        assert!(Spread::of(&reps, |h| Some(h.panel("graze")?.speedup(CommLevel::None)?.avg)).is_none());
        let one = Spread::of(&reps[..1], |h| Some(h.panel("forage")?.speedup(CommLevel::None)?.avg)).unwrap();
        assert!(one.half.is_infinite() && one.number() == "0.80 ± inf");
        assert_eq!(holding(&reps, 'a'), (2, 3));
        assert_eq!(holding(&reps, 'b'), (0, 0));

        let json = serde_json::Value::from(json(&reps[0], &reps));
        let r = &json["speedup"]["forage"]["replicates"];
        assert!(close(r["avg"]["mean"].as_f64().unwrap(), 0.9) && close(r["best"]["mean"].as_f64().unwrap(), 1.0));
        assert_eq!(json["speedup"]["forage"]["avg"], 0.8, "the first column is the protocol's");
        assert!(close(
            json["speedup"]["forage"]["levels"]["none"]["replicates"]["worst"]["mean"].as_f64().unwrap(),
            0.8
        ));
        let g = &json["ratios"]["forage"]["goal_vs_none"]["replicates"];
        assert!(close(g["avg"]["mean"].as_f64().unwrap(), 0.1) && close(g["avg_i2"]["mean"].as_f64().unwrap(), 0.1));
        assert_eq!(g["worst_i2"]["n"], 3);
        assert_eq!(
            (&json["conclusions"][0]["replicates_holding"], &json["conclusions"][0]["replicates"]),
            (&2.into(), &3.into())
        );
        // Without replicates, none of those keys.
        let plain = serde_json::Value::from(super::json(&reps[0], &[])).to_string();
        assert!(!plain.contains("replicates"), "{plain}");

        let md = markdown(&reps[0], &reps, 1);
        assert!(md.contains("base seeds 1-3"), "{md}");
        assert!(
            md.contains(&format!(
                "| forage | 0.80 | 0.90 | 0.70 | 0.90 ± {:.2} / 1.00 ± {:.2} / 0.80 ± {:.2} |",
                half, half, half
            )),
            "{md}"
        );
        assert!(
            md.contains(&format!(
                "| forage | goal vs none | +5.0 % | +15.0 % | -5.0 % | +10.0 % ± {:.1} %",
                half * 50.0
            )),
            "{md}"
        );
        assert!(md.contains("| 2 of 3 |"), "{md}");
        let csv = csv(&reps[0], &reps);
        assert!(
            csv.lines()
                .next()
                .unwrap()
                .ends_with(",replicates,avg_mean,avg_lo,avg_hi,best_mean,best_lo,best_hi,worst_mean,worst_lo,worst_hi")
        );
        let row = format!(
            "forage,speedup_none,i>=2,0.8000,0.9000,0.7000,0.9300,1.1500,0.6400,3,0.9000,{:.4},{:.4},",
            0.9 - half,
            0.9 + half
        );
        assert!(csv.contains(&row), "{csv}");
    }
}
