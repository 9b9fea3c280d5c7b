//! The paper's conclusions, (a) to (j), each checked against a report's
//! heat-map panels and marked holds / does not hold, with the figure that
//! decides it. This module owns the reading of each conclusion as a rule on
//! the report's figures; the figures themselves are the report's.
//!
//! The paper states its conclusions in words ("nearly everywhere",
//! "significantly", "barely"); each word is read once, here, as a named
//! threshold with its reason, and docs/experiments.md lists the rules.

use super::panel::Panel;
use super::stats::Estimate;
use fleet_core::config::CommLevel;
use serde::Serialize;

/// "Nearly everywhere": in at least this share of the cells (or of the
/// steps between neighbouring cells). Chosen: nine in ten leaves room for
/// the exceptions the paper's own tables show (Consume's best speedup is
/// 1.01, Graze's worst 0.97) without calling a coin toss a rule.
pub const NEARLY_EVERYWHERE: f64 = 0.9;
/// "Hardly changes", "no better": an average improvement within this of 0.
/// Chosen: 2 points, twice the paper's own Graze average (1 %), well
/// below the gains it calls significant (6-19 %).
pub const SMALL: f64 = 0.02;
/// "Barely better": a positive average improvement of at most this.
/// Chosen: 5 points, above the paper's Forage goal-vs-state average (3 %)
/// and below its smallest gain called significant (6 %).
pub const BARELY: f64 = 0.05;

/// One conclusion, checked.
#[derive(Clone, Debug, Serialize)]
pub struct Conclusion {
    /// `a` to `j`.
    pub id: char,
    /// The paper's claim, in short.
    pub claim: &'static str,
    /// `None`: the report lacks a panel the rule needs.
    pub holds: Option<bool>,
    /// The figure that decides it.
    pub figure: String,
}

/// The paper's four panels, by label, where the report has them.
struct Panels<'a> {
    forage: Option<&'a Panel>,
    consume: Option<&'a Panel>,
    low_mass: Option<&'a Panel>,
    graze: Option<&'a Panel>,
}

fn share(flags: impl IntoIterator<Item = bool>) -> Option<(f64, usize)> {
    let (mut yes, mut n) = (0usize, 0usize);
    for f in flags {
        yes += f as usize;
        n += 1;
    }
    (n > 0).then(|| (yes as f64 / n as f64, n))
}

fn pct(v: f64) -> String {
    format!("{:+.1} %", v * 100.0)
}

/// The speedups of a panel's no-communication cells with two robots or more.
fn speedups(p: &Panel) -> Vec<f64> {
    p.robots
        .iter()
        .filter(|&&i| i >= 2)
        .flat_map(|&i| p.work.iter().filter_map(move |&j| p.speedup(CommLevel::None, i, j)))
        .collect()
}

/// The improvements of `a` over `b`, one per cell with two robots or more,
/// as an estimate of their mean.
fn improvements(p: &Panel, a: CommLevel, b: CommLevel) -> Option<Estimate> {
    let v: Vec<f64> = p
        .robots
        .iter()
        .filter(|&&i| i >= 2)
        .flat_map(|&i| p.work.iter().filter_map(move |&j| p.ratio(a, b, i, j)))
        .map(|r| r - 1.0)
        .collect();
    (!v.is_empty()).then(|| Estimate::of(&v))
}

/// The share of steps between neighbouring cells (one more robot, or one
/// more work level) in which `P` moves the stated way, over every panel and
/// communication level.
fn steps(panels: &[&Panel], more_robots: bool) -> Option<(f64, usize)> {
    let mut flags = Vec::new();
    for p in panels {
        for &c in &p.comms {
            for (k, &i) in p.robots.iter().enumerate() {
                for (l, &j) in p.work.iter().enumerate() {
                    let next = match more_robots {
                        true => p.robots.get(k + 1).and_then(|&i2| p.p(c, i2, j)),
                        false => p.work.get(l + 1).and_then(|&j2| p.p(c, i, j2)),
                    };
                    if let (Some(here), Some(next)) = (p.p(c, i, j), next) {
                        flags.push(if more_robots { next < here } else { next > here });
                    }
                }
            }
        }
    }
    share(flags)
}

