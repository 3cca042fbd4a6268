//! Tables for people: the per-episode table and lines, and the comparison summary.

use std::fmt::Write as _;

use rfx_core::explore::EpisodeMetrics;

use crate::run_result::RunResult;
use crate::stats::{median, quantile};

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

/// The widest [`episode_line`], in characters: a 100-column terminal.
pub const LINE_WIDTH: usize = 100;

/// One line per episode, at most [`LINE_WIDTH`] characters: max `Σσ_ep` on each evaluation
/// set, the model's mean error against the truth on the first set that has it, the zero-shot
/// returns when solved (four significant digits), safety counts, and the episode's seconds.
/// What does not fit (the means, α, coverage, per-phase seconds) is in the run's log and
/// metrics file; when a line would run over, the least important parts go first: the tasks
/// (the last first), then the safety counts, then the sets after the first.
pub fn episode_line(m: &EpisodeMetrics) -> String {
    // (text, priority, group): the lowest priority is dropped first; parts of one group are
    // joined by one space, groups by two.
    let mut parts: Vec<(String, u32, u8)> = vec![(
        format!("ep {:>2}  n {:>4}", m.episode, m.train_size),
        u32::MAX,
        0,
    )];
    for (k, (name, max, _)) in m.uncertainty.iter().enumerate() {
        let (label, priority) = if k == 0 {
            ("σ ", 100)
        } else {
            ("", 60 - k.min(10) as u32)
        };
        parts.push((format!("{label}{name} {max:.4}"), priority, 1));
    }
    if let Some(e) = m
        .uncertainty
        .iter()
        .find_map(|u| m.model_error.iter().find(|e| e.set == u.0))
    {
        parts.push((format!("err {:.4}", e.mean), 90, 2));
    }
    for (k, (name, ret)) in m.zero_shot.iter().enumerate() {
        parts.push((
            format!("{name} {}", significant(*ret)),
            40 - k.min(30) as u32,
            3,
        ));
    }
    if let Some(v) = m.violations {
        parts.push((format!("violations {v}"), 50, 4));
    }
    if let Some(v) = m.interventions {
        parts.push((format!("filtered {v}"), 49, 4));
    }
    parts.push((format!("{:.1} s", m.seconds), 95, 5));
    let join = |parts: &[(String, u32, u8)]| -> String {
        let mut line = String::new();
        for (i, (text, _, group)) in parts.iter().enumerate() {
            if i > 0 {
                line.push_str(if parts[i - 1].2 == *group { " " } else { "  " });
            }
            line.push_str(text);
        }
        line
    };
    let mut line = join(&parts);
    // The head has the highest priority, so it is the last part standing.
    while line.chars().count() > LINE_WIDTH && parts.len() > 1 {
        let lowest = (0..parts.len()).min_by_key(|&i| parts[i].1).unwrap_or(0);
        parts.remove(lowest);
        line = join(&parts);
    }
    line
}

/// `v` to four significant digits in at most six characters below 10 000 in magnitude
/// (`-1235`, `-365.2`, `-0.005`).
fn significant(v: f64) -> String {
    let digits = match v.abs() {
        a if a >= 1000.0 => 0,
        a if a >= 100.0 => 1,
        a if a >= 10.0 => 2,
        _ => 3,
    };
    format!("{v:.digits$}")
}

/// A Markdown table summarising runs per strategy and model, each cell the median over the
/// seeds with the interquartile range (`median [q1, q3]`, as the paper reports 10 seeds):
/// max `Σσ_ep` on each evaluation set after episodes 5, 10 and the last, each zero-shot
/// task's return in the last episode it was solved by 5, by 10 and at the end (that episode's
/// return, as the reference logs it, not a running best), and the wall time of one run.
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
        for e in &checkpoints {
            let _ = write!(out, " {t} ep {e} |");
            rule.push_str("---|");
        }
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
                let _ = write!(out, " {} |", median_iqr(&values, 4));
            }
        }
        for t in &tasks {
            for &e in &checkpoints {
                // The return of the last episode up to `e` the task was solved after.
                let values: Vec<f64> = runs
                    .iter()
                    .filter_map(|r| {
                        r.episodes
                            .iter()
                            .take(e + 1)
                            .filter_map(|m| m.zero_shot.iter().find(|z| &z.0 == t))
                            .map(|z| z.1)
                            .next_back()
                    })
                    .collect();
                let _ = write!(out, " {} |", median_iqr(&values, 1));
            }
        }
        let seconds: Vec<f64> = runs.iter().map(|r| r.seconds).collect();
        let _ = writeln!(out, " {} |", median_iqr(&seconds, 0));
    }
    out
}

