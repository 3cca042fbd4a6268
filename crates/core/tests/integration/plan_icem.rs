//! iCEM: optimisation quality, the colored-noise spectrum, warm starts and bad settings.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rfx_core::Error;
use rfx_core::plan::{ColoredNoise, Icem, IcemConfig, Scores};

fn config(horizon: usize, population: usize, iterations: usize) -> IcemConfig {
    IcemConfig {
        horizon,
        population,
        elites: population / 10,
        iterations,
        ..Default::default()
    }
}

#[test]
fn finds_the_maximum_of_a_quadratic_in_a_few_iterations() {
    // A smooth target per dimension (what colored noise favours), and a rough one with white
    // noise; both inside the box.
    let (h, d) = (10, 2);
    for (gamma, target) in [
        (
            2.0,
            (0..h * d)
                .map(|k| {
                    if k % 2 == 0 {
                        0.6
                    } else {
                        -0.3 + 0.05 * (k / 2) as f64
                    }
                })
                .collect::<Vec<f64>>(),
        ),
        (
            0.0,
            (0..h * d).map(|k| 0.8 * ((k as f64) * 0.7).sin()).collect(),
        ),
    ] {
        let mut icem = Icem::new(
            IcemConfig {
                noise_exponent: gamma,
                ..config(h, 500, 10)
            },
            vec![-1.0; d],
            vec![1.0; d],
            1,
        )
        .unwrap();
        let plan = icem
            .optimize(|c, n, s| {
                for i in 0..n {
                    s[i] = -c[i * h * d..(i + 1) * h * d]
                        .iter()
                        .zip(&target)
                        .map(|(x, t)| (x - t).powi(2))
                        .sum::<f64>();
                }
                Ok(())
            })
            .unwrap();
        // Sum of squared errors over the 20 coordinates: an RMS error below 0.07.
        assert!(plan.value > -0.1, "gamma {gamma}: {}", plan.value);
        assert_eq!(plan.iterations, 10);
    }
}

#[test]
fn finds_the_minimum_of_a_shifted_rosenbrock() {
    let shift = [0.3, -0.4];
    let mut icem = Icem::new(config(1, 400, 12), vec![-2.0; 2], vec![2.0; 2], 2).unwrap();
    let plan = icem
        .optimize(|c, n, s| {
            for i in 0..n {
                let (a, b) = (c[2 * i] - shift[0], c[2 * i + 1] - shift[1]);
                s[i] = -((1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2));
            }
            Ok(())
        })
        .unwrap();
    assert!(
        plan.value > -0.02,
        "value {} at {:?}",
        plan.value,
        plan.best
    );
    assert!(
        (plan.best[0] - 1.3).abs() < 0.15 && (plan.best[1] - 0.6).abs() < 0.3,
        "{:?}",
        plan.best
    );
}

#[test]
fn colored_noise_has_the_intended_spectrum_slope_and_unit_variance() {
    let h = 64;
    for gamma in [0.0, 1.0, 2.0, 2.5] {
        let noise = ColoredNoise::new(h, gamma);
        let mut rng = StdRng::seed_from_u64(3);
        let samples = 3000;
        let mut power = vec![0.0; h / 2 + 1];
        let mut var = 0.0;
        let mut x = vec![0.0; h];
        for _ in 0..samples {
            noise.sample(&mut rng, 1, &mut x);
            var += x.iter().map(|v| v * v).sum::<f64>() / (h * samples) as f64;
            for (k, p) in power.iter_mut().enumerate() {
                let (mut re, mut im) = (0.0, 0.0);
                for (t, v) in x.iter().enumerate() {
                    let w = 2.0 * std::f64::consts::PI * (k * t) as f64 / h as f64;
                    re += v * w.cos();
                    im -= v * w.sin();
                }
                *p += (re * re + im * im) / samples as f64;
            }
        }
        // Least-squares slope of log power against log frequency, k = 1 … H/2 − 1.
        let pts: Vec<(f64, f64)> = (1..h / 2)
            .map(|k| ((k as f64).ln(), power[k].ln()))
            .collect();
        let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
        let (mx, my) = (mx / pts.len() as f64, my / pts.len() as f64);
        let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        assert!((slope + gamma).abs() < 0.3, "gamma {gamma}: slope {slope}");
        assert!((var - 1.0).abs() < 0.05, "gamma {gamma}: variance {var}");
    }
}

