//! Integration tests of rfx-lab: exploration sessions on the true systems, safe exploration,
//! run logs, the robustness experiments, the shipped configurations and typed errors of bad
//! input. One test binary; each module was one test file, and `common` holds the helpers they
//! share.
//!
//! Run one module with its path as the filter, e.g.
//! `cargo test -p rfx-lab --test integration robust_model:: -- --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod errors;
mod explore_arm;
mod explore_default;
mod explore_pendulum;
mod model_error;
mod outputs;
mod record_log;
mod rl_runs;
mod robust_eval;
mod robust_joint;
mod robust_model;
mod safe_exploration;
mod settings_fuzz;
mod shipped_configs;
mod sweeps;
