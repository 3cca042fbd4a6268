//! Same seed, same observations, bit for bit; different seeds differ; the batch API gives the
//! same numbers whatever the thread count.

use crate::common::with_threads;
use rfx_core::{Batch, System};
use rfx_sim::{
    CartPole, CartPoleConfig, CartPoleStart, Multiplier, ObservationNoise, Pendulum,
    PendulumConfig, PendulumStart, Randomization,
};

fn noisy_random_pendulum() -> Pendulum {
    Pendulum::new(PendulumConfig {
        start: PendulumStart::Random,
        noise: Some(ObservationNoise::new(vec![0.01, 0.01, 0.1], 0.5)),
        randomization: Randomization {
            mass: Some(Multiplier::new(0.5, 2.0)),
            length: Some(Multiplier::new(0.8, 1.2)),
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap()
}

fn trace(sys: &mut dyn System, seed: u64, steps: usize) -> Vec<u64> {
    let mut out: Vec<u64> = sys
        .reset(seed)
        .unwrap()
        .iter()
        .map(|x| x.to_bits())
        .collect();
    for t in 0..steps {
        let a = ((t as f64) * 0.7).sin();
        match sys.step(&[a]) {
            Ok(step) => out.extend(step.observation.iter().map(|x| x.to_bits())),
            Err(_) => break,
        }
    }
    out
}

#[test]
fn same_seed_same_bits() {
    let a = trace(&mut noisy_random_pendulum(), 42, 300);
    let b = trace(&mut noisy_random_pendulum(), 42, 300);
    assert_eq!(a, b);
    // The same object, reset again, repeats itself too.
    let mut sim = noisy_random_pendulum();
    let first = trace(&mut sim, 42, 300);
    trace(&mut sim, 7, 50);
    assert_eq!(first, trace(&mut sim, 42, 300));

    let cart = || {
        CartPole::new(CartPoleConfig {
            noise: Some(ObservationNoise::new(vec![0.01; 5], 1.0)),
            ..CartPoleConfig::balance()
        })
        .unwrap()
    };
    assert_eq!(trace(&mut cart(), 3, 300), trace(&mut cart(), 3, 300));
}

#[test]
fn an_episode_does_not_depend_on_how_the_last_one_ended() {
    // Default settings: nothing is redrawn at reset, so only a fresh start can make the
    // second episode equal the first.
    let mut pendulum = Pendulum::new(PendulumConfig::default()).unwrap();
    let first = trace(&mut pendulum, 5, 100);
    trace(&mut pendulum, 6, 37);
    assert_eq!(first, trace(&mut pendulum, 5, 100));
    let mut cart = CartPole::new(CartPoleConfig::default()).unwrap();
    let first = trace(&mut cart, 5, 100);
    trace(&mut cart, 6, 37);
    assert_eq!(first, trace(&mut cart, 5, 100));
}

#[test]
fn different_seeds_differ() {
    let a = trace(&mut noisy_random_pendulum(), 1, 50);
    let b = trace(&mut noisy_random_pendulum(), 2, 50);
    assert_ne!(a[..3], b[..3], "random starts should differ");
    let cart = || {
        CartPole::new(CartPoleConfig {
            start: CartPoleStart::Upright,
            ..CartPoleConfig::swing_up()
        })
        .unwrap()
    };
    assert_ne!(trace(&mut cart(), 1, 5), trace(&mut cart(), 2, 5));
}

fn batch_run(threads: usize) -> Vec<u64> {
    with_threads(threads, || {
        let systems: Vec<Pendulum> = (0..64).map(|_| noisy_random_pendulum()).collect();
        let mut batch = Batch::new(systems).unwrap();
        let seeds: Vec<u64> = (0..64).collect();
        let mut bits: Vec<u64> = batch
            .reset(&seeds)
            .unwrap()
            .iter()
            .map(|x| x.to_bits())
            .collect();
        for t in 0..100 {
            let actions: Vec<f64> = (0..64).map(|i| ((i + t) as f64 * 0.3).sin()).collect();
            let step = batch.step(&actions).unwrap();
            bits.extend(step.observations.iter().map(|x| x.to_bits()));
        }
        bits
    })
}

#[test]
fn batch_is_independent_of_thread_count() {
    assert_eq!(batch_run(1), batch_run(2));
    assert_eq!(batch_run(1), batch_run(4));
}

#[test]
fn batch_matches_sequential_stepping() {
    let mut single = noisy_random_pendulum();
    let seq = trace(&mut single, 5, 20);
    let mut batch = Batch::new(vec![noisy_random_pendulum(), noisy_random_pendulum()]).unwrap();
    let mut bits: Vec<u64> = batch.reset(&[5, 6]).unwrap()[..3]
        .iter()
        .map(|x| x.to_bits())
        .collect();
    for t in 0..20 {
        let a = ((t as f64) * 0.7).sin();
        let step = batch.step(&[a, -a]).unwrap();
        bits.extend(step.observations[..3].iter().map(|x| x.to_bits()));
    }
    assert_eq!(seq, bits);
}
