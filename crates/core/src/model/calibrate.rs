//! Calibration of a model's epistemic std on held-out transitions.
//!
//! A model is well calibrated when `|f*_j − μ_j| ≤ α_j σ_ep,j` holds with the probability its
//! intervals claim. Calibration measures how far that is from true on transitions the model
//! was **not** fitted on and fixes it per output dimension `j`.
//!
//! # The predictive distribution
//! A held-out target `y` at dimension `j` is modelled as
//! `N(μ_j, (α_j σ_ep,j)² + σ_al,j²)`: `α_j` scales only the epistemic part. The aleatoric std
//! is fitted by the likelihood and is usually right; the epistemic one is what ensembles and
//! misspecified GPs get wrong, and it is the only part the explorer scales.
//!
//! The consequence: if `σ_al` alone already over-covers (the model's noise estimate is too
//! large), no `α ≥ 0` can narrow the intervals enough. The search then ends at
//! [`CalibrationConfig::alpha_min`] and [`Calibration::at_bound`] says so; the fix is in the
//! model's noise, not here. Likewise `α` ends at `alpha_max` when even huge epistemic stds do
//! not cover (for example an epistemic std of zero with outliers).
//!
//! # Calibration error
//! For levels `p` (default `0.05, 0.10, …, 0.95`) let `p̂(p)` be the fraction of held-out
//! points whose predictive CDF at the target is `≤ p` (Kuleshov et al., 2018). The error is
//! `Σ_p (p − p̂(p))²`, per dimension; 0 is perfect.
//!
//! # Methods ([`CalibrationMethod`])
//! - `scale` (default): per dimension the `α` minimising the calibration error over
//!   `[alpha_min, alpha_max]`. The error is piecewise constant in `α`: each point and level
//!   switches its indicator at exactly one `α`, known in closed form. Instead of a grid, the
//!   search sorts those switch points and sweeps them, so the minimum it finds is the exact
//!   global one over the range; it returns the geometric midpoint of the best constant piece
//!   (or the bound, when the best piece touches one). Ties go to the piece nearest `α = 1`.
//! - `isotonic`: Kuleshov's recalibration. Per dimension an isotonic (pool-adjacent-violators)
//!   map `R` from the nominal CDF value `F(y)` to its empirical frequency, so that
//!   `R(F(y))` is a calibrated CDF ([`Calibration::recalibrated_cdf`],
//!   [`Calibration::interval`]). The explorer needs one scalar per dimension, so
//!   [`Calibration::alpha`] holds `α_j` = (half-width of the recalibrated central interval at
//!   `coverage_level`) / (nominal half-width). That is an approximation: exact when
//!   `σ_al ≪ σ_ep` and the miscalibration is a symmetric scale error, and it ignores any
//!   shift or skew the map corrects.
//! - `gp-beta`: `α_j` comes from outside (a GP's theoretical `β`), see
//!   [`calibrate_with_alpha`]; calibration only measures error and coverage with it.
//! - `none`: `α = 1`, measured.
//!
//! # Degenerate inputs
//! At least [`MIN_ROWS`] held-out rows are required. A point whose total std is zero has a
//! point-mass predictive: its CDF is 0 below the mean, 1 above and ½ at it; its interval is
//! `[μ, μ]`. Nothing here returns NaN: bad input is a typed error.
//!
//! # Example
//! ```
//! use rfx_core::model::calibrate::{calibrate, coverage, normal_quantile};
//! use rfx_core::{CalibrationConfig, Prediction};
//!
//! // 200 held-out points whose residuals spread twice as wide as the epistemic std claims.
//! let n = 200;
//! let mut pred = Prediction::zeros(n, 1);
//! pred.epistemic_std.fill(1.0);
//! let targets: Vec<f64> = (0..n)
//!     .map(|i| 2.0 * normal_quantile((i as f64 + 0.5) / n as f64))
//!     .collect();
//!
//! let cal = calibrate(&pred, &targets, &CalibrationConfig::default())?;
//! assert!((cal.alpha[0] - 2.0).abs() < 0.1);
//! assert!(cal.error_after[0] < cal.error_before[0]);
//!
//! cal.apply(&mut pred)?;
//! let covered = coverage(&pred, &targets, 0.9)?;
//! assert!((covered[0] - 0.9).abs() < 0.02);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_2_SQRT_PI, PI};
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::{Prediction, check_all_finite};
use crate::error::{Error, Result};

/// Fewest held-out rows [`calibrate`] accepts. Two is only what keeps the error defined;
/// a useful calibration wants hundreds.
pub const MIN_ROWS: usize = 2;

// ---------------------------------------------------------------------------------------------
// The standard normal distribution.

/// `erfc(x) = 1 − erf(x)`, relative error about 1e-14 over the whole line.
fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.0 {
        // erfc(2) ≈ 4.7e-3, so the subtraction loses at most about two digits here.
        return 1.0 - erf_series(x);
    }
    if x > 27.3 {
        // e^{−x²} underflows.
        return 0.0;
    }
    erfc_continued_fraction(x)
}

/// `erf(x)` for moderate `x ≥ 0` from `erf(x) = 2/√π e^{−x²} Σ 2ⁿ x^{2n+1} / (2n+1)!!`, whose
/// terms are all positive, so there is no cancellation.
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    for n in 1..200 {
        term *= 2.0 * x2 / (2 * n + 1) as f64;
        sum += term;
        if term <= sum * 1e-17 {
            break;
        }
    }
    FRAC_2_SQRT_PI * (-x2).exp() * sum
}

/// `erfc(x)` for `x ≥ 2` from its continued fraction
/// `erfc(x) = e^{−x²}/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + …))))`, by Lentz's method.
fn erfc_continued_fraction(x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut f = x;
    let mut c = x;
    let mut d = 0.0;
    for k in 1..500 {
        let a = 0.5 * k as f64;
        d = x + a * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = x + a / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    0.5 * FRAC_2_SQRT_PI * (-x * x).exp() / f
}

/// The standard normal CDF `Φ(x)`, accurate to about 1e-14 relative, also deep in the lower
/// tail (it is computed from `erfc`, not from `1 − erf`). `Φ(±∞)` is 1 and 0.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x * FRAC_1_SQRT_2)
}

/// The standard normal density.
fn normal_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * PI).sqrt()
}

