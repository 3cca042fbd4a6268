//! The convex-MPC safety filter on a double integrator whose model is exact: it keeps the
//! proposal while a safe continuation exists, brakes in time when there is none, widens its
//! margin with the model's uncertainty, and handles a start outside the constraints.

use rfx_core::Bounds;
use rfx_core::model::{FitReport, Model, Prediction, Samples};
use rfx_core::plan::{FilterConfig, SafetyFilter, StateConstraint};

const DT: f64 = 0.1;

/// `Δ(x, v) = (v dt, u dt)`, with a constant epistemic std on both.
struct Integrator {
    std: f64,
}

impl Model for Integrator {
    fn name(&self) -> &'static str {
        "integrator"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(3)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(2)
    }
    fn fit(&mut self, _: Samples<'_>) -> rfx_core::Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, x: &[f64], out: &mut Prediction) -> rfx_core::Result<()> {
        out.resize(x.len() / 3, 2);
        for (r, row) in x.chunks_exact(3).enumerate() {
            out.mean[2 * r] = DT * row[1];
            out.mean[2 * r + 1] = DT * row[2];
            out.epistemic_std[2 * r] = self.std;
            out.epistemic_std[2 * r + 1] = self.std;
        }
        Ok(())
    }
}

fn filter() -> SafetyFilter {
    SafetyFilter::new(FilterConfig {
        horizon: 25,
        iterations: 3,
        // Come to rest: |v| ≤ 0.05 at the end of the backup plan.
        terminal: vec![
            StateConstraint::upper(2, 1, 0.05),
            StateConstraint::lower(2, 1, -0.05),
        ],
        ..Default::default()
    })
    .unwrap()
}

/// Runs the filtered closed loop of a proposal that always pushes right, on the model's own
/// dynamics; returns (largest x, interventions).
fn drive(model: &Integrator, beta: f64, steps: usize) -> (f64, usize) {
    let mut f = filter();
    let wall = [StateConstraint::upper(2, 0, 1.0)];
    let bounds = Bounds::symmetric_unit(1);
    let (mut x, mut v) = (0.0_f64, 0.0_f64);
    let (mut max, mut interventions) = (x, 0);
    for _ in 0..steps {
        let out = f
            .project(model, &[1.0, 1.0], &[x, v], &[1.0], &wall, beta, &bounds)
            .unwrap();
        interventions += usize::from(out.intervened);
        let u = out.action[0];
        x += DT * v;
        v += DT * u;
        max = max.max(x);
    }
    (max, interventions)
}

#[test]
fn a_push_towards_a_wall_is_stopped_before_it() {
    let model = Integrator { std: 0.0 };
    let (max, interventions) = drive(&model, 2.0, 80);
    // Unfiltered, 80 steps of full push reach x = 0.5 · 8² = 32.
    assert!(max <= 1.0 + 1e-3, "crossed the wall: max x = {max}");
    assert!(max > 0.8, "stopped needlessly early: max x = {max}");
    assert!(interventions > 0);
}

#[test]
fn a_more_uncertain_model_stops_further_from_the_wall() {
    // The margin is what the model's errors could add by the next step and later: at least
    // β σ = 0.01 in x, so the cart cannot come to rest closer than 0.99. (Much larger stds
    // leave no certifiable backup plan over 25 steps at all; see the infeasible start.)
    let (exact, _) = drive(&Integrator { std: 0.0 }, 2.0, 80);
    let (unsure, _) = drive(&Integrator { std: 0.005 }, 2.0, 80);
    assert!(exact > 0.999, "exact {exact}");
    assert!(
        unsure <= 0.99 + 1e-4,
        "the margin did not grow: exact {exact}, uncertain {unsure}"
    );
    assert!(unsure > 0.5, "stopped needlessly early: {unsure}");
}

#[test]
fn a_safe_proposal_passes_unchanged() {
    let model = Integrator { std: 0.0 };
    let mut f = filter();
    let wall = [StateConstraint::upper(2, 0, 1.0)];
    let out = f
        .project(
            &model,
            &[1.0, 1.0],
            &[0.0, 0.0],
            &[-0.3],
            &wall,
            2.0,
            &Bounds::symmetric_unit(1),
        )
        .unwrap();
    assert!(!out.intervened);
    assert_eq!(out.action, vec![-0.3]);
    assert_eq!(
        out.iterations, 0,
        "a proposal that passes the check needs no QP"
    );
    assert_eq!(out.predicted_violation, 0.0);
}

#[test]
fn a_start_past_the_wall_brakes_at_full_force_and_reports_it() {
    let model = Integrator { std: 0.0 };
    let mut f = filter();
    let wall = [StateConstraint::upper(2, 0, 1.0)];
    let out = f
        .project(
            &model,
            &[1.0, 1.0],
            &[1.2, 0.5],
            &[1.0],
            &wall,
            2.0,
            &Bounds::symmetric_unit(1),
        )
        .unwrap();
    assert!(out.intervened);
    assert!(
        (out.action[0] + 1.0).abs() < 1e-3,
        "action {:?}",
        out.action
    );
    assert!(out.predicted_violation > 0.1);
}

#[test]
fn bad_settings_are_typed_errors() {
    for config in [
        FilterConfig {
            horizon: 0,
            ..Default::default()
        },
        FilterConfig {
            tolerance: -1.0,
            ..Default::default()
        },
        FilterConfig {
            regularisation: f64::NAN,
            ..Default::default()
        },
    ] {
        let err = SafetyFilter::new(config).unwrap_err();
        assert!(
            matches!(err, rfx_core::Error::InvalidOption { .. }),
            "{err}"
        );
    }
    let mut f = filter();
    let model = Integrator { std: 0.0 };
    let wrong = [StateConstraint::upper(3, 0, 1.0)];
    let err = f
        .project(
            &model,
            &[1.0, 1.0],
            &[0.0, 0.0],
            &[0.0],
            &wrong,
            2.0,
            &Bounds::symmetric_unit(1),
        )
        .unwrap_err();
    assert!(matches!(err, rfx_core::Error::Dimension { .. }), "{err}");
    let err = f
        .project(
            &model,
            &[1.0, 1.0],
            &[0.0, 0.0],
            &[f64::NAN],
            &[],
            2.0,
            &Bounds::symmetric_unit(1),
        )
        .unwrap_err();
    assert!(err.to_string().contains("proposal"), "{err}");
}
