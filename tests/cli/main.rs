//! End-to-end tests of the `rfx` command line tool, the examples, the documented commands
//! and the crates' layering: most run a binary cargo built (`CARGO_BIN_EXE_rfx`,
//! `target/*/examples`). One test binary; each module was one test file, and `common` holds
//! the helpers they share. The library's own tests live with their crates
//! (`crates/*/tests/integration`).
//!
//! Run one module with its path as the filter, e.g. `cargo test --test cli cli_explore::`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod cli;
mod cli_explore;
mod docs_commands;
mod documented_rl;
mod example_simulate;
mod layering;
mod memory_limits;
mod messages;
mod outputs;
mod record_log;
mod rl;
