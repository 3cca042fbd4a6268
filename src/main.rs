//! The `rfx` command line tool.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match rfx::cli::run(rfx::cli::Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
