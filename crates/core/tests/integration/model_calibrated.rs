//! Models calibrated on held-out transitions of a known noisy function: the calibrated 90 %
//! intervals cover 85–95 % of fresh points.

use crate::common::noisy_sine_2d;
use rfx_core::model::calibrate::{calibration_error, coverage};
use rfx_core::model::{
    CalibrationConfig, Ensemble, EnsembleConfig, GaussianProcess, GpConfig, Model,
    SparseGaussianProcess, SparseGpConfig,
};
use rfx_core::{Prediction, Samples, calibrate};

/// Coverage of 90 % intervals and calibration error, uncalibrated and calibrated.
pub struct Outcome {
    before: Vec<f64>,
    after: Vec<f64>,
    error_before: Vec<f64>,
    error_after: Vec<f64>,
}

/// Fits on one set, calibrates on a second, measures on a third.
pub fn held_out(model: &mut dyn Model, train: usize) -> Outcome {
    let (x, y) = noisy_sine_2d(1, train);
    model.fit(Samples::new(&x, &y, 2, 2).unwrap()).unwrap();
    let (xc, yc) = noisy_sine_2d(2, 400);
    let config = CalibrationConfig::default();
    let cal = calibrate(&model.predict(&xc).unwrap(), &yc, &config).unwrap();
    let (xt, yt) = noisy_sine_2d(3, 2000);
    let mut p: Prediction = model.predict(&xt).unwrap();
    let before = coverage(&p, &yt, 0.9).unwrap();
    let error_before = calibration_error(&p, &yt, &config.levels).unwrap();
    cal.apply(&mut p).unwrap();
    let after = coverage(&p, &yt, 0.9).unwrap();
    let error_after = calibration_error(&p, &yt, &config.levels).unwrap();
    Outcome {
        before,
        after,
        error_before,
        error_after,
    }
}

/// (uncalibrated, calibrated) coverage after training on 150 points.
pub fn held_out_coverage(model: &mut dyn Model) -> (Vec<f64>, Vec<f64>) {
    let o = held_out(model, 150);
    (o.before, o.after)
}

#[test]
fn calibrated_gp_intervals_cover_85_to_95_percent() {
    let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
    let (before, after) = held_out_coverage(&mut gp);
    eprintln!("gp coverage of 90 % intervals: before {before:?}, after {after:?}");
    assert!(after.iter().all(|c| (0.85..=0.95).contains(c)), "{after:?}");
}

#[test]
fn calibrated_sparse_gp_intervals_cover_85_to_95_percent() {
    let mut gp = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: 12,
        ..Default::default()
    })
    .unwrap();
    let (before, after) = held_out_coverage(&mut gp);
    eprintln!("sparse gp coverage of 90 % intervals: before {before:?}, after {after:?}");
    assert!(after.iter().all(|c| (0.85..=0.95).contains(c)), "{after:?}");
}

#[test]
fn calibrated_ensemble_intervals_cover_85_to_95_percent_and_beat_uncalibrated() {
    // Uncalibrated, this ensemble over-covers (measured 0.94 and 0.95 at the 90 % level);
    // calibration on held-out points brings both the coverage and the error over all levels
    // closer to nominal on fresh points.
    let mut ensemble = Ensemble::new(EnsembleConfig {
        hidden: vec![32, 32],
        epochs: 150,
        seed: 3,
        ..Default::default()
    })
    .unwrap();
    let o = held_out(&mut ensemble, 400);
    eprintln!(
        "ensemble coverage of 90 % intervals: before {:?}, after {:?}; calibration error before {:?}, after {:?}",
        o.before, o.after, o.error_before, o.error_after
    );
    assert!(
        o.after.iter().all(|c| (0.85..=0.95).contains(c)),
        "{:?}",
        o.after
    );
    for j in 0..2 {
        assert!((o.after[j] - 0.9).abs() < (o.before[j] - 0.9).abs());
        assert!(
            o.error_after[j] < o.error_before[j],
            "dim {j}: {:?} vs {:?}",
            o.error_after,
            o.error_before
        );
    }
}