/// The standard normal quantile `Φ⁻¹(p)`: Acklam's rational approximation (relative error
/// about 1e-9) refined by one Halley step to near machine precision. `p ≤ 0` gives `−∞`,
/// `p ≥ 1` gives `+∞`, NaN gives NaN.
pub fn normal_quantile(p: f64) -> f64 {
    if p.is_nan() {
        return f64::NAN;
    }
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    if p > 0.5 {
        // 1 − p is exact for p ≥ ½, and the lower tail is where Φ is accurate in relative terms.
        return -normal_quantile(1.0 - p);
    }
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239e0,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838e0,
        -2.549732539343734e0,
        4.374664141464968e0,
        2.938163982698783e0,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996e0,
        3.754408661907416e0,
    ];
    const P_LOW: f64 = 0.02425;
    let x = if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // Halley step on Φ(x) − p; skipped where e^{x²/2} overflows (p below ~1e-300).
    let e = normal_cdf(x) - p;
    let u = e / normal_pdf(x);
    if u.is_finite() {
        x - u / (1.0 + 0.5 * x * u)
    } else {
        x
    }
}

/// `r / s` with the point-mass convention for `s = 0`.
fn standardized(r: f64, s: f64) -> f64 {
    if s > 0.0 {
        r / s
    } else if r > 0.0 {
        f64::INFINITY
    } else if r < 0.0 {
        f64::NEG_INFINITY
    } else {
        0.0
    }
}

/// `s · z`, with a zero std giving a zero-width interval even at infinite `z`.
fn scaled(s: f64, z: f64) -> f64 {
    if s > 0.0 { s * z } else { 0.0 }
}

// ---------------------------------------------------------------------------------------------
// Options.

/// How [`calibrate`] chooses the epistemic scale `α`; see the [module docs](self).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CalibrationMethod {
    /// Per-dimension `α` minimising the calibration error.
    #[default]
    Scale,
    /// Kuleshov's isotonic recalibration, with an equivalent `α` for the explorer.
    Isotonic,
    /// `α` supplied from outside (a GP's theoretical `β`); only measured.
    GpBeta,
    /// `α = 1`; only measured.
    None,
}

impl CalibrationMethod {
    /// Every method.
    pub const ALL: [CalibrationMethod; 4] = [
        CalibrationMethod::Scale,
        CalibrationMethod::Isotonic,
        CalibrationMethod::GpBeta,
        CalibrationMethod::None,
    ];

    /// The name used in options and serialised data.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationMethod::Scale => "scale",
            CalibrationMethod::Isotonic => "isotonic",
            CalibrationMethod::GpBeta => "gp-beta",
            CalibrationMethod::None => "none",
        }
    }

    /// Every valid name.
    pub fn names() -> Vec<&'static str> {
        CalibrationMethod::ALL.iter().map(|m| m.name()).collect()
    }
}

impl fmt::Display for CalibrationMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for CalibrationMethod {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let key = s.trim().to_ascii_lowercase();
        CalibrationMethod::ALL
            .into_iter()
            .find(|m| m.name() == key)
            .ok_or_else(|| Error::unknown("calibration method", s, &CalibrationMethod::names()))
    }
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CalibrationConfig {
    /// How to choose `α`.
    pub method: CalibrationMethod,
    /// Levels `p` of the calibration error, each in (0, 1); sorted and de-duplicated before use.
    pub levels: Vec<f64>,
    /// Smallest `α` the search may return (> 0).
    pub alpha_min: f64,
    /// Largest `α` the search may return (> `alpha_min`).
    pub alpha_max: f64,
    /// Level of the central interval whose coverage is reported, in (0, 1).
    pub coverage_level: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            method: CalibrationMethod::Scale,
            levels: (1..20).map(|k| k as f64 / 20.0).collect(),
            alpha_min: 1e-3,
            alpha_max: 1e3,
            coverage_level: 0.9,
        }
    }
}

impl CalibrationConfig {
    /// Checks every option; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        if self.levels.is_empty() {
            return Err(Error::invalid(
                "calibration levels",
                "[]",
                "at least one level in (0, 1)",
            ));
        }
        if let Some(&p) = self.levels.iter().find(|p| !in_unit_interval(**p)) {
            return Err(Error::invalid("calibration level", p, "in (0, 1)"));
        }
        if !(self.alpha_min.is_finite() && self.alpha_min > 0.0) {
            return Err(Error::invalid(
                "alpha_min",
                self.alpha_min,
                "finite and > 0",
            ));
        }
        if !(self.alpha_max.is_finite() && self.alpha_max > self.alpha_min) {
            return Err(Error::invalid(
                "alpha_max",
                self.alpha_max,
                format!("finite and > alpha_min = {}", self.alpha_min),
            ));
        }
        check_level("coverage_level", self.coverage_level)
    }

    /// The levels sorted and without duplicates (call after [`Self::validate`]).
    fn sorted_levels(&self) -> Vec<f64> {
        let mut levels = self.levels.clone();
        levels.sort_by(f64::total_cmp);
        levels.dedup();
        levels
    }
}

fn in_unit_interval(p: f64) -> bool {
    p > 0.0 && p < 1.0
}

fn check_level(name: &'static str, level: f64) -> Result<()> {
    if in_unit_interval(level) {
        Ok(())
    } else {
        Err(Error::invalid(name, level, "in (0, 1)"))
    }
}

// ---------------------------------------------------------------------------------------------
// Isotonic maps.

