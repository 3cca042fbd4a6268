//! The exact GP against closed forms, its invariants, hyperparameter recovery, incremental
//! updates and bad input.

use crate::common::{sine_problem, with_threads};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rfx_core::Error;
use rfx_core::model::{
    GaussianProcess, GpConfig, Hyperparameters, Kernel, KernelKind, Model, Samples,
};

/// Dense Cholesky, written independently of the library (row-major, lower).
fn cholesky(a: &[f64], n: usize) -> Vec<f64> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                l[i * n + i] = (a[i * n + i] - s).sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    l
}

/// Solves `A x = b` with `A = L Lᵀ`.
fn chol_solve(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut z = b.to_vec();
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * z[k]).sum();
        z[i] = (z[i] - s) / l[i * n + i];
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * z[k]).sum();
        z[i] = (z[i] - s) / l[i * n + i];
    }
    z
}

fn kernel_value(kind: KernelKind, ls: &[f64], var: f64, a: &[f64], b: &[f64]) -> f64 {
    let r2: f64 = a
        .iter()
        .zip(b)
        .zip(ls)
        .map(|((x, y), l)| ((x - y) / l).powi(2))
        .sum();
    match kind {
        KernelKind::Rbf => var * (-0.5 * r2).exp(),
        KernelKind::Matern52 => {
            let r = r2.sqrt();
            var * (1.0 + 5f64.sqrt() * r + 5.0 * r2 / 3.0) * (-(5f64.sqrt()) * r).exp()
        }
    }
}

fn standardize(values: &[f64], dim: usize) -> (Vec<f64>, Vec<f64>) {
    let n = (values.len() / dim) as f64;
    let mut mean = vec![0.0; dim];
    let mut std = vec![0.0; dim];
    for row in values.chunks(dim) {
        for j in 0..dim {
            mean[j] += row[j] / n;
        }
    }
    for row in values.chunks(dim) {
        for j in 0..dim {
            std[j] += (row[j] - mean[j]).powi(2) / n;
        }
    }
    (mean, std.iter().map(|v| v.sqrt()).collect())
}

fn fixed_config(kind: KernelKind) -> GpConfig {
    GpConfig {
        kernel: kind,
        optimize_every: 0,
        initial_lengthscale: 0.8,
        initial_variance: 1.5,
        noise_variance: 0.04,
        ..Default::default()
    }
}

#[test]
fn posterior_matches_the_closed_form() {
    // Two inputs, one output, five points; the closed form is evaluated in normalised units
    // with this file's own linear algebra and mapped back.
    let x = [0.1, 0.5, -0.8, 1.2, 0.7, -0.3, 1.5, 0.9, -1.1, -0.4];
    let y = [0.3, -0.2, 1.1, 0.4, -0.9];
    let queries = [0.0, 0.0, 1.0, -1.0, 3.0, 2.0];
    for kind in [KernelKind::Rbf, KernelKind::Matern52] {
        let mut gp = GaussianProcess::new(fixed_config(kind)).unwrap();
        gp.fit(Samples::new(&x, &y, 2, 1).unwrap()).unwrap();
        let p = gp.predict(&queries).unwrap();

        let (xm, xs) = standardize(&x, 2);
        let (ym, ys) = standardize(&y, 1);
        let xn: Vec<f64> = x
            .iter()
            .enumerate()
            .map(|(i, v)| (v - xm[i % 2]) / xs[i % 2])
            .collect();
        let yn: Vec<f64> = y.iter().map(|v| (v - ym[0]) / ys[0]).collect();
        let ls = [0.8, 0.8];
        let n = 5;
        let mut k = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                k[i * n + j] =
                    kernel_value(kind, &ls, 1.5, &xn[i * 2..i * 2 + 2], &xn[j * 2..j * 2 + 2]);
            }
            k[i * n + i] += 0.04;
        }
        let l = cholesky(&k, n);
        let alpha = chol_solve(&l, n, &yn);
        for q in 0..3 {
            let qn = [
                (queries[2 * q] - xm[0]) / xs[0],
                (queries[2 * q + 1] - xm[1]) / xs[1],
            ];
            let ks: Vec<f64> = (0..n)
                .map(|i| kernel_value(kind, &ls, 1.5, &xn[i * 2..i * 2 + 2], &qn))
                .collect();
            let mean: f64 = ks.iter().zip(&alpha).map(|(a, b)| a * b).sum();
            let v = chol_solve(&l, n, &ks);
            let var = 1.5 - ks.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
            let want_mean = mean * ys[0] + ym[0];
            let want_std = var.sqrt() * ys[0];
            assert!(
                (p.mean[q] - want_mean).abs() < 1e-9,
                "{kind} q{q}: {} vs {want_mean}",
                p.mean[q]
            );
            assert!(
                (p.epistemic_std[q] - want_std).abs() < 1e-9,
                "{kind} q{q}: {} vs {want_std}",
                p.epistemic_std[q]
            );
            assert!((p.aleatoric_std[q] - 0.2 * ys[0]).abs() < 1e-12);
        }
    }
}

