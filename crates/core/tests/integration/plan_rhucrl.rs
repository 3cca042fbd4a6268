//! RH-UCRL as receding-horizon control on a model with an adversary input: a point rewarded
//! for standing as far right as it can without falling off an edge at x = 1, pushed right by
//! an adversary. H-UCRL, which ignores the adversary, walks up to the edge and is pushed off;
//! RH-UCRL keeps the adversary's reach as a margin, and a wider one when the model is unsure.

use rfx_core::model::{FitReport, Model, Prediction, Samples};
use rfx_core::plan::{IcemConfig, MpcConfig, RobustMpc, RobustStrategy};
use rfx_core::{Bounds, Error, Task};

/// `Δx = 0.1 a + 0.05 d`, with a constant epistemic std.
struct Pushed {
    std: f64,
}

impl Model for Pushed {
    fn name(&self) -> &'static str {
        "pushed"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(3)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(1)
    }
    fn fit(&mut self, _: Samples<'_>) -> rfx_core::Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, x: &[f64], out: &mut Prediction) -> rfx_core::Result<()> {
        out.resize(x.len() / 3, 1);
        for (r, row) in x.chunks_exact(3).enumerate() {
            out.mean[r] = 0.1 * row[1] + 0.05 * row[2];
            out.epistemic_std[r] = self.std;
        }
        Ok(())
    }
}

/// `x` while `x ≤ 1`, −10 past the edge.
struct Edge;

impl Task for Edge {
    fn name(&self) -> &str {
        "edge"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, obs: &[f64], _: &[f64], out: &mut [f64]) -> rfx_core::Result<()> {
        for (r, x) in out.iter_mut().zip(obs) {
            *r = if *x <= 1.0 { *x } else { -10.0 };
        }
        Ok(())
    }
}

fn controller(strategy: RobustStrategy, seed: u64) -> RobustMpc {
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 10,
            population: 100,
            elites: 10,
            iterations: 5,
            ..Default::default()
        },
        beta: 1.0,
        ..Default::default()
    };
    RobustMpc::new(strategy, config, 1, Bounds::symmetric_unit(1), 1, 3, seed).unwrap()
}

/// 40 steps from x = 0 on the true dynamics `Δx = 0.1 a + 0.05` (the adversary always pushes
/// right, its worst case here); returns (return, largest x).
fn run(strategy: RobustStrategy, model: &Pushed, seed: u64) -> (f64, f64) {
    run_on(strategy, model, &Edge, seed)
}

fn run_on(strategy: RobustStrategy, model: &Pushed, task: &dyn Task, seed: u64) -> (f64, f64) {
    let mut mpc = controller(strategy, seed);
    let (mut x, mut total, mut max) = (0.0_f64, 0.0, 0.0_f64);
    for _ in 0..40 {
        let d = mpc.act(model, &[1.0], &[x], task).unwrap();
        total += task.reward(&[x], &d.action).unwrap();
        x += 0.1 * d.action[0] + 0.05;
        max = max.max(x);
    }
    (total, max)
}

#[test]
fn rh_ucrl_keeps_the_adversary_s_reach_as_a_margin_where_h_ucrl_falls() {
    let exact = Pushed { std: 0.0 };
    for seed in 0..3 {
        let (robust, robust_max) = run(RobustStrategy::RhUcrl, &exact, seed);
        let (naive, naive_max) = run(RobustStrategy::Hucrl, &exact, seed);
        eprintln!(
            "seed {seed}: rh-ucrl {robust:.2} (max x {robust_max:.3}), h-ucrl {naive:.2} (max x {naive_max:.3})"
        );
        assert!(
            robust_max <= 1.0,
            "seed {seed}: RH-UCRL fell off at {robust_max}"
        );
        assert!(
            naive_max > 1.0,
            "seed {seed}: H-UCRL did not fall; the test shows nothing"
        );
        assert!(robust > naive, "seed {seed}: {robust} <= {naive}");
    }
}

#[test]
fn an_unsure_model_lowers_the_pessimistic_value() {
    // The agent stays optimistic about the model (RH-UCRL explores with it); what the
    // model's uncertainty changes is the value the adversary leaves it, which picks the plan.
    let value = |std: f64| {
        controller(RobustStrategy::RhUcrl, 0)
            .act(&Pushed { std }, &[1.0], &[0.5], &Edge)
            .unwrap()
            .value
    };
    let (exact, unsure) = (value(0.0), value(0.05));
    assert!(unsure < exact - 0.5, "exact {exact}, unsure {unsure}");
}

