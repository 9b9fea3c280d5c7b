//! One run in-process: a run configuration, its setup from the built-in
//! parameter set, the run, and the summary `fleet sim` prints.
//!
//! ```text
//! cargo run -p fleet-examples --example sim
//! ```

use anyhow::Result;
use fleet::sim::{RunResult, Setup, Sim};
use fleet_core::config::{CommLevel, RunConfig, Task};
use fleet_core::params::Params;

fn main() -> Result<()> {
    // Forage with goal communication: 3 robots, 2 attractors, seed 7, run 0,
    // and the parameter set's baseline for everything else.
    let params = Params::builtin();
    let config = RunConfig::new(&params, Task::Forage, CommLevel::Goal, 3, 2, 7, 0);
    let result = run(config, params)?;
    println!("{}", result.summary());
    Ok(())
}

/// Run `config` to its end on the parameter set `params`.
fn run(config: RunConfig, params: Params) -> Result<RunResult> {
    let setup = Setup::new(config, params, &[])?;
    Ok(Sim::new(setup)?.run())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_run_ends() {
        let params = Params::builtin();
        let result = run(RunConfig::new(&params, Task::Forage, CommLevel::None, 1, 1, 1, 0), params).unwrap();
        assert!(result.steps > 0);
        assert!(result.summary().starts_with("forage"), "{}", result.summary());
    }
}