/// A monotone piecewise-linear map of `[0, 1]` onto `[0, 1]`: nominal CDF value → calibrated
/// probability, fitted by pool-adjacent-violators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IsotonicMap {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl IsotonicMap {
    /// Fits the map on nominal CDF values `u` (probability integral transforms) of held-out
    /// targets: the isotonic regression of each value's empirical frequency `#{u_k ≤ u}/n` on
    /// `u`, anchored at (0, 0) and (1, 1). Values must lie in [0, 1]; at least one is needed.
    fn fit(pits: &[f64]) -> Self {
        let mut u = pits.to_vec();
        u.sort_by(f64::total_cmp);
        let n = u.len() as f64;
        // Tied values share one knot, weighted by their count.
        let mut xs: Vec<f64> = Vec::new();
        let mut counts: Vec<f64> = Vec::new();
        for v in u {
            match xs.last() {
                Some(&last) if last == v => {
                    if let Some(c) = counts.last_mut() {
                        *c += 1.0;
                    }
                }
                _ => {
                    xs.push(v);
                    counts.push(1.0);
                }
            }
        }
        let mut cumulative = 0.0;
        let freq: Vec<f64> = counts
            .iter()
            .map(|c| {
                cumulative += c;
                cumulative / n
            })
            .collect();
        // The empirical frequency is already nondecreasing in u, so pooling only matters for
        // rounding; it guarantees the monotonicity the inverse relies on.
        let fitted = pool_adjacent_violators(&freq, &counts);
        let mut x = Vec::with_capacity(xs.len() + 2);
        let mut y = Vec::with_capacity(xs.len() + 2);
        if xs.first().is_none_or(|&v| v > 0.0) {
            x.push(0.0);
            y.push(0.0);
        }
        x.extend_from_slice(&xs);
        y.extend(fitted.iter().map(|v| v.clamp(0.0, 1.0)));
        if xs.last().is_none_or(|&v| v < 1.0) {
            x.push(1.0);
            y.push(1.0);
        }
        IsotonicMap { x, y }
    }

    /// The knots `(x, y)` of the map.
    pub fn knots(&self) -> (&[f64], &[f64]) {
        (&self.x, &self.y)
    }

    /// `R(u)`: the calibrated probability of a nominal CDF value `u` (clamped to [0, 1]).
    pub fn eval(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let n = self.x.len().min(self.y.len());
        if n == 0 {
            return u;
        }
        let k = self.x[..n].partition_point(|&xk| xk < u);
        if k == 0 {
            return self.y[0];
        }
        if k == n {
            return self.y[n - 1];
        }
        let (x0, x1, y0, y1) = (self.x[k - 1], self.x[k], self.y[k - 1], self.y[k]);
        if x1 > x0 {
            y0 + (u - x0) / (x1 - x0) * (y1 - y0)
        } else {
            y1
        }
    }

    /// `R⁻¹(p)`: the smallest nominal CDF value mapped to at least `p` (clamped to [0, 1]).
    pub fn inverse(&self, p: f64) -> f64 {
        let p = p.clamp(0.0, 1.0);
        let n = self.x.len().min(self.y.len());
        if n == 0 {
            return p;
        }
        let k = self.y[..n].partition_point(|&yk| yk < p);
        if k == 0 {
            return self.x[0];
        }
        if k == n {
            return self.x[n - 1];
        }
        // y[k−1] < p ≤ y[k], so the slope is positive.
        let (x0, x1, y0, y1) = (self.x[k - 1], self.x[k], self.y[k - 1], self.y[k]);
        x0 + (p - y0) / (y1 - y0) * (x1 - x0)
    }
}

