//! rfx: reward-free exploration of dynamical systems.
//!
//! This facade re-exports the engine ([`core`], the `rfx-core` crate) and the built-in
//! simulators ([`sim`], the `rfx-sim` crate), and holds the helpers behind the `rfx` command
//! line tool.
//!
//! # Example
//! ```
//! use rfx::sim::EnvKind;
//! use rfx::simulate::{Policy, rollout};
//!
//! let env: EnvKind = "pendulum".parse()?;
//! let mut system = env.make()?;
//! let summary = rollout(system.as_mut(), &env.tasks(), Policy::Random, 400, 200, 0, |_| {})?;
//! assert_eq!(summary.episodes, 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod error;
pub mod explore;
pub mod robust;
pub mod simulate;

pub use error::{Error, Result};
pub use rfx_core as core;
pub use rfx_sim as sim;
