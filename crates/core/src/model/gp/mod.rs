//! Gaussian-process regression, one independent GP per output dimension: the exact GP
//! ([`exact`]) and the sparse variational GP for planning speed ([`sparse`]).
//!
//! Both share their hyperparameters and how they are fitted ([`hyper`]: the settings, the
//! negative log marginal likelihood with its analytic gradient, L-BFGS per output), the
//! chunked batch prediction and the analytic Jacobian of the mean. Each model's module docs
//! show how to fit and query it.

pub mod exact;
mod factor;
pub mod hyper;
mod jacobian;
mod predict;
pub mod sparse;

pub use exact::GaussianProcess;
pub use hyper::{GpConfig, Hyperparameters};
pub(crate) use jacobian::check_jacobian;
pub use sparse::{SparseGaussianProcess, SparseGpConfig};
