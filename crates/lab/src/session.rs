//! The run session: one exploration run from settings to a finished log, shared by
//! `rfx explore`, `rfx compare`, Python's `rfx.explore` and the experiments.
//!
//! The log is created before any compute is spent, every event is logged before it is
//! shown (an episode a user saw finish is on disk), and the log is finished with the error,
//! if any, however the run ends. A run that stops (an error, an interrupt, a log that cannot
//! be finished) still hands back what it finished, in [`Error::Stopped`]. Progress goes to a
//! callback of [`Event`]s, so that each front end draws it its own way.

use std::path::{Path, PathBuf};

use rfx_core::explore::{EpisodeMetrics, Event, Explorer, ExplorerConfig, ExplorerSettings};
use rfx_core::record::Recorder;
use rfx_sim::EnvKind;

use crate::error::{Error, Result};
use crate::run_result::RunResult;
use crate::testbed::Testbed;

/// Where a run's log goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LogTarget {
    /// This file; refused when it (or its `.part`) exists.
    File(PathBuf),
    /// A new file in this directory named `YYYYMMDD-HHMMSS_SYSTEM_STRATEGY_sSEED.mcap` (UTC),
    /// with `-1`, `-2`, … appended when taken: reserved atomically, so runs started at once
    /// get distinct names.
    Dated(PathBuf),
}

impl LogTarget {
    /// A log at exactly `path`.
    pub fn file(path: impl Into<PathBuf>) -> Self {
        LogTarget::File(path.into())
    }

    /// Dated logs in `dir`.
    pub fn dated(dir: impl Into<PathBuf>) -> Self {
        LogTarget::Dated(dir.into())
    }

    fn create(&self, system: &str, explorer: &Explorer) -> Result<Recorder> {
        let config = explorer.config();
        let path = self.path_for(system, config.strategy.name(), config.seed)?;
        Ok(match self {
            LogTarget::File(_) => Recorder::create(&path, explorer)?,
            LogTarget::Dated(_) => Recorder::create_unique(&path, explorer)?,
        })
    }

    /// A log of a run other than an exploration (`rfx rl`), whose `/run/config` is `header`;
    /// a dated name uses the header's system, strategy and seed.
    pub fn create_with(&self, header: rfx_core::record::message::RunConfig) -> Result<Recorder> {
        let path = self.path_for(&header.system.name, &header.strategy, header.seed)?;
        Ok(match self {
            LogTarget::File(_) => Recorder::create_with(&path, header)?,
            LogTarget::Dated(_) => Recorder::create_unique_with(&path, header)?,
        })
    }

    /// The file of the log (its directory created).
    fn path_for(&self, system: &str, strategy: &str, seed: u64) -> Result<PathBuf> {
        let path = match self {
            LogTarget::File(path) => path.clone(),
            LogTarget::Dated(dir) => dated_name_for(dir, system, strategy, seed),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| rfx_core::Error::Log {
                path: path.display().to_string(),
                problem: rfx_core::LogProblem::Create,
                detail: format!("cannot create the directory {}: {e}", dir.display()),
            })?;
        }
        Ok(path)
    }
}

/// `DIR/YYYYMMDD-HHMMSS_SYSTEM_STRATEGY_sSEED.mcap` (UTC) for the run of `config` on
/// `system`; [`LogTarget::Dated`] appends `-1`, `-2`, … when it is taken. Characters a file
/// name cannot hold portably (a Gymnasium id's `/`, say) become `-`.
pub fn dated_name(dir: &Path, config: &ExplorerConfig, system: &str) -> PathBuf {
    dated_name_for(dir, system, config.strategy.name(), config.seed)
}

/// [`dated_name`] from the parts of the name.
pub fn dated_name_for(dir: &Path, system: &str, strategy: &str, seed: u64) -> PathBuf {
    let now = jiff::Timestamp::now().strftime("%Y%m%d-%H%M%S");
    let system: String = system
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect();
    dir.join(format!("{now}_{system}_{strategy}_s{seed}.mcap"))
}

/// Runs `config` on `env`, logging to `log` (an MCAP file, see [`rfx_core::record`]) when
/// given, and calling `on_episode` after each episode. The log is created before any compute
/// is spent and finished (with the error, if any) however the run ends.
pub fn run(
    env: EnvKind,
    config: impl ExplorerSettings,
    log: Option<&LogTarget>,
    mut on_episode: impl FnMut(&EpisodeMetrics),
) -> Result<RunResult> {
    let config = config.into_checked()?;
    let testbed = Testbed::builtin(env, config.seed)?;
    run_testbed(testbed, config, log, |event| {
        if let Event::Episode(m) = event {
            on_episode(m);
        }
        Ok(())
    })
}

