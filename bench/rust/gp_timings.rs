//! Times the exact and sparse GPs on the benchmark problem of BENCHMARKS.md (input dim 4,
//! output dim 3) and faer's f64 matrix product on this machine, printing one JSON object per
//! line so that `bench/gp_vs_sklearn.py` can compare them with scikit-learn in the same run.
//!
//! ```text
//! cargo run --release --example gp_timings -- [--sizes 500,1000,2000,4000] [--queries 10000]
//!     [--sparse-queries 100000] [--inducing 300] [--repeats 3]
//! ```

use std::time::Instant;

use faer::{Accum, Mat, Par};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx::core::model::{
    GaussianProcess, GpConfig, Model, Samples, SparseGaussianProcess, SparseGpConfig,
};

/// The benchmark function: smooth, coupled, with noise 0.01.
fn problem(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n * 4).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut y = Vec::with_capacity(n * 3);
    for r in x.chunks(4) {
        let e: [f64; 3] = [
            rng.random_range(-0.01..0.01),
            rng.random_range(-0.01..0.01),
            rng.random_range(-0.01..0.01),
        ];
        y.push((2.0 * r[0]).sin() + r[1] * r[2] + e[0]);
        y.push((r[1] * r[3] * 3.0).cos() + e[1]);
        y.push(r[0] * r[0] - r[3] + 0.5 * r[2] + e[2]);
    }
    (x, y)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        last = Some(f());
        times.push(t.elapsed().as_secs_f64());
    }
    (median(times), last.unwrap_or_else(|| unreachable!()))
}

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn gemm_gflops(n: usize, par: Par, repeats: usize) -> f64 {
    let a = Mat::<f64>::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 * 0.1);
    let b = Mat::<f64>::from_fn(n, n, |i, j| ((i * 5 + j) % 13) as f64 * 0.1);
    let mut c = Mat::<f64>::zeros(n, n);
    let (t, _) = time(repeats, || {
        faer::linalg::matmul::matmul(c.as_mut(), Accum::Replace, a.as_ref(), b.as_ref(), 1.0, par)
    });
    2.0 * (n as f64).powi(3) / t / 1e9
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let sizes: String = arg(&args, "--sizes", "500,1000,2000,4000".to_string());
    let queries: usize = arg(&args, "--queries", 10_000);
    let sparse_queries: usize = arg(&args, "--sparse-queries", 100_000);
    let inducing: usize = arg(&args, "--inducing", 300);
    let repeats: usize = arg(&args, "--repeats", 3);
    let threads = rayon::current_num_threads();

    let peak1 = gemm_gflops(2048, Par::Seq, repeats);
    let peak = gemm_gflops(2048, Par::rayon(threads), repeats);
    println!(
        "{{\"kind\":\"gemm_f64\",\"n\":2048,\"threads\":{threads},\"gflops\":{peak:.2},\"gflops_1_thread\":{peak1:.2}}}"
    );

    let (q, _) = problem(queries, 99);
    for n in sizes
        .split(',')
        .filter_map(|s| s.trim().parse::<usize>().ok())
    {
        let (x, y) = problem(n, n as u64);
        let data = Samples::new(&x, &y, 4, 3)?;
        let fixed = GpConfig {
            optimize_every: 0,
            ..Default::default()
        };
        let (fit_fixed, _) = time(repeats, || {
            let mut gp = GaussianProcess::new(fixed.clone())?;
            gp.fit(data)
        });
        // One L-BFGS run per output on every point, as scikit-learn's default
        // (`n_restarts_optimizer = 0`) does; rfx's default adds restarts.
        let full = GpConfig {
            max_optimization_points: n,
            restarts: 0,
            ..Default::default()
        };
        let opt_repeats = if n > 2000 { 1 } else { repeats };
        let (fit_opt, gp) = time(opt_repeats, || -> Result<_, rfx::core::Error> {
            let mut gp = GaussianProcess::new(full.clone())?;
            let report = gp.fit(data)?;
            Ok((gp, report))
        });
        let (gp, report) = gp?;
        let (predict, p) = time(repeats, || gp.predict(&q));
        p?;
        // Variance: one n × n triangular solve per output against all queries.
        let flops = 3.0 * (n as f64).powi(2) * queries as f64;
        println!(
            "{{\"kind\":\"gp\",\"n\":{n},\"outputs\":3,\"fit_fixed_s\":{fit_fixed:.5},\"fit_optimized_s\":{fit_opt:.5},\"optimizer_iterations\":{},\"predict_s\":{predict:.5},\"queries\":{queries},\"variance_gflops\":{:.2},\"fraction_of_gemm\":{:.3}}}",
            report.iterations,
            flops / predict / 1e9,
            flops / predict / 1e9 / peak
        );
    }

    let (x, y) = problem(4000, 7);
    let data = Samples::new(&x, &y, 4, 3)?;
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: inducing,
        ..Default::default()
    })?;
    let (fit_s, _) = time(1, || sparse.fit(data));
    let (sq, _) = problem(sparse_queries, 98);
    let (predict, p) = time(repeats, || sparse.predict(&sq));
    p?;
    println!(
        "{{\"kind\":\"sparse_gp\",\"n\":4000,\"inducing\":{inducing},\"outputs\":3,\"fit_s\":{fit_s:.5},\"predict_s\":{predict:.5},\"queries\":{sparse_queries}}}"
    );
    Ok(())
}
