//! The probabilistic ensemble on a known noisy function: accuracy, uncertainty where there is
//! no data, noise estimate, units, determinism across thread counts, and typed errors.

use crate::common::{NOISE, noisy_sine, with_threads};
use rfx_core::model::{Bootstrap, MemberPredictions};
use rfx_core::{Ensemble, EnsembleConfig, Error, Model, Samples};

fn small() -> EnsembleConfig {
    EnsembleConfig {
        members: 5,
        hidden: vec![32, 32],
        learning_rate: 3e-3,
        epochs: 120,
        seed: 11,
        ..EnsembleConfig::default()
    }
}

fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

#[test]
fn learns_a_noisy_sine_with_its_noise_level_and_doubts_far_from_the_data() {
    let (x, y) = noisy_sine(400, 1);
    let mut model = Ensemble::new(small()).unwrap();
    let report = model.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    assert_eq!(report.samples, 400);
    assert!(report.loss.is_finite() && report.iterations > 0);
    assert!(!report.incremental);

    let inside = grid(-1.8, 1.8, 61);
    let p = model.predict(&inside).unwrap();
    let rmse = (inside
        .iter()
        .zip(&p.mean)
        .map(|(x, m)| (m - x.sin()).powi(2))
        .sum::<f64>()
        / inside.len() as f64)
        .sqrt();
    assert!(rmse < 0.05, "rmse of the mean against sin: {rmse}");

    let aleatoric = p.aleatoric_std.iter().sum::<f64>() / inside.len() as f64;
    assert!(
        (aleatoric - NOISE).abs() < 0.03,
        "mean aleatoric std {aleatoric}, true noise {NOISE}"
    );

    let on_data = p.epistemic_std.iter().sum::<f64>() / inside.len() as f64;
    let far = model.predict(&[5.0, -5.0]).unwrap();
    eprintln!(
        "rmse {rmse:.4}, aleatoric {aleatoric:.4}, epistemic on the data {on_data:.4}, \
         at ±5 {:?}",
        far.epistemic_std
    );
    for (x, s) in [5.0, -5.0].iter().zip(&far.epistemic_std) {
        assert!(
            *s > 3.0 * on_data,
            "epistemic std at x = {x}: {s}, mean on the data {on_data}"
        );
    }
}

#[test]
fn predictions_are_in_the_units_of_the_targets() {
    let (x, y) = noisy_sine(200, 2);
    let scaled: Vec<f64> = y.iter().map(|v| 1000.0 * v + 50.0).collect();
    let config = EnsembleConfig {
        epochs: 20,
        ..small()
    };
    let mut plain = Ensemble::new(config.clone()).unwrap();
    let mut big = Ensemble::new(config).unwrap();
    plain.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    big.fit(Samples::new(&x, &scaled, 1, 1).unwrap()).unwrap();
    let query = grid(-3.0, 3.0, 13);
    let (a, b) = (plain.predict(&query).unwrap(), big.predict(&query).unwrap());
    // The normalised problems are the same up to rounding, so the answers scale exactly
    // with the targets (up to f32 training noise).
    for i in 0..query.len() {
        assert!((b.mean[i] - (1000.0 * a.mean[i] + 50.0)).abs() < 1.0);
        assert!((b.epistemic_std[i] - 1000.0 * a.epistemic_std[i]).abs() < 1.0);
        assert!((b.aleatoric_std[i] - 1000.0 * a.aleatoric_std[i]).abs() < 1.0);
    }
}

#[test]
fn ensemble_statistics_agree_with_the_members() {
    let (x, y) = noisy_sine(100, 3);
    let mut model = Ensemble::new(EnsembleConfig {
        epochs: 10,
        ..small()
    })
    .unwrap();
    model.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    assert_eq!(model.members(), 5);
    let query = grid(-4.0, 4.0, 9);
    let p = model.predict(&query).unwrap();
    // Prediction buffers are reused between calls: a small batch in between, then the same
    // query again, must not change a bit.
    let few = model.predict(&query[..3]).unwrap();
    assert_eq!(few.mean[..], p.mean[..3]);
    assert_eq!(model.predict(&query).unwrap(), p);
    let mut members = MemberPredictions::default();
    model.predict_members_into(&query, &mut members).unwrap();
    assert_eq!(
        (members.members(), members.rows(), members.dim()),
        (5, 9, 1)
    );
    for r in 0..query.len() {
        let means: Vec<f64> = (0..5).map(|k| members.member_mean(k, r)[0]).collect();
        let vars: Vec<f64> = (0..5)
            .map(|k| members.member_std(k, r)[0].powi(2))
            .collect();
        let mu = means.iter().sum::<f64>() / 5.0;
        let ep = (means.iter().map(|m| (m - mu).powi(2)).sum::<f64>() / 5.0).sqrt();
        let al = (vars.iter().sum::<f64>() / 5.0).sqrt();
        assert!((p.mean[r] - mu).abs() < 1e-9 * (1.0 + mu.abs()));
        assert!((p.epistemic_std[r] - ep).abs() < 1e-9);
        assert!((p.aleatoric_std[r] - al).abs() < 1e-6 * al);
    }
}

