//! The element-wise pieces of the networks: swish, softplus, sigmoid and their SIMD loops.

use crate::model::exp::fast_exp;

/// `lv = min + softplus(max − softplus(max − raw) − min)` over rows × dimensions in place,
/// with the bounds repeated per row. A [`pulp::WithSimd`] rather than a closure: its body is
/// inlined into the dispatched function and compiles for the CPU's vector width, where a
/// closure that is not inlined stays at SSE2.
pub(super) struct SoftBounds<'a> {
    pub(super) logvar: &'a mut [f32],
    pub(super) hi: &'a [f32],
    pub(super) lo: &'a [f32],
}

impl pulp::WithSimd for SoftBounds<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for ((lv, &h), &l) in self.logvar.iter_mut().zip(self.hi).zip(self.lo) {
            let upper = h - softplus(h - *lv);
            *lv = l + softplus(upper - l);
        }
    }
}

/// `sum += Σ rows`, row by row in order (a bias gradient).
pub(super) struct SumRows<'a> {
    pub(super) rows: &'a [f32],
    pub(super) sum: &'a mut [f32],
}

impl pulp::WithSimd for SumRows<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        if self.sum.is_empty() {
            return;
        }
        for row in self.rows.chunks_exact(self.sum.len()) {
            for (g, v) in self.sum.iter_mut().zip(row) {
                *g += v;
            }
        }
    }
}

/// `grad ·= swish'(z) = σ(z) (1 + z (1 − σ(z)))`, from the kept `z` and `σ(z)`.
pub(super) struct SwishGrad<'a> {
    pub(super) grad: &'a mut [f32],
    pub(super) z: &'a [f32],
    pub(super) s: &'a [f32],
}

impl pulp::WithSimd for SwishGrad<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for ((g, z), s) in self.grad.iter_mut().zip(self.z).zip(self.s) {
            *g *= s * (1.0 + z * (1.0 - s));
        }
    }
}

/// `ln(1 + eˣ)` without overflow for large `x`, from branch-free pieces.
#[inline(always)]
pub(crate) fn softplus(x: f32) -> f32 {
    x.max(0.0) + ln_1p_unit(fast_exp(-x.abs()))
}

#[inline(always)]
pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + fast_exp(-x))
}

/// `ln(1 + u)` for `u ∈ [0, 1]`: `2 atanh(s)` with `s = u / (2 + u) ≤ 1/3`, whose odd series
/// converges fast enough that seven terms reach f32 precision, with no branch or libm call.
#[inline(always)]
fn ln_1p_unit(u: f32) -> f32 {
    let s = u / (2.0 + u);
    let s2 = s * s;
    let p = 1.0 / 13.0f32;
    let p = p * s2 + 1.0 / 11.0;
    let p = p * s2 + 1.0 / 9.0;
    let p = p * s2 + 1.0 / 7.0;
    let p = p * s2 + 1.0 / 5.0;
    let p = p * s2 + 1.0 / 3.0;
    let p = p * s2 + 1.0;
    2.0 * s * p
}

/// `a = z · σ(z)`.
#[inline(always)]
pub(super) fn swish(z: &[f32], a: &mut [f32]) {
    for (a, z) in a.iter_mut().zip(z) {
        *a = z / (1.0 + fast_exp(-z));
    }
}

/// `a = z · σ(z)`, keeping `σ(z)` for the backward pass.
#[inline(always)]
pub(super) fn swish_keep(z: &[f32], s: &mut [f32], a: &mut [f32]) {
    for ((a, s), z) in a.iter_mut().zip(s.iter_mut()).zip(z) {
        let sig = 1.0 / (1.0 + fast_exp(-z));
        *s = sig;
        *a = z * sig;
    }
}
