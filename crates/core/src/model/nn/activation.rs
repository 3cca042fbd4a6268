//! The element-wise pieces of the networks: swish, softplus, sigmoid and their SIMD loops.
//!
//! Every loop here is a [`pulp::WithSimd`] type, so that it compiles for the CPU's vector
//! width and FMA (a closure handed to the dispatch is not inlined into it and stays at SSE2),
//! and each element goes through the same operations wherever it sits, so the bits do not
//! depend on how rows are split between threads. Error bounds against the f64 functions,
//! tested over every 64th f32 (by bit pattern, so every binade) of the whole range and at the
//! infinities; the measured worst cases are 3.2, 3.1 and 8.2 ulp:
//! - `swish(z) = z σ(z)`, both as `z / (1 + e⁻ᶻ)` (predictions) and as `z · σ(z)` (training,
//!   which keeps `σ`; the two may differ by an ulp): at most 3.5 ulp for `z ≥ −88`. Below,
//!   where the exact value is under `5.4·10⁻³⁷` in magnitude, the result is `swish(−88)`, so
//!   the error is below `6·10⁻³⁷`: the pre-activation is floored at −88 (NaN kept), because
//!   `z / (1 + e⁸⁸)` would grow with `|z|`, to `−0.6` at `z = −10³⁸`.
//! - `σ(z)`: at most 3.5 ulp for `z ≥ −87`, and below `7·10⁻³⁹` absolute.
//! - `swish'(z) = σ(z) (1 + z (1 − σ(z)))` from the kept `σ`, with the same floor: at most
//!   16 ulp outside `[−1.6, −1]`, around its zero at `z ≈ −1.28`, where the cancellation
//!   amplifies `σ`'s rounding (an absolute error there of a few `10⁻⁸`).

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
            *g *= s * floored(*z).mul_add(1.0 - s, 1.0);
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

/// Below this the swish and its derivative are evaluated at it (see the module's doc).
const SWISH_FLOOR: f32 = -88.0;

/// `z` floored at [`SWISH_FLOOR`], NaN kept (a `max` would turn NaN into the floor).
#[inline(always)]
fn floored(z: f32) -> f32 {
    if z < SWISH_FLOOR { SWISH_FLOOR } else { z }
}

/// `z σ(z) = z / (1 + e⁻ᶻ)`: one exponential and one division.
#[inline(always)]
pub(crate) fn swish(z: f32) -> f32 {
    let z = floored(z);
    z / (1.0 + fast_exp(-z))
}

/// `a = swish(z)`.
pub(super) struct Swish<'a> {
    pub(super) z: &'a [f32],
    pub(super) a: &'a mut [f32],
}

impl pulp::WithSimd for Swish<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for (a, z) in self.a.iter_mut().zip(self.z) {
            *a = swish(*z);
        }
    }
}

/// `a = z · σ(z)`, keeping `s = σ(z)` for the backward pass.
pub(super) struct SwishKeep<'a> {
    pub(super) z: &'a [f32],
    pub(super) s: &'a mut [f32],
    pub(super) a: &'a mut [f32],
}

impl pulp::WithSimd for SwishKeep<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for ((a, s), z) in self.a.iter_mut().zip(self.s.iter_mut()).zip(self.z) {
            let z = floored(*z);
            let sig = sigmoid(z);
            *s = sig;
            *a = z * sig;
        }
    }
}

/// `lv = 2 ln(softplus(raw) + min_std)` in place: the head without learned bounds.
pub(super) struct SoftplusStd<'a> {
    pub(super) logvar: &'a mut [f32],
    pub(super) min_std: f32,
}

impl pulp::WithSimd for SoftplusStd<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for lv in self.logvar.iter_mut() {
            *lv = 2.0 * (softplus(*lv) + self.min_std).ln();
        }
    }
}

/// `Σ ½ ((μ − y)² e⁻ˡᵛ + lv) + ½ ln 2π` over rows × dimensions, summed in order.
pub(super) struct Nll<'a> {
    pub(super) mean: &'a [f32],
    pub(super) logvar: &'a [f32],
    pub(super) y: &'a [f32],
}

impl pulp::WithSimd for Nll<'_> {
    type Output = f32;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> f32 {
        let mut total = 0.0f32;
        for ((m, lv), t) in self.mean.iter().zip(self.logvar).zip(self.y) {
            let r = m - t;
            total += 0.5 * (r * r * fast_exp(-lv) + lv) + super::HALF_LN_2PI;
        }
        total
    }
}

/// The loss's gradient with respect to the raw output layer (`delta`, rows × 2d: the mean's
/// then the raw log-variance's), through the variance head; with learned bounds (`max`
/// then `min`, 2d values) their gradients are added to `grads`.
pub(super) struct HeadGrad<'a> {
    pub(super) delta: &'a mut [f32],
    pub(super) head_raw: &'a [f32],
    pub(super) mean: &'a [f32],
    pub(super) logvar: &'a [f32],
    pub(super) y: &'a [f32],
    pub(super) bounds: Option<(&'a [f32], &'a mut [f32])>,
    pub(super) dims: usize,
    pub(super) min_std: f32,
    pub(super) inv_rows: f32,
    /// β-NLL's exponent: each element's gradient is weighted by `exp(β · lv)` (0: plain NLL).
    pub(super) beta: f32,
}