#[test]
fn same_seed_same_plan_and_shift_warm_starts() {
    let run = |seed| {
        let mut icem = Icem::new(config(5, 100, 3), vec![-1.0], vec![1.0], seed).unwrap();
        let f = |c: &[f64], n: usize, s: &mut [f64]| {
            for i in 0..n {
                s[i] = -c[i * 5..(i + 1) * 5]
                    .iter()
                    .map(|x| (x - 0.5).powi(2))
                    .sum::<f64>();
            }
            Ok(())
        };
        let first = icem.optimize(f).unwrap();
        icem.shift();
        let second = icem.optimize(f).unwrap();
        (first, second)
    };
    let (a1, a2) = run(7);
    let (b1, b2) = run(7);
    assert_eq!(a1, b1);
    assert_eq!(a2, b2);
    // The warm-started second solve starts from the first's solution: at least as good.
    assert!(a2.value >= a1.value - 1e-9, "{} < {}", a2.value, a1.value);
    assert_ne!(run(8).0, a1);
}

#[test]
fn bad_settings_and_scores_are_typed_errors() {
    for bad in [
        IcemConfig {
            horizon: 0,
            ..Default::default()
        },
        IcemConfig {
            population: 5,
            elites: 10,
            ..Default::default()
        },
        IcemConfig {
            elites: 0,
            ..Default::default()
        },
        IcemConfig {
            iterations: 0,
            ..Default::default()
        },
        IcemConfig {
            population_decay: 0.5,
            ..Default::default()
        },
        IcemConfig {
            momentum: 1.0,
            ..Default::default()
        },
        IcemConfig {
            initial_std: -1.0,
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Icem::new(bad, vec![-1.0], vec![1.0], 0),
            Err(Error::InvalidOption { .. })
        ));
    }
    assert!(Icem::new(IcemConfig::default(), vec![1.0], vec![-1.0], 0).is_err());
    assert!(Icem::new(IcemConfig::default(), vec![], vec![], 0).is_err());
    let mut icem = Icem::new(config(3, 20, 2), vec![-1.0], vec![1.0], 0).unwrap();
    let err = icem
        .optimize(|_, n, s| {
            s[..n].fill(0.0);
            s[3] = f64::NAN;
            Ok(())
        })
        .unwrap_err();
    assert!(
        matches!(
            err,
            Error::Plan {
                planner: "icem objective",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("candidate 3"), "{err}");
}

#[test]
fn repeatable_scores_reuse_the_carried_elites_and_give_the_same_plans() {
    // A deterministic objective: reusing a carried elite's score must change nothing but the
    // number of evaluations, over several warm-started steps.
    let (h, d) = (6, 2);
    let cfg = IcemConfig {
        keep_elites: 0.5,
        ..config(h, 60, 5)
    };
    let objective = |c: &[f64], n: usize, s: &mut [f64]| {
        for i in 0..n {
            s[i] = -c[i * h * d..(i + 1) * h * d]
                .iter()
                .enumerate()
                .map(|(k, x)| (x - 0.1 * (k as f64).cos()).powi(2))
                .sum::<f64>();
        }
        Ok(())
    };
    let mut fresh = Icem::new(cfg.clone(), vec![-1.0; d], vec![1.0; d], 3).unwrap();
    let mut reused = Icem::new(cfg.clone(), vec![-1.0; d], vec![1.0; d], 3).unwrap();
    let carried = (cfg.elites as f64 * cfg.keep_elites).round() as usize;
    for step in 0..3 {
        let a = fresh.optimize_scored(Scores::Redrawn, objective).unwrap();
        let b = reused
            .optimize_scored(Scores::Repeatable, objective)
            .unwrap();
        assert_eq!(a.best, b.best, "step {step}");
        assert_eq!(a.value.to_bits(), b.value.to_bits(), "step {step}");
        // Every iteration after the first skips the elites it carries.
        assert_eq!(a.evaluated - b.evaluated, (cfg.iterations - 1) * carried);
        fresh.shift();
        reused.shift();
    }
}
