//! Thin wrappers over faer for the dense kernels the GPs need, on column-major `Vec<f64>`
//! buffers (which serialise simply and view as faer matrices without copying).
//!
//! Everything runs with `Par::Seq`: parallelism comes from the callers, over outputs and over
//! query chunks of fixed size, so results never depend on the thread count.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt;
use faer::{Accum, MatMut, MatRef, Par};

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
    let par = Par::Seq;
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
    let mut mem = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, Par::Seq));
    let stack = MemStack::new(&mut mem);
    llt::inverse::inverse(view_mut(&mut out, n, n), view(l, n, n), Par::Seq, stack);
    for j in 1..n {
        out[j * n..j * n + j].fill(0.0);
    }
    out
}

/// `C = Aᵀ B` (or `C += Aᵀ B` with `accumulate`) for column-major `a` (`k × m`), `b`
/// (`k × n`) and `c` (`m × n`).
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

/// `C = A B` for column-major `a` (`m × k`), `b` (`k × n`), `c` (`m × n`).
pub(crate) fn matmul_nn(a: &[f64], b: &[f64], c: &mut [f64], m: usize, k: usize, n: usize) {
    faer::linalg::matmul::matmul(
        view_mut(c, m, n),
        Accum::Replace,
        view(a, m, k),
        view(b, k, n),
        1.0,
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