fn fit_and_predict(config: &EnsembleConfig, x: &[f64], y: &[f64]) -> (Vec<u64>, Vec<u64>) {
    let mut model = Ensemble::new(config.clone()).unwrap();
    model.fit(Samples::new(x, y, 2, 1).unwrap()).unwrap();
    let query: Vec<f64> = (0..700).map(|i| (i as f64 * 0.37).sin() * 3.0).collect();
    let p = model.predict(&query).unwrap();
    // Prediction buffers are reused between calls: a small batch in between, then the same
    // query again, must not change a bit.
    let few = model.predict(&query[..6]).unwrap();
    assert_eq!(few.mean[..], p.mean[..3]);
    assert_eq!(model.predict(&query).unwrap(), p);
    let mut members = MemberPredictions::default();
    model.predict_members_into(&query, &mut members).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut all = bits(&p.mean);
    all.extend(bits(&p.epistemic_std));
    all.extend(bits(&p.aleatoric_std));
    // 200 rows fill one chunk, whose members run side by side on more than one thread, each
    // in two halves of its rows; 201 rows make uneven halves.
    for rows in [200, 201] {
        let one_chunk = model.predict(&query[..2 * rows]).unwrap();
        all.extend(bits(&one_chunk.mean));
        all.extend(bits(&one_chunk.epistemic_std));
        all.extend(bits(&one_chunk.aleatoric_std));
    }
    (all, bits(&members.mean))
}

#[test]
fn same_seed_gives_bit_identical_models_whatever_the_thread_count() {
    // Two inputs, so that 700 query rows span several prediction chunks.
    let (x1, y) = noisy_sine(300, 4);
    let x: Vec<f64> = x1.iter().flat_map(|v| [*v, v * 0.5]).collect();
    for bootstrap in [Bootstrap::None, Bootstrap::Poisson, Bootstrap::Resample] {
        let config = EnsembleConfig {
            members: 3,
            epochs: 4,
            hidden: vec![16, 16],
            bootstrap,
            validation_fraction: 0.2,
            ..small()
        };
        let run = |threads: usize| with_threads(threads, || fit_and_predict(&config, &x, &y));
        let one = run(1);
        assert_eq!(one, run(2), "{bootstrap:?}: 1 vs 2 threads");
        assert_eq!(one, run(2), "{bootstrap:?}: repeat");
        let other = EnsembleConfig {
            seed: config.seed + 1,
            ..config.clone()
        };
        assert_ne!(one, fit_and_predict(&other, &x, &y), "the seed matters");
    }
}

#[test]
fn refits_continue_from_the_current_weights_unless_asked_not_to() {
    let (x, y) = noisy_sine(200, 5);
    let data = Samples::new(&x, &y, 1, 1).unwrap();
    let config = EnsembleConfig {
        epochs: 15,
        ..small()
    };
    let mut warm = Ensemble::new(config.clone()).unwrap();
    let first = warm.fit(data).unwrap();
    let second = warm.fit(data).unwrap();
    assert!(second.incremental && warm.fits() == 2);
    // Starting from trained weights, the second fit ends lower than the first.
    assert!(
        second.loss < first.loss,
        "{} then {}",
        first.loss,
        second.loss
    );

    let mut cold = Ensemble::new(EnsembleConfig {
        warm_start: false,
        ..config
    })
    .unwrap();
    cold.fit(data).unwrap();
    let again = cold.fit(data).unwrap();
    assert!(!again.incremental);
    // Restarted from the initial weights, it ends where a first fit ends, above the warm one.
    assert!(
        again.loss > second.loss,
        "cold {} vs warm {}",
        again.loss,
        second.loss
    );

    // A refit on data of another shape starts afresh instead of failing.
    let x2: Vec<f64> = x.iter().flat_map(|v| [*v, 1.0]).collect();
    let r = warm.fit(Samples::new(&x2, &y, 2, 1).unwrap()).unwrap();
    assert!(!r.incremental);
    assert_eq!(warm.input_dim(), Some(2));
}

