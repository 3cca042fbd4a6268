//! The arm through the whole session: its evaluation sets, zero-shot tasks, σ map and run log,
//! with two actions and eight observations; the same seed gives the same bits.

use rfx_core::model::ModelKind;
use rfx_core::plan::Strategy;
use rfx_lab::LogTarget;
use rfx_lab::preset::Preset;
use rfx_sim::EnvKind;

use crate::common::{log_dir, tiny};

fn arm_tiny(episodes: usize) -> rfx_core::explore::ExplorerConfig {
    let base = Preset::Fast.config(EnvKind::Arm, Strategy::Opax, ModelKind::Ensemble, 2, 4);
    // The pendulum's tiny budgets with the arm's own horizons scaled down with them.
    let mut c = tiny(episodes);
    assert_eq!(base.mpc.icem.horizon, 30);
    assert_eq!(base.zero_shot_mpc.icem.horizon, 40);
    c.mpc.icem.horizon = 6;
    c.zero_shot_mpc.icem.horizon = 8;
    c
}

#[test]
fn a_tiny_arm_run_measures_its_sets_and_tasks_and_repeats_bit_for_bit() {
    let dir = log_dir("arm");
    let log = dir.join("arm.mcap");
    let run =
        |log: Option<&LogTarget>| rfx_lab::run(EnvKind::Arm, arm_tiny(2), log, |_| {}).unwrap();
    let r = run(Some(&LogTarget::file(&log)));
    assert_eq!(r.env, "arm");
    assert!(log.exists());
    let last = r.episodes.last().unwrap();
    let sets: Vec<&str> = last.model_error.iter().map(|e| e.set.as_str()).collect();
    assert_eq!(sets, ["reference", "wide", "reach", "hold"]);
    for e in &last.model_error {
        assert_eq!(e.per_dim.len(), 8, "{e:?}");
        assert!(e.mean.is_finite() && e.mean > 0.0, "{e:?}");
    }
    let tasks: Vec<&str> = last.zero_shot.iter().map(|(t, _)| t.as_str()).collect();
    assert_eq!(tasks, ["reach", "hold"]);
    // Reach: −distance per step, at most 0.36 m away in a 0.21 m workspace, for 20 steps.
    let reach = last.zero_shot[0].1;
    assert!(reach < 0.0 && reach > -20.0 * 0.4, "{reach}");
    assert!(
        last.uncertainty
            .iter()
            .all(|(_, max, mean)| max >= mean && *mean > 0.0)
    );
    let again = run(None);
    let bits = |r: &rfx_lab::RunResult| {
        r.episodes
            .iter()
            .flat_map(|m| {
                m.uncertainty
                    .iter()
                    .map(|u| u.1)
                    .chain(m.zero_shot.iter().map(|z| z.1))
                    .chain(m.model_error.iter().map(|e| e.mean))
            })
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&r), bits(&again));
    std::fs::remove_dir_all(&dir).ok();
}
