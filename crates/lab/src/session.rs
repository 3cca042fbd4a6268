//! The run session: one exploration run from settings to a finished log, shared by
//! `rfx explore`, `rfx compare`, Python's `rfx.explore` and the experiments.
//!
//! The log is created before any compute is spent, every event is logged before it is
//! shown (an episode a user saw finish is on disk), and the log is finished with the error,
//! if any, however the run ends. Progress goes to a callback of [`Event`]s, so that each
//! front end draws it its own way.

use std::path::{Path, PathBuf};

use rfx_core::explore::{EpisodeMetrics, Event, Explorer, ExplorerConfig};
use rfx_core::model::AnyModel;
use rfx_core::record::Recorder;
use rfx_sim::EnvKind;

use crate::error::Result;
use crate::target::Target;

/// A finished run.
pub struct RunResult {
    /// The system's name.
    pub env: String,
    /// The configuration.
    pub config: ExplorerConfig,
    /// Per-episode metrics.
    pub episodes: Vec<EpisodeMetrics>,
    /// Wall-clock seconds of the whole run.
    pub seconds: f64,
    /// The run's MCAP log, when one was written.
    pub log: Option<PathBuf>,
    /// Seconds spent writing the log (serialising, compressing, flushing).
    pub log_seconds: f64,
    /// The model as fitted after the last episode.
    pub model: AnyModel,
}

/// Runs `config` on `env`, logging to `log` (an MCAP file, see [`rfx_core::record`]) when
/// given, and calling `on_episode` after each episode. The log is created before any compute
/// is spent and finished (with the error, if any) however the run ends.
pub fn run(
    env: EnvKind,
    config: ExplorerConfig,
    log: Option<&Path>,
    mut on_episode: impl FnMut(&EpisodeMetrics),
) -> Result<RunResult> {
    let target = Target::builtin(env, config.seed)?;
    run_target(target, config, log, |event| {
        if let Event::Episode(m) = event {
            on_episode(m);
        }
        Ok(())
    })
}

/// Runs `config` on `target`, logging to `log` when given, and calling `on_event` after each
/// event is logged; an error from `on_event` (an interrupt, say) stops the run, and the log is
/// finished with it. [`run`] is this on a built-in system.
pub fn run_target(
    target: Target,
    config: ExplorerConfig,
    log: Option<&Path>,
    on_event: impl FnMut(&Event<'_>) -> rfx_core::Result<()>,
) -> Result<RunResult> {
    let start = std::time::Instant::now();
    let name = target.name.clone();
    let open = run_open(target, config.clone(), log, on_event)?;
    let t = std::time::Instant::now();
    let log = match open.recorder {
        Some(r) => Some(r.finish(open.outcome.as_ref().err())?),
        None => None,
    };
    let log_seconds = open.log_seconds + t.elapsed().as_secs_f64();
    let episodes = open.outcome?;
    Ok(RunResult {
        env: name,
        config,
        episodes,
        seconds: start.elapsed().as_secs_f64(),
        log,
        log_seconds,
        model: open.explorer.into_any_model(),
    })
}

/// A run whose log is still open: what [`run_open`] leaves for results to be appended
/// ([`Recorder::record_result`]) before the caller finishes it.
pub struct OpenRun {
    /// The explorer after its episodes.
    pub explorer: Explorer,
    /// The log, unfinished.
    pub recorder: Option<Recorder>,
    /// The episodes, or why the run stopped.
    pub outcome: rfx_core::Result<Vec<EpisodeMetrics>>,
    /// Seconds spent writing the log.
    pub log_seconds: f64,
}

/// [`run_target`] without finishing the log.
pub fn run_open(
    target: Target,
    config: ExplorerConfig,
    log: Option<&Path>,
    mut on_event: impl FnMut(&Event<'_>) -> rfx_core::Result<()>,
) -> Result<OpenRun> {
    let Target {
        name: _,
        system,
        sets,
        zero_shot,
        sigma_map,
    } = target;
    let mut explorer = Explorer::new(config, system, sets, zero_shot)?;
    let mut recorder = match log {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| rfx_core::Error::Log {
                    path: path.display().to_string(),
                    problem: rfx_core::LogProblem::Create,
                    detail: format!("cannot create the directory {}: {e}", dir.display()),
                })?;
            }
            let recorder = Recorder::create(path, &explorer)?;
            Some(match sigma_map {
                Some(map) => recorder.with_sigma_map(map),
                None => recorder,
            })
        }
        None => None,
    };
    // Logged (and, at episode ends, flushed) before it is shown: an episode a user saw
    // finish is on disk.
    let mut log_seconds = 0.0;
    let outcome = explorer.run(|event| {
        if let Some(r) = recorder.as_mut() {
            let t = std::time::Instant::now();
            r.record(&event)?;
            log_seconds += t.elapsed().as_secs_f64();
        }
        on_event(&event)
    });
    Ok(OpenRun {
        explorer,
        recorder,
        outcome,
        log_seconds,
    })
}

/// `runs/YYYYMMDD-HHMMSS_ENV_STRATEGY_sSEED.mcap` (UTC), with a counter appended if that
/// name is taken.
pub fn default_log_path(dir: &Path, config: &ExplorerConfig, env: EnvKind) -> PathBuf {
    let now = jiff::Timestamp::now().strftime("%Y%m%d-%H%M%S");
    let stem = format!("{now}_{env}_{}_s{}", config.strategy, config.seed);
    let mut path = dir.join(format!("{stem}.mcap"));
    let mut k = 1;
    while path.exists() || rfx_core::record::part_path(&path).exists() {
        path = dir.join(format!("{stem}-{k}.mcap"));
        k += 1;
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_log_names_are_dated_and_never_taken() -> std::io::Result<()> {
        let dir = std::env::temp_dir().join(format!("rfx-log-names-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        let config = ExplorerConfig::default();
        let first = default_log_path(&dir, &config, EnvKind::CartPole);
        let name = first
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        // YYYYMMDD-HHMMSS_cartpole_opax_s0.mcap, in UTC.
        let (date, rest) = name.split_at(15);
        assert_eq!(rest, "_cartpole_opax_s0.mcap", "{name}");
        assert!(
            date.chars()
                .enumerate()
                .all(|(i, c)| (i == 8 && c == '-') || (i != 8 && c.is_ascii_digit()))
        );
        assert!(date.starts_with("20"), "{name}");
        std::fs::write(&first, b"")?;
        let second = default_log_path(&dir, &config, EnvKind::CartPole);
        assert_ne!(first, second);
        std::fs::remove_dir_all(&dir)?;
        Ok(())
    }
}
