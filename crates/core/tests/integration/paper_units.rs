//! σ in the reference's units: each output's σ_ep divided by the standard deviation of that
//! output over the training targets, summed.

use rfx_core::explore::{EvaluationSet, Explorer, ExplorerConfig, column_std};
use rfx_core::model::ModelKind;
use rfx_core::plan::IcemConfig;
use rfx_sim::{Pendulum, PendulumConfig};

#[test]
fn paper_unit_sigma_is_raw_sigma_over_the_training_targets_std() {
    let mut config = ExplorerConfig {
        episodes: 2,
        steps: 30,
        zero_shot_every: 0,
        ..Default::default()
    };
    config.model.kind = ModelKind::Gp;
    config.mpc.icem = IcemConfig {
        horizon: 4,
        population: 12,
        elites: 3,
        iterations: 1,
        ..Default::default()
    };
    let inputs: Vec<f64> = (0..50)
        .flat_map(|i| {
            let th = -3.0 + 0.12 * i as f64;
            [th.cos(), th.sin(), 0.5 - 0.02 * i as f64, 0.3]
        })
        .collect();
    let set = EvaluationSet {
        name: "line".into(),
        inputs: inputs.clone(),
        targets: None,
    };
    let system = Box::new(Pendulum::new(PendulumConfig::default()).unwrap());
    let mut explorer = Explorer::new(config, system, vec![set], vec![]).unwrap();
    let metrics = explorer.run(|_| Ok(())).unwrap();
    let last = metrics.last().unwrap();

    // Recomputed from the final model and the final training set.
    let std = column_std(explorer.dataset().targets(), 3);
    assert_eq!(last.target_std, std);
    let p = explorer.model().predict(&inputs).unwrap();
    let raw: Vec<f64> = p.epistemic_std.chunks(3).map(|r| r.iter().sum()).collect();
    let paper: Vec<f64> = p
        .epistemic_std
        .chunks(3)
        .map(|r| r.iter().zip(&std).map(|(s, t)| s / t).sum())
        .collect();
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    assert_eq!(last.uncertainty[0].1, max(&raw));
    assert_eq!(last.uncertainty_normalized[0].1, max(&paper));
    let mean = paper.iter().sum::<f64>() / paper.len() as f64;
    assert_eq!(last.uncertainty_normalized[0].2, mean);
    // The targets' spread is far from 1 here, so the two units differ.
    assert!(std.iter().all(|s| (s - 1.0).abs() > 0.05), "{std:?}");

    // The standard deviation itself: population (1/n), per column.
    assert_eq!(column_std(&[1.0, 10.0, 3.0, 10.0], 2), [1.0, 1e-12]);
}
