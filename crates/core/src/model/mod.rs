//! Calibrated dynamics models: exact and sparse Gaussian processes, probabilistic ensembles.
//!
//! Every model maps a batch of inputs `z = (s, a)` to a per-output mean, an **epistemic** std
//! (what more data would remove) and an **aleatoric** std (the noise no data removes). Models
//! normalise inputs and targets internally; callers see the units of their data.
//!
//! Calibration ([`calibrate`]) turns the epistemic std into confidence intervals that hold on
//! held-out transitions: `|f*(z) − μ(z)| ≤ α σ_ep(z)` per output dimension.

pub mod any;
pub mod calibrate;
pub mod ensemble;
pub(crate) mod exp;
pub mod gp;
pub mod kernel;
pub(crate) mod kernel_matrix;
pub(crate) mod linalg;
pub mod nn;
pub mod optim;
pub mod spec;

pub use any::AnyModel;
pub use calibrate::{Calibration, CalibrationConfig, CalibrationMethod, IsotonicMap};
pub use ensemble::{Bootstrap, Ensemble, EnsembleConfig};
pub use gp::{GaussianProcess, GpConfig, Hyperparameters, SparseGaussianProcess, SparseGpConfig};
pub use kernel::{Kernel, KernelKind};
pub use spec::{ModelKind, ModelSpec};

use crate::data::Dataset;
use crate::error::{Error, Result, check_all_finite};

/// A borrowed, validated training set: `len × input_dim` inputs and `len × output_dim`
/// targets, row-major, all finite, at least one row.
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    inputs: &'a [f64],
    targets: &'a [f64],
    input_dim: usize,
    output_dim: usize,
}

impl<'a> Samples<'a> {
    /// Checks shapes and finiteness; every problem is a typed error naming what was wrong.
    pub fn new(
        inputs: &'a [f64],
        targets: &'a [f64],
        input_dim: usize,
        output_dim: usize,
    ) -> Result<Self> {
        if input_dim == 0 || output_dim == 0 {
            return Err(Error::invalid(
                "sample dimensions",
                format!("input_dim {input_dim}, output_dim {output_dim}"),
                "both at least 1",
            ));
        }
        if inputs.is_empty() {
            return Err(Error::EmptyData {
                what: "training inputs",
            });
        }
        if !inputs.len().is_multiple_of(input_dim) {
            return Err(Error::invalid(
                "training inputs",
                format!("{} values", inputs.len()),
                format!("a multiple of input_dim = {input_dim}"),
            ));
        }
        let len = inputs.len() / input_dim;
        if targets.len() != len * output_dim {
            return Err(Error::Dimension {
                what: "training targets",
                expected: len * output_dim,
                got: targets.len(),
            });
        }
        check_all_finite("training inputs", inputs)?;
        check_all_finite("training targets", targets)?;
        Ok(Samples {
            inputs,
            targets,
            input_dim,
            output_dim,
        })
    }

    /// The transitions of a dataset: `(s, a) → s' − s`.
    pub fn from_dataset(data: &'a Dataset) -> Result<Self> {
        Samples::new(
            data.inputs(),
            data.targets(),
            data.input_dim(),
            data.observation_dim(),
        )
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.inputs.len() / self.input_dim
    }

    /// Always `false`: construction rejects empty sets.
    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }

    /// Row-major inputs.
    pub fn inputs(&self) -> &'a [f64] {
        self.inputs
    }

    /// Row-major targets.
    pub fn targets(&self) -> &'a [f64] {
        self.targets
    }

    /// Length of an input row.
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Length of a target row.
    pub fn output_dim(&self) -> usize {
        self.output_dim
    }

    /// Rows `range` of this set.
    pub fn rows(&self, range: std::ops::Range<usize>) -> Samples<'a> {
        Samples {
            inputs: &self.inputs[range.start * self.input_dim..range.end * self.input_dim],
            targets: &self.targets[range.start * self.output_dim..range.end * self.output_dim],
            input_dim: self.input_dim,
            output_dim: self.output_dim,
        }
    }
}

/// Predictions for a batch of `rows` inputs, each `rows × dim` row-major, in target units.
///
/// Reused across calls: [`Model::predict_into`] resizes the buffers only when the batch grows,
/// so planning loops do not allocate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Prediction {
    rows: usize,
    dim: usize,
    /// Predictive mean.
    pub mean: Vec<f64>,
    /// Epistemic std: the spread of plausible functions at this input.
    pub epistemic_std: Vec<f64>,
    /// Aleatoric std: the observation noise at this input.
    pub aleatoric_std: Vec<f64>,
}

