//! Exploration runs on the built-in systems: the preset settings, the driver shared by
//! `rfx explore`, `rfx compare` and the examples, and the results table and files.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rfx_core::explore::{
    EpisodeMetrics, EvaluationSet, Event, Explorer, ExplorerConfig, ModelKind, SigmaMap, ZeroShot,
};
use rfx_core::plan::{IcemConfig, MpcConfig, Strategy};
use rfx_core::record::Recorder;
use rfx_core::{Model, System};
use rfx_sim::EnvKind;

use crate::error::Result;

/// Points per evaluation set.
pub const EVALUATION_POINTS: usize = 10_000;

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
    let mut config = ExplorerConfig {
        episodes,
        strategy,
        seed,
        ..Default::default()
    };
    config.model.kind = model;
    config.model.ensemble.hidden = vec![64, 64];
    config.model.ensemble.epochs = 50;
    config.model.sparse_gp.inducing_points = 200;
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
    // The cart-pole steps at dt = 0.02 s against the pendulum's 0.05 s: its horizons look
    // as far ahead in seconds (0.6 s exploring, 1 s for the tasks, whose swing-up reward is
    // sparse in time and whose balance reward is 0/1, so a short look-ahead sees only ties).
    if env == EnvKind::CartPole {
        config.mpc.icem.horizon = 30;
        config.zero_shot_mpc.icem.horizon = 50;
    }
    config.steps = 200;
    config.zero_shot_steps = 200;
    config
}

/// What a run explores: a system with the sets its uncertainty is measured on, its zero-shot
/// tasks and, optionally, the grid of its uncertainty picture.
pub struct Target {
    /// The system's name, as results and logs show it.
    pub name: String,
    /// The system.
    pub system: Box<dyn System>,
    /// Where the uncertainty is measured after each episode (may be empty).
    pub sets: Vec<EvaluationSet>,
    /// Downstream tasks solved zero-shot (may be empty).
    pub zero_shot: Vec<ZeroShot>,
    /// The `/sigma_map` grid of the run log.
    pub sigma_map: Option<SigmaMap>,
}

impl Target {
    /// A built-in system with its evaluation sets (drawn from `seed`), tasks and σ map.
    pub fn builtin(env: EnvKind, seed: u64) -> Result<Self> {
        Self::builtin_with(env, env.make()?, seed)
    }

    /// [`Target::builtin`] with `system` (the same kind, other settings) explored instead
    /// of the default one.
    pub fn builtin_with(env: EnvKind, system: Box<dyn System>, seed: u64) -> Result<Self> {
        Ok(Target {
            name: env.name().to_string(),
            system,
            sets: env.evaluation_sets(EVALUATION_POINTS, rfx_core::seed::derive(seed, 77)),
            zero_shot: env.zero_shot()?,
            sigma_map: Some(env.sigma_map()),
        })
    }
}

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
    pub model: Box<dyn Model>,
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

/// [`run`] with a [`Progress`] bar on stderr.
pub fn run_with_progress(
    env: EnvKind,
    config: ExplorerConfig,
    log: Option<&Path>,
) -> Result<RunResult> {
    let progress = Progress::new(&config);
    let target = Target::builtin(env, config.seed)?;
    let result = run_target(target, config, log, |event| {
        progress.show(event);
        Ok(())
    });
    progress.finish();
    result
}

/// A progress bar on stderr for a run (hidden when stderr is not a terminal) with one line
/// per episode above it.
pub struct Progress {
    bar: indicatif::ProgressBar,
    steps: u64,
}

