//! One branch-free `eˣ` for both precisions the models use: f32 in the ensemble's networks,
//! f64 in the GPs' kernels.
//!
//! The algorithm is shared, so that loops over it vectorise instead of calling libm's scalar
//! `exp` once per element: clamp `x` into the range the result is needed on; split
//! `x = n ln2 + r` with `n = round(x / ln2)` found by adding `1.5 · 2^(mantissa bits)` (in that
//! binade a float's low bits are `n` itself, so no saturating float-to-int cast is needed) and
//! `ln2` split into a high and a low part so that `r` keeps its precision; approximate `eʳ` on
//! `|r| ≤ ln2/2` by a polynomial; and scale by `2ⁿ` written straight into the exponent field.
//! What depends on the precision is in [`ExpFloat`]: the constants, the clamp range (f64 serves
//! only stationary kernels, which need `x ≤ 0`), the polynomial (Cephes' degree-7 minimax
//! one for `expf`, the Taylor series to degree 12 for f64) and the multiply-add.
//!
//! **f32 fuses its multiply-adds** and evaluates its polynomial in Estrin's scheme (three
//! levels instead of seven): the networks' activations are bound by the latency of this chain,
//! and fusing also removes one rounding per step. A fused multiply-add is one instruction
//! inside pulp's dispatch (which enables FMA) and a correctly rounded `fmaf` call outside it,
//! so every caller gets the same bits; the hot f32 callers run inside the dispatch. **f64
//! does not fuse**: the GP kernels' scalar callers (hyperparameter gradients) run outside the
//! dispatch, where each fused step would be a library call.
//!
//! Error against the exact `eˣ` (tested over every 16th f32 of the range and the clamp's
//! tails): f32 at most 2 ulp on `[−87, 88]`; f64 below 5·10⁻¹⁶ relative on `[−708, 0]`.

use std::ops::{Add, Mul, Sub};

/// A float [`fast_exp`] is defined for.
pub(crate) trait ExpFloat:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self>
{
    /// `log₂ e`.
    const LOG2E: Self;
    /// `ln 2` rounded to fewer bits, so that `n · LN2_HI` is exact.
    const LN2_HI: Self;
    /// `ln 2 − LN2_HI`.
    const LN2_LO: Self;
    /// `1.5 · 2^(mantissa bits)`: adding it rounds to an integer held in the low mantissa bits.
    const MAGIC: Self;
    /// The clamp range of `x`.
    const LOWEST: Self;
    /// `0`.
    const ZERO: Self;
    /// See [`ExpFloat::LOWEST`].
    const HIGHEST: Self;

    /// `x` clamped to `[LOWEST, HIGHEST]`.
    fn clamp_range(self) -> Self;
    /// `eʳ` for `|r| ≤ ln2/2`.
    fn exp_reduced(r: Self) -> Self;
    /// `2ⁿ` from `shifted = x log₂e + MAGIC`, whose low bits hold `n`.
    fn pow2(shifted: Self) -> Self;
    /// `self · b + c`, fused where the precision's doc says so.
    fn mul_add(self, b: Self, c: Self) -> Self;
}

impl ExpFloat for f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    const MAGIC: f32 = 12_582_912.0;
    const LOWEST: f32 = -87.0;
    const ZERO: f32 = 0.0;
    const HIGHEST: f32 = 88.0;

    #[inline(always)]
    fn clamp_range(self) -> f32 {
        self.clamp(Self::LOWEST, Self::HIGHEST)
    }

    /// Cephes' `expf` minimax coefficients, `1 + r + r² (a + r² (b + r² c))` with `a`, `b`,
    /// `c` linear in `r`: the same polynomial as Horner's, in three dependent levels.
    #[inline(always)]
    fn exp_reduced(r: f32) -> f32 {
        let r2 = r * r;
        let a = 1.666_666_5e-1f32.mul_add(r, 5e-1);
        let b = 8.333_452e-3f32.mul_add(r, 4.166_579_6e-2);
        let c = 1.987_569_1e-4f32.mul_add(r, 1.398_199_9e-3);
        let q = c.mul_add(r2, b).mul_add(r2, a);
        q.mul_add(r2, 1.0 + r)
    }

    #[inline(always)]
    fn mul_add(self, b: f32, c: f32) -> f32 {
        f32::mul_add(self, b, c)
    }

    #[inline(always)]
    fn pow2(shifted: f32) -> f32 {
        let n = shifted.to_bits().wrapping_sub(Self::MAGIC.to_bits());
        f32::from_bits(n.wrapping_add(127) << 23)
    }
}

