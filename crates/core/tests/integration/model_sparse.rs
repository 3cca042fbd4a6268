//! The sparse GP converges to the exact GP as the inducing set grows, keeps its variance
//! honest away from the inducing points, and is deterministic.

use crate::common::{noisy_sine_3d, with_threads};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::model::{
    GaussianProcess, GpConfig, Model, Samples, SparseGaussianProcess, SparseGpConfig,
};
use rfx_core::{Dataset, Error, System};
use rfx_sim::{Pendulum, PendulumConfig};

fn fixed() -> GpConfig {
    GpConfig {
        optimize_every: 0,
        initial_lengthscale: 1.2,
        noise_variance: 0.01,
        ..Default::default()
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn converges_to_the_exact_gp_as_the_inducing_set_grows() {
    let n = 200;
    let (x, y) = noisy_sine_3d(1, n);
    let data = Samples::new(&x, &y, 3, 2).unwrap();
    let mut exact = GaussianProcess::new(fixed()).unwrap();
    exact.fit(data).unwrap();
    let q = noisy_sine_3d(2, 500).0;
    let e = exact.predict(&q).unwrap();
    let mut errors = Vec::new();
    for m in [10, 40, 100, n] {
        let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
            gp: fixed(),
            inducing_points: m,
        })
        .unwrap();
        sparse.fit(data).unwrap();
        let s = sparse.predict(&q).unwrap();
        errors.push((
            max_diff(&s.mean, &e.mean),
            max_diff(&s.epistemic_std, &e.epistemic_std),
        ));
    }
    for w in errors.windows(2) {
        assert!(
            w[1].0 <= w[0].0 * 1.05 && w[1].1 <= w[0].1 * 1.05,
            "{errors:?}"
        );
    }
    let (mean_err, std_err) = errors[errors.len() - 1];
    assert!(mean_err < 1e-6 && std_err < 1e-6, "M = N: {errors:?}");
    assert!(
        errors[0].0 > 1e-3,
        "10 points should not already be exact: {errors:?}"
    );
}

#[test]
fn variance_is_not_overconfident_and_returns_to_the_prior_far_away() {
    let (x, y) = noisy_sine_3d(3, 400);
    let data = Samples::new(&x, &y, 3, 2).unwrap();
    let mut exact = GaussianProcess::new(fixed()).unwrap();
    exact.fit(data).unwrap();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        gp: fixed(),
        inducing_points: 30,
    })
    .unwrap();
    sparse.fit(data).unwrap();
    let q = noisy_sine_3d(4, 500).0;
    let e = exact.predict(&q).unwrap();
    let s = sparse.predict(&q).unwrap();
    // With 30 inducing points for 400 points, VFE is broadly more uncertain than the exact
    // GP: rarely and only slightly below it, never collapsing to zero between inducing points.
    let mut ratios: Vec<f64> = s
        .epistemic_std
        .iter()
        .zip(&e.epistemic_std)
        .map(|(a, b)| a / b)
        .collect();
    ratios.sort_by(f64::total_cmp);
    let (min, median) = (ratios[0], ratios[ratios.len() / 2]);
    let below = ratios.iter().filter(|r| **r < 1.0).count() as f64 / ratios.len() as f64;
    eprintln!("sparse/exact std ratio: min {min:.3}, median {median:.3}, below 1: {below:.3}");
    assert!(
        min > 0.8 && median > 1.0 && below < 0.2,
        "min {min} median {median} below {below}"
    );
    let far_s = sparse.predict(&[50.0, 50.0, 50.0]).unwrap();
    let far_e = exact.predict(&[50.0, 50.0, 50.0]).unwrap();
    assert!(max_diff(&far_s.epistemic_std, &far_e.epistemic_std) < 1e-9);
    assert_eq!(sparse.inducing_counts(), vec![30, 30]);
}

#[test]
fn hyperparameters_match_the_exact_gp_on_the_same_subset() {
    let (x, y) = noisy_sine_3d(5, 300);
    let data = Samples::new(&x, &y, 3, 2).unwrap();
    let config = GpConfig {
        max_optimization_points: 150,
        ..Default::default()
    };
    let mut exact = GaussianProcess::new(config.clone()).unwrap();
    exact.fit(data).unwrap();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        gp: config,
        inducing_points: 50,
    })
    .unwrap();
    let report = sparse.fit(data).unwrap();
    assert_eq!(exact.hyperparameters(), sparse.hyperparameters());
    assert!(report.iterations > 0 && report.loss.is_finite());
}

