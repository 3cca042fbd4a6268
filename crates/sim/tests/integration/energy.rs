//! With zero action and no damping the simulators keep their mechanical energy.
//!
//! rapier's symplectic integrator does not drift: its energy error oscillates with an
//! amplitude of order `dt·k⁻¹` and stays bounded over thousands of steps.

use crate::common::{arm, cartpole, pendulum};
use rfx_core::System;
use rfx_sim::ode::{ArmOde, CartPoleOde, PendulumOde};
use rfx_sim::{ArmParams, CartPoleParams, Pendulum, PendulumConfig, PendulumParams};

/// Largest energy error of the unforced pendulum in steps `0..200` and `200..2000`.
fn pendulum_energy_error(substeps: usize, theta: f64, speed: f64) -> (f64, f64) {
    let mut sim = pendulum(substeps);
    let ode = PendulumOde::new(PendulumParams::default());
    sim.set_state(theta, speed).unwrap();
    let e0 = ode.energy(&sim.state().unwrap());
    let (mut early, mut late): (f64, f64) = (0.0, 0.0);
    for i in 0..2000 {
        sim.step(&[0.0]).unwrap();
        let error = (ode.energy(&sim.state().unwrap()) - e0).abs();
        if i < 200 {
            early = early.max(error);
        } else {
            late = late.max(error);
        }
    }
    (early, late)
}

#[test]
fn pendulum_keeps_its_energy() {
    // The energy scale of a swing is its range E − V_min (V_min = −m g l/2, hanging at rest).
    // Symplectic Euler (Gymnasium's own update, which rfx reproduces at one sub-step) conserves
    // a nearby "shadow" energy: the true energy oscillates by O(ω·dt) of the swing's energy
    // (measured 8–20 % at dt = 0.05, ω ≈ 3.9 rad/s) and never drifts, where impulse joints
    // drain it steadily. Starts are below the top so the speed clip never acts.
    for (theta, speed) in [(2.0, 0.0), (0.5, 1.0), (-2.8, -2.0)] {
        let range = PendulumOde::new(PendulumParams::default()).energy(&[theta, speed]) + 5.0;
        let (early, late) = pendulum_energy_error(1, theta, speed);
        println!(
            "pendulum from ({theta}, {speed}): energy error {:.2} % early, {:.2} % late",
            100.0 * early / range,
            100.0 * late / range
        );
        assert!(
            early.max(late) < 0.25 * range,
            "energy error {early} / {late} J of {range} J"
        );
        assert!(
            late < 1.05 * early,
            "energy drifts: {early} J early, {late} J late"
        );
        // The oscillation is first order in the sub-step length.
        let (fine_early, fine_late) = pendulum_energy_error(8, theta, speed);
        assert!(
            fine_early.max(fine_late) < early / 4.0,
            "{fine_early} vs {early}"
        );
    }
}

