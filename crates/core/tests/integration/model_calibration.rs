//! Calibration of synthetic predictions whose epistemic std is wrong by a known factor.
//!
//! Targets are drawn from `N(μ, (k σ_ep)² + σ_al²)`: the true epistemic scale is `k`. The
//! calibration is fitted on one draw and judged on a second, independent draw at the same
//! inputs, as held-out transitions would be.

use rand::{RngExt, SeedableRng, rngs::StdRng};
use rand_distr::Normal;
use rfx_core::model::calibrate::{calibration_error, coverage};
use rfx_core::{
    Calibration, CalibrationConfig, CalibrationMethod, Error, Prediction, calibrate,
    calibrate_with_alpha,
};

/// Per-dimension true factors: dim 0's epistemic std is 3× too small, dim 1's 2× too large.
const FACTORS: [f64; 2] = [3.0, 0.5];
const NOISE: f64 = 0.02;

/// A prediction with heteroscedastic epistemic stds in [0.2, 1.0] and small aleatoric noise.
fn prediction(rows: usize, rng: &mut StdRng) -> Prediction {
    let dim = FACTORS.len();
    let mut p = Prediction::zeros(rows, dim);
    for k in 0..rows * dim {
        p.mean[k] = rng.random_range(-2.0..2.0);
        p.epistemic_std[k] = rng.random_range(0.2..1.0);
        p.aleatoric_std[k] = NOISE;
    }
    p
}

/// Targets whose epistemic spread is `FACTORS[j]` times the predicted one.
fn draw_targets(p: &Prediction, factors: &[f64], rng: &mut StdRng) -> Vec<f64> {
    let dim = p.dim();
    (0..p.rows() * dim)
        .map(|k| {
            let ep = factors[k % dim] * p.epistemic_std[k];
            let std = ep.hypot(p.aleatoric_std[k]);
            p.mean[k] + rng.sample(Normal::new(0.0, std).unwrap())
        })
        .collect()
}

fn setup(seed: u64, rows: usize) -> (Prediction, Vec<f64>, Vec<f64>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let p = prediction(rows, &mut rng);
    let fit = draw_targets(&p, &FACTORS, &mut rng);
    let test = draw_targets(&p, &FACTORS, &mut rng);
    (p, fit, test)
}

fn config(method: CalibrationMethod) -> CalibrationConfig {
    CalibrationConfig {
        method,
        ..CalibrationConfig::default()
    }
}

#[test]
fn scale_recovers_the_known_factors() {
    for seed in [1, 2, 3] {
        let (p, fit, _) = setup(seed, 2000);
        let cal = calibrate(&p, &fit, &config(CalibrationMethod::Scale)).unwrap();
        for (j, &k) in FACTORS.iter().enumerate() {
            let rel = (cal.alpha[j] / k - 1.0).abs();
            eprintln!(
                "seed {seed} dim {j}: α = {:.4} (true {k}), rel err {rel:.4}",
                cal.alpha[j]
            );
            assert!(
                rel < 0.08,
                "seed {seed} dim {j}: α = {} vs {k}",
                cal.alpha[j]
            );
            assert!(!cal.at_bound[j]);
            assert!(cal.error_after[j] < cal.error_before[j]);
        }
    }
}

#[test]
fn scaled_intervals_cover_a_second_draw() {
    let (p, fit, test) = setup(11, 2000);
    let cal = calibrate(&p, &fit, &config(CalibrationMethod::Scale)).unwrap();
    let before = coverage(&p, &test, 0.9).unwrap();
    let after = cal.coverage(&p, &test, 0.9).unwrap();
    let mut scaled = p.clone();
    cal.apply(&mut scaled).unwrap();
    let after_applied = coverage(&scaled, &test, 0.9).unwrap();
    eprintln!("90% coverage on the second draw: before {before:?}, after {after:?}");
    assert_eq!(after, after_applied);
    for j in 0..FACTORS.len() {
        assert!((0.85..=0.95).contains(&after[j]), "dim {j}: {}", after[j]);
        assert!((after[j] - 0.9).abs() < (before[j] - 0.9).abs());
    }
    // A 3× too small std covers about P(|Z| ≤ 1.645/3) ≈ 42 %; 2× too large ≈ 99.9 %.
    assert!(before[0] < 0.6, "{before:?}");
    assert!(before[1] > 0.98, "{before:?}");

    let err_before = calibration_error(&p, &test, &cal.levels).unwrap();
    let err_after = cal.calibration_error(&p, &test).unwrap();
    eprintln!("calibration error on the second draw: before {err_before:?}, after {err_after:?}");
    for j in 0..FACTORS.len() {
        assert!(err_after[j] < 0.1 * err_before[j]);
    }
}