/// Check every conclusion against a report's heat-map panels.
pub fn check(panels: &[Panel]) -> Vec<Conclusion> {
    let by = |label: &str| panels.iter().find(|p| p.label == label);
    let ps =
        Panels { forage: by("forage"), consume: by("consume"), low_mass: by("consume_low_mass"), graze: by("graze") };
    let all: Vec<&Panel> = panels.iter().collect();
    let missing = |what: &str| (None, format!("no {what} in this report"));
    let mut out = Vec::new();
    let mut put = |id: char, claim: &'static str, (holds, figure): (Option<bool>, String)| {
        out.push(Conclusion { id, claim, holds, figure });
    };

    let trend = |more_robots: bool, moves: &str, needs: &str| match steps(&all, more_robots) {
        Some((s, n)) => (Some(s >= NEARLY_EVERYWHERE), format!("P {moves} in {:.0} % of {n} steps", s * 100.0)),
        None => missing(needs),
    };
    put(
        'a',
        "more robots finish a given amount of work faster",
        trend(true, "falls with one robot more", "two team sizes"),
    );
    put('b', "more work takes longer", trend(false, "rises with one work level more", "two work levels"));
    let speedup_share = |p: Option<&Panel>, sub: bool| {
        let p = p?;
        let (s, n) = share(speedups(p).into_iter().map(|x| if sub { x < 1.0 } else { x > 1.0 }))?;
        Some((
            Some(s >= NEARLY_EVERYWHERE),
            format!("S {} 1 in {:.0} % of {n} cells", if sub { "<" } else { ">" }, s * 100.0),
        ))
    };
    put(
        'c',
        "Consume's speedup is sublinear nearly everywhere",
        speedup_share(ps.consume, true).unwrap_or_else(|| missing("consume")),
    );
    put(
        'd',
        "Graze's speedup is superlinear nearly everywhere",
        speedup_share(ps.graze, false).unwrap_or_else(|| missing("graze")),
    );

    use CommLevel::{Goal, None as Quiet, State};
    let gains = |p: Option<&Panel>, pairs: &[(CommLevel, CommLevel)]| -> Option<Vec<(String, Estimate)>> {
        let p = p?;
        pairs.iter().map(|&(a, b)| Some((format!("{} {a} vs {b}", p.label), improvements(p, a, b)?))).collect()
    };
    let listed = |v: &[(String, Estimate)]| {
        v.iter()
            .map(|(name, e)| format!("{name} {} ± {}", pct(e.mean), pct(e.ci95).trim_start_matches('+')))
            .collect::<Vec<_>>()
            .join(", ")
    };
    // (e): every gain's 95 % interval over the cells lies above 0.
    let e = gains(ps.forage, &[(State, Quiet), (Goal, Quiet)])
        .zip(gains(ps.consume, &[(State, Quiet), (Goal, Quiet)]))
        .map(|(mut f, c)| {
            f.extend(c);
            (Some(f.iter().all(|(_, e)| e.mean - e.ci95 > 0.0)), format!("{} (2-5 robots, 95 % interval)", listed(&f)))
        });
    put(
        'e',
        "communication improves Forage and Consume significantly",
        e.unwrap_or_else(|| missing("forage and consume")),
    );
    let f = gains(ps.graze, &[(State, Quiet), (Goal, Quiet)])
        .map(|g| (Some(g.iter().all(|(_, e)| e.mean.abs() <= SMALL)), format!("{} (2-5 robots)", listed(&g))));
    put('f', "communication hardly changes Graze", f.unwrap_or_else(|| missing("graze")));
    let g = gains(ps.forage, &[(Goal, State)]).map(|g| {
        let m = g[0].1.mean;
        (Some((0.0..=BARELY).contains(&m)), format!("{} (2-5 robots)", listed(&g)))
    });
    put('g', "goal communication is barely better than state in Forage", g.unwrap_or_else(|| missing("forage")));
    let h = gains(ps.consume, &[(Goal, State)])
        .map(|g| (Some(g[0].1.mean <= SMALL), format!("{} (2-5 robots)", listed(&g))));
    put('h', "goal communication is no better than state in Consume", h.unwrap_or_else(|| missing("consume")));
    let avg = |p: Option<&Panel>| p.and_then(|p| p.speedup_summary(Quiet)).map(|s| s.avg);
    let i = match (avg(ps.graze), avg(ps.forage), avg(ps.consume)) {
        (Some(g), Some(f), Some(c)) => (
            Some(g > f && f > c),
            format!("average S without communication: graze {g:.2}, forage {f:.2}, consume {c:.2}"),
        ),
        _ => missing("graze, forage and consume"),
    };
    put('i', "average speedup: Graze > Forage > Consume", i);
    let j = match (avg(ps.low_mass), avg(ps.consume)) {
        (Some(l), Some(c)) => {
            (Some(l > c), format!("average S without communication: low-mass {l:.2}, consume {c:.2}"))
        }
        _ => missing("consume and low-mass consume"),
    };
    put('j', "low-mass Consume has a higher speedup than Consume", j);
    out
}

/// The conclusions as a Markdown table; with `replicates` (per
/// conclusion: the replicates it holds in, and those that test it), a
/// column of those counts.
pub fn markdown(conclusions: &[Conclusion], replicates: Option<&[(usize, usize)]>) -> String {
    let mut s = match replicates {
        None => String::from(
            "| | the paper's conclusion | here | the figure that decides it |\n| --- | --- | --- | --- |\n",
        ),
        Some(_) => String::from(
            "| | the paper's conclusion | here | holds in replicates | the figure that decides it |\n| --- | --- | --- | ---: | --- |\n",
        ),
    };
    for (k, c) in conclusions.iter().enumerate() {
        let verdict = match c.holds {
            Some(true) => "holds",
            Some(false) => "**does not hold**",
            None => "not tested",
        };
        let count = match replicates.and_then(|r| r.get(k)) {
            Some(&(_, 0)) => " - |".to_string(),
            Some((holds, tested)) => format!(" {holds} of {tested} |"),
            None => String::new(),
        };
        s += &format!("| ({}) | {} | {verdict} |{count} {} |\n", c.id, c.claim, c.figure);
    }
    s
}
