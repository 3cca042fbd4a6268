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

use rand::SeedableRng;
use rand::rngs::StdRng;
use rayon::prelude::*;

use super::kernel::{Kernel, KernelKind, sq_dist};
use super::optim::{LbfgsConfig, minimize};
use super::{FitReport, Model, Prediction, Samples, batch_rows};
use super::{linalg, simd};
use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::seed;

/// Rows predicted together: the unit of parallel work, fixed so that results do not depend on
/// the number of threads.
pub(crate) const CHUNK: usize = 256;

/// Settings of an exact GP. All hyperparameters are in normalised units (inputs and targets
/// standardised to zero mean and unit variance).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct GpConfig {
    /// Kernel family.
    pub kernel: KernelKind,
    /// Initial lengthscale of every input dimension.
    pub initial_lengthscale: f64,
    /// Initial signal variance.
    pub initial_variance: f64,
    /// Initial (or, with `learn_noise = false`, fixed) noise variance.
    pub noise_variance: f64,
    /// Fit the noise variance with the kernel's hyperparameters.
    pub learn_noise: bool,
    /// Re-optimise the hyperparameters on every `optimize_every`-th fit (1: every fit; 0:
    /// never, keep the initial values). Fits in between keep the hyperparameters and extend
    /// the factor when the data only grew.
    pub optimize_every: usize,
    /// Largest number of points the marginal likelihood is optimised on; larger sets use a
    /// seeded random subset (the final posterior always uses every point).
    pub max_optimization_points: usize,
    /// The optimiser's settings.
    pub optimizer: LbfgsConfig,
    /// Bounds on each lengthscale.
    pub lengthscale_bounds: (f64, f64),
    /// Bounds on the signal variance.
    pub variance_bounds: (f64, f64),
    /// Bounds on the noise variance.
    pub noise_bounds: (f64, f64),
    /// Largest jitter added to the diagonal, relative to the signal variance, before a kernel
    /// matrix is declared not positive definite.
    pub max_jitter: f64,
    /// Seed of the optimisation subset.
    pub seed: u64,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            kernel: KernelKind::Rbf,
            initial_lengthscale: 1.0,
            initial_variance: 1.0,
            noise_variance: 1e-2,
            learn_noise: true,
            optimize_every: 1,
            max_optimization_points: 1000,
            optimizer: LbfgsConfig {
                max_iterations: 60,
                gradient_tolerance: 1e-4,
                relative_tolerance: 1e-6,
                ..Default::default()
            },
            lengthscale_bounds: (1e-2, 1e3),
            variance_bounds: (1e-3, 1e3),
            noise_bounds: (1e-8, 10.0),
            max_jitter: 1e-3,
            seed: 0,
        }
    }
}

fn check_range(name: &str, (lo, hi): (f64, f64)) -> Result<()> {
    if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("({lo}, {hi})"),
            "finite bounds with 0 < low <= high",
        ))
    }
}

fn check_within(name: &str, value: f64, (lo, hi): (f64, f64)) -> Result<()> {
    if value.is_finite() && lo <= value && value <= hi {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            value,
            format!("a value within its bounds [{lo}, {hi}]"),
        ))
    }
}

impl GpConfig {
    /// Checks every field; an invalid one is an [`Error::InvalidOption`] naming it.
    pub fn validate(&self) -> Result<()> {
        check_range("gp lengthscale_bounds", self.lengthscale_bounds)?;
        check_range("gp variance_bounds", self.variance_bounds)?;
        check_range("gp noise_bounds", self.noise_bounds)?;
        check_within(
            "gp initial_lengthscale",
            self.initial_lengthscale,
            self.lengthscale_bounds,
        )?;
        check_within(
            "gp initial_variance",
            self.initial_variance,
            self.variance_bounds,
        )?;
        check_within("gp noise_variance", self.noise_variance, self.noise_bounds)?;
        if self.max_optimization_points < 2 {
            return Err(Error::invalid(
                "gp max_optimization_points",
                self.max_optimization_points,
                "at least 2",
            ));
        }
        if !(self.max_jitter.is_finite() && self.max_jitter >= 0.0) {
            return Err(Error::invalid(
                "gp max_jitter",
                self.max_jitter,
                "a finite number >= 0",
            ));
        }
        Ok(())
    }
}