#[test]
fn damping_removes_energy() {
    let mut sim = Pendulum::new(PendulumConfig {
        params: PendulumParams {
            damping: 0.1,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    let ode = PendulumOde::new(PendulumParams::default());
    sim.set_state(2.0, 0.0).unwrap();
    let e0 = ode.energy(&sim.state().unwrap());
    for _ in 0..400 {
        sim.step(&[0.0]).unwrap();
    }
    let e1 = ode.energy(&sim.state().unwrap());
    assert!(
        e1 < e0 - 1.0,
        "damped pendulum kept its energy: {e0} -> {e1}"
    );
}

/// Largest energy error of the unforced cart-pole over `steps` steps from `state`.
fn cartpole_energy_error(substeps: usize, state: [f64; 4], steps: usize) -> f64 {
    let mut sim = cartpole(substeps);
    let ode = CartPoleOde::new(CartPoleParams::default());
    sim.set_state(state).unwrap();
    let e0 = ode.energy(&sim.state().unwrap());
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sim.step(&[0.0]).unwrap();
        worst = worst.max((ode.energy(&sim.state().unwrap()) - e0).abs());
    }
    assert_eq!(sim.track_hits(), 0, "the test's cart reached the track end");
    worst
}

#[test]
fn cartpole_keeps_its_energy_over_an_episode() {
    // The energy scale of a swing is its range E − V_min (V_min = −m g L, hanging at rest).
    // Over 250 steps (5 s, longer than an exploration episode) the error stays below 10 % of
    // it at the default single sub-step (measured 4.8–8.4 %); Gymnasium's explicit Euler gains
    // ≈0.6 % per step at this dt.
    let ode = CartPoleOde::new(CartPoleParams::default());
    let p = CartPoleParams::default();
    for state in [
        [0.0, 0.0, 2.0, 0.0],
        [0.0, 0.05, 0.5, 1.0],
        [0.0, 0.0, -2.8, -2.0],
    ] {
        let range = ode.energy(&state) + p.pole_mass * p.gravity * p.half_length;
        let worst = cartpole_energy_error(1, state, 250);
        println!(
            "cart-pole from {state:?}: worst energy error {worst:.3e} J = {:.1} % of the swing's energy",
            100.0 * worst / range
        );
        assert!(
            worst < 0.1 * range,
            "energy error {worst} J (swing energy {range} J)"
        );
    }
}

#[test]
fn cartpole_energy_drift_is_first_order() {
    // rapier's semi-implicit Coriolis term makes the coupled cart-pole drift slowly in energy
    // (linearly in time, unlike Gymnasium's explicit Euler, which grows it geometrically);
    // the drift must shrink in proportion to the sub-step length.
    let state = [0.0, 0.0, 2.0, 0.0];
    let coarse = cartpole_energy_error(1, state, 5000);
    let fine = cartpole_energy_error(4, state, 5000);
    println!("energy error over 5000 steps: {coarse:.3e} J (1 sub-step), {fine:.3e} J (4)");
    assert!(
        coarse / fine > 3.0,
        "drift {coarse} vs {fine} is not first order"
    );
    assert!(fine < 0.05, "{fine}");
}

/// Largest relative energy error of the undamped, unforced arm over `steps` steps.
fn arm_energy_error(substeps: usize, state: [f64; 4], steps: usize) -> f64 {
    let p = ArmParams {
        damping: [0.0, 0.0],
        ..Default::default()
    };
    let mut sim = arm(substeps, p);
    let ode = ArmOde::new(p);
    sim.set_state(state).unwrap();
    let e0 = ode.energy(&sim.state().unwrap());
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sim.step(&[0.0, 0.0]).unwrap();
        worst = worst.max((ode.energy(&sim.state().unwrap()) - e0).abs());
    }
    worst / e0
}

#[test]
fn arm_keeps_its_energy_without_damping_or_torque() {
    // The free arm's energy is all kinetic, ½ q̇ᵀ M(q) q̇: it is conserved only if rapier's mass
    // matrix is the oracle's. rapier's semi-implicit Coriolis term makes the error first order
    // in the sub-step, as for the cart-pole: over 500 steps (10 s) it is below 3 % of the
    // start's at 32 sub-steps (measured 0.07–2.0 %) and shrinks ≈4× from 8 to 32 sub-steps.
    for state in [
        [0.5, 1.0, 2.0, -3.0],
        [0.0, 0.3, 1.0, 0.0],
        [-2.0, 2.5, -1.0, 4.0],
    ] {
        let coarse = arm_energy_error(8, state, 500);
        let fine = arm_energy_error(32, state, 500);
        println!(
            "arm from {state:?}: energy error over 10 s {:.2} % (8 sub-steps), {:.2} % (32)",
            100.0 * coarse,
            100.0 * fine
        );
        assert!(fine < 0.03, "energy error {fine} of the start's");
        assert!(coarse / fine > 3.0, "{coarse} vs {fine} is not first order");
    }
}

#[test]
fn arm_damping_removes_energy_as_the_oracle_does() {
    // With the default damping the unforced arm's energy decays; after 1 s the simulator's
    // and the oracle's energies agree to 2 % of the start's at 16 sub-steps (the damping's
    // share of the decay is what a wrong damping coefficient or sign would break).
    let p = ArmParams::default();
    let mut sim = arm(16, p);
    let ode = ArmOde::new(p);
    let mut s = [0.5, 1.0, 2.0, -3.0];
    sim.set_state(s).unwrap();
    let e0 = ode.energy(&s);
    let mut last = e0;
    for step in 1..=50 {
        sim.step(&[0.0, 0.0]).unwrap();
        s = ode.step(s, [0.0, 0.0]);
        let e = ode.energy(&sim.state().unwrap());
        assert!(e < last, "energy rose at step {step}: {last} -> {e}");
        last = e;
    }
    let expected = ode.energy(&s);
    println!("damped arm: energy {e0:.4e} -> {last:.4e} J (oracle {expected:.4e})");
    assert!(last < 0.7 * e0, "{e0} -> {last}");
    assert!((last - expected).abs() < 0.02 * e0, "{last} vs {expected}");
}
