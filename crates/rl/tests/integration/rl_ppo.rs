//! PPO and A-PPO on the built-in cart-pole: learning within a stated budget, the
//! state-adversarial regulariser against finite differences, determinism across thread
//! counts, typed errors for bad settings, and the learned adversary.

use rfx_core::{Error, System};
use rfx_rl::attack::{self, Attack, AttackKind};
use rfx_rl::env::{ActionSpace, TaskEnv, VecEnv};
use rfx_rl::net::Activation;
use rfx_rl::policy::{Agent, Policy, PpoAgent};
use rfx_rl::ppo::{self, Objective, PpoConfig, Regularizer};
use rfx_sim::{CartPole, CartPoleBalance, CartPoleConfig};

use crate::common::with_threads;

pub fn balance_worlds(n: usize) -> Vec<Box<dyn System>> {
    (0..n)
        .map(|_| Box::new(CartPole::new(CartPoleConfig::balance()).unwrap()) as Box<dyn System>)
        .collect()
}

/// The std of each observation of the balance cart-pole under a random policy: the unit of ε.
pub fn random_std() -> Vec<f64> {
    let make = || -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(CartPole::new(CartPoleConfig::balance()).map_err(
            |e| Error::invalid("cart-pole", e, "a valid configuration"),
        )?))
    };
    rfx_rl::robust::random_policy_std(&make, 100, 500, 0).unwrap()
}

fn train(config: PpoConfig, space: ActionSpace, steps: u64, seed: u64) -> PpoAgent {
    let task = CartPoleBalance::default();
    let env = VecEnv::new(balance_worlds(config.envs), 500, seed).unwrap();
    let mut env = TaskEnv::new(env, &task, space.clone()).unwrap();
    ppo::train(config, &mut env, space, steps, seed, |_, _| Ok(()))
        .unwrap()
        .0
}

/// The mean return of 20 deterministic balance episodes under `attack`.
pub fn greedy_return(agent: &dyn Agent, attack: &Attack<'_>) -> f64 {
    attack::evaluate(
        agent,
        balance_worlds(20),
        &CartPoleBalance::default(),
        500,
        99,
        attack,
    )
    .unwrap()
    .mean
}

/// Budget: 100 000 steps (49 iterations of 8 × 256) with SB3's default settings.
#[test]
fn ppo_balances_the_discrete_cartpole() {
    let agent = train(PpoConfig::default(), ActionSpace::left_right(), 100_000, 0);
    let r = greedy_return(&agent, &Attack::none(5));
    assert!(r >= 475.0, "mean return {r} of 20 greedy episodes");
}

/// Budget: 150 000 steps with SB3's default settings and a Gaussian policy.
#[test]
fn ppo_balances_the_continuous_cartpole() {
    let space = ActionSpace::continuous(1).unwrap();
    let agent = train(PpoConfig::default(), space, 150_000, 0);
    let r = greedy_return(&agent, &Attack::none(5));
    assert!(r >= 475.0, "mean return {r} of 20 greedy episodes");
}

fn test_policy(space: ActionSpace) -> Policy {
    let mut p = Policy::new(space, 5, &[16, 16], Activation::Tanh, false, -0.3, 3).unwrap();
    // Larger last-layer weights than a fresh policy's, so that the KL is far from flat.
    for (i, w) in p.actor_mut().params_mut().iter_mut().enumerate() {
        *w *= 1.0 + 20.0 * ((i % 7) as f64 / 7.0);
    }
    p
}

fn rows() -> Vec<f64> {
    (0..4 * 5)
        .map(|i| ((i * 37 % 11) as f64 - 5.0) / 4.0)
        .collect()
}

#[test]
fn the_regularizer_is_zero_at_epsilon_zero() {
    for space in [
        ActionSpace::left_right(),
        ActionSpace::continuous(2).unwrap(),
    ] {
        let p = test_policy(space);
        let z = rows();
        let clean = p.outputs(&z, 4, &mut Default::default()).unwrap();
        let noise: Vec<f64> = (0..z.len()).map(|i| ((i % 5) as f64 - 2.0) / 2.0).collect();
        let mut grad = vec![0.0; p.actor().param_count()];
        let (value, zbar) =
            ppo::regularizer_grad(&p, &z, &clean, &[0.0; 5], &noise, 10, 1.0, &mut grad).unwrap();
        assert_eq!(value, 0.0);
        assert_eq!(zbar, z);
        assert!(grad.iter().all(|g| *g == 0.0));
    }
}

