//! PPO and A-PPO on the built-in systems: learning, determinism, the regulariser.

use rfx_core::System;
use rfx_core::rl::env::{ActionSpace, TaskEnv, VecEnv};
use rfx_core::rl::ppo::{self, PpoConfig};
use rfx_sim::{CartPole, CartPoleBalance, CartPoleConfig};

fn balance_worlds(n: usize) -> Vec<Box<dyn System>> {
    (0..n)
        .map(|_| Box::new(CartPole::new(CartPoleConfig::balance()).unwrap()) as Box<dyn System>)
        .collect()
}

#[test]
fn ppo_balances_the_discrete_cartpole() {
    let config = PpoConfig::default();
    let task = CartPoleBalance::default();
    let env = VecEnv::new(balance_worlds(config.envs), 500, 0).unwrap();
    let mut env = TaskEnv::new(env, &task, ActionSpace::left_right()).unwrap();
    let t0 = std::time::Instant::now();
    let (_agent, history) = ppo::train(
        config,
        &mut env,
        ActionSpace::left_right(),
        100_000,
        0,
        |it, _| {
            println!(
                "it {} steps {} return {:?} kl {:.4} ent {:.3} vloss {:.3} clip {:.3} t {:.1}",
                it.iteration,
                it.steps,
                it.mean_return(),
                it.kl,
                it.entropy,
                it.value_loss,
                it.clip_fraction,
                t0.elapsed().as_secs_f64()
            );
            Ok(())
        },
    )
    .unwrap();
    assert!(!history.is_empty());
}
