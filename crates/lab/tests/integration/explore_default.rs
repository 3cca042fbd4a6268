//! The default preset on the pendulum ensemble, the settings a new user gets: after 6
//! episodes OpAX's model is at least twice as close to the true transitions as random
//! actions' on the reference set, and twice as certain, for 2 seeds. The per-seed values
//! are printed (`-- --nocapture`).

use rfx_core::explore::{EpisodeMetrics, Explorer};
use rfx_core::model::ModelKind;
use rfx_core::plan::Strategy;
use rfx_sim::EnvKind;

fn run(strategy: Strategy, seed: u64) -> Vec<EpisodeMetrics> {
    let env = EnvKind::Pendulum;
    let mut c = rfx_lab::preset::preset(env, strategy, ModelKind::Ensemble, 6, seed);
    c.zero_shot_every = 0;
    let sets = rfx_sim::SystemConfig::default_for(env)
        .evaluation_sets(2000, 77)
        .unwrap();
    let mut explorer = Explorer::new(c, env.make().unwrap(), sets, vec![]).unwrap();
    explorer.run(|_| Ok(())).unwrap()
}

#[test]
fn slow_the_default_preset_explores_the_pendulum_better_than_random() {
    for seed in 0..2 {
        let max = |m: &[EpisodeMetrics]| m.last().unwrap().uncertainty[0].1;
        let error = |m: &[EpisodeMetrics]| m.last().unwrap().mean_error("reference").unwrap();
        let opax = run(Strategy::Opax, seed);
        let random = run(Strategy::Random, seed);
        eprintln!(
            "seed {seed}: after 6 episodes max Σσ_ep opax {:.4}, random {:.4}; mean error \
             opax {:.5}, random {:.5}",
            max(&opax),
            max(&random),
            error(&opax),
            error(&random)
        );
        assert!(
            2.0 * error(&opax) < error(&random),
            "seed {seed}: error opax {:.5}, random {:.5}",
            error(&opax),
            error(&random)
        );
        assert!(
            2.0 * max(&opax) < max(&random),
            "seed {seed}: max σ opax {:.4}, random {:.4}",
            max(&opax),
            max(&random)
        );
    }
}
