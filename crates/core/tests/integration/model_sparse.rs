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
            inducing_tolerance: 0.0,
            ..Default::default()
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
        inducing_tolerance: 0.0,
        ..Default::default()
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
        ..Default::default()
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
    for config in [
        SparseGpConfig {
            inducing_points: 0,
            ..Default::default()
        },
        SparseGpConfig {
            inducing_tolerance: -0.1,
            ..Default::default()
        },
        SparseGpConfig {
            inducing_tolerance: f64::NAN,
            ..Default::default()
        },
        SparseGpConfig {
            inducing_floor: 1.0,
            ..Default::default()
        },
    ] {
        let err = SparseGaussianProcess::new(config.clone()).unwrap_err();
        assert!(
            matches!(err, Error::InvalidOption { .. }),
            "{config:?}: {err}"
        );
    }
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
    // Residuals to 0.1 % of a noise variance that is itself at 1e-8: this test is about the
    // numerics of that regime, so the selection runs nearly to exhaustion.
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        gp: config.clone(),
        inducing_points: 200,
        inducing_tolerance: 1e-3,
        ..Default::default()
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

/// Transitions of the pendulum from states drawn in `theta` × `theta_dot`, random actions.
fn pendulum_region(
    seed: u64,
    n: usize,
    theta: (f64, f64),
    theta_dot: (f64, f64),
) -> (Vec<f64>, Vec<f64>) {
    let truth = rfx_sim::SystemConfig::default_for(rfx_sim::EnvKind::Pendulum);
    let mut rng = StdRng::seed_from_u64(seed);
    let mut x = Vec::with_capacity(4 * n);
    for _ in 0..n {
        let t: f64 = rng.random_range(theta.0..theta.1);
        let w: f64 = rng.random_range(theta_dot.0..theta_dot.1);
        let u: f64 = rng.random_range(-1.0..1.0);
        x.extend([t.cos(), t.sin(), w, u]);
    }
    let y = truth.true_transitions(&x).unwrap();
    (x, y)
}

#[test]
fn the_inducing_set_grows_where_the_exact_gp_is_uncertain() {
    // An explorer's two fits: data near hanging down, then more, half of it in the same
    // region and half swinging, where the first data never went. The exact GP of the first
    // fit is uncertain on the swinging half only, and that is where the adaptive sparse GP's
    // new inducing points go. Every fit optimises its own hyperparameters, as in exploration.
    let (xa, ya) = pendulum_region(0, 300, (-0.6, 0.6), (-1.0, 1.0));
    let (xk, yk) = pendulum_region(1, 150, (-0.6, 0.6), (-1.0, 1.0));
    let (xn, yn) = pendulum_region(2, 150, (1.5, 3.1), (-6.0, 6.0));
    let near = Samples::new(&xa, &ya, 4, 3).unwrap();
    let xb = [xk, xn].concat();
    let x = [xa.clone(), xb.clone()].concat();
    let y = [ya.clone(), yk, yn].concat();
    let mut exact = GaussianProcess::new(GpConfig::default()).unwrap();
    exact.fit(near).unwrap();
    let on_b = exact.predict(&xb).unwrap();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig::default()).unwrap();
    sparse.fit(near).unwrap();
    let before = sparse.inducing_counts();
    let both = Samples::new(&x, &y, 4, 3).unwrap();
    sparse.fit(both).unwrap();
    let after = sparse.inducing_counts();
    eprintln!("inducing points before {before:?}, after {after:?}");
    let mut grown = 0;
    for (j, indices) in sparse.inducing_indices().iter().enumerate() {
        let uncertain = |i: usize| {
            let k = (i - 300) * 3 + j;
            on_b.epistemic_std[k] > 3.0 * on_b.aleatoric_std[k]
        };
        let uncertain_in_b = (300..600).filter(|&i| uncertain(i)).count();
        let in_b: Vec<usize> = indices.iter().copied().filter(|&i| i >= 300).collect();
        let where_uncertain = in_b.iter().filter(|&&i| uncertain(i)).count();
        eprintln!(
            "output {j}: {uncertain_in_b} of 300 new points uncertain under the first exact GP; \
             {where_uncertain} of the {} inducing points among the new data are among them",
            in_b.len()
        );
        if uncertain_in_b < 30 {
            continue;
        }
        // Not every new point is new to the model: half repeat the first region.
        assert!(uncertain_in_b <= 200, "output {j}: {uncertain_in_b}");
        // A simple output may only move its points (the refitted lengthscales cover the
        // first region with fewer); the others grow.
        if after[j] > before[j] {
            grown += 1;
        }
        assert!(!in_b.is_empty(), "output {j}");
        // Half the new data lies where the first GP was uncertain; ≥ 80 % of the points
        // chosen among it do.
        assert!(
            where_uncertain * 5 >= in_b.len() * 4,
            "output {j}: only {where_uncertain} of {} inducing points among the new data \
             lie where the first exact GP was uncertain",
            in_b.len()
        );
    }
    assert!(grown >= 2, "{before:?} → {after:?}");
    // A budget caps the set.
    let cap = before.iter().copied().min().unwrap_or(1).max(1);
    let mut capped = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: cap,
        ..Default::default()
    })
    .unwrap();
    capped.fit(both).unwrap();
    assert!(
        capped.inducing_counts().iter().all(|&m| m <= cap),
        "{:?} > {cap}",
        capped.inducing_counts()
    );
}

#[test]
fn adaptive_predictions_meet_the_exact_gp_where_there_is_data() {
    // The stopping rule (every training residual ≤ 1 % of σ²) is what makes the adaptive GP
    // agree with the exact one on its training region, with far fewer points than data.
    let config = GpConfig::default();
    let (x, y) = pendulum_region(2, 500, (-3.1, 3.1), (-6.0, 6.0));
    let (q, _) = pendulum_region(3, 500, (-3.1, 3.1), (-6.0, 6.0));
    let data = Samples::new(&x, &y, 4, 3).unwrap();
    let mut exact = GaussianProcess::new(config.clone()).unwrap();
    exact.fit(data).unwrap();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        gp: config,
        ..Default::default()
    })
    .unwrap();
    sparse.fit(data).unwrap();
    let e = exact.predict(&q).unwrap();
    let s = sparse.predict(&q).unwrap();
    let ratio = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(a, b)| a / b)
            .fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
                (lo.min(r), hi.max(r))
            })
    };
    let (lo, hi) = ratio(&s.epistemic_std, &e.epistemic_std);
    eprintln!(
        "inducing {:?} of 500; std ratio in [{lo:.3}, {hi:.3}], mean diff {:.2e}",
        sparse.inducing_counts(),
        max_diff(&s.mean, &e.mean)
    );
    assert!(lo > 0.8 && hi < 1.5, "[{lo}, {hi}]");
    assert!(sparse.inducing_counts().iter().all(|&m| m < 250));
}