#[test]
fn the_regularizer_gradient_matches_finite_differences() {
    for space in [
        ActionSpace::left_right(),
        ActionSpace::continuous(2).unwrap(),
    ] {
        let p = test_policy(space);
        let z = rows();
        let k = p.space().net_outputs();
        let clean = p.outputs(&z, 4, &mut Default::default()).unwrap();
        let noise: Vec<f64> = (0..z.len()).map(|i| ((i % 5) as f64 - 2.0) / 2.0).collect();
        let radius = [0.3, 0.2, 0.1, 0.4, 0.25];
        let mut grad = vec![0.0; p.actor().param_count()];
        let (value, zbar) =
            ppo::regularizer_grad(&p, &z, &clean, &radius, &noise, 10, 1.0, &mut grad).unwrap();
        assert!(value > 1e-4, "the maximised KL {value} should be positive");
        // The maximiser stays in the ball.
        for (i, (a, b)) in zbar.iter().zip(&z).enumerate() {
            assert!((a - b).abs() <= radius[i % 5] + 1e-12);
        }
        // The KL at the s̄ found, as a function of the parameters (π(·|s) held fixed).
        let kl_at = |q: &Policy| -> f64 {
            let out = q.outputs(&zbar, 4, &mut Default::default()).unwrap();
            let mut unused = vec![0.0; k];
            clean
                .chunks_exact(k)
                .zip(out.chunks_exact(k))
                .map(|(c, o)| q.divergence_row(c, o, 0.0, &mut unused))
                .sum()
        };
        let h = 1e-5;
        let mut worst: f64 = 0.0;
        for i in (0..grad.len()).step_by(7) {
            let (mut plus, mut minus) = (p.clone(), p.clone());
            plus.actor_mut().params_mut()[i] += h;
            minus.actor_mut().params_mut()[i] -= h;
            let fd = (kl_at(&plus) - kl_at(&minus)) / (2.0 * h);
            worst = worst.max((fd - grad[i]).abs() / (1e-6 + fd.abs().max(grad[i].abs())));
        }
        assert!(worst < 1e-4, "largest relative error {worst}");
    }
}

fn small(regularizer: Option<Regularizer>, objective: Objective) -> PpoConfig {
    PpoConfig {
        envs: 4,
        steps_per_env: 64,
        epochs: 3,
        minibatch: 64,
        hidden: vec![16],
        objective,
        regularizer,
        ..PpoConfig::default()
    }
}

/// With a ramp over all of training the first iteration's radius is 0 (no regulariser), and
/// it grows after; without one, the first iteration is already regularised.
#[test]
fn the_regularizer_ramp_starts_from_zero() {
    let radius: Vec<f64> = random_std().iter().map(|s| 0.5 * s).collect();
    let regularizers = |ramp: f64| -> Vec<f64> {
        let reg = Regularizer {
            radius: radius.clone(),
            weight: 1.0,
            steps: 3,
            ramp,
        };
        let config = small(Some(reg), Objective::adaptive_kl(0.01, 1.0));
        let task = CartPoleBalance::default();
        let env = VecEnv::new(balance_worlds(config.envs), 500, 3).unwrap();
        let mut env = TaskEnv::new(env, &task, ActionSpace::left_right()).unwrap();
        let (_, history) = ppo::train(
            config,
            &mut env,
            ActionSpace::left_right(),
            4 * 256,
            3,
            |_, _| Ok(()),
        )
        .unwrap();
        history.iter().map(|it| it.regularizer).collect()
    };
    let ramped = regularizers(1.0);
    assert_eq!(ramped.len(), 4);
    assert_eq!(ramped[0], 0.0, "{ramped:?}");
    assert!(ramped[1..].iter().all(|&r| r > 0.0), "{ramped:?}");
    let full = regularizers(0.0);
    assert!(full[0] > 0.0, "{full:?}");
}

#[test]
fn same_seed_same_agent_at_one_and_two_threads() {
    let sigma = random_std();
    let radius: Vec<f64> = sigma.iter().map(|s| 0.3 * s).collect();
    let reg = Some(Regularizer {
        radius: radius.clone(),
        weight: 1.0,
        steps: 3,
        ramp: 0.5,
    });
    let kl = Objective::adaptive_kl(0.01, 1.0);
    for space in [
        ActionSpace::left_right(),
        ActionSpace::continuous(1).unwrap(),
    ] {
        let run = || {
            let agent = train(small(reg.clone(), kl), space.clone(), 768, 5);
            let task = CartPoleBalance::default();
            let (adversary, _) = attack::train_adversary(
                &agent,
                balance_worlds(4),
                &task,
                500,
                radius.clone(),
                0.5,
                small(None, Objective::clip(0.2)),
                512,
                6,
                |_, _| Ok(()),
            )
            .unwrap();
            (agent, adversary)
        };
        let one = with_threads(1, run);
        let two = with_threads(2, run);
        assert_eq!(one, two);
    }
}

