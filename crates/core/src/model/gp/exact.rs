//! Exact Gaussian-process regression, one independent GP per output dimension.
//!
//! Each output has its own ARD kernel and noise variance, fitted by maximising the log marginal
//! likelihood with analytic gradients (L-BFGS on log-parameters, within bounds, warm-started
//! from the previous fit). The posterior is held as a Cholesky factor of `K + σ_n² I`; when new
//! rows extend the previous training set and the hyperparameters are kept, the factor is
//! extended by a block update (O(n²m) instead of O((n+m)³)).
//!
//! Epistemic std is the posterior std of `f`; aleatoric std is the noise std. Both come back in
//! the caller's target units.
//!
//! # Example
//! ```
//! use rfx_core::model::{GaussianProcess, GpConfig, Model, Samples};
//!
//! // y = sin(3x) on 30 points of [−1, 1].
//! let x: Vec<f64> = (0..30).map(|i| -1.0 + 2.0 * i as f64 / 29.0).collect();
//! let y: Vec<f64> = x.iter().map(|x| (3.0 * x).sin()).collect();
//! let mut gp = GaussianProcess::new(GpConfig::default())?;
//! gp.fit(Samples::new(&x, &y, 1, 1)?)?;
//! let p = gp.predict(&[0.5, 4.0])?;
//! assert!((p.mean[0] - 1.5f64.sin()).abs() < 0.05);
//! assert!(p.epistemic_std[1] > 10.0 * p.epistemic_std[0]); // far from the data
//! # Ok::<(), rfx_core::Error>(())
//! ```

use std::time::Instant;

use rayon::prelude::*;

use super::factor::{factor_with_jitter, gram, solve_alpha};
use super::hyper::{
    GpConfig, Hyperparameters, hyperparameters_for, optimize_outputs, validate_hyperparameters,
};
use super::jacobian::{MeanTerms, mean_jacobian};
use super::predict::{Names, Normalised, predict_chunked};
use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::model::{FitReport, Model, Prediction, Samples};
use crate::model::{kernel_matrix, linalg};

/// The posterior of one output: factor of `K + (σ_n² + jitter) I` and `α = (K + …)⁻¹ y`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Posterior {
    /// Training inputs divided by this output's lengthscales, dimension-major.
    scaled_t: Vec<f64>,
    /// Column-major lower-triangular factor, `n × n`.
    chol: Vec<f64>,
    alpha: Vec<f64>,
    jitter: f64,
    /// Negative log marginal likelihood of all `n` points.
    nlml: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Fitted {
    input_dim: usize,
    output_dim: usize,
    input_norm: Standardizer,
    target_norm: Standardizer,
    /// The training data as given, to recognise an extension of it.
    raw_inputs: Vec<f64>,
    raw_targets: Vec<f64>,
    /// Normalised inputs, row-major.
    x: Vec<f64>,
    /// Normalised targets, column-major (one contiguous column per output).
    y: Vec<f64>,
    posteriors: Vec<Posterior>,
}

impl Fitted {
    fn len(&self) -> usize {
        self.x.len() / self.input_dim
    }
}

/// An exact GP with one independent GP per output dimension. See the module docs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GaussianProcess {
    config: GpConfig,
    /// Per output; kept across fits as the warm start.
    hyper: Vec<Hyperparameters>,
    fitted: Option<Fitted>,
    fits: usize,
}

