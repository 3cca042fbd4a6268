//! The rapier worlds against the analytic ODE oracles (RK4, 20 sub-steps per step).
//!
//! rapier integrates the multibody equations with a first-order symplectic scheme; with `k`
//! sub-steps its one-step error against the exact flow is `O((dt/k)·dt)`, so it must fall ~2×
//! each time `k` doubles, and trajectories must agree to a tolerance that is a small multiple
//! of the measured first-order error.

use crate::common::{arm, cartpole, pendulum};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::System;
use rfx_sim::ode::{ArmOde, CartPoleOde, PendulumOde};
use rfx_sim::pendulum::wrap;
use rfx_sim::{ArmParams, CartPoleParams, PendulumParams};

fn pendulum_err(a: [f64; 2], b: [f64; 2]) -> f64 {
    wrap(a[0] - b[0]).abs().max((a[1] - b[1]).abs())
}

fn cartpole_err(a: [f64; 4], b: [f64; 4]) -> f64 {
    (a[0] - b[0])
        .abs()
        .max((a[1] - b[1]).abs())
        .max(wrap(a[2] - b[2]).abs())
        .max((a[3] - b[3]).abs())
}

/// Largest one-step error of the pendulum over random states and actions.
fn pendulum_one_step_error(substeps: usize) -> f64 {
    let mut sim = pendulum(substeps);
    let ode = PendulumOde::new(PendulumParams::default());
    let mut rng = StdRng::seed_from_u64(11);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let s = [rng.random_range(-3.1..3.1), rng.random_range(-4.0..4.0)];
        let a: f64 = rng.random_range(-1.0..1.0);
        sim.set_state(s[0], s[1]).unwrap();
        sim.step(&[a]).unwrap();
        worst = worst.max(pendulum_err(sim.state().unwrap(), ode.step(s, 2.0 * a)));
    }
    worst
}

fn cartpole_one_step_error(substeps: usize) -> f64 {
    let mut sim = cartpole(substeps);
    let ode = CartPoleOde::new(CartPoleParams::default());
    let mut rng = StdRng::seed_from_u64(12);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let s = [
            rng.random_range(-1.0..1.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-3.1..3.1),
            rng.random_range(-4.0..4.0),
        ];
        let a: f64 = rng.random_range(-1.0..1.0);
        sim.set_state(s).unwrap();
        sim.step(&[a]).unwrap();
        worst = worst.max(cartpole_err(sim.state().unwrap(), ode.step(s, 10.0 * a)));
    }
    worst
}

fn arm_err(a: [f64; 4], b: [f64; 4]) -> f64 {
    wrap(a[0] - b[0])
        .abs()
        .max(wrap(a[1] - b[1]).abs())
        .max((a[2] - b[2]).abs())
        .max((a[3] - b[3]).abs())
}

/// The joint torques of arm action `a`.
fn arm_torque(p: &ArmParams, a: [f64; 2]) -> [f64; 2] {
    [p.max_torque[0] * a[0], p.max_torque[1] * a[1]]
}

fn arm_one_step_error(substeps: usize) -> f64 {
    let p = ArmParams::default();
    let mut sim = arm(substeps, p);
    let ode = ArmOde::new(p);
    let mut rng = StdRng::seed_from_u64(13);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let s = [
            rng.random_range(-3.1..3.1),
            rng.random_range(-3.1..3.1),
            rng.random_range(-4.0..4.0),
            rng.random_range(-4.0..4.0),
        ];
        let a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
        sim.set_state(s).unwrap();
        sim.step(&a).unwrap();
        worst = worst.max(arm_err(
            sim.state().unwrap(),
            ode.step(s, arm_torque(&p, a)),
        ));
    }
    worst
}

