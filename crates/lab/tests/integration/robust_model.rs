//! RH-UCRL as policy search on a learned model of the cart-pole pushed by a known bounded
//! force: its policy's worst-case return on the true cart-pole is at least H-UCRL's, in three
//! seeds. Also: the search does not depend on the thread count, and bad settings are typed
//! errors.

use rfx_core::plan::RobustStrategy;
use rfx_core::{Error, FitReport, Model, Prediction, Result, Samples, Task};
use rfx_lab::robust::{RobustConfig, learn_model, model_runs};
use rfx_rl::robust::{ModelSearchConfig, search_on_model};

use crate::common::with_threads;

#[test]
fn rh_ucrl_is_at_least_as_robust_as_h_ucrl_on_the_cartpole() {
    let mut config = RobustConfig::default();
    config.model.strategies = vec![RobustStrategy::RhUcrl, RobustStrategy::Hucrl];
    config.scales = vec![1.0];
    config.eval_episodes = 10;
    let results: Vec<(f64, f64, f64, f64)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..3u64)
            .map(|seed| {
                let config = &config;
                scope.spawn(move || {
                    let learned = learn_model(config, seed, None, || Ok(())).unwrap();
                    let runs = model_runs(
                        config,
                        learned.model.as_model(),
                        &learned.alpha,
                        rfx_rl::robust::SearchMethod::Ars,
                        seed,
                    )
                    .unwrap();
                    let (rh, h) = (&runs[0], &runs[1]);
                    assert_eq!(
                        (rh.strategy, h.strategy),
                        (RobustStrategy::RhUcrl, RobustStrategy::Hucrl)
                    );
                    (
                        rh.worst_case.worst,
                        h.worst_case.worst,
                        rh.worst_case.average,
                        h.worst_case.average,
                    )
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, (rh, h, rh_avg, h_avg)) in results.iter().enumerate() {
        eprintln!(
            "seed {seed}: worst case rh-ucrl {rh:.1} h-ucrl {h:.1}; average {rh_avg:.1} {h_avg:.1}"
        );
        assert!(rh >= h, "seed {seed}: rh-ucrl {rh} < h-ucrl {h}");
    }
}

/// Δs = 0.1 (a + d): the agent and the adversary push equally hard; the model knows it, with
/// an epistemic std of 0.01 everywhere.
struct Drift;

impl Model for Drift {
    fn name(&self) -> &'static str {
        "drift"
    }
    fn input_dim(&self) -> Option<usize> {
        Some(3)
    }
    fn output_dim(&self) -> Option<usize> {
        Some(1)
    }
    fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> {
        Err(Error::invalid("drift fit", "data", "a fixed model"))
    }
    fn predict_into(&self, x: &[f64], out: &mut Prediction) -> Result<()> {
        out.resize(x.len() / 3, 1);
        for (i, r) in x.chunks_exact(3).enumerate() {
            out.mean[i] = 0.1 * (r[1] + r[2]);
            out.epistemic_std[i] = 0.01;
            out.aleatoric_std[i] = 0.0;
        }
        Ok(())
    }
}

struct Home;

impl Task for Home {
    fn name(&self) -> &str {
        "home"
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, o: &[f64], _: &[f64], out: &mut [f64]) -> Result<()> {
        for (r, x) in out.iter_mut().zip(o) {
            *r = -x * x;
        }
        Ok(())
    }
}

fn small(strategy: RobustStrategy) -> ModelSearchConfig {
    let mut c = ModelSearchConfig {
        strategy,
        rounds: 2,
        ..Default::default()
    };
    c.agent.iterations = 5;
    c.adversary.iterations = 5;
    c.agent.steps = 20;
    c.adversary.steps = 20;
    c
}

#[test]
fn every_strategy_runs_and_the_result_does_not_depend_on_the_thread_count() {
    let starts = [vec![1.0], vec![-0.5]];
    for name in RobustStrategy::NAMES {
        let strategy: RobustStrategy = name.parse().unwrap();
        let run = |threads: usize| {
            with_threads(threads, || {
                search_on_model(&Drift, &[1.0], &Home, &starts, 1, 1, &small(strategy))
            })
            .unwrap()
        };
        let one = run(1);
        assert_eq!(one, run(2), "{name}");
        assert_eq!(one.rounds.len(), 2, "{name}");
        assert!(one.value.is_finite(), "{name}: {one:?}");
        // Without a searched adversary there is none to report.
        assert_eq!(
            one.rounds.iter().all(|r| r.adversary.is_empty()),
            !strategy.has_adversary(),
            "{name}"
        );
    }
}

#[test]
fn the_pessimistic_value_is_no_higher_than_the_adversary_free_return() {
    // The adversary can cancel the agent's push exactly, so the agent's pessimistic value
    // is far below what H-UCRL's optimistic search promises.
    let starts = [vec![1.0], vec![-1.0]];
    let rh = search_on_model(
        &Drift,
        &[1.0],
        &Home,
        &starts,
        1,
        1,
        &small(RobustStrategy::RhUcrl),
    )
    .unwrap();
    let h = search_on_model(
        &Drift,
        &[1.0],
        &Home,
        &starts,
        1,
        1,
        &small(RobustStrategy::Hucrl),
    )
    .unwrap();
    eprintln!("rh-ucrl value {:.3}, h-ucrl value {:.3}", rh.value, h.value);
    assert!(rh.value < h.value, "{} vs {}", rh.value, h.value);
    // The policy returned is the round with the largest pessimistic value.
    let best = rh
        .rounds
        .iter()
        .map(|r| r.pessimistic)
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(rh.value, best);
    assert_eq!(rh.params, rh.rounds[rh.round].agent[..2]);
}

#[test]
fn bad_settings_are_typed_errors() {
    let ok = small(RobustStrategy::RhUcrl);
    let starts = [vec![1.0]];
    let run = |c: &ModelSearchConfig, starts: &[Vec<f64>], scale: &[f64], dd: usize| {
        search_on_model(&Drift, scale, &Home, starts, 1, dd, c)
    };
    let invalid = |r: Result<_>, field: &str| match r {
        Err(Error::InvalidOption { name, .. }) => assert!(name.contains(field), "{name}"),
        other => panic!("{field}: {other:?}"),
    };
    invalid(
        run(
            &ModelSearchConfig {
                rounds: 0,
                ..ok.clone()
            },
            &starts,
            &[1.0],
            1,
        ),
        "rounds",
    );
    invalid(
        run(
            &ModelSearchConfig {
                beta: -1.0,
                ..ok.clone()
            },
            &starts,
            &[1.0],
            1,
        ),
        "beta",
    );
    invalid(
        run(
            &ModelSearchConfig {
                worst_fraction: 0.0,
                ..ok.clone()
            },
            &starts,
            &[1.0],
            1,
        ),
        "worst_fraction",
    );
    invalid(run(&ok, &[], &[1.0], 1), "start states");
    assert!(matches!(
        run(&ok, &[vec![1.0, 2.0]], &[1.0], 1),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        run(&ok, &[vec![f64::NAN]], &[1.0], 1),
        Err(Error::NonFinite { index: 0, .. })
    ));
    // The model takes (s, a, d) = 3 inputs: two disturbances do not fit it.
    assert!(matches!(
        run(&ok, &starts, &[1.0], 2),
        Err(Error::Dimension { .. })
    ));
    assert!(matches!(
        run(&ok, &starts, &[1.0], 0),
        Err(Error::Dimension { .. })
    ));

    let mut config = RobustConfig::default();
    config.model.bound = -1.0;
    let err = learn_model(&config, 0, None, || Ok(()))
        .err()
        .expect("a negative bound is refused");
    assert!(err.to_string().contains("bound"), "{err}");
    config.model.bound = 5.0;
    config.model.strategies.clear();
    assert!(learn_model(&config, 0, None, || Ok(())).is_err());
    assert!("nonsense".parse::<RobustStrategy>().is_err());
    assert_eq!(
        "dr".parse::<RobustStrategy>().unwrap(),
        RobustStrategy::DomainRandomization
    );
}

#[test]
fn the_model_experiment_writes_its_exploration_and_results_to_a_run_log() {
    let mut config = RobustConfig {
        scales: vec![1.0],
        eval_episodes: 2,
        ..Default::default()
    };
    config.search.steps = 40;
    config.adversary.iterations = 2;
    config.adversary.population = 4;
    config.adversary.elites = 2;
    config.model.explore_episodes = 2;
    config.model.starts = 2;
    config.model.strategies = vec![RobustStrategy::RhUcrl, RobustStrategy::Epopt];
    config.model.search.rounds = 1;
    for s in [
        &mut config.model.search.agent,
        &mut config.model.search.adversary,
    ] {
        s.iterations = 2;
        s.population = 4;
        s.elites = 2;
        s.steps = 40;
    }
    let dir = std::env::temp_dir().join(format!("rfx-robust-log-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let methods = [rfx_rl::robust::SearchMethod::Ars];
    let mut checks = 0;
    let report = rfx_lab::robust::run(
        rfx_lab::robust::Experiment::Model,
        &config,
        &methods,
        3..4,
        Some(&dir),
        |_| {},
        || {
            checks += 1;
            Ok(())
        },
    )
    .unwrap();
    let log = rfx_core::record::RunLog::open(&dir.join("model_seed3.mcap")).unwrap();
    assert_eq!(log.episodes.len(), 2);
    assert!(matches!(log.end, Some(rfx_core::record::RunEnd::Completed)));
    let results = log.messages("/results");
    assert_eq!(results.len(), 2);
    let runs: serde_json::Value = serde_json::from_str(&report.json().unwrap()).unwrap();
    for (k, (_, message)) in results.iter().enumerate() {
        assert_eq!(message["kind"], "robust-model");
        // The log holds what the report holds, number for number.
        assert_eq!(message["result"], runs[k], "result {k}");
    }
    assert_eq!(results[1].1["result"]["strategy"], "epopt");
    // `rfx inspect` lists them.
    let shown = rfx_lab::inspect::inspect(&log).unwrap();
    let worst = runs[0]["worst_case"]["worst"].as_f64().unwrap();
    assert!(shown.contains("[results] 2"), "{shown}");
    assert!(
        shown.lines().any(|l| l.starts_with("ars")
            && l.contains("rh-ucrl")
            && l.ends_with(&format!("{worst:.1}"))),
        "{shown}"
    );
    // Other experiments run no exploration: a log directory is refused, not ignored.
    let err = rfx_lab::robust::run(
        rfx_lab::robust::Experiment::Sweep,
        &config,
        &methods,
        0..1,
        Some(&dir),
        |_| {},
        || Ok(()),
    )
    .expect_err("sweep has no log");
    assert!(err.to_string().contains("log directory"), "{err}");
    // A stop asked for between the two methods' searches: the first method's results are in
    // the log, which is finished with the interruption.
    std::fs::remove_dir_all(&dir).ok();
    // One check per exploration event, then one before each method's searches (the same
    // seed as above, so the same events).
    let mut calls = 0;
    let both = [
        rfx_rl::robust::SearchMethod::Ars,
        rfx_rl::robust::SearchMethod::Cem,
    ];
    let err = rfx_lab::robust::run(
        rfx_lab::robust::Experiment::Model,
        &config,
        &both,
        3..4,
        Some(&dir),
        |_| {},
        || {
            calls += 1;
            if calls > checks {
                Err(rfx_core::Error::Interrupted {
                    reason: "test".into(),
                })
            } else {
                Ok(())
            }
        },
    )
    .expect_err("interrupted");
    assert!(err.to_string().contains("interrupted"), "{err}");
    let log = rfx_core::record::RunLog::open(&dir.join("model_seed3.mcap")).unwrap();
    assert!(
        matches!(&log.end, Some(rfx_core::record::RunEnd::Failed(e)) if e.contains("interrupted")),
        "{:?}",
        log.end
    );
    let results = log.messages("/results");
    assert_eq!(results.len(), 2);
    assert!(results.iter().all(|(_, m)| m["result"]["method"] == "ars"));
    // A later seed's log name already taken: refused before the first seed runs.
    std::fs::write(dir.join("model_seed5.mcap"), b"").unwrap();
    let mut ran = false;
    let err = rfx_lab::robust::run(
        rfx_lab::robust::Experiment::Model,
        &config,
        &methods,
        4..6,
        Some(&dir),
        |_| {},
        || {
            ran = true;
            Ok(())
        },
    )
    .expect_err("seed 5's log exists");
    assert!(!ran, "nothing ran");
    assert!(err.to_string().contains("model_seed5.mcap"), "{err}");
    assert!(!dir.join("model_seed4.mcap").exists());
    std::fs::remove_dir_all(&dir).ok();
}
