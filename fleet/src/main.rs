use std::process::ExitCode;

/// Counts allocations per thread, for the test that the step loops of the
/// arena and the agents allocate nothing (see `fleet_services::alloc`).
#[global_allocator]
static GLOBAL: fleet_services::alloc::Counting = fleet_services::alloc::Counting;

fn main() -> ExitCode {
    match fleet::cli::main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
