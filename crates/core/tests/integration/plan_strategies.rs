//! The strategies differ only in how η is chosen: optimised (opax), uniform (orx), zero (mean).
//! Checked on hand-made models whose uncertainty is known.

use std::sync::Mutex;

use rfx_core::model::{FitReport, Model, Prediction, Samples};
use rfx_core::plan::{Decision, IcemConfig, Mpc, MpcConfig, Objective, Strategy};
use rfx_core::{Bounds, Error, Result};

/// Mean change 0; epistemic std `0.1·exp(s₀)` in both dimensions, aleatoric 0.01: moving
/// s₀ up is what raises future information gain, and only η can move it.
struct Anisotropic;

impl Model for Anisotropic {
    fn name(&self) -> &'static str {
        "anisotropic"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(3)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(2)
    }
    fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        let n = inputs.len() / 3;
        out.resize(n, 2);
        for i in 0..n {
            let s = 0.1 * inputs[3 * i].exp();
            for j in 0..2 {
                out.mean[2 * i + j] = 0.0;
                out.epistemic_std[2 * i + j] = s;
                out.aleatoric_std[2 * i + j] = 0.01;
            }
        }
        Ok(())
    }
}

/// Mean 0, epistemic std 1: a state moves by exactly β·η per step. Records every batch.
struct Recorder(Mutex<Vec<Vec<f64>>>);

impl Model for Recorder {
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(2)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(1)
    }
    fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.0.lock().unwrap().push(inputs.to_vec());
        let n = inputs.len() / 2;
        out.resize(n, 1);
        out.mean.fill(0.0);
        out.epistemic_std.fill(1.0);
        out.aleatoric_std.fill(0.1);
        Ok(())
    }
}

fn mpc(strategy: Strategy, obs: usize, seed: u64) -> Mpc {
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 8,
            population: 200,
            elites: 20,
            iterations: 5,
            ..Default::default()
        },
        beta: 1.0,
        ..Default::default()
    };
    Mpc::new(strategy, config, obs, Bounds::symmetric_unit(1), seed).unwrap()
}

#[test]
fn opax_optimises_eta_and_beats_orx_on_an_anisotropic_model() {
    let start = [0.0, 0.0];
    let mut opax_values = Vec::new();
    let mut orx_values = Vec::new();
    for seed in 0..3 {
        let d = mpc(Strategy::Opax, 2, seed)
            .act(
                &Anisotropic,
                &[1.0, 1.0],
                &start,
                Objective::InformationGain,
            )
            .unwrap();
        assert_eq!(d.eta.len(), 2);
        // Raising s₀ is the only way to more information: η₀ is pushed to its bound.
        assert!(d.eta[0] > 0.8, "seed {seed}: η = {:?}", d.eta);
        opax_values.push(d.value);
        let o = mpc(Strategy::Orx, 2, seed)
            .act(
                &Anisotropic,
                &[1.0, 1.0],
                &start,
                Objective::InformationGain,
            )
            .unwrap();
        assert!(o.eta.is_empty());
        orx_values.push(o.value);
    }
    for (a, b) in opax_values.iter().zip(&orx_values) {
        assert!(a > b, "opax {opax_values:?} vs orx {orx_values:?}");
    }
}

#[test]
fn mean_uses_eta_zero() {
    // With η = 0 and a zero mean the state never moves: the value is H times the reward at
    // the start, whatever the seed or the actions.
    let r0 = 2.0 * 0.5 * (1.0f64 + (0.1f64 / 0.01).powi(2)).ln();
    for seed in 0..3 {
        let d = mpc(Strategy::Mean, 2, seed)
            .act(
                &Anisotropic,
                &[1.0, 1.0],
                &[0.0, 0.0],
                Objective::InformationGain,
            )
            .unwrap();
        assert!(
            (d.value - 8.0 * r0).abs() < 1e-9,
            "{} vs {}",
            d.value,
            8.0 * r0
        );
    }
}

