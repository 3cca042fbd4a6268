//! A model of `(s, a, d) → Δs` learned by exploring `JointInputs` (the pendulum with its
//! disturbance torque as extra action entries) sees the disturbance with the right strength,
//! and RH-UCRL plans with it on the true pendulum.

use rfx_core::explore::Explorer;
use rfx_core::model::ModelKind;
use rfx_core::plan::{IcemConfig, MpcConfig, RobustMpc, RobustStrategy, Strategy};
use rfx_core::{Disturbable, JointInputs, System};
use rfx_sim::{EnvKind, Pendulum, PendulumConfig, PendulumSwingUp};

const BOUND: f64 = 1.0;

fn pendulum() -> Box<dyn Disturbable> {
    Box::new(
        Pendulum::new(PendulumConfig {
            disturbance_bound: BOUND,
            ..Default::default()
        })
        .unwrap(),
    )
}

#[test]
fn the_joint_model_sees_the_disturbance_and_rh_ucrl_plans_with_it() {
    let joint = JointInputs::new(pendulum()).unwrap();
    assert_eq!((joint.action_dim(), joint.agent_dim()), (2, 1));
    let mut config = rfx_lab::preset::Preset::Fast.config(
        EnvKind::Pendulum,
        Strategy::Random,
        ModelKind::Gp,
        2,
        0,
    );
    config.steps = 100;
    config.zero_shot_every = 0;
    let mut explorer = Explorer::new(config, Box::new(joint), vec![], vec![]).unwrap();
    explorer.run(|_| Ok(())).unwrap();
    let alpha = explorer.alpha().to_vec();
    let model = explorer.into_model();
    assert_eq!(model.input_dim(), Some(5));

    // Torque = max_torque · a + BOUND · d: the model's ∂Δθ̇/∂d against ∂Δθ̇/∂a is BOUND / 2.
    let mut jac = Vec::new();
    let ratios: Vec<f64> = [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [-1.0, 0.0, -2.0]]
        .iter()
        .map(|s| {
            let input = [s[0], s[1], s[2], 0.0, 0.0];
            model.mean_jacobian_into(&input, &mut jac).unwrap();
            // Row 2 (Δθ̇), columns 3 (a) and 4 (d).
            jac[2 * 5 + 4] / jac[2 * 5 + 3]
        })
        .collect();
    eprintln!("∂/∂d over ∂/∂a at three states: {ratios:?}");
    for r in &ratios {
        assert!((r - BOUND / 2.0).abs() < 0.1, "∂/∂d over ∂/∂a: {ratios:?}");
    }

    // RH-UCRL's first decision on the true, disturbed pendulum, hanging at rest.
    let mut mpc = RobustMpc::new(
        RobustStrategy::RhUcrl,
        MpcConfig {
            icem: IcemConfig {
                horizon: 10,
                population: 30,
                elites: 5,
                iterations: 2,
                ..Default::default()
            },
            ..Default::default()
        },
        3,
        rfx_core::Bounds::symmetric_unit(1),
        1,
        2,
        0,
    )
    .unwrap();
    let mut truth = pendulum();
    let obs = truth.reset(3).unwrap();
    let d = mpc
        .act(model.as_ref(), &alpha, &obs, &PendulumSwingUp::default())
        .unwrap();
    assert!(d.action[0].abs() <= 1.0 && d.value.is_finite(), "{d:?}");
    truth.step_disturbed(&d.action, &[1.0]).unwrap();
}
