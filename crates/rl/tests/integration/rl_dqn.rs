//! DQN and Double DQN on the discrete cart-pole: learning within a stated budget,
//! determinism across thread counts, typed errors for bad settings.

use rfx_rl::attack::Attack;
use rfx_rl::dqn::{self, DqnConfig, QAgent};
use rfx_rl::env::{ActionSpace, TaskEnv, VecEnv};
use rfx_sim::CartPoleBalance;

use crate::common::with_threads;
use crate::rl_ppo::{balance_worlds, greedy_return};

fn train(config: DqnConfig, steps: u64, seed: u64) -> QAgent {
    let task = CartPoleBalance::default();
    let env = VecEnv::new(balance_worlds(config.envs), 500, seed).unwrap();
    let mut env = TaskEnv::new(env, &task, ActionSpace::left_right()).unwrap();
    dqn::train(
        config,
        &mut env,
        ActionSpace::left_right(),
        steps,
        10_000,
        seed,
        |_, _| Ok(()),
    )
    .unwrap()
    .0
}

/// Budget: 100 000 steps with the source document's DDQN table (one world, a minibatch of
/// 32 per step), for both targets.
#[test]
fn dqn_and_double_dqn_balance_the_discrete_cartpole() {
    for double in [false, true] {
        let agent = train(
            DqnConfig {
                double,
                ..DqnConfig::default()
            },
            100_000,
            0,
        );
        let r = greedy_return(&agent, &Attack::none(5));
        assert!(
            r >= 475.0,
            "double {double}: mean return {r} of 20 greedy episodes"
        );
    }
}

#[test]
fn same_seed_same_q_network_at_one_and_two_threads() {
    let config = DqnConfig {
        envs: 2,
        learning_starts: 200,
        buffer: 1000,
        ..DqnConfig::default()
    };
    let run = || train(config.clone(), 1500, 4);
    assert_eq!(with_threads(1, run), with_threads(2, run));
}

#[test]
fn bad_settings_are_typed_errors_naming_the_setting() {
    let task = CartPoleBalance::default();
    let check = |config: DqnConfig, space: ActionSpace, needle: &str| {
        let env = VecEnv::new(balance_worlds(config.envs.max(1)), 500, 0).unwrap();
        let mut env = TaskEnv::new(env, &task, ActionSpace::left_right()).unwrap();
        let err = dqn::train(config, &mut env, space, 100, 100, 0, |_, _| Ok(()))
            .expect_err("an invalid configuration");
        let text = err.to_string();
        assert!(text.contains(needle), "`{text}` should name `{needle}`");
    };
    let base = DqnConfig::default();
    let lr = ActionSpace::left_right;
    check(
        DqnConfig {
            minibatch: 64,
            buffer: 32,
            ..base.clone()
        },
        lr(),
        "minibatch",
    );
    check(
        DqnConfig {
            gamma: 1.01,
            ..base.clone()
        },
        lr(),
        "gamma",
    );
    check(
        DqnConfig {
            tau: 0.0,
            ..base.clone()
        },
        lr(),
        "tau",
    );
    check(
        DqnConfig {
            hidden: vec![0],
            ..base.clone()
        },
        lr(),
        "hidden",
    );
    check(base, ActionSpace::continuous(1).unwrap(), "discrete");
}
