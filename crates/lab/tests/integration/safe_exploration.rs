//! Safe exploration of the cart-pole with the shipped `examples/configs/cartpole_safe.toml`
//! (|x| ≤ 2 m; planner penalty and convex-MPC safety filter): for 3 seeds, no exploring
//! episode leaves the limit, where unconstrained OpAX leaves it in its first exploring
//! episode, and the uncertainty left still ends below random exploration's. The planner is
//! smaller than the preset's (population 50, 2 iterations) to keep the test near two minutes
//! in the dev profile on 2 cores; RESULTS.md has the full-size runs.

use rfx_core::explore::{EpisodeMetrics, Event, Explorer, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::plan::Strategy;
use rfx_sim::EnvKind;

use crate::common::example_configs;

const LIMIT: f64 = 2.0;

fn config(strategy: Strategy, seed: u64, safe: bool, episodes: usize) -> ExplorerConfig {
    let base = rfx_lab::preset::Preset::Fast.config(
        EnvKind::CartPole,
        strategy,
        ModelKind::Ensemble,
        6,
        seed,
    );
    let mut c = if safe {
        let path = example_configs().join("cartpole_safe.toml");
        rfx_lab::settings::explorer_file(&path, base)
            .unwrap()
            .into_inner()
    } else {
        base
    };
    c.episodes = episodes;
    c.zero_shot_every = 0;
    c.mpc.icem.population = 50;
    c.mpc.icem.elites = 5;
    c.mpc.icem.iterations = 2;
    c
}

/// The metrics and, per episode, the steps whose cart position left |x| ≤ LIMIT.
fn run(config: ExplorerConfig) -> (Vec<EpisodeMetrics>, Vec<usize>) {
    let env = EnvKind::CartPole;
    let sets = env.evaluation_sets(2000, 77);
    let mut outside = vec![0; config.episodes];
    let mut explorer = Explorer::new(config, env.make().unwrap(), sets, vec![]).unwrap();
    let metrics = explorer
        .run(|e| {
            if let Event::Step { episode, next, .. } = e
                && next[0].abs() > LIMIT
            {
                outside[episode] += 1;
            }
            Ok(())
        })
        .unwrap();
    (metrics, outside)
}

#[test]
fn slow_safe_exploration_keeps_the_cart_on_its_track() {
    let safe_config = config(Strategy::Opax, 0, true, 6);
    let safety = safe_config
        .mpc
        .safety
        .as_ref()
        .expect("the config sets [mpc.safety]");
    assert!(
        safety.filter.is_some(),
        "the config sets [mpc.safety.filter]"
    );
    // The seeds run side by side (results do not depend on threads).
    let runs: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..3)
            .map(|seed| {
                scope.spawn(move || {
                    let safe = run(config(Strategy::Opax, seed, true, 6));
                    let free = run(config(Strategy::Opax, seed, false, 2));
                    let random = run(config(Strategy::Random, seed, false, 6));
                    (seed, safe, free, random)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, (safe, safe_outside), (_, free_outside), (random, _)) in runs {
        let max = |m: &[EpisodeMetrics]| m.last().unwrap().uncertainty[0].1;
        eprintln!(
            "seed {seed}: outside per episode, safe {safe_outside:?}, unconstrained {free_outside:?}; \
             max σ after episode 5, safe {:.3}, random {:.3}; filtered {:?}",
            max(&safe),
            max(&random),
            safe.iter().map(|m| m.interventions).collect::<Vec<_>>()
        );
        // Episode 0 is random, without a model to plan or filter with.
        assert_eq!(
            &safe_outside[1..],
            &[0; 5],
            "seed {seed}: safe exploration left the track limit"
        );
        let counted: Vec<usize> = safe[1..].iter().map(|m| m.violations.unwrap()).collect();
        assert_eq!(counted, vec![0; 5], "the metrics count what the steps show");
        assert!(
            free_outside[1] > 0,
            "seed {seed}: unconstrained OpAX stayed inside anyway; the test shows nothing"
        );
        assert!(
            max(&safe) < max(&random),
            "seed {seed}: safe exploration learnt less than random actions"
        );
    }
}
