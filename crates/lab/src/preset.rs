//! Settings that finish a run in minutes on 2 cores, per system.

use rfx_core::explore::ExplorerConfig;
use rfx_core::model::ModelKind;
use rfx_core::plan::{IcemConfig, MpcConfig, Strategy};
use rfx_sim::EnvKind;

/// Seconds the exploration planner looks ahead: the pendulum's 15 steps of 0.05 s.
const LOOK_AHEAD_SECONDS: f64 = 0.75;

/// Settings that finish a pendulum run in minutes on 2 cores: iCEM with 100 candidates decaying
/// over 3 iterations and horizon 15 during exploration (information gain is a smooth, dense
/// reward), 200 candidates and 4 iterations with horizon 20 for the zero-shot tasks (a
/// swing-up needs the longer search), and a 5 × 2×64 ensemble. The cart-pole's horizons are
/// 30 and 50 steps.
pub fn preset(
    env: EnvKind,
    strategy: Strategy,
    model: ModelKind,
    episodes: usize,
    seed: u64,
) -> ExplorerConfig {
    let mut config = common(strategy, model, episodes, seed);
    // The cart-pole steps at dt = 0.02 s against the pendulum's 0.05 s: its horizons look
    // as far ahead in seconds (0.6 s exploring, 1 s for the tasks, whose swing-up reward is
    // sparse in time and whose balance reward is 0/1, so a short look-ahead sees only ties).
    if env == EnvKind::CartPole {
        config.mpc.icem.horizon = 30;
        config.zero_shot_mpc.icem.horizon = 50;
    }
    config
}

/// Settings for a system rfx knows nothing about (a Gymnasium environment, say): the
/// pendulum's planner and model, with the exploration horizon covering the same 0.75 s
/// at the system's `dt` (5 to 50 steps), episodes of `episode_steps` when the environment
/// has a step limit (200 otherwise), and no zero-shot tasks (a foreign system has none).
pub fn foreign(dt: f64, episode_steps: Option<usize>, seed: u64) -> ExplorerConfig {
    let mut config = common(Strategy::Opax, ModelKind::Ensemble, 10, seed);
    if dt.is_finite() && dt > 0.0 {
        config.mpc.icem.horizon = ((LOOK_AHEAD_SECONDS / dt).round() as usize).clamp(5, 50);
    }
    if let Some(steps) = episode_steps.filter(|&s| s > 0) {
        config.steps = steps;
    }
    config.zero_shot_every = 0;
    config
}

fn common(strategy: Strategy, model: ModelKind, episodes: usize, seed: u64) -> ExplorerConfig {
    let mut config = ExplorerConfig {
        episodes,
        strategy,
        seed,
        ..Default::default()
    };
    config.model.kind = model;
    config.model.ensemble.hidden = vec![64, 64];
    config.model.ensemble.epochs = 50;
    config.model.gp.max_optimization_points = 500;
    config.model.sparse_gp.gp.max_optimization_points = 500;
    config.mpc = MpcConfig {
        icem: IcemConfig {
            horizon: 15,
            population: 100,
            elites: 10,
            iterations: 3,
            ..Default::default()
        },
        ..Default::default()
    };
    config.zero_shot_mpc = MpcConfig {
        icem: IcemConfig {
            horizon: 20,
            population: 200,
            elites: 20,
            iterations: 4,
            ..Default::default()
        },
        ..Default::default()
    };
    config.steps = 200;
    config.zero_shot_steps = 200;
    config
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_foreign_system_looks_as_far_ahead_in_seconds() {
        let pendulum = preset(
            EnvKind::Pendulum,
            Strategy::Opax,
            ModelKind::Ensemble,
            10,
            0,
        );
        let like_pendulum = foreign(0.05, Some(200), 0);
        assert_eq!(like_pendulum.mpc, pendulum.mpc);
        assert_eq!(like_pendulum.model, pendulum.model);
        assert_eq!(like_pendulum.zero_shot_every, 0);
        assert_eq!(foreign(0.02, None, 0).mpc.icem.horizon, 38);
        assert_eq!(foreign(1.0, None, 0).mpc.icem.horizon, 5);
        assert_eq!(foreign(1e-4, Some(500), 0).mpc.icem.horizon, 50);
        assert_eq!(foreign(f64::NAN, Some(500), 0).steps, 500);
    }
}
