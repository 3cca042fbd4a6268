//! Bad input gets a typed error naming what was wrong; nothing panics.

use rfx_core::{Batch, Disturbable, Error as CoreError, System};
use rfx_sim::{
    CartPole, CartPoleConfig, CartPoleParams, EnvKind, Multiplier, ObservationNoise, Pendulum,
    PendulumConfig, PendulumParams, Randomization,
};

use crate::common::invalid_name;

#[test]
fn wrong_action_size_names_the_expected_size() {
    let mut sim = Pendulum::new(PendulumConfig::default()).unwrap();
    let err = sim.step(&[0.0, 0.0]).unwrap_err();
    assert!(
        matches!(
            err,
            CoreError::Dimension {
                expected: 1,
                got: 2,
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("expected 1"), "{err}");
    let err = sim.step(&[]).unwrap_err();
    assert!(matches!(
        err,
        CoreError::Dimension {
            expected: 1,
            got: 0,
            ..
        }
    ));
    let mut cart = CartPole::new(CartPoleConfig::default()).unwrap();
    assert!(matches!(
        cart.step(&[1.0, 2.0]).unwrap_err(),
        CoreError::Dimension {
            expected: 1,
            got: 2,
            ..
        }
    ));
    assert!(matches!(
        cart.step_disturbed(&[0.0], &[0.0, 1.0]).unwrap_err(),
        CoreError::Dimension {
            expected: 1,
            got: 2,
            ..
        }
    ));
}

#[test]
fn non_finite_actions_are_rejected() {
    let mut sim = Pendulum::new(PendulumConfig::default()).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let err = sim.step(&[bad]).unwrap_err();
        assert!(
            matches!(err, CoreError::NonFinite { index: 0, .. }),
            "{err:?}"
        );
    }
    let mut cart = CartPole::new(CartPoleConfig::default()).unwrap();
    assert!(matches!(
        cart.step_disturbed(&[0.0], &[f64::NAN]).unwrap_err(),
        CoreError::NonFinite { .. }
    ));
    // A rejected step changes nothing.
    assert_eq!(sim.state().unwrap()[1], 0.0);
}

#[test]
fn actions_outside_the_bounds_are_clipped() {
    let mut a = Pendulum::new(PendulumConfig::default()).unwrap();
    let mut b = Pendulum::new(PendulumConfig::default()).unwrap();
    assert_eq!(a.step(&[7.0]).unwrap(), b.step(&[1.0]).unwrap());
    assert_eq!(a.step(&[-1e9]).unwrap(), b.step(&[-1.0]).unwrap());
}

#[test]
fn invalid_parameters_are_rejected_at_construction() {
    let with = |params: PendulumParams| {
        Pendulum::new(PendulumConfig {
            params,
            ..Default::default()
        })
    };
    let d = PendulumParams::default();
    assert_eq!(
        invalid_name(with(PendulumParams { dt: -0.05, ..d }).err().unwrap()),
        "dt"
    );
    assert_eq!(
        invalid_name(with(PendulumParams { dt: 0.0, ..d }).err().unwrap()),
        "dt"
    );
    assert_eq!(
        invalid_name(with(PendulumParams { mass: 0.0, ..d }).err().unwrap()),
        "mass"
    );
    assert_eq!(
        invalid_name(with(PendulumParams { mass: -1.0, ..d }).err().unwrap()),
        "mass"
    );
    assert_eq!(
        invalid_name(
            with(PendulumParams {
                length: f64::NAN,
                ..d
            })
            .err()
            .unwrap()
        ),
        "length"
    );
    assert_eq!(
        invalid_name(with(PendulumParams { damping: -0.1, ..d }).err().unwrap()),
        "damping"
    );

    let cart = |params: CartPoleParams| {
        CartPole::new(CartPoleConfig {
            params,
            ..CartPoleConfig::default()
        })
    };
    let c = CartPoleParams::default();
    assert_eq!(
        invalid_name(
            cart(CartPoleParams {
                pole_mass: 0.0,
                ..c
            })
            .err()
            .unwrap()
        ),
        "pole_mass"
    );
    assert_eq!(
        invalid_name(
            cart(CartPoleParams {
                cart_mass: -2.0,
                ..c
            })
            .err()
            .unwrap()
        ),
        "cart_mass"
    );
    assert_eq!(
        invalid_name(cart(CartPoleParams { dt: -1.0, ..c }).err().unwrap()),
        "dt"
    );

    let err = Pendulum::new(PendulumConfig {
        substeps: 0,
        ..Default::default()
    })
    .err()
    .unwrap();
    assert_eq!(invalid_name(err), "substeps");
    let err = Pendulum::new(PendulumConfig {
        disturbance_bound: -1.0,
        ..Default::default()
    })
    .err()
    .unwrap();
    assert_eq!(invalid_name(err), "disturbance_bound");
}

#[test]
fn invalid_noise_is_rejected() {
    let noisy = |noise: ObservationNoise| {
        Pendulum::new(PendulumConfig {
            noise: Some(noise),
            ..Default::default()
        })
    };
    let err = noisy(ObservationNoise::new(vec![0.1, -0.1, 0.1], 1.0))
        .err()
        .unwrap();
    assert_eq!(invalid_name(err), "observation noise std[1]");
    let err = noisy(ObservationNoise::new(vec![0.1, 0.1, 0.1], -1.0))
        .err()
        .unwrap();
    assert_eq!(invalid_name(err), "observation noise scale");
    let err = noisy(ObservationNoise::new(vec![0.1, 0.1], 1.0))
        .err()
        .unwrap();
    let msg = err.to_string();
    assert_eq!(invalid_name(err), "observation noise std");
    assert!(msg.contains("3 values"), "{msg}");
}

#[test]
fn invalid_randomization_is_rejected() {
    let random = |randomization: Randomization| {
        Pendulum::new(PendulumConfig {
            randomization,
            ..Default::default()
        })
    };
    let err = random(Randomization {
        mass: Some(Multiplier::new(0.0, 2.0)),
        ..Default::default()
    })
    .err()
    .unwrap();
    assert_eq!(invalid_name(err), "mass multiplier low");
    let err = random(Randomization {
        length: Some(Multiplier::new(2.0, 1.0)),
        ..Default::default()
    })
    .err()
    .unwrap();
    assert_eq!(invalid_name(err), "length multiplier range");
    let err = random(Randomization {
        friction: Some(Multiplier::new(0.5, 1.5)),
        ..Default::default()
    })
    .err()
    .unwrap();
    assert_eq!(invalid_name(err), "randomization.friction");
}

#[test]
fn unknown_names_list_the_choices() {
    let err = "pendulm".parse::<EnvKind>().unwrap_err();
    match &err {
        CoreError::UnknownName { kind, name, valid } => {
            assert_eq!(*kind, "environment");
            assert_eq!(name, "pendulm");
            assert_eq!(valid, &["pendulum", "cartpole", "arm"]);
        }
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains("pendulum, cartpole, arm"));
    assert_eq!("CartPole".parse::<EnvKind>().unwrap(), EnvKind::CartPole);
    assert_eq!("reacher".parse::<EnvKind>().unwrap(), EnvKind::Arm);
    assert!(matches!(
        "spin".parse::<rfx_lab::simulate::Policy>().unwrap_err(),
        CoreError::UnknownName { kind: "policy", .. }
    ));
}

#[test]
fn stepping_after_termination_is_an_error() {
    let mut cart = CartPole::new(CartPoleConfig::balance()).unwrap();
    cart.reset(0).unwrap();
    let mut terminated = false;
    for _ in 0..500 {
        if cart.step(&[1.0]).unwrap().terminated {
            terminated = true;
            break;
        }
    }
    assert!(terminated, "full force should topple the pole");
    assert!(matches!(
        cart.step(&[0.0]).unwrap_err(),
        CoreError::EpisodeTerminated { .. }
    ));
    cart.reset(1).unwrap();
    assert!(cart.step(&[0.0]).is_ok());
}

#[test]
fn bad_states_and_batches_are_rejected() {
    let mut sim = Pendulum::new(PendulumConfig::default()).unwrap();
    assert!(sim.set_state(f64::NAN, 0.0).is_err());
    let mut cart = CartPole::new(CartPoleConfig::default()).unwrap();
    assert!(cart.set_state([0.0, f64::INFINITY, 0.0, 0.0]).is_err());

    assert!(Batch::<Pendulum>::new(vec![]).is_err());
    let mut batch = Batch::new(vec![
        Pendulum::new(PendulumConfig::default()).unwrap(),
        Pendulum::new(PendulumConfig::default()).unwrap(),
    ])
    .unwrap();
    assert!(matches!(
        batch.step(&[0.0]).unwrap_err(),
        CoreError::Dimension {
            expected: 2,
            got: 1,
            ..
        }
    ));
    assert!(batch.reset(&[1]).is_err());
    let mixed: Vec<Box<dyn System>> = vec![
        EnvKind::Pendulum.make().unwrap(),
        EnvKind::CartPole.make().unwrap(),
    ];
    assert!(Batch::new(mixed).is_err());
}