#[test]
fn orx_draws_eta_uniformly_in_the_unit_box() {
    let model = Recorder(Mutex::new(Vec::new()));
    let mut m = mpc(Strategy::Orx, 1, 5);
    m.act(&model, &[1.0], &[0.0], Objective::InformationGain)
        .unwrap();
    let calls = model.0.lock().unwrap();
    // Horizon 8: the second call of each iteration sees the states after one step, s = η.
    let etas: Vec<f64> = calls
        .iter()
        .skip(1)
        .step_by(8)
        .flat_map(|c| c.chunks(2).map(|r| r[0]).collect::<Vec<_>>())
        .collect();
    assert!(etas.len() > 500);
    assert!(etas.iter().all(|e| (-1.0..=1.0).contains(e)));
    let n = etas.len() as f64;
    let mean = etas.iter().sum::<f64>() / n;
    let var = etas.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
    assert!(
        mean.abs() < 0.06 && (var - 1.0 / 3.0).abs() < 0.04,
        "mean {mean}, var {var}"
    );
    let below = etas.iter().filter(|e| **e < -0.5).count() as f64 / n;
    assert!((below - 0.25).abs() < 0.05, "{below}");
}

#[test]
fn strategy_names_and_bad_configurations_are_typed_errors() {
    for s in Strategy::ALL {
        assert_eq!(s.name().parse::<Strategy>().unwrap(), s);
    }
    let err = "greedy".parse::<Strategy>().unwrap_err().to_string();
    assert!(err.contains("opax") && err.contains("random"), "{err}");
    let bad = MpcConfig {
        beta: -1.0,
        ..Default::default()
    };
    assert!(matches!(
        Mpc::new(Strategy::Opax, bad, 2, Bounds::symmetric_unit(1), 0),
        Err(Error::InvalidOption { .. })
    ));
    let bad = MpcConfig {
        icem: IcemConfig {
            horizon: 0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(Mpc::new(Strategy::Opax, bad, 2, Bounds::symmetric_unit(1), 0).is_err());
    // PETS needs members; H-UCRL needs a task.
    let e = mpc(Strategy::Pets, 2, 0)
        .act(
            &Anisotropic,
            &[1.0, 1.0],
            &[0.0, 0.0],
            Objective::InformationGain,
        )
        .unwrap_err();
    assert!(e.to_string().contains("members"), "{e}");
    assert!(
        mpc(Strategy::Hucrl, 2, 0)
            .act(
                &Anisotropic,
                &[1.0, 1.0],
                &[0.0, 0.0],
                Objective::InformationGain
            )
            .is_err()
    );
    assert!(
        mpc(Strategy::Opax, 2, 0)
            .act(
                &Anisotropic,
                &[1.0],
                &[0.0, 0.0],
                Objective::InformationGain
            )
            .is_err()
    );
}

#[test]
fn pets_follows_ensemble_members() {
    use rfx_core::model::{Ensemble, EnsembleConfig};
    let x: Vec<f64> = (0..300)
        .map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0)
        .collect();
    let y: Vec<f64> = x
        .chunks(3)
        .flat_map(|r| [0.1 * r[2], 0.05 * r[0]])
        .collect();
    let mut model = Ensemble::new(EnsembleConfig {
        members: 3,
        hidden: vec![16],
        epochs: 20,
        ..Default::default()
    })
    .unwrap();
    model.fit(Samples::new(&x, &y, 3, 2).unwrap()).unwrap();
    let a = mpc(Strategy::Pets, 2, 1)
        .act(
            &model,
            &[1.0, 1.0],
            &[0.1, -0.2],
            Objective::InformationGain,
        )
        .unwrap();
    let b = mpc(Strategy::Pets, 2, 1)
        .act(
            &model,
            &[1.0, 1.0],
            &[0.1, -0.2],
            Objective::InformationGain,
        )
        .unwrap();
    assert_eq!(
        a,
        Decision {
            seconds: a.seconds,
            ..b.clone()
        }
    );
    assert!(a.value.is_finite() && a.value > 0.0 && a.action[0].abs() <= 1.0);
}

/// Δs = 0.1·a with epistemic std `sigma`: the agent can cancel an adversary when
/// `sigma ≤ 0.1`, not when it is larger.
struct Pushable {
    sigma: f64,
}

impl Model for Pushable {
    fn name(&self) -> &'static str {
        "pushable"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(2)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(1)
    }
    fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        let n = inputs.len() / 2;
        out.resize(n, 1);
        for i in 0..n {
            out.mean[i] = 0.1 * inputs[2 * i + 1];
            out.epistemic_std[i] = self.sigma;
            out.aleatoric_std[i] = 0.01;
        }
        Ok(())
    }
}

