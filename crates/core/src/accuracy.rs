//! A model against the truth: where the true transition of a point is known, how far the
//! model's mean is from it, and how often the calibrated interval holds it.
//!
//! A model's own σ is not evidence that it is right: a confidently wrong model scores well on
//! σ. On points whose true `Δs = s' − s` is known (a built-in system stepped from each point,
//! transitions a user measured, the states a zero-shot controller visited), [`SetError`]
//! measures
//! - the error `Σ_j |μ_j − Δs_j|` per point, its max and mean, and the mean `|μ_j − Δs_j|`
//!   per output `j`;
//! - the coverage of the calibrated interval `μ_j ± β α_j σ_ep,j` (the confidence set the
//!   optimistic planners search, at the exploration's β): the fraction of points whose true
//!   `Δs_j` lies inside, per output and for all outputs at once.
//!
//! # Example
//! ```
//! use rfx_core::accuracy::SetError;
//! use rfx_core::model::Prediction;
//!
//! let mut p = Prediction::zeros(2, 1);
//! p.mean.copy_from_slice(&[0.0, 1.0]);
//! p.epistemic_std.copy_from_slice(&[0.1, 0.1]);
//! let e = SetError::measure("points", &p, &[0.05, 2.0], &[1.0])?;
//! assert_eq!((e.max, e.mean), (1.0, 0.525));
//! assert_eq!(e.coverage_joint, 0.5); // 0.05 is inside 0 ± 0.1; 2 is outside 1 ± 0.1
//! # Ok::<(), rfx_core::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::model::Prediction;

/// A model's error against the true `Δs` on one set of points; see the
/// [module documentation](self).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
// Fields in alphabetical order: the run log's JSON keys are sorted.
#[cfg_attr(feature = "record", derive(schemars::JsonSchema))]
pub struct SetError {
    /// Fraction of points with `|μ_j − Δs_j| ≤ β α_j σ_ep,j`, per output.
    pub coverage: Vec<f64>,
    /// Fraction of points inside the interval in every output at once.
    pub coverage_joint: f64,
    /// Max over points of `Σ_j |μ_j − Δs_j|`.
    pub max: f64,
    /// Mean over points of `Σ_j |μ_j − Δs_j|`.
    pub mean: f64,
    /// Mean over points of `|μ_j − Δs_j|`, per output.
    pub per_dim: Vec<f64>,
    /// Points measured.
    pub points: usize,
    /// The set (an evaluation set's name, or a zero-shot task's for the states it visited).
    pub set: String,
}

impl SetError {
    /// Measures `prediction` (n rows of d outputs) against `targets` (the true `Δs`, n × d);
    /// `interval[j]` is the half-width of the interval in units of `σ_ep,j` (β α_j).
    pub fn measure(
        set: &str,
        prediction: &Prediction,
        targets: &[f64],
        interval: &[f64],
    ) -> Result<SetError> {
        let d = prediction.dim();
        let n = prediction.rows();
        if targets.len() != n * d {
            return Err(Error::Dimension {
                what: "true transitions of a set",
                expected: n * d,
                got: targets.len(),
            });
        }
        if interval.len() != d {
            return Err(Error::Dimension {
                what: "calibrated interval widths",
                expected: d,
                got: interval.len(),
            });
        }
        let mut max: f64 = 0.0;
        let mut total = 0.0;
        let mut per_dim = vec![0.0; d];
        let mut inside = vec![0usize; d];
        let mut joint = 0usize;
        for i in 0..n {
            let mut sum = 0.0;
            let mut all = true;
            for j in 0..d {
                let k = i * d + j;
                let e = (prediction.mean[k] - targets[k]).abs();
                if !e.is_finite() {
                    return Err(Error::NonFinite {
                        what: "model error against the truth",
                        index: k,
                        value: e,
                    });
                }
                sum += e;
                per_dim[j] += e;
                if e <= interval[j] * prediction.epistemic_std[k] {
                    inside[j] += 1;
                } else {
                    all = false;
                }
            }
            max = max.max(sum);
            total += sum;
            joint += usize::from(all);
        }
        let count = n.max(1) as f64;
        Ok(SetError {
            set: set.to_string(),
            points: n,
            max,
            mean: total / count,
            per_dim: per_dim.into_iter().map(|s| s / count).collect(),
            coverage: inside.into_iter().map(|c| c as f64 / count).collect(),
            coverage_joint: joint as f64 / count,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_truth_itself_has_no_error_and_full_coverage() -> Result<()> {
        let targets = [0.5, -1.0, 2.0, 0.25];
        let mut p = Prediction::zeros(2, 2);
        p.mean.copy_from_slice(&targets);
        let e = SetError::measure("truth", &p, &targets, &[1.0, 1.0])?;
        assert_eq!((e.max, e.mean, e.points), (0.0, 0.0, 2));
        assert_eq!(e.per_dim, [0.0, 0.0]);
        assert_eq!((e.coverage, e.coverage_joint), (vec![1.0, 1.0], 1.0));
        Ok(())
    }

    #[test]
    fn gaussian_errors_cover_as_often_as_they_should() -> Result<()> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        // Errors drawn from N(0, σ²) with σ = 0.3: μ ± 1.96 σ holds the truth 95 % of the time,
        // μ ± σ 68.3 %; both outputs at once 0.95² and 0.683².
        let n = 20_000;
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut p = Prediction::zeros(n, 2);
        let mut targets = vec![0.0; 2 * n];
        for (k, t) in targets.iter_mut().enumerate() {
            let z: f64 = StandardNormal.sample(&mut rng);
            p.epistemic_std[k] = 0.3;
            *t = p.mean[k] + 0.3 * z;
        }
        let e = SetError::measure("gaussian", &p, &targets, &[1.959964, 1.0])?;
        // Binomial sampling error: sqrt(p (1 − p) / n) ≤ 0.0035; 4 of them.
        let close = |got: f64, want: f64| (got - want).abs() < 0.014;
        assert!(close(e.coverage[0], 0.95), "{:?}", e.coverage);
        assert!(close(e.coverage[1], 0.6827), "{:?}", e.coverage);
        assert!(
            close(e.coverage_joint, 0.95 * 0.6827),
            "{}",
            e.coverage_joint
        );
        // E|z| σ = σ √(2/π).
        let mad = 0.3 * (2.0 / std::f64::consts::PI).sqrt();
        assert!((e.per_dim[0] - mad).abs() < 0.005, "{:?}", e.per_dim);
        Ok(())
    }

    #[test]
    fn shapes_and_non_finite_errors_are_refused() {
        let p = Prediction::zeros(2, 1);
        assert!(SetError::measure("x", &p, &[0.0], &[1.0]).is_err());
        assert!(SetError::measure("x", &p, &[0.0, 0.0], &[1.0, 1.0]).is_err());
        assert!(SetError::measure("x", &p, &[0.0, f64::NAN], &[1.0]).is_err());
    }
}
