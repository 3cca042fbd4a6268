//! Metrics as CSV: one row per (run, episode, evaluation set), one column per zero-shot task
//! named after it.

use rfx_core::explore::{EpisodeMetrics, ExplorerConfig};

use crate::error::{Error, Result};
use crate::run_result::RunResult;

const LEADING: [&str; 9] = [
    "env",
    "strategy",
    "model",
    "seed",
    "episode",
    "train_size",
    "set",
    "max_sigma",
    "mean_sigma",
];
const TRAILING: [&str; 15] = [
    "information_gain",
    "plan_seconds",
    "fit_seconds",
    "zero_shot_seconds",
    "evaluation_seconds",
    "event_seconds",
    "episode_seconds",
    "violations",
    "max_error",
    "mean_error",
    "coverage",
    "coverage_per_output",
    "max_sigma_normalized",
    "mean_sigma_normalized",
    "exploration_task",
];

/// What the metrics CSV reads of a run: a finished [`RunResult`], or a sweep point's record.
#[derive(Debug, Clone, Copy)]
pub struct RunView<'a> {
    /// The system's name.
    pub env: &'a str,
    /// The run's settings.
    pub config: &'a ExplorerConfig,
    /// Its per-episode metrics.
    pub episodes: &'a [EpisodeMetrics],
}

impl<'a> From<&'a RunResult> for RunView<'a> {
    fn from(r: &'a RunResult) -> Self {
        RunView {
            env: &r.env,
            config: &r.config,
            episodes: &r.episodes,
        }
    }
}

/// Every zero-shot task of `results`, in order of first appearance.
pub fn task_names(results: &[RunResult]) -> Vec<String> {
    let views: Vec<RunView<'_>> = results.iter().map(RunView::from).collect();
    view_task_names(&views)
}

fn view_task_names(runs: &[RunView<'_>]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    let episodes = runs.iter().flat_map(|r| r.episodes);
    for (name, _) in episodes.flat_map(|m: &EpisodeMetrics| &m.zero_shot) {
        if !names.contains(name) {
            names.push(name.clone());
        }
    }
    names
}

/// CSV text of `header` and `rows`: the one writer behind every report's CSV.
pub fn csv_text<R: AsRef<[String]>>(
    header: &[&str],
    rows: impl IntoIterator<Item = R>,
) -> Result<String> {
    let err = |e: csv::Error| Error::Config(format!("csv: {e}"));
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header).map_err(err)?;
    for row in rows {
        w.write_record(row.as_ref()).map_err(err)?;
    }
    let bytes = w
        .into_inner()
        .map_err(|e| Error::Config(format!("csv: {e}")))?;
    String::from_utf8(bytes).map_err(|e| Error::Config(format!("csv: {e}")))
}

/// The CSV text of `results`. Floats are written in full (they read back to the same bits);
/// a task not evaluated in an episode is an empty cell.
pub fn csv(results: &[RunResult]) -> Result<String> {
    let views: Vec<RunView<'_>> = results.iter().map(RunView::from).collect();
    let (header, rows, _) = csv_rows(&views);
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    csv_text(&header, rows)
}

/// The header and rows of [`csv`] for `runs`, with the index of the run each row is from.
pub fn csv_rows(runs: &[RunView<'_>]) -> (Vec<String>, Vec<Vec<String>>, Vec<usize>) {
    let tasks = view_task_names(runs);
    let header: Vec<String> = LEADING
        .iter()
        .map(|s| s.to_string())
        .chain(tasks.iter().cloned())
        .chain(TRAILING.iter().map(|s| s.to_string()))
        .collect();
    let mut rows = Vec::new();
    let mut owner = Vec::new();
    for (index, r) in runs.iter().enumerate() {
        for m in r.episodes {
            for (set, max, mean) in &m.uncertainty {
                let mut row: Vec<String> = vec![
                    r.env.to_string(),
                    r.config.strategy.to_string(),
                    r.config.model.kind.to_string(),
                    r.config.seed.to_string(),
                    m.episode.to_string(),
                    m.train_size.to_string(),
                    set.clone(),
                    max.to_string(),
                    mean.to_string(),
                ];
                for t in &tasks {
                    row.push(
                        m.zero_shot
                            .iter()
                            .find(|z| &z.0 == t)
                            .map(|z| z.1.to_string())
                            .unwrap_or_default(),
                    );
                }
                row.extend([
                    m.information_gain.to_string(),
                    m.plan_seconds.to_string(),
                    m.fit_seconds.to_string(),
                    m.zero_shot_seconds.to_string(),
                    m.evaluation_seconds.to_string(),
                    m.event_seconds.to_string(),
                    m.seconds.to_string(),
                    m.violations.map(|v| v.to_string()).unwrap_or_default(),
                ]);
                // Against the truth, where the set has it: empty cells otherwise.
                let error = m.model_error.iter().find(|e| &e.set == set);
                row.extend(
                    [
                        error.map(|e| e.max),
                        error.map(|e| e.mean),
                        error.map(|e| e.coverage_joint),
                    ]
                    .map(|v| v.map(|v| v.to_string()).unwrap_or_default()),
                );
                // One cell, `;`-separated, so the columns stay the same for any system.
                row.push(
                    error
                        .map(|e| {
                            e.coverage
                                .iter()
                                .map(f64::to_string)
                                .collect::<Vec<_>>()
                                .join(";")
                        })
                        .unwrap_or_default(),
                );
                let normalized = m.uncertainty_normalized.iter().find(|u| &u.0 == set);
                row.extend(
                    [normalized.map(|u| u.1), normalized.map(|u| u.2)]
                        .map(|v| v.map(|v| v.to_string()).unwrap_or_default()),
                );
                // The task a task-planning strategy explored on; empty for reward-free ones.
                row.push(r.config.exploration_task.clone().unwrap_or_default());
                rows.push(row);
                owner.push(index);
            }
        }
    }
    (header, rows, owner)
}
