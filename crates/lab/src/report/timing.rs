//! Where a run's time goes: per episode, planning, fitting, evaluating σ, the zero-shot tasks,
//! logging and what is left (the system's own steps and per-step bookkeeping).

use std::fmt::Write as _;

use rfx_core::explore::EpisodeMetrics;

/// The parts of an episode's time, in the order they are shown.
const PARTS: [&str; 6] = ["plan", "fit", "evaluate", "zero-shot", "logging", "other"];

/// An episode's time split into [`PARTS`], and its whole. `None` for an episode recorded
/// before rfx measured the whole episode (its parts would not add up to anything).
fn split(m: &EpisodeMetrics) -> Option<([f64; 6], f64)> {
    if m.seconds <= 0.0 {
        return None;
    }
    let measured = m.plan_seconds
        + m.fit_seconds
        + m.evaluation_seconds
        + m.zero_shot_seconds
        + m.event_seconds;
    let other = (m.seconds - measured).max(0.0);
    Some((
        [
            m.plan_seconds,
            m.fit_seconds,
            m.evaluation_seconds,
            m.zero_shot_seconds,
            m.event_seconds,
            other,
        ],
        m.seconds,
    ))
}

fn row(out: &mut String, label: &str, parts: &[f64; 6], total: f64) {
    let _ = write!(out, "{label:>8} {total:>9.2}");
    for p in parts {
        let share = if total > 0.0 { 100.0 * p / total } else { 0.0 };
        let _ = write!(out, " {p:>8.2} {share:>3.0}%");
    }
    out.push('\n');
}

/// The per-episode table of where the time went, and the run's totals. "logging" is the time
/// in the run's event handler (the log's recording, a progress display); "other" is what the
/// measured parts leave of the episode's wall time.
pub fn timing_table(episodes: &[EpisodeMetrics]) -> String {
    let mut out = String::new();
    let _ = write!(out, "{:>8} {:>9}", "episode", "total s");
    for p in PARTS {
        let _ = write!(out, " {p:>13}");
    }
    out.push('\n');
    let mut sum = [0.0; 6];
    let mut total = 0.0;
    let mut untimed = 0;
    for m in episodes {
        match split(m) {
            Some((parts, whole)) => {
                row(&mut out, &m.episode.to_string(), &parts, whole);
                for (s, p) in sum.iter_mut().zip(parts) {
                    *s += p;
                }
                total += whole;
            }
            None => untimed += 1,
        }
    }
    if untimed < episodes.len() {
        row(&mut out, "all", &sum, total);
    }
    if untimed > 0 {
        let _ = writeln!(
            out,
            "{untimed} of {} episodes were recorded without their whole time (a log from \
             before rfx measured it): left out",
            episodes.len()
        );
    }
    out
}

/// One line: the run's time split into its parts, as shares of the whole.
pub fn timing_line(episodes: &[EpisodeMetrics]) -> Option<String> {
    let mut sum = [0.0; 6];
    let mut total = 0.0;
    for (parts, whole) in episodes.iter().filter_map(split) {
        for (s, p) in sum.iter_mut().zip(parts) {
            *s += p;
        }
        total += whole;
    }
    if total <= 0.0 {
        return None;
    }
    let parts: Vec<String> = PARTS
        .iter()
        .zip(sum)
        .map(|(name, s)| format!("{name} {:.0} %", 100.0 * s / total))
        .collect();
    Some(format!(
        "time: {} of {total:.1} s in episodes",
        parts.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(i: usize, seconds: f64) -> EpisodeMetrics {
        EpisodeMetrics {
            episode: i,
            train_size: 0,
            holdout_size: 0,
            fit_loss: 0.0,
            alpha: vec![],
            coverage: vec![],
            uncertainty: vec![],
            uncertainty_normalized: vec![],
            target_std: vec![],
            model_error: vec![],
            zero_shot: vec![],
            information_gain: 0.0,
            violations: None,
            interventions: None,
            plan_seconds: 4.0,
            fit_seconds: 2.0,
            zero_shot_seconds: 1.0,
            evaluation_seconds: 0.5,
            event_seconds: 0.25,
            seconds,
        }
    }

    #[test]
    fn the_parts_and_what_they_leave_add_up_to_the_episode() {
        let table = timing_table(&[episode(0, 10.0), episode(1, 10.0)]);
        let lines: Vec<&str> = table.lines().collect();
        assert!(lines[0].contains("plan") && lines[0].contains("other"));
        // 10 s: plan 4 (40 %), fit 2, evaluate 0.5, zero-shot 1, logging 0.25, other 2.25.
        assert_eq!(
            lines[1].split_whitespace().collect::<Vec<_>>(),
            [
                "0", "10.00", "4.00", "40%", "2.00", "20%", "0.50", "5%", "1.00", "10%", "0.25",
                "2%", "2.25", "22%"
            ]
        );
        assert!(lines[3].starts_with("     all     20.00     8.00  40%"));
        assert_eq!(
            timing_line(&[episode(0, 10.0)]).as_deref(),
            Some(
                "time: plan 40 %, fit 20 %, evaluate 5 %, zero-shot 10 %, logging 2 %, \
                 other 22 % of 10.0 s in episodes"
            )
        );
    }

    #[test]
    fn episodes_from_older_logs_are_left_out_and_said_so() {
        let table = timing_table(&[episode(0, 0.0), episode(1, 8.0)]);
        assert!(table.contains("\n       1      8.00"));
        assert!(table.contains("1 of 2 episodes were recorded without their whole time"));
        assert!(
            timing_table(&[episode(0, 0.0)])
                .lines()
                .all(|l| !l.contains("all"))
        );
        assert_eq!(timing_line(&[episode(0, 0.0)]), None);
    }
}