#[test]
fn posterior_variance_never_exceeds_the_prior_and_returns_to_it_far_away() {
    for seed in 0..6 {
        let (x, y) = sine_problem(seed, 40, 3);
        let mut gp = GaussianProcess::new(GpConfig {
            optimize_every: seed as usize % 2,
            ..fixed_config(KernelKind::Rbf)
        })
        .unwrap();
        gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
        let mut rng = StdRng::seed_from_u64(100 + seed);
        let q: Vec<f64> = (0..300 * 3).map(|_| rng.random_range(-3.0..3.0)).collect();
        let p = gp.predict(&q).unwrap();
        let far = gp.predict(&[1e3, -1e3, 1e3]).unwrap();
        for j in 0..2 {
            // The prior std in target units is the largest posterior std.
            let prior = far.epistemic_std[j];
            let h = &gp.hyperparameters()[j];
            let (_, ys) = standardize(&y, 2);
            assert!((prior - h.kernel.variance.sqrt() * ys[j]).abs() < 1e-9 * prior);
            for i in 0..300 {
                assert!(
                    p.epistemic_std[i * 2 + j] <= prior * (1.0 + 1e-12),
                    "seed {seed}"
                );
            }
        }
    }
}

#[test]
fn hyperparameter_fit_recovers_lengthscales_of_a_gp_prior_sample() {
    // f ~ GP(0, k) with ℓ = (0.4, 1.5), σ_f² = 1, plus noise 0.05² on 300 points of [−√3, √3]².
    let truth = [0.4, 1.5];
    let n = 300;
    let mut rng = StdRng::seed_from_u64(11);
    let b = 3f64.sqrt();
    let x: Vec<f64> = (0..2 * n).map(|_| rng.random_range(-b..b)).collect();
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            k[i * n + j] = kernel_value(
                KernelKind::Rbf,
                &truth,
                1.0,
                &x[2 * i..2 * i + 2],
                &x[2 * j..2 * j + 2],
            );
        }
        k[i * n + i] += 1e-8;
    }
    let l = cholesky(&k, n);
    let z: Vec<f64> = (0..n).map(|_| StandardNormal.sample(&mut rng)).collect();
    let y: Vec<f64> = (0..n)
        .map(|i| {
            (0..=i).map(|k| l[i * n + k] * z[k]).sum::<f64>()
                + 0.05 * Distribution::<f64>::sample(&StandardNormal, &mut rng)
        })
        .collect();
    let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
    let report = gp.fit(Samples::new(&x, &y, 2, 1).unwrap()).unwrap();
    let got = gp.input_lengthscales(0).unwrap();
    for (g, t) in got.iter().zip(truth) {
        assert!(
            (g / t - 1.0).abs() < 0.25,
            "lengthscales {got:?} vs {truth:?}"
        );
    }
    assert!(report.iterations > 0 && report.loss.is_finite());
}

