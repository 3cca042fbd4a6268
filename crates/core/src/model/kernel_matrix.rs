//! Kernel matrices: the kernel families as functions of `r²` and their vectorised evaluation
//! from dimension-major training data, compiled for the best instruction set found at run
//! time (through pulp's dispatch), with the branch-free `exp` of [`super::exp`] so that they
//! are not bound by `libm`'s scalar `exp`.
//!
//! Every routine here is deterministic: the same inputs give the same bits on one machine,
//! whatever thread calls it.

use pulp::{Arch, Simd, WithSimd};

use super::exp::fast_exp;

crate::name_enum! {
    /// The kernel family.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum KernelKind as "kernel" {
        /// Squared exponential: `σ_f² exp(−r²/2)`. Infinitely smooth.
        #[default]
        Rbf => "rbf" | "se" | "squared-exponential",
        /// Matérn ν = 5/2: `σ_f² (1 + √5 r + 5r²/3) exp(−√5 r)`. Twice differentiable, less
        /// prone to over-smoothing sharp dynamics such as speed limits.
        Matern52 => "matern52" | "matern-5/2" | "matern",
    }
}

const SQRT5: f64 = 2.236_067_977_499_79;

/// The kernel as a function of `r²`.
#[inline(always)]
pub(crate) fn kernel_of_r2(kind: KernelKind, variance: f64, r2: f64) -> f64 {
    match kind {
        KernelKind::Rbf => variance * fast_exp(-0.5 * r2),
        KernelKind::Matern52 => {
            let r = r2.sqrt();
            variance * (1.0 + SQRT5 * r + 5.0 / 3.0 * r2) * fast_exp(-SQRT5 * r)
        }
    }
}

/// Cross-kernel between dimension-major points `a_t` (`d × na`: all first coordinates, then
/// all second ones, …) and row-major points `b` (`nb × d`), written column-major `na × nb`.
/// With `lower`, `a` and `b` are the same set and only rows `i ≥ j` of column `j` are written.
struct Cross<'a> {
    kind: KernelKind,
    variance: f64,
    a_t: &'a [f64],
    na: usize,
    b: &'a [f64],
    d: usize,
    out: &'a mut [f64],
    lower: bool,
}

impl WithSimd for Cross<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let Cross {
            kind,
            variance,
            a_t,
            na,
            b,
            d,
            out,
            lower,
        } = self;
        for (j, (col, bj)) in out.chunks_exact_mut(na).zip(b.chunks_exact(d)).enumerate() {
            let start = if lower { j } else { 0 };
            let col = &mut col[start..];
            col.fill(0.0);
            for (dd, &bv) in bj.iter().enumerate() {
                let a = &a_t[dd * na + start..(dd + 1) * na];
                for (o, &av) in col.iter_mut().zip(a) {
                    let t = av - bv;
                    *o += t * t;
                }
            }
            for o in col.iter_mut() {
                *o = kernel_of_r2(kind, variance, *o);
            }
        }
    }
}

/// See [`Cross`]: the cross-kernel matrix, or with `lower` only the lower triangle (with the
/// diagonal) of the kernel matrix of one set given both dimension-major (`a_t`) and row-major
/// (`b`).
pub(crate) fn cross_kernel(
    kind: KernelKind,
    variance: f64,
    a_t: &[f64],
    b: &[f64],
    d: usize,
    out: &mut [f64],
    lower: bool,
) {
    let na = a_t.len() / d;
    Arch::new().dispatch(Cross {
        kind,
        variance,
        a_t,
        na,
        b,
        d,
        out,
        lower,
    });
}

/// Row-major `n × d` to dimension-major `d × n`.
pub(crate) fn transpose(rows: &[f64], d: usize) -> Vec<f64> {
    let n = rows.len() / d;
    let mut out = vec![0.0; rows.len()];
    for (i, row) in rows.chunks_exact(d).enumerate() {
        for (dd, v) in row.iter().enumerate() {
            out[dd * n + i] = *v;
        }
    }
    out
}

/// `Σ aᵢ bᵢ` with eight independent partial sums (a fixed order, so deterministic) that the
/// compiler can keep in vector registers.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_and_gram_agree_with_direct_evaluation() {
        let d = 3;
        let rows: Vec<f64> = (0..21).map(|i| (i as f64 * 0.37).sin()).collect();
        let n = 7;
        let t = transpose(&rows, d);
        for kind in [KernelKind::Rbf, KernelKind::Matern52] {
            let mut full = vec![0.0; n * n];
            cross_kernel(kind, 1.7, &t, &rows, d, &mut full, false);
            let mut lower = vec![-1.0; n * n];
            cross_kernel(kind, 1.7, &t, &rows, d, &mut lower, true);
            for j in 0..n {
                for i in 0..n {
                    let r2: f64 = (0..d)
                        .map(|k| (rows[i * d + k] - rows[j * d + k]).powi(2))
                        .sum();
                    let want = match kind {
                        KernelKind::Rbf => 1.7 * (-0.5 * r2).exp(),
                        KernelKind::Matern52 => {
                            let r = r2.sqrt();
                            1.7 * (1.0 + SQRT5 * r + 5.0 * r2 / 3.0) * (-SQRT5 * r).exp()
                        }
                    };
                    assert!((full[j * n + i] - want).abs() < 1e-14);
                    if i >= j {
                        assert_eq!(lower[j * n + i], full[j * n + i]);
                    } else {
                        assert_eq!(lower[j * n + i], -1.0);
                    }
                }
            }
        }
    }

    #[test]
    fn dot_is_exact_on_integers() {
        let a: Vec<f64> = (0..37).map(|i| i as f64).collect();
        let b: Vec<f64> = (0..37).map(|i| (i % 5) as f64).collect();
        let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert_eq!(dot(&a, &b), want);
    }
}
