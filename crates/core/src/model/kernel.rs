//! Stationary ARD kernels: squared exponential (RBF) and Matérn-5/2.
//!
//! Both are functions of the scaled distance `r² = Σ_d (x_d − x'_d)² / ℓ_d²`, and both have
//! lengthscale derivatives of the form `∂k/∂log ℓ_d = g(r) · (x_d − x'_d)² / ℓ_d²`, which lets
//! the marginal-likelihood gradient be accumulated in one pass over the kernel matrix.

use super::kernel_matrix;
use crate::error::{Error, Result};

pub use super::kernel_matrix::KernelKind;

const SQRT5: f64 = 2.236_067_977_499_79;

/// A kernel with its hyperparameters: one lengthscale per input dimension and a signal
/// variance. Inputs are expected in the model's normalised units.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Kernel {
    /// The family.
    pub kind: KernelKind,
    /// ARD lengthscales `ℓ_d`, all positive.
    pub lengthscales: Vec<f64>,
    /// Signal variance `σ_f²`, positive.
    pub variance: f64,
}

impl Kernel {
    /// A kernel with the given hyperparameters, validated.
    pub fn new(kind: KernelKind, lengthscales: Vec<f64>, variance: f64) -> Result<Self> {
        if lengthscales.is_empty() {
            return Err(Error::invalid(
                "kernel lengthscales",
                "[]",
                "one per input dimension",
            ));
        }
        if let Some(l) = lengthscales.iter().find(|l| !(l.is_finite() && **l > 0.0)) {
            return Err(Error::invalid(
                "kernel lengthscale",
                l,
                "a finite number > 0",
            ));
        }
        if !(variance.is_finite() && variance > 0.0) {
            return Err(Error::invalid(
                "kernel variance",
                variance,
                "a finite number > 0",
            ));
        }
        Ok(Kernel {
            kind,
            lengthscales,
            variance,
        })
    }

    /// Input dimension.
    pub fn dim(&self) -> usize {
        self.lengthscales.len()
    }

    /// `k(x, x)`, the prior variance of every point.
    pub fn diag(&self) -> f64 {
        self.variance
    }

    /// The kernel as a function of the squared scaled distance.
    #[inline]
    pub fn of_r2(&self, r2: f64) -> f64 {
        kernel_matrix::kernel_of_r2(self.kind, self.variance, r2)
    }

    /// `g(r)` with `∂k/∂log ℓ_d = g(r) · r_d²`, from `r²` and the kernel value `k` (no second
    /// exponential needed).
    #[inline]
    pub(crate) fn lengthscale_factor(&self, r2: f64, k: f64) -> f64 {
        match self.kind {
            KernelKind::Rbf => k,
            KernelKind::Matern52 => {
                let r = r2.sqrt();
                let a = SQRT5 * r;
                k * (5.0 / 3.0) * (1.0 + a) / (1.0 + a + 5.0 / 3.0 * r2)
            }
        }
    }

    /// Gradient of `Σ_p w_p k(s, t_p)` with respect to the scaled point `s` (one row), for
    /// scaled points `t` given dimension-major (`d × n`), into `grad` (`d` values); `r2` is
    /// scratch. `∇ₛ k(s, t) = −g(r) (s − t)` with the same `g` as the lengthscale derivative
    /// (both are `−2 dk/dr²` times a squared or plain coordinate difference), so Matérn needs
    /// no division by `r` and stays smooth at `r = 0`.
    pub(crate) fn weighted_gradient(
        &self,
        t: &[f64],
        weights: &[f64],
        s: &[f64],
        r2: &mut Vec<f64>,
        grad: &mut [f64],
    ) {
        let n = weights.len();
        r2.clear();
        r2.resize(n, 0.0);
        for (dd, &sv) in s.iter().enumerate() {
            for (r, tv) in r2.iter_mut().zip(&t[dd * n..(dd + 1) * n]) {
                *r += (sv - tv) * (sv - tv);
            }
        }
        // r2 now holds w_p g(r_p): each point's pull on the gradient.
        for (r, w) in r2.iter_mut().zip(weights) {
            *r = w * self.lengthscale_factor(*r, self.of_r2(*r));
        }
        for (dd, (&sv, g)) in s.iter().zip(grad.iter_mut()).enumerate() {
            // Σ_p w_p g_p (t_p − s) directly: `s Σ w g − Σ w g t` cancels far from the data.
            *g = r2
                .iter()
                .zip(&t[dd * n..(dd + 1) * n])
                .map(|(wg, tv)| wg * (tv - sv))
                .sum();
        }
    }

    /// Inputs divided by the lengthscales, row-major, so that distances need no division.
    pub(crate) fn scale_inputs(&self, inputs: &[f64]) -> Vec<f64> {
        let mut out = inputs.to_vec();
        self.scale_inputs_into(&mut out);
        out
    }

