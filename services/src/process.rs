//! The end of a fleet process (`arena`, `robot-agent`, `monitor`), shared
//! by their binaries and their `fleet` roles.

use serde::Serialize;
use std::process::ExitCode;

/// Print the process's report, if it has one, as one JSON line on stdout
/// (the launcher reads the last line), or the error with its causes on
/// stderr, prefixed with `role`; exit 0 or 1.
pub fn exit_with<R: Serialize>(role: &str, result: anyhow::Result<Option<R>>) -> ExitCode {
    match result {
        Ok(report) => {
            if let Some(r) = report {
                println!("{}", serde_json::to_string(&r).expect("a report serializes"));
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {role}: {e:#}");
            ExitCode::FAILURE
        }
    }
}
