//! What `validate` says about a bad setting: its path from the settings' root, the value and
//! the valid range itself.

use rfx_core::Error;
use rfx_core::explore::ExplorerConfig;
use rfx_core::model::{EnsembleConfig, ModelKind};
use rfx_core::plan::IcemConfig;

/// `(name, value, expected)` of the InvalidOption `config` fails with.
fn invalid(config: &ExplorerConfig) -> (String, String, String) {
    match config.validate() {
        Err(Error::InvalidOption {
            name,
            value,
            expected,
        }) => (name, value, expected),
        other => panic!("expected InvalidOption, got {other:?}"),
    }
}

fn with(f: impl FnOnce(&mut ExplorerConfig)) -> ExplorerConfig {
    let mut c = ExplorerConfig::default();
    f(&mut c);
    c
}

/// A change to the planner's settings.
type Edit = fn(&mut IcemConfig);

#[test]
fn every_icem_range_error_states_the_range() {
    // Each of these printed "expected see IcemConfig's docs for the range".
    let cases: [(Edit, &str, &str, &str); 6] = [
        (|c| c.keep_elites = 2.0, "keep_elites", "2", "[0, 1]"),
        (|c| c.keep_elites = f64::NAN, "keep_elites", "NaN", "[0, 1]"),
        (|c| c.momentum = 1.0, "momentum", "1", "[0, 1)"),
        (|c| c.noise_exponent = -1.0, "noise_exponent", "-1", ">= 0"),
        (|c| c.initial_std = 0.0, "initial_std", "0", "> 0"),
        (
            |c| c.initial_std = f64::INFINITY,
            "initial_std",
            "inf",
            "finite",
        ),
    ];
    for (set, field, value, range) in cases {
        let c = with(|c| set(&mut c.mpc.icem));
        let (name, v, expected) = invalid(&c);
        assert_eq!(name, format!("mpc.icem.{field}"));
        assert_eq!(v, value);
        assert!(expected.contains(range), "{name}: {expected}");
        assert!(!expected.contains("docs"), "{expected}");
    }
}

#[test]
fn nested_settings_are_named_by_their_path() {
    let name = |c: ExplorerConfig| invalid(&c).0;
    assert_eq!(
        name(with(|c| c.zero_shot_mpc.icem.elites = 0)),
        "zero_shot_mpc.icem.elites"
    );
    assert_eq!(name(with(|c| c.mpc.icem.horizon = 0)), "mpc.icem.horizon");
    assert_eq!(
        name(with(|c| c.mpc.icem.population = c.mpc.icem.elites - 1)),
        "mpc.icem.population"
    );
    assert_eq!(name(with(|c| c.mpc.beta = -1.0)), "mpc.beta");
    assert_eq!(
        name(with(|c| c.calibration.levels = vec![0.5, 2.0])),
        "calibration.levels"
    );
    assert_eq!(name(with(|c| c.episodes = 0)), "episodes");
    assert_eq!(name(with(|c| c.steps = 0)), "steps");
    // The model's settings are checked before any run starts, as the family used names them.
    assert_eq!(
        name(with(|c| c.model.ensemble.members = 0)),
        "model.ensemble.members"
    );
    assert_eq!(
        name(with(|c| {
            c.model.kind = ModelKind::SparseGp;
            c.model.sparse_gp.gp.max_jitter = -1.0;
        })),
        "model.sparse_gp.gp.max_jitter"
    );
    // A family not used is not checked.
    assert!(with(|c| c.model.gp.max_jitter = -1.0).validate().is_ok());
}

#[test]
fn holdout_every_one_is_refused_by_name() {
    // It held out every transition, and the fit failed with "training inputs: no data".
    let (name, value, expected) = invalid(&with(|c| c.holdout_every = 1));
    assert_eq!((name.as_str(), value.as_str()), ("holdout_every", "1"));
    assert!(
        expected.contains("0") && expected.contains("at least 2"),
        "{expected}"
    );
    for ok in [0, 2, 5] {
        assert!(with(|c| c.holdout_every = ok).validate().is_ok(), "{ok}");
    }
}

#[test]
fn a_learning_rate_too_large_for_the_weight_decay_names_both() {
    // It was reported as a bad `weight_decay`, which the user had not touched.
    let c = EnsembleConfig {
        learning_rate: 2e4,
        ..Default::default()
    };
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("learning_rate · weight_decay"), "{e}");
    assert!(e.contains("20000 · 0.0001 = 2"), "{e}");
    assert!(e.contains("< 1"), "{e}");
    let c = EnsembleConfig {
        learning_rate: -1.0,
        ..Default::default()
    };
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("invalid learning_rate = -1:"), "{e}");
    let c = EnsembleConfig {
        weight_decay: f64::NAN,
        ..Default::default()
    };
    let e = c.validate().unwrap_err().to_string();
    assert!(e.starts_with("invalid weight_decay = NaN:"), "{e}");
}

#[test]
fn pets_without_members_is_refused_with_the_settings() {
    // It failed only when the first episode planned, after a comparison's other runs.
    use rfx_core::plan::Strategy;
    for kind in [ModelKind::Gp, ModelKind::SparseGp] {
        let c = with(|c| {
            c.strategy = Strategy::Pets;
            c.model.kind = kind;
        });
        let (name, value, expected) = invalid(&c);
        assert_eq!((name.as_str(), value.as_str()), ("strategy", "pets"));
        assert!(
            expected.contains("ensemble") && expected.contains(&format!("'{kind}' has 1")),
            "{expected}"
        );
    }
    let one = with(|c| {
        c.strategy = Strategy::Pets;
        c.model.ensemble.members = 1;
    });
    assert!(invalid(&one).2.contains("'ensemble' has 1"));
    assert!(with(|c| c.strategy = Strategy::Pets).validate().is_ok());
    // The other strategies take any model.
    assert!(with(|c| c.model.kind = ModelKind::Gp).validate().is_ok());
}
