//! The subcommands' bodies: one module, and one `run`, per command (the
//! recording's readers, `verify`, `inspect` and `plot`, share one).

pub mod recording;
pub mod replay;
pub mod report;
pub mod run;
pub mod sim;
pub mod sweep;
