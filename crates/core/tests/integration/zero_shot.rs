//! Zero-shot control: with a model fitted on plenty of data, planning the swing-up reward on
//! the mean model swings the true pendulum up.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::explore::{ZeroShot, ZeroShotPlanner, solve_zero_shot};
use rfx_core::model::{Model, Samples, SparseGaussianProcess, SparseGpConfig};
use rfx_core::plan::{IcemConfig, MpcConfig};
use rfx_core::{Dataset, System};
use rfx_sim::{EnvKind, Pendulum, PendulumConfig};

#[test]
fn a_well_fitted_model_swings_the_true_pendulum_up() {
    // 1500 one-step transitions from uniform states and actions over the whole reachable set.
    let mut pendulum = Pendulum::new(PendulumConfig::default()).unwrap();
    let mut rng = StdRng::seed_from_u64(0);
    let mut data = Dataset::new(3, 1).unwrap();
    pendulum.reset(0).unwrap();
    for _ in 0..1500 {
        let theta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let speed = rng.random_range(-8.0..8.0);
        let u: f64 = rng.random_range(-1.0..1.0);
        pendulum.set_state(theta, speed).unwrap();
        let obs = [theta.cos(), theta.sin(), speed];
        let next = pendulum.step(&[u]).unwrap();
        data.push(&obs, &[u], &next.observation).unwrap();
    }
    let mut model = SparseGaussianProcess::new(SparseGpConfig {
        inducing_points: 200,
        ..Default::default()
    })
    .unwrap();
    model.fit(Samples::from_dataset(&data).unwrap()).unwrap();
    let mut tasks = EnvKind::Pendulum.zero_shot().unwrap();
    let mut swing_up: ZeroShot = tasks.remove(0);
    assert_eq!(swing_up.task.name(), "swing-up");
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 20,
            population: 100,
            elites: 10,
            iterations: 3,
            ..Default::default()
        },
        ..Default::default()
    };
    let run = solve_zero_shot(
        &model,
        &mut swing_up,
        ZeroShotPlanner::Mean,
        &[1.0; 3],
        &config,
        200,
        3,
    )
    .unwrap();
    eprintln!("zero-shot swing-up return over 200 steps: {:.1}", run.value);
    assert!(run.value > -600.0, "{}", run.value);
    // The visited transitions come back, each with what truly followed it.
    assert_eq!(run.inputs.len(), 200 * 4);
    assert_eq!(run.targets.len(), 200 * 3);
    let (s0, s1) = (&run.inputs[..3], &run.inputs[4..7]);
    for j in 0..3 {
        assert!((s0[j] + run.targets[j] - s1[j]).abs() < 1e-12);
    }
}
