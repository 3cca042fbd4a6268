//! Models calibrated on held-out transitions of a known noisy function: the calibrated 90 %
//! intervals cover 85–95 % of fresh points.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rfx::core::model::calibrate::coverage;
use rfx::core::model::{
    CalibrationConfig, GaussianProcess, GpConfig, Model, SparseGaussianProcess, SparseGpConfig,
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

/// Fits on one set, calibrates on a second, returns (uncalibrated, calibrated) coverage of
/// 90 % intervals on a third.
pub fn held_out_coverage(model: &mut dyn Model) -> (Vec<f64>, Vec<f64>) {
    let (x, y) = noisy(1, 150);
    model.fit(Samples::new(&x, &y, 2, 2).unwrap()).unwrap();
    let (xc, yc) = noisy(2, 400);
    let cal = calibrate(
        &model.predict(&xc).unwrap(),
        &yc,
        &CalibrationConfig::default(),
    )
    .unwrap();
    let (xt, yt) = noisy(3, 2000);
    let mut p: Prediction = model.predict(&xt).unwrap();
    let before = coverage(&p, &yt, 0.9).unwrap();
    cal.apply(&mut p).unwrap();
    let after = coverage(&p, &yt, 0.9).unwrap();
    (before, after)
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
