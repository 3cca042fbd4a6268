//! The settings runs start from: named presets per built-in system ([`Preset`]), and the
//! settings for a system rfx knows nothing about ([`foreign`]).

use rfx_core::explore::{CalibrationData, CheckedExplorerConfig, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::model::nn::WeightInit;
use rfx_core::plan::{ExplorationReward, IcemConfig, MpcConfig, Strategy};
use rfx_sim::EnvKind;

use crate::error::{Error, Result};
use crate::settings::{self, Layer};

/// Seconds the exploration planner looks ahead: the pendulum's 15 steps of 0.05 s.
const LOOK_AHEAD_SECONDS: f64 = 0.75;

rfx_core::name_enum! {
    /// The built-in systems' presets, by name: a settings layer selects one with a top-level
    /// `preset = "fast"` (`rfx explore --preset fast`, `rfx.explore(preset="fast")`, a
    /// sweep's `[settings]`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
    pub enum Preset as "preset" {
        /// Spends compute to save episodes, as a user whose episodes are a robot's time
        /// would: [`fast`](Preset::Fast)'s planner with the reference implementation's
        /// exploration reward (Σσ² in raw units) and initial weights (LeCun-normal), 100
        /// epochs per fit, and α fitted on forecasts, so that every transition trains
        /// (`docs/results/sample-efficiency.md`).
        #[default]
        Default => "default",
        /// Settings that finish a pendulum run in seconds: the earlier default, for quick
        /// looks and for reproducing the results made with it. iCEM with 100 candidates
        /// decaying over 3 iterations and horizon 15 while exploring, 200 candidates and 4
        /// iterations with horizon 20 for the zero-shot tasks (a swing-up needs the longer
        /// search), a 5 × 2×64 ensemble; the cart-pole's horizons are 30 and 50 steps, the
        /// arm's 30 and 40.
        Fast => "fast",
    }
}

impl Preset {
    /// The preset's settings for `env`.
    pub fn config(
        self,
        env: EnvKind,
        strategy: Strategy,
        model: ModelKind,
        episodes: usize,
        seed: u64,
    ) -> ExplorerConfig {
        let mut config = common(strategy, model, episodes, seed);
        match env {
            EnvKind::Pendulum => {}
            // The cart-pole steps at dt = 0.02 s against the pendulum's 0.05 s: its horizons
            // look as far ahead in seconds (0.6 s exploring, 1 s for the tasks, whose swing-up
            // reward is sparse in time and whose balance reward is 0/1, so a short look-ahead
            // sees only ties).
            EnvKind::CartPole => {
                config.mpc.icem.horizon = 30;
                config.zero_shot_mpc.icem.horizon = 50;
            }
            // The arm steps at 0.02 s too: 0.6 s exploring, 0.8 s for the tasks, whose
            // rewards are dense (a distance, an angle error), so that the plan sees most of a
            // move across the workspace (about 1 s at full torque).
            EnvKind::Arm => {
                config.mpc.icem.horizon = 30;
                config.zero_shot_mpc.icem.horizon = 40;
            }
        }
        if self == Preset::Default {
            save_episodes(&mut config);
        }
        config
    }
}

/// What [`Preset::Default`] changes from [`Preset::Fast`] to learn more from each episode:
/// every transition trains (α is fitted on forecasts instead of a held-out fifth), twice the
/// epochs per fit, and the reference implementation's reward and initial weights.
fn save_episodes(config: &mut ExplorerConfig) {
    config.mpc.reward = ExplorationReward::Variance;
    config.holdout_every = 0;
    config.calibration_data = CalibrationData::Forecast;
    config.model.ensemble.init = WeightInit::LecunNormal;
    config.model.ensemble.epochs = 100;
}

/// The settings of a run on `env`: the preset the layers name (a top-level `preset` key;
/// the last layer that sets one wins; [`Preset::Default`] when none does), with the layers
/// merged over it, checked.
pub fn explorer_settings(
    env: EnvKind,
    layers: impl IntoIterator<Item = Layer>,
) -> Result<CheckedExplorerConfig> {
    let mut layers: Vec<Layer> = layers.into_iter().collect();
    let mut name = Preset::default();
    for layer in &mut layers {
        if let Some(value) = layer.take("preset") {
            let text = value.as_str().ok_or_else(|| {
                Error::Config(format!(
                    "{}: preset = {value}: expected a name, one of {}",
                    layer.source(),
                    Preset::NAMES.join(", ")
                ))
            })?;
            name = text
                .parse()
                .map_err(|e| Error::Config(format!("{}: {e}", layer.source())))?;
        }
    }
    let base = name.config(env, Strategy::Opax, ModelKind::Ensemble, 10, 0);
    settings::explorer(&base, layers)
}

/// The [default preset](Preset::Default)'s settings for `env`.
pub fn preset(
    env: EnvKind,
    strategy: Strategy,
    model: ModelKind,
    episodes: usize,
    seed: u64,
) -> ExplorerConfig {
    Preset::Default.config(env, strategy, model, episodes, seed)
}

/// Settings for a system rfx knows nothing about (a Gymnasium environment, say): the
/// pendulum's [default](Preset::Default) settings (its planner, model and episode-saving
/// choices), with the exploration horizon covering the same 0.75 s at the system's `dt` (5
/// to 50 steps), episodes of `episode_steps` when the environment has a step limit (200
/// otherwise). Its zero-shot tasks (the caller's: a foreign system
/// ships none of its own) run whole episodes, and after every 5th exploration episode and the
/// last, since on a 1 000-step system each costs as much planning as an exploration episode.
pub fn foreign(dt: f64, episode_steps: Option<usize>, seed: u64) -> ExplorerConfig {
    let mut config = common(Strategy::Opax, ModelKind::Ensemble, 10, seed);
    save_episodes(&mut config);
    if dt.is_finite() && dt > 0.0 {
        config.mpc.icem.horizon = ((LOOK_AHEAD_SECONDS / dt).round() as usize).clamp(5, 50);
    }
    if let Some(steps) = episode_steps.filter(|&s| s > 0) {
        config.steps = steps;
    }
    config.zero_shot_steps = config.steps;
    config.zero_shot_every = FOREIGN_ZERO_SHOT_EVERY;
    config
}

/// How often a foreign system's zero-shot tasks are solved, in exploration episodes.
pub const FOREIGN_ZERO_SHOT_EVERY: usize = 5;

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
    fn a_foreign_system_starts_from_the_default_preset_and_looks_as_far_ahead_in_seconds() {
        let pendulum = Preset::Default.config(
            EnvKind::Pendulum,
            Strategy::Opax,
            ModelKind::Ensemble,
            10,
            0,
        );
        let like_pendulum = foreign(0.05, Some(200), 0);
        assert_eq!(like_pendulum.mpc, pendulum.mpc);
        assert_eq!(like_pendulum.model, pendulum.model);
        assert_eq!(like_pendulum.holdout_every, 0);
        assert_eq!(like_pendulum.calibration_data, pendulum.calibration_data);
        assert_eq!(like_pendulum.zero_shot_every, FOREIGN_ZERO_SHOT_EVERY);
        assert_eq!(like_pendulum.zero_shot_steps, 200);
        assert_eq!(foreign(0.05, Some(1000), 0).zero_shot_steps, 1000);
        assert_eq!(foreign(0.02, None, 0).mpc.icem.horizon, 38);
        assert_eq!(foreign(1.0, None, 0).mpc.icem.horizon, 5);
        assert_eq!(foreign(1e-4, Some(500), 0).mpc.icem.horizon, 50);
        assert_eq!(foreign(f64::NAN, Some(500), 0).steps, 500);
    }

    #[test]
    fn every_builtin_system_looks_0_5_to_0_75_s_ahead_while_exploring() {
        for env in EnvKind::ALL {
            let dt = env.make().map(|s| s.dt()).unwrap_or(f64::NAN);
            for preset in Preset::ALL {
                let c = preset.config(env, Strategy::Opax, ModelKind::Ensemble, 10, 0);
                let seconds = c.mpc.icem.horizon as f64 * dt;
                assert!(
                    (0.5..=0.75 + 1e-9).contains(&seconds),
                    "{env} {preset}: {seconds}"
                );
                assert!(c.zero_shot_mpc.icem.horizon >= c.mpc.icem.horizon, "{env}");
            }
        }
    }

    fn layer(key: &str, value: serde_json::Value) -> Layer {
        let mut m = serde_json::Map::new();
        m.insert(key.into(), value);
        Layer::new(format!("test {key}"), m)
    }

    #[test]
    fn a_layer_names_the_preset_and_the_last_one_wins() {
        let env = EnvKind::Pendulum;
        let default = explorer_settings(env, []).unwrap();
        assert_eq!(
            *default,
            preset(env, Strategy::Opax, ModelKind::Ensemble, 10, 0)
        );
        let fast = explorer_settings(env, [layer("preset", "fast".into())]).unwrap();
        assert_eq!(
            *fast,
            Preset::Fast.config(env, Strategy::Opax, ModelKind::Ensemble, 10, 0)
        );
        assert_ne!(*fast, *default);
        let back = explorer_settings(
            env,
            [
                layer("preset", "fast".into()),
                layer("preset", "default".into()),
            ],
        )
        .unwrap();
        assert_eq!(*back, *default);
        // Keys after the preset still apply over it.
        let seeded = explorer_settings(
            env,
            [layer("preset", "fast".into()), layer("seed", 7.into())],
        )
        .unwrap();
        assert_eq!((seeded.seed, seeded.holdout_every), (7, fast.holdout_every));
    }

    #[test]
    fn an_unknown_preset_is_named_with_the_valid_ones() {
        let env = EnvKind::Pendulum;
        let e = explorer_settings(env, [layer("preset", "quick".into())])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("test preset") && e.contains("quick") && e.contains("fast"),
            "{e}"
        );
        let e = explorer_settings(env, [layer("preset", 3.into())])
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected a name"), "{e}");
    }
}