#[test]
fn the_pessimistic_value_is_below_the_optimistic_one() {
    let model = Pushed { std: 0.02 };
    let robust = controller(RobustStrategy::RhUcrl, 0)
        .act(&model, &[1.0], &[0.5], &Edge)
        .unwrap();
    let optimistic = controller(RobustStrategy::Hucrl, 0)
        .act(&model, &[1.0], &[0.5], &Edge)
        .unwrap();
    assert!(
        robust.value < optimistic.value,
        "{} vs {}",
        robust.value,
        optimistic.value
    );
    for name in ["maximin", "best-response"] {
        let s: RobustStrategy = name.parse().unwrap();
        let d = controller(s, 0).act(&model, &[1.0], &[0.5], &Edge).unwrap();
        assert!(d.action[0].abs() <= 1.0 && d.value.is_finite(), "{name}");
    }
}

#[test]
fn epopt_over_every_push_is_domain_randomization() {
    // Both plan on the mean model against the same random constant pushes (drawn from the
    // seed); EPOpt scores the worst fraction of them, so with the fraction at 1 it is domain
    // randomisation, decision for decision.
    let model = Pushed { std: 0.02 };
    let decide = |strategy: RobustStrategy, fraction: f64| {
        let mut mpc = controller(strategy, 4)
            .with_randomization(8, fraction)
            .unwrap();
        (0..5)
            .map(|k| {
                let d = mpc.act(&model, &[1.0], &[0.2 * k as f64], &Edge).unwrap();
                assert!(d.action[0].abs() <= 1.0 && d.value.is_finite());
                (d.action, d.value)
            })
            .collect::<Vec<_>>()
    };
    let dr = decide(RobustStrategy::DomainRandomization, 0.25);
    assert_eq!(decide(RobustStrategy::Epopt, 1.0), dr);
    // Scored on the worst quarter of the pushes, the value the plan is chosen for is lower.
    let epopt = decide(RobustStrategy::Epopt, 0.25);
    for (k, ((_, e), (_, d))) in epopt.iter().zip(&dr).enumerate() {
        assert!(e < d, "step {k}: epopt {e} vs dr {d}");
    }
    let mpc = controller(RobustStrategy::Epopt, 0);
    assert!(mpc.with_randomization(0, 0.25).is_err());
    let mpc = controller(RobustStrategy::Epopt, 0);
    let err = mpc.with_randomization(8, 1.5).err().unwrap();
    assert!(err.to_string().contains("worst_fraction"), "{err}");
}

#[test]
fn bad_settings_are_typed_errors() {
    assert!(matches!(
        "greedy".parse::<RobustStrategy>(),
        Err(Error::UnknownName { .. })
    ));
    let err = RobustMpc::new(
        RobustStrategy::RhUcrl,
        MpcConfig::default(),
        1,
        Bounds::symmetric_unit(1),
        0,
        1,
        0,
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("disturbance_dim"), "{err}");
    let mut mpc = controller(RobustStrategy::RhUcrl, 0);
    // A model without the disturbance input.
    struct NoD;
    impl Model for NoD {
        fn name(&self) -> &'static str {
            "no-d"
        }
        fn input_dim(&self) -> Option<usize> {
            Some(2)
        }
        fn output_dim(&self) -> Option<usize> {
            Some(1)
        }
        fn fit(&mut self, _: Samples<'_>) -> rfx_core::Result<FitReport> {
            Ok(FitReport::default())
        }
        fn predict_into(&self, x: &[f64], out: &mut Prediction) -> rfx_core::Result<()> {
            out.resize(x.len() / 2, 1);
            Ok(())
        }
    }
    let err = mpc.act(&NoD, &[1.0], &[0.0], &Edge).unwrap_err();
    assert!(matches!(err, Error::Dimension { .. }), "{err}");
}

#[test]
fn aggregates_of_runaway_scores_stay_finite() {
    // A rollout that runs away scores -1e300 (see the rollout): the robust aggregates of many
    // such scores must stay finite, or iCEM would refuse them.
    for strategy in [
        RobustStrategy::DomainRandomization,
        RobustStrategy::Epopt,
        RobustStrategy::RhUcrl,
    ] {
        let mut returns = vec![-1e300; 1000];
        let value = strategy.aggregate(&mut returns, 0.1);
        assert!(
            value.is_finite() && value <= -1e299,
            "{strategy:?}: {value}"
        );
    }
}
