//! The simulator options: observation noise, parameter randomisation, the disturbance input,
//! and the cart-pole's track ends.

use rfx_core::{Disturbable, System};
use rfx_sim::{
    CartPole, CartPoleConfig, CartPoleParams, Multiplier, ObservationNoise, Pendulum,
    PendulumConfig, Randomization, TrackMode,
};

#[test]
fn observation_noise_has_the_requested_spread() {
    let std = vec![0.02, 0.05, 0.3];
    let scale = 0.5;
    let mut sim = Pendulum::new(PendulumConfig {
        noise: Some(ObservationNoise::new(std.clone(), scale)),
        ..Default::default()
    })
    .unwrap();
    let n = 20_000;
    let mut sums = [0.0; 3];
    let mut squares = [0.0; 3];
    for i in 0..n {
        let obs = if i % 200 == 0 {
            sim.reset(i as u64).unwrap()
        } else {
            sim.step(&[((i as f64) * 0.1).sin()]).unwrap().observation
        };
        let [th, thd] = sim.state().unwrap();
        let clean = [th.cos(), th.sin(), thd];
        for d in 0..3 {
            let e = obs[d] - clean[d];
            sums[d] += e;
            squares[d] += e * e;
        }
    }
    for d in 0..3 {
        let mean = sums[d] / n as f64;
        let sd = (squares[d] / n as f64 - mean * mean).sqrt();
        let expected = scale * std[d];
        // Standard error of a sample std over 20 000 draws is ≈0.5 %.
        assert!(
            (sd / expected - 1.0).abs() < 0.03,
            "dim {d}: std {sd} vs {expected}"
        );
        assert!(
            mean.abs() < 4.0 * expected / (n as f64).sqrt(),
            "dim {d}: mean {mean}"
        );
    }
}

#[test]
fn zero_noise_scale_leaves_observations_clean() {
    let mut noisy = Pendulum::new(PendulumConfig {
        noise: Some(ObservationNoise::new(vec![1.0; 3], 0.0)),
        ..Default::default()
    })
    .unwrap();
    let mut clean = Pendulum::new(PendulumConfig::default()).unwrap();
    assert_eq!(noisy.reset(3).unwrap(), clean.reset(3).unwrap());
    assert_eq!(noisy.step(&[0.5]).unwrap(), clean.step(&[0.5]).unwrap());
}

