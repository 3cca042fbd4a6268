//! Method `scale`: the per-dimension `α` minimising the calibration error, found exactly by
//! sweeping the points where the error can change.

use super::normal::normal_quantile;
use super::residual::Residual;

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
pub(super) fn fit_scale(col: &[Residual], levels: &[f64], lo: f64, hi: f64) -> (f64, bool) {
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