impl GpConfig {
    /// The configured starting hyperparameters for `d` inputs.
    pub fn initial_hyperparameters(&self, d: usize) -> Result<Hyperparameters> {
        Ok(Hyperparameters {
            kernel: Kernel::new(
                self.kernel,
                vec![self.initial_lengthscale; d],
                self.initial_variance,
            )?,
            noise_variance: self.noise_variance,
        })
    }
}

/// The hyperparameters of one output's GP.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hyperparameters {
    /// The kernel, with lengthscales and signal variance.
    pub kernel: Kernel,
    /// Observation-noise variance.
    pub noise_variance: f64,
}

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

/// Checks hyperparameters supplied by a caller.
pub(crate) fn validate_hyperparameters(hyper: &[Hyperparameters]) -> Result<()> {
    for h in hyper {
        Kernel::new(
            h.kernel.kind,
            h.kernel.lengthscales.clone(),
            h.kernel.variance,
        )?;
        if !(h.noise_variance.is_finite() && h.noise_variance > 0.0) {
            return Err(Error::invalid(
                "gp noise_variance",
                h.noise_variance,
                "a finite number > 0",
            ));
        }
    }
    Ok(())
}

/// The kept hyperparameters when they match `outputs` GPs on `d` inputs of the configured
/// kernel, else the configured start.
pub(crate) fn hyperparameters_for(
    config: &GpConfig,
    kept: Vec<Hyperparameters>,
    d: usize,
    outputs: usize,
) -> Result<Vec<Hyperparameters>> {
    let compatible = kept.len() == outputs
        && kept
            .iter()
            .all(|h| h.kernel.dim() == d && h.kernel.kind == config.kernel);
    if compatible {
        return Ok(kept);
    }
    (0..outputs)
        .map(|_| config.initial_hyperparameters(d))
        .collect()
}

/// Re-optimises every output's hyperparameters, in parallel, on the seeded subset of fit
/// number `fit`; `y` holds one column of `n` normalised targets per output. Returns the new
/// hyperparameters and the largest iteration count.
pub(crate) fn optimize_outputs(
    config: &GpConfig,
    hyper: &[Hyperparameters],
    x: &[f64],
    d: usize,
    y: &[f64],
    fit: usize,
) -> Result<(Vec<Hyperparameters>, usize)> {
    let n = x.len() / d;
    let subset = subset_rows(
        n,
        config.max_optimization_points,
        seed::derive(config.seed, fit as u64),
    );
    let xs: Vec<f64> = subset
        .iter()
        .flat_map(|&i| x[i * d..(i + 1) * d].iter().copied())
        .collect();
    let results: Vec<(Hyperparameters, usize)> = hyper
        .par_iter()
        .enumerate()
        .map(|(j, h)| {
            let ys: Vec<f64> = subset.iter().map(|&i| y[j * n + i]).collect();
            optimize_hyper(config, h, &xs, d, &ys)
        })
        .collect::<Result<_>>()?;
    let iterations = results.iter().map(|r| r.1).max().unwrap_or(0);
    Ok((results.into_iter().map(|r| r.0).collect(), iterations))
}