impl GaussianProcess {
    /// An unfitted GP; the configuration is validated here.
    pub fn new(config: GpConfig) -> Result<Self> {
        config.validate()?;
        Ok(GaussianProcess {
            config,
            hyper: Vec::new(),
            fitted: None,
            fits: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GpConfig {
        &self.config
    }

    /// Hyperparameters per output (empty before the first fit).
    pub fn hyperparameters(&self) -> &[Hyperparameters] {
        &self.hyper
    }

    /// Replaces the hyperparameters (one entry per output); they take effect at the next fit,
    /// as the kept values or as the optimiser's start.
    pub fn set_hyperparameters(&mut self, hyper: Vec<Hyperparameters>) -> Result<()> {
        validate_hyperparameters(&hyper)?;
        self.hyper = hyper;
        Ok(())
    }

    /// The lengthscales of `output`'s kernel in the caller's input units (the normalised ones
    /// times the input scales), or `None` before the first fit or for an unknown output.
    pub fn input_lengthscales(&self, output: usize) -> Option<Vec<f64>> {
        let f = self.fitted.as_ref()?;
        let h = self.hyper.get(output)?;
        Some(
            h.kernel
                .lengthscales
                .iter()
                .zip(f.input_norm.scale())
                .map(|(l, s)| l * s)
                .collect(),
        )
    }

    /// Number of training points of the current posterior (0 before the first fit).
    pub fn len(&self) -> usize {
        self.fitted.as_ref().map_or(0, Fitted::len)
    }

    /// `true` before the first fit.
    pub fn is_empty(&self) -> bool {
        self.fitted.is_none()
    }

    /// Negative log marginal likelihood of the training data per output, in normalised units.
    pub fn negative_log_marginal_likelihood(&self) -> Vec<f64> {
        self.fitted
            .as_ref()
            .map(|f| f.posteriors.iter().map(|p| p.nlml).collect())
            .unwrap_or_default()
    }

    /// The theoretical confidence scale per output (Chowdhury & Gopalan, 2017):
    /// `β = B + sqrt(2 (γ + 1 + ln(1/δ)))`, with `γ = ½ log det(I + σ_n⁻² K)` the information
    /// gain of the training set, `B` a bound on the RKHS norm of the (normalised) target
    /// function and the noise taken as `σ_n`-sub-Gaussian. It grows with the data and is
    /// usually far more conservative than a scale calibrated on held-out data.
    pub fn beta(&self, delta: f64, rkhs_norm: f64) -> Result<Vec<f64>> {
        if !(delta > 0.0 && delta < 1.0) {
            return Err(Error::invalid(
                "beta delta",
                delta,
                "a probability in (0, 1)",
            ));
        }
        if !(rkhs_norm.is_finite() && rkhs_norm >= 0.0) {
            return Err(Error::invalid(
                "beta rkhs_norm",
                rkhs_norm,
                "a finite number >= 0",
            ));
        }
        let f = self
            .fitted
            .as_ref()
            .ok_or(Error::NotFitted { model: "gp" })?;
        let n = f.len();
        Ok(f.posteriors
            .iter()
            .zip(&self.hyper)
            .map(|(p, h)| {
                let gamma = linalg::half_log_det(&p.chol, n)
                    - 0.5 * n as f64 * (h.noise_variance + p.jitter).ln();
                rkhs_norm + (2.0 * (gamma.max(0.0) + 1.0 + (1.0 / delta).ln())).sqrt()
            })
            .collect())
    }

    /// Appends rows to the training set keeping hyperparameters and normalisation, extending
    /// each output's Cholesky factor by a block update. If the extended block is not positive
    /// definite, the whole factor is recomputed with jitter escalation.
    pub fn extend(&mut self, data: Samples<'_>) -> Result<FitReport> {
        let start = Instant::now();
        let fitted = self
            .fitted
            .as_mut()
            .ok_or(Error::NotFitted { model: "gp" })?;
        if data.input_dim() != fitted.input_dim || data.output_dim() != fitted.output_dim {
            return Err(Error::Dimension {
                what: "gp extension (input_dim + output_dim)",
                expected: fitted.input_dim + fitted.output_dim,
                got: data.input_dim() + data.output_dim(),
            });
        }
        let n = fitted.len();
        let m = data.len();
        let d = fitted.input_dim;
        // The extended factors are built while the old ones are still held.
        let mut need = self.config.footprint(n + m, d, fitted.output_dim);
        need.add(crate::memory::Need::count(
            "gp previous training rows² × outputs",
            &[n, n, fitted.output_dim],
            "kernel entries",
            8,
        ));
        need.check()?;
        let mut x_new = data.inputs().to_vec();
        fitted.input_norm.transform(&mut x_new)?;
        let mut t_new = data.targets().to_vec();
        fitted.target_norm.transform(&mut t_new)?;
        fitted.raw_inputs.extend_from_slice(data.inputs());
        fitted.raw_targets.extend_from_slice(data.targets());
        let mut x = std::mem::take(&mut fitted.x);
        x.extend_from_slice(&x_new);
        let outputs = fitted.output_dim;
        let mut y = vec![0.0; (n + m) * outputs];
        for j in 0..outputs {
            y[j * (n + m)..j * (n + m) + n].copy_from_slice(&fitted.y[j * n..(j + 1) * n]);
            for i in 0..m {
                y[j * (n + m) + n + i] = t_new[i * outputs + j];
            }
        }
        let max_jitter = self.config.max_jitter;
        let posteriors: Vec<Posterior> = fitted
            .posteriors
            .par_iter()
            .zip(&self.hyper)
            .enumerate()
            .map(|(j, (old, h))| {
                let yj = &y[j * (n + m)..(j + 1) * (n + m)];
                extend_posterior(old, h, &x, d, n, yj, max_jitter)
            })
            .collect::<Result<_>>()?;
        fitted.x = x;
        fitted.y = y;
        fitted.posteriors = posteriors;
        self.fits += 1;
        Ok(self.report(start, 0, true))
    }

    /// Recomputes every factor from scratch with the current hyperparameters and normalisation
    /// (the reference an extended factor is tested against).
    pub fn refactor(&mut self) -> Result<()> {
        let fitted = self
            .fitted
            .as_mut()
            .ok_or(Error::NotFitted { model: "gp" })?;
        let n = fitted.len();
        let d = fitted.input_dim;
        let max_jitter = self.config.max_jitter;
        fitted.posteriors = self
            .hyper
            .par_iter()
            .enumerate()
            .map(|(j, h)| posterior(h, &fitted.x, d, &fitted.y[j * n..(j + 1) * n], max_jitter))
            .collect::<Result<_>>()?;
        Ok(())
    }

    fn report(&self, start: Instant, iterations: usize, incremental: bool) -> FitReport {
        let f = self.fitted.as_ref();
        let n = f.map_or(0, Fitted::len);
        FitReport {
            samples: n,
            loss: f.map_or(f64::NAN, |f| {
                f.posteriors.iter().map(|p| p.nlml).sum::<f64>() / n.max(1) as f64
            }),
            validation_loss: None,
            iterations,
            incremental,
            jitter: f.map_or(0.0, |f| {
                f.posteriors.iter().map(|p| p.jitter).fold(0.0, f64::max)
            }),
            seconds: start.elapsed().as_secs_f64(),
        }
    }

    fn extends_previous(&self, data: &Samples<'_>) -> bool {
        let Some(f) = &self.fitted else { return false };
        data.input_dim() == f.input_dim
            && data.output_dim() == f.output_dim
            && data.len() > f.len()
            && bit_equal(&data.inputs()[..f.raw_inputs.len()], &f.raw_inputs)
            && bit_equal(&data.targets()[..f.raw_targets.len()], &f.raw_targets)
    }

    fn full_fit(&mut self, data: Samples<'_>, optimize: bool) -> Result<usize> {
        let d = data.input_dim();
        let outputs = data.output_dim();
        let n = data.len();
        let input_norm = Standardizer::fit(data.inputs(), d)?;
        let target_norm = Standardizer::fit(data.targets(), outputs)?;
        let mut x = data.inputs().to_vec();
        input_norm.transform(&mut x)?;
        let mut t = data.targets().to_vec();
        target_norm.transform(&mut t)?;
        let mut y = vec![0.0; n * outputs];
        for (i, row) in t.chunks_exact(outputs).enumerate() {
            for (j, v) in row.iter().enumerate() {
                y[j * n + i] = *v;
            }
        }
        self.hyper =
            hyperparameters_for(&self.config, std::mem::take(&mut self.hyper), d, outputs)?;
        let mut iterations = 0;
        if optimize {
            let (hyper, its) = optimize_outputs(&self.config, &self.hyper, &x, d, &y, self.fits)?;
            self.hyper = hyper;
            iterations = its;
        }
        let max_jitter = self.config.max_jitter;
        let posteriors = self
            .hyper
            .par_iter()
            .enumerate()
            .map(|(j, h)| posterior(h, &x, d, &y[j * n..(j + 1) * n], max_jitter))
            .collect::<Result<_>>()?;
        self.fitted = Some(Fitted {
            input_dim: d,
            output_dim: outputs,
            input_norm,
            target_norm,
            raw_inputs: data.inputs().to_vec(),
            raw_targets: data.targets().to_vec(),
            x,
            y,
            posteriors,
        });
        Ok(iterations)
    }
}

fn bit_equal(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn posterior(
    h: &Hyperparameters,
    x: &[f64],
    d: usize,
    y: &[f64],
    max_jitter: f64,
) -> Result<Posterior> {
    let s = h.kernel.scale_inputs(x);
    debug_assert_eq!(s.len() / d, y.len());
    let (chol, jitter) = factor_with_jitter(&h.kernel, &s, h.noise_variance, max_jitter)?;
    let (alpha, nlml) = solve_alpha(&chol, y.len(), y);
    Ok(Posterior {
        scaled_t: kernel_matrix::transpose(&s, d),
        chol,
        alpha,
        jitter,
        nlml,
    })
}

/// Block update of the factor: with `L₁₁` the old factor, `L₂₁ = K₂₁ L₁₁⁻ᵀ` and
/// `L₂₂ = chol(K₂₂ − L₂₁ L₂₁ᵀ)`.
fn extend_posterior(
    old: &Posterior,
    h: &Hyperparameters,
    x: &[f64],
    d: usize,
    n: usize,
    y: &[f64],
    max_jitter: f64,
) -> Result<Posterior> {
    let total = x.len() / d;
    let m = total - n;
    let s = h.kernel.scale_inputs(x);
    let (s_old, s_new) = s.split_at(n * d);
    // V = L₁₁⁻¹ K₁₂ (n × m), column-major.
    let mut v = vec![0.0; n * m];
    h.kernel
        .cross_scaled(&kernel_matrix::transpose(s_old, d), s_new, &mut v);
    linalg::solve_lower(&old.chol, n, &mut v, m);
    // S = K₂₂ + (σ² + jitter) I − Vᵀ V.
    let mut schur = gram(&h.kernel, s_new);
    for j in 0..m {
        schur[j * m + j] += h.noise_variance + old.jitter;
        for i in j + 1..m {
            schur[i * m + j] = schur[j * m + i];
        }
    }
    linalg::matmul_tn(&v, &v, &mut schur, n, m, m, -1.0, true);
    if !linalg::cholesky_in_place(&mut schur, m) {
        return posterior(h, x, d, y, max_jitter);
    }
    let mut chol = vec![0.0; total * total];
    for j in 0..n {
        chol[j * total..j * total + n].copy_from_slice(&old.chol[j * n..(j + 1) * n]);
        for i in 0..m {
            chol[j * total + n + i] = v[i * n + j];
        }
    }
    for j in 0..m {
        chol[(n + j) * total + n..(n + j + 1) * total].copy_from_slice(&schur[j * m..(j + 1) * m]);
    }
    let (alpha, nlml) = solve_alpha(&chol, total, y);
    Ok(Posterior {
        scaled_t: kernel_matrix::transpose(&s, d),
        chol,
        alpha,
        jitter: old.jitter,
        nlml,
    })
}

impl Model for GaussianProcess {
    fn name(&self) -> &'static str {
        "gp"
    }

    fn input_dim(&self) -> Option<usize> {
        self.fitted.as_ref().map(|f| f.input_dim)
    }

    fn output_dim(&self) -> Option<usize> {
        self.fitted.as_ref().map(|f| f.output_dim)
    }

    fn input_scaling(&self) -> Option<(&[f64], &[f64])> {
        self.fitted
            .as_ref()
            .map(|f| (f.input_norm.mean(), f.input_norm.scale()))
    }

    fn output_scale(&self) -> Option<&[f64]> {
        self.fitted.as_ref().map(|f| f.target_norm.scale())
    }

    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport> {
        let start = Instant::now();
        self.config
            .footprint(data.len(), data.input_dim(), data.output_dim())
            .check()?;
        let due = self.config.optimization_due(self.fits, data.len());
        if !due && self.extends_previous(&data) {
            let n = self.len();
            return self.extend(data.rows(n..data.len()));
        }
        let iterations = self.full_fit(data, due)?;
        self.fits += 1;
        Ok(self.report(start, iterations, false))
    }

    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.predict_impl(inputs, out, true)
    }

    fn predict_mean_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.predict_impl(inputs, out, false)
    }

    /// Analytic: the mean is `Σ_i α_i k(x, x_i)` per output.
    fn mean_jacobian_into(&self, inputs: &[f64], out: &mut Vec<f64>) -> Result<()> {
        let f = self
            .fitted
            .as_ref()
            .ok_or(Error::NotFitted { model: "gp" })?;
        let terms: Vec<MeanTerms<'_>> = self
            .hyper
            .iter()
            .zip(&f.posteriors)
            .map(|(h, p)| (&h.kernel, &p.scaled_t[..], &p.alpha[..]))
            .collect();
        mean_jacobian("gp", &f.input_norm, &f.target_norm, &terms, inputs, out)
    }
}

impl GaussianProcess {
    fn predict_impl(&self, inputs: &[f64], out: &mut Prediction, with_std: bool) -> Result<()> {
        let names = Names {
            model: "gp",
            prediction: "gp prediction",
            mean: "gp prediction mean",
        };
        let Some(f) = self.fitted.as_ref() else {
            return predict_chunked(&names, None, inputs, out, with_std, |_, _, _, _| {});
        };
        let fitted = Normalised {
            input_dim: f.input_dim,
            output_dim: f.output_dim,
            input_norm: &f.input_norm,
            target_norm: &f.target_norm,
        };
        let d = f.input_dim;
        let m = f.output_dim;
        let n = f.len();
        let hyper = &self.hyper;
        predict_chunked(
            &names,
            Some(fitted),
            inputs,
            out,
            with_std,
            |xs, mean, ep, al| {
                let c = xs.len() / d;
                let mut kc = vec![0.0; n * c];
                let mut s = vec![0.0; xs.len()];
                for (j, (h, p)) in hyper.iter().zip(&f.posteriors).enumerate() {
                    s.copy_from_slice(xs);
                    h.kernel.scale_inputs_into(&mut s);
                    h.kernel.cross_scaled(&p.scaled_t, &s, &mut kc);
                    for (i, col) in kc.chunks_exact(n).enumerate() {
                        mean[i * m + j] = kernel_matrix::dot(col, &p.alpha);
                    }
                    if !with_std {
                        continue;
                    }
                    linalg::solve_lower(&p.chol, n, &mut kc, c);
                    let prior = h.kernel.diag();
                    let noise_std = (h.noise_variance + p.jitter).sqrt();
                    for (i, col) in kc.chunks_exact(n).enumerate() {
                        let explained = kernel_matrix::dot(col, col);
                        ep[i * m + j] = (prior - explained).max(0.0).sqrt();
                        al[i * m + j] = noise_std;
                    }
                }
            },
        )
    }
}
