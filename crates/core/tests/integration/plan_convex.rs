//! Convex MPC: equals finite-horizon LQR on a linear system when no constraint is active,
//! holds active constraints to solver tolerance, handles an infeasible start as documented,
//! and rejects bad settings with typed errors.

use rfx_core::model::{FitReport, Model, Prediction, Samples};
use rfx_core::plan::{ConvexMpc, ConvexMpcConfig, QpStatus, StateConstraint, Tracking};
use rfx_core::{Bounds, Error};

const A: [[f64; 2]; 2] = [[1.0, 0.1], [0.0, 1.0]];
const B: [f64; 2] = [0.005, 0.1];

/// The double integrator `s' = A s + B u`, as a model of `Δs`.
struct Linear;

impl Model for Linear {
    fn name(&self) -> &'static str {
        "linear"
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
            for j in 0..2 {
                let next = A[j][0] * row[0] + A[j][1] * row[1] + B[j] * row[2];
                out.mean[2 * r + j] = next - row[j];
            }
        }
        Ok(())
    }
}

/// First action of finite-horizon LQR with stage cost `s_{t+1}ᵀ Q s_{t+1} + r u_t²`, the last
/// state weighted `w` times more.
fn lqr_first_action(s0: [f64; 2], q: [f64; 2], r: f64, w: f64, h: usize) -> f64 {
    type M = [[f64; 2]; 2];
    let mul = |a: M, b: M| -> M {
        let mut c = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j];
            }
        }
        c
    };
    let t = |a: M| -> M { [[a[0][0], a[1][0]], [a[0][1], a[1][1]]] };
    let mut p: M = [[0.0; 2]; 2];
    let mut k = [0.0; 2];
    for step in (0..h).rev() {
        let weight = if step + 1 == h { w } else { 1.0 };
        let m: M = [
            [p[0][0] + weight * q[0], p[0][1]],
            [p[1][0], p[1][1] + weight * q[1]],
        ];
        let mb = [
            m[0][0] * B[0] + m[0][1] * B[1],
            m[1][0] * B[0] + m[1][1] * B[1],
        ];
        let denom = r + B[0] * mb[0] + B[1] * mb[1];
        let ma = mul(m, A);
        // K = (r + BᵀMB)⁻¹ BᵀMA
        k = [
            (B[0] * ma[0][0] + B[1] * ma[1][0]) / denom,
            (B[0] * ma[0][1] + B[1] * ma[1][1]) / denom,
        ];
        let atma = mul(t(A), ma);
        let atmb = [
            A[0][0] * mb[0] + A[1][0] * mb[1],
            A[0][1] * mb[0] + A[1][1] * mb[1],
        ];
        for i in 0..2 {
            for j in 0..2 {
                p[i][j] = atma[i][j] - atmb[i] * k[j];
            }
        }
    }
    -(k[0] * s0[0] + k[1] * s0[1])
}

fn tracking() -> Tracking {
    Tracking::new(vec![0.0, 0.0], vec![1.0, 0.1], vec![0.05]).unwrap()
}

#[test]
fn equals_lqr_when_no_constraint_is_active() {
    let config = ConvexMpcConfig {
        horizon: 15,
        ..Default::default()
    };
    for s0 in [[0.3, 0.0], [-0.2, 0.4], [0.05, -0.3]] {
        let mut mpc = ConvexMpc::new(config.clone()).unwrap();
        let bounds = Bounds::new(vec![-10.0], vec![10.0]).unwrap();
        let plan = mpc.plan(&Linear, &s0, &tracking(), &[], &bounds).unwrap();
        let lqr = lqr_first_action(s0, [1.0, 0.1], 0.05, config.terminal_weight, 15);
        assert!(
            (plan.action[0] - lqr).abs() < 1e-5,
            "start {s0:?}: convex {} vs LQR {lqr}",
            plan.action[0]
        );
        assert_eq!(plan.status, QpStatus::Solved);
        assert_eq!(plan.max_violation, 0.0);
        assert!(plan.iterations <= 3, "a linear model converges at once");
    }
}