/// A seeded subset of `k` of `n` rows, in increasing order (all rows when `n <= k`).
fn subset_rows(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if n <= k {
        return idx;
    }
    let mut rng = StdRng::seed_from_u64(seed);
    for i in 0..k {
        let j = rand::RngExt::random_range(&mut rng, i..n);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx.sort_unstable();
    idx
}

/// The lower triangle (with the diagonal) of the `n × n` column-major kernel matrix of scaled
/// rows `s`; the strict upper triangle is zero.
fn gram(kernel: &Kernel, s: &[f64]) -> Vec<f64> {
    let d = kernel.dim();
    let n = s.len() / d;
    let mut out = vec![0.0; n * n];
    simd::cross_kernel(
        kernel.kind,
        kernel.variance,
        &simd::transpose(s, d),
        s,
        d,
        &mut out,
        true,
    );
    out
}

/// Factorises `K + σ_n² I` from the lower triangle of `K`, adding jitter `10⁻¹⁰ σ_f²,
/// 10⁻⁹ σ_f², …` up to `max_jitter σ_f²` until it succeeds. Returns the factor and the
/// jitter used.
fn factor_gram(
    gram: &[f64],
    n: usize,
    noise: f64,
    variance: f64,
    max_jitter: f64,
) -> Result<(Vec<f64>, f64)> {
    let mut jitter = 0.0;
    loop {
        let mut buf = gram.to_vec();
        for i in 0..n {
            buf[i * n + i] += noise + jitter;
        }
        if linalg::cholesky_in_place(&mut buf, n) {
            return Ok((buf, jitter));
        }
        jitter = if jitter == 0.0 {
            1e-10 * variance
        } else {
            jitter * 10.0
        };
        if jitter > max_jitter * variance * (1.0 + 1e-12) {
            return Err(Error::NotPositiveDefinite {
                what: "gp kernel matrix",
                jitter: jitter / 10.0,
            });
        }
    }
}

fn factor_with_jitter(
    kernel: &Kernel,
    s: &[f64],
    noise: f64,
    max_jitter: f64,
) -> Result<(Vec<f64>, f64)> {
    let n = s.len() / kernel.dim();
    factor_gram(&gram(kernel, s), n, noise, kernel.variance, max_jitter)
}

/// `α = L⁻ᵀ L⁻¹ y` and the negative log marginal likelihood.
fn solve_alpha(chol: &[f64], n: usize, y: &[f64]) -> (Vec<f64>, f64) {
    let mut a = y.to_vec();
    linalg::solve_lower(chol, n, &mut a, 1);
    let fit: f64 = a.iter().map(|v| v * v).sum();
    linalg::solve_lower_transpose(chol, n, &mut a, 1);
    let nlml = 0.5 * fit
        + linalg::half_log_det(chol, n)
        + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    (a, nlml)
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
        scaled_t: simd::transpose(&s, d),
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
        .cross_scaled(&simd::transpose(s_old, d), s_new, &mut v);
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
        scaled_t: simd::transpose(&s, d),
        chol,
        alpha,
        jitter: old.jitter,
        nlml,
    })
}

/// Parameter vector: `[log ℓ₁ … log ℓ_d, log σ_f², (log σ_n²)]`.
fn pack(h: &Hyperparameters, learn_noise: bool) -> Vec<f64> {
    let mut p: Vec<f64> = h.kernel.lengthscales.iter().map(|l| l.ln()).collect();
    p.push(h.kernel.variance.ln());
    if learn_noise {
        p.push(h.noise_variance.ln());
    }
    p
}

fn unpack(p: &[f64], kind: KernelKind, d: usize, fixed_noise: Option<f64>) -> Hyperparameters {
    Hyperparameters {
        kernel: Kernel {
            kind,
            lengthscales: p[..d].iter().map(|v| v.exp()).collect(),
            variance: p[d].exp(),
        },
        noise_variance: fixed_noise.unwrap_or_else(|| p[d + 1].exp()),
    }
}

/// Negative log marginal likelihood and its gradient w.r.t. the packed log-parameters, or
/// `None` when the kernel matrix cannot be factorised.
///
/// With `W = K⁻¹ − α αᵀ`, `∂/∂θ = ½ tr(W ∂K/∂θ)`; every derivative is a per-pair factor times
/// a kernel quantity, so one pass over the lower triangle accumulates all of them.
pub(crate) fn nlml_and_gradient(
    h: &Hyperparameters,
    x: &[f64],
    y: &[f64],
    learn_noise: bool,
    max_jitter: f64,
    grad: &mut [f64],
) -> Option<f64> {
    let d = h.kernel.dim();
    let n = y.len();
    let s = h.kernel.scale_inputs(x);
    let k_lower = gram(&h.kernel, &s);
    let (chol, _) =
        factor_gram(&k_lower, n, h.noise_variance, h.kernel.variance, max_jitter).ok()?;
    let (alpha, nlml) = solve_alpha(&chol, n, y);
    let mut w = linalg::inverse_from_cholesky(&chol, n);
    grad.fill(0.0);
    let mut trace_w = 0.0;
    for j in 0..n {
        let sj = &s[j * d..(j + 1) * d];
        let col = &mut w[j * n..(j + 1) * n];
        let kcol = &k_lower[j * n..(j + 1) * n];
        for i in j..n {
            let si = &s[i * d..(i + 1) * d];
            let wij = col[i] - alpha[i] * alpha[j];
            // Off-diagonal pairs appear twice in the trace.
            let weight = if i == j { 0.5 * wij } else { wij };
            if i == j {
                trace_w += wij;
            }
            let k = kcol[i];
            let r2 = sq_dist(si, sj);
            let g = weight * h.kernel.lengthscale_factor(r2, k);
            for dd in 0..d {
                let diff = si[dd] - sj[dd];
                grad[dd] += g * diff * diff;
            }
            grad[d] += weight * k;
        }
    }
    if learn_noise {
        grad[d + 1] = 0.5 * h.noise_variance * trace_w;
    }
    Some(nlml)
}

