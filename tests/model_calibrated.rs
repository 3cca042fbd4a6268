//! Models calibrated on held-out transitions of a known noisy function: the calibrated 90 %
//! intervals cover 85–95 % of fresh points.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rfx::core::model::calibrate::{calibration_error, coverage};
use rfx::core::model::{
    CalibrationConfig, Ensemble, EnsembleConfig, GaussianProcess, GpConfig, Model,
    SparseGaussianProcess, SparseGpConfig,
};
use rfx::core::{Prediction, Samples, calibrate};

const NOISE: f64 = 0.1;

/// `y = (sin 2x₀ + 0.5 x₁, x₀ x₁)` plus Gaussian noise, inputs uniform in [−2, 2]².
pub fn noisy(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, NOISE).unwrap();
    let x: Vec<f64> = (0..2 * n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y = x
        .chunks(2)
        .flat_map(|r| {
            [
                (2.0 * r[0]).sin() + 0.5 * r[1] + noise.sample(&mut rng),
                r[0] * r[1] + noise.sample(&mut rng),
            ]
        })
        .collect();
    (x, y)
}

/// Coverage of 90 % intervals and calibration error, uncalibrated and calibrated.
pub struct Outcome {
    before: Vec<f64>,
    after: Vec<f64>,
    error_before: Vec<f64>,
    error_after: Vec<f64>,
}

/// Fits on one set, calibrates on a second, measures on a third.
pub fn held_out(model: &mut dyn Model, train: usize) -> Outcome {
    let (x, y) = noisy(1, train);
    model.fit(Samples::new(&x, &y, 2, 2).unwrap()).unwrap();
    let (xc, yc) = noisy(2, 400);
    let config = CalibrationConfig::default();
    let cal = calibrate(&model.predict(&xc).unwrap(), &yc, &config).unwrap();
    let (xt, yt) = noisy(3, 2000);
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
