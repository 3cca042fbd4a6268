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

mod timing;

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
    let epoch_s = timing::median_seconds(repeats, || {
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
    let forward_s = timing::median_seconds(repeats, || {
        if let Err(e) = model.predict_into(&query, &mut out) {
            predict_error = Some(e);
        }
    });
    if let Some(e) = predict_error {
        return Err(e.into());
    }
    let macs = INPUTS * HIDDEN + 2 * HIDDEN * HIDDEN + HIDDEN * 2 * OUTPUTS;
    let forward_flops = 2.0 * (macs * ROWS * MEMBERS) as f64;

    // One hidden layer on one prediction chunk, and on one training batch.
    let (gemm_seq, gemm_par) = timing::gemm_gflops(256, HIDDEN, HIDDEN, repeats);
    let (batch_gemm_seq, batch_gemm_par) = timing::gemm_gflops(BATCH, HIDDEN, HIDDEN, repeats);
    // A training step: forward, then the gradients of the inputs and of the weights, each
    // a product of the forward's size, for every member on one batch.
    let epoch_flops = 3.0 * 2.0 * (macs * MEMBERS) as f64 * SAMPLES as f64;
    let forward_gflops = forward_flops / forward_s / 1e9;
    println!(
        "{{\"threads\": {threads}, \"repeats\": {repeats}, \"members\": {MEMBERS}, \
         \"hidden\": {HIDDEN}, \"rows\": {ROWS}, \"samples\": {SAMPLES}, \"batch\": {BATCH}, \
         \"forward_s\": {forward_s:.6}, \"forward_gflops\": {forward_gflops:.2}, \
         \"epoch_s\": {epoch_s:.6}, \"gemm_seq_gflops\": {gemm_seq:.2}, \
         \"gemm_parallel_gflops\": {gemm_par:.2}, \
         \"forward_fraction_of_gemm_peak\": {:.3}, \"epoch_gflop\": {:.3}, \
         \"epoch_gflops\": {:.2}, \"batch_gemm_seq_gflops\": {batch_gemm_seq:.2}, \
         \"batch_gemm_parallel_gflops\": {batch_gemm_par:.2}}}",
        forward_gflops / gemm_par,
        epoch_flops / 1e9,
        epoch_flops / epoch_s / 1e9,
    );
    Ok(())
}
