//! A share of a sweep (`K/N`: which runs it takes, which records file it
//! appends to) and a sharded folder's layout, its `shards.json`.

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// A share of a sweep: the `k`-th of `n` (1-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl Shard {
    pub const WHOLE: Shard = Shard { k: 1, n: 1 };

    pub fn takes(self, index: usize) -> bool {
        index % self.n == self.k - 1
    }

    /// The records file this shard appends to.
    pub fn file_name(self) -> String {
        if self.n == 1 { "runs.jsonl".into() } else { format!("runs-{}-of-{}.jsonl", self.k, self.n) }
    }
}

impl FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let (k, n) = s.split_once('/').ok_or_else(|| format!("'{s}' is not K/N (for example 2/3)"))?;
        let k: usize = k.parse().map_err(|_| format!("'{k}' in '{s}' is not a shard number"))?;
        let n: usize = n.parse().map_err(|_| format!("'{n}' in '{s}' is not a number of shards"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("shard {s}: K must be in 1..=N and N at least 1"));
        }
        Ok(Shard { k, n })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

impl Shard {
    /// Refuse a share of another split than the folder's (the whole, 1/1,
    /// fits any: it runs whatever no shard recorded).
    pub fn fits(self, layout: Option<&Layout>) -> Result<(), String> {
        match layout {
            Some(l) if self.n > 1 && self.n != l.shards => Err(format!(
                "shard {self}: this folder's sweep is split into {} shards (its {LAYOUT}), not {}; give --shard K/{} (a whole sweep, 1/1, may still fill in what they left)",
                l.shards, self.n, l.shards
            )),
            _ => Ok(()),
        }
    }
}

/// A sharded folder's `shards.json`: how many shards its sweep is split
/// into, written by the first shard that starts (whole or not at all), so
/// that a task resubmitted alone takes its share of that split and not of
/// its own job, and a task of another split is refused.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    pub shards: usize,
    /// The first task ID of the Slurm array that started the folder: task
    /// ID `I` is shard `I - first + 1`, in whatever job it runs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_first: Option<usize>,
}

pub const LAYOUT: &str = "shards.json";

impl Layout {
    /// The layout of folder `dir`, if it has one.
    pub fn read(dir: &Path) -> Result<Option<Layout>> {
        let path = dir.join(LAYOUT);
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                Ok(Some(serde_json::from_str(&text).with_context(|| format!("{} is corrupt", path.display()))?))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }
}
