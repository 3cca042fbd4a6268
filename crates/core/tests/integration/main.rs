//! Integration tests of rfx-core: models, planners, zero-shot control and
//! determinism, on hand-made models and on the rfx-sim systems. One test binary; each module
//! was one test file, and `common` holds the helpers they share.
//!
//! Run one module with its path as the filter, e.g.
//! `cargo test -p rfx-core --test integration model_calibrated:: -- --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod before_any_data;
mod config_messages;
mod determinism;
mod explore_hucrl;
mod forecast_calibration;
mod memory_limits;
mod model_calibrated;
mod model_calibration;
mod model_ensemble;
mod model_gp;
mod model_jacobian;
mod model_sparse;
mod paper_units;
mod plan_convex;
mod plan_filter;
mod plan_icem;
mod plan_rhucrl;
mod plan_safety;
mod plan_strategies;
mod record_damage;
mod zero_shot;
