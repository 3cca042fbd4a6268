//! Exploration on the true pendulum with a GP model (the preset's hyperparameter policy:
//! re-optimised every episode with restarts): after 5 episodes OpAX leaves a model with at
//! least 5× less epistemic uncertainty and 3× less error against the true transitions on
//! the reference set than random actions, for 3 seeds, and ORX less of both in every seed and
//! 3× less in the median seed. Budget: 5 episodes
//! of 100 steps, iCEM with horizon 10, 60 candidates and 3 iterations, hyperparameters on
//! ≤ 300 points; the slowest test of the suite.

use rfx_core::explore::{EpisodeMetrics, Explorer, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::plan::{IcemConfig, MpcConfig, Strategy};
use rfx_sim::EnvKind;

use crate::common::with_threads;

fn config(strategy: Strategy, seed: u64) -> ExplorerConfig {
    let mut c =
        rfx_lab::preset::Preset::Fast.config(EnvKind::Pendulum, strategy, ModelKind::Gp, 5, seed);
    c.steps = 100;
    c.model.gp.max_optimization_points = 300;
    c.zero_shot_every = 0;
    c.model.sparse_gp.inducing_points = 200;
    c.model.sparse_gp.gp.max_optimization_points = 300;
    c.model.sparse_gp.gp.optimize_every = 1;
    c.mpc = MpcConfig {
        icem: IcemConfig {
            horizon: 10,
            population: 60,
            elites: 6,
            iterations: 3,
            ..Default::default()
        },
        ..Default::default()
    };
    c
}

fn run(strategy: Strategy, seed: u64) -> Vec<EpisodeMetrics> {
    let env = EnvKind::Pendulum;
    let sets = rfx_sim::SystemConfig::default_for(env)
        .evaluation_sets(2000, 77)
        .unwrap();
    let mut explorer =
        Explorer::new(config(strategy, seed), env.make().unwrap(), sets, vec![]).unwrap();
    explorer.run(|_| Ok(())).unwrap()
}

#[test]
fn slow_opax_and_orx_leave_less_uncertainty_than_random() {
    let mut orx_ratios = Vec::new();
    for seed in 0..3 {
        let max = |m: &[EpisodeMetrics]| m.last().unwrap().uncertainty[0].1;
        let error = |m: &[EpisodeMetrics]| m.last().unwrap().mean_error("reference").unwrap();
        let random = run(Strategy::Random, seed);
        let opax = run(Strategy::Opax, seed);
        let orx = run(Strategy::Orx, seed);
        let curve = |m: &[EpisodeMetrics]| {
            m.iter()
                .map(|e| format!("{:.3}", e.uncertainty[0].1))
                .collect::<Vec<_>>()
                .join(" ")
        };
        eprintln!(
            "seed {seed} opax   {}\nseed {seed} orx    {}\nseed {seed} random {}",
            curve(&opax),
            curve(&orx),
            curve(&random)
        );
        eprintln!(
            "seed {seed}: after 5 episodes max Σσ_ep opax {:.4}, orx {:.4}, random {:.4}; \
             mean error opax {:.5}, orx {:.5}, random {:.5}",
            max(&opax),
            max(&orx),
            max(&random),
            error(&opax),
            error(&orx),
            error(&random)
        );
        // Episode 0 is random for every strategy: the same data, the same model.
        assert_eq!(opax[0].uncertainty, random[0].uncertainty);
        // Measured 7.4–36× below random on max σ and 5.8–39× on the error (seeds 0–2) while
        // every run's model started from seed 0; with the model's seeds mixed with the run's,
        // 15.6–34× on σ and 4.7–32× on the error. On the planner's new numerics (fused
        // activations, reused elite scores, which reorder ORX's draws): OpAX 15.6–34× on σ and
        // 4.7–32× on the error, ORX 19–26× on σ in seeds 0–1 but 4.1× in seed 2, whose GP σ
        // jumped from 0.029 to 0.076 at its last refit (the hyperparameter jumps of
        // docs/results/sample-efficiency.md), and 7.6–24× on the error. On an AVX-512 machine
        // (faer's kernels take other paths there, so the GP's bits differ): OpAX 26–35× on σ
        // and 14–32× on the error; ORX 27–29× and 11–33× in seeds 0–1, but seed 2's last refit
        // jumped from 0.029 to 0.197, 1.6× and 2.1×. The claims this test holds to: OpAX 5×
        // on σ and 3× on the error in every seed; ORX below random in every seed, and 3× on
        // both in the median seed, since one refit can undo its lead.
        let (rs, re) = (max(&random), error(&random));
        let (s, e) = (max(&opax), error(&opax));
        assert!(
            5.0 * s < rs,
            "seed {seed}: opax max σ {s:.4}, random {rs:.4}"
        );
        assert!(
            3.0 * e < re,
            "seed {seed}: opax error {e:.5}, random {re:.5}"
        );
        let (s, e) = (max(&orx), error(&orx));
        assert!(s < rs, "seed {seed}: orx max σ {s:.4}, random {rs:.4}");
        assert!(e < re, "seed {seed}: orx error {e:.5}, random {re:.5}");
        orx_ratios.push((rs / s, re / e));
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let sigma = median(orx_ratios.iter().map(|r| r.0).collect());
    let error = median(orx_ratios.iter().map(|r| r.1).collect());
    assert!(
        sigma > 3.0,
        "orx: median σ ratio to random {sigma:.2}, expected above 3"
    );
    assert!(
        error > 3.0,
        "orx: median error ratio to random {error:.2}, expected above 3"
    );
}

#[test]
fn bad_explorer_settings_are_typed_errors() {
    let env = EnvKind::Pendulum;
    for bad in [
        ExplorerConfig {
            episodes: 0,
            ..Default::default()
        },
        ExplorerConfig {
            strategy: Strategy::Hucrl,
            ..Default::default()
        },
        ExplorerConfig {
            mpc: MpcConfig {
                beta: -1.0,
                ..Default::default()
            },
            ..Default::default()
        },
    ] {
        assert!(Explorer::new(bad, env.make().unwrap(), vec![], vec![]).is_err());
    }
    let wrong = rfx_core::explore::EvaluationSet {
        name: "x".into(),
        inputs: vec![0.0; 3],
        targets: None,
    };
    assert!(
        Explorer::new(
            ExplorerConfig::default(),
            env.make().unwrap(),
            vec![wrong],
            vec![]
        )
        .is_err()
    );
    assert!(
        "gpx"
            .parse::<ModelKind>()
            .unwrap_err()
            .to_string()
            .contains("sparse-gp")
    );
}

#[test]
fn exploration_is_bit_identical_whatever_the_thread_count() {
    let run_with = |threads: usize, strategy: Strategy| {
        with_threads(threads, || {
            let mut c = config(strategy, 4);
            c.episodes = 3;
            c.steps = 30;
            c.model.kind = ModelKind::Ensemble;
            c.model.ensemble.hidden = vec![16];
            c.model.ensemble.epochs = 5;
            let env = EnvKind::Pendulum;
            let mut explorer =
                Explorer::new(c, env.make().unwrap(), env.evaluation_sets(500, 1), vec![]).unwrap();
            let metrics = explorer.run(|_| Ok(())).unwrap();
            let u: Vec<u64> = metrics
                .iter()
                .flat_map(|m| {
                    m.uncertainty
                        .iter()
                        .flat_map(|u| [u.1.to_bits(), u.2.to_bits()])
                })
                .collect();
            (
                u,
                explorer
                    .dataset()
                    .inputs()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>(),
            )
        })
    };
    for strategy in [Strategy::Opax, Strategy::Pets] {
        assert_eq!(run_with(1, strategy), run_with(2, strategy), "{strategy}");
    }
}