#[test]
fn active_constraints_hold_to_solver_tolerance() {
    let mut mpc = ConvexMpc::new(ConvexMpcConfig::default()).unwrap();
    // The LQR action from s = (1, 0) is far below −0.2: the box is active.
    let tight = Bounds::new(vec![-0.2], vec![0.2]).unwrap();
    let plan = mpc
        .plan(&Linear, &[1.0, 0.0], &tracking(), &[], &tight)
        .unwrap();
    assert!((plan.action[0] + 0.2).abs() < 1e-6, "{}", plan.action[0]);
    assert!(plan.actions.iter().all(|u| u.abs() <= 0.2 + 1e-9));

    // A speed limit v ≥ −0.3 the unconstrained plan would break.
    let mut free = ConvexMpc::new(ConvexMpcConfig::default()).unwrap();
    let wide = Bounds::new(vec![-5.0], vec![5.0]).unwrap();
    let unconstrained = free
        .plan(&Linear, &[1.0, 0.0], &tracking(), &[], &wide)
        .unwrap();
    let min_speed = |states: &[f64]| states.chunks(2).map(|s| s[1]).fold(f64::MAX, f64::min);
    assert!(min_speed(&unconstrained.states) < -0.35);
    let limit = StateConstraint::lower(2, 1, -0.3);
    let mut mpc = ConvexMpc::new(ConvexMpcConfig::default()).unwrap();
    let plan = mpc
        .plan(&Linear, &[1.0, 0.0], &tracking(), &[limit], &wide)
        .unwrap();
    let v = min_speed(&plan.states);
    assert!(v >= -0.3 - 1e-6, "speed {v} breaks the limit");
    assert!(v < -0.3 + 1e-3, "the limit should be active, min speed {v}");
    assert!(plan.max_violation < 1e-6);
}

#[test]
fn an_infeasible_start_gets_the_fastest_way_back() {
    // Already at v = −1 against v ≥ −0.3: no plan can satisfy the first steps.
    let limit = StateConstraint::lower(2, 1, -0.3);
    let mut mpc = ConvexMpc::new(ConvexMpcConfig::default()).unwrap();
    let bounds = Bounds::symmetric_unit(1);
    let plan = mpc
        .plan(
            &Linear,
            &[0.0, -1.0],
            &tracking(),
            std::slice::from_ref(&limit),
            &bounds,
        )
        .unwrap();
    assert!(plan.max_violation > 0.5, "{}", plan.max_violation);
    assert!(
        (plan.action[0] - 1.0).abs() < 1e-6,
        "full push back: {}",
        plan.action[0]
    );
    // Speed recovers as fast as the action bound allows: 0.1 per step.
    let speeds: Vec<f64> = plan.states.chunks(2).map(|s| s[1]).collect();
    assert!((speeds[1] - (-0.9)).abs() < 1e-6 && (speeds[7] + 0.3).abs() < 1e-6);
}

#[test]
fn the_warm_start_is_the_previous_plan_shifted() {
    let mut mpc = ConvexMpc::new(ConvexMpcConfig::default()).unwrap();
    let bounds = Bounds::symmetric_unit(1);
    let first = mpc
        .plan(&Linear, &[0.5, 0.0], &tracking(), &[], &bounds)
        .unwrap();
    let next_state = [first.states[2], first.states[3]];
    let second = mpc
        .plan(&Linear, &next_state, &tracking(), &[], &bounds)
        .unwrap();
    // Principle of optimality on a linear model: the rest of the first plan is (nearly) the
    // second plan, so its warm start converges in fewer iterations.
    assert!((second.action[0] - first.actions[1]).abs() < 0.02);
    assert!(second.iterations <= first.iterations);
}

#[test]
fn bad_settings_are_typed_errors() {
    let bad = |config: ConvexMpcConfig| ConvexMpc::new(config).unwrap_err();
    assert!(matches!(
        bad(ConvexMpcConfig {
            horizon: 0,
            ..Default::default()
        }),
        Error::InvalidOption { .. }
    ));
    assert!(matches!(
        bad(ConvexMpcConfig {
            trust_region: -1.0,
            ..Default::default()
        }),
        Error::InvalidOption { .. }
    ));
    assert!(Tracking::new(vec![0.0], vec![1.0, 1.0], vec![1.0]).is_err());
    assert!(Tracking::new(vec![0.0], vec![-1.0], vec![1.0]).is_err());
    assert!(Tracking::new(vec![0.0], vec![1.0], vec![0.0]).is_err());
    let mut mpc = ConvexMpc::new(ConvexMpcConfig::default()).unwrap();
    let bounds = Bounds::symmetric_unit(1);
    // Wrong state width for the model.
    assert!(matches!(
        mpc.plan(&Linear, &[0.0, 0.0, 0.0], &tracking(), &[], &bounds),
        Err(Error::Dimension { .. })
    ));
    // NaN state, unbounded actions, a constraint of the wrong width.
    assert!(
        mpc.plan(&Linear, &[f64::NAN, 0.0], &tracking(), &[], &bounds)
            .is_err()
    );
    assert!(
        mpc.plan(
            &Linear,
            &[0.0, 0.0],
            &tracking(),
            &[],
            &Bounds::unbounded(1)
        )
        .is_err()
    );
    let wrong = StateConstraint::upper(3, 0, 1.0);
    assert!(matches!(
        mpc.plan(&Linear, &[0.0, 0.0], &tracking(), &[wrong], &bounds),
        Err(Error::Dimension { .. })
    ));
}
