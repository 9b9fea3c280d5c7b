//! The subcommands' bodies: one module, and one `run`, per command (the
//! recording's readers `verify` and `inspect` take the same arguments,
//! `verify::FileArgs`).

pub mod bench;
pub mod inspect;
pub mod plot;
pub mod replay;
pub mod report;
pub mod run;
pub mod sim;
pub mod sweep;
pub mod verify;
