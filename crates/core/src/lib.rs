//! `rfx-core`: the engine of rfx, reward-free exploration of dynamical systems.
//!
//! This crate holds what does not depend on a physics engine or on Python: the [`System`]
//! trait (the world being explored), [`Task`] (a downstream reward), batched stepping of many
//! worlds ([`Batch`]), the [`Dataset`] of transitions models learn from and its
//! [`Standardizer`], the calibrated dynamics models of [`model`] (exact and sparse GPs, the
//! probabilistic [`Ensemble`], [`calibrate`]), seed derivation and the crate's [`Error`].
//!
//! Each model's module docs show how to fit and query it: [`model::gp::exact`],
//! [`model::gp::sparse`], [`model::ensemble`], [`model::calibrate`].
//!
//! # Example
//! A system is anything that can be reset and stepped; here a one-dimensional integrator:
//! ```
//! use rfx_core::{Bounds, Result, Step, System};
//!
//! struct Integrator { x: f64, bounds: Bounds }
//!
//! impl System for Integrator {
//!     fn name(&self) -> &str { "integrator" }
//!     fn observation_dim(&self) -> usize { 1 }
//!     fn action_dim(&self) -> usize { 1 }
//!     fn action_bounds(&self) -> Bounds { self.bounds.clone() }
//!     fn observation_bounds(&self) -> Bounds { Bounds::unbounded(1) }
//!     fn dt(&self) -> f64 { 0.1 }
//!     fn reset(&mut self, _seed: u64) -> Result<Vec<f64>> { self.x = 0.0; Ok(vec![0.0]) }
//!     fn step(&mut self, action: &[f64]) -> Result<Step> {
//!         let mut a = [0.0];
//!         self.bounds.clip_into("action", action, &mut a)?;
//!         self.x += self.dt() * a[0];
//!         Ok(Step { observation: vec![self.x], terminated: false, reward: None })
//!     }
//! }
//!
//! let mut sys = Integrator { x: 0.0, bounds: Bounds::symmetric_unit(1) };
//! sys.reset(0)?;
//! let step = sys.step(&[5.0])?; // clipped to 1.0
//! assert!((step.observation[0] - 0.1).abs() < 1e-12);
//! assert!(sys.step(&[f64::NAN]).is_err());
//! # Ok::<(), rfx_core::Error>(())
//! ```

pub mod accuracy;
pub mod batch;
pub mod data;
pub mod error;
pub mod explore;
pub mod memory;
pub mod model;
pub mod name_enum;
pub mod plan;
#[cfg(feature = "record")]
pub mod record;
pub mod seed;
pub mod system;
pub mod task;
pub mod value_check;

pub use batch::{Batch, BatchStep};
pub use data::{Dataset, Standardizer};
pub use error::{Error, LogProblem, Result};
pub use model::calibrate::{
    Calibration, CalibrationConfig, CalibrationMethod, IsotonicMap, calibrate, calibrate_with_alpha,
};
pub use model::{
    Ensemble, EnsembleConfig, FitReport, MemberPredictions, Model, Prediction, Samples,
};
pub use system::{Body, Bounds, Disturbable, JointInputs, Step, System};
pub use task::Task;

/// What the exported macros need, re-exported so that crates using them need not depend on it.
#[doc(hidden)]
pub mod __private {
    pub use serde;
}
