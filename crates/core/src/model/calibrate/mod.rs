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

mod gp_beta;
mod isotonic;
mod metrics;
mod normal;
mod residual;
mod scale;
#[cfg(test)]
mod tests;

use serde::{Deserialize, Serialize};

use self::isotonic::fit_isotonic;
use self::metrics::measure;
use self::normal::scaled;
use self::residual::{Residual, columns};
use self::scale::fit_scale;
use super::Prediction;
use crate::error::{Error, Result, check_all_finite};

pub use self::gp_beta::calibrate_with_alpha;
pub use self::isotonic::IsotonicMap;
pub use self::metrics::{calibration_error, coverage};
pub use self::normal::{normal_cdf, normal_quantile};

/// Fewest held-out rows [`calibrate`] accepts. Two is only what keeps the error defined;
/// a useful calibration wants hundreds.
pub const MIN_ROWS: usize = 2;

// ---------------------------------------------------------------------------------------------
// Options.

crate::name_enum! {
    /// How [`calibrate`] chooses the epistemic scale `α`; see the [module docs](self).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
    pub enum CalibrationMethod as "calibration method" {
        /// Per-dimension `α` minimising the calibration error.
        #[default]
        Scale => "scale",
        /// Kuleshov's isotonic recalibration, with an equivalent `α` for the explorer.
        Isotonic => "isotonic",
        /// `α` supplied from outside (a GP's theoretical `β`); only measured.
        GpBeta => "gp-beta",
        /// `α = 1`; only measured.
        None => "none",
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
                "levels",
                "[]",
                "at least one level in (0, 1)",
            ));
        }
        if let Some(&p) = self.levels.iter().find(|p| !in_unit_interval(**p)) {
            return Err(Error::invalid("levels", p, "every level in (0, 1)"));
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
        residual::check_lengths(prediction)?;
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
            let (alpha, at_bound, maps) = fit_isotonic(&cols, config.coverage_level, lo, hi);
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
