use super::isotonic::pool_adjacent_violators;
use super::metrics::pit_error;
use super::normal::erfc;
use super::*;

/// Calibration error of one column under the Gaussian with epistemic scale `alpha`.
fn scale_error(col: &[Residual], alpha: f64, levels: &[f64]) -> f64 {
    let mut pits: Vec<f64> = col.iter().map(|x| normal_cdf(x.z(alpha))).collect();
    pit_error(&mut pits, levels)
}

/// JSON round trip; serde_json's default float parsing may be off in the last bit.
fn assert_round_trips(cal: &Calibration) {
    let back: Calibration = serde_json::from_str(&serde_json::to_string(cal).unwrap()).unwrap();
    let same = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| close(*x, *y, 1e-15) || x == y)
    };
    assert_eq!(
        (back.method, &back.at_bound, back.rows),
        (cal.method, &cal.at_bound, cal.rows)
    );
    for (a, b) in [
        (&back.alpha, &cal.alpha),
        (&back.levels, &cal.levels),
        (&back.error_before, &cal.error_before),
        (&back.error_after, &cal.error_after),
        (&back.coverage_before, &cal.coverage_before),
        (&back.coverage_after, &cal.coverage_after),
    ] {
        assert!(same(a, b), "{a:?} vs {b:?}");
    }
    let maps = |c: &Calibration| c.isotonic.clone().unwrap_or_default();
    assert_eq!(maps(&back).len(), maps(cal).len());
    for (m, n) in maps(&back).iter().zip(&maps(cal)) {
        assert!(same(m.knots().0, n.knots().0) && same(m.knots().1, n.knots().1));
    }
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(f64::MIN_POSITIVE)
}

#[test]
fn erfc_matches_reference_values() {
    // Reference values from CPython's math.erfc (correctly rounded libm).
    let cases = [
        (0.0, 1.0),
        (0.3, 0.6713732405408726),
        (1.0, 0.15729920705028513),
        (1.9, 0.0072095707647425325),
        (2.0, 0.004677734981047265),
        (2.1, 0.002979466656332984),
        (3.0, 2.2090496998585438e-05),
        (5.0, 1.5374597944280351e-12),
        (10.0, 2.088487583762545e-45),
        (26.0, 5.663192408856143e-296),
        (-1.0, 1.842700792949715),
        (-3.0, 1.9999779095030015),
    ];
    for (x, want) in cases {
        let got = erfc(x);
        assert!(
            close(got, want, 1e-13),
            "erfc({x}) = {got:e}, want {want:e}"
        );
    }
    assert_eq!(erfc(f64::INFINITY), 0.0);
    assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
    assert_eq!(erfc(40.0), 0.0);
}

#[test]
fn normal_cdf_matches_reference_values_and_is_monotone() {
    let cases = [
        (-8.0, 6.220960574271819e-16),
        (-5.0, 2.866515718791946e-07),
        (-1.96, 0.024997895148220435),
        (0.0, 0.5),
        (1.0, 0.8413447460685429),
        (3.0, 0.9986501019683699),
    ];
    for (x, want) in cases {
        let got = normal_cdf(x);
        assert!(close(got, want, 1e-12), "Φ({x}) = {got:e}, want {want:e}");
    }
    assert_eq!(normal_cdf(f64::INFINITY), 1.0);
    assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
    let mut last = 0.0;
    for k in -4000..=4000 {
        let v = normal_cdf(k as f64 * 0.002);
        assert!(v >= last, "Φ not monotone at {}", k as f64 * 0.002);
        last = v;
    }
}

#[test]
fn normal_quantile_matches_reference_values_and_inverts_the_cdf() {
    // Reference values from Python's statistics.NormalDist().inv_cdf (Wichura AS241).
    let cases = [
        (1e-300, -37.0470962993612),
        (1e-10, -6.361340902404056),
        (0.001, -3.090232306167813),
        (0.02425, -1.9729610513118845),
        (0.05, -1.6448536269514726),
        (0.1, -1.2815515655446008),
        (0.3, -0.5244005127080407),
        (0.9, 1.2815515655446008),
        (0.95, 1.6448536269514715),
        (0.975, 1.9599639845400536),
        (0.999, 3.090232306167813),
    ];
    for (p, want) in cases {
        let got = normal_quantile(p);
        assert!(close(got, want, 1e-13), "Φ⁻¹({p}) = {got}, want {want}");
    }
    assert_eq!(normal_quantile(0.5), 0.0);
    assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
    assert_eq!(normal_quantile(1.0), f64::INFINITY);
    assert!(normal_quantile(f64::MIN_POSITIVE).is_finite());
    for k in 1..1000 {
        let p = k as f64 / 1000.0;
        let back = normal_cdf(normal_quantile(p));
        assert!(close(back, p, 1e-13), "Φ(Φ⁻¹({p})) = {back}");
    }
}

