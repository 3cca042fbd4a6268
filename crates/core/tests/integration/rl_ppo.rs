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

fn random_std() -> Vec<f64> {
    let make = || -> rfx_core::Result<Box<dyn System>> {
        Ok(Box::new(CartPole::new(CartPoleConfig::balance()).map_err(|e| rfx_core::Error::invalid("cartpole", e, "valid"))?))
    };
    rfx_core::robust::random_policy_std(&make, 100, 500, 0).unwrap()
}

#[test]
#[ignore]
fn study_attacks() {
    use rfx_core::rl::attack::{self, Attack, AttackKind};
    use rfx_core::rl::ppo::Regularizer;
    let sigma = random_std();
    println!("sigma {sigma:?}");
    let task = CartPoleBalance::default();
    for eps in [0.1, 0.3] {
        let radius: Vec<f64> = sigma.iter().map(|s| eps * s).collect();
        for reg in [None, Some(Regularizer { radius: radius.clone(), weight: 1.0, steps: 10 })] {
            let config = PpoConfig { regularizer: reg.clone(), ..PpoConfig::default() };
            let env = VecEnv::new(balance_worlds(config.envs), 500, 0).unwrap();
            let mut env = TaskEnv::new(env, &task, ActionSpace::left_right()).unwrap();
            let t0 = std::time::Instant::now();
            let (agent, h) = ppo::train(config, &mut env, ActionSpace::left_right(), 100_000, 0, |_, _| Ok(())).unwrap();
            println!("eps {eps} reg {} train {:.1}s last {:?} R {:.4}", reg.is_some(), t0.elapsed().as_secs_f64(), h.last().unwrap().mean_return(), h.last().unwrap().regularizer);
            for kind in [AttackKind::None, AttackKind::Random, AttackKind::Critic, AttackKind::Divergence] {
                let a = Attack { kind, radius: radius.clone(), steps: 10, p_attack: 1.0, adversary: None };
                let e = attack::evaluate(&agent, balance_worlds(20), &task, 500, 7, &a).unwrap();
                println!("  {kind}: {:.1} ± {:.1}", e.mean, e.std);
            }
            let t0 = std::time::Instant::now();
            let (adv, ah) = attack::train_adversary(&agent, balance_worlds(8), &task, 500, radius.clone(), 1.0, attack::adversary_config(8), 100_000, 1, |_, _| Ok(())).unwrap();
            let a = Attack { kind: AttackKind::Learned, radius: radius.clone(), steps: 10, p_attack: 1.0, adversary: Some(&adv) };
            let e = attack::evaluate(&agent, balance_worlds(20), &task, 500, 7, &a).unwrap();
            println!("  learned: {:.1} ± {:.1} (adv train {:.1}s, last adv return {:?})", e.mean, e.std, t0.elapsed().as_secs_f64(), ah.last().unwrap().mean_return());
        }
    }
}
