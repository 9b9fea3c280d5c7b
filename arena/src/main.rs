//! The `arena` process (also `fleet arena`): parse, run, exit.

use clap::Parser;

/// The arena of a fleet; `fleet run` starts it.
#[derive(Parser)]
#[command(name = "arena", version)]
struct Cli {
    #[command(flatten)]
    args: fleet_arena::node::ArenaArgs,
}

fn main() -> std::process::ExitCode {
    fleet_arena::node::main_with(Cli::parse().args)
}
