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
    // Measured −369 on this data. The paper's random-exploration model swings up to ≈ −420;
    // a model fitted on the whole reachable set must do better than that.
    assert!(run.value > -420.0, "{}", run.value);
    // The visited transitions come back, each with what truly followed it.
    assert_eq!(run.inputs.len(), 200 * 4);
    assert_eq!(run.targets.len(), 200 * 3);
    let (s0, s1) = (&run.inputs[..3], &run.inputs[4..7]);
    for j in 0..3 {
        assert!((s0[j] + run.targets[j] - s1[j]).abs() < 1e-12);
    }
}

/// The mean model's return of `plan` from `start`: `Σ_k r(ŝ_k, a_k)`, `ŝ_{k+1} = ŝ_k + μ`.
fn mean_model_return(
    model: &dyn Model,
    task: &dyn rfx_core::Task,
    start: &[f64],
    plan: &[f64],
) -> f64 {
    let mut state = start.to_vec();
    let mut total = 0.0;
    let mut p = rfx_core::Prediction::default();
    for a in plan.chunks_exact(1) {
        total += task.reward(&state, a).unwrap();
        let input: Vec<f64> = state.iter().chain(a).copied().collect();
        model.predict_into(&input, &mut p).unwrap();
        state.iter_mut().zip(&p.mean).for_each(|(s, m)| *s += m);
    }
    total
}

#[test]
fn zero_shot_runs_record_each_steps_plan_and_what_it_was_predicted_to_return() {
    // A GP on 40 transitions from anywhere: uncertain enough for the adversary to matter.
    let mut pendulum = Pendulum::new(PendulumConfig::default()).unwrap();
    let mut rng = StdRng::seed_from_u64(1);
    let mut data = Dataset::new(3, 1).unwrap();
    pendulum.reset(0).unwrap();
    for _ in 0..40 {
        let theta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let speed = rng.random_range(-8.0..8.0);
        let u: f64 = rng.random_range(-1.0..1.0);
        pendulum.set_state(theta, speed).unwrap();
        let next = pendulum.step(&[u]).unwrap();
        data.push(&[theta.cos(), theta.sin(), speed], &[u], &next.observation)
            .unwrap();
    }
    let mut model = rfx_core::model::GaussianProcess::new(Default::default()).unwrap();
    model.fit(Samples::from_dataset(&data).unwrap()).unwrap();
    let (steps, horizon) = (30, 10);
    let config = |beta| MpcConfig {
        icem: IcemConfig {
            horizon,
            population: 60,
            elites: 6,
            iterations: 3,
            ..Default::default()
        },
        beta,
        ..Default::default()
    };
    let solve = |planner, beta| {
        let mut swing_up = EnvKind::Pendulum.zero_shot().unwrap().remove(0);
        let run = solve_zero_shot(
            &model,
            &mut swing_up,
            planner,
            &[1.0; 3],
            &config(beta),
            steps,
            7,
        )
        .unwrap();
        (run, swing_up.task)
    };
    let (mean, task) = solve(ZeroShotPlanner::Mean, 1.0);
    let (flat, _) = solve(ZeroShotPlanner::Pessimistic, 0.0);
    let (pessimistic, _) = solve(ZeroShotPlanner::Pessimistic, 3.0);
    for (name, run) in [
        ("mean", &mean),
        ("flat", &flat),
        ("pessimistic", &pessimistic),
    ] {
        assert_eq!(run.predicted.len(), steps, "{name}");
        assert_eq!(run.rewards.len(), steps, "{name}");
        assert_eq!(run.plans.len(), steps * horizon, "{name}");
        assert_eq!((run.horizon, run.terminated), (horizon, false), "{name}");
        assert_eq!(run.rewards.iter().sum::<f64>(), run.value, "{name}");
        for t in 0..steps {
            // The plan's first action is the one executed.
            assert_eq!(
                run.plans[t * horizon],
                run.inputs[t * 4 + 3],
                "{name} t={t}"
            );
        }
        let check = run.window_check().unwrap();
        assert_eq!(check.windows, steps - horizon + 1, "{name}");
    }
    // On the mean model, and pessimistically with β = 0 (η has no lever), each recorded value
    // is the mean model's return of the recorded plan from that step's state.
    for (name, run) in [("mean", &mean), ("flat", &flat)] {
        for t in 0..steps {
            let plan = &run.plans[t * horizon..(t + 1) * horizon];
            let v = mean_model_return(&model, task.as_ref(), &run.inputs[t * 4..t * 4 + 3], plan);
            let p = run.predicted[t];
            assert!(
                (v - p).abs() < 1e-9 * (1.0 + v.abs()),
                "{name} t={t}: {p} vs {v}"
            );
        }
    }
    // With β = 3 (a wide confidence set) the adversary pushes the predicted values down: below
    // the mean model's value of the same plans from the same states, and below what the mean
    // planner predicted on its own run.
    let own = (0..steps)
        .map(|t| {
            let plan = &pessimistic.plans[t * horizon..(t + 1) * horizon];
            let start = &pessimistic.inputs[t * 4..t * 4 + 3];
            mean_model_return(&model, task.as_ref(), start, plan)
        })
        .sum::<f64>()
        / steps as f64;
    let predicted = pessimistic.predicted.iter().sum::<f64>() / steps as f64;
    assert!(
        predicted < own,
        "pessimistic {predicted}, its plans on the mean {own}"
    );
    let (m, p) = (
        mean.window_check().unwrap(),
        pessimistic.window_check().unwrap(),
    );
    assert!(
        p.mean_predicted < m.mean_predicted,
        "pessimistic {} mean {}",
        p.mean_predicted,
        m.mean_predicted
    );
}
