//! Tables for people: the per-episode table and lines, and the comparison summary.

use std::fmt::Write as _;

use rfx_core::explore::EpisodeMetrics;

use crate::run_result::RunResult;

/// The results table: one row per episode, with the model's mean error (`err`, mean of
/// `Σ_j |μ_j − Δs_j|`) and joint coverage (`cov`) beside σ on sets with true transitions.
pub fn table(r: &RunResult) -> String {
    let mut out = String::new();
    if !r.before_any_data.is_empty() {
        out.push_str("before any data: max Σσ_ep");
        for (set, max, _) in &r.before_any_data {
            let _ = write!(out, " {set} {max:.4}");
        }
        out.push('\n');
    }
    out.push_str(&episode_table(&r.episodes));
    out
}

/// [`table`] of any episodes (from a run log, say).
pub fn episode_table(episodes: &[EpisodeMetrics]) -> String {
    let mut out = String::new();
    let sets: Vec<&str> = episodes
        .first()
        .map(|m| m.uncertainty.iter().map(|u| u.0.as_str()).collect())
        .unwrap_or_default();
    let tasks: Vec<String> = episodes
        .iter()
        .find(|m| !m.zero_shot.is_empty())
        .map(|m| m.zero_shot.iter().map(|z| z.0.clone()).collect())
        .unwrap_or_default();
    let truth: Vec<bool> = sets
        .iter()
        .map(|s| {
            episodes
                .iter()
                .any(|m| m.model_error.iter().any(|e| e.set == *s))
        })
        .collect();
    let _ = write!(out, "{:>7} {:>6}", "episode", "data");
    for (s, t) in sets.iter().zip(&truth) {
        let _ = write!(
            out,
            " {:>12} {:>12}",
            format!("{s} max"),
            format!("{s} mean")
        );
        if *t {
            let _ = write!(out, " {:>12} {:>8}", format!("{s} err"), "cov");
        }
    }
    for t in &tasks {
        let _ = write!(out, " {t:>10}");
    }
    out.push('\n');
    for m in episodes {
        let _ = write!(out, "{:>7} {:>6}", m.episode, m.train_size);
        for (u, t) in m.uncertainty.iter().zip(&truth) {
            let _ = write!(out, " {:>12.4} {:>12.4}", u.1, u.2);
            match m.model_error.iter().find(|e| e.set == u.0) {
                Some(e) => {
                    let _ = write!(out, " {:>12.4} {:>8.3}", e.mean, e.coverage_joint);
                }
                None if *t => {
                    let _ = write!(out, " {:>12} {:>8}", "", "");
                }
                None => {}
            }
        }
        for t in &tasks {
            match m.zero_shot.iter().find(|z| &z.0 == t) {
                Some(z) => {
                    let _ = write!(out, " {:>10.1}", z.1);
                }
                None => {
                    let _ = write!(out, " {:>10}", "");
                }
            }
        }
        out.push('\n');
    }
    out
}

/// One line per episode: the uncertainty on each evaluation set and the zero-shot returns,
/// each with the model's mean error against the truth and the joint coverage of its calibrated
/// interval where the truth is known (on a task, the transitions its controller visited).
pub fn episode_line(m: &EpisodeMetrics) -> String {
    let mut s = format!("episode {:>3}  data {:>5}", m.episode, m.train_size);
    let error = |set: &str| m.model_error.iter().find(|e| e.set == set);
    for (name, max, mean) in &m.uncertainty {
        let _ = write!(s, "  {name} max {max:.4} mean {mean:.4}");
        if let Some((_, relative, _)) = m.uncertainty_normalized.iter().find(|u| &u.0 == name) {
            let _ = write!(s, " (relative {relative:.4})");
        }
        if let Some(e) = error(name) {
            let _ = write!(s, " err {:.4} cov {:.2}", e.mean, e.coverage_joint);
        }
    }
    for (name, ret) in &m.zero_shot {
        let _ = write!(s, "  {name} {ret:.1}");
        if let Some(e) = error(name) {
            let _ = write!(s, " (err {:.4} cov {:.2})", e.mean, e.coverage_joint);
        }
    }
    if let Some(v) = m.violations {
        let _ = write!(s, "  violations {v}");
    }
    if let Some(v) = m.interventions {
        let _ = write!(s, "  filtered {v}");
    }
    let _ = write!(
        s,
        "  α {}  plan {:.1}s fit {:.1}s zero-shot {:.1}s",
        m.alpha
            .iter()
            .map(|a| format!("{a:.2}"))
            .collect::<Vec<_>>()
            .join("/"),
        m.plan_seconds,
        m.fit_seconds,
        m.zero_shot_seconds
    );
    s
}

