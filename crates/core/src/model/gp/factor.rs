//! The dense kernel matrix of an exact GP and its Cholesky factor with jitter escalation.

use crate::error::{Error, Result};
use crate::model::kernel::Kernel;
use crate::model::{kernel_matrix, linalg};

/// The lower triangle (with the diagonal) of the `n × n` column-major kernel matrix of scaled
/// rows `s`; the strict upper triangle is zero.
pub(super) fn gram(kernel: &Kernel, s: &[f64]) -> Vec<f64> {
    let d = kernel.dim();
    let n = s.len() / d;
    let mut out = vec![0.0; n * n];
    kernel_matrix::cross_kernel(
        kernel.kind,
        kernel.variance,
        &kernel_matrix::transpose(s, d),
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
pub(super) fn factor_gram(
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

pub(super) fn factor_with_jitter(
    kernel: &Kernel,
    s: &[f64],
    noise: f64,
    max_jitter: f64,
) -> Result<(Vec<f64>, f64)> {
    let n = s.len() / kernel.dim();
    factor_gram(&gram(kernel, s), n, noise, kernel.variance, max_jitter)
}

/// `α = L⁻ᵀ L⁻¹ y` and the negative log marginal likelihood.
pub(super) fn solve_alpha(chol: &[f64], n: usize, y: &[f64]) -> (Vec<f64>, f64) {
    let mut a = y.to_vec();
    linalg::solve_lower(chol, n, &mut a, 1);
    let fit: f64 = a.iter().map(|v| v * v).sum();
    linalg::solve_lower_transpose(chol, n, &mut a, 1);
    let nlml = 0.5 * fit
        + linalg::half_log_det(chol, n)
        + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    (a, nlml)
}
