//! Robustness evaluations on the balance cart-pole: the φ table is computed from real
//! rollouts (one entry re-derived here by hand) with ones on its diagonal; the adversary
//! never helps and does nothing at bound 0; a sweep at scale 1 is the nominal evaluation;
//! bad settings are typed errors.

use rfx_core::{Error, System, Task};
use rfx_lab::robust::{RobustConfig, Training};
use rfx_rl::robust::{self, PolicyKind, SearchMethod};
use rfx_sim::{CartPole, CartPoleBalance, CartPoleConfig, ObservationNoise};

/// Small enough for the dev profile: 15 iterations of 12 candidates, 10 evaluation episodes.
fn small() -> RobustConfig {
    let mut c = RobustConfig::default();
    c.search.iterations = 15;
    c.search.population = 12;
    c.eval_episodes = 10;
    c.noise_reference_episodes = 5;
    c.adversary.iterations = 8;
    c.adversary.population = 10;
    c
}

#[test]
fn the_noise_table_comes_from_rollouts_and_has_ones_on_its_diagonal() {
    let config = small();
    let t = rfx_lab::robust::noise_table(&config, SearchMethod::Ga, 0).unwrap();
    let n = config.noise_levels.len();
    assert_eq!((t.returns.len(), t.phi.len()), (n, n));
    for (j, row) in t.phi.iter().enumerate() {
        assert_eq!(row[j], 1.0, "φ[{j}][{j}]");
    }
    assert!(
        t.std.iter().all(|s| s.is_finite() && *s > 0.0),
        "{:?}",
        t.std
    );

    // Re-derive φ[3][0] (trained without noise, tested at β = 1) with a hand-written loop:
    // the linear policy, the balance reward and the noisy cart-pole, episode by episode.
    let policy = rfx_lab::robust::train(
        &config,
        SearchMethod::Ga,
        0,
        Some(ObservationNoise::new(t.std.clone(), 0.0)),
        &Training::Nominal,
    )
    .unwrap();
    let task = CartPoleBalance::default();
    let by_hand = |beta: f64| -> f64 {
        let mut total = 0.0;
        for e in 0..config.eval_episodes {
            let mut cfg = CartPoleConfig::balance();
            cfg.noise = Some(ObservationNoise::new(t.std.clone(), beta));
            let mut system = CartPole::new(cfg).unwrap();
            let seed = rfx_core::seed::derive(rfx_core::seed::derive(0, 7000), e as u64);
            let mut obs = system.reset(seed).unwrap();
            for _ in 0..config.search.steps {
                let (w, b) = policy.params.split_at(5);
                let z: f64 = w.iter().zip(&obs).map(|(w, s)| w * s).sum::<f64>() + b[0];
                let a = [z.clamp(-1.0, 1.0)];
                total += task.reward(&obs, &a).unwrap();
                let step = system.step(&a).unwrap();
                obs = step.observation;
                if step.terminated {
                    break;
                }
            }
        }
        total / config.eval_episodes as f64
    };
    let r30 = by_hand(config.noise_levels[3]);
    let r00 = by_hand(config.noise_levels[0]);
    assert_eq!(r30, t.returns[3][0]);
    assert_eq!(r00, t.returns[0][0]);
    assert!((t.phi[3][0] - r30 / r00).abs() < 1e-12);
    // Noise at β = 1 costs a noise-free policy something: the entry measures a real change.
    assert!(t.phi[3][0] < 1.0, "φ[3][0] = {}", t.phi[3][0]);
}

#[test]
fn an_adversary_never_helps_and_does_nothing_at_bound_zero() {
    let mut config = small();
    let (_, wc) = rfx_lab::robust::adversarial(&config, SearchMethod::Cem, 1).unwrap();
    assert!(wc.worst <= wc.average, "{} > {}", wc.worst, wc.average);
    assert!(
        wc.worst < wc.average - 1.0,
        "a 2 N adversary found nothing: {wc:?}"
    );
    config.adversary_bound = 0.0;
    let (_, none) = rfx_lab::robust::adversarial(&config, SearchMethod::Cem, 1).unwrap();
    assert_eq!(none.worst, none.average);
}

#[test]
fn a_sweep_at_scale_one_is_the_nominal_evaluation() {
    let mut config = small();
    config.scales = vec![0.5, 1.0];
    let (trained, points) = rfx_lab::robust::sweep(&config, SearchMethod::Ars, 2).unwrap();
    let nominal = rfx_lab::robust::evaluate(&config, &trained.params, None, 1.0, 2).unwrap();
    assert_eq!(points[1].mean, nominal.mean);
    assert_eq!(points.len(), 2);
}

#[test]
fn domain_randomisation_and_epopt_train() {
    let mut config = small();
    for training in [
        Training::Randomised {
            low: 0.5,
            high: 1.5,
        },
        Training::Epopt {
            low: 0.5,
            high: 1.5,
            fraction: 0.5,
        },
    ] {
        config.training = training.clone();
        let (_, points) = rfx_lab::robust::sweep(&config, SearchMethod::Cem, 0).unwrap();
        assert!(points.iter().all(|p| p.mean.is_finite()), "{training:?}");
    }
}

#[test]
fn bad_settings_are_typed_errors() {
    let invalid = |c: RobustConfig| {
        let err = c.validate().unwrap_err();
        assert!(
            matches!(err, rfx_lab::Error::Core(Error::InvalidOption { .. })),
            "{err}"
        );
        err.to_string()
    };
    let mut c = small();
    c.noise_levels = vec![0.0, -0.5];
    assert!(invalid(c).contains("noise level"));
    let mut c = small();
    c.scales = vec![];
    assert!(invalid(c).contains("scales"));
    let mut c = small();
    c.adversary_bound = -1.0;
    assert!(invalid(c).contains("adversary_bound"));
    let mut c = small();
    c.training = Training::Epopt {
        low: 0.5,
        high: 1.5,
        fraction: 0.0,
    };
    assert!(invalid(c).contains("fraction"));

    // The library functions check their own inputs.
    let make = || -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(CartPole::new(CartPoleConfig::balance()).unwrap()))
    };
    let at = |_: f64| make();
    let task = CartPoleBalance::default();
    let err = robust::parameter_sweep(&at, &[], &task, PolicyKind::Linear, &[0.0; 6], 2, 10, 0)
        .unwrap_err();
    assert!(matches!(err, Error::InvalidOption { .. }), "{err}");
    let err = robust::robustness_ratios(&[vec![1.0, 2.0], vec![1.0]]).unwrap_err();
    assert!(matches!(err, Error::Dimension { .. }), "{err}");
    let err = robust::robustness_ratios(&[vec![0.0]]).unwrap_err();
    assert!(err.to_string().contains("> 0"), "{err}");
    let err = robust::evaluate(&make, &task, PolicyKind::Linear, &[0.0; 6], 0, 10, 0).unwrap_err();
    assert!(matches!(err, Error::InvalidOption { .. }), "{err}");
    // A negative disturbance bound is refused by the simulator.
    let mut cfg = CartPoleConfig::balance();
    cfg.disturbance_bound = -1.0;
    assert!(CartPole::new(cfg).is_err());
}
