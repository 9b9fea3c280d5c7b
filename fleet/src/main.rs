use std::process::ExitCode;

/// Counts allocations per thread, for the test that the step loops of the
/// arena and the agents allocate nothing (see `fleet_core::alloc`).
#[global_allocator]
static GLOBAL: fleet_core::alloc::Counting = fleet_core::alloc::Counting;

fn main() -> ExitCode {
    match fleet::cli::main() {
        Ok(code) => code,
        Err(e) => {
            fleet_core::say!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