impl Progress {
    /// A bar over the run's `episodes × steps` steps.
    pub fn new(config: &ExplorerConfig) -> Self {
        let bar = indicatif::ProgressBar::new((config.episodes * config.steps) as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps, eta {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Progress {
            bar,
            steps: config.steps as u64,
        }
    }

    /// Advances the bar; prints a line at each episode's end.
    pub fn show(&self, event: &Event<'_>) {
        match event {
            Event::Step { episode, step, .. } => self
                .bar
                .set_position(*episode as u64 * self.steps + *step as u64 + 1),
            Event::Episode(m) => {
                self.bar.set_position((m.episode as u64 + 1) * self.steps);
                if let Some((_, max, _)) = m.uncertainty.first() {
                    self.bar.set_message(format!("max σ {max:.4}"));
                }
                if self.bar.is_hidden() {
                    eprintln!("{}", episode_line(m));
                } else {
                    self.bar.println(episode_line(m));
                }
            }
            Event::Fitted { .. } => {}
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// Runs `config` on `target`, logging to `log` when given, and calling `on_event` after each
/// event is logged; an error from `on_event` (an interrupt, say) stops the run, and the log is
/// finished with it. [`run`] and [`run_with_progress`] are this on a built-in system.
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
        model: open.explorer.into_model(),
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
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (y, m, d) = civil_date(secs / 86_400);
    let t = secs % 86_400;
    let stem = format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}_{env}_{}_s{}",
        t / 3600,
        t / 60 % 60,
        t % 60,
        config.strategy,
        config.seed
    );
    let mut path = dir.join(format!("{stem}.mcap"));
    let mut k = 1;
    while path.exists() || rfx_core::record::part_path(&path).exists() {
        path = dir.join(format!("{stem}-{k}.mcap"));
        k += 1;
    }
    path
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (Hinnant's algorithm).
fn civil_date(days: u64) -> (i64, u32, u32) {
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// Reads explorer settings from a TOML file on top of `base` (fields the file omits keep
/// `base`'s values).
pub fn load_config(path: &Path, base: ExplorerConfig) -> Result<ExplorerConfig> {
    let text = std::fs::read_to_string(path)?;
    let file: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| crate::Error::Config(format!("{}: {e}", path.display())))?;
    let mut merged =
        toml::Table::try_from(&base).map_err(|e| crate::Error::Config(e.to_string()))?;
    merge(&mut merged, file.clone());
    let config: ExplorerConfig = merged
        .try_into()
        .map_err(|e: toml::de::Error| crate::Error::Config(format!("{}: {e}", path.display())))?;
    // Serde skips keys it does not know; a misspelt `[mpc.safety.filter]` would silently
    // explore without it. Every key the file sets must survive the round trip.
    let known = toml::Table::try_from(&config).map_err(|e| crate::Error::Config(e.to_string()))?;
    refuse_unknown(path, &file, &known)?;
    config.validate()?;
    Ok(config)
}

/// An error naming every key of `file` (read from `path`) that `known`, the parsed settings
/// written back, lacks.
pub(crate) fn refuse_unknown(path: &Path, file: &toml::Table, known: &toml::Table) -> Result<()> {
    let mut unknown = Vec::new();
    unknown_keys(file, known, "", &mut unknown);
    if unknown.is_empty() {
        return Ok(());
    }
    Err(crate::Error::Config(format!(
        "{}: unknown setting{} {}; `--print-config` lists them all",
        path.display(),
        if unknown.len() == 1 { "" } else { "s" },
        unknown.join(", ")
    )))
}

/// The dotted paths of `file`'s keys that `known` lacks.
fn unknown_keys(file: &toml::Table, known: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in file {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (v, known.get(k)) {
            (_, None) => out.push(path),
            (toml::Value::Table(f), Some(toml::Value::Table(n))) => unknown_keys(f, n, &path, out),
            (toml::Value::Array(f), Some(toml::Value::Array(n))) => {
                for (i, (f, n)) in f.iter().zip(n).enumerate() {
                    if let (toml::Value::Table(f), toml::Value::Table(n)) = (f, n) {
                        unknown_keys(f, n, &format!("{path}[{i}]"), out);
                    }
                }
            }
            _ => {}
        }
    }
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The settings as TOML, the format `--config` reads.
pub fn config_toml(config: &ExplorerConfig) -> Result<String> {
    toml::to_string(config).map_err(|e| crate::Error::Config(e.to_string()))
}

/// The results table: one row per episode.
pub fn table(r: &RunResult) -> String {
    episode_table(&r.episodes)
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
    let _ = write!(out, "{:>7} {:>6}", "episode", "data");
    for s in &sets {
        let _ = write!(
            out,
            " {:>12} {:>12}",
            format!("{s} max"),
            format!("{s} mean")
        );
    }
    for t in &tasks {
        let _ = write!(out, " {t:>10}");
    }
    out.push('\n');
    for m in episodes {
        let _ = write!(out, "{:>7} {:>6}", m.episode, m.train_size);
        for u in &m.uncertainty {
            let _ = write!(out, " {:>12.4} {:>12.4}", u.1, u.2);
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

/// One line per episode: the uncertainty on each evaluation set and the zero-shot returns.
pub fn episode_line(m: &EpisodeMetrics) -> String {
    let mut s = format!("episode {:>3}  data {:>5}", m.episode, m.train_size);
    for (name, max, mean) in &m.uncertainty {
        let _ = write!(s, "  {name} max {max:.4} mean {mean:.4}");
    }
    for (name, ret) in &m.zero_shot {
        let _ = write!(s, "  {name} {ret:.1}");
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

/// CSV rows, one per (run, episode); `label` columns come first.
pub fn csv(results: &[RunResult]) -> String {
    let mut out = String::from(
        "env,strategy,model,seed,episode,train_size,set,max_sigma,mean_sigma,swing_or_balance,second_task,information_gain,plan_seconds,fit_seconds,zero_shot_seconds,violations\n",
    );
    for r in results {
        for m in &r.episodes {
            for (set, max, mean) in &m.uncertainty {
                let z = |k: usize| {
                    m.zero_shot
                        .get(k)
                        .map(|z| z.1.to_string())
                        .unwrap_or_default()
                };
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    r.env,
                    r.config.strategy,
                    r.config.model.kind,
                    r.config.seed,
                    m.episode,
                    m.train_size,
                    set,
                    max,
                    mean,
                    z(0),
                    z(1),
                    m.information_gain,
                    m.plan_seconds,
                    m.fit_seconds,
                    m.zero_shot_seconds,
                    m.violations.map(|v| v.to_string()).unwrap_or_default()
                );
            }
        }
    }
    out
}

/// Writes the results as JSON (`.json`) or CSV (anything else).
pub fn write(path: &Path, results: &[RunResult]) -> Result<()> {
    let text = if path.extension().is_some_and(|e| e == "json") {
        let runs: Vec<serde_json::Value> = results
            .iter()
            .map(|r| {
                serde_json::json!({
                    "env": r.env,
                    "config": r.config,
                    "seconds": r.seconds,
                    "episodes": r.episodes,
                })
            })
            .collect();
        serde_json::to_string_pretty(&runs).map_err(std::io::Error::other)?
    } else {
        csv(results)
    };
    std::fs::write(path, text)?;
    Ok(())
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

/// What `rfx inspect` prints: the run's outcome and description, its settings as TOML, the
/// per-episode table and per-channel statistics.
pub fn inspect(log: &rfx_core::record::RunLog) -> Result<String> {
    use rfx_core::record::RunEnd;
    let mut out = String::new();
    let h = &log.header;
    let status = match (&log.end, &log.truncated) {
        (Some(RunEnd::Completed), _) => "completed".to_string(),
        (Some(RunEnd::Failed(e)), _) => format!("failed: {e}"),
        (None, Some(why)) => format!("unfinished; read up to the damage ({why})"),
        (None, None) => "unfinished; every chunk read".to_string(),
    };
    let _ = writeln!(out, "run {}: {status}", log.path.display());
    let _ = writeln!(
        out,
        "system {} (dt {} s), strategy {}, model {}, seed {}, rfx {}, log schema {}",
        log.system(),
        h["system"]["dt"],
        h["strategy"].as_str().unwrap_or("?"),
        h["model"].as_str().unwrap_or("?"),
        h["seed"],
        h["rfx_version"].as_str().unwrap_or("?"),
        h["schema_version"]
    );
    let _ = writeln!(out, "\n[settings]");
    out.push_str(&config_toml(&log.config()?)?);
    let _ = writeln!(out, "\n[episodes] {} complete", log.episodes.len());
    out.push_str(&episode_table(&log.episodes));
    out.push_str(&crate::robust::results_table(log));
    let _ = writeln!(out, "\n[channels]");
    let _ = writeln!(
        out,
        "{:<14} {:<26} {:>9} {:>10} {:>10}",
        "topic", "schema", "messages", "first (s)", "last (s)"
    );
    for c in &log.channels {
        let _ = writeln!(
            out,
            "{:<14} {:<26} {:>9} {:>10.2} {:>10.2}",
            c.topic, c.schema, c.messages, c.first_time, c.last_time
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::civil_date;

    #[test]
    fn civil_dates() {
        assert_eq!(civil_date(0), (1970, 1, 1));
        assert_eq!(civil_date(11_016), (2000, 2, 29));
        assert_eq!(civil_date(20_800), (2026, 12, 13));
    }
}
