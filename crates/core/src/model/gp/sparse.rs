//! Sparse GP for planning speed: Titsias' variational (VFE) approximation with inducing
//! points chosen by greedy maximum variance, as many as the data needs.
//!
//! Per output, the inducing points are picked from the training inputs by a pivoted
//! Cholesky factorisation of `K_nn`: each step takes the point the current selection explains
//! worst, the one with the largest residual variance `k(x,x) − Q(x,x)` (the variance an
//! exact GP would have there without noise, given only the inducing points). Points are added
//! until every training point's residual is at most `inducing_tolerance × σ²` (a small
//! fraction of the noise variance, where VFE's predictions meet the exact GP's) or the budget
//! `inducing_points` is spent. So the inducing set grows with the region the data covers:
//! exploration data spread over the whole state space gets more points than data near one
//! state, where a fixed `M` would leave the explored region's variance at the prior (the
//! curves in RESULTS.md, "Pendulum, sparse GP"). The pivoted factor `G` (`n × M`) is exactly `K_nm L_m⁻ᵀ`, so the posterior needs no
//! further kernel evaluations:
//! `B = I + σ⁻² GᵀG`, mean weights `w = L_m⁻ᵀ B⁻¹ σ⁻² Gᵀ y`, and
//! `var(x) = k(x,x) − k_mᵀ Q k_m` with `Q = L_m⁻ᵀ (I − B⁻¹) L_m⁻¹ = R Rᵀ`.
//! A query costs `O(M)` for the mean and `O(M²)` for the variance, computed for a whole batch
//! as matrix products.
//!
//! Calibration: VFE keeps the `k(x,x) − Q(x,x)` term, so far from the inducing points the
//! variance returns to the prior (the subset-of-regressors approximation would shrink it to
//! zero there). With the training data explained well by `M` points the predictions match the
//! exact GP; with too few points the variance is mostly larger than the exact GP's (measured in
//! `tests/integration/model_sparse.rs`: 30 inducing points for 400 points give a median std
//! ratio of 4.8, a minimum of 0.94, and 0.2 % of queries below the exact std), so calibration
//! on held-out data matters for it as for any model. Hyperparameters are those of an exact GP fitted on
//! a subset of at most `gp.max_optimization_points` points.
//!
//! # Example
//! ```
//! use rfx_core::model::{Model, Samples, SparseGaussianProcess, SparseGpConfig};
//!
//! let x: Vec<f64> = (0..400).map(|i| -2.0 + 4.0 * i as f64 / 399.0).collect();
//! let y: Vec<f64> = x.iter().map(|x| x.sin()).collect();
//! let mut gp = SparseGaussianProcess::new(SparseGpConfig { inducing_points: 30, ..Default::default() })?;
//! gp.fit(Samples::new(&x, &y, 1, 1)?)?;
//! let p = gp.predict(&[0.3])?;
//! assert!((p.mean[0] - 0.3f64.sin()).abs() < 0.02);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use std::time::Instant;

use rayon::prelude::*;

use super::hyper::{
    GpConfig, Hyperparameters, hyperparameters_for, optimize_outputs, validate_hyperparameters,
};
use super::jacobian::{MeanTerms, mean_jacobian};
use super::predict::{Names, Normalised, predict_chunked};
use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};
use crate::model::kernel::Kernel;
use crate::model::{FitReport, Model, Prediction, Samples};
use crate::model::{kernel_matrix, linalg};

/// Settings of the sparse GP.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SparseGpConfig {
    /// Kernel, hyperparameter and optimiser settings, as for the exact GP.
    pub gp: GpConfig,
    /// The budget: at most this many inducing points `M` per output.
    pub inducing_points: usize,
    /// Inducing points are added until every training point's residual variance is at most
    /// `inducing_tolerance × σ²` (σ² the fitted noise variance, normalised). 0 spends the
    /// whole budget (unless the data has fewer distinct points): a fixed `M`.
    pub inducing_tolerance: f64,
    /// ... or at most `inducing_floor × σ_f²`, whichever is larger: on near-noise-free data a
    /// residual below rounding of `k(x,x)` says nothing, and points chosen for it are
    /// near-duplicates that make `K_mm` singular.
    pub inducing_floor: f64,
}

