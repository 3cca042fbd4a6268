//! Sizes a user sets that this machine cannot hold are refused with `Error::Memory` naming
//! the setting, before anything is allocated. None of these tests
//! allocates more than a few kilobytes: a test that regressed would abort instead.
//!
//! The "more than this machine has" cases need the machine's memory (Linux's MemTotal); the
//! overflow cases hold everywhere.

use rfx_core::Error;
use rfx_core::explore::{EvaluationSet, Explorer, ExplorerConfig};
use rfx_core::model::{
    Ensemble, EnsembleConfig, GaussianProcess, GpConfig, Model, ModelKind, Samples,
    SparseGaussianProcess, SparseGpConfig,
};
use rfx_core::plan::{Icem, IcemConfig};
use rfx_sim::{Pendulum, PendulumConfig};

/// The error's setting text and message; panics on any other outcome.
fn memory_error<T>(result: rfx_core::Result<T>) -> (String, String) {
    match result {
        Err(e @ Error::Memory { .. }) => {
            let message = e.to_string();
            let Error::Memory { setting, .. } = e else {
                unreachable!()
            };
            (setting, message)
        }
        Err(other) => panic!("expected a memory error, got: {other}"),
        Ok(_) => panic!("expected a memory error, got Ok"),
    }
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn a_billion_episodes_are_refused_naming_episodes_and_steps() {
    let config = ExplorerConfig {
        episodes: 1_000_000_000,
        ..Default::default()
    };
    let (setting, message) = memory_error(config.validate());
    assert!(
        setting.starts_with("episodes × steps = 1000000000 × 200"),
        "{setting}"
    );
    assert!(message.contains("of memory; this machine has"), "{message}");
    // Explorer::new refuses it too, with the system's real sizes.
    let system = Box::new(Pendulum::new(PendulumConfig::default()).unwrap());
    memory_error(Explorer::new(config, system, vec![], vec![]));
}

#[test]
fn episodes_times_steps_that_overflow_are_refused_everywhere() {
    let config = ExplorerConfig {
        episodes: usize::MAX / 2,
        steps: 4,
        ..Default::default()
    };
    let (_, message) = memory_error(config.validate());
    assert!(message.contains("overflows"), "{message}");
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn a_huge_icem_horizon_is_refused_before_its_noise_tables() {
    let mut config = ExplorerConfig::default();
    config.mpc.icem.horizon = 100_000_000;
    let (setting, _) = memory_error(config.validate());
    assert!(
        setting.starts_with("icem colored-noise tables"),
        "{setting}"
    );
    let icem = IcemConfig {
        horizon: 100_000_000,
        ..Default::default()
    };
    memory_error(Icem::new(icem, vec![-1.0], vec![1.0], 0));
    // The zero-shot planner's settings are checked when there are tasks to plan.
    let mut zero_shot = ExplorerConfig::default();
    zero_shot.zero_shot_mpc.icem.population = 1 << 40;
    zero_shot.validate().unwrap();
    let (setting, _) = memory_error(zero_shot.footprint(3, 1, 0, 1).check());
    assert!(setting.contains("population ×"), "{setting}");
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn huge_particles_and_evaluation_sets_are_counted() {
    let mut config = ExplorerConfig::default();
    config.mpc.particles = 1 << 40;
    let (setting, _) = memory_error(config.validate());
    assert!(
        setting.starts_with("mpc icem population × particles"),
        "{setting}"
    );
    // The evaluation set is the caller's; its prediction is counted with the real sizes.
    let small = ExplorerConfig::default();
    small.footprint(3, 1, 10_000, 1).check().unwrap();
    memory_error(small.footprint(3, 1, 1 << 40, 0).check());
    let sets = vec![EvaluationSet {
        name: "ok".into(),
        inputs: vec![0.0; 4 * 10],
        targets: None,
    }];
    let system = Box::new(Pendulum::new(PendulumConfig::default()).unwrap());
    Explorer::new(small, system, sets, vec![]).unwrap();
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn an_ensemble_too_large_for_this_machine_is_refused_when_built() {
    let (setting, message) = memory_error(Ensemble::new(EnsembleConfig {
        hidden: vec![1_000_000_000_000],
        ..Default::default()
    }));
    assert!(setting.contains("hidden = [1000000000000]"), "{setting}");
    assert!(message.contains("TiB of memory"), "{message}");
    let (setting, _) = memory_error(Ensemble::new(EnsembleConfig {
        members: 1_000_000_000_000,
        ..Default::default()
    }));
    assert!(
        setting.starts_with("ensemble members × parameters per member"),
        "{setting}"
    );
    assert!(setting.contains("= 1000000000000 × "), "{setting}");
}

#[test]
fn ensemble_widths_that_overflow_are_refused_everywhere() {
    let (_, message) = memory_error(Ensemble::new(EnsembleConfig {
        hidden: vec![usize::MAX / 2, usize::MAX / 2],
        ..Default::default()
    }));
    assert!(message.contains("hidden = ["), "{message}");
    assert!(message.contains("overflows"), "{message}");
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn an_ensemble_is_checked_again_with_the_data_it_is_fitted_on() {
    // Fits for one input; 2^20 inputs wide needs 2^20 × 2^20 first-layer weights per member.
    let config = EnsembleConfig {
        members: 2,
        hidden: vec![1 << 20],
        epochs: 1,
        ..Default::default()
    };
    let mut model = Ensemble::new(config).unwrap();
    let x = vec![0.5; 1 << 20];
    let y = vec![1.0];
    let (setting, _) = memory_error(model.fit(Samples::new(&x, &y, 1 << 20, 1).unwrap()));
    assert!(
        setting.starts_with("ensemble members × parameters"),
        "{setting}"
    );
    assert!(
        model.input_dim().is_none(),
        "a refused fit leaves the model as it was"
    );
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn an_exact_gp_on_too_many_rows_is_refused_before_its_kernel_matrix() {
    // 2^22 rows need 2^44 kernel entries (128 TiB); the data itself is 64 MiB.
    let n = 1 << 22;
    let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let y = vec![0.0; n];
    let mut gp = GaussianProcess::new(GpConfig::default()).unwrap();
    let (setting, _) = memory_error(gp.fit(Samples::new(&x, &y, 1, 1).unwrap()));
    assert_eq!(
        setting,
        format!(
            "gp training rows² × outputs = {n} × {n} × 1 = {} kernel entries",
            n * n
        )
    );
    // The sparse GP holds n × M and M² instead: 2^22 rows and inducing points are refused.
    let mut sparse = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: n,
        ..Default::default()
    })
    .unwrap();
    let (setting, _) = memory_error(sparse.fit(Samples::new(&x, &y, 1, 1).unwrap()));
    assert!(
        setting.starts_with("sparse gp inducing_points² × outputs × 2 = 4194304 × 4194304"),
        "{setting}"
    );
    // An explorer with a GP counts its training rows² up front.
    let mut config = ExplorerConfig {
        episodes: 500,
        steps: 10_000,
        ..Default::default()
    };
    config.model.kind = ModelKind::Gp;
    let (setting, _) = memory_error(config.validate());
    assert!(
        setting.starts_with("gp training rows² × outputs"),
        "{setting}"
    );
}

#[test]
fn the_defaults_pass_every_check() {
    ExplorerConfig::default().validate().unwrap();
    ExplorerConfig::default()
        .footprint(4, 1, 10_000, 3)
        .check()
        .unwrap();
    Ensemble::new(EnsembleConfig::default()).unwrap();
    Icem::new(IcemConfig::default(), vec![-1.0], vec![1.0], 0).unwrap();
}

#[test]
fn an_lbfgs_memory_beyond_its_iterations_allocates_nothing() {
    // `optimizer.memory` sized a buffer of that many values; the history never holds more
    // pairs than iterations, so a huge value must fit as well as the default.
    let x: Vec<f64> = (0..20).map(|i| i as f64 / 10.0).collect();
    let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
    let mut config = GpConfig::default();
    config.optimizer.memory = 1 << 50;
    let mut huge = GaussianProcess::new(config).unwrap();
    huge.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    assert!(huge.predict(&x).unwrap().mean.iter().all(|v| v.is_finite()));
}

#[test]
fn hucrl_is_counted_as_a_planner_over_actions_and_eta() {
    // H-UCRL optimises η beside the actions, as OpAX does: its exploration planner is OpAX's
    // size, larger than the mean model's over actions alone.
    let total = |strategy, task: Option<&str>| {
        let c = ExplorerConfig {
            strategy,
            exploration_task: task.map(String::from),
            zero_shot_every: 0,
            ..Default::default()
        };
        c.validate().unwrap();
        c.footprint(3, 1, 1000, 2).total().unwrap()
    };
    let hucrl = total(rfx_core::plan::Strategy::Hucrl, Some("keep-down"));
    assert_eq!(hucrl, total(rfx_core::plan::Strategy::Opax, None));
    assert!(hucrl > total(rfx_core::plan::Strategy::Mean, None));
}
