//! The two-link arm: its conventions (which way torques turn it, the observation's layout),
//! its start, limits, options and parameter checks.

use rfx_core::{Disturbable, System};
use rfx_sim::{Arm, ArmConfig, ArmParams, ArmStart, Multiplier, ObservationNoise, Randomization};

fn default_arm() -> Arm {
    Arm::new(ArmConfig::default()).unwrap()
}

#[test]
fn starts_stretched_at_rest_and_stays_put_without_torque() {
    let mut sim = default_arm();
    let obs = sim.reset(0).unwrap();
    let stretched = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.21, 0.0];
    assert!(
        obs.iter()
            .zip(stretched)
            .all(|(o, s)| (o - s).abs() < 1e-15),
        "{obs:?}"
    );
    // Horizontal: no gravity acts on the joints.
    for _ in 0..100 {
        sim.step(&[0.0, 0.0]).unwrap();
    }
    assert_eq!(sim.state().unwrap(), [0.0; 4]);
}

#[test]
fn torques_turn_the_joints_counter_clockwise_and_the_elbow_pushes_back() {
    let mut sim = default_arm();
    sim.reset(0).unwrap();
    let o = sim.step(&[1.0, 0.0]).unwrap().observation;
    // The shoulder turns link 1 forwards; link 2 lags behind (its joint turns backwards).
    assert!(
        o[4] > 0.0 && o[1] > 0.0 && o[5] < 0.0,
        "shoulder torque: {o:?}"
    );
    sim.reset(0).unwrap();
    let o = sim.step(&[0.0, 1.0]).unwrap().observation;
    // The elbow's motor turns link 2 forwards and link 1 backwards.
    assert!(o[5] > 0.0 && o[4] < 0.0, "elbow torque: {o:?}");
    // The observation is the state's: angles as cosine and sine, and the fingertip.
    let [q1, q2, v1, v2] = sim.state().unwrap();
    let tip = sim.params().fingertip(q1, q2);
    let expected = [
        q1.cos(),
        q1.sin(),
        q2.cos(),
        q2.sin(),
        v1,
        v2,
        tip[0],
        tip[1],
    ];
    for (a, b) in o.iter().zip(expected) {
        assert!((a - b).abs() < 1e-12, "{o:?} vs {expected:?}");
    }
}

