//! Box-constrained L-BFGS for smooth objectives with analytic gradients (GP hyperparameters).
//!
//! Bounds are handled by projection: the search direction drops components that would push a
//! variable through an active bound, and trial points are clipped into the box. This is
//! enough for the handful of log-hyperparameters a GP has, where bounds are safety rails
//! rather than the solution.

use std::collections::VecDeque;

use crate::error::{Error, Result};

/// Settings of [`minimize`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LbfgsConfig {
    /// Iteration cap.
    pub max_iterations: usize,
    /// Number of correction pairs kept.
    pub memory: usize,
    /// Stop when the projected gradient's largest component falls below this.
    pub gradient_tolerance: f64,
    /// Stop when an iteration improves the objective by less than this, relative.
    pub relative_tolerance: f64,
}

impl Default for LbfgsConfig {
    fn default() -> Self {
        LbfgsConfig {
            max_iterations: 100,
            memory: 8,
            gradient_tolerance: 1e-5,
            relative_tolerance: 1e-9,
        }
    }
}

/// The result of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// The best point found.
    pub x: Vec<f64>,
    /// The objective there.
    pub value: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Objective evaluations.
    pub evaluations: usize,
    /// `true` when a tolerance was met (rather than the cap or a failed line search).
    pub converged: bool,
}