    /// In-place version of [`Kernel::scale_inputs`].
    pub(crate) fn scale_inputs_into(&self, inputs: &mut [f64]) {
        let d = self.dim();
        for row in inputs.chunks_exact_mut(d) {
            for (x, l) in row.iter_mut().zip(&self.lengthscales) {
                *x /= l;
            }
        }
    }

    /// Writes `k(a_i, b_j)` for scaled points `a`, given dimension-major (`d × n_a`, see
    /// [`kernel_matrix::transpose`]), and scaled rows `b` into column `j` of a column-major
    /// `n_a × n_b` buffer: `out[j * n_a + i]`.
    pub(crate) fn cross_scaled(&self, a_t: &[f64], b: &[f64], out: &mut [f64]) {
        kernel_matrix::cross_kernel(self.kind, self.variance, a_t, b, self.dim(), out, false);
    }

    /// Kernel matrix `k(x_i, x_j)` for unscaled rows, column-major (symmetric, so also
    /// row-major).
    pub fn matrix(&self, inputs: &[f64]) -> Vec<f64> {
        let s = self.scale_inputs(inputs);
        let n = s.len() / self.dim();
        let mut out = vec![0.0; n * n];
        self.cross_scaled(&kernel_matrix::transpose(&s, self.dim()), &s, &mut out);
        out
    }
}

/// Squared Euclidean distance.
#[inline]
pub(crate) fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_lists_choices() {
        for name in KernelKind::NAMES {
            let k: KernelKind = name.parse().unwrap();
            assert_eq!(k.to_string(), name);
        }
        let err = "cosine".parse::<KernelKind>().unwrap_err().to_string();
        assert!(err.contains("rbf") && err.contains("matern52"), "{err}");
    }

    #[test]
    fn lengthscale_derivative_matches_finite_differences() {
        let x = [0.3, -0.7];
        let y = [-0.4, 0.5];
        for kind in [KernelKind::Rbf, KernelKind::Matern52] {
            let l = vec![0.8, 1.7];
            let k = Kernel::new(kind, l.clone(), 1.3).unwrap();
            let r = |k: &Kernel| {
                let a = k.scale_inputs(&x);
                let b = k.scale_inputs(&y);
                k.of_r2(sq_dist(&a, &b))
            };
            let a = k.scale_inputs(&x);
            let b = k.scale_inputs(&y);
            let r2 = sq_dist(&a, &b);
            let g = k.lengthscale_factor(r2, k.of_r2(r2));
            for d in 0..2 {
                let rd2 = (a[d] - b[d]).powi(2);
                let h: f64 = 1e-6;
                let mut lp = l.clone();
                lp[d] *= h.exp();
                let mut lm = l.clone();
                lm[d] *= (-h).exp();
                let fd = (r(&Kernel::new(kind, lp, 1.3).unwrap())
                    - r(&Kernel::new(kind, lm, 1.3).unwrap()))
                    / (2.0 * h);
                assert!(
                    (fd - g * rd2).abs() < 1e-8,
                    "{kind} d{d}: {fd} vs {}",
                    g * rd2
                );
            }
        }
    }

    #[test]
    fn weighted_gradient_jacobian_matches_finite_differences() {
        let t_rows = [0.3, -0.7, 1.1, 0.2, -0.5, 0.5];
        let t = kernel_matrix::transpose(&t_rows, 2);
        let w = [0.7, -1.3, 0.4];
        // The second query sits on a training point, where Matérn's r is 0.
        for s in [[0.1, 0.4], [1.1, 0.2]] {
            for kind in [KernelKind::Rbf, KernelKind::Matern52] {
                let k = Kernel::new(kind, vec![1.0, 1.0], 1.3).unwrap();
                let f = |s: &[f64]| -> f64 {
                    (0..3)
                        .map(|p| w[p] * k.of_r2(sq_dist(s, &t_rows[2 * p..2 * p + 2])))
                        .sum()
                };
                let mut grad = [0.0; 2];
                k.weighted_gradient(&t, &w, &s, &mut Vec::new(), &mut grad);
                for d in 0..2 {
                    let h = 1e-6;
                    let (mut up, mut down) = (s, s);
                    up[d] += h;
                    down[d] -= h;
                    let fd = (f(&up) - f(&down)) / (2.0 * h);
                    assert!(
                        (fd - grad[d]).abs() < 1e-8,
                        "{kind} d{d}: {fd} vs {}",
                        grad[d]
                    );
                }
            }
        }
    }

    #[test]
    fn invalid_hyperparameters_are_errors() {
        assert!(Kernel::new(KernelKind::Rbf, vec![], 1.0).is_err());
        assert!(Kernel::new(KernelKind::Rbf, vec![0.0], 1.0).is_err());
        assert!(Kernel::new(KernelKind::Rbf, vec![f64::NAN], 1.0).is_err());
        assert!(Kernel::new(KernelKind::Rbf, vec![1.0], -1.0).is_err());
    }
}
