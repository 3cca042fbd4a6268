//! Times the probabilistic ensemble and faer's f32 GEMM and prints one JSON object, for
//! `bench/ensemble_vs_torch.py`.
//!
//! `cargo run --release --example ensemble_timings [-- REPEATS]`
//!
//! * `forward_s`: `predict_into` of 5 members `4 → 200 → 200 → 200 → 2·6` on 10,000 rows;
//! * `epoch_s`: one epoch of all 5 members on 2,000 samples, batch 64, AdamW (a `fit` with
//!   `epochs = 1`, which includes standardising the data);
//! * `gemm_*`: f32 GEMM `256 × 200 · 200 × 200` (one hidden layer on one prediction chunk),
//!   sequential and one per thread.
//!
//! Each timing is the median of the repeats, after one warm-up call.

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;
use rfx::core::model::Bootstrap;
use rfx::core::{Ensemble, EnsembleConfig, Model, Prediction, Samples};

const INPUTS: usize = 4;
const OUTPUTS: usize = 6;
const MEMBERS: usize = 5;
const HIDDEN: usize = 200;
const ROWS: usize = 10_000;
const SAMPLES: usize = 2_000;
const BATCH: usize = 64;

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

fn median_seconds(repeats: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repeats: usize = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => 7,
    };
    let threads = rayon::current_num_threads();
    let (x, y) = data(SAMPLES);
    let mut model = Ensemble::new(EnsembleConfig {
        members: MEMBERS,
        hidden: vec![HIDDEN; 3],
        batch_size: BATCH,
        epochs: 1,
        bootstrap: Bootstrap::None,
        ..EnsembleConfig::default()
    })?;
    let samples = Samples::new(&x, &y, INPUTS, OUTPUTS)?;
    let mut fit_error = None;
    let epoch_s = median_seconds(repeats, || {
        if let Err(e) = model.fit(samples) {
            fit_error = Some(e);
        }
    });
    if let Some(e) = fit_error {
        return Err(e.into());
    }

    let (query, _) = data(ROWS);
    let mut out = Prediction::default();
    let mut predict_error = None;
    let forward_s = median_seconds(repeats, || {
        if let Err(e) = model.predict_into(&query, &mut out) {
            predict_error = Some(e);
        }
    });
    if let Some(e) = predict_error {
        return Err(e.into());
    }
    let macs = INPUTS * HIDDEN + 2 * HIDDEN * HIDDEN + HIDDEN * 2 * OUTPUTS;
    let forward_flops = 2.0 * (macs * ROWS * MEMBERS) as f64;

    let (m, k, n) = (256, HIDDEN, HIDDEN);
    let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.1).sin()).collect();
    let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.3).cos()).collect();
    let mut dst = vec![vec![0.0f32; m * n]; threads];
    let gemm = |d: &mut Vec<f32>| {
        matmul(
            MatMut::from_row_major_slice_mut(d, m, n),
            Accum::Replace,
            MatRef::from_row_major_slice(&a, m, k),
            MatRef::from_row_major_slice(&b, k, n),
            1.0f32,
            Par::Seq,
        )
    };
    // Enough products per timing that the clock's resolution does not matter.
    let calls = 200;
    let seq_s = median_seconds(repeats, || {
        for _ in 0..calls {
            gemm(&mut dst[0]);
        }
    });
    let par_s = median_seconds(repeats, || {
        dst.par_iter_mut().for_each(|d| {
            for _ in 0..calls {
                gemm(d);
            }
        })
    });
    let gemm_flops = 2.0 * (m * k * n * calls) as f64;
    let gemm_seq = gemm_flops / seq_s / 1e9;
    let gemm_par = gemm_flops * threads as f64 / par_s / 1e9;
    let forward_gflops = forward_flops / forward_s / 1e9;
    println!(
        "{{\"threads\": {threads}, \"repeats\": {repeats}, \"members\": {MEMBERS}, \
         \"hidden\": {HIDDEN}, \"rows\": {ROWS}, \"samples\": {SAMPLES}, \"batch\": {BATCH}, \
         \"forward_s\": {forward_s:.6}, \"forward_gflops\": {forward_gflops:.2}, \
         \"epoch_s\": {epoch_s:.6}, \"gemm_seq_gflops\": {gemm_seq:.2}, \
         \"gemm_parallel_gflops\": {gemm_par:.2}, \
         \"forward_fraction_of_gemm_peak\": {:.3}}}",
        forward_gflops / gemm_par
    );
    Ok(())
}