#[test]
fn validation_split_stops_early_and_reports_the_held_out_loss() {
    let (x, y) = noisy_sine(300, 6);
    let mut model = Ensemble::new(EnsembleConfig {
        validation_fraction: 0.25,
        patience: 5,
        epochs: 400,
        ..small()
    })
    .unwrap();
    let report = model.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
    let held_out = report.validation_loss.expect("a validation loss");
    assert!(held_out.is_finite());
    // 225 training rows make 4 batches per epoch; stopping early leaves most epochs unused.
    assert!(report.iterations < 4 * 400, "{} steps", report.iterations);
    // In normalised units the noise std is 0.1 / std(sin x) ≈ 0.135, so the best possible
    // held-out NLL is ½ ln(2π·0.135²) + ½ ≈ −0.58; a fit that learned the function is below 0.
    eprintln!("held-out NLL {held_out}, {} steps", report.iterations);
    assert!(held_out < 0.0, "held-out NLL {held_out}");
}

#[test]
fn bad_options_and_data_are_typed_errors() {
    let invalid = |config: EnsembleConfig, option: &str| match Ensemble::new(config) {
        Err(Error::InvalidOption { name, .. }) => assert_eq!(name, option),
        other => panic!("expected an invalid {option}, got {other:?}"),
    };
    invalid(
        EnsembleConfig {
            members: 0,
            ..small()
        },
        "members",
    );
    invalid(
        EnsembleConfig {
            hidden: vec![],
            ..small()
        },
        "hidden",
    );
    invalid(
        EnsembleConfig {
            hidden: vec![8, 0],
            ..small()
        },
        "hidden",
    );
    invalid(
        EnsembleConfig {
            learning_rate: -1e-3,
            ..small()
        },
        "learning_rate",
    );
    invalid(
        EnsembleConfig {
            learning_rate: f64::NAN,
            ..small()
        },
        "learning_rate",
    );
    invalid(
        EnsembleConfig {
            batch_size: 0,
            ..small()
        },
        "batch_size",
    );
    invalid(
        EnsembleConfig {
            validation_fraction: 1.0,
            ..small()
        },
        "validation_fraction",
    );

    assert!(matches!(
        Samples::new(&[], &[], 1, 1),
        Err(Error::EmptyData { .. })
    ));
    assert!(matches!(
        Samples::new(&[0.0, 1.0], &[0.0, f64::NAN], 1, 1),
        Err(Error::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        Samples::new(&[0.0, 1.0], &[0.0], 1, 1),
        Err(Error::Dimension {
            expected: 2,
            got: 1,
            ..
        })
    ));

    let mut model = Ensemble::new(EnsembleConfig {
        epochs: 2,
        ..small()
    })
    .unwrap();
    assert!(matches!(
        model.predict(&[0.0, 0.0]),
        Err(Error::NotFitted { model: "ensemble" })
    ));
    let x = [0.0, 1.0, 1.0, 0.0, 0.5, 0.5];
    model
        .fit(Samples::new(&x, &[0.1, 0.2, 0.3], 2, 1).unwrap())
        .unwrap();
    assert!(matches!(
        model.predict(&[0.0, 1.0, 2.0]),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        model.predict(&[0.0, f64::INFINITY]),
        Err(Error::NonFinite { .. })
    ));
    let mut members = MemberPredictions::default();
    assert!(model.predict_members_into(&[1.0], &mut members).is_err());
    // An empty batch is a valid, empty answer.
    assert_eq!(model.predict(&[]).unwrap().rows(), 0);

    // Targets whose normalised values overflow f32 are refused, and the model is unchanged.
    let before = model.clone();
    let huge = [1e300, -1e300, 0.0];
    assert!(matches!(
        model.fit(Samples::new(&x, &huge, 2, 1).unwrap()),
        Err(Error::Numerical { .. })
    ));
    assert_eq!(model, before);
}

#[test]
fn an_exploding_learning_rate_is_an_error_or_finite_never_nan() {
    let (x, y) = noisy_sine(100, 7);
    let mut model = Ensemble::new(EnsembleConfig {
        learning_rate: 1e3,
        epochs: 5,
        ..small()
    })
    .unwrap();
    match model.fit(Samples::new(&x, &y, 1, 1).unwrap()) {
        Ok(_) => match model.predict(&grid(-10.0, 10.0, 50)) {
            Ok(p) => assert!(p.mean.iter().chain(&p.epistemic_std).all(|v| v.is_finite())),
            Err(e) => assert!(matches!(e, Error::Numerical { .. }), "{e}"),
        },
        Err(e) => assert!(matches!(e, Error::Numerical { .. }), "{e}"),
    }
}
