//! Exact and sparse GP: fit with fixed hyperparameters, one marginal-likelihood evaluation's
//! worth of optimisation, and batched prediction, on the benchmark problem of BENCHMARKS.md
//! (input dim 4, output dim 3). Sizes shrink under `debug_assertions` so that
//! `cargo test --benches` stays quick.
//!
//! `cargo bench --bench gp`

#![allow(clippy::expect_used, missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx::core::model::{
    GaussianProcess, GpConfig, Model, Samples, SparseGaussianProcess, SparseGpConfig,
};

const SMALL: bool = cfg!(debug_assertions);

fn problem(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n * 4).map(|_| rng.random_range(-1.0..1.0)).collect();
    let y = x
        .chunks(4)
        .flat_map(|r| {
            [
                (2.0 * r[0]).sin() + r[1] * r[2],
                (r[1] * r[3] * 3.0).cos(),
                r[0] * r[0] - r[3] + 0.5 * r[2],
            ]
        })
        .collect();
    (x, y)
}

fn exact(c: &mut Criterion) {
    let n = if SMALL { 100 } else { 1000 };
    let queries = if SMALL { 100 } else { 10_000 };
    let (x, y) = problem(n, 1);
    let data = Samples::new(&x, &y, 4, 3).expect("samples");
    let fixed = GpConfig {
        optimize_every: 0,
        ..Default::default()
    };
    let mut group = c.benchmark_group("gp");
    group.sample_size(10);
    group.bench_function(format!("fit_fixed/n{n}"), |b| {
        b.iter(|| {
            let mut gp = GaussianProcess::new(fixed.clone()).expect("gp");
            gp.fit(data).map(|r| r.loss)
        })
    });
    let mut gp = GaussianProcess::new(GpConfig::default()).expect("gp");
    gp.fit(data).expect("fit");
    let (q, _) = problem(queries, 2);
    group.throughput(Throughput::Elements(queries as u64));
    group.bench_function(format!("predict/n{n}/q{queries}"), |b| {
        b.iter(|| gp.predict(&q).map(|p| p.mean[0]))
    });
    group.finish();
}

fn sparse(c: &mut Criterion) {
    let n = if SMALL { 200 } else { 4000 };
    let m = if SMALL { 50 } else { 300 };
    let queries = if SMALL { 1000 } else { 100_000 };
    let (x, y) = problem(n, 3);
    let mut gp = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: m,
        ..Default::default()
    })
    .expect("sparse gp");
    gp.fit(Samples::new(&x, &y, 4, 3).expect("samples"))
        .expect("fit");
    let (q, _) = problem(queries, 4);
    let mut group = c.benchmark_group("sparse_gp");
    group.sample_size(10);
    group.throughput(Throughput::Elements(queries as u64));
    group.bench_function(format!("predict/m{m}/q{queries}"), |b| {
        b.iter(|| gp.predict(&q).map(|p| p.mean[0]))
    });
    group.finish();
}

criterion_group!(benches, exact, sparse);
criterion_main!(benches);
