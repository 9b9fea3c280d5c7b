use std::process::ExitCode;

fn main() -> ExitCode {
    match fleet::cli::main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