/// Reward −s², the task of staying at 0.
struct StayAtZero;

impl rfx_core::Task for StayAtZero {
    fn name(&self) -> &str {
        "stay"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, obs: &[f64], _: &[f64], out: &mut [f64]) -> Result<()> {
        for (o, s) in out.iter_mut().zip(obs) {
            *o = -s * s;
        }
        Ok(())
    }
}

#[test]
fn pessimistic_planning_is_the_worst_case_over_eta() {
    use rfx_core::plan::PessimisticMpc;
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 6,
            population: 100,
            elites: 10,
            iterations: 4,
            ..Default::default()
        },
        ..Default::default()
    };
    let bounds = Bounds::symmetric_unit(1);
    // The agent can cancel any push of 0.05: the max-min value stays near 0 (alternating
    // best responses over 2 rounds leave it slightly below).
    let mut p = PessimisticMpc::new(config.clone(), 1, bounds.clone(), 2, 0).unwrap();
    let weak = p
        .act(&Pushable { sigma: 0.05 }, &[1.0], &[0.0], &StayAtZero)
        .unwrap();
    assert!(weak.value <= 1e-12 && weak.value > -0.15, "{}", weak.value);
    // Pushes of 0.5 overwhelm the agent's 0.1: the worst case is clearly negative, and worse
    // than what the mean model promises (0, by doing nothing).
    let mut p = PessimisticMpc::new(config.clone(), 1, bounds.clone(), 2, 0).unwrap();
    let strong = p
        .act(&Pushable { sigma: 0.5 }, &[1.0], &[0.0], &StayAtZero)
        .unwrap();
    let mean = mpc_with(config.clone(), Strategy::Mean)
        .act(
            &Pushable { sigma: 0.5 },
            &[1.0],
            &[0.0],
            Objective::Task(&StayAtZero),
        )
        .unwrap();
    assert!(
        strong.value < -0.5 && mean.value > -1e-3,
        "pessimistic {} mean {}",
        strong.value,
        mean.value
    );
    // β = 0 removes the adversary's lever: pessimistic equals the mean model.
    let flat = MpcConfig {
        beta: 0.0,
        ..config
    };
    let mut p = PessimisticMpc::new(flat, 1, bounds, 2, 0).unwrap();
    assert!(
        p.act(&Pushable { sigma: 0.5 }, &[1.0], &[0.0], &StayAtZero)
            .unwrap()
            .value
            > -1e-3
    );
}

fn mpc_with(config: MpcConfig, strategy: Strategy) -> Mpc {
    Mpc::new(strategy, config, 1, Bounds::symmetric_unit(1), 0).unwrap()
}