impl ExpFloat for f64 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    const LOWEST: f64 = -708.0;
    const ZERO: f64 = 0.0;
    const HIGHEST: f64 = 0.0;

    #[inline(always)]
    fn clamp_range(self) -> f64 {
        self.clamp(Self::LOWEST, Self::HIGHEST)
    }

    /// The Taylor series to degree 12: truncation below 2·10⁻¹⁶.
    #[inline(always)]
    fn exp_reduced(r: f64) -> f64 {
        let mut p = 1.0 / 479_001_600.0;
        p = p * r + 1.0 / 39_916_800.0;
        p = p * r + 1.0 / 3_628_800.0;
        p = p * r + 1.0 / 362_880.0;
        p = p * r + 1.0 / 40_320.0;
        p = p * r + 1.0 / 5_040.0;
        p = p * r + 1.0 / 720.0;
        p = p * r + 1.0 / 120.0;
        p = p * r + 1.0 / 24.0;
        p = p * r + 1.0 / 6.0;
        p = p * r + 0.5;
        p = p * r + 1.0;
        p * r + 1.0
    }

    /// `(n + 1023)` in the exponent field; the shift drops MAGIC's own bits.
    #[inline(always)]
    fn pow2(shifted: f64) -> f64 {
        f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52)
    }

    /// Unfused: see the module's doc.
    #[inline(always)]
    fn mul_add(self, b: f64, c: f64) -> f64 {
        self * b + c
    }
}

