//! The `rfx` command line tool.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match rfx::cli::run(rfx::cli::Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            match e.cause() {
                // The shell's code for a run ended by SIGINT.
                rfx::Error::Core(rfx::core::Error::Interrupted { .. }) => ExitCode::from(130),
                _ => ExitCode::from(2),
            }
        }
    }
}
