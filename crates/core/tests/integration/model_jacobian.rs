//! The built-in models' analytic mean Jacobians match high-accuracy finite differences of their
//! predicted mean, are really used (not the trait's finite-difference default), reject bad
//! queries with typed errors and do not depend on the thread count.

use crate::common::with_threads;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::model::{
    Ensemble, EnsembleConfig, FitReport, GaussianProcess, GpConfig, KernelKind, Model, Prediction,
    Samples, SparseGaussianProcess, SparseGpConfig,
};
use rfx_core::{Error, Result};

const D_IN: usize = 3;
const D_OUT: usize = 2;
/// Input columns span very different ranges, so that the input standardisation matters.
const LOW: [f64; D_IN] = [-2.0, 0.0, -0.1];
const HIGH: [f64; D_IN] = [2.0, 10.0, 0.1];

fn inputs(seed: u64, n: usize) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n * D_IN)
        .map(|i| rng.random_range(LOW[i % D_IN]..HIGH[i % D_IN]))
        .collect()
}

/// Smooth targets with an offset and scales far from 1, plus a little noise.
fn problem(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let x = inputs(seed, n);
    let mut rng = StdRng::seed_from_u64(seed + 100);
    let y = x
        .chunks(D_IN)
        .flat_map(|r| {
            let e: f64 = rng.random_range(-0.02..0.02);
            [
                5.0 + 3.0 * (1.5 * r[0]).sin() * (0.3 * r[1]).cos() + 3.0 * e,
                -100.0 + 40.0 * r[0] * r[2] + 2.0 * r[1] - 50.0 * e,
            ]
        })
        .collect();
    (x, y)
}

fn fitted<M: Model>(mut model: M, n: usize) -> M {
    let (x, y) = problem(1, n);
    model
        .fit(Samples::new(&x, &y, D_IN, D_OUT).unwrap())
        .unwrap();
    model
}

fn gp(kernel: KernelKind) -> GaussianProcess {
    fitted(
        GaussianProcess::new(GpConfig {
            kernel,
            ..Default::default()
        })
        .unwrap(),
        150,
    )
}

fn sparse() -> SparseGaussianProcess {
    fitted(
        SparseGaussianProcess::new(SparseGpConfig {
            inducing_points: 40,
            ..Default::default()
        })
        .unwrap(),
        300,
    )
}

fn ensemble() -> Ensemble {
    fitted(
        Ensemble::new(EnsembleConfig {
            members: 3,
            hidden: vec![16, 16],
            epochs: 10,
            ..Default::default()
        })
        .unwrap(),
        300,
    )
}

/// Fourth-order central differences (error `O(h⁴)`) of the predicted mean, with the step a
/// fraction `rel_step` of each input's range.
fn reference_jacobian(model: &dyn Model, q: &[f64], rel_step: f64) -> Vec<f64> {
    let rows = q.len() / D_IN;
    let mut jac = vec![0.0; rows * D_OUT * D_IN];
    for k in 0..D_IN {
        let h = rel_step * (HIGH[k] - LOW[k]);
        let shifted = |offset: f64| {
            let mut x = q.to_vec();
            for row in x.chunks_mut(D_IN) {
                row[k] += offset;
            }
            let mut p = Prediction::default();
            model.predict_mean_into(&x, &mut p).unwrap();
            p.mean
        };
        let (p2, p1, m1, m2) = (shifted(2.0 * h), shifted(h), shifted(-h), shifted(-2.0 * h));
        for r in 0..rows {
            for j in 0..D_OUT {
                let i = r * D_OUT + j;
                jac[(r * D_OUT + j) * D_IN + k] =
                    (-p2[i] + 8.0 * p1[i] - 8.0 * m1[i] + m2[i]) / (12.0 * h);
            }
        }
    }
    jac
}

fn jacobian(model: &dyn Model, q: &[f64]) -> Vec<f64> {
    let mut out = vec![f64::NAN; 5];
    model.mean_jacobian_into(q, &mut out).unwrap();
    assert_eq!(out.len(), q.len() / D_IN * D_OUT * D_IN);
    out
}

/// The largest error of `got` against `want`, relative to the largest magnitude of each
/// `(output, input)` entry over the rows: the entries are in different units (`σ_y / σ_x`),
/// and individual entries may cross zero.
fn relative_error(got: &[f64], want: &[f64]) -> f64 {
    let mut worst: f64 = 0.0;
    for e in 0..D_OUT * D_IN {
        let entries = || (e..want.len()).step_by(D_OUT * D_IN);
        let scale = entries().map(|i| want[i].abs()).fold(0.0, f64::max);
        assert!(scale > 1e-6, "entry {e} is zero on every row");
        for i in entries() {
            worst = worst.max((got[i] - want[i]).abs() / scale);
        }
    }
    worst
}

