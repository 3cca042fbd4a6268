//! Integration tests of rfx-sim: the simulators against their ODE oracles, energy
//! conservation, sign conventions and the simulator options (the arm's in `arm`). One test
//! binary; each module was one test file, and `common` holds the helpers they share.
//!
//! Run one module with its path as the filter, e.g.
//! `cargo test -p rfx-sim --test integration sim_vs_ode:: -- --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod arm;
mod conventions;
mod energy;
mod options;
mod sim_vs_ode;
mod truth;