/// A Markdown table summarising runs per strategy and model (mean ± standard deviation over
/// the seeds): max `Σσ_ep` on each evaluation set after episodes 5, 10 and the last, each
/// zero-shot task's return with the final model and its running best over the evaluated
/// episodes, and the wall time of one run.
pub fn summary(results: &[RunResult]) -> String {
    let mut groups: Vec<(String, Vec<&RunResult>)> = Vec::new();
    for r in results {
        let key = format!("{} / {}", r.config.strategy, r.config.model.kind);
        match groups.iter_mut().find(|g| g.0 == key) {
            Some(g) => g.1.push(r),
            None => groups.push((key, vec![r])),
        }
    }
    let Some(first) = results.first() else {
        return String::new();
    };
    let sets: Vec<String> = first
        .episodes
        .first()
        .map(|m| m.uncertainty.iter().map(|u| u.0.clone()).collect())
        .unwrap_or_default();
    let tasks: Vec<String> = first
        .episodes
        .iter()
        .find(|m| !m.zero_shot.is_empty())
        .map(|m| m.zero_shot.iter().map(|z| z.0.clone()).collect())
        .unwrap_or_default();
    let last = first.config.episodes.saturating_sub(1);
    let checkpoints: Vec<usize> = [5, 10]
        .into_iter()
        .filter(|&e| e < last)
        .chain([last])
        .collect();

    let mut out = String::from("| strategy / model | seeds |");
    let mut rule = String::from("|---|---|");
    for s in &sets {
        for e in &checkpoints {
            let _ = write!(out, " {s} max σ ep {e} |");
            rule.push_str("---|");
        }
    }
    for t in &tasks {
        let _ = write!(out, " {t} final | {t} best |");
        rule.push_str("---|---|");
    }
    out.push_str(" seconds |\n");
    rule.push_str("---|\n");
    out.push_str(&rule);
    for (key, runs) in &groups {
        let _ = write!(out, "| {key} | {} |", runs.len());
        for s in &sets {
            for &e in &checkpoints {
                let values: Vec<f64> = runs
                    .iter()
                    .filter_map(|r| r.episodes.get(e))
                    .filter_map(|m| m.uncertainty.iter().find(|u| &u.0 == s))
                    .map(|u| u.1)
                    .collect();
                let _ = write!(out, " {} |", mean_sd(&values, 4));
            }
        }
        for t in &tasks {
            let returns = |r: &RunResult| -> Vec<f64> {
                r.episodes
                    .iter()
                    .filter_map(|m| m.zero_shot.iter().find(|z| &z.0 == t))
                    .map(|z| z.1)
                    .collect()
            };
            let finals: Vec<f64> = runs
                .iter()
                .filter_map(|r| returns(r).last().copied())
                .collect();
            let best: Vec<f64> = runs
                .iter()
                .filter_map(|r| returns(r).into_iter().reduce(f64::max))
                .collect();
            let _ = write!(out, " {} | {} |", mean_sd(&finals, 1), mean_sd(&best, 1));
        }
        let seconds: Vec<f64> = runs.iter().map(|r| r.seconds).collect();
        let _ = writeln!(out, " {} |", mean_sd(&seconds, 0));
    }
    out
}

fn mean_sd(values: &[f64], digits: usize) -> String {
    if values.is_empty() {
        return "–".into();
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() == 1 {
        return format!("{mean:.digits$}");
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    format!("{mean:.digits$} ± {:.digits$}", var.sqrt())
}
