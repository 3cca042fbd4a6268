//! Thin wrappers over faer for the dense kernels the GPs need, on column-major `Vec<f64>`
//! buffers (which serialise simply and view as faer matrices without copying).
//!
//! Products and solves run with `Par::Seq`: their parallelism comes from the callers, over
//! outputs and over query chunks of fixed size. The factorisation and the inverse of large
//! matrices use faer's own parallelism, whose results do not depend on the thread count (faer
//! splits the output blocks, never a reduction; `faer_parallel_results_do_not_depend_on_threads`
//! guards this).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::{Accum, MatMut, MatRef, Par};

/// Parallel above the size where splitting pays for itself.
fn par_for(n: usize) -> Par {
    if n >= 256 { Par::rayon(0) } else { Par::Seq }
}

/// Views a column-major buffer as an `rows × cols` matrix.
pub(crate) fn view(buf: &[f64], rows: usize, cols: usize) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(buf, rows, cols)
}

/// Mutable view of a column-major buffer.
pub(crate) fn view_mut(buf: &mut [f64], rows: usize, cols: usize) -> MatMut<'_, f64> {
    MatMut::from_column_major_slice_mut(buf, rows, cols)
}

/// Cholesky factorisation in place of the lower triangle of the `n × n` column-major `a`.
/// Returns `false` when a pivot is not positive (the buffer is then garbage).
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    let par = par_for(n);
    let mut mem = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
        n,
        par,
        Default::default(),
    ));
    let stack = MemStack::new(&mut mem);
    let ok = llt::factor::cholesky_in_place(
        view_mut(a, n, n),
        Default::default(),
        par,
        stack,
        Default::default(),
    )
    .is_ok();
    if ok {
        // The strict upper triangle is untouched input; zero it so the buffer is exactly L.
        for j in 1..n {
            a[j * n..j * n + j].fill(0.0);
        }
    }
    ok
}

/// Solves `L X = B` in place for lower-triangular `l` (`n × n`) and `b` (`n × k`).
pub(crate) fn solve_lower(l: &[f64], n: usize, b: &mut [f64], k: usize) {
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(
        view(l, n, n),
        view_mut(b, n, k),
        Par::Seq,
    );
}

/// Solves `Lᵀ X = B` in place.
pub(crate) fn solve_lower_transpose(l: &[f64], n: usize, b: &mut [f64], k: usize) {
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        view(l, n, n).transpose(),
        view_mut(b, n, k),
        Par::Seq,
    );
}

/// `(L Lᵀ)⁻¹` from the factor, lower triangle filled (the strict upper triangle is zero).
pub(crate) fn inverse_from_cholesky(l: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    let par = par_for(n);
    let mut mem = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, par));
    let stack = MemStack::new(&mut mem);
    llt::inverse::inverse(view_mut(&mut out, n, n), view(l, n, n), par, stack);
    for j in 1..n {
        out[j * n..j * n + j].fill(0.0);
    }
    out
}

/// `C = Aᵀ B` (or `C += Aᵀ B` with `accumulate`) for column-major `a` (`k × m`), `b`
/// (`k × n`) and `c` (`m × n`).
#[allow(clippy::too_many_arguments)] // BLAS-style: shapes, scale and mode
pub(crate) fn matmul_tn(
    a: &[f64],
    b: &[f64],
    c: &mut [f64],
    k: usize,
    m: usize,
    n: usize,
    alpha: f64,
    accumulate: bool,
) {
    faer::linalg::matmul::matmul(
        view_mut(c, m, n),
        if accumulate {
            Accum::Add
        } else {
            Accum::Replace
        },
        view(a, k, m).transpose(),
        view(b, k, n),
        alpha,
        Par::Seq,
    );
}

/// `Σ log L_ii` of a factor: half the log-determinant of `L Lᵀ`.
pub(crate) fn half_log_det(l: &[f64], n: usize) -> f64 {
    (0..n).map(|i| l[i * n + i].ln()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_and_inverts_a_small_spd_matrix() {
        // A = [[4, 2], [2, 3]] column-major.
        let a = [4.0, 2.0, 2.0, 3.0];
        let mut l = a;
        assert!(cholesky_in_place(&mut l, 2));
        assert!((l[0] - 2.0).abs() < 1e-15 && (l[1] - 1.0).abs() < 1e-15);
        assert_eq!(l[2], 0.0);
        assert!((l[3] - 2f64.sqrt()).abs() < 1e-15);
        let mut b = [1.0, 2.0];
        solve_lower(&l, 2, &mut b, 1);
        solve_lower_transpose(&l, 2, &mut b, 1);
        // A⁻¹ [1, 2] = [−0.125, 0.75]
        assert!(
            (b[0] + 0.125).abs() < 1e-14 && (b[1] - 0.75).abs() < 1e-14,
            "{b:?}"
        );
        let inv = inverse_from_cholesky(&l, 2);
        assert!((inv[0] - 0.375).abs() < 1e-14 && (inv[1] + 0.25).abs() < 1e-14);
        assert!((inv[3] - 0.5).abs() < 1e-14);
        let mut bad = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut bad, 2));
    }
}

#[cfg(test)]
mod parallel {
    use super::*;

    #[test]
    fn faer_parallel_results_do_not_depend_on_threads() {
        let n = 1100;
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                a[j * n + i] = (-((i as f64 - j as f64) / 40.0).powi(2)).exp();
            }
            a[j * n + j] += 0.1;
        }
        let run = |par: Par| {
            let mut l = a.clone();
            let mut mem = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
                n,
                par,
                Default::default(),
            ));
            llt::factor::cholesky_in_place(
                view_mut(&mut l, n, n),
                Default::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .unwrap();
            let mut out = vec![0.0; n * n];
            let mut mem = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, par));
            llt::inverse::inverse(
                view_mut(&mut out, n, n),
                view(&l, n, n),
                par,
                MemStack::new(&mut mem),
            );
            (
                l.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                out.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            )
        };
        let seq = run(Par::Seq);
        for t in [1, 2, 3, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap();
            let r = pool.install(|| run(Par::rayon(t)));
            assert!(r.0 == seq.0, "cholesky differs with {t} threads");
            assert!(r.1 == seq.1, "inverse differs with {t} threads");
        }
    }
}
