//! Helpers shared by the rfx-core integration tests: known noisy functions to fit, and a
//! fixed-size thread pool for the determinism checks.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

/// The noise std of the noisy sine datasets.
pub const NOISE: f64 = 0.1;

/// `n` points of `sin x + N(0, 0.1²)` with `x` uniform on [−2, 2] (Box–Muller noise).
pub fn noisy_sine(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y = x
        .iter()
        .map(|v| {
            // Box–Muller.
            let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random());
            v.sin() + NOISE * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        })
        .collect();
    (x, y)
}

/// `y = (sin 2x₀ + 0.5 x₁, x₀ x₁)` plus Gaussian noise, inputs uniform in [−2, 2]².
pub fn noisy_sine_2d(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, NOISE).unwrap();
    let x: Vec<f64> = (0..2 * n).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y = x
        .chunks(2)
        .flat_map(|r| {
            [
                (2.0 * r[0]).sin() + 0.5 * r[1] + noise.sample(&mut rng),
                r[0] * r[1] + noise.sample(&mut rng),
            ]
        })
        .collect();
    (x, y)
}

/// Noise-free `y = (a, a² − x₀)` with `a = sin 2x₀ + 0.5 x₁`, `n` inputs uniform in
/// [−2, 2]^d (`x₁` is `x₀` when `d = 1`).
pub fn sine_problem(seed: u64, n: usize, d: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n * d).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y: Vec<f64> = x
        .chunks(d)
        .flat_map(|r| {
            let a = (2.0 * r[0]).sin() + 0.5 * r[1 % d];
            [a, a * a - r[0]]
        })
        .collect();
    (x, y)
}

/// `y = (sin 1.5x₀ · cos x₁ + e, 0.3 x₂ x₀ − e)` with `e` uniform in ±0.05, inputs uniform
/// in [−2, 2]³.
pub fn noisy_sine_3d(seed: u64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
    let y = x
        .chunks(3)
        .flat_map(|r| {
            let e: f64 = rng.random_range(-0.05..0.05);
            [(1.5 * r[0]).sin() * r[1].cos() + e, 0.3 * r[2] * r[0] - e]
        })
        .collect();
    (x, y)
}

/// Runs `f` in a fresh rayon pool of `threads` threads.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Property-test settings of `cases` cases from a fixed seed, so that CI runs the same cases
/// every time (a failure reproduces); `PROPTEST_RNG_SEED=N` explores other ones.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5eed_1700);
    proptest::test_runner::Config {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..proptest::test_runner::Config::default()
    }
}