#[test]
fn particles_sample_aleatoric_noise_and_average_their_scores() {
    let model = Recorder(Mutex::new(Vec::new()));
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 8,
            population: 50,
            elites: 5,
            iterations: 1,
            ..Default::default()
        },
        particles: 4,
        sample_aleatoric: true,
        ..Default::default()
    };
    let d = Mpc::new(Strategy::Mean, config, 1, Bounds::symmetric_unit(1), 3)
        .unwrap()
        .act(&model, &[1.0], &[0.0], Objective::InformationGain)
        .unwrap();
    // σ is constant, so every particle scores H·½ln(1 + 1/0.1²): the mean, not the sum.
    let per_step = 0.5 * (1.0f64 + 100.0).ln();
    assert!((d.value - 8.0 * per_step).abs() < 1e-9, "{}", d.value);
    let calls = model.0.lock().unwrap();
    // The second call sees s = σ_al·ε for 4 particles of each of 50 candidates.
    let rows: Vec<&[f64]> = calls[1].chunks(2).collect();
    assert_eq!(rows.len(), 200);
    for c in rows.chunks(4) {
        assert!(
            c.iter().all(|r| r[1] == c[0][1]),
            "one action per candidate"
        );
        assert!(c[0][0] != c[1][0], "particles differ");
    }
    let n = rows.len() as f64;
    let var = rows.iter().map(|r| r[0] * r[0]).sum::<f64>() / n;
    assert!((var.sqrt() - 0.1).abs() < 0.02, "std {}", var.sqrt());
    let bad = MpcConfig {
        particles: 0,
        ..Default::default()
    };
    assert!(matches!(
        Mpc::new(Strategy::Mean, bad, 1, Bounds::symmetric_unit(1), 0),
        Err(Error::InvalidOption { .. })
    ));
}

#[test]
fn identical_particles_are_rolled_out_once() {
    // Without aleatoric samples OpAX's particles of a candidate are the same rollout: the
    // model sees one row per candidate and the decision is that of one particle.
    let decide = |particles: usize| {
        let model = Recorder(Mutex::new(Vec::new()));
        let config = MpcConfig {
            icem: IcemConfig {
                horizon: 4,
                population: 30,
                elites: 3,
                iterations: 2,
                ..Default::default()
            },
            particles,
            ..Default::default()
        };
        let d = Mpc::new(Strategy::Opax, config, 1, Bounds::symmetric_unit(1), 5)
            .unwrap()
            .act(&model, &[1.0], &[0.0], Objective::InformationGain)
            .unwrap();
        let rows = model.0.lock().unwrap()[0].len() / 2;
        (d.action, d.value.to_bits(), rows)
    };
    let one = decide(1);
    assert_eq!(decide(10), one);
    assert_eq!(one.2, 30);
}

#[test]
fn evaluate_scores_plans_as_the_planner_does() {
    let model = Recorder(Mutex::new(Vec::new()));
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 5,
            population: 40,
            elites: 4,
            iterations: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut mpc = Mpc::new(Strategy::Mean, config, 1, Bounds::symmetric_unit(1), 9).unwrap();
    let objective = Objective::Task(&StayAtZero);
    let d = mpc.act(&model, &[1.0], &[0.5], objective).unwrap();
    let scores = mpc
        .evaluate(&model, &[1.0], &[0.5], &d.plan, objective)
        .unwrap();
    assert_eq!(
        scores,
        vec![d.value],
        "the chosen plan scores its decision's value"
    );
    assert!(matches!(
        mpc.evaluate(&model, &[1.0], &[0.5], &d.plan[..4], objective),
        Err(Error::Dimension { .. })
    ));
    let mut bad = d.plan.clone();
    bad[2] = f64::NAN;
    assert!(matches!(
        mpc.evaluate(&model, &[1.0], &[0.5], &bad, objective),
        Err(Error::InvalidOption { .. })
    ));
}

/// `Δs = gain · a` per step (1 state, 1 action), σ_ep 1: a large gain makes large actions run
/// away. Keeps its inputs' scaling as mean 0 and scale 1 and records every batch.
struct Drift {
    gain: f64,
    seen: Mutex<Vec<Vec<f64>>>,
}

impl Model for Drift {
    fn name(&self) -> &'static str {
        "drift"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(2)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(1)
    }
    fn input_scaling(&self) -> Option<(&[f64], &[f64])> {
        Some((&[0.0, 0.0], &[1.0, 1.0]))
    }
    fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.seen.lock().unwrap().push(inputs.to_vec());
        let n = inputs.len() / 2;
        out.resize(n, 1);
        for (m, x) in out.mean.iter_mut().zip(inputs.chunks_exact(2)) {
            *m = self.gain * x[1];
        }
        out.epistemic_std.fill(1.0);
        out.aleatoric_std.fill(0.1);
        Ok(())
    }
}

