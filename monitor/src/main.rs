//! The `monitor` process (also `fleet monitor`): parse, record, exit.

use clap::Parser;

/// Records a running fleet to MCAP; `fleet run` starts it.
#[derive(Parser)]
#[command(name = "monitor", version)]
struct Cli {
    #[command(flatten)]
    args: fleet_monitor::node::MonitorArgs,
}

fn main() -> std::process::ExitCode {
    fleet_monitor::node::main_with(Cli::parse().args)
}