#[test]
fn pav_pools_violators_into_weighted_means() {
    // [1, 3, 2, 4]: the violating pair (3, 2) pools to 2.5.
    assert_eq!(
        pool_adjacent_violators(&[1.0, 3.0, 2.0, 4.0], &[1.0; 4]),
        vec![1.0, 2.5, 2.5, 4.0]
    );
    // A cascade: 5 with weight 1 then 1, 1 → one block of mean 7/3.
    let fit = pool_adjacent_violators(&[5.0, 1.0, 1.0], &[1.0, 1.0, 1.0]);
    assert!(fit.iter().all(|v| close(*v, 7.0 / 3.0, 1e-15)));
    // Weights: (4 weight 3, 0 weight 1) → 3.
    assert_eq!(
        pool_adjacent_violators(&[4.0, 0.0], &[3.0, 1.0]),
        vec![3.0, 3.0]
    );
    // Monotone input is kept as it is.
    assert_eq!(
        pool_adjacent_violators(&[0.1, 0.2, 0.2, 0.9], &[1.0; 4]),
        vec![0.1, 0.2, 0.2, 0.9]
    );
}

#[test]
fn pav_output_is_monotone_and_preserves_the_weighted_mean() {
    // A deterministic zig-zag with trend.
    let values: Vec<f64> = (0..200)
        .map(|i| (i as f64 * 0.7).sin() + i as f64 * 0.01)
        .collect();
    let weights: Vec<f64> = (0..200).map(|i| 1.0 + (i % 3) as f64).collect();
    let fit = pool_adjacent_violators(&values, &weights);
    assert!(fit.windows(2).all(|w| w[0] <= w[1]));
    let mean = |v: &[f64]| v.iter().zip(&weights).map(|(a, w)| a * w).sum::<f64>();
    assert!(close(mean(&fit), mean(&values), 1e-12));
}

