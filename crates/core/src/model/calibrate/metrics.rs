//! Measuring a predictive on held-out data: the calibration error and the coverage of central
//! intervals, for a [`Calibration`] and for any prediction as it is.

use super::isotonic::IsotonicMap;
use super::normal::scaled;
use super::residual::{Residual, columns};
use super::{Calibration, CalibrationConfig, CalibrationMethod, check_level};
use crate::error::Result;
use crate::model::Prediction;

/// `Σ_p (p − p̂(p))²` for CDF values `pits` (sorted in place).
pub(super) fn pit_error(pits: &mut [f64], levels: &[f64]) -> f64 {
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

impl Calibration {
    pub(super) fn coverage_of(&self, cols: &[Vec<Residual>], level: f64) -> Vec<f64> {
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

    pub(super) fn error_of(&self, cols: &[Vec<Residual>]) -> Vec<f64> {
        cols.iter()
            .enumerate()
            .map(|(j, col)| {
                let mut pits: Vec<f64> = col.iter().map(|x| self.pit(j, x)).collect();
                pit_error(&mut pits, &self.levels)
            })
            .collect()
    }
}

pub(super) fn measure(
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
