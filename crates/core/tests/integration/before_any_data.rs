//! The model before any data, where the reference's uncertainty curves start (their episode
//! 0): a GP's prior reads `Σ_j √initial_variance` at every point; the ensemble's untrained
//! members read the same before and after a run (training never touches them) and depend on
//! the seed.

use rfx_core::explore::{Explorer, ExplorerConfig};
use rfx_core::model::{AnyModel, Ensemble, EnsembleConfig, Model, ModelKind, Prediction};
use rfx_sim::EnvKind;

fn config(kind: ModelKind, seed: u64) -> ExplorerConfig {
    let mut c = ExplorerConfig {
        episodes: 1,
        steps: 30,
        seed,
        zero_shot_every: 0,
        ..Default::default()
    };
    c.model.kind = kind;
    c.model.ensemble.members = 3;
    c.model.ensemble.hidden = vec![16, 16];
    c.model.ensemble.epochs = 2;
    c.model.ensemble.seed = seed;
    c
}

fn explorer(kind: ModelKind, seed: u64) -> Explorer {
    let env = EnvKind::Pendulum;
    Explorer::new(
        config(kind, seed),
        env.make().unwrap(),
        env.evaluation_sets(300, 1),
        vec![],
    )
    .unwrap()
}

#[test]
fn a_gp_before_any_data_is_its_prior() {
    for kind in [ModelKind::Gp, ModelKind::SparseGp] {
        let e = explorer(kind, 0);
        let before = e.before_any_data().unwrap();
        assert_eq!(
            before.iter().map(|b| b.0.as_str()).collect::<Vec<_>>(),
            e.set_names()
        );
        // Three outputs, each with the prior std √1 of the default initial variance.
        for (set, max, mean) in &before {
            assert_eq!((*max, *mean), (3.0, 3.0), "{kind} {set}");
        }
    }
}

#[test]
fn the_untrained_ensemble_is_fixed_by_its_seed_and_untouched_by_training() {
    let mut e = explorer(ModelKind::Ensemble, 0);
    let before = e.before_any_data().unwrap();
    for (set, max, mean) in &before {
        assert!(
            max.is_finite() && *mean > 0.0 && max >= mean,
            "{set}: {max} {mean}"
        );
    }
    e.run(|_| Ok(())).unwrap();
    assert_eq!(e.before_any_data().unwrap(), before);
    let other = explorer(ModelKind::Ensemble, 1).before_any_data().unwrap();
    assert_ne!(other, before);
}

#[test]
fn predicting_before_any_data_checks_its_inputs_and_leaves_the_model_unfitted() {
    let config = EnsembleConfig {
        members: 3,
        hidden: vec![8],
        ..Default::default()
    };
    let untrained = AnyModel::Ensemble(Ensemble::new(config).unwrap());
    let x: Vec<f64> = (0..40).map(|i| (i as f64 * 0.37).sin()).collect();
    let mut p = Prediction::default();
    untrained.predict_before_any_data(4, 3, &x, &mut p).unwrap();
    assert_eq!(p.rows(), 10);
    assert!(p.epistemic_std.iter().all(|s| s.is_finite() && *s > 0.0));
    // The shape is checked.
    assert!(
        untrained
            .predict_before_any_data(3, 3, &x[..10], &mut p)
            .is_err()
    );
    assert!(untrained.predict_before_any_data(0, 3, &x, &mut p).is_err());
    // Unfitted, the model itself still refuses to predict.
    assert!(untrained.predict(&x).is_err());
}