#[test]
fn an_extended_factor_equals_a_full_refactorisation() {
    let (x, y) = sine_problem(3, 150, 3);
    for kind in [KernelKind::Rbf, KernelKind::Matern52] {
        let mut gp = GaussianProcess::new(GpConfig {
            optimize_every: 0,
            ..GpConfig {
                kernel: kind,
                ..Default::default()
            }
        })
        .unwrap();
        gp.fit(Samples::new(&x[..100 * 3], &y[..100 * 2], 3, 2).unwrap())
            .unwrap();
        let report = gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
        assert!(report.incremental);
        assert_eq!(gp.len(), 150);
        let mut full = gp.clone();
        full.refactor().unwrap();
        let q: Vec<f64> = sine_problem(9, 200, 3).0;
        let a = gp.predict(&q).unwrap();
        let b = full.predict(&q).unwrap();
        for i in 0..a.mean.len() {
            assert!((a.mean[i] - b.mean[i]).abs() < 1e-8, "{kind} mean {i}");
            assert!(
                (a.epistemic_std[i] - b.epistemic_std[i]).abs() < 1e-8,
                "{kind} std {i}"
            );
        }
        let nl_a = gp.negative_log_marginal_likelihood();
        let nl_b = full.negative_log_marginal_likelihood();
        for (p, q) in nl_a.iter().zip(&nl_b) {
            assert!((p - q).abs() < 1e-8 * p.abs().max(1.0));
        }
    }
}

#[test]
fn hyperparameters_are_re_optimised_on_schedule_and_warm_started() {
    let (x, y) = sine_problem(4, 120, 3);
    // One start only: the warm start's saving is what is measured.
    let mut gp = GaussianProcess::new(GpConfig {
        optimize_every: 2,
        restarts: 0,
        ..Default::default()
    })
    .unwrap();
    let r1 = gp
        .fit(Samples::new(&x[..60 * 3], &y[..60 * 2], 3, 2).unwrap())
        .unwrap();
    assert!(!r1.incremental && r1.iterations > 0);
    let r2 = gp
        .fit(Samples::new(&x[..90 * 3], &y[..90 * 2], 3, 2).unwrap())
        .unwrap();
    assert!(r2.incremental);
    let r3 = gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
    assert!(!r3.incremental);
    // Starting from the optimum of similar data takes fewer iterations than from scratch.
    let mut cold = GaussianProcess::new(GpConfig {
        restarts: 0,
        ..Default::default()
    })
    .unwrap();
    let rc = cold.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
    assert!(
        r3.iterations <= rc.iterations,
        "warm {} cold {}",
        r3.iterations,
        rc.iterations
    );
}

#[test]
fn optimisation_stops_once_the_data_passes_optimize_until() {
    let (x, y) = sine_problem(5, 120, 3);
    let mut gp = GaussianProcess::new(GpConfig {
        optimize_until: 70,
        ..Default::default()
    })
    .unwrap();
    let fit = |gp: &mut GaussianProcess, n: usize| {
        gp.fit(Samples::new(&x[..n * 3], &y[..n * 2], 3, 2).unwrap())
            .unwrap()
    };
    let r1 = fit(&mut gp, 60);
    assert!(r1.iterations > 0 && !r1.incremental);
    let settled = gp.hyperparameters().to_vec();
    let std_before = gp.predict(&[0.1, -0.4, 2.5]).unwrap().epistemic_std;
    // Past 70 points the hyperparameters are kept and the factor extended, so σ can only fall.
    let r2 = fit(&mut gp, 90);
    assert!(r2.incremental && r2.iterations == 0);
    let r3 = fit(&mut gp, 120);
    assert!(r3.incremental && r3.iterations == 0);
    assert_eq!(gp.hyperparameters(), &settled[..]);
    let std_after = gp.predict(&[0.1, -0.4, 2.5]).unwrap().epistemic_std;
    for (a, b) in std_after.iter().zip(&std_before) {
        assert!(a <= b, "σ rose from {b} to {a} with kept hyperparameters");
    }
    // A fresh GP's first fit optimises whatever the data's size.
    let mut big = GaussianProcess::new(GpConfig {
        optimize_until: 70,
        ..Default::default()
    })
    .unwrap();
    assert!(fit(&mut big, 120).iterations > 0);
}