#[test]
fn isotonic_intervals_cover_a_second_draw() {
    let (p, fit, test) = setup(12, 2000);
    let cal = calibrate(&p, &fit, &config(CalibrationMethod::Isotonic)).unwrap();
    let maps = cal.isotonic.as_ref().unwrap();
    assert_eq!(maps.len(), FACTORS.len());
    let before = coverage(&p, &test, 0.9).unwrap();
    let after = cal.coverage(&p, &test, 0.9).unwrap();
    eprintln!(
        "isotonic: α {:?}, 90% coverage on the second draw before {before:?}, after {after:?}",
        cal.alpha
    );
    for j in 0..FACTORS.len() {
        assert!((0.85..=0.95).contains(&after[j]), "dim {j}: {}", after[j]);
        assert!((after[j] - 0.9).abs() < (before[j] - 0.9).abs());
        // The equivalent scale is an approximation, but for a pure scale error it is close.
        assert!(
            (cal.alpha[j] / FACTORS[j] - 1.0).abs() < 0.1,
            "α {:?}",
            cal.alpha
        );
    }
    // The recalibrated CDF and quantiles are consistent with each other.
    for row in [0, 7, 123] {
        for j in 0..FACTORS.len() {
            let (lo, hi) = cal.interval(&p, row, j, 0.9).unwrap();
            assert!(lo < hi);
            let c_lo = cal.recalibrated_cdf(&p, row, j, lo).unwrap();
            let c_hi = cal.recalibrated_cdf(&p, row, j, hi).unwrap();
            assert!(
                (c_lo - 0.05).abs() < 1e-9 && (c_hi - 0.95).abs() < 1e-9,
                "{c_lo} {c_hi}"
            );
        }
    }
}

#[test]
fn coverage_is_monotone_in_the_level() {
    let levels: Vec<f64> = (1..100).map(|k| k as f64 / 100.0).collect();
    for seed in 20..25 {
        let (p, fit, test) = setup(seed, 300);
        let cals: Vec<Calibration> = [CalibrationMethod::Scale, CalibrationMethod::Isotonic]
            .into_iter()
            .map(|m| calibrate(&p, &fit, &config(m)).unwrap())
            .collect();
        let mut last = [vec![0.0; 2], vec![0.0; 2], vec![0.0; 2]];
        for &level in &levels {
            let now = [
                coverage(&p, &test, level).unwrap(),
                cals[0].coverage(&p, &test, level).unwrap(),
                cals[1].coverage(&p, &test, level).unwrap(),
            ];
            for (a, b) in last.iter().zip(&now) {
                for j in 0..2 {
                    assert!(b[j] >= a[j], "seed {seed} level {level}: {a:?} -> {b:?}");
                }
            }
            last = now;
        }
        // At the 99 % level the calibrated intervals cover nearly everything; the nominal
        // ones of dim 0 (3× too narrow) do not.
        assert!(
            last[1..].iter().flatten().all(|&c| c > 0.95),
            "seed {seed}: {last:?}"
        );
        assert!(last[0][0] < 0.8, "seed {seed}: {last:?}");
    }
}

#[test]
fn over_covering_noise_pins_alpha_at_its_lower_bound() {
    let mut rng = StdRng::seed_from_u64(30);
    let mut p = prediction(500, &mut rng);
    // Residuals of spread 0.1 while σ_al alone claims 1.0.
    let targets = draw_targets(&p, &[0.1, 0.1], &mut rng);
    p.aleatoric_std.fill(1.0);
    let cal = calibrate(&p, &targets, &config(CalibrationMethod::Scale)).unwrap();
    let min = CalibrationConfig::default().alpha_min;
    assert_eq!(cal.alpha, vec![min, min]);
    assert_eq!(cal.at_bound, vec![true, true]);
    // And nothing it could do fixed the coverage.
    assert!(cal.coverage_after.iter().all(|&c| c > 0.99), "{cal:?}");
}

