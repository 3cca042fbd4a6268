//! Steps per second of the built-in systems, single-threaded and batched.
//!
//! `cargo bench --bench sim_step`

#![allow(clippy::expect_used, missing_docs)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rfx::core::{Batch, System};
use rfx::sim::{CartPole, CartPoleConfig, Pendulum, PendulumConfig};

fn single(c: &mut Criterion) {
    let mut group = c.benchmark_group("single");
    group.throughput(Throughput::Elements(1));
    let mut pendulum = Pendulum::new(PendulumConfig::default()).expect("pendulum");
    let _ = pendulum.reset(0);
    let mut t = 0u64;
    group.bench_function("pendulum", |b| {
        b.iter(|| {
            t += 1;
            let a = if (t / 20).is_multiple_of(2) {
                0.7
            } else {
                -0.7
            };
            pendulum.step(&[a]).map(|s| s.observation[2])
        })
    });
    let mut cartpole = CartPole::new(CartPoleConfig::swing_up()).expect("cartpole");
    let _ = cartpole.reset(0);
    group.bench_function("cartpole", |b| {
        b.iter(|| {
            t += 1;
            let a = if (t / 20).is_multiple_of(2) {
                0.7
            } else {
                -0.7
            };
            cartpole.step(&[a]).map(|s| s.observation[0])
        })
    });
    group.finish();
}

fn batched(c: &mut Criterion) {
    const WORLDS: usize = 256;
    let mut group = c.benchmark_group("batch256");
    group.throughput(Throughput::Elements(WORLDS as u64));
    let max_threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    for threads in [1, max_threads] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        let systems: Vec<Pendulum> = (0..WORLDS)
            .map(|_| Pendulum::new(PendulumConfig::default()).expect("pendulum"))
            .collect();
        let mut batch = Batch::new(systems).expect("batch");
        let seeds: Vec<u64> = (0..WORLDS as u64).collect();
        let _ = batch.reset(&seeds);
        let actions: Vec<f64> = (0..WORLDS)
            .map(|i| (i as f64 / WORLDS as f64) * 2.0 - 1.0)
            .collect();
        group.bench_function(format!("pendulum/threads={threads}"), |b| {
            b.iter(|| pool.install(|| batch.step(&actions).map(|s| s.observations[0])))
        });
    }
    group.finish();
}

criterion_group!(benches, single, batched);
criterion_main!(benches);
