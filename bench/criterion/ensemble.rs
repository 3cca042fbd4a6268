//! The probabilistic ensemble: batched prediction, one training epoch, and the f32 GEMM
//! throughput of faer at the same sizes (to express the forward pass as a fraction of it).
//!
//! `cargo bench --bench ensemble`; `bench/rust/ensemble_timings.rs` prints the same timings as
//! JSON for `bench/ensemble_vs_torch.py`.

#![allow(clippy::expect_used, missing_docs)]

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;
use rfx::core::{Ensemble, EnsembleConfig, Model, Prediction, Samples};

/// Cart-pole sized: 4 inputs (a reduced state and action), 6 outputs.
const INPUTS: usize = 4;
const OUTPUTS: usize = 6;
const MEMBERS: usize = 5;
#[cfg(not(debug_assertions))]
const SIZES: (usize, usize, usize) = (200, 10_000, 2_000);
#[cfg(debug_assertions)]
const SIZES: (usize, usize, usize) = (32, 500, 200);
const HIDDEN: usize = SIZES.0;
const ROWS: usize = SIZES.1;
const SAMPLES: usize = SIZES.2;

fn config(epochs: usize) -> EnsembleConfig {
    EnsembleConfig {
        members: MEMBERS,
        hidden: vec![HIDDEN; 3],
        batch_size: 64,
        epochs,
        bootstrap: rfx::core::model::Bootstrap::None,
        ..EnsembleConfig::default()
    }
}

fn data(rows: usize) -> (Vec<f64>, Vec<f64>) {
    let x: Vec<f64> = (0..rows * INPUTS)
        .map(|i| (i as f64 * 0.618).sin() * 2.0)
        .collect();
    let y: Vec<f64> = x
        .chunks(INPUTS)
        .flat_map(|r| (0..OUTPUTS).map(move |j| (r[j % INPUTS] * (j + 1) as f64).cos()))
        .collect();
    (x, y)
}

/// Multiply–adds of one forward row through one member (the output layer is mean + log-var).
fn flops_per_row() -> f64 {
    let macs = INPUTS * HIDDEN + 2 * HIDDEN * HIDDEN + HIDDEN * 2 * OUTPUTS;
    2.0 * macs as f64
}

fn forward(c: &mut Criterion) {
    let (x, y) = data(SAMPLES);
    let mut model = Ensemble::new(config(1)).expect("config");
    model
        .fit(Samples::new(&x, &y, INPUTS, OUTPUTS).expect("samples"))
        .expect("fit");
    let (query, _) = data(ROWS);
    let mut out = Prediction::default();
    let mut group = c.benchmark_group("ensemble");
    group.throughput(Throughput::Elements(ROWS as u64));
    group.bench_function(format!("forward {MEMBERS}x{HIDDEN}x3 {ROWS} rows"), |b| {
        b.iter(|| model.predict_into(black_box(&query), &mut out))
    });
    group.throughput(Throughput::Elements(SAMPLES as u64));
    group.sample_size(10);
    group.bench_function(format!("epoch {SAMPLES} samples batch 64"), |b| {
        b.iter(|| {
            model
                .fit(Samples::new(&x, &y, INPUTS, OUTPUTS).expect("samples"))
                .map(|r| r.loss)
        })
    });
    group.finish();
    println!(
        "forward: {:.3} GFLOP per call",
        flops_per_row() * (ROWS * MEMBERS) as f64 / 1e9
    );
}

/// f32 GEMM `256 × HIDDEN · HIDDEN × HIDDEN`, the shape of a hidden layer on one prediction
/// chunk: sequential, and one per thread in parallel (the peak the forward pass can reach).
fn gemm(c: &mut Criterion) {
    let (m, k, n) = (256, HIDDEN, HIDDEN);
    let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.1).sin()).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.3).cos()).collect();
    let threads = rayon::current_num_threads();
    let mut dst = vec![vec![0.0f32; m * n]; threads];
    let mut group = c.benchmark_group("gemm f32");
    group.throughput(Throughput::Elements((2 * m * k * n) as u64));
    group.bench_function(format!("{m}x{k}x{n} seq"), |bench| {
        bench.iter(|| {
            matmul(
                MatMut::from_row_major_slice_mut(&mut dst[0], m, n),
                Accum::Replace,
                MatRef::from_row_major_slice(&a, m, k),
                MatRef::from_row_major_slice(&b, k, n),
                1.0f32,
                Par::Seq,
            )
        })
    });
    group.throughput(Throughput::Elements((2 * m * k * n * threads) as u64));
    group.bench_function(format!("{m}x{k}x{n} x{threads} threads"), |bench| {
        bench.iter(|| {
            dst.par_iter_mut().for_each(|d| {
                matmul(
                    MatMut::from_row_major_slice_mut(d, m, n),
                    Accum::Replace,
                    MatRef::from_row_major_slice(&a, m, k),
                    MatRef::from_row_major_slice(&b, k, n),
                    1.0f32,
                    Par::Seq,
                )
            })
        })
    });
    group.finish();
}

criterion_group!(benches, forward, gemm);
criterion_main!(benches);