/// Runs `config` on `testbed`, logging to `log` when given, and calling `on_event` after each
/// event is logged; an error from `on_event` (an interrupt, say) stops the run, and the log is
/// finished with it. [`run`] is this on a built-in system.
///
/// A run that stops after its first step, or whose log cannot be finished, is
/// [`Error::Stopped`] with the episodes it finished (and the log, when it was published).
pub fn run_testbed(
    testbed: Testbed,
    config: impl ExplorerSettings,
    log: Option<&LogTarget>,
    on_event: impl FnMut(&Event<'_>) -> rfx_core::Result<()>,
) -> Result<RunResult> {
    let config = config.into_checked()?;
    let start = std::time::Instant::now();
    let name = testbed.name.clone();
    let open = run_open(testbed, config.clone(), log, on_event)?;
    let t = std::time::Instant::now();
    let (log, log_error) = match open.recorder {
        Some(r) => match r.finish(open.outcome.as_ref().err()) {
            Ok(path) => (Some(path), None),
            Err(e) => (None, Some(Error::from(e))),
        },
        None => (None, None),
    };
    let log_seconds = open.log_seconds + t.elapsed().as_secs_f64();
    let (episodes, error) = match open.outcome {
        Ok(episodes) => (episodes, None),
        Err(e) => (open.finished, Some(Error::from(e))),
    };
    let result = RunResult {
        env: name,
        config: config.into_inner(),
        episodes,
        seconds: start.elapsed().as_secs_f64(),
        log,
        log_seconds,
        before_any_data: open.before_any_data,
        data: open.explorer.dataset().clone(),
        model: open.explorer.into_any_model(),
    };
    // The run's own error comes first; the log's joins it, or stands alone.
    let (error, log_error) = match (error, log_error) {
        (None, None) => return Ok(result),
        (Some(e), log_error) => (e, log_error),
        (None, Some(e)) => (e, None),
    };
    Err(Error::Stopped {
        error: Box::new(error),
        log_error: log_error.map(Box::new),
        result: Box::new(result),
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
    /// The episodes that finished, however the run ended.
    pub finished: Vec<EpisodeMetrics>,
    /// Seconds spent writing the log.
    pub log_seconds: f64,
    /// `(set, max, mean)` of `Σ_j σ_ep,j` before any data ([`Explorer::before_any_data`]).
    pub before_any_data: Vec<(String, f64, f64)>,
}

/// [`run_testbed`] without finishing the log.
pub fn run_open(
    testbed: Testbed,
    config: impl ExplorerSettings,
    log: Option<&LogTarget>,
    mut on_event: impl FnMut(&Event<'_>) -> rfx_core::Result<()>,
) -> Result<OpenRun> {
    let Testbed {
        name,
        system,
        sets,
        zero_shot,
        sigma_map,
    } = testbed;
    let mut explorer = Explorer::new(config, system, sets, zero_shot)?;
    let before_any_data = explorer.before_any_data()?;
    let mut recorder = match log {
        Some(log) => {
            let recorder = log.create(&name, &explorer)?;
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
    let mut finished = Vec::new();
    let outcome = explorer.run(|event| {
        if let Some(r) = recorder.as_mut() {
            let t = std::time::Instant::now();
            r.record(&event)?;
            log_seconds += t.elapsed().as_secs_f64();
        }
        if let Event::Episode(m) = &event {
            finished.push((*m).clone());
        }
        on_event(&event)
    });
    Ok(OpenRun {
        explorer,
        recorder,
        outcome,
        finished,
        log_seconds,
        before_any_data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dated_names_are_utc_and_file_safe() {
        let config = ExplorerConfig::default();
        let path = dated_name(Path::new("runs"), &config, "ALE/Pong v5");
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        // YYYYMMDD-HHMMSS_ALE-Pong-v5_opax_s0.mcap, in UTC.
        let (date, rest) = name.split_at(15);
        assert_eq!(rest, "_ALE-Pong-v5_opax_s0.mcap", "{name}");
        assert!(
            date.chars()
                .enumerate()
                .all(|(i, c)| (i == 8 && c == '-') || (i != 8 && c.is_ascii_digit()))
        );
        assert!(date.starts_with("20"), "{name}");
        assert_eq!(path.parent(), Some(Path::new("runs")));
    }
}