/// One-step errors at 1, 2, 4, 8, 16 sub-steps, checked to halve at each doubling.
fn assert_first_order(name: &str, one_step_error: fn(usize) -> f64) -> Vec<f64> {
    let errors: Vec<f64> = [1, 2, 4, 8, 16].map(one_step_error).to_vec();
    println!("{name} one-step error for 1,2,4,8,16 sub-steps: {errors:.3?}");
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            ratio > 1.6 && ratio < 2.6,
            "{name}: error ratio {ratio} for doubled sub-steps: {errors:?}"
        );
    }
    errors
}

#[test]
fn pendulum_converges_to_the_ode_at_first_order() {
    let errors = assert_first_order("pendulum", pendulum_one_step_error);
    // At dt = 0.05 the first-order bound is ≈ dt²/(2k)·max|d(θ̈)/dt| ≈ 0.15/k rad/s.
    assert!(errors[0] < 0.3, "{errors:?}");
}

#[test]
fn cartpole_converges_to_the_ode_at_first_order() {
    let errors = assert_first_order("cart-pole", cartpole_one_step_error);
    assert!(errors[0] < 0.1, "{errors:?}");
}

#[test]
fn arm_converges_to_the_ode_at_first_order() {
    let errors = assert_first_order("arm", arm_one_step_error);
    // Measured 0.27 rad/s at one sub-step: the elbow's speed settles in 0.08 s at its fastest.
    assert!(errors[0] < 0.4, "{errors:?}");
}

/// Worst state error between the rapier arm at `substeps` and `oracle` over 5 trajectories of
/// 100 steps (2 s) under random torques from random states.
fn arm_trajectory_error(substeps: usize, params: ArmParams, oracle: &ArmOde) -> f64 {
    let mut worst: f64 = 0.0;
    for seed in 0..5 {
        let mut sim = arm(substeps, params);
        let mut rng = StdRng::seed_from_u64(200 + seed);
        let mut s = [
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
        ];
        sim.set_state(s).unwrap();
        for _ in 0..100 {
            let a = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            sim.step(&a).unwrap();
            s = oracle.step(s, arm_torque(&params, a));
            worst = worst.max(arm_err(sim.state().unwrap(), s));
        }
    }
    worst
}

#[test]
fn arm_trajectories_follow_the_ode() {
    // Damped and without gravity the arm forgets its start, so the error stays of the order of
    // the one-step error instead of growing: tolerance 0.5/k (measured 0.19 at k = 1, 0.013 at
    // k = 16 and 0.0033 at k = 64 over 5 × 100 steps).
    let p = ArmParams::default();
    let ode = ArmOde::new(p);
    for substeps in [1, 16, 64] {
        let tolerance = 0.5 / substeps as f64;
        let worst = arm_trajectory_error(substeps, p, &ode);
        println!("arm, {substeps} sub-steps: worst error over 5×100 steps {worst:.3e}");
        assert!(worst < tolerance, "worst {worst} >= {tolerance}");
    }
    // The check can fail: the oracle with either link's inertia off, or taken about the joint
    // (m l²/3, a classic slip), is far outside the 64-sub-step tolerance.
    let tolerance = 0.5 / 64.0;
    let [m1, m2] = p.masses;
    let [l1, l2] = p.lengths;
    for (what, inertias) in [
        (
            "link 1 +20 %",
            [1.2 * m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0],
        ),
        (
            "link 2 −20 %",
            [m1 * l1 * l1 / 12.0, 0.8 * m2 * l2 * l2 / 12.0],
        ),
        ("about the joints", [m1 * l1 * l1 / 3.0, m2 * l2 * l2 / 3.0]),
    ] {
        let wrong = ArmOde { inertias, ..ode };
        let worst = arm_trajectory_error(64, p, &wrong);
        println!("arm against an oracle with inertia {what}: {worst:.3e}");
        assert!(worst > 3.0 * tolerance, "{what}: {worst}");
    }
}