#[test]
fn duplicates_and_few_distinct_points_use_fewer_inducing_points() {
    let x: Vec<f64> = (0..60).map(|i| (i % 6) as f64).collect();
    let y: Vec<f64> = x.iter().map(|v| v * 0.5).collect();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: 20,
        ..Default::default()
    })
    .unwrap();
    sparse.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    // At most one inducing point per distinct input; a smooth fit needs fewer.
    let used = sparse.inducing_counts()[0];
    assert!((1..=6).contains(&used), "{used}");
    let p = sparse.predict(&[2.0, 2.5]).unwrap();
    assert!((p.mean[0] - 1.0).abs() < 0.05, "{:?}", p.mean);
}

#[test]
fn predictions_are_bit_identical_whatever_the_thread_count() {
    let (x, y) = noisy_sine_3d(6, 300);
    let q = noisy_sine_3d(7, 2000).0;
    let run = |threads: usize| {
        with_threads(threads, || {
            let mut gp = SparseGaussianProcess::new(SparseGpConfig {
                inducing_points: 60,
                ..Default::default()
            })
            .unwrap();
            gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
            let p = gp.predict(&q).unwrap();
            [p.mean, p.epistemic_std]
                .concat()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn bad_configuration_and_input_are_typed_errors() {
    assert!(matches!(
        SparseGaussianProcess::new(SparseGpConfig {
            inducing_points: 0,
            ..Default::default()
        }),
        Err(Error::InvalidOption { .. })
    ));
    let gp = SparseGaussianProcess::new(SparseGpConfig::default()).unwrap();
    assert!(matches!(gp.predict(&[1.0]), Err(Error::NotFitted { .. })));
}

#[test]
fn near_noise_free_data_matches_the_exact_gp() {
    // A deterministic simulator: the likelihood drives the noise to its lower bound and the
    // signal variance to its upper one, the regime where an ill-conditioned VFE formula loses
    // the variance and the bound (it once reported a loss of −1.5e16 here).
    let mut pendulum = Pendulum::new(PendulumConfig::default()).unwrap();
    let mut rng = StdRng::seed_from_u64(0);
    let mut data = Dataset::new(3, 1).unwrap();
    let mut obs = pendulum.reset(0).unwrap();
    for _ in 0..160 {
        let u: f64 = rng.random_range(-1.0..1.0);
        let next = pendulum.step(&[u]).unwrap();
        data.push(&obs, &[u], &next.observation).unwrap();
        obs = next.observation;
    }
    let data = Samples::from_dataset(&data).unwrap();
    // The near-noise-free regime: a noise floor far below the default's.
    let config = GpConfig {
        noise_bounds: (1e-8, 10.0),
        ..Default::default()
    };
    let mut exact = GaussianProcess::new(config.clone()).unwrap();
    let exact_fit = exact.fit(data).unwrap();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        gp: config.clone(),
        inducing_points: 200,
    })
    .unwrap();
    let sparse_fit = sparse.fit(data).unwrap();
    let floor = config.noise_bounds.0;
    assert!(
        exact
            .hyperparameters()
            .iter()
            .any(|h| h.noise_variance < 10.0 * floor),
        "the data should drive the noise to its bound: {:?}",
        exact.hyperparameters()
    );
    assert!(
        (sparse_fit.loss - exact_fit.loss).abs() < 1e-3 * exact_fit.loss.abs(),
        "VFE bound {} against the exact loss {}",
        sparse_fit.loss,
        exact_fit.loss
    );
    let q: Vec<f64> = (0..500)
        .flat_map(|_| {
            let t: f64 = rng.random_range(-3.1..3.1);
            [
                t.cos(),
                t.sin(),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ]
        })
        .collect();
    let e = exact.predict(&q).unwrap();
    let s = sparse.predict(&q).unwrap();
    for j in 0..3 {
        let col = |v: &[f64]| v.iter().skip(j).step_by(3).copied().collect::<Vec<_>>();
        let (es, ss) = (col(&e.epistemic_std), col(&s.epistemic_std));
        let scale = es.iter().copied().fold(0.0, f64::max);
        assert!(scale > 0.0);
        let worst = max_diff(&es, &ss);
        assert!(
            worst < 0.02 * scale,
            "dim {j}: std differs by {worst} (max std {scale})"
        );
        let mean_scale = col(&e.mean).iter().map(|v| v.abs()).fold(0.0, f64::max);
        let mean_diff = max_diff(&col(&e.mean), &col(&s.mean));
        assert!(
            mean_diff < 0.01 * mean_scale,
            "dim {j}: mean differs by {mean_diff}"
        );
    }
}