/// Minimises `f` over the box `[lower, upper]` from `x0` (clipped into the box).
///
/// `f(x, grad)` returns the objective and writes the gradient, or `None` when the point cannot
/// be evaluated (a failed factorisation, say); the line search then backs off. Only a failure
/// at the starting point is an error.
pub fn minimize<F>(
    mut f: F,
    x0: &[f64],
    lower: &[f64],
    upper: &[f64],
    config: &LbfgsConfig,
) -> Result<Minimum>
where
    F: FnMut(&[f64], &mut [f64]) -> Option<f64>,
{
    let n = x0.len();
    if lower.len() != n || upper.len() != n {
        return Err(Error::Dimension {
            what: "optimiser bounds",
            expected: n,
            got: lower.len().min(upper.len()),
        });
    }
    // Also rejects NaN bounds.
    if lower.iter().zip(upper).any(|(l, u)| {
        !matches!(
            l.partial_cmp(u),
            Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
        )
    }) {
        return Err(Error::invalid(
            "optimiser bounds",
            format!("{lower:?} .. {upper:?}"),
            "lower <= upper in every dimension",
        ));
    }
    let clip = |x: &mut [f64]| {
        for ((v, l), u) in x.iter_mut().zip(lower).zip(upper) {
            *v = v.clamp(*l, *u);
        }
    };
    let mut x = x0.to_vec();
    clip(&mut x);
    let mut g = vec![0.0; n];
    let mut fx = f(&x, &mut g)
        .filter(|v| v.is_finite() && g.iter().all(|v| v.is_finite()))
        .ok_or_else(|| Error::Numerical {
            what: "optimiser",
            reason: "the objective cannot be evaluated at the starting point".into(),
        })?;
    let mut evaluations = 1;
    let mut memory: VecDeque<(Vec<f64>, Vec<f64>, f64)> = VecDeque::new();
    let mut d = vec![0.0; n];
    // The history holds at most one pair per iteration: a `memory` beyond `max_iterations`
    // must not size this buffer.
    let mut alpha = vec![0.0; config.memory.max(1).min(config.max_iterations.max(1))];
    let mut x_new = vec![0.0; n];
    let mut g_new = vec![0.0; n];
    let mut converged = false;
    let mut iterations = 0;

    // A component is "stuck" when it sits on a bound and the descent direction points out.
    let blocked = |x: &[f64], i: usize, dir: f64| {
        (x[i] <= lower[i] && dir < 0.0) || (x[i] >= upper[i] && dir > 0.0)
    };

    while iterations < config.max_iterations {
        let pg = (0..n)
            .map(|i| {
                if blocked(&x, i, -g[i]) {
                    0.0
                } else {
                    g[i].abs()
                }
            })
            .fold(0.0, f64::max);
        if pg < config.gradient_tolerance {
            converged = true;
            break;
        }
        iterations += 1;

        // Two-loop recursion: d = −H g.
        d.iter_mut().zip(&g).for_each(|(d, g)| *d = -g);
        for (k, (s, y, rho)) in memory.iter().enumerate().rev() {
            let a = rho * dot(s, &d);
            alpha[k] = a;
            d.iter_mut().zip(y).for_each(|(d, y)| *d -= a * y);
        }
        if let Some((s, y, _)) = memory.back() {
            let gamma = dot(s, y) / dot(y, y);
            d.iter_mut().for_each(|d| *d *= gamma);
        }
        for (k, (s, y, rho)) in memory.iter().enumerate() {
            let b = rho * dot(y, &d);
            d.iter_mut()
                .zip(s)
                .for_each(|(d, s)| *d += (alpha[k] - b) * s);
        }
        for (i, di) in d.iter_mut().enumerate() {
            if blocked(&x, i, *di) {
                *di = 0.0;
            }
        }
        if dot(&d, &g) >= 0.0 {
            memory.clear();
            for (i, di) in d.iter_mut().enumerate() {
                *di = if blocked(&x, i, -g[i]) { 0.0 } else { -g[i] };
            }
        }
        let mut t = if memory.is_empty() {
            (1.0 / d.iter().map(|v| v.abs()).fold(0.0, f64::max)).min(1.0)
        } else {
            1.0
        };

        let mut accepted = None;
        for _ in 0..40 {
            x_new
                .iter_mut()
                .zip(&x)
                .zip(&d)
                .for_each(|((xn, x), d)| *xn = x + t * d);
            clip(&mut x_new);
            evaluations += 1;
            if let Some(v) = f(&x_new, &mut g_new)
                && v.is_finite()
                && g_new.iter().all(|v| v.is_finite())
            {
                let decrease: f64 = g
                    .iter()
                    .zip(&x_new)
                    .zip(&x)
                    .map(|((g, a), b)| g * (a - b))
                    .sum();
                if v <= fx + 1e-4 * decrease {
                    accepted = Some(v);
                    break;
                }
            }
            t *= 0.5;
        }
        let Some(f_new) = accepted else {
            break;
        };
        let s: Vec<f64> = x_new.iter().zip(&x).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = g_new.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&y, &y).sqrt() * dot(&s, &s).sqrt() && sy > 0.0 {
            if memory.len() == config.memory.max(1) {
                memory.pop_front();
            }
            memory.push_back((s, y, 1.0 / sy));
        }
        let improvement = fx - f_new;
        std::mem::swap(&mut x, &mut x_new);
        std::mem::swap(&mut g, &mut g_new);
        fx = f_new;
        if improvement <= config.relative_tolerance * fx.abs().max(1.0) {
            converged = true;
            break;
        }
    }
    Ok(Minimum {
        x,
        value: fx,
        iterations,
        evaluations,
        converged,
    })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64], g: &mut [f64]) -> Option<f64> {
        let (a, b) = (x[0], x[1]);
        g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
        g[1] = 200.0 * (b - a * a);
        Some((1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2))
    }

    #[test]
    fn finds_the_rosenbrock_minimum() {
        let cfg = LbfgsConfig {
            max_iterations: 500,
            gradient_tolerance: 1e-8,
            relative_tolerance: 0.0,
            ..Default::default()
        };
        let m = minimize(rosenbrock, &[-1.2, 1.0], &[-5.0; 2], &[5.0; 2], &cfg).unwrap();
        assert!(m.converged, "{m:?}");
        assert!(
            (m.x[0] - 1.0).abs() < 1e-5 && (m.x[1] - 1.0).abs() < 1e-5,
            "{m:?}"
        );
    }

    #[test]
    fn respects_an_active_bound() {
        // Minimum of (x − 3)² + (y + 1)² in [−1, 1]²: (1, −1).
        let f = |x: &[f64], g: &mut [f64]| {
            g[0] = 2.0 * (x[0] - 3.0);
            g[1] = 2.0 * (x[1] + 1.0);
            Some((x[0] - 3.0).powi(2) + (x[1] + 1.0).powi(2))
        };
        let m = minimize(
            f,
            &[0.0, 0.5],
            &[-1.0; 2],
            &[1.0; 2],
            &LbfgsConfig::default(),
        )
        .unwrap();
        assert!(
            (m.x[0] - 1.0).abs() < 1e-9 && (m.x[1] + 1.0).abs() < 1e-6,
            "{m:?}"
        );
    }

    #[test]
    fn backs_off_from_points_that_cannot_be_evaluated() {
        // Undefined for x > 2; the minimum of (x − 1)² is inside.
        let f = |x: &[f64], g: &mut [f64]| {
            if x[0] > 2.0 {
                return None;
            }
            g[0] = 2.0 * (x[0] - 1.0);
            Some((x[0] - 1.0).powi(2))
        };
        let m = minimize(f, &[-30.0], &[-100.0], &[100.0], &LbfgsConfig::default()).unwrap();
        assert!((m.x[0] - 1.0).abs() < 1e-6, "{m:?}");
        assert!(minimize(f, &[3.0], &[-100.0], &[100.0], &LbfgsConfig::default()).is_err());
        assert!(minimize(f, &[0.0], &[1.0], &[0.0], &LbfgsConfig::default()).is_err());
    }
}