#[test]
fn pendulum_trajectories_follow_the_ode() {
    // Swinging below the upright position under random torques smaller than gravity's, the
    // motion is not chaotic and the error is a phase drift growing linearly with time, with
    // the scheme's first-order constant: the tolerance is 0.5/k rad (or rad/s), measured
    // 0.31 at k = 1 and 0.017 at k = 16 over 200 steps.
    for substeps in [1, 16] {
        let tolerance = 0.5 / substeps as f64;
        let mut sim = pendulum(substeps);
        let ode = PendulumOde::new(PendulumParams::default());
        let mut worst: f64 = 0.0;
        for seed in 0..5 {
            let mut rng = StdRng::seed_from_u64(seed);
            let mut s = [
                std::f64::consts::PI + rng.random_range(-1.5..1.5),
                rng.random_range(-1.0..1.0),
            ];
            sim.set_state(s[0], s[1]).unwrap();
            for _ in 0..200 {
                let a: f64 = rng.random_range(-0.3..0.3);
                sim.step(&[a]).unwrap();
                s = ode.step(s, 2.0 * a);
                worst = worst.max(pendulum_err(sim.state().unwrap(), s));
            }
        }
        println!("pendulum, {substeps} sub-steps: worst error over 5×200 steps {worst:.3e}");
        assert!(worst < tolerance, "worst {worst} >= {tolerance}");
    }
}

#[test]
fn cartpole_trajectories_follow_the_ode() {
    // Hanging pole, random forces, cart kept off the track ends: a stable, non-chaotic regime;
    // tolerance 0.15/k (measured 0.038 at k = 1 and 0.0025 at k = 16 over 150 steps).
    for substeps in [1, 16] {
        let tolerance = 0.15 / substeps as f64;
        let mut sim = cartpole(substeps);
        let ode = CartPoleOde::new(CartPoleParams::default());
        let mut worst: f64 = 0.0;
        for seed in 0..5 {
            let mut rng = StdRng::seed_from_u64(100 + seed);
            let mut s = [
                0.0,
                0.0,
                std::f64::consts::PI + rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ];
            sim.set_state(s).unwrap();
            for _ in 0..150 {
                // A centring term keeps the cart well inside the track.
                let a: f64 =
                    (rng.random_range(-0.3..0.3) - 0.2 * s[0] - 0.1 * s[1]).clamp(-1.0, 1.0);
                sim.step(&[a]).unwrap();
                s = ode.step(s, 10.0 * a);
                assert!(s[0].abs() < 2.0, "the test's cart reached the track end");
                worst = worst.max(cartpole_err(sim.state().unwrap(), s));
            }
        }
        println!("cart-pole, {substeps} sub-steps: worst error over 5×150 steps {worst:.3e}");
        assert!(worst < tolerance, "worst {worst} >= {tolerance}");
    }
}

#[test]
fn one_substep_pendulum_is_gymnasiums_update() {
    // Gymnasium's Pendulum-v1 step, written out: semi-implicit Euler at dt = 0.05.
    let gym = |s: [f64; 2], u: f64| {
        let thd = s[1] + (15.0 * s[0].sin() + 3.0 * u) * 0.05;
        [s[0] + thd * 0.05, thd]
    };
    let mut sim = pendulum(1);
    let mut rng = StdRng::seed_from_u64(3);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let s = [rng.random_range(-3.1..3.1), rng.random_range(-6.0..6.0)];
        let a: f64 = rng.random_range(-1.0..1.0);
        let expected = gym(s, 2.0 * a);
        if expected[1].abs() >= 8.0 {
            continue; // Gymnasium clips before its position update, rfx after it.
        }
        sim.set_state(s[0], s[1]).unwrap();
        sim.step(&[a]).unwrap();
        worst = worst.max(pendulum_err(sim.state().unwrap(), expected));
    }
    println!("one-step distance to Gymnasium's update: {worst:.2e}");
    // rapier works in f32: 8 rad/s carries an absolute rounding of ≈1e-6.
    assert!(worst < 2e-5, "{worst}");
}