impl Default for SparseGpConfig {
    fn default() -> Self {
        SparseGpConfig {
            gp: GpConfig::default(),
            inducing_points: 1000,
            // 1 % of the noise: the Nyström error is then far below what the data can
            // resolve, and the VFE bound's trace term below 0.005 per point.
            inducing_tolerance: 0.01,
            inducing_floor: 1e-14,
        }
    }
}

impl SparseGpConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.gp.validate().map_err(|e| e.within("gp"))?;
        if self.inducing_points == 0 {
            return Err(Error::invalid("inducing_points", 0, "at least 1"));
        }
        if !(self.inducing_tolerance.is_finite() && self.inducing_tolerance >= 0.0) {
            return Err(Error::invalid(
                "inducing_tolerance",
                self.inducing_tolerance,
                "a finite number >= 0 (a fraction of the noise variance)",
            ));
        }
        if !(self.inducing_floor.is_finite() && (0.0..1.0).contains(&self.inducing_floor)) {
            return Err(Error::invalid(
                "inducing_floor",
                self.inducing_floor,
                "a number in [0, 1) (a fraction of the signal variance)",
            ));
        }
        Ok(())
    }

    /// A lower bound of the memory a fit on `rows` rows of `din` inputs and `dout` outputs
    /// holds, with `M = min(inducing_points, rows)` (the budget, which the data may not
    /// need): one output's `rows × M` factor, every
    /// output's two `M × M` factors, the hyperparameter subset's kernel matrix and the data.
    pub fn footprint(&self, rows: usize, din: usize, dout: usize) -> Footprint {
        let m = self.inducing_points.min(rows);
        let k = self.gp.max_optimization_points.min(rows);
        let mut f = Footprint::default();
        f.add(Need::count(
            "sparse gp training rows × inducing_points",
            &[rows, m],
            "factor entries",
            8,
        ));
        f.add(Need::count(
            "sparse gp inducing_points² × outputs × 2",
            &[m, m, dout, 2],
            "factor entries",
            8,
        ));
        f.add(Need::count(
            "sparse gp max_optimization_points²",
            &[k, k],
            "kernel entries",
            8,
        ));
        f.add(Need::count(
            "sparse gp training rows",
            &[rows],
            "rows",
            16 * (din + dout),
        ));
        f
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct SparseOutput {
    /// Inducing inputs divided by the lengthscales, dimension-major `d × M`.
    inducing: Vec<f64>,
    /// Indices of the inducing points in the training set.
    indices: Vec<usize>,
    /// Mean weights: `μ(x) = k_m(x)ᵀ w`.
    weights: Vec<f64>,
    /// Column-major `M × M` lower factor `L_m` of `K_mm` (in pivot order).
    lm: Vec<f64>,
    /// Column-major `M × M` lower factor `L_B` of `B = I + σ⁻² GᵀG`.
    lb: Vec<f64>,
    /// Negative VFE bound per point (the loss).
    loss: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Fitted {
    input_dim: usize,
    output_dim: usize,
    samples: usize,
    input_norm: Standardizer,
    target_norm: Standardizer,
    outputs: Vec<SparseOutput>,
}

/// A sparse variational GP, one per output dimension. See the module docs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SparseGaussianProcess {
    config: SparseGpConfig,
    hyper: Vec<Hyperparameters>,
    fitted: Option<Fitted>,
    fits: usize,
}

impl SparseGaussianProcess {
    /// An unfitted sparse GP; the configuration is validated here.
    pub fn new(config: SparseGpConfig) -> Result<Self> {
        config.validate()?;
        Ok(SparseGaussianProcess {
            config,
            hyper: Vec::new(),
            fitted: None,
            fits: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SparseGpConfig {
        &self.config
    }

    /// Hyperparameters per output (empty before the first fit).
    pub fn hyperparameters(&self) -> &[Hyperparameters] {
        &self.hyper
    }

    /// Replaces the hyperparameters; they take effect at the next fit.
    pub fn set_hyperparameters(&mut self, hyper: Vec<Hyperparameters>) -> Result<()> {
        validate_hyperparameters(&hyper)?;
        self.hyper = hyper;
        Ok(())
    }

    /// Inducing points actually used per output.
    pub fn inducing_counts(&self) -> Vec<usize> {
        self.fitted
            .as_ref()
            .map(|f| f.outputs.iter().map(|o| o.indices.len()).collect())
            .unwrap_or_default()
    }

    /// Per output, the rows of the last fit's training data chosen as inducing points, in
    /// the order they were chosen (largest residual variance first).
    pub fn inducing_indices(&self) -> Vec<Vec<usize>> {
        self.fitted
            .as_ref()
            .map(|f| f.outputs.iter().map(|o| o.indices.clone()).collect())
            .unwrap_or_default()
    }
}

/// Greedy maximum-variance selection by pivoted Cholesky of `K_nn`, at most `m` points and
/// until every residual is at most `tolerance`: returns the chosen indices, the factor `G`
/// (column-major `n × M`) and the residual diagonal `diag(K_nn − G Gᵀ)`.
fn pivoted_cholesky(
    kernel: &Kernel,
    s: &[f64],
    m: usize,
    tolerance: f64,
) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    let d = kernel.dim();
    let n = s.len() / d;
    let s_t = kernel_matrix::transpose(s, d);
    let mut residual = vec![kernel.diag(); n];
    let mut g: Vec<f64> = Vec::with_capacity(n * m.min(n));
    let mut chosen = Vec::with_capacity(m.min(n));
    for k in 0..m.min(n) {
        let (p, &best) = residual
            .iter()
            .enumerate()
            .fold((0, &f64::NEG_INFINITY), |acc, item| {
                if item.1 > acc.1 { item } else { acc }
            });
        if best <= tolerance {
            break;
        }
        let sp = &s[p * d..(p + 1) * d];
        let pivot = best.sqrt();
        let start = g.len();
        g.resize(start + n, 0.0);
        let (prev, col) = g.split_at_mut(start);
        kernel.cross_scaled(&s_t, sp, col);
        for l in 0..k {
            let gl = &prev[l * n..(l + 1) * n];
            let glp = gl[p];
            for (c, v) in col.iter_mut().zip(gl) {
                *c -= v * glp;
            }
        }
        for (i, c) in col.iter_mut().enumerate() {
            *c /= pivot;
            residual[i] = (residual[i] - *c * *c).max(0.0);
        }
        // Chosen points are explained exactly; keep rounding from re-selecting them.
        residual[p] = 0.0;
        for &q in &chosen {
            residual[q] = 0.0;
        }
        chosen.push(p);
    }
    (chosen, g, residual)
}

fn fit_output(
    config: &SparseGpConfig,
    h: &Hyperparameters,
    x: &[f64],
    y: &[f64],
) -> Result<SparseOutput> {
    let kernel = &h.kernel;
    let d = kernel.dim();
    let n = y.len();
    let s = kernel.scale_inputs(x);
    // A residual comparable to σ² biases the VFE mean and bound; one far below it does not.
    let tolerance =
        (config.inducing_tolerance * h.noise_variance).max(config.inducing_floor * kernel.diag());
    let (indices, g, residual) = pivoted_cholesky(kernel, &s, config.inducing_points, tolerance);
    let m = indices.len();
    let sigma2 = h.noise_variance;
    // L_m: rows of G at the pivots, lower triangular in pivot order.
    let mut lm = vec![0.0; m * m];
    for k in 0..m {
        for (row, &p) in indices.iter().enumerate() {
            lm[k * m + row] = g[k * n + p];
        }
    }
    // B = I + σ⁻² Gᵀ G.
    let mut b = vec![0.0; m * m];
    linalg::matmul_tn(&g, &g, &mut b, n, m, m, 1.0 / sigma2, false);
    for i in 0..m {
        b[i * m + i] += 1.0;
    }
    if !linalg::cholesky_in_place(&mut b, m) {
        return Err(Error::Numerical {
            what: "sparse gp",
            reason: "I + GᵀG/σ² is not positive definite; the noise variance is too small".into(),
        });
    }
    let lb = b;
    // c = L_B⁻¹ σ⁻² Gᵀ y; ŵ = L_B⁻ᵀ c = B⁻¹ σ⁻² Gᵀ y; w = L_m⁻ᵀ ŵ.
    let mut c = vec![0.0; m];
    linalg::matmul_tn(&g, y, &mut c, n, m, 1, 1.0 / sigma2, false);
    linalg::solve_lower(&lb, m, &mut c, 1);
    let mut w_hat = c;
    linalg::solve_lower_transpose(&lb, m, &mut w_hat, 1);
    let mut w = w_hat.clone();
    linalg::solve_lower_transpose(&lm, m, &mut w, 1);
    // Negative VFE bound: −log N(y | 0, GGᵀ + σ²I) + tr(K − GGᵀ)/(2σ²). By Woodbury,
    // yᵀ(GGᵀ + σ²I)⁻¹y = ‖y − Gŵ‖²/σ² + ‖ŵ‖², a sum of squares: the textbook
    // (yᵀy − cᵀc)/σ² cancels catastrophically when σ² is tiny.
    let mut fit_residual = y.to_vec();
    for (l, &wl) in w_hat.iter().enumerate() {
        for (r, gv) in fit_residual.iter_mut().zip(&g[l * n..(l + 1) * n]) {
            *r -= gv * wl;
        }
    }
    let quad = fit_residual.iter().map(|v| v * v).sum::<f64>() / sigma2
        + w_hat.iter().map(|v| v * v).sum::<f64>();
    let log_det = n as f64 * sigma2.ln() + 2.0 * linalg::half_log_det(&lb, m);
    let trace: f64 = residual.iter().sum::<f64>() / sigma2;
    let loss = 0.5 * (quad + log_det + n as f64 * (2.0 * std::f64::consts::PI).ln() + trace);
    let inducing_rows: Vec<f64> = indices
        .iter()
        .flat_map(|&p| s[p * d..(p + 1) * d].iter().copied())
        .collect();
    let inducing = kernel_matrix::transpose(&inducing_rows, d);
    Ok(SparseOutput {
        inducing,
        indices,
        weights: w,
        lm,
        lb,
        loss: loss / n as f64,
    })
}

impl Model for SparseGaussianProcess {
    fn name(&self) -> &'static str {
        "sparse-gp"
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
        let gp = &self.config.gp;
        let d = data.input_dim();
        let outputs = data.output_dim();
        let n = data.len();
        self.config.footprint(n, d, outputs).check()?;
        let input_norm = Standardizer::fit(data.inputs(), d)?;
        let target_norm = Standardizer::fit(data.targets(), outputs)?;
        let mut x = data.inputs().to_vec();
        input_norm.transform(&mut x)?;
        let mut t = data.targets().to_vec();
        target_norm.transform(&mut t)?;
        // One contiguous column of n targets per output.
        let y: Vec<f64> = (0..outputs)
            .flat_map(|j| t.iter().skip(j).step_by(outputs).copied())
            .collect();
        self.hyper = hyperparameters_for(gp, std::mem::take(&mut self.hyper), d, outputs)?;
        let due = gp.optimization_due(self.fits, n);
        let mut iterations = 0;
        if due {
            let (hyper, its) = optimize_outputs(gp, &self.hyper, &x, d, &y, self.fits)?;
            self.hyper = hyper;
            iterations = its;
        }
        let config = &self.config;
        let fitted_outputs: Vec<SparseOutput> = self
            .hyper
            .par_iter()
            .zip(y.par_chunks(n))
            .map(|(h, yj)| fit_output(config, h, &x, yj))
            .collect::<Result<_>>()?;
        let loss = fitted_outputs.iter().map(|o| o.loss).sum();
        self.fitted = Some(Fitted {
            input_dim: d,
            output_dim: outputs,
            samples: n,
            input_norm,
            target_norm,
            outputs: fitted_outputs,
        });
        self.fits += 1;
        Ok(FitReport {
            samples: n,
            loss,
            validation_loss: None,
            iterations,
            incremental: false,
            jitter: 0.0,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.predict_impl(inputs, out, true)
    }

    fn predict_mean_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.predict_impl(inputs, out, false)
    }

    /// Analytic: the mean is `k_m(x)ᵀ w` over the inducing points, per output.
    fn mean_jacobian_into(&self, inputs: &[f64], out: &mut Vec<f64>) -> Result<()> {
        let f = self
            .fitted
            .as_ref()
            .ok_or(Error::NotFitted { model: "sparse-gp" })?;
        let terms: Vec<MeanTerms<'_>> = self
            .hyper
            .iter()
            .zip(&f.outputs)
            .map(|(h, o)| (&h.kernel, &o.inducing[..], &o.weights[..]))
            .collect();
        mean_jacobian(
            "sparse-gp",
            &f.input_norm,
            &f.target_norm,
            &terms,
            inputs,
            out,
        )
    }
}

impl SparseGaussianProcess {
    fn predict_impl(&self, inputs: &[f64], out: &mut Prediction, with_std: bool) -> Result<()> {
        let names = Names {
            model: "sparse-gp",
            prediction: "sparse gp prediction",
            mean: "sparse gp prediction mean",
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
        let outputs = f.output_dim;
        let hyper = &self.hyper;
        predict_chunked(
            &names,
            Some(fitted),
            inputs,
            out,
            with_std,
            |xs, mean, ep, al| {
                let c = xs.len() / d;
                let mut s = vec![0.0; xs.len()];
                let mut km = Vec::new();
                let mut rk = Vec::new();
                for (j, (h, o)) in hyper.iter().zip(&f.outputs).enumerate() {
                    let m = o.indices.len();
                    s.copy_from_slice(xs);
                    h.kernel.scale_inputs_into(&mut s);
                    km.resize(m * c, 0.0);
                    h.kernel.cross_scaled(&o.inducing, &s, &mut km);
                    for i in 0..c {
                        let col = &km[i * m..(i + 1) * m];
                        mean[i * outputs + j] = kernel_matrix::dot(col, &o.weights);
                    }
                    if !with_std {
                        continue;
                    }
                    // var = (k − ‖g‖²) + ‖L_B⁻¹ g‖² with g = L_m⁻¹ k_m: the Nyström residual
                    // plus the posterior's share, both non-negative. Forming
                    // Q = L_m⁻ᵀ(I − B⁻¹)L_m⁻¹ instead squares L_m's conditioning and loses
                    // the variance entirely on near-noise-free data.
                    linalg::solve_lower(&o.lm, m, &mut km, c);
                    rk.clear();
                    rk.extend_from_slice(&km);
                    linalg::solve_lower(&o.lb, m, &mut rk, c);
                    let prior = h.kernel.diag();
                    let noise_std = h.noise_variance.sqrt();
                    for i in 0..c {
                        let g = &km[i * m..(i + 1) * m];
                        let b = &rk[i * m..(i + 1) * m];
                        let nystrom = (prior - kernel_matrix::dot(g, g)).max(0.0);
                        ep[i * outputs + j] = (nystrom + kernel_matrix::dot(b, b)).sqrt();
                        al[i * outputs + j] = noise_std;
                    }
                }
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::KernelKind;

    #[test]
    fn pivoted_cholesky_reproduces_the_kernel_matrix_when_complete() {
        let kernel = Kernel::new(KernelKind::Rbf, vec![0.5, 1.0], 1.3).unwrap();
        let x: Vec<f64> = (0..40)
            .map(|i| ((i * 17 % 23) as f64 / 11.0) - 1.0)
            .collect();
        let s = kernel.scale_inputs(&x);
        let (chosen, g, residual) = pivoted_cholesky(&kernel, &s, 20, 1e-10 * kernel.diag());
        // It stops once every residual is below 1e-10 σ_f², possibly before 20 points.
        let m = chosen.len();
        assert!(m > 10);
        let k = kernel.matrix(&x);
        for i in 0..20 {
            for j in 0..20 {
                let approx: f64 = (0..m).map(|l| g[l * 20 + i] * g[l * 20 + j]).sum();
                assert!((approx - k[j * 20 + i]).abs() < 1e-8, "{i},{j}");
            }
        }
        assert!(residual.iter().all(|r| *r < 1e-9));
        let mut sorted = chosen.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), chosen.len());
    }
}
