//! The `robot-agent` process (also `fleet robot-agent`): parse, run, exit.

use clap::Parser;

/// One robot's agent in a fleet; `fleet run` starts it.
#[derive(Parser)]
#[command(name = "robot-agent", version)]
struct Cli {
    #[command(flatten)]
    args: fleet_agent::node::AgentArgs,
}

fn main() -> std::process::ExitCode {
    fleet_agent::node::main_with(Cli::parse().args)
}