fn drift_mpc(trust_region: Option<f64>, population: usize) -> Mpc {
    let config = MpcConfig {
        icem: IcemConfig {
            horizon: 3,
            population,
            elites: 4,
            iterations: 2,
            ..Default::default()
        },
        trust_region,
        ..Default::default()
    };
    Mpc::new(Strategy::Mean, config, 1, Bounds::symmetric_unit(1), 4).unwrap()
}

#[test]
fn a_rollout_that_runs_away_scores_worst_and_does_not_fail_the_plan() {
    // One step of 3·10⁹ · 0.5 leaves every physical scale; 3·10⁹ · 0.01 does not.
    let model = Drift {
        gain: 3e9,
        seen: Mutex::new(Vec::new()),
    };
    let mut mpc = drift_mpc(None, 200);
    let ig = Objective::InformationGain;
    let scores = mpc
        .evaluate(
            &model,
            &[1.0],
            &[0.0],
            &[0.01, 0.01, 0.01, 0.5, 0.5, 0.5],
            ig,
        )
        .unwrap();
    assert!(scores[0] > 0.0 && scores[0].is_finite(), "{scores:?}");
    assert_eq!(scores[1], -1e300, "the runaway candidate scores worst");
    // The model never saw the runaway state: the row kept its last one.
    let seen = model.seen.lock().unwrap();
    assert!(seen.iter().flatten().all(|v| v.abs() <= 1e9), "{seen:?}");
    drop(seen);
    // A whole plan on this model succeeds and avoids the actions that run away.
    let d = mpc.act(&model, &[1.0], &[0.0], ig).unwrap();
    assert!(d.value > -1e300, "{}", d.value);
    let path: Vec<f64> = d
        .plan
        .iter()
        .scan(0.0, |s, a| {
            *s += 3e9 * a;
            Some(*s)
        })
        .collect();
    assert!(path.iter().all(|s| s.abs() <= 1e9), "{path:?}");
    // NaN from the model is a runaway too.
    let nan = Drift {
        gain: f64::NAN,
        seen: Mutex::new(Vec::new()),
    };
    let scores = mpc
        .evaluate(&nan, &[1.0], &[0.0], &[0.01, 0.01, 0.01], ig)
        .unwrap();
    assert_eq!(scores, vec![-1e300]);
}

#[test]
fn the_trust_region_keeps_hallucinated_states_near_the_data() {
    // Δs = a: full actions would take the state to 3 in 3 steps; a trust region of 1.5
    // standard deviations (the model's scale is 1) stops it at 1.5.
    let model = Drift {
        gain: 1.0,
        seen: Mutex::new(Vec::new()),
    };
    let ig = Objective::InformationGain;
    drift_mpc(Some(1.5), 40)
        .evaluate(&model, &[1.0], &[0.0], &[1.0, 1.0, 1.0], ig)
        .unwrap();
    let states: Vec<f64> = model.seen.lock().unwrap().iter().map(|b| b[0]).collect();
    assert_eq!(states, vec![0.0, 1.0, 1.5]);
    let unbounded = Drift {
        gain: 1.0,
        seen: Mutex::new(Vec::new()),
    };
    drift_mpc(None, 40)
        .evaluate(&unbounded, &[1.0], &[0.0], &[1.0, 1.0, 1.0], ig)
        .unwrap();
    let states: Vec<f64> = unbounded
        .seen
        .lock()
        .unwrap()
        .iter()
        .map(|b| b[0])
        .collect();
    assert_eq!(states, vec![0.0, 1.0, 2.0]);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let config = MpcConfig {
            trust_region: Some(bad),
            ..Default::default()
        };
        assert!(matches!(
            Mpc::new(Strategy::Mean, config, 1, Bounds::symmetric_unit(1), 0),
            Err(Error::InvalidOption { .. })
        ));
    }
}

/// Δs = a, with an epistemic std equal to the distance from the data at 0 (as an ensemble's
/// grows away from its data), noise 1 and a target scale of 1.
struct Spreading;

