//! The model against the truth in a run: every evaluation set of a built-in system carries its
//! true transitions, so each episode reports the error and the calibrated interval's coverage
//! beside σ, on the sets and on the states the zero-shot controllers visited; the run log's
//! `/sigma_map` carries the error on its grid beside σ.

use rfx_lab::report;
use rfx_sim::{EnvKind, SystemConfig};

use crate::common::tiny;

#[test]
fn each_episode_measures_the_model_against_the_truth() {
    let mut r = rfx_lab::run(EnvKind::Pendulum, tiny(3), None, |_| {}).unwrap();
    for m in &r.episodes {
        let sets: Vec<&str> = m.model_error.iter().map(|e| e.set.as_str()).collect();
        // Zero-shot tasks are evaluated every second episode and after the last.
        let expected: &[&str] = if m.episode == 1 {
            &["reference", "wide"]
        } else {
            &["reference", "wide", "swing-up", "keep-down"]
        };
        assert_eq!(sets, expected, "episode {}", m.episode);
        for e in &m.model_error {
            assert!(
                e.mean.is_finite() && e.mean > 0.0 && e.max >= e.mean,
                "{e:?}"
            );
            assert_eq!(e.per_dim.len(), 3);
            let sum: f64 = e.per_dim.iter().sum();
            assert!((sum - e.mean).abs() < 1e-9 * (1.0 + e.mean), "{e:?}");
            assert!((0.0..=1.0).contains(&e.coverage_joint));
            assert!(e.coverage.iter().all(|c| *c >= e.coverage_joint));
        }
        let visited = m.model_error.iter().find(|e| e.set == "swing-up");
        if let Some(e) = visited {
            assert_eq!(e.points, 20, "one point per zero-shot step");
        }
    }
    // The line, the table and the CSV show it.
    let last = r.episodes.last().unwrap();
    assert!(report::episode_line(last).contains(" err "));
    assert!(report::table(&r).contains("reference err"));
    let csv = report::csv(std::slice::from_ref(&r)).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = header.iter().position(|h| *h == "mean_error").unwrap();
    for row in csv.lines().skip(1) {
        let cell = row.split(',').nth(column).unwrap();
        assert!(cell.parse::<f64>().unwrap() > 0.0, "{row}");
    }
    // Each output's coverage, in one cell, as the metrics hold it.
    let per_output = header
        .iter()
        .position(|h| *h == "coverage_per_output")
        .unwrap();
    let set = header.iter().position(|h| *h == "set").unwrap();
    let episode = header.iter().position(|h| *h == "episode").unwrap();
    for row in csv.lines().skip(1) {
        let cells: Vec<&str> = row.split(',').collect();
        let m = &r.episodes[cells[episode].parse::<usize>().unwrap()];
        let e = m.model_error.iter().find(|e| e.set == cells[set]).unwrap();
        let parsed: Vec<f64> = cells[per_output]
            .split(';')
            .map(|c| c.parse().unwrap())
            .collect();
        assert_eq!(parsed, e.coverage, "{row}");
    }
    // The last column names the task a task-planning strategy explored on, empty otherwise.
    let task_of = |csv: &str| -> Vec<String> {
        csv.lines()
            .skip(1)
            .map(|l| l.rsplit(',').next().unwrap_or("?").to_string())
            .collect()
    };
    assert_eq!(header.last(), Some(&"exploration_task"));
    assert!(task_of(&csv).iter().all(String::is_empty), "{csv}");
    r.config.strategy = rfx_core::plan::Strategy::Hucrl;
    r.config.exploration_task = Some("keep-down".into());
    let csv = report::csv(std::slice::from_ref(&r)).unwrap();
    let tasks = task_of(&csv);
    assert!(
        !tasks.is_empty() && tasks.iter().all(|t| t == "keep-down"),
        "{csv}"
    );
}

#[test]
fn the_log_maps_the_models_error_beside_sigma_on_the_grid() {
    let d = crate::common::log_dir("error-map");
    let path = d.join("run.mcap");
    let r = rfx_lab::run(
        EnvKind::Pendulum,
        tiny(2),
        Some(&rfx_lab::LogTarget::file(&path)),
        |_| {},
    )
    .unwrap();
    let log = rfx_core::record::RunLog::open(&path).unwrap();
    let maps = log.messages("/sigma_map");
    assert_eq!(maps.len(), 2);
    // The last map is the final model's: its error is Σ_j |μ_j − Δs_j| on the grid's truth.
    let grid = SystemConfig::default_for(EnvKind::Pendulum)
        .sigma_map()
        .unwrap();
    let truth = grid.targets.as_deref().unwrap();
    let p = r.model.as_model().predict(&grid.inputs).unwrap();
    let logged = &maps[1].1;
    let rows = logged["error"].as_array().unwrap();
    assert_eq!(rows.len(), grid.y.len());
    for (j, row) in rows.iter().enumerate() {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), grid.x.len());
        for (i, value) in row.iter().enumerate() {
            let k = (j * grid.x.len() + i) * 3;
            let expect: f64 = (k..k + 3).map(|k| (p.mean[k] - truth[k]).abs()).sum();
            let got = value.as_f64().unwrap();
            assert!(
                (got - expect).abs() <= 1e-12 * (1.0 + expect),
                "({i}, {j}): {got} against {expect}"
            );
        }
    }
    // The two grids are different measurements, each episode's its own model's, and the error
    // is not zero in bulk.
    assert_ne!(logged["error"], logged["sigma"]);
    assert_ne!(logged["error"], maps[0].1["error"]);
    let total: f64 = rows
        .iter()
        .flat_map(|r| r.as_array().unwrap())
        .map(|v| v.as_f64().unwrap())
        .sum();
    assert!(total > 1e-3, "{total}");
    std::fs::remove_dir_all(&d).ok();
}