/// The nondecreasing sequence closest to `values` in weighted least squares (weights > 0).
fn pool_adjacent_violators(values: &[f64], weights: &[f64]) -> Vec<f64> {
    // Blocks of (weighted sum, total weight, length).
    let mut blocks: Vec<(f64, f64, usize)> = Vec::with_capacity(values.len());
    for (&v, &w) in values.iter().zip(weights) {
        blocks.push((v * w, w, 1));
        while blocks.len() >= 2 {
            let last = blocks[blocks.len() - 1];
            let prev = blocks[blocks.len() - 2];
            // prev mean > last mean, without dividing.
            if prev.0 * last.1 > last.0 * prev.1 {
                blocks.pop();
                let merged = blocks.len() - 1;
                blocks[merged] = (prev.0 + last.0, prev.1 + last.1, prev.2 + last.2);
            } else {
                break;
            }
        }
    }
    blocks
        .into_iter()
        .flat_map(|(sum, weight, len)| std::iter::repeat_n(sum / weight, len))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Held-out data.

/// One held-out point at one output dimension.
#[derive(Debug, Clone, Copy)]
struct Residual {
    /// `y − μ`.
    r: f64,
    ep: f64,
    al: f64,
}

impl Residual {
    fn std(&self, alpha: f64) -> f64 {
        (alpha * self.ep).hypot(self.al)
    }

    fn z(&self, alpha: f64) -> f64 {
        standardized(self.r, self.std(alpha))
    }
}

/// Validates a prediction against targets and splits it into per-dimension columns.
fn columns(
    prediction: &Prediction,
    targets: &[f64],
    min_rows: usize,
) -> Result<Vec<Vec<Residual>>> {
    let (rows, dim) = (prediction.rows(), prediction.dim());
    let len = rows * dim;
    if len == 0 {
        return Err(Error::EmptyData {
            what: "held-out prediction",
        });
    }
    for (what, values) in [
        ("prediction mean", &prediction.mean),
        ("prediction epistemic std", &prediction.epistemic_std),
        ("prediction aleatoric std", &prediction.aleatoric_std),
    ] {
        if values.len() != len {
            return Err(Error::Dimension {
                what,
                expected: len,
                got: values.len(),
            });
        }
        check_all_finite(what, values)?;
    }
    if targets.len() != len {
        return Err(Error::Dimension {
            what: "held-out targets",
            expected: len,
            got: targets.len(),
        });
    }
    check_all_finite("held-out targets", targets)?;
    for (what, values) in [
        ("prediction epistemic std", &prediction.epistemic_std),
        ("prediction aleatoric std", &prediction.aleatoric_std),
    ] {
        if let Some(index) = values.iter().position(|&v| v < 0.0) {
            return Err(Error::invalid(
                what,
                format!("{} at index {index}", values[index]),
                "≥ 0",
            ));
        }
    }
    if rows < min_rows {
        return Err(Error::invalid(
            "held-out rows",
            rows,
            format!("at least {min_rows}"),
        ));
    }
    Ok((0..dim)
        .map(|j| {
            (0..rows)
                .map(|i| {
                    let k = i * dim + j;
                    Residual {
                        r: targets[k] - prediction.mean[k],
                        ep: prediction.epistemic_std[k],
                        al: prediction.aleatoric_std[k],
                    }
                })
                .collect()
        })
        .collect())
}

/// `Σ_p (p − p̂(p))²` for CDF values `pits` (sorted in place).
fn pit_error(pits: &mut [f64], levels: &[f64]) -> f64 {
    pits.sort_by(f64::total_cmp);
    let n = pits.len() as f64;
    levels
        .iter()
        .map(|&p| {
            let below = pits.partition_point(|&u| u <= p) as f64;
            (p - below / n).powi(2)
        })
        .sum()
}

/// How the indicator `z(α) ≤ q` of one point and level depends on `α > 0`.
enum Switch {
    Always(bool),
    /// True for `α` above the value.
    Above(f64),
    /// True for `α` below the value.
    Below(f64),
}

fn switch(x: &Residual, q: f64) -> Switch {
    if x.ep == 0.0 || x.r == 0.0 {
        return Switch::Always(x.z(1.0) <= q);
    }
    // z(α) = r / √(α²σ_ep² + σ_al²) crosses q where the total std equals |r / q|.
    let crossing = |ratio: f64| ((ratio - x.al) * (ratio + x.al)).sqrt() / x.ep;
    let ratio = (x.r / q).abs();
    if x.r > 0.0 {
        // z falls from r/σ_al towards 0⁺ as α grows.
        if q <= 0.0 {
            Switch::Always(false)
        } else if ratio <= x.al {
            Switch::Always(true)
        } else {
            Switch::Above(crossing(ratio))
        }
    } else if q >= 0.0 {
        Switch::Always(true)
    } else if ratio <= x.al {
        Switch::Always(false)
    } else {
        Switch::Below(crossing(ratio))
    }
}

/// The `α` in `[lo, hi]` minimising the calibration error of one column, and whether it is
/// a bound, by sweeping every point where the error can change.
fn fit_scale(col: &[Residual], levels: &[f64], lo: f64, hi: f64) -> (f64, bool) {
    let quantiles: Vec<f64> = levels.iter().map(|&p| normal_quantile(p)).collect();
    let n = col.len() as f64;
    // Indicator counts just above `lo`, and the switches inside (lo, hi).
    let mut counts = vec![0_i64; levels.len()];
    let mut events: Vec<(f64, usize, i64)> = Vec::new();
    for x in col {
        for (k, &q) in quantiles.iter().enumerate() {
            match switch(x, q) {
                Switch::Always(on) => counts[k] += i64::from(on),
                Switch::Above(t) => {
                    if t <= lo {
                        counts[k] += 1;
                    } else if t < hi {
                        events.push((t, k, 1));
                    }
                }
                Switch::Below(t) => {
                    if t > lo {
                        counts[k] += 1;
                        if t < hi {
                            events.push((t, k, -1));
                        }
                    }
                }
            }
        }
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    let error = |counts: &[i64]| -> f64 {
        levels
            .iter()
            .zip(counts)
            .map(|(&p, &c)| (p - c as f64 / n).powi(2))
            .sum()
    };

    // Pieces [start, end) of constant error; the best is kept as (error, start, end).
    let mut best: Option<(f64, f64, f64)> = None;
    let mut consider = |err: f64, start: f64, end: f64| {
        let distance = |a: f64, b: f64| (0.5 * (a.ln() + b.ln())).abs();
        let better = match best {
            None => true,
            Some((e, s, t)) => {
                err < e - 1e-12 || (err <= e + 1e-12 && distance(start, end) < distance(s, t))
            }
        };
        if better {
            best = Some((err, start, end));
        }
    };
    let mut start = lo;
    let mut i = 0;
    while i < events.len() {
        let t = events[i].0;
        consider(error(&counts), start, t);
        while i < events.len() && events[i].0 == t {
            counts[events[i].1] += events[i].2;
            i += 1;
        }
        start = t;
    }
    consider(error(&counts), start, hi);

    match best {
        // No switch inside the range: α changes nothing, so leave it at 1.
        _ if events.is_empty() => (1.0_f64.clamp(lo, hi), false),
        Some((_, s, _)) if s == lo => (lo, true),
        Some((_, _, t)) if t == hi => (hi, true),
        Some((_, s, t)) => ((s * t).sqrt(), false),
        None => (1.0_f64.clamp(lo, hi), false),
    }
}

// ---------------------------------------------------------------------------------------------
// The result.

/// What [`calibrate`] found, per output dimension, measured on the held-out set it was given.
///
/// `*_before` use `α = 1` (the model as it is); `*_after` use the calibrated predictive
/// (for `isotonic` the recalibrated CDF and its intervals, not the scalar `α`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The method used.
    pub method: CalibrationMethod,
    /// The epistemic scale per dimension, for [`Calibration::apply`] and the explorer.
    pub alpha: Vec<f64>,
    /// Whether `alpha` ended at `alpha_min` or `alpha_max`: no scale in range calibrates
    /// that dimension (see the [module docs](self)).
    pub at_bound: Vec<bool>,
    /// The levels of the calibration error, sorted.
    pub levels: Vec<f64>,
    /// The level of the reported coverages.
    pub coverage_level: f64,
    /// Calibration error with `α = 1`.
    pub error_before: Vec<f64>,
    /// Calibration error after calibration.
    pub error_after: Vec<f64>,
    /// Fraction of targets inside the central `coverage_level` interval with `α = 1`.
    pub coverage_before: Vec<f64>,
    /// The same fraction after calibration.
    pub coverage_after: Vec<f64>,
    /// Held-out rows used.
    pub rows: usize,
    /// Per-dimension isotonic maps (`isotonic` only), applied to the nominal (`α = 1`) CDF.
    pub isotonic: Option<Vec<IsotonicMap>>,
}

impl Calibration {
    /// Output dimension.
    pub fn dim(&self) -> usize {
        self.alpha.len()
    }

    /// Scales the epistemic std of `prediction` by `α`, per dimension.
    pub fn apply(&self, prediction: &mut Prediction) -> Result<()> {
        self.check_dim(prediction)?;
        let dim = self.dim();
        let len = prediction.rows() * dim;
        if prediction.epistemic_std.len() != len {
            return Err(Error::Dimension {
                what: "prediction epistemic std",
                expected: len,
                got: prediction.epistemic_std.len(),
            });
        }
        // Checked before writing, so a failure leaves the prediction as it was.
        let scale = |k: usize, s: f64| s * self.alpha[k % dim];
        let overflow = prediction
            .epistemic_std
            .iter()
            .enumerate()
            .position(|(k, &s)| !scale(k, s).is_finite());
        if let Some(index) = overflow {
            return Err(Error::Numerical {
                what: "calibrated epistemic std",
                reason: format!(
                    "{} × α = {} at index {index} is not finite",
                    prediction.epistemic_std[index],
                    self.alpha[index % dim]
                ),
            });
        }
        for (k, s) in prediction.epistemic_std.iter_mut().enumerate() {
            *s = scale(k, *s);
        }
        Ok(())
    }

    /// The calibrated CDF at `y` of row `row`, dimension `j` of an **uncalibrated**
    /// `prediction`: `Φ(z)` with the scaled std, then the isotonic map if there is one.
    pub fn recalibrated_cdf(
        &self,
        prediction: &Prediction,
        row: usize,
        j: usize,
        y: f64,
    ) -> Result<f64> {
        let x = self.residual(prediction, row, j, y)?;
        Ok(self.pit(j, &x))
    }

    /// The calibrated quantile at probability `p` ∈ (0, 1) of row `row`, dimension `j` of an
    /// **uncalibrated** `prediction`.
    pub fn quantile(&self, prediction: &Prediction, row: usize, j: usize, p: f64) -> Result<f64> {
        check_level("quantile probability", p)?;
        let k = self.index(prediction, row, j)?;
        let x = self.residual(prediction, row, j, prediction.mean[k])?;
        Ok(prediction.mean[k] + scaled(x.std(self.base_alpha(j)), self.z_quantile(j, p)))
    }

    /// The calibrated central interval at `level` ∈ (0, 1) of row `row`, dimension `j` of an
    /// **uncalibrated** `prediction`.
    pub fn interval(
        &self,
        prediction: &Prediction,
        row: usize,
        j: usize,
        level: f64,
    ) -> Result<(f64, f64)> {
        check_level("interval level", level)?;
        Ok((
            self.quantile(prediction, row, j, 0.5 * (1.0 - level))?,
            self.quantile(prediction, row, j, 0.5 * (1.0 + level))?,
        ))
    }

    /// Fraction of `targets` inside the calibrated central `level` intervals, per dimension,
    /// on new data (an uncalibrated `prediction` and its targets).
    pub fn coverage(
        &self,
        prediction: &Prediction,
        targets: &[f64],
        level: f64,
    ) -> Result<Vec<f64>> {
        check_level("coverage level", level)?;
        self.check_dim(prediction)?;
        let cols = columns(prediction, targets, 1)?;
        Ok(self.coverage_of(&cols, level))
    }

    /// Calibration error of the calibrated predictive on new data, per dimension.
    pub fn calibration_error(&self, prediction: &Prediction, targets: &[f64]) -> Result<Vec<f64>> {
        self.check_dim(prediction)?;
        let cols = columns(prediction, targets, 1)?;
        Ok(self.error_of(&cols))
    }

    /// The scale the predictive CDF is computed with before any isotonic map: the maps were
    /// fitted on the nominal CDF.
    fn base_alpha(&self, j: usize) -> f64 {
        if self.isotonic.is_some() {
            1.0
        } else {
            self.alpha[j]
        }
    }

    fn map(&self, j: usize) -> Option<&IsotonicMap> {
        self.isotonic.as_ref().and_then(|maps| maps.get(j))
    }

    fn pit(&self, j: usize, x: &Residual) -> f64 {
        let u = normal_cdf(x.z(self.base_alpha(j)));
        self.map(j).map_or(u, |m| m.eval(u))
    }

    /// The calibrated quantile at `p` in standardised units of the base predictive.
    fn z_quantile(&self, j: usize, p: f64) -> f64 {
        normal_quantile(self.map(j).map_or(p, |m| m.inverse(p)))
    }

    fn coverage_of(&self, cols: &[Vec<Residual>], level: f64) -> Vec<f64> {
        cols.iter()
            .enumerate()
            .map(|(j, col)| {
                let (zl, zh) = (
                    self.z_quantile(j, 0.5 * (1.0 - level)),
                    self.z_quantile(j, 0.5 * (1.0 + level)),
                );
                let alpha = self.base_alpha(j);
                let inside = col
                    .iter()
                    .filter(|x| {
                        let s = x.std(alpha);
                        scaled(s, zl) <= x.r && x.r <= scaled(s, zh)
                    })
                    .count();
                inside as f64 / col.len() as f64
            })
            .collect()
    }

    fn error_of(&self, cols: &[Vec<Residual>]) -> Vec<f64> {
        cols.iter()
            .enumerate()
            .map(|(j, col)| {
                let mut pits: Vec<f64> = col.iter().map(|x| self.pit(j, x)).collect();
                pit_error(&mut pits, &self.levels)
            })
            .collect()
    }

    fn check_dim(&self, prediction: &Prediction) -> Result<()> {
        if prediction.dim() != self.dim() {
            return Err(Error::Dimension {
                what: "prediction output dimension",
                expected: self.dim(),
                got: prediction.dim(),
            });
        }
        Ok(())
    }

    fn index(&self, prediction: &Prediction, row: usize, j: usize) -> Result<usize> {
        self.check_dim(prediction)?;
        if row >= prediction.rows() {
            return Err(Error::invalid(
                "prediction row",
                row,
                format!("< {} rows", prediction.rows()),
            ));
        }
        if j >= self.dim() {
            return Err(Error::invalid(
                "output dimension",
                j,
                format!("< {}", self.dim()),
            ));
        }
        let k = row * self.dim() + j;
        let len = prediction.rows() * prediction.dim();
        for (what, values) in [
            ("prediction mean", &prediction.mean),
            ("prediction epistemic std", &prediction.epistemic_std),
            ("prediction aleatoric std", &prediction.aleatoric_std),
        ] {
            if values.len() != len {
                return Err(Error::Dimension {
                    what,
                    expected: len,
                    got: values.len(),
                });
            }
        }
        Ok(k)
    }

    fn residual(&self, prediction: &Prediction, row: usize, j: usize, y: f64) -> Result<Residual> {
        let k = self.index(prediction, row, j)?;
        let x = Residual {
            r: y - prediction.mean[k],
            ep: prediction.epistemic_std[k],
            al: prediction.aleatoric_std[k],
        };
        check_all_finite(
            "calibration query",
            &[y, prediction.mean[k], x.ep, x.al, x.r],
        )?;
        if x.ep < 0.0 || x.al < 0.0 {
            return Err(Error::invalid(
                "prediction std",
                format!("epistemic {}, aleatoric {}", x.ep, x.al),
                "≥ 0",
            ));
        }
        Ok(x)
    }
}

// ---------------------------------------------------------------------------------------------
// Entry points.

/// Calibrates `prediction` (the model's output on held-out inputs, `rows × dim`) against the
/// held-out `targets` (`rows × dim`, row-major) with `config.method`.
///
/// `gp-beta` needs its `α` from outside: use [`calibrate_with_alpha`].
pub fn calibrate(
    prediction: &Prediction,
    targets: &[f64],
    config: &CalibrationConfig,
) -> Result<Calibration> {
    config.validate()?;
    let cols = columns(prediction, targets, MIN_ROWS)?;
    let levels = config.sorted_levels();
    let (lo, hi) = (config.alpha_min, config.alpha_max);
    let dim = cols.len();
    let (alpha, at_bound, isotonic) = match config.method {
        CalibrationMethod::Scale => {
            let (alpha, at_bound) = cols
                .iter()
                .map(|col| fit_scale(col, &levels, lo, hi))
                .unzip();
            (alpha, at_bound, None)
        }
        CalibrationMethod::None => (vec![1.0; dim], vec![false; dim], None),
        CalibrationMethod::GpBeta => {
            return Err(Error::invalid(
                "calibration method",
                CalibrationMethod::GpBeta,
                "a method that fits α (scale, isotonic, none); pass a supplied α to \
                 calibrate_with_alpha",
            ));
        }
        CalibrationMethod::Isotonic => {
            let maps: Vec<IsotonicMap> = cols
                .iter()
                .map(|col| {
                    let pits: Vec<f64> = col.iter().map(|x| normal_cdf(x.z(1.0))).collect();
                    IsotonicMap::fit(&pits)
                })
                .collect();
            let nominal = normal_quantile(0.5 * (1.0 + config.coverage_level));
            let (alpha, at_bound) = maps
                .iter()
                .map(|m| {
                    let upper = normal_quantile(m.inverse(0.5 * (1.0 + config.coverage_level)));
                    let lower = normal_quantile(m.inverse(0.5 * (1.0 - config.coverage_level)));
                    let ratio = 0.5 * (upper - lower) / nominal;
                    if ratio.is_nan() || ratio <= lo {
                        (lo, true)
                    } else if ratio >= hi {
                        (hi, true)
                    } else {
                        (ratio, false)
                    }
                })
                .unzip();
            (alpha, at_bound, Some(maps))
        }
    };
    Ok(measure(
        config.method,
        alpha,
        at_bound,
        isotonic,
        &cols,
        levels,
        config,
    ))
}

/// Measures a supplied per-dimension `alpha` (for example a GP's theoretical `β`, each finite
/// and > 0) on held-out data, as method `gp-beta`. `config.method` and the `α` bounds are not
/// used; the levels and the coverage level are. [`Calibration::at_bound`] is all `false`.
pub fn calibrate_with_alpha(
    prediction: &Prediction,
    targets: &[f64],
    alpha: &[f64],
    config: &CalibrationConfig,
) -> Result<Calibration> {
    config.validate()?;
    let cols = columns(prediction, targets, MIN_ROWS)?;
    if alpha.len() != cols.len() {
        return Err(Error::Dimension {
            what: "supplied alpha",
            expected: cols.len(),
            got: alpha.len(),
        });
    }
    check_all_finite("supplied alpha", alpha)?;
    if let Some(&a) = alpha.iter().find(|a| **a <= 0.0) {
        return Err(Error::invalid("supplied alpha", a, "> 0"));
    }
    let dim = cols.len();
    Ok(measure(
        CalibrationMethod::GpBeta,
        alpha.to_vec(),
        vec![false; dim],
        None,
        &cols,
        config.sorted_levels(),
        config,
    ))
}

fn measure(
    method: CalibrationMethod,
    alpha: Vec<f64>,
    at_bound: Vec<bool>,
    isotonic: Option<Vec<IsotonicMap>>,
    cols: &[Vec<Residual>],
    levels: Vec<f64>,
    config: &CalibrationConfig,
) -> Calibration {
    let dim = cols.len();
    let mut cal = Calibration {
        method: CalibrationMethod::None,
        alpha: vec![1.0; dim],
        at_bound: vec![false; dim],
        levels,
        coverage_level: config.coverage_level,
        error_before: Vec::new(),
        error_after: Vec::new(),
        coverage_before: Vec::new(),
        coverage_after: Vec::new(),
        rows: cols.first().map_or(0, Vec::len),
        isotonic: None,
    };
    // The nominal model is the same calibration with α = 1 and no map.
    cal.error_before = cal.error_of(cols);
    cal.coverage_before = cal.coverage_of(cols, config.coverage_level);
    cal.method = method;
    cal.alpha = alpha;
    cal.at_bound = at_bound;
    cal.isotonic = isotonic;
    cal.error_after = cal.error_of(cols);
    cal.coverage_after = cal.coverage_of(cols, config.coverage_level);
    cal
}

/// Fraction of `targets` inside the nominal central `level` intervals of `prediction`
/// (`μ ± Φ⁻¹((1+level)/2) √(σ_ep² + σ_al²)`), per dimension: a metric for any prediction,
/// for example one already scaled by [`Calibration::apply`].
pub fn coverage(prediction: &Prediction, targets: &[f64], level: f64) -> Result<Vec<f64>> {
    check_level("coverage level", level)?;
    let cols = columns(prediction, targets, 1)?;
    Ok(nominal(cols.len()).coverage_of(&cols, level))
}

/// Calibration error `Σ_p (p − p̂(p))²` of the nominal predictive of `prediction` at `levels`
/// (each in (0, 1)), per dimension.
pub fn calibration_error(
    prediction: &Prediction,
    targets: &[f64],
    levels: &[f64],
) -> Result<Vec<f64>> {
    let config = CalibrationConfig {
        levels: levels.to_vec(),
        ..CalibrationConfig::default()
    };
    config.validate()?;
    let cols = columns(prediction, targets, 1)?;
    let mut cal = nominal(cols.len());
    cal.levels = config.sorted_levels();
    Ok(cal.error_of(&cols))
}

fn nominal(dim: usize) -> Calibration {
    Calibration {
        method: CalibrationMethod::None,
        alpha: vec![1.0; dim],
        at_bound: vec![false; dim],
        levels: Vec::new(),
        coverage_level: 0.9,
        error_before: Vec::new(),
        error_after: Vec::new(),
        coverage_before: Vec::new(),
        coverage_after: Vec::new(),
        rows: 0,
        isotonic: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Calibration error of one column under the Gaussian with epistemic scale `alpha`.
    fn scale_error(col: &[Residual], alpha: f64, levels: &[f64]) -> f64 {
        let mut pits: Vec<f64> = col.iter().map(|x| normal_cdf(x.z(alpha))).collect();
        pit_error(&mut pits, levels)
    }

    /// JSON round trip; serde_json's default float parsing may be off in the last bit.
    fn assert_round_trips(cal: &Calibration) {
        let back: Calibration = serde_json::from_str(&serde_json::to_string(cal).unwrap()).unwrap();
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y, 1e-15) || x == y)
        };
        assert_eq!(
            (back.method, &back.at_bound, back.rows),
            (cal.method, &cal.at_bound, cal.rows)
        );
        for (a, b) in [
            (&back.alpha, &cal.alpha),
            (&back.levels, &cal.levels),
            (&back.error_before, &cal.error_before),
            (&back.error_after, &cal.error_after),
            (&back.coverage_before, &cal.coverage_before),
            (&back.coverage_after, &cal.coverage_after),
        ] {
            assert!(same(a, b), "{a:?} vs {b:?}");
        }
        let maps = |c: &Calibration| c.isotonic.clone().unwrap_or_default();
        assert_eq!(maps(&back).len(), maps(cal).len());
        for (m, n) in maps(&back).iter().zip(&maps(cal)) {
            assert!(same(m.knots().0, n.knots().0) && same(m.knots().1, n.knots().1));
        }
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn erfc_matches_reference_values() {
        // Reference values from CPython's math.erfc (correctly rounded libm).
        let cases = [
            (0.0, 1.0),
            (0.3, 0.6713732405408726),
            (1.0, 0.15729920705028513),
            (1.9, 0.0072095707647425325),
            (2.0, 0.004677734981047265),
            (2.1, 0.002979466656332984),
            (3.0, 2.2090496998585438e-05),
            (5.0, 1.5374597944280351e-12),
            (10.0, 2.088487583762545e-45),
            (26.0, 5.663192408856143e-296),
            (-1.0, 1.842700792949715),
            (-3.0, 1.9999779095030015),
        ];
        for (x, want) in cases {
            let got = erfc(x);
            assert!(
                close(got, want, 1e-13),
                "erfc({x}) = {got:e}, want {want:e}"
            );
        }
        assert_eq!(erfc(f64::INFINITY), 0.0);
        assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
        assert_eq!(erfc(40.0), 0.0);
    }

    #[test]
    fn normal_cdf_matches_reference_values_and_is_monotone() {
        let cases = [
            (-8.0, 6.220960574271819e-16),
            (-5.0, 2.866515718791946e-07),
            (-1.96, 0.024997895148220435),
            (0.0, 0.5),
            (1.0, 0.8413447460685429),
            (3.0, 0.9986501019683699),
        ];
        for (x, want) in cases {
            let got = normal_cdf(x);
            assert!(close(got, want, 1e-12), "Φ({x}) = {got:e}, want {want:e}");
        }
        assert_eq!(normal_cdf(f64::INFINITY), 1.0);
        assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
        let mut last = 0.0;
        for k in -4000..=4000 {
            let v = normal_cdf(k as f64 * 0.002);
            assert!(v >= last, "Φ not monotone at {}", k as f64 * 0.002);
            last = v;
        }
    }

    #[test]
    fn normal_quantile_matches_reference_values_and_inverts_the_cdf() {
        // Reference values from Python's statistics.NormalDist().inv_cdf (Wichura AS241).
        let cases = [
            (1e-300, -37.0470962993612),
            (1e-10, -6.361340902404056),
            (0.001, -3.090232306167813),
            (0.02425, -1.9729610513118845),
            (0.05, -1.6448536269514726),
            (0.1, -1.2815515655446008),
            (0.3, -0.5244005127080407),
            (0.9, 1.2815515655446008),
            (0.95, 1.6448536269514715),
            (0.975, 1.9599639845400536),
            (0.999, 3.090232306167813),
        ];
        for (p, want) in cases {
            let got = normal_quantile(p);
            assert!(close(got, want, 1e-13), "Φ⁻¹({p}) = {got}, want {want}");
        }
        assert_eq!(normal_quantile(0.5), 0.0);
        assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(normal_quantile(1.0), f64::INFINITY);
        assert!(normal_quantile(f64::MIN_POSITIVE).is_finite());
        for k in 1..1000 {
            let p = k as f64 / 1000.0;
            let back = normal_cdf(normal_quantile(p));
            assert!(close(back, p, 1e-13), "Φ(Φ⁻¹({p})) = {back}");
        }
    }

    #[test]
    fn pav_pools_violators_into_weighted_means() {
        // [1, 3, 2, 4]: the violating pair (3, 2) pools to 2.5.
        assert_eq!(
            pool_adjacent_violators(&[1.0, 3.0, 2.0, 4.0], &[1.0; 4]),
            vec![1.0, 2.5, 2.5, 4.0]
        );
        // A cascade: 5 with weight 1 then 1, 1 → one block of mean 7/3.
        let fit = pool_adjacent_violators(&[5.0, 1.0, 1.0], &[1.0, 1.0, 1.0]);
        assert!(fit.iter().all(|v| close(*v, 7.0 / 3.0, 1e-15)));
        // Weights: (4 weight 3, 0 weight 1) → 3.
        assert_eq!(
            pool_adjacent_violators(&[4.0, 0.0], &[3.0, 1.0]),
            vec![3.0, 3.0]
        );
        // Monotone input is kept as it is.
        assert_eq!(
            pool_adjacent_violators(&[0.1, 0.2, 0.2, 0.9], &[1.0; 4]),
            vec![0.1, 0.2, 0.2, 0.9]
        );
    }

    #[test]
    fn pav_output_is_monotone_and_preserves_the_weighted_mean() {
        // A deterministic zig-zag with trend.
        let values: Vec<f64> = (0..200)
            .map(|i| (i as f64 * 0.7).sin() + i as f64 * 0.01)
            .collect();
        let weights: Vec<f64> = (0..200).map(|i| 1.0 + (i % 3) as f64).collect();
        let fit = pool_adjacent_violators(&values, &weights);
        assert!(fit.windows(2).all(|w| w[0] <= w[1]));
        let mean = |v: &[f64]| v.iter().zip(&weights).map(|(a, w)| a * w).sum::<f64>();
        assert!(close(mean(&fit), mean(&values), 1e-12));
    }

    #[test]
    fn isotonic_map_is_monotone_and_its_inverse_inverts_it() {
        let pits = [0.2, 0.5, 0.5, 0.9, 0.1];
        let map = IsotonicMap::fit(&pits);
        let (x, y) = map.knots();
        assert_eq!(x, &[0.0, 0.1, 0.2, 0.5, 0.9, 1.0]);
        assert_eq!(y, &[0.0, 0.2, 0.4, 0.8, 1.0, 1.0]);
        assert!(close(map.eval(0.35), 0.6, 1e-12));
        for k in 1..100 {
            let p = k as f64 / 100.0;
            assert!(close(map.eval(map.inverse(p)), p, 1e-12));
        }
        let grid: Vec<f64> = (0..=100).map(|k| map.eval(k as f64 / 100.0)).collect();
        assert!(grid.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn config_validation_names_the_bad_option() {
        let name = |c: CalibrationConfig| match c.validate() {
            Err(Error::InvalidOption { name, .. }) => name,
            other => panic!("expected InvalidOption, got {other:?}"),
        };
        let base = CalibrationConfig::default();
        assert!(base.validate().is_ok());
        assert_eq!(base.levels.len(), 19);
        let with = |f: fn(&mut CalibrationConfig)| {
            let mut c = base.clone();
            f(&mut c);
            c
        };
        assert_eq!(name(with(|c| c.levels.clear())), "calibration levels");
        assert_eq!(name(with(|c| c.levels.push(1.0))), "calibration level");
        assert_eq!(name(with(|c| c.levels.push(f64::NAN))), "calibration level");
        assert_eq!(name(with(|c| c.alpha_min = 0.0)), "alpha_min");
        assert_eq!(name(with(|c| c.alpha_max = 1e-4)), "alpha_max");
        assert_eq!(name(with(|c| c.alpha_max = f64::INFINITY)), "alpha_max");
        assert_eq!(name(with(|c| c.coverage_level = 1.0)), "coverage_level");
        let unsorted = CalibrationConfig {
            levels: vec![0.9, 0.1, 0.5, 0.1],
            ..base
        };
        assert!(unsorted.validate().is_ok());
        assert_eq!(unsorted.sorted_levels(), vec![0.1, 0.5, 0.9]);
    }

    #[test]
    fn method_names_round_trip_through_strings_and_serde() {
        for m in CalibrationMethod::ALL {
            assert_eq!(m.to_string().parse::<CalibrationMethod>().unwrap(), m);
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{m}\""));
            assert_eq!(serde_json::from_str::<CalibrationMethod>(&json).unwrap(), m);
        }
        assert_eq!(
            " GP-Beta ".parse::<CalibrationMethod>().unwrap(),
            CalibrationMethod::GpBeta
        );
        match "platt".parse::<CalibrationMethod>() {
            Err(Error::UnknownName { valid, .. }) => {
                assert_eq!(valid, ["scale", "isotonic", "gp-beta", "none"]);
            }
            other => panic!("expected UnknownName, got {other:?}"),
        }
    }

    #[test]
    fn scale_sweep_agrees_with_a_dense_grid() {
        // Deterministic residuals of spread 1.7 with small noise and varying σ_ep.
        let col: Vec<Residual> = (0..300)
            .map(|i| {
                let ep = 0.5 + (i % 7) as f64 * 0.2;
                let u = ((i * 37) % 300) as f64 / 300.0 + 1.0 / 600.0;
                Residual {
                    r: 1.7 * ep * normal_quantile(u),
                    ep,
                    al: 0.05,
                }
            })
            .collect();
        let levels = CalibrationConfig::default().levels;
        let (alpha, at_bound) = fit_scale(&col, &levels, 1e-3, 1e3);
        assert!(!at_bound);
        let best = scale_error(&col, alpha, &levels);
        for k in 0..=4000 {
            let a = 10f64.powf(-3.0 + 6.0 * k as f64 / 4000.0);
            assert!(
                best <= scale_error(&col, a, &levels) + 1e-12,
                "grid α {a} beats {alpha}"
            );
        }
        assert!((alpha - 1.7).abs() < 0.05, "α = {alpha}");
    }

    #[test]
    fn zero_std_gives_point_masses_not_nan() {
        let mut pred = Prediction::zeros(4, 1);
        pred.mean.copy_from_slice(&[0.0, 1.0, 2.0, 3.0]);
        let targets = [0.0, 1.5, 2.0, 2.0];
        for method in [
            CalibrationMethod::Scale,
            CalibrationMethod::Isotonic,
            CalibrationMethod::None,
        ] {
            let config = CalibrationConfig {
                method,
                ..CalibrationConfig::default()
            };
            let cal = calibrate(&pred, &targets, &config).unwrap();
            assert_round_trips(&cal);
            for v in cal
                .alpha
                .iter()
                .chain(&cal.error_after)
                .chain(&cal.coverage_after)
            {
                assert!(v.is_finite(), "{method}: {cal:?}");
            }
            // Two of four targets sit exactly on their mean.
            assert_eq!(cal.coverage_before, vec![0.5]);
            let (lo, hi) = cal.interval(&pred, 1, 0, 0.9).unwrap();
            assert_eq!((lo, hi), (1.0, 1.0));
            assert!(cal.recalibrated_cdf(&pred, 1, 0, 0.5).unwrap().is_finite());
        }
    }

    #[test]
    fn calibration_serialises_and_deserialises() {
        let mut pred = Prediction::zeros(50, 2);
        pred.epistemic_std.fill(1.0);
        pred.aleatoric_std.fill(0.1);
        let targets: Vec<f64> = (0..100)
            .map(|k| normal_quantile(((k * 13) % 100) as f64 / 100.0 + 0.005))
            .collect();
        let config = CalibrationConfig {
            method: CalibrationMethod::Isotonic,
            ..CalibrationConfig::default()
        };
        let cal = calibrate(&pred, &targets, &config).unwrap();
        assert_round_trips(&cal);
        let config_back: CalibrationConfig =
            serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
        assert_eq!(config_back, config);
        let partial: CalibrationConfig = serde_json::from_str(r#"{"method":"gp-beta"}"#).unwrap();
        assert_eq!(partial.method, CalibrationMethod::GpBeta);
        assert_eq!(partial.levels, CalibrationConfig::default().levels);
    }
}