#[test]
fn none_and_gp_beta_only_measure() {
    let (p, fit, _) = setup(40, 500);
    let none = calibrate(&p, &fit, &config(CalibrationMethod::None)).unwrap();
    assert_eq!(none.alpha, vec![1.0, 1.0]);
    assert_eq!(none.error_before, none.error_after);
    assert_eq!(none.coverage_before, none.coverage_after);

    let given = calibrate_with_alpha(&p, &fit, &FACTORS, &CalibrationConfig::default()).unwrap();
    assert_eq!(given.method, CalibrationMethod::GpBeta);
    assert_eq!(given.alpha, FACTORS.to_vec());
    let mut scaled = p.clone();
    given.apply(&mut scaled).unwrap();
    assert_eq!(given.coverage_after, coverage(&scaled, &fit, 0.9).unwrap());
    assert!(given.coverage_after.iter().all(|c| (c - 0.9).abs() < 0.05));
}

#[test]
fn bad_input_gets_typed_errors() {
    let (p, fit, _) = setup(50, 20);
    let scale = config(CalibrationMethod::Scale);

    let short = &fit[..fit.len() - 1];
    assert!(matches!(
        calibrate(&p, short, &scale),
        Err(Error::Dimension {
            expected: 40,
            got: 39,
            ..
        })
    ));

    let mut nan = fit.clone();
    nan[5] = f64::NAN;
    assert!(matches!(
        calibrate(&p, &nan, &scale),
        Err(Error::NonFinite { index: 5, .. })
    ));
    let mut bad = p.clone();
    bad.mean[3] = f64::INFINITY;
    assert!(matches!(
        calibrate(&bad, &fit, &scale),
        Err(Error::NonFinite { index: 3, .. })
    ));

    let mut negative = p.clone();
    negative.epistemic_std[2] = -0.1;
    assert!(matches!(
        calibrate(&negative, &fit, &scale),
        Err(Error::InvalidOption { .. })
    ));

    let mut broken = p.clone();
    broken.aleatoric_std.pop();
    assert!(matches!(
        calibrate(&broken, &fit, &scale),
        Err(Error::Dimension { .. })
    ));

    assert!(matches!(
        calibrate(&Prediction::default(), &[], &scale),
        Err(Error::EmptyData { .. })
    ));
    let one = Prediction::zeros(1, 2);
    assert!(matches!(
        calibrate(&one, &[0.0, 0.0], &scale),
        Err(Error::InvalidOption { .. })
    ));

    let bad_config = CalibrationConfig {
        alpha_min: 5.0,
        alpha_max: 1.0,
        ..scale.clone()
    };
    assert!(matches!(
        calibrate(&p, &fit, &bad_config),
        Err(Error::InvalidOption { name, .. }) if name == "alpha_max"
    ));
    let bad_levels = CalibrationConfig {
        levels: vec![0.5, 1.5],
        ..scale.clone()
    };
    assert!(matches!(
        calibrate(&p, &fit, &bad_levels),
        Err(Error::InvalidOption { .. })
    ));

    assert!(matches!(
        calibrate(&p, &fit, &config(CalibrationMethod::GpBeta)),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        calibrate_with_alpha(&p, &fit, &[1.0], &scale),
        Err(Error::Dimension {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        calibrate_with_alpha(&p, &fit, &[1.0, 0.0], &scale),
        Err(Error::InvalidOption { .. })
    ));

    let err = "kuleshov".parse::<CalibrationMethod>().unwrap_err();
    assert!(matches!(err, Error::UnknownName { .. }));
    assert!(
        err.to_string().contains("scale, isotonic, gp-beta, none"),
        "{err}"
    );

    let cal = calibrate(&p, &fit, &scale).unwrap();
    let wide = Prediction::zeros(3, 3);
    assert!(matches!(
        cal.apply(&mut wide.clone()),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        cal.coverage(&p, &fit, 1.0),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        cal.interval(&p, 20, 0, 0.9),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        cal.quantile(&p, 0, 0, 0.0),
        Err(Error::InvalidOption { .. })
    ));
    assert!(matches!(
        cal.recalibrated_cdf(&p, 0, 0, f64::NAN),
        Err(Error::NonFinite { .. })
    ));
}
