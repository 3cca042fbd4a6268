//! rfx: reward-free exploration of dynamical systems.
//!
//! This facade re-exports the engine ([`core`], the `rfx-core` crate), model-free
//! reinforcement learning and robust policy search ([`rl`], `rfx-rl`), the built-in
//! simulators ([`sim`], `rfx-sim`) and the application layer ([`lab`], `rfx-lab`: settings,
//! run sessions, reports, experiments), and holds the `rfx` command line tool ([`cli`]).
//!
//! # Example
//! ```
//! use rfx::sim::EnvKind;
//! use rfx::lab::simulate::{Policy, rollout};
//!
//! let env: EnvKind = "pendulum".parse()?;
//! let mut system = env.make()?;
//! let summary = rollout(system.as_mut(), &env.tasks(), Policy::Random, 400, 200, 0, |_| {})?;
//! assert_eq!(summary.episodes, 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod cli;

pub use rfx_core as core;
pub use rfx_lab as lab;
pub use rfx_lab::{Error, Result};
pub use rfx_rl as rl;
pub use rfx_sim as sim;
