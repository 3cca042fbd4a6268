//! Method `gp-beta`: a supplied `α` (a GP's theoretical `β`), measured.

use super::metrics::measure;
use super::residual::columns;
use super::{Calibration, CalibrationConfig, CalibrationMethod, MIN_ROWS};
use crate::error::{Error, Result, check_all_finite};
use crate::model::Prediction;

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
