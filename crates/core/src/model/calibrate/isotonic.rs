//! Method `isotonic`: Kuleshov's recalibration by a monotone map of the nominal CDF.

use serde::{Deserialize, Serialize};

use super::normal::{normal_cdf, normal_quantile};
use super::residual::Residual;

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
    pub(super) fn fit(pits: &[f64]) -> Self {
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
pub(super) fn pool_adjacent_violators(values: &[f64], weights: &[f64]) -> Vec<f64> {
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

/// Kuleshov's recalibration of every column: an isotonic map of the nominal (`α = 1`) CDF
/// values, and the equivalent `α` in `[lo, hi]` of each (with whether it is a bound): the
/// half-width of the recalibrated central interval at `coverage_level` over the nominal one.
pub(super) fn fit_isotonic(
    cols: &[Vec<Residual>],
    coverage_level: f64,
    lo: f64,
    hi: f64,
) -> (Vec<f64>, Vec<bool>, Vec<IsotonicMap>) {
    let maps: Vec<IsotonicMap> = cols
        .iter()
        .map(|col| {
            let pits: Vec<f64> = col.iter().map(|x| normal_cdf(x.z(1.0))).collect();
            IsotonicMap::fit(&pits)
        })
        .collect();
    let nominal = normal_quantile(0.5 * (1.0 + coverage_level));
    let (alpha, at_bound): (Vec<f64>, Vec<bool>) = maps
        .iter()
        .map(|m| {
            let upper = normal_quantile(m.inverse(0.5 * (1.0 + coverage_level)));
            let lower = normal_quantile(m.inverse(0.5 * (1.0 - coverage_level)));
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
    (alpha, at_bound, maps)
}