#[test]
fn isotonic_map_is_monotone_and_its_inverse_inverts_it() {
    let pits = [0.2, 0.5, 0.5, 0.9, 0.1];
    let map = IsotonicMap::fit(&pits);
    let (x, y) = map.knots();
    assert_eq!(x, &[0.0, 0.1, 0.2, 0.5, 0.9, 1.0]);
    assert_eq!(y, &[0.0, 0.2, 0.4, 0.8, 1.0, 1.0]);
    assert!(close(map.eval(0.35), 0.6, 1e-12));
    for k in 1..100 {
        let p = k as f64 / 100.0;
        assert!(close(map.eval(map.inverse(p)), p, 1e-12));
    }
    let grid: Vec<f64> = (0..=100).map(|k| map.eval(k as f64 / 100.0)).collect();
    assert!(grid.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn config_validation_names_the_bad_option() {
    let name = |c: CalibrationConfig| match c.validate() {
        Err(Error::InvalidOption { name, .. }) => name,
        other => panic!("expected InvalidOption, got {other:?}"),
    };
    let base = CalibrationConfig::default();
    assert!(base.validate().is_ok());
    assert_eq!(base.levels.len(), 19);
    let with = |f: fn(&mut CalibrationConfig)| {
        let mut c = base.clone();
        f(&mut c);
        c
    };
    assert_eq!(name(with(|c| c.levels.clear())), "levels");
    assert_eq!(name(with(|c| c.levels.push(1.0))), "levels");
    assert_eq!(name(with(|c| c.levels.push(f64::NAN))), "levels");
    assert_eq!(name(with(|c| c.alpha_min = 0.0)), "alpha_min");
    assert_eq!(name(with(|c| c.alpha_max = 1e-4)), "alpha_max");
    assert_eq!(name(with(|c| c.alpha_max = f64::INFINITY)), "alpha_max");
    assert_eq!(name(with(|c| c.coverage_level = 1.0)), "coverage_level");
    let unsorted = CalibrationConfig {
        levels: vec![0.9, 0.1, 0.5, 0.1],
        ..base
    };
    assert!(unsorted.validate().is_ok());
    assert_eq!(unsorted.sorted_levels(), vec![0.1, 0.5, 0.9]);
}

#[test]
fn method_names_round_trip_through_strings_and_serde() {
    for m in CalibrationMethod::ALL {
        assert_eq!(m.to_string().parse::<CalibrationMethod>().unwrap(), m);
        let json = serde_json::to_string(&m).unwrap();
        assert_eq!(json, format!("\"{m}\""));
        assert_eq!(serde_json::from_str::<CalibrationMethod>(&json).unwrap(), m);
    }
    assert_eq!(
        " GP-Beta ".parse::<CalibrationMethod>().unwrap(),
        CalibrationMethod::GpBeta
    );
    match "platt".parse::<CalibrationMethod>() {
        Err(Error::UnknownName { valid, .. }) => {
            assert_eq!(valid, ["scale", "isotonic", "gp-beta", "none"]);
        }
        other => panic!("expected UnknownName, got {other:?}"),
    }
}

#[test]
fn scale_sweep_agrees_with_a_dense_grid() {
    // Deterministic residuals of spread 1.7 with small noise and varying σ_ep.
    let col: Vec<Residual> = (0..300)
        .map(|i| {
            let ep = 0.5 + (i % 7) as f64 * 0.2;
            let u = ((i * 37) % 300) as f64 / 300.0 + 1.0 / 600.0;
            Residual {
                r: 1.7 * ep * normal_quantile(u),
                ep,
                al: 0.05,
            }
        })
        .collect();
    let levels = CalibrationConfig::default().levels;
    let (alpha, at_bound) = fit_scale(&col, &levels, 1e-3, 1e3);
    assert!(!at_bound);
    let best = scale_error(&col, alpha, &levels);
    for k in 0..=4000 {
        let a = 10f64.powf(-3.0 + 6.0 * k as f64 / 4000.0);
        assert!(
            best <= scale_error(&col, a, &levels) + 1e-12,
            "grid α {a} beats {alpha}"
        );
    }
    assert!((alpha - 1.7).abs() < 0.05, "α = {alpha}");
}

#[test]
fn zero_std_gives_point_masses_not_nan() {
    let mut pred = Prediction::zeros(4, 1);
    pred.mean.copy_from_slice(&[0.0, 1.0, 2.0, 3.0]);
    let targets = [0.0, 1.5, 2.0, 2.0];
    for method in [
        CalibrationMethod::Scale,
        CalibrationMethod::Isotonic,
        CalibrationMethod::None,
    ] {
        let config = CalibrationConfig {
            method,
            ..CalibrationConfig::default()
        };
        let cal = calibrate(&pred, &targets, &config).unwrap();
        assert_round_trips(&cal);
        for v in cal
            .alpha
            .iter()
            .chain(&cal.error_after)
            .chain(&cal.coverage_after)
        {
            assert!(v.is_finite(), "{method}: {cal:?}");
        }
        // Two of four targets sit exactly on their mean.
        assert_eq!(cal.coverage_before, vec![0.5]);
        let (lo, hi) = cal.interval(&pred, 1, 0, 0.9).unwrap();
        assert_eq!((lo, hi), (1.0, 1.0));
        assert!(cal.recalibrated_cdf(&pred, 1, 0, 0.5).unwrap().is_finite());
    }
}

#[test]
fn calibration_serialises_and_deserialises() {
    let mut pred = Prediction::zeros(50, 2);
    pred.epistemic_std.fill(1.0);
    pred.aleatoric_std.fill(0.1);
    let targets: Vec<f64> = (0..100)
        .map(|k| normal_quantile(((k * 13) % 100) as f64 / 100.0 + 0.005))
        .collect();
    let config = CalibrationConfig {
        method: CalibrationMethod::Isotonic,
        ..CalibrationConfig::default()
    };
    let cal = calibrate(&pred, &targets, &config).unwrap();
    assert_round_trips(&cal);
    let config_back: CalibrationConfig =
        serde_json::from_str(&serde_json::to_string(&config).unwrap()).unwrap();
    assert_eq!(config_back, config);
    let partial: CalibrationConfig = serde_json::from_str(r#"{"method":"gp-beta"}"#).unwrap();
    assert_eq!(partial.method, CalibrationMethod::GpBeta);
    assert_eq!(partial.levels, CalibrationConfig::default().levels);
}