#[test]
fn restarts_escape_a_warm_start_stuck_at_a_tiny_lengthscale() {
    let x: Vec<f64> = (0..40).map(|i| -3.0 + 6.0 * i as f64 / 39.0).collect();
    let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
    let stuck = Hyperparameters {
        kernel: Kernel::new(KernelKind::Rbf, vec![0.011], 1.0).unwrap(),
        noise_variance: 1e-2,
    };
    let fit = |restarts: usize| {
        let mut gp = GaussianProcess::new(GpConfig {
            restarts,
            ..Default::default()
        })
        .unwrap();
        gp.set_hyperparameters(vec![stuck.clone()]).unwrap();
        gp.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
        let nlml = gp.negative_log_marginal_likelihood()[0];
        (nlml, gp.hyperparameters()[0].kernel.lengthscales[0])
    };
    let (nlml_warm, l_warm) = fit(0);
    let (nlml_restarts, l_restarts) = fit(2);
    assert!(
        l_warm < 0.1,
        "the warm start alone left the flat region: ℓ = {l_warm}"
    );
    assert!(
        nlml_restarts < nlml_warm - 1.0 && l_restarts > 0.3,
        "restarts: nlml {nlml_restarts} (ℓ {l_restarts}) against the warm start's {nlml_warm} (ℓ {l_warm})"
    );
}