#[test]
fn randomization_draws_within_range_and_changes_the_dynamics() {
    let mut sim = Pendulum::new(PendulumConfig {
        randomization: Randomization {
            mass: Some(Multiplier::new(0.5, 2.0)),
            length: Some(Multiplier::new(0.9, 1.1)),
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    let mut masses = Vec::new();
    for seed in 0..50 {
        sim.reset(seed).unwrap();
        let p = *sim.params();
        assert!((0.5..=2.0).contains(&p.mass), "{p:?}");
        assert!((0.9..=1.1).contains(&p.length), "{p:?}");
        masses.push(p.mass);
    }
    let lo = masses.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = masses.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        lo < 0.8 && hi > 1.6,
        "draws do not cover the range: {lo}..{hi}"
    );

    // Heavier pendulum, same torque: less angular acceleration (3u/(m l²)).
    let speed_after_push = |seed: u64, sim: &mut Pendulum| {
        sim.reset(seed).unwrap();
        let p = *sim.params();
        let obs = sim.step(&[1.0]).unwrap().observation;
        (p.mass * p.length * p.length, obs[2])
    };
    let (i1, w1) = speed_after_push(0, &mut sim);
    let (i2, w2) = speed_after_push(1, &mut sim);
    assert!((w1 * i1 - w2 * i2).abs() < 1e-4, "{w1}·{i1} vs {w2}·{i2}");
}

#[test]
fn cartpole_randomization_scales_pole_and_friction() {
    let mut sim = CartPole::new(CartPoleConfig {
        params: CartPoleParams {
            cart_friction: 0.5,
            ..Default::default()
        },
        randomization: Randomization {
            mass: Some(Multiplier::new(2.0, 2.0)),
            friction: Some(Multiplier::new(3.0, 3.0)),
            ..Default::default()
        },
        ..CartPoleConfig::swing_up()
    })
    .unwrap();
    sim.reset(0).unwrap();
    assert_eq!(sim.params().pole_mass, 0.2);
    assert_eq!(sim.params().cart_friction, 1.5);
}

#[test]
fn disturbance_is_bounded_and_adds_to_the_action() {
    let config = PendulumConfig {
        disturbance_bound: 0.5,
        ..Default::default()
    };
    let mut disturbed = Pendulum::new(config.clone()).unwrap();
    let mut reference = Pendulum::new(PendulumConfig::default()).unwrap();
    // Disturbance +1 is 0.5 N·m, the same as action +0.25 (2 N·m per unit action).
    let a = disturbed.step_disturbed(&[0.0], &[1.0]).unwrap();
    let b = reference.step(&[0.25]).unwrap();
    assert!((a.observation[2] - b.observation[2]).abs() < 1e-6);
    // Clipped to its bound.
    let mut clipped = Pendulum::new(config).unwrap();
    let c = clipped.step_disturbed(&[0.0], &[10.0]).unwrap();
    assert_eq!(a, c);
    // Without a bound the disturbance does nothing.
    let mut none = Pendulum::new(PendulumConfig::default()).unwrap();
    let d = none.step_disturbed(&[0.0], &[1.0]).unwrap();
    assert!(d.observation[2].abs() < 1e-6, "{:?}", d.observation);
    assert_eq!(disturbed.disturbance_dim(), 1);
}

#[test]
fn clamped_track_stops_the_cart_and_counts_hits() {
    let mut sim = CartPole::new(CartPoleConfig::swing_up()).unwrap();
    assert_eq!(sim.config().track, TrackMode::Clamp);
    sim.reset(0).unwrap();
    let mut max_x: f64 = 0.0;
    for _ in 0..300 {
        let step = sim.step(&[1.0]).unwrap();
        assert!(!step.terminated);
        max_x = max_x.max(step.observation[0]);
    }
    assert!(max_x <= 2.4 + 1e-6 && max_x > 2.39, "cart at {max_x}");
    assert!(sim.track_hits() > 0);
    // Resting against the stop, the cart does not move outwards.
    let [x, xd, _, _] = sim.state().unwrap();
    assert!((x - 2.4).abs() < 1e-6 && xd <= 1e-9, "x {x}, ẋ {xd}");
    sim.reset(1).unwrap();
    assert_eq!(sim.track_hits(), 0);
}

#[test]
fn impact_transfers_momentum_to_the_pole() {
    // Upright pole on a cart moving at +1 m/s hitting the stop: Δθ̇ = 3 cos θ/(4L) · 1 = 1.5.
    let after = rfx_sim::cartpole::track_impact([2.45, 1.0, 0.0, 0.0], 2.4, 0.5);
    assert_eq!(after[0], 2.4);
    assert_eq!(after[1], 0.0);
    assert!((after[3] - 1.5).abs() < 1e-12);
    // Moving back inwards past the stop: only the position is corrected.
    let back = rfx_sim::cartpole::track_impact([2.45, -1.0, 0.0, 0.0], 2.4, 0.5);
    assert_eq!(back, [2.4, -1.0, 0.0, 0.0]);
}

#[test]
fn balance_terminates_off_the_track_or_past_twelve_degrees() {
    let mut sim = CartPole::new(CartPoleConfig::balance()).unwrap();
    sim.reset(0).unwrap();
    sim.set_state([0.0, 0.0, 0.2, 0.5]).unwrap();
    let mut steps = 0;
    while !sim.step(&[0.0]).unwrap().terminated {
        steps += 1;
        assert!(steps < 100);
    }
    assert!(sim.state().unwrap()[2] > 12f64.to_radians());
    sim.reset(0).unwrap();
    sim.set_state([2.39, 1.0, 0.0, 0.0]).unwrap();
    assert!(sim.step(&[0.0]).unwrap().terminated);
}
