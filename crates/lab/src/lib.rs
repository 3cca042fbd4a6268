//! `rfx-lab`: the application layer of rfx, between the engine (`rfx-core`, `rfx-sim`) and
//! its two front ends, the `rfx` command line tool and the Python package.
//!
//! - [`settings`]: one merge of settings layers (TOML files, CLI flags, Python keyword
//!   arguments) over a typed base, refusing unknown keys with the valid ones;
//! - [`preset`]: settings per built-in system, and for a foreign one;
//! - [`testbed`]: what a run explores (system, evaluation sets, zero-shot tasks);
//! - [`session`]: the run driver with its MCAP log and progress events, and its
//!   [`RunResult`];
//! - [`report`] and [`inspect`]: tables, CSV, JSON, and what `rfx inspect` prints;
//! - [`output`]: output files checked before a run and written whole after it;
//! - [`robust`]: the robustness experiments, one function and one typed report each;
//! - [`rl`]: model-free robust RL (PPO, A-PPO, DQN, attacks, the SA-PPO protocol);
//! - [`simulate`]: rollouts under a fixed policy;
//! - [`sweep`]: grids of runs over named axes, resumable from what is on disk.
//!
//! # Example
//! ```
//! use rfx_lab::settings::Layer;
//! use rfx_lab::{preset, report, session};
//! use rfx_core::model::ModelKind;
//! use rfx_core::plan::Strategy;
//! use rfx_sim::EnvKind;
//!
//! let base = preset::preset(EnvKind::Pendulum, Strategy::Orx, ModelKind::Ensemble, 2, 0);
//! let flags = Layer::json("flags", serde_json::json!({
//!     "steps": 20, "zero_shot_every": 0, "model": {"ensemble": {"epochs": 2}},
//! }))?;
//! let config = rfx_lab::settings::merge(&base, [flags])?;
//! let result = session::run(EnvKind::Pendulum, config, None, |_| {})?;
//! assert_eq!(result.episodes.len(), 2);
//! // The table opens with the untrained model's σ, then one row per episode.
//! assert!(report::table(&result).starts_with("before any data"));
//! # Ok::<(), rfx_lab::Error>(())
//! ```

pub mod error;
pub mod inspect;
pub mod output;
pub mod preset;
pub mod report;
pub mod rl;
pub mod robust;
pub mod run_result;
pub mod session;
pub mod settings;
pub mod simulate;
mod stats;
pub mod sweep;
pub mod testbed;

pub use error::{Error, Result};
pub use run_result::RunResult;
pub use session::{LogTarget, OpenRun, run, run_open, run_testbed};
pub use testbed::{EVALUATION_POINTS, Testbed};