fn optimize_hyper(
    config: &GpConfig,
    start: &Hyperparameters,
    x: &[f64],
    d: usize,
    y: &[f64],
) -> Result<(Hyperparameters, usize)> {
    let learn_noise = config.learn_noise;
    let fixed_noise = (!learn_noise).then_some(config.noise_variance);
    let mut x0 = pack(start, learn_noise);
    let (ll, lu) = config.lengthscale_bounds;
    let (vl, vu) = config.variance_bounds;
    let (nl, nu) = config.noise_bounds;
    let mut lower = vec![ll.ln(); d];
    let mut upper = vec![lu.ln(); d];
    lower.push(vl.ln());
    upper.push(vu.ln());
    if learn_noise {
        lower.push(nl.ln());
        upper.push(nu.ln());
    }
    for ((v, l), u) in x0.iter_mut().zip(&lower).zip(&upper) {
        *v = v.clamp(*l, *u);
    }
    let kind = config.kernel;
    let objective = |p: &[f64], g: &mut [f64]| {
        let h = unpack(p, kind, d, fixed_noise);
        nlml_and_gradient(&h, x, y, learn_noise, config.max_jitter, g)
    };
    let first = minimize(objective, &x0, &lower, &upper, &config.optimizer);
    let best = match first {
        Ok(m) => m,
        // The warm start may be unusable for new data; restart from the defaults.
        Err(_) => {
            let fresh = config.initial_hyperparameters(d)?;
            minimize(
                objective,
                &pack(&fresh, learn_noise),
                &lower,
                &upper,
                &config.optimizer,
            )?
        }
    };
    Ok((unpack(&best.x, kind, d, fixed_noise), best.iterations))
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

    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport> {
        let start = Instant::now();
        let every = self.config.optimize_every;
        let due = every > 0 && self.fits.is_multiple_of(every);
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

/// One output's mean in normalised units, `μ̃(x̃) = Σ_p w_p k(x̃/ℓ, t_p)`: the kernel, the
/// scaled points `t` dimension-major and the weights `w`.
pub(crate) type MeanTerms<'a> = (&'a Kernel, &'a [f64], &'a [f64]);

/// The analytic mean Jacobian shared by the exact and sparse GPs (layout of
/// [`Model::mean_jacobian_into`]), one [`MeanTerms`] per output.
pub(crate) fn mean_jacobian(
    model: &'static str,
    input_norm: &Standardizer,
    target_norm: &Standardizer,
    terms: &[MeanTerms<'_>],
    inputs: &[f64],
    out: &mut Vec<f64>,
) -> Result<()> {
    let (rows, d) = batch_rows(model, Some(input_norm.dim()), inputs)?;
    let m = terms.len();
    out.clear();
    out.resize(rows * m * d, 0.0);
    let (x_scale, y_scale) = (input_norm.scale(), target_norm.scale());
    // Rows are independent, so the fixed chunks only spread the work.
    inputs
        .par_chunks(CHUNK * d)
        .zip(out.par_chunks_mut(CHUNK * m * d))
        .try_for_each(|(xin, jac)| {
            let mut xs = xin.to_vec();
            input_norm.transform(&mut xs)?;
            let mut s = vec![0.0; d];
            let mut scratch = Vec::new();
            for (x, jrow) in xs.chunks_exact(d).zip(jac.chunks_exact_mut(m * d)) {
                for (j, ((kernel, t, w), g)) in
                    terms.iter().zip(jrow.chunks_exact_mut(d)).enumerate()
                {
                    s.copy_from_slice(x);
                    kernel.scale_inputs_into(&mut s);
                    kernel.weighted_gradient(t, w, &s, &mut scratch, g);
                    // Chain rule back to the caller's units: s = (x − m_x) / (σ_x ℓ) and
                    // μ = μ̃ σ_y + m_y.
                    for ((g, sx), l) in g.iter_mut().zip(x_scale).zip(&kernel.lengthscales) {
                        *g *= y_scale[j] / (sx * l);
                    }
                }
            }
            Ok::<(), Error>(())
        })?;
    check_jacobian(model, out)
}

/// A non-finite Jacobian entry is a numerical failure of the model, as for predictions.
pub(crate) fn check_jacobian(model: &'static str, jacobian: &[f64]) -> Result<()> {
    match jacobian.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::Numerical {
            what: model,
            reason: format!(
                "mean jacobian value {} at index {index} is not finite",
                jacobian[index]
            ),
        }),
        None => Ok(()),
    }
}