/// `median [q1, q3]` of the values that are not NaN; the value alone for one, `–` for none.
fn median_iqr(values: &[f64], digits: usize) -> String {
    match values.iter().filter(|x| !x.is_nan()).count() {
        0 => "–".into(),
        1 => format!("{:.digits$}", median(values)),
        _ => format!(
            "{:.digits$} [{:.digits$}, {:.digits$}]",
            median(values),
            quantile(values, 0.25),
            quantile(values, 0.75)
        ),
    }
}

#[cfg(test)]
mod tests {
    use rfx_core::accuracy::SetError;

    use super::*;

    fn episode(sets: &[&str], tasks: &[&str]) -> EpisodeMetrics {
        let error = |set: &str| SetError {
            coverage: vec![0.9; 3],
            coverage_joint: 0.8,
            max: 0.5,
            mean: 0.012_345,
            per_dim: vec![0.004_115; 3],
            points: 100,
            set: set.into(),
        };
        EpisodeMetrics {
            episode: 24,
            train_size: 5_000,
            holdout_size: 0,
            fit_loss: 0.0,
            alpha: vec![1.0; 5],
            coverage: vec![0.9; 5],
            uncertainty: sets.iter().map(|s| (s.to_string(), 12.3456, 1.0)).collect(),
            uncertainty_normalized: sets.iter().map(|s| (s.to_string(), 1.0, 1.0)).collect(),
            target_std: vec![1.0; 5],
            model_error: sets.iter().map(|s| error(s)).collect(),
            zero_shot: tasks.iter().map(|t| (t.to_string(), -1234.56)).collect(),
            information_gain: 0.0,
            violations: Some(1234),
            interventions: Some(4321),
            plan_seconds: 1.0,
            fit_seconds: 1.0,
            zero_shot_seconds: 1.0,
            evaluation_seconds: 0.0,
            event_seconds: 0.0,
            seconds: 1234.5,
        }
    }

    #[test]
    fn a_cell_is_the_median_and_the_quartiles() {
        assert_eq!(median_iqr(&[1.0, 2.0, 3.0, 4.0], 2), "2.50 [1.75, 3.25]");
        assert_eq!(median_iqr(&[f64::NAN, 7.0], 0), "7");
        assert_eq!(median_iqr(&[], 0), "–");
    }

    #[test]
    fn a_built_in_systems_episode_line_fits_a_terminal_whole() {
        let mut m = episode(&["reference", "wide"], &["swing-up", "keep-down"]);
        (m.violations, m.interventions) = (None, None);
        m.seconds = 123.4;
        let line = episode_line(&m);
        assert!(line.chars().count() <= LINE_WIDTH, "{line}");
        for part in [
            "ep 24",
            "n 5000",
            "σ reference 12.3456 wide 12.3456",
            "err 0.0123",
            "swing-up -1235 keep-down -1235",
            "123.4 s",
        ] {
            assert!(line.contains(part), "{part:?} missing from {line}");
        }
    }

    #[test]
    fn a_line_that_would_run_over_drops_the_last_tasks_first() {
        let mut m = episode(&["reference", "wide"], &["swing-up", "keep-down"]);
        m.interventions = None;
        let line = episode_line(&m);
        assert!(line.chars().count() <= LINE_WIDTH, "{line}");
        assert!(
            line.contains("violations 1234") && !line.contains("keep-down"),
            "{line}"
        );
        let m = episode(
            &["reference", "wide", "visited-by-random"],
            &["run-forward", "run-backward", "balance", "reach-the-target"],
        );
        let line = episode_line(&m);
        assert!(line.chars().count() <= LINE_WIDTH, "{line}");
        assert!(
            line.contains("σ reference 12.3456") && line.contains("1234.5 s"),
            "{line}"
        );
        assert!(line.contains("err 0.0123"), "{line}");
        assert!(!line.contains("reach-the-target"), "{line}");
    }
}