/// `eˣ`, branch-free, to 2 ulp (f32) or 5·10⁻¹⁶ (f64), for `x` clamped into the precision's
/// range: f32 on `[−87, 88]`; f64 on `[−708, 0]` (larger values are not needed by stationary
/// kernels, and results below `e⁻⁷⁰⁸` are returned as `e⁻⁷⁰⁸`).
#[inline(always)]
pub(crate) fn fast_exp<F: ExpFloat>(x: F) -> F {
    let x = x.clamp_range();
    let shifted = x.mul_add(F::LOG2E, F::MAGIC);
    let n = shifted - F::MAGIC;
    let r = (F::ZERO - n).mul_add(F::LN2_HI, x);
    let r = (F::ZERO - n).mul_add(F::LN2_LO, r);
    F::exp_reduced(r) * F::pow2(shifted)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The f64 `exp` of the kernel code before the two were merged, verbatim.
    fn old_exp_nonpositive(x: f64) -> f64 {
        const LOG2E: f64 = std::f64::consts::LOG2_E;
        const LN2_HI: f64 = 0.693_147_180_369_123_8;
        const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
        const MAGIC: f64 = 6_755_399_441_055_744.0;
        let x = x.clamp(-708.0, 0.0);
        let t = x * LOG2E + MAGIC;
        let k = t - MAGIC;
        let r = (x - k * LN2_HI) - k * LN2_LO;
        let mut p = 1.0 / 479_001_600.0;
        p = p * r + 1.0 / 39_916_800.0;
        p = p * r + 1.0 / 3_628_800.0;
        p = p * r + 1.0 / 362_880.0;
        p = p * r + 1.0 / 40_320.0;
        p = p * r + 1.0 / 5_040.0;
        p = p * r + 1.0 / 720.0;
        p = p * r + 1.0 / 120.0;
        p = p * r + 1.0 / 24.0;
        p = p * r + 1.0 / 6.0;
        p = p * r + 0.5;
        p = p * r + 1.0;
        p = p * r + 1.0;
        let scale = f64::from_bits(t.to_bits().wrapping_add(1023) << 52);
        p * scale
    }

    #[test]
    fn f64_exp_reproduces_the_old_bits() {
        let grid = (0..=4_000_000).map(|i| -(i as f64) * 710.0 / 4_000_000.0);
        let jittered =
            (0..200_000).map(|i| -(i as f64) * 700.0 / 200_000.0 - 1e-9 * (i % 7) as f64);
        let edges = [
            0.0,
            -0.0,
            3.0,
            1e300,
            -1e-300,
            -707.999,
            -708.0,
            -708.5,
            -1e6,
            f64::NEG_INFINITY,
            -f64::MIN_POSITIVE,
            -0.5 * std::f64::consts::LN_2,
            0.5 * -std::f64::consts::LN_2,
        ];
        for x in grid.chain(jittered).chain(edges) {
            assert_eq!(
                fast_exp(x).to_bits(),
                old_exp_nonpositive(x).to_bits(),
                "x = {x:e}"
            );
        }
    }

    /// `|got − exact|` in units of the last place of the f32 nearest `exact`.
    pub(crate) fn ulps(got: f32, exact: f64) -> f64 {
        let near = (exact as f32).abs();
        let ulp = if near.is_finite() && near > 0.0 {
            (f32::from_bits(near.to_bits() + 1) - near) as f64
        } else {
            f32::from_bits(1) as f64
        };
        (got as f64 - exact).abs() / ulp
    }

    /// Every `step`-th f32 (by bit pattern, so every binade alike) between `lo` and `hi`,
    /// both signs, and both ends.
    pub(crate) fn every_nth(step: u32, lo: f32, hi: f32) -> impl Iterator<Item = f32> {
        let positive = (0..=u32::MAX / 2 / step).map(move |i| f32::from_bits(i * step));
        positive
            .clone()
            .chain(positive.map(|x| -x))
            .filter(move |x| x.is_finite() && *x >= lo && *x <= hi)
            .chain([lo, hi])
    }

    #[test]
    fn f32_exp_is_within_2_ulp_on_its_range_and_saturates_outside() {
        let worst = every_nth(16, -87.0, 88.0)
            .map(|x| ulps(fast_exp(x), (x as f64).exp()))
            .fold(0.0, f64::max);
        eprintln!("exp: {worst} ulp");
        assert!(worst <= 2.0, "worst error {worst} ulp");
        // The clamp: below −87 the result is e⁻⁸⁷ (a normal float, never NaN or negative),
        // above 88 it is e⁸⁸ (finite).
        for x in [-87.5f32, -1e4, f32::MIN, f32::NEG_INFINITY] {
            assert_eq!(fast_exp(x), fast_exp(-87.0f32), "x = {x}");
        }
        for x in [88.5f32, 1e4, f32::MAX, f32::INFINITY] {
            assert_eq!(fast_exp(x), fast_exp(88.0f32), "x = {x}");
            assert!(fast_exp(x).is_finite());
        }
        assert_eq!(fast_exp(0.0f32), 1.0);
    }

    #[test]
    fn exp_matches_the_standard_library_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let x = -(i as f64) * 700.0 / 200_000.0 - 1e-9 * (i % 7) as f64;
            let want = x.exp();
            let got = fast_exp(x);
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 5e-16, "worst relative error {worst}");
        assert_eq!(fast_exp(0.0f64), 1.0);
        assert!(fast_exp(-1e6f64) >= 0.0 && fast_exp(-1e6f64) < 1e-300);
        assert_eq!(fast_exp(3.0f64), 1.0);
    }
}