#[test]
fn predictions_are_bit_identical_whatever_the_thread_count() {
    let (x, y) = sine_problem(5, 300, 3);
    let q = sine_problem(6, 1000, 3).0;
    let run = |threads: usize| {
        with_threads(threads, || {
            let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
            gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
            let p = gp.predict(&q).unwrap();
            [p.mean, p.epistemic_std, p.aleatoric_std]
                .concat()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn theoretical_beta_grows_with_data() {
    let (x, y) = sine_problem(7, 200, 3);
    let mut gp = GaussianProcess::new(fixed_config(KernelKind::Rbf)).unwrap();
    gp.fit(Samples::new(&x[..50 * 3], &y[..50 * 2], 3, 2).unwrap())
        .unwrap();
    let small = gp.beta(0.05, 1.0).unwrap();
    gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
    let large = gp.beta(0.05, 1.0).unwrap();
    for (s, l) in small.iter().zip(&large) {
        assert!(s.is_finite() && *s > 1.0 && l > s, "{small:?} {large:?}");
    }
    assert!(gp.beta(0.0, 1.0).is_err() && gp.beta(0.1, -1.0).is_err());
}

#[test]
fn bad_input_gives_typed_errors() {
    assert!(matches!(
        Samples::new(&[], &[], 2, 1),
        Err(Error::EmptyData { .. })
    ));
    assert!(matches!(
        Samples::new(&[1.0, f64::NAN], &[1.0], 2, 1),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        Samples::new(&[1.0, 2.0], &[1.0, f64::INFINITY], 1, 1),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        Samples::new(&[1.0, 2.0, 3.0], &[1.0], 2, 1),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        Samples::new(&[1.0, 2.0], &[1.0], 2, 2),
        Err(Error::Dimension { .. })
    ));
    let gp = GaussianProcess::new(GpConfig::default()).unwrap();
    assert!(matches!(gp.predict(&[0.0]), Err(Error::NotFitted { .. })));
    for bad in [
        GpConfig {
            initial_lengthscale: -1.0,
            ..Default::default()
        },
        GpConfig {
            noise_variance: 0.0,
            ..Default::default()
        },
        GpConfig {
            lengthscale_bounds: (1.0, 0.1),
            ..Default::default()
        },
        GpConfig {
            max_optimization_points: 1,
            ..Default::default()
        },
        GpConfig {
            max_jitter: f64::NAN,
            ..Default::default()
        },
        GpConfig {
            restarts: 11,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            GaussianProcess::new(bad),
            Err(Error::InvalidOption { .. })
        ));
    }
    let (x, y) = sine_problem(8, 20, 3);
    let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
    gp.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
    assert!(matches!(
        gp.predict(&[0.0, 1.0]),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        gp.predict(&[0.0, 1.0, f64::NAN]),
        Err(Error::NonFinite { .. })
    ));
    assert!(
        gp.set_hyperparameters(vec![Hyperparameters {
            kernel: Kernel {
                kind: KernelKind::Rbf,
                lengthscales: vec![0.0],
                variance: 1.0
            },
            noise_variance: 0.1
        }])
        .is_err()
    );
}

#[test]
fn duplicated_points_and_constant_inputs_are_handled() {
    // Every point duplicated with a conflicting target; one input column constant.
    let mut x = Vec::new();
    let mut y = Vec::new();
    for i in 0..30 {
        let v = i as f64 / 10.0;
        for s in [1.0, -1.0] {
            x.extend([v, 7.0]);
            y.push(v.sin() + 0.05 * s);
        }
    }
    let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
    gp.fit(Samples::new(&x, &y, 2, 1).unwrap()).unwrap();
    let p = gp.predict(&[1.05, 7.0, 1.05, 9.0]).unwrap();
    assert!(p.mean.iter().chain(&p.epistemic_std).all(|v| v.is_finite()));
    assert!((p.mean[0] - 1.05f64.sin()).abs() < 0.05);
    // The noise the duplicates reveal is learned: about 0.05.
    assert!(
        (p.aleatoric_std[0] - 0.05).abs() < 0.02,
        "{}",
        p.aleatoric_std[0]
    );
}

#[test]
fn a_kernel_matrix_singular_beyond_the_jitter_limit_is_an_error() {
    // A huge lengthscale with almost no noise makes K numerically rank-deficient.
    let x: Vec<f64> = (0..200).map(|i| i as f64 / 200.0).collect();
    let y: Vec<f64> = x.iter().map(|v| v * 2.0).collect();
    let config = GpConfig {
        optimize_every: 0,
        learn_noise: false,
        initial_lengthscale: 500.0,
        noise_variance: 1e-15,
        noise_bounds: (1e-15, 1.0),
        ..Default::default()
    };
    let mut strict = GaussianProcess::new(GpConfig {
        max_jitter: 0.0,
        ..config.clone()
    })
    .unwrap();
    let err = strict.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap_err();
    assert!(matches!(err, Error::NotPositiveDefinite { .. }), "{err}");
    let mut lenient = GaussianProcess::new(config).unwrap();
    let report = lenient.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    assert!(report.jitter > 0.0);
    assert!(lenient.predict(&[0.5]).unwrap().mean[0].is_finite());
}

#[test]
fn mean_only_prediction_is_the_full_predictions_mean_bit_for_bit() {
    use rfx_core::model::{Prediction, SparseGaussianProcess, SparseGpConfig};
    let mut rng = StdRng::seed_from_u64(9);
    let x: Vec<f64> = (0..600).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y: Vec<f64> = x
        .chunks(2)
        .flat_map(|r| [r[0].sin() * r[1], r[1].cos()])
        .collect();
    let data = Samples::new(&x, &y, 2, 2).unwrap();
    let query: Vec<f64> = (0..1200).map(|i| (i as f64 * 0.13).sin() * 2.5).collect();
    let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
    gp.fit(data).unwrap();
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: 50,
        ..Default::default()
    })
    .unwrap();
    sparse.fit(data).unwrap();
    for model in [&gp as &dyn Model, &sparse] {
        let full = model.predict(&query).unwrap();
        let mut mean = Prediction::default();
        model.predict_mean_into(&query, &mut mean).unwrap();
        assert_eq!(full.mean, mean.mean, "{}", model.name());
    }
}