/// A model that forwards everything but the Jacobian, so that it gets the trait's default.
struct DefaultJacobian<M>(M);

impl<M: Model> Model for DefaultJacobian<M> {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn input_dim(&self) -> Option<usize> {
        self.0.input_dim()
    }
    fn output_dim(&self) -> Option<usize> {
        self.0.output_dim()
    }
    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport> {
        self.0.fit(data)
    }
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.0.predict_into(inputs, out)
    }
    fn predict_mean_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.0.predict_mean_into(inputs, out)
    }
}

/// Checks `model` against the reference and against the default implementation.
fn check<M: Model + Clone>(model: &M, tolerance: f64, rel_step: f64) {
    let q = inputs(7, 20);
    let analytic = jacobian(model, &q);
    let reference = reference_jacobian(model, &q, rel_step);
    let error = relative_error(&analytic, &reference);
    println!("{}: relative error {error:.2e}", model.name());
    assert!(error < tolerance, "{}: {error:e}", model.name());
    // The override is what runs: the default's differences agree loosely, not bit for bit,
    // and are less accurate (measured: 13× to 3000× the analytic error).
    let default = jacobian(&DefaultJacobian(model.clone()), &q);
    let default_error = relative_error(&default, &reference);
    println!(
        "{}: default's relative error {default_error:.2e}",
        model.name()
    );
    assert_ne!(default, analytic, "{} uses the default", model.name());
    assert!(default_error < 100.0 * tolerance, "{default_error:e}");
    assert!(
        4.0 * error < default_error,
        "{error:e} vs {default_error:e}"
    );
}

#[test]
fn gp_rbf_jacobian_matches_finite_differences() {
    check(&gp(KernelKind::Rbf), 1e-6, 1e-3);
}

#[test]
fn gp_matern_jacobian_matches_finite_differences() {
    check(&gp(KernelKind::Matern52), 1e-6, 1e-3);
}

#[test]
fn sparse_gp_jacobian_matches_finite_differences() {
    check(&sparse(), 1e-6, 1e-3);
}

#[test]
fn ensemble_jacobian_matches_finite_differences() {
    // The f32 forward pass rounds the mean to ~1e-7 relative: a larger step keeps that
    // rounding (divided by the step) well below the tolerance.
    check(&ensemble(), 1e-3, 1e-2);
}

#[test]
fn unfitted_models_and_bad_inputs_are_errors() {
    let unfitted: [Box<dyn Model>; 3] = [
        Box::new(GaussianProcess::new(GpConfig::default()).unwrap()),
        Box::new(SparseGaussianProcess::new(SparseGpConfig::default()).unwrap()),
        Box::new(Ensemble::new(EnsembleConfig::default()).unwrap()),
    ];
    for model in &unfitted {
        let mut out = Vec::new();
        let result = model.mean_jacobian_into(&[0.0; D_IN], &mut out);
        assert!(
            matches!(result, Err(Error::NotFitted { .. })),
            "{}: {result:?}",
            model.name()
        );
    }
    let models: [Box<dyn Model>; 3] = [
        Box::new(gp(KernelKind::Rbf)),
        Box::new(sparse()),
        Box::new(ensemble()),
    ];
    for model in &models {
        let mut out = Vec::new();
        let result = model.mean_jacobian_into(&[0.0; D_IN + 1], &mut out);
        assert!(
            matches!(result, Err(Error::InvalidOption { .. })),
            "{}: {result:?}",
            model.name()
        );
        let result = model.mean_jacobian_into(&[0.0, f64::NAN, 0.0], &mut out);
        assert!(
            matches!(result, Err(Error::NonFinite { index: 1, .. })),
            "{}: {result:?}",
            model.name()
        );
        // An empty batch is a valid, empty Jacobian.
        out.push(1.0);
        model.mean_jacobian_into(&[], &mut out).unwrap();
        assert!(out.is_empty());
    }
}

#[test]
fn jacobians_do_not_depend_on_the_thread_count() {
    // More rows than one prediction chunk, so that several chunks run in parallel.
    let q = inputs(9, 600);
    let models: [Box<dyn Model>; 4] = [
        Box::new(gp(KernelKind::Rbf)),
        Box::new(gp(KernelKind::Matern52)),
        Box::new(sparse()),
        Box::new(ensemble()),
    ];
    for model in &models {
        let run = |threads: usize| {
            let jac = with_threads(threads, || jacobian(model.as_ref(), &q));
            jac.iter().map(|v| v.to_bits()).collect::<Vec<u64>>()
        };
        assert_eq!(run(1), run(2), "{}", model.name());
    }
}
