//! The paper's tasks and communication levels: names every layer shares
//! (a run's configuration, a behaviour file, a record), with their one
//! spelling. `fleet_core::config` re-exports them.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// `ALL`, `name`, `Display` and `FromStr` (naming the value refused) of a
/// C-like enum, from its variants' names.
macro_rules! named_enum {
    ($ty:ident, $what:literal, $($variant:ident => $name:literal),+) => {
        impl $ty {
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];
            pub fn name(self) -> &'static str {
                match self { $($ty::$variant => $name),+ }
            }
        }
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
        impl FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                $ty::ALL.iter().copied().find(|v| v.name() == s).ok_or_else(|| {
                    let names: Vec<&str> = $ty::ALL.iter().map(|v| v.name()).collect();
                    format!("unknown {} '{}' (expected one of: {})", $what, s, names.join(", "))
                })
            }
        }
    };
}

pub(crate) use named_enum;

/// The three tasks of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    Forage,
    Consume,
    Graze,
}

/// The three communication levels of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CommLevel {
    None,
    State,
    Goal,
}

named_enum!(Task, "task", Forage => "forage", Consume => "consume", Graze => "graze");
named_enum!(CommLevel, "communication level", None => "none", State => "state", Goal => "goal");
