//! The model against the truth in a run: every evaluation set of a built-in system carries its
//! true transitions, so each episode reports the error and the calibrated interval's coverage
//! beside σ, on the sets and on the states the zero-shot controllers visited.

use rfx_lab::report;
use rfx_sim::EnvKind;

use crate::common::tiny;

#[test]
fn each_episode_measures_the_model_against_the_truth() {
    let r = rfx_lab::run(EnvKind::Pendulum, tiny(3), None, |_| {}).unwrap();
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
}
