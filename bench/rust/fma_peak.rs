//! The cores' f32 peak, measured: fused multiply-adds on independent register-resident
//! chains, in the widest SIMD the CPU has (pulp's run-time dispatch, as rfx's own kernels),
//! on one thread and on every thread of the rayon pool. The roofline's ceiling in
//! BENCHMARKS.md.
//!
//! `cargo run --release --example fma_peak [-- SECONDS_PER_MEASUREMENT]`
//!
//! Prints one JSON object: `lanes` (f32 per vector), `threads`, `one_thread_gflops`,
//! `all_threads_gflops` (each the best of 5 measurements).

use std::time::Instant;

use pulp::{Arch, Simd, WithSimd};
use rayon::prelude::*;

/// Independent accumulator chains: enough to cover the FMA latency of every unit.
const CHAINS: usize = 12;

struct Fmas {
    iterations: usize,
}

impl WithSimd for Fmas {
    type Output = (f32, usize);

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> (f32, usize) {
        let a = simd.splat_f32s(0.999_999);
        let b = simd.splat_f32s(1e-7);
        let mut acc = [simd.splat_f32s(1.0); CHAINS];
        for _ in 0..self.iterations {
            for x in acc.iter_mut() {
                *x = simd.mul_add_f32s(*x, a, b);
            }
        }
        let mut sum = simd.splat_f32s(0.0);
        for x in acc {
            sum = simd.add_f32s(sum, x);
        }
        let lanes = std::mem::size_of::<S::f32s>() / std::mem::size_of::<f32>();
        (simd.reduce_sum_f32s(sum), lanes)
    }
}

/// GFLOP/s of `iterations` rounds on one thread, and the vector width.
fn run(iterations: usize) -> (f64, usize, f32) {
    let start = Instant::now();
    let (checksum, lanes) = Arch::new().dispatch(Fmas { iterations });
    let seconds = start.elapsed().as_secs_f64();
    let flops = 2.0 * (iterations * CHAINS * lanes) as f64;
    (flops / seconds / 1e9, lanes, checksum)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = match std::env::args().nth(1) {
        Some(arg) => arg.parse()?,
        None => 1.0,
    };
    // Iterations for about `seconds` on one thread, from a short calibration run.
    let (rate, lanes, _) = run(1_000_000);
    let flops_per_iteration = 2.0 * (CHAINS * lanes) as f64;
    let iterations = ((seconds * rate * 1e9 / flops_per_iteration) as usize).max(1000);
    let threads = rayon::current_num_threads();
    let mut one = 0.0f64;
    let mut all = 0.0f64;
    let mut checksum = 0.0f32;
    for _ in 0..5 {
        let (g, _, c) = run(iterations);
        one = one.max(g);
        checksum += c;
        let start = Instant::now();
        let sums: Vec<f32> = (0..threads)
            .into_par_iter()
            .map(|_| run(iterations).2)
            .collect();
        let elapsed = start.elapsed().as_secs_f64();
        all = all.max(threads as f64 * iterations as f64 * flops_per_iteration / elapsed / 1e9);
        checksum += sums.iter().sum::<f32>();
    }
    println!(
        "{{\"lanes\": {lanes}, \"threads\": {threads}, \"one_thread_gflops\": {one:.1}, \
         \"all_threads_gflops\": {all:.1}, \"checksum\": {checksum}}}"
    );
    Ok(())
}