impl GaussianProcess {
    fn predict_impl(&self, inputs: &[f64], out: &mut Prediction, with_std: bool) -> Result<()> {
        let (rows, d) = batch_rows("gp", self.input_dim(), inputs)?;
        let f = self
            .fitted
            .as_ref()
            .ok_or(Error::NotFitted { model: "gp" })?;
        let m = f.output_dim;
        let n = f.len();
        out.resize(rows, m);
        let hyper = &self.hyper;
        inputs
            .par_chunks(CHUNK * d)
            .zip(out.mean.par_chunks_mut(CHUNK * m))
            .zip(out.epistemic_std.par_chunks_mut(CHUNK * m))
            .zip(out.aleatoric_std.par_chunks_mut(CHUNK * m))
            .try_for_each(|(((xin, mean), ep), al)| {
                let c = xin.len() / d;
                let mut xs = xin.to_vec();
                f.input_norm.transform(&mut xs)?;
                let mut kc = vec![0.0; n * c];
                let mut s = vec![0.0; xs.len()];
                for (j, (h, p)) in hyper.iter().zip(&f.posteriors).enumerate() {
                    s.copy_from_slice(&xs);
                    h.kernel.scale_inputs_into(&mut s);
                    h.kernel.cross_scaled(&p.scaled_t, &s, &mut kc);
                    for (i, col) in kc.chunks_exact(n).enumerate() {
                        mean[i * m + j] = simd::dot(col, &p.alpha);
                    }
                    if !with_std {
                        continue;
                    }
                    linalg::solve_lower(&p.chol, n, &mut kc, c);
                    let prior = h.kernel.diag();
                    let noise_std = (h.noise_variance + p.jitter).sqrt();
                    for (i, col) in kc.chunks_exact(n).enumerate() {
                        let explained = simd::dot(col, col);
                        ep[i * m + j] = (prior - explained).max(0.0).sqrt();
                        al[i * m + j] = noise_std;
                    }
                }
                f.target_norm.inverse(mean)?;
                if with_std {
                    f.target_norm.scale_stds(ep)?;
                    f.target_norm.scale_stds(al)?;
                }
                Ok::<(), Error>(())
            })?;
        if with_std {
            out.check_finite("gp prediction")
        } else {
            crate::model::check_all_finite("gp prediction mean", &out.mean)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marginal_likelihood_gradient_matches_finite_differences() {
        let d = 2;
        let n = 25;
        let x: Vec<f64> = (0..n * d)
            .map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0)
            .collect();
        let y: Vec<f64> = (0..n)
            .map(|i| (x[i * d] * 2.0).sin() + 0.3 * x[i * d + 1])
            .collect();
        for kind in [KernelKind::Rbf, KernelKind::Matern52] {
            let h = Hyperparameters {
                kernel: Kernel::new(kind, vec![0.7, 1.9], 1.4).unwrap(),
                noise_variance: 0.05,
            };
            let p = pack(&h, true);
            let mut g = vec![0.0; p.len()];
            nlml_and_gradient(&h, &x, &y, true, 0.0, &mut g).unwrap();
            for k in 0..p.len() {
                let eps = 1e-5;
                let mut pp = p.clone();
                pp[k] += eps;
                let mut pm = p.clone();
                pm[k] -= eps;
                let mut scratch = vec![0.0; p.len()];
                let fp =
                    nlml_and_gradient(&unpack(&pp, kind, d, None), &x, &y, true, 0.0, &mut scratch)
                        .unwrap();
                let fm =
                    nlml_and_gradient(&unpack(&pm, kind, d, None), &x, &y, true, 0.0, &mut scratch)
                        .unwrap();
                let fd = (fp - fm) / (2.0 * eps);
                assert!(
                    (fd - g[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{kind} parameter {k}: analytic {} vs finite difference {fd}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn subsets_are_seeded_sorted_and_distinct() {
        let a = subset_rows(100, 10, 7);
        assert_eq!(a, subset_rows(100, 10, 7));
        assert_ne!(a, subset_rows(100, 10, 8));
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(subset_rows(5, 10, 0), vec![0, 1, 2, 3, 4]);
    }
}
