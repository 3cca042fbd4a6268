//! Safe planning: with `MpcConfig::safety`, exploration that would drive a state past a limit
//! keeps it inside, with a margin that grows with the model's uncertainty.

use rfx_core::model::{FitReport, Model, Prediction, Samples};
use rfx_core::plan::{IcemConfig, Mpc, MpcConfig, Objective, Safety, Strategy};
use rfx_core::{Bounds, Error};

/// A point that moves by `0.1 u` per step, whose epistemic std grows to the right: the
/// information gain pulls exploration towards large `x`.
struct Rightward {
    std_slope: f64,
}

impl Model for Rightward {
    fn name(&self) -> &'static str {
        "rightward"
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
        for (r, row) in x.chunks_exact(2).enumerate() {
            out.mean[r] = 0.1 * row[1];
            out.epistemic_std[r] = 0.01 + self.std_slope * row[0].max(0.0);
            out.aleatoric_std[r] = 0.01;
        }
        Ok(())
    }
}

fn config(safety: Option<Safety>) -> MpcConfig {
    MpcConfig {
        icem: IcemConfig {
            horizon: 10,
            population: 64,
            elites: 8,
            iterations: 3,
            ..Default::default()
        },
        safety,
        ..Default::default()
    }
}

/// Closed loop on the model's own mean dynamics for `steps`; returns the largest x reached.
fn drive(model: &Rightward, safety: Option<Safety>, steps: usize) -> f64 {
    let mut mpc = Mpc::new(
        Strategy::Mean,
        config(safety),
        1,
        Bounds::symmetric_unit(1),
        3,
    )
    .unwrap();
    let mut x = 0.0_f64;
    let mut max = x;
    for _ in 0..steps {
        let d = mpc
            .act(model, &[1.0], &[x], Objective::InformationGain)
            .unwrap();
        x += 0.1 * d.action[0];
        max = max.max(x);
    }
    max
}

#[test]
fn exploration_stops_short_of_the_limit() {
    let model = Rightward { std_slope: 0.05 };
    let free = drive(&model, None, 40);
    assert!(
        free > 1.5,
        "without a limit the information gain drives x to {free}"
    );
    let safety = Safety::symmetric_limit(1, 0, 1.0);
    let safe = drive(&model, Some(safety), 40);
    assert!(safe <= 1.0, "x reached {safe} past the limit 1");
    assert!(
        safe > 0.5,
        "the limit should not freeze exploration: x only reached {safe}"
    );
}

#[test]
fn the_margin_grows_with_the_uncertainty() {
    // The more uncertain the model near the limit, the earlier the planner stops.
    let limit = Safety {
        beta: 3.0,
        ..Safety::symmetric_limit(1, 0, 1.0)
    };
    let confident = drive(&Rightward { std_slope: 0.001 }, Some(limit.clone()), 40);
    let uncertain = drive(&Rightward { std_slope: 0.05 }, Some(limit), 40);
    assert!(confident <= 1.0 && uncertain <= 1.0);
    assert!(
        uncertain < confident - 0.05,
        "uncertain model stopped at {uncertain}, confident one at {confident}"
    );
}

#[test]
fn bad_safety_settings_are_typed_errors() {
    let bad = |safety: Safety| config(Some(safety)).validate().unwrap_err();
    assert!(matches!(
        bad(Safety {
            beta: -1.0,
            ..Safety::symmetric_limit(1, 0, 1.0)
        }),
        Error::InvalidOption { .. }
    ));
    assert!(matches!(
        bad(Safety {
            penalty: 0.0,
            ..Safety::symmetric_limit(1, 0, 1.0)
        }),
        Error::InvalidOption { .. }
    ));
    let mut nan = Safety::symmetric_limit(1, 0, 1.0);
    nan.constraints[0].coefficients[0] = f64::NAN;
    assert!(matches!(bad(nan), Error::NonFinite { .. }));
    // A constraint of the wrong width is caught against the system's observation size.
    let wide = Safety::symmetric_limit(3, 0, 1.0);
    assert!(matches!(
        wide.validate(Some(1)),
        Err(Error::Dimension { .. })
    ));
}
