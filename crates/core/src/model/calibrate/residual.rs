//! Held-out data: the residual of every point at every output dimension, validated.

use super::normal::standardized;
use crate::error::{Error, Result, check_all_finite};
use crate::model::Prediction;

/// One held-out point at one output dimension.
#[derive(Debug, Clone, Copy)]
pub(super) struct Residual {
    /// `y − μ`.
    pub(super) r: f64,
    pub(super) ep: f64,
    pub(super) al: f64,
}

impl Residual {
    pub(super) fn std(&self, alpha: f64) -> f64 {
        (alpha * self.ep).hypot(self.al)
    }

    pub(super) fn z(&self, alpha: f64) -> f64 {
        standardized(self.r, self.std(alpha))
    }
}

/// Validates a prediction against targets and splits it into per-dimension columns.
pub(super) fn columns(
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
    for (what, values) in check_lengths(prediction)? {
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

/// The prediction's three arrays, by name, once each is checked to hold `rows × dim` values.
pub(super) fn check_lengths(prediction: &Prediction) -> Result<[(&'static str, &[f64]); 3]> {
    let len = prediction.rows() * prediction.dim();
    let fields: [(&'static str, &[f64]); 3] = [
        ("prediction mean", &prediction.mean),
        ("prediction epistemic std", &prediction.epistemic_std),
        ("prediction aleatoric std", &prediction.aleatoric_std),
    ];
    for (what, values) in fields {
        if values.len() != len {
            return Err(Error::Dimension {
                what,
                expected: len,
                got: values.len(),
            });
        }
    }
    Ok(fields)
}