impl Prediction {
    /// Zeroed buffers for `rows × dim` predictions.
    pub fn zeros(rows: usize, dim: usize) -> Self {
        let mut p = Prediction::default();
        p.resize(rows, dim);
        p
    }

    /// Sets the shape, keeping the allocations when they are large enough.
    pub fn resize(&mut self, rows: usize, dim: usize) {
        self.rows = rows;
        self.dim = dim;
        for v in [
            &mut self.mean,
            &mut self.epistemic_std,
            &mut self.aleatoric_std,
        ] {
            v.resize(rows * dim, 0.0);
        }
    }

    /// Number of predicted rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Output dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Returns an error if any value is not finite, so that a numerical failure inside a model
    /// never reaches a caller as NaN.
    pub(crate) fn check_finite(&self, model: &'static str) -> Result<()> {
        for values in [&self.mean, &self.epistemic_std, &self.aleatoric_std] {
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(Error::Numerical {
                    what: model,
                    reason: format!(
                        "prediction value {} at index {index} is not finite",
                        values[index]
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Per-member predictions of a model with members (an ensemble), for PETS-style sampling:
/// `members × rows × dim`, member-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MemberPredictions {
    members: usize,
    rows: usize,
    dim: usize,
    /// Member means.
    pub mean: Vec<f64>,
    /// Member (aleatoric) stds.
    pub std: Vec<f64>,
}

impl MemberPredictions {
    /// Sets the shape, keeping the allocations when they are large enough.
    pub fn resize(&mut self, members: usize, rows: usize, dim: usize) {
        self.members = members;
        self.rows = rows;
        self.dim = dim;
        self.mean.resize(members * rows * dim, 0.0);
        self.std.resize(members * rows * dim, 0.0);
    }

    /// Number of members.
    pub fn members(&self) -> usize {
        self.members
    }

    /// Number of rows per member.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Output dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Mean of `member` at `row`, one value per output dimension.
    pub fn member_mean(&self, member: usize, row: usize) -> &[f64] {
        let start = (member * self.rows + row) * self.dim;
        &self.mean[start..start + self.dim]
    }

    /// Std of `member` at `row`, one value per output dimension.
    pub fn member_std(&self, member: usize, row: usize) -> &[f64] {
        let start = (member * self.rows + row) * self.dim;
        &self.std[start..start + self.dim]
    }
}

/// What a fit did, for logs and diagnostics.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitReport {
    /// Rows the model was fitted on.
    pub samples: usize,
    /// The objective at the end: negative log marginal likelihood per point (GPs) or the
    /// training Gaussian NLL per point (ensembles).
    pub loss: f64,
    /// Held-out loss, where the model keeps a validation split.
    pub validation_loss: Option<f64>,
    /// Optimiser iterations or epochs run.
    pub iterations: usize,
    /// `true` when the fit reused previous work (an extended Cholesky factor).
    pub incremental: bool,
    /// Jitter added to the kernel diagonal to make it positive definite (GPs).
    pub jitter: f64,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// A learned model of `z ↦ Δs` with epistemic and aleatoric uncertainty.
///
/// Implementations are `Send + Sync`: prediction takes `&self`, so rollouts may query one model
/// from many threads. They are also `Any`, so a `&dyn Model` the explorer hands back can be
/// turned into its concrete type (to save or pickle it).
pub trait Model: std::any::Any + Send + Sync {
    /// A short name (`"gp"`, `"sparse-gp"`, `"ensemble"`).
    fn name(&self) -> &'static str;

    /// Input dimension once fitted (`None` before the first fit).
    fn input_dim(&self) -> Option<usize>;

    /// Output dimension once fitted (`None` before the first fit).
    fn output_dim(&self) -> Option<usize>;

    /// The per-input mean and scale the model standardises its inputs by (its training
    /// data's centre and spread), once fitted; `None` for a model that keeps none. Planners
    /// bound hallucinated states by it (`MpcConfig::trust_region`).
    fn input_scaling(&self) -> Option<(&[f64], &[f64])> {
        None
    }

    /// The per-output scale the model standardises its targets by (the training targets'
    /// spread), once fitted; `None` for a model that keeps none. The exploration reward caps
    /// σ_ep by it (`MpcConfig::sigma_cap`).
    fn output_scale(&self) -> Option<&[f64]> {
        None
    }

    /// Fits on all of `data`. Models may reuse their previous state: a GP keeps the
    /// hyperparameters it had as the start of the next optimisation and, when it is not due
    /// to re-optimise and `data` extends its previous training set, extends its factor.
    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport>;

    /// Predicts for `inputs` (row-major, a multiple of the input dimension) into `out`.
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()>;

    /// The mean alone: `out.mean` as [`Model::predict_into`] computes it, bit for bit; the
    /// std fields are left unspecified. Planners that ignore the uncertainty (a task on the
    /// mean model) call this; a GP skips its `O(N²)`-per-query variance here.
    fn predict_mean_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.predict_into(inputs, out)
    }

    /// Allocating convenience around [`Model::predict_into`].
    fn predict(&self, inputs: &[f64]) -> Result<Prediction> {
        let mut out = Prediction::default();
        self.predict_into(inputs, &mut out)?;
        Ok(out)
    }

    /// Jacobian of the mean with respect to the input at every row of `inputs`, into `out`:
    /// `rows × d_out × d_in`, row-major, `∂μ_j/∂x_k` of row `r` at
    /// `(r · d_out + j) · d_in + k`. What a linearising planner needs (convex MPC).
    ///
    /// The default takes central differences of [`Model::predict_mean_into`] with a step of
    /// `1e-5 · max(1, |x_k|)`; the built-in models override it with their analytic
    /// derivative.
    fn mean_jacobian_into(&self, inputs: &[f64], out: &mut Vec<f64>) -> Result<()> {
        let (rows, d_in) = batch_rows(self.name(), self.input_dim(), inputs)?;
        let d_out = self
            .output_dim()
            .ok_or(Error::NotFitted { model: self.name() })?;
        // All 2·d_in shifted copies of every row in one batch.
        let mut shifted = Vec::with_capacity(rows * 2 * d_in * d_in);
        let mut steps = Vec::with_capacity(rows * d_in);
        for row in inputs.chunks_exact(d_in) {
            for k in 0..d_in {
                let h = 1e-5 * row[k].abs().max(1.0);
                steps.push(h);
                for sign in [1.0, -1.0] {
                    let start = shifted.len();
                    shifted.extend_from_slice(row);
                    shifted[start + k] += sign * h;
                }
            }
        }
        let mut p = Prediction::default();
        self.predict_mean_into(&shifted, &mut p)?;
        out.clear();
        out.resize(rows * d_out * d_in, 0.0);
        for r in 0..rows {
            for k in 0..d_in {
                let h = steps[r * d_in + k];
                let plus = &p.mean[((r * d_in + k) * 2) * d_out..][..d_out];
                let minus = &p.mean[((r * d_in + k) * 2 + 1) * d_out..][..d_out];
                for j in 0..d_out {
                    out[(r * d_out + j) * d_in + k] = (plus[j] - minus[j]) / (2.0 * h);
                }
            }
        }
        Ok(())
    }

    /// Number of members for PETS-style sampling (1 for a single model).
    fn members(&self) -> usize {
        1
    }

    /// Each member's mean and std. A single model is its own only member: the predictive
    /// mean with the aleatoric std.
    fn predict_members_into(&self, inputs: &[f64], out: &mut MemberPredictions) -> Result<()> {
        let p = self.predict(inputs)?;
        out.resize(1, p.rows(), p.dim());
        out.mean.copy_from_slice(&p.mean);
        out.std.copy_from_slice(&p.aleatoric_std);
        Ok(())
    }
}

/// Checks the shape of a prediction batch against a fitted model's input dimension and
/// returns the number of rows.
pub(crate) fn batch_rows(
    model: &'static str,
    input_dim: Option<usize>,
    inputs: &[f64],
) -> Result<(usize, usize)> {
    let d = input_dim.ok_or(Error::NotFitted { model })?;
    if !inputs.len().is_multiple_of(d) {
        return Err(Error::invalid(
            "prediction inputs",
            format!("{} values", inputs.len()),
            format!("a multiple of the model's input dimension {d}"),
        ));
    }
    check_all_finite("prediction inputs", inputs)?;
    Ok((inputs.len() / d, d))
}