#[test]
fn with_gravity_it_is_a_double_pendulum_falling_towards_minus_y() {
    let mut sim = Arm::new(ArmConfig {
        params: ArmParams {
            gravity: 9.81,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    sim.reset(0).unwrap();
    for _ in 0..5 {
        sim.step(&[0.0, 0.0]).unwrap();
    }
    let [q1, _, v1, _] = sim.state().unwrap();
    assert!(q1 < 0.0 && v1 < 0.0, "q1 {q1}, q̇1 {v1}");
}

#[test]
fn speeds_are_clipped_and_angles_wrapped() {
    let mut sim = Arm::new(ArmConfig {
        params: ArmParams {
            damping: [0.0, 0.0],
            max_speed: 3.0,
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    sim.reset(0).unwrap();
    for _ in 0..400 {
        let o = sim.step(&[1.0, 1.0]).unwrap().observation;
        assert!(o[4].abs() <= 3.0 && o[5].abs() <= 3.0, "{o:?}");
        let [q1, q2, ..] = sim.state().unwrap();
        let pi = std::f64::consts::PI;
        assert!(q1.abs() <= pi && q2.abs() <= pi);
    }
    assert_eq!(sim.state().unwrap()[2], 3.0);
}

#[test]
fn random_starts_come_from_the_seed_and_rest() {
    let mut sim = Arm::new(ArmConfig {
        start: ArmStart::Random,
        ..Default::default()
    })
    .unwrap();
    let a = sim.reset(5).unwrap();
    let b = sim.reset(6).unwrap();
    assert_ne!(a, b);
    assert_eq!(&a[4..6], &[0.0, 0.0]);
    let run = |sim: &mut Arm, seed| {
        let mut out = sim.reset(seed).unwrap();
        for k in 0..50 {
            let t = k as f64 * 0.3;
            out.extend(sim.step(&[t.sin(), t.cos()]).unwrap().observation);
        }
        out.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    };
    let first = run(&mut sim, 5);
    run(&mut sim, 9);
    assert_eq!(first, run(&mut sim, 5), "same seed, other bits");
}

#[test]
fn bad_parameters_are_named() {
    let bad = |edit: fn(&mut ArmParams)| {
        let mut params = ArmParams::default();
        edit(&mut params);
        Arm::new(ArmConfig {
            params,
            ..Default::default()
        })
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default()
    };
    assert!(bad(|p| p.lengths[1] = 0.0).contains("lengths[1]"));
    assert!(bad(|p| p.masses[0] = f64::NAN).contains("masses[0]"));
    assert!(bad(|p| p.damping[1] = -1.0).contains("damping[1]"));
    assert!(bad(|p| p.max_torque[0] = f64::INFINITY).contains("max_torque[0]"));
    assert!(bad(|p| p.dt = 0.0).contains("dt"));
    assert!(bad(|p| p.gravity = -9.8).contains("gravity"));
    let noise = Arm::new(ArmConfig {
        noise: Some(ObservationNoise::new(vec![0.1; 3], 1.0)),
        ..Default::default()
    });
    assert!(
        noise
            .err()
            .is_some_and(|e| e.to_string().contains("8 values"))
    );
    let friction = Arm::new(ArmConfig {
        randomization: Randomization {
            friction: Some(Multiplier::new(1.0, 2.0)),
            ..Default::default()
        },
        ..Default::default()
    });
    assert!(friction.is_err());
    let mut sim = default_arm();
    assert!(sim.step(&[0.0]).is_err());
    assert!(sim.step(&[0.0, f64::NAN]).is_err());
}

#[test]
fn options_noise_randomization_and_disturbance() {
    let mut noisy = Arm::new(ArmConfig {
        noise: Some(ObservationNoise::new(vec![0.01; 8], 1.0)),
        ..Default::default()
    })
    .unwrap();
    let obs = noisy.reset(1).unwrap();
    let stretched = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.21, 0.0];
    assert!(
        obs.iter().zip(stretched).all(|(o, c)| (o - c).abs() > 1e-9),
        "{obs:?}"
    );
    assert_eq!(noisy.state().unwrap(), [0.0; 4]);

    let mut random = Arm::new(ArmConfig {
        randomization: Randomization {
            mass: Some(Multiplier::new(2.0, 2.0)),
            length: Some(Multiplier::new(0.5, 0.5)),
            damping: Some(Multiplier::new(3.0, 3.0)),
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    random.reset(0).unwrap();
    let p = random.params();
    assert_eq!((p.masses, p.lengths), ([2.0, 2.0], [0.05, 0.055]));
    assert!((p.damping[0] - 0.06).abs() < 1e-15 && (p.damping[1] - 0.03).abs() < 1e-15);

    // A disturbance of +1 on the elbow with bound 0.025 N·m is the action +0.5 (0.05 N·m per
    // unit); it is clipped to its bound.
    let config = ArmConfig {
        disturbance_bound: 0.025,
        ..Default::default()
    };
    let mut disturbed = Arm::new(config.clone()).unwrap();
    let mut reference = default_arm();
    assert_eq!(disturbed.disturbance_dim(), 2);
    let a = disturbed.step_disturbed(&[0.0, 0.0], &[0.0, 1.0]).unwrap();
    let b = reference.step(&[0.0, 0.5]).unwrap();
    for (x, y) in a.observation.iter().zip(&b.observation) {
        assert!((x - y).abs() < 1e-6, "{a:?} vs {b:?}");
    }
    let mut clipped = Arm::new(config).unwrap();
    assert_eq!(clipped.step_disturbed(&[0.0, 0.0], &[0.0, 7.0]).unwrap(), a);
}
