//! Integration tests of rfx-rl: PPO, DQN and their pieces, observation attacks and robust
//! policy search, on hand-made worlds and on the rfx-sim systems. One test binary; each
//! module was one test file, and `common` holds the helpers they share.
//!
//! Run one module with its path as the filter, e.g.
//! `cargo test -p rfx-rl --test integration rl_ppo:: -- --nocapture`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

mod memory_limits;
mod rl_basics;
mod rl_dqn;
mod rl_ppo;
mod robust_policy;
mod robust_search;
