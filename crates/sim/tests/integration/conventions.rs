//! Sign conventions against Gymnasium: which way things fall and which way actions push.

use rfx_core::System;
use rfx_sim::{CartPole, CartPoleConfig, Pendulum, PendulumConfig, PendulumStart};

#[test]
fn pendulum_released_near_upright_falls_away_from_upright() {
    // Gymnasium: θ̈ = 3g/(2l) sin θ + 3u/(ml²); a small positive θ grows.
    let mut sim = Pendulum::new(PendulumConfig::default()).unwrap();
    sim.set_state(0.1, 0.0).unwrap();
    let first = sim.step(&[0.0]).unwrap();
    // One step: θ̇ = dt · 15 sin(0.1) ≈ 0.0749.
    assert!((first.observation[2] - 0.05 * 15.0 * 0.1f64.sin()).abs() < 1e-5);
    for _ in 0..5 {
        sim.step(&[0.0]).unwrap();
    }
    let [theta, speed] = sim.state().unwrap();
    assert!(
        theta > 0.1 && speed > 0.0,
        "fell the wrong way: θ = {theta}, θ̇ = {speed}"
    );
    sim.set_state(-0.1, 0.0).unwrap();
    sim.step(&[0.0]).unwrap();
    assert!(sim.state().unwrap()[1] < 0.0);
}

#[test]
fn hanging_pendulum_stays_put_and_torque_turns_it_counter_clockwise() {
    let mut sim = Pendulum::new(PendulumConfig::default()).unwrap();
    let obs = sim.reset(0).unwrap();
    assert!((obs[0] + 1.0).abs() < 1e-6 && obs[1].abs() < 1e-6 && obs[2] == 0.0);
    for _ in 0..100 {
        sim.step(&[0.0]).unwrap();
    }
    let [theta, speed] = sim.state().unwrap();
    assert!((theta.abs() - std::f64::consts::PI).abs() < 1e-5 && speed.abs() < 1e-5);
    let step = sim.step(&[1.0]).unwrap();
    // u = +2 N·m: θ̇ = dt · 3u/(ml²) = 0.3.
    assert!(
        (step.observation[2] - 0.3).abs() < 1e-5,
        "{:?}",
        step.observation
    );
}

#[test]
fn upright_start_is_upright() {
    let mut sim = Pendulum::new(PendulumConfig {
        start: PendulumStart::Up,
        ..Default::default()
    })
    .unwrap();
    let obs = sim.reset(0).unwrap();
    assert!((obs[0] - 1.0).abs() < 1e-9 && obs[1].abs() < 1e-9);
}

#[test]
fn cartpole_pole_falls_the_way_it_leans_and_force_pushes_the_cart() {
    // Gymnasium: θ > 0 leans towards +x and grows; the cart recoils towards −x.
    let mut sim = CartPole::new(CartPoleConfig::swing_up()).unwrap();
    sim.set_state([0.0, 0.0, 0.1, 0.0]).unwrap();
    for _ in 0..10 {
        sim.step(&[0.0]).unwrap();
    }
    let [x, _, theta, speed] = sim.state().unwrap();
    assert!(
        theta > 0.1 && speed > 0.0,
        "pole fell the wrong way: {theta} {speed}"
    );
    assert!(x < 0.0, "cart should recoil to −x, is at {x}");

    sim.set_state([0.0, 0.0, 0.0, 0.0]).unwrap();
    let step = sim.step(&[1.0]).unwrap();
    assert!(
        step.observation[1] > 0.0,
        "positive force should push the cart to +x"
    );
    // Pushing the cart right makes the upright pole lean left (θ̇ < 0).
    assert!(step.observation[4] < 0.0);
    // Observation layout (x, ẋ, cos θ, sin θ, θ̇).
    let [x, xd, theta, thd] = sim.state().unwrap();
    let o = &step.observation;
    assert!((o[0] - x).abs() < 1e-12 && (o[1] - xd).abs() < 1e-12 && (o[4] - thd).abs() < 1e-12);
    assert!((o[2] - theta.cos()).abs() < 1e-12 && (o[3] - theta.sin()).abs() < 1e-12);
}
