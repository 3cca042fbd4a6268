//! What the timing examples share: a median over repeats, and faer's f32 GEMM rate on a
//! layer's shape, the rate a network's forward pass is judged against (BENCHMARKS.md).

use std::time::Instant;

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

/// The median of `repeats` timings of `f`, in seconds, after one warm-up call.
pub fn median_seconds(repeats: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut times: Vec<f64> = (0..repeats.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// faer's f32 GEMM `m × k · k × n` in GFLOP/s: on one thread, and one product per thread
/// of the rayon pool at once (how the ensemble runs its chunks).
pub fn gemm_gflops(m: usize, k: usize, n: usize, repeats: usize) -> (f64, f64) {
    let threads = rayon::current_num_threads();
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
    // Enough products per timing (about 2 GFLOP) that the clock's resolution does not matter.
    let calls = (2e9 / (2.0 * (m * k * n) as f64)).ceil().max(1.0) as usize;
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
    let flops = 2.0 * (m * k * n * calls) as f64;
    (flops / seq_s / 1e9, flops * threads as f64 / par_s / 1e9)
}