#[test]
fn bad_settings_are_typed_errors_naming_the_setting() {
    let check = |config: PpoConfig, needle: &str| {
        let err = ppo::Ppo::new(config, 5, ActionSpace::left_right(), 0)
            .err()
            .expect("an invalid configuration");
        let text = err.to_string();
        assert!(text.contains(needle), "`{text}` should name `{needle}`");
    };
    let base = PpoConfig::default();
    check(
        PpoConfig {
            gamma: 1.5,
            ..base.clone()
        },
        "gamma",
    );
    check(
        PpoConfig {
            lambda: -0.1,
            ..base.clone()
        },
        "lambda",
    );
    check(
        PpoConfig {
            hidden: vec![64, 0],
            ..base.clone()
        },
        "hidden",
    );
    check(
        PpoConfig {
            minibatch: 4096,
            ..base.clone()
        },
        "minibatch",
    );
    check(
        PpoConfig {
            regularizer: Some(Regularizer {
                radius: vec![0.1, 0.1, -0.1, 0.1, 0.1],
                weight: 1.0,
                steps: 5,
                ramp: 0.0,
            }),
            ..base.clone()
        },
        "radius[2]",
    );
    check(
        PpoConfig {
            regularizer: Some(Regularizer {
                radius: vec![0.1; 5],
                weight: 1.0,
                steps: 5,
                ramp: 1.5,
            }),
            ..base.clone()
        },
        "ramp",
    );
    check(
        PpoConfig {
            envs: 0,
            ..base.clone()
        },
        "envs",
    );
    let agent = train(
        small(None, Objective::clip(0.2)),
        ActionSpace::left_right(),
        256,
        0,
    );
    let negative = Attack {
        kind: AttackKind::Random,
        radius: vec![-0.1; 5],
        steps: 1,
        p_attack: 1.0,
        adversary: None,
    };
    let err = attack::evaluate(
        &agent,
        balance_worlds(2),
        &CartPoleBalance::default(),
        10,
        0,
        &negative,
    )
    .unwrap_err();
    assert!(err.to_string().contains("radius[0]"), "{err}");
    let often = Attack {
        radius: vec![0.1; 5],
        p_attack: 1.5,
        ..negative
    };
    let err = attack::evaluate(
        &agent,
        balance_worlds(2),
        &CartPoleBalance::default(),
        10,
        0,
        &often,
    )
    .unwrap_err();
    assert!(err.to_string().contains("p_attack"), "{err}");
}

/// An adversary trained for 50 000 steps at ε = 1 against an agent trained for 30 000 lowers
/// its return; at ε = 0 an adversary changes nothing.
#[test]
fn a_learned_adversary_lowers_a_frozen_agents_return_and_is_harmless_at_epsilon_zero() {
    let agent = train(PpoConfig::default(), ActionSpace::left_right(), 30_000, 0);
    let sigma = random_std();
    let task = CartPoleBalance::default();
    let nominal = greedy_return(&agent, &Attack::none(5));
    for (eps, harmless) in [(0.0, true), (1.0, false)] {
        let radius: Vec<f64> = sigma.iter().map(|s| eps * s).collect();
        let (adversary, _) = attack::train_adversary(
            &agent,
            balance_worlds(8),
            &task,
            500,
            radius.clone(),
            1.0,
            attack::adversary_config(8),
            50_000,
            1,
            |_, _| Ok(()),
        )
        .unwrap();
        let learned = Attack {
            kind: AttackKind::Learned,
            radius,
            steps: 0,
            p_attack: 1.0,
            adversary: Some(&adversary),
        };
        let attacked = greedy_return(&agent, &learned);
        if harmless {
            assert_eq!(attacked, nominal);
        } else {
            assert!(
                attacked < 0.8 * nominal,
                "attacked {attacked} against nominal {nominal}"
            );
        }
    }
}

#[test]
fn black_box_a_ppo_alternates_its_phases_and_repeats_at_one_and_two_threads() {
    use rfx_rl::attack::{Alternation, Learner};
    let radius: Vec<f64> = random_std().iter().map(|s| 0.3 * s).collect();
    let schedule = Alternation {
        protagonist_iterations: 2,
        adversary_iterations: 1,
        p_attack: 0.5,
        adversary: small(None, Objective::clip(0.2)),
    };
    let task = CartPoleBalance::default();
    let make = |n: usize| Ok(balance_worlds(n));
    let run = || {
        attack::train_alternating(
            small(None, Objective::clip(0.2)),
            &schedule,
            &make,
            &task,
            ActionSpace::left_right(),
            500,
            radius.clone(),
            5 * 256,
            3,
            |_, _| Ok(()),
        )
        .unwrap()
    };
    let one = with_threads(1, run);
    let two = with_threads(2, run);
    let order: Vec<Learner> = one.history.iter().map(|(l, _)| *l).collect();
    use Learner::{Adversary as A, Protagonist as P};
    // 5 protagonist iterations of 256 steps, in phases of 2, with an adversary phase between.
    assert_eq!(order, vec![P, P, A, P, P, A, P]);
    assert_eq!(one.agent, two.agent);
    assert_eq!(one.adversary, two.adversary);
    // The adversary earns the negated reward.
    for (l, it) in &one.history {
        if let (A, Some(r)) = (l, it.mean_return()) {
            assert!(r < 0.0, "adversary return {r}");
        }
    }
}