impl Model for Spreading {
    fn name(&self) -> &'static str {
        "spreading"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(2)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(1)
    }
    fn output_scale(&self) -> Option<&[f64]> {
        Some(&[1.0])
    }
    fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> {
        Ok(FitReport::default())
    }
    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        let n = inputs.len() / 2;
        out.resize(n, 1);
        for (i, x) in inputs.chunks_exact(2).enumerate() {
            out.mean[i] = x[1];
            out.epistemic_std[i] = x[0].abs();
            out.aleatoric_std[i] = 1.0;
        }
        Ok(())
    }
}

/// A small planner over three steps, for the tests that score given candidates.
fn three_step_config() -> MpcConfig {
    MpcConfig {
        icem: IcemConfig {
            horizon: 3,
            population: 40,
            elites: 4,
            iterations: 2,
            ..Default::default()
        },
        ..Default::default()
    }
}

#[test]
fn the_sigma_cap_makes_going_further_worth_no_more() {
    let score = |cap: Option<f64>| {
        let config = MpcConfig {
            sigma_cap: cap,
            ..three_step_config()
        };
        let mut mpc = Mpc::new(Strategy::Mean, config, 1, Bounds::symmetric_unit(1), 4).unwrap();
        // Full actions reach states 0, 1, 2; half actions 0, 0.5, 1.
        mpc.evaluate(
            &Spreading,
            &[1.0],
            &[0.0],
            &[1.0, 1.0, 1.0, 0.5, 0.5, 0.5],
            Objective::InformationGain,
        )
        .unwrap()
    };
    let free = score(None);
    let gain = |s: f64| 0.5 * (1.0 + s * s).ln();
    assert!(
        (free[0] - (gain(1.0) + gain(2.0))).abs() < 1e-12,
        "{free:?}"
    );
    assert!(free[0] > free[1], "{free:?}");
    // Capped at half a target std, both candidates leave the data as far as counts.
    let capped = score(Some(0.5));
    assert_eq!(capped[0], capped[1]);
    assert!((capped[0] - 2.0 * gain(0.5)).abs() < 1e-12, "{capped:?}");
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let config = MpcConfig {
            sigma_cap: Some(bad),
            ..Default::default()
        };
        assert!(matches!(
            Mpc::new(Strategy::Mean, config, 1, Bounds::symmetric_unit(1), 0),
            Err(Error::InvalidOption { .. })
        ));
    }
}

#[test]
fn the_action_cost_charges_exploration_for_effort_in_the_bounds_units() {
    // Actions in [0, 4]: 2 is no effort, 4 full effort, 3 half.
    let bounds = || Bounds::new(vec![0.0], vec![4.0]).unwrap();
    let score = |cost: f64, objective: Objective<'_>| {
        let config = MpcConfig {
            action_cost: cost,
            ..three_step_config()
        };
        let mut mpc = Mpc::new(Strategy::Mean, config, 1, bounds(), 4).unwrap();
        mpc.evaluate(
            &Spreading,
            &[1.0],
            &[0.0],
            &[4.0, 4.0, 4.0, 3.0, 3.0, 3.0, 2.0, 2.0, 2.0],
            objective,
        )
        .unwrap()
    };
    let free = score(0.0, Objective::InformationGain);
    let charged = score(0.5, Objective::InformationGain);
    for (i, effort) in [3.0, 0.75, 0.0].into_iter().enumerate() {
        assert!(
            (free[i] - charged[i] - 0.5 * effort).abs() < 1e-12,
            "{free:?} {charged:?}"
        );
    }
    // A task's reward is its own.
    assert_eq!(
        score(0.0, Objective::Task(&StayAtZero)),
        score(0.5, Objective::Task(&StayAtZero))
    );
    for bad in [-0.1, f64::NAN, f64::INFINITY] {
        let config = MpcConfig {
            action_cost: bad,
            ..Default::default()
        };
        assert!(matches!(
            Mpc::new(Strategy::Mean, config, 1, bounds(), 0),
            Err(Error::InvalidOption { .. })
        ));
    }
}
