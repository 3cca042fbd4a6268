//! Calibration on forecasts: with `calibration_data = "forecast"` every transition trains,
//! and α is fitted on the latest episodes' transitions as the model that chose them
//! predicted them (the predictions each step reports), not on data the model has seen.

use rfx_core::explore::{CalibrationData, Event, Explorer, ExplorerConfig};
use rfx_core::model::Prediction;
use rfx_core::model::calibrate::calibrate;
use rfx_sim::EnvKind;

fn config(window: usize) -> ExplorerConfig {
    let mut c = ExplorerConfig {
        episodes: 5,
        steps: 40,
        zero_shot_every: 0,
        holdout_every: 0,
        calibration_data: CalibrationData::Forecast,
        forecast_episodes: window,
        ..Default::default()
    };
    c.model.ensemble.members = 3;
    c.model.ensemble.hidden = vec![16, 16];
    c.model.ensemble.epochs = 5;
    c.mpc.icem.population = 16;
    c.mpc.icem.elites = 4;
    c.mpc.icem.iterations = 1;
    c.mpc.icem.horizon = 5;
    c
}

/// One episode's reported forecasts: rows of (mean, epistemic std) and the true Δs.
#[derive(Default)]
struct Reported {
    mean: Vec<f64>,
    std: Vec<f64>,
    targets: Vec<f64>,
}

#[test]
fn alpha_is_fitted_on_the_latest_episodes_forecasts_and_every_transition_trains() {
    let window = 2;
    let c = config(window);
    let calibration = c.calibration.clone();
    let env = EnvKind::Pendulum;
    let mut explorer =
        Explorer::new(c, env.make().unwrap(), env.evaluation_sets(200, 1), vec![]).unwrap();
    let mut episodes: Vec<Reported> = Vec::new();
    let mut metrics = Vec::new();
    explorer
        .run(|event| {
            match event {
                Event::Step {
                    episode,
                    observation,
                    next,
                    prediction,
                    ..
                } => {
                    if episodes.len() <= episode {
                        episodes.resize_with(episode + 1, Reported::default);
                    }
                    if let Some(p) = prediction {
                        let e = &mut episodes[episode];
                        e.mean.extend_from_slice(&p.mean);
                        e.std.extend_from_slice(&p.epistemic_std);
                        e.targets
                            .extend(next.iter().zip(observation).map(|(n, o)| n - o));
                    }
                }
                Event::Episode(m) => metrics.push(m.clone()),
                _ => {}
            }
            Ok(())
        })
        .unwrap();
    let ds = 3;
    for (k, m) in metrics.iter().enumerate() {
        assert_eq!(m.train_size, 40 * (k + 1), "every transition trains");
        assert_eq!(m.holdout_size, 0);
        if k == 0 {
            // The random first episode had no model to forecast it: α stays 1.
            assert!(m.coverage.is_empty());
            assert_eq!(m.alpha, vec![1.0; ds]);
            continue;
        }
        // The forecasts of episodes max(1, k + 1 − window)..=k, pooled oldest first.
        let first = (k + 1).saturating_sub(window).max(1);
        let mut pooled = Reported::default();
        for e in &episodes[first..=k] {
            pooled.mean.extend_from_slice(&e.mean);
            pooled.std.extend_from_slice(&e.std);
            pooled.targets.extend_from_slice(&e.targets);
        }
        let rows = pooled.targets.len() / ds;
        let mut p = Prediction::zeros(rows, ds);
        p.mean.copy_from_slice(&pooled.mean);
        p.epistemic_std.copy_from_slice(&pooled.std);
        let expected = calibrate(&p, &pooled.targets, &calibration).unwrap();
        // The steps report one-row predictions and the explorer forecasts the episode in
        // one batch: the ensemble's f32 products round differently by shape (about 10⁻⁷
        // relative), which moves α by as much. A wrong window or episode would change the
        // residuals themselves, not their last bits.
        for (j, (a, b)) in m.alpha.iter().zip(&expected.alpha).enumerate() {
            assert!(
                (a - b).abs() <= 1e-5 * b.abs().max(1.0),
                "episode {k}, dimension {j}: α {a} against {b} from the reported forecasts"
            );
        }
        assert_eq!(m.coverage.len(), ds);
    }
}

#[test]
fn a_forecast_window_of_zero_is_refused_by_name() {
    let err = config(0).validate().unwrap_err().to_string();
    assert!(err.contains("forecast_episodes"), "{err}");
}
