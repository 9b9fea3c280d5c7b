//! The summaries the paper published (its Tables 2 and 3), from
//! `params/published.toml`, for `fleet report` to show beside the
//! reproduction's. This module owns the reading of that file; it chooses
//! nothing: no parameter of the model is derived from these values.

use crate::report::stats::Summary;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The file, built in.
const TOML: &str = include_str!("../../../params/published.toml");

/// `[average, best, worst]`, as the file writes them.
type Triple = [f64; 3];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[allow(dead_code)]
    source: String,
    speedup: BTreeMap<String, Triple>,
    /// In percent.
    improvement: BTreeMap<String, BTreeMap<String, Triple>>,
}

/// The published summaries, by panel label (and pair name).
#[derive(Debug)]
pub struct Published {
    speedup: BTreeMap<String, Summary>,
    improvement: BTreeMap<String, BTreeMap<String, Summary>>,
}

fn summary([avg, best, worst]: Triple, scale: f64) -> Summary {
    Summary { avg: avg * scale, best: best * scale, worst: worst * scale }
}

impl Published {
    /// The built-in file (checked by a unit test, so it always parses).
    pub fn builtin() -> Published {
        let file: File = toml::from_str(TOML).expect("params/published.toml parses (a unit test checks it)");
        Published {
            speedup: file.speedup.into_iter().map(|(k, v)| (k, summary(v, 1.0))).collect(),
            improvement: file
                .improvement
                .into_iter()
                .map(|(k, pairs)| (k, pairs.into_iter().map(|(p, v)| (p, summary(v, 0.01))).collect()))
                .collect(),
        }
    }

    /// Table 2's speedup with no communication of panel `label`.
    pub fn speedup(&self, label: &str) -> Option<Summary> {
        self.speedup.get(label).copied()
    }

    /// Table 3's improvement (a fraction) of pair `pair` in panel `label`.
    pub fn improvement(&self, label: &str, pair: &str) -> Option<Summary> {
        self.improvement.get(label)?.get(pair).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_published_tables_are_read_as_printed() {
        let p = Published::builtin();
        let s = p.speedup("consume_low_mass").unwrap();
        assert_eq!((s.avg, s.best, s.worst), (0.89, 1.26, 0.66));
        let i = p.improvement("consume", "goal_vs_state").unwrap();
        assert!((i.avg + 0.04).abs() < 1e-12 && (i.best - 0.05).abs() < 1e-12 && (i.worst + 0.30).abs() < 1e-12);
        // Low-mass Consume was published for goal vs state only.
        assert!(p.improvement("consume_low_mass", "state_vs_none").is_none());
        assert_eq!(p.speedup.len(), 4);
        assert_eq!(p.improvement.values().map(BTreeMap::len).sum::<usize>(), 10);
    }
}