impl pulp::WithSimd for HeadGrad<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let HeadGrad {
            delta,
            head_raw,
            mean,
            logvar,
            y,
            mut bounds,
            dims: d,
            min_std,
            inv_rows,
            beta,
        } = self;
        if d == 0 {
            return;
        }
        for (r, (g, raw)) in delta
            .chunks_exact_mut(2 * d)
            .zip(head_raw.chunks_exact(2 * d))
            .enumerate()
        {
            for j in 0..d {
                let i = r * d + j;
                let (m, lv) = (mean[i], logvar[i]);
                let res = m - y[i];
                let precision = fast_exp(-lv);
                let weight = if beta == 0.0 {
                    inv_rows
                } else {
                    fast_exp(beta * lv) * inv_rows
                };
                g[j] = res * precision * weight;
                let dlv = 0.5 * (1.0 - res * res * precision) * weight;
                g[d + j] = match &mut bounds {
                    Some((b, grads)) => {
                        let (max, min) = (b[j], b[d + j]);
                        let s_upper = sigmoid(max - raw[d + j]);
                        let upper = max - softplus(max - raw[d + j]);
                        let s_lower = sigmoid(upper - min);
                        // lv = min + sp(upper − min), upper = max − sp(max − raw).
                        grads[j] += dlv * s_lower * (1.0 - s_upper);
                        grads[d + j] += dlv * (1.0 - s_lower);
                        dlv * s_lower * s_upper
                    }
                    None => {
                        let sigma = softplus(raw[d + j]) + min_std;
                        dlv * 2.0 * sigmoid(raw[d + j]) / sigma
                    }
                };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::exp::tests::{every_nth, ulps};

    fn swish_exact(z: f64) -> f64 {
        z / (1.0 + (-z).exp())
    }

    fn sigmoid_exact(z: f64) -> f64 {
        1.0 / (1.0 + (-z).exp())
    }

    /// Swish (as predictions compute it, `z / (1 + e⁻ᶻ)`, and as training does, `z · σ(z)`:
    /// the two may differ by an ulp), σ and swish', through the dispatched loops.
    fn layer_values(z: &[f32]) -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
        let arch = pulp::Arch::new();
        let (mut a, mut s, mut kept) = (vec![0.0; z.len()], vec![0.0; z.len()], vec![0.0; z.len()]);
        arch.dispatch(Swish { z, a: &mut a });
        arch.dispatch(SwishKeep {
            z,
            s: &mut s,
            a: &mut kept,
        });
        let mut grad = vec![1.0; z.len()];
        arch.dispatch(SwishGrad {
            grad: &mut grad,
            z,
            s: &s,
        });
        (a, kept, s, grad)
    }

    #[test]
    fn swish_and_sigmoid_meet_their_documented_bounds_over_the_whole_f32_range() {
        let all: Vec<f32> = every_nth(64, f32::MIN, f32::MAX)
            .chain([f32::INFINITY, f32::NEG_INFINITY])
            .collect();
        let (mut swish_ulp, mut swish_tail, mut sig_ulp, mut sig_tail, mut grad_tail) =
            (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for z in all.chunks(1 << 20) {
            let (a, kept, s, grad) = layer_values(z);
            let rows = z.iter().zip(a.iter().zip(&kept)).zip(s.iter().zip(&grad));
            for ((&z, (&a, &kept)), (&s, &g)) in rows {
                assert!(a.is_finite() || z == f32::INFINITY, "swish({z}) = {a}");
                assert!(
                    kept.is_finite() || z == f32::INFINITY,
                    "z σ(z) at {z} = {kept}"
                );
                assert!((0.0..=1.0).contains(&s), "sigmoid({z}) = {s}");
                let zf = z as f64;
                if z >= -88.0 {
                    if z.is_finite() {
                        let exact = swish_exact(zf);
                        swish_ulp = swish_ulp.max(ulps(a, exact)).max(ulps(kept, exact));
                    }
                } else {
                    // The exact value is below 5.4e-37 in magnitude there.
                    swish_tail = swish_tail.max((a as f64).abs()).max((kept as f64).abs());
                    grad_tail = grad_tail.max((g as f64).abs());
                }
                if z >= -87.0 {
                    sig_ulp = sig_ulp.max(ulps(s, sigmoid_exact(zf)));
                } else {
                    sig_tail = sig_tail.max((s as f64 - sigmoid_exact(zf)).abs());
                }
            }
        }
        eprintln!(
            "swish {swish_ulp} ulp, tail {swish_tail:e}; sigmoid {sig_ulp} ulp, tail {sig_tail:e}; swish' tail {grad_tail:e}"
        );
        assert!(swish_ulp <= 3.5, "swish: {swish_ulp} ulp");
        assert!(swish_tail < 6e-37, "swish below −88: {swish_tail:e}");
        assert!(grad_tail < 1e-35, "swish' below −88: {grad_tail:e}");
        assert!(sig_ulp <= 3.5, "sigmoid: {sig_ulp} ulp");
        assert!(sig_tail < 7e-39, "sigmoid below −87: {sig_tail:e}");
        assert_eq!(swish(f32::INFINITY), f32::INFINITY);
        assert!(swish(f32::NAN).is_nan(), "NaN must not be floored away");
    }

    #[test]
    fn swish_derivative_matches_the_exact_one_where_it_is_not_cancelling() {
        // swish'(z) = σ(z)(1 + z(1 − σ(z))) crosses zero near z = −1.28, where any rounding
        // of σ is amplified; elsewhere the kept σ gives it to a few ulp.
        let z: Vec<f32> = every_nth(16, -80.0, 80.0)
            .filter(|z| !(-1.6..=-1.0).contains(z))
            .collect();
        let (_, _, _, grad) = layer_values(&z);
        let worst = z
            .iter()
            .zip(&grad)
            .map(|(&z, &g)| {
                let s = sigmoid_exact(z as f64);
                ulps(g, s * (1.0 + z as f64 * (1.0 - s)))
            })
            .fold(0.0, f64::max);
        eprintln!("swish' {worst} ulp");
        assert!(worst <= 16.0, "swish': {worst} ulp");
    }
}
