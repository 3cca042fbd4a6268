//! Sweeps: a grid of exploration runs over named axes. Each point of the grid is one run
//! with its own name, settings, seed and directory; a point whose finished metrics are on
//! disk is not run again, so a sweep stopped at any point resumes with nothing lost and
//! nothing run twice. The scheduling (a process pool, Ray) belongs to the front ends: this
//! module describes the grid, checks it whole before anything runs, runs one point, and
//! merges what the finished points wrote.
//!
//! A sweep file (TOML; the same keys as a Python dict):
//!
//! ```toml
//! [sweep]
//! name = "ensemble-study"
//!
//! [settings]                     # every run's settings: any key `rfx explore --print-config` shows
//! episodes = 5
//!
//! [axes]                         # one run per combination
//! env = ["pendulum", "cartpole"]
//! strategy = ["opax", "random"]
//! model = ["ensemble"]
//! seeds = 3                      # seeds 0, 1, 2; or a list: [0, 7]
//! "mpc.icem.horizon" = [10, 15]  # any setting, by its dotted path
//! ```
//!
//! # Example
//! ```
//! use rfx_lab::sweep::Sweep;
//!
//! let sweep = Sweep::from_toml("study.toml", r#"
//!     [sweep]
//!     name = "tiny"
//!     [settings]
//!     episodes = 2
//!     [axes]
//!     strategy = ["opax", "random"]
//!     seeds = 2
//! "#)?;
//! let points = sweep.points()?;
//! assert_eq!(points.len(), 4);
//! assert_eq!(points[0].name, "pendulum-opax-ensemble-s0");
//! # Ok::<(), rfx_lab::Error>(())
//! ```

use std::path::{Path, PathBuf};

use rfx_core::explore::{EpisodeMetrics, ExplorerConfig};
use rfx_core::model::ModelKind;
use rfx_core::plan::Strategy;
use rfx_sim::EnvKind;
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::output::OutputFile;
use crate::preset;
use crate::session::{self, LogTarget};
use crate::settings::Layer;

/// The `format` of a finished point's `metrics.json`.
pub const RUN_FORMAT: &str = "rfx-sweep-run";

/// The largest grid a sweep may describe: every point's settings are checked before the
/// first run, and a grid past this is a mistake rather than a study.
pub const MAX_POINTS: usize = 100_000;

/// The axes every sweep knows by name; any other axis is a setting's dotted path.
const NAMED_AXES: [&str; 4] = ["env", "strategy", "model", "seeds"];

/// A grid of runs; see the [module documentation](self).
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// The sweep's name.
    pub name: String,
    /// Where it was read from (for messages).
    source: String,
    /// Every run's settings, under the axes.
    settings: Map<String, Value>,
    envs: Vec<EnvKind>,
    strategies: Option<Vec<Strategy>>,
    models: Option<Vec<ModelKind>>,
    seeds: Option<Vec<u64>>,
    /// Setting axes by dotted path, sorted by path so that the grid's order does not depend
    /// on how the file was written.
    settings_axes: Vec<(String, Vec<Value>)>,
}

/// One point of the grid: a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// Its position in the grid (the order [`Sweep::points`] returns).
    pub index: usize,
    /// Its name, also its directory under the sweep's output: the system, strategy, model,
    /// each setting axis's value, and the seed.
    pub name: String,
    /// The system.
    pub env: EnvKind,
    /// The value of each setting axis at this point, by dotted path.
    pub values: Vec<(String, Value)>,
    /// The run's settings, checked.
    pub config: ExplorerConfig,
}

/// What a finished point wrote (`metrics.json` in its directory).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunRecord {
    /// [`RUN_FORMAT`].
    pub format: String,
    /// The sweep's name.
    pub sweep: String,
    /// The point's name.
    pub point: String,
    /// The point's index in the grid.
    pub index: usize,
    /// The system's name.
    pub env: String,
    /// The value of each setting axis, by dotted path.
    pub values: Vec<(String, Value)>,
    /// The run's settings.
    pub config: ExplorerConfig,
    /// Per-episode metrics.
    pub episodes: Vec<EpisodeMetrics>,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

fn bad(source: &str, what: impl std::fmt::Display) -> Error {
    Error::Config(format!("{source}: {what}"))
}

impl Sweep {
    /// A sweep from TOML text.
    pub fn from_toml(source: impl Into<String>, text: &str) -> Result<Sweep> {
        let source = source.into();
        let layer = Layer::toml(source.clone(), text)?;
        Sweep::from_map(source, layer.into_value())
    }

    /// A sweep from a TOML file (read as a settings file is).
    pub fn from_file(path: &Path) -> Result<Sweep> {
        let layer = Layer::toml_file(path)?;
        Sweep::from_map(layer.source().to_string(), layer.into_value())
    }

    /// A sweep from JSON-like data (a Python dict): the tables `sweep`, `settings`, `axes`.
    pub fn from_value(source: impl Into<String>, value: Value) -> Result<Sweep> {
        let source = source.into();
        match value {
            Value::Object(m) => Sweep::from_map(source, m),
            other => Err(bad(&source, format!("expected a table, got {other}"))),
        }
    }

    fn from_map(source: String, mut m: Map<String, Value>) -> Result<Sweep> {
        for key in m.keys() {
            if !["sweep", "settings", "axes"].contains(&key.as_str()) {
                return Err(bad(
                    &source,
                    format!("unknown table `{key}`; expected sweep, settings and axes"),
                ));
            }
        }
        let table = |m: &mut Map<String, Value>, key: &str| -> Result<Map<String, Value>> {
            match m.remove(key) {
                None => Ok(Map::new()),
                Some(Value::Object(t)) => Ok(t),
                Some(other) => Err(bad(&source, format!("`{key}` = {other}: expected a table"))),
            }
        };
        let mut head = table(&mut m, "sweep")?;
        let settings = table(&mut m, "settings")?;
        let axes = table(&mut m, "axes")?;
        let name = match head.remove("name") {
            Some(Value::String(s)) if !s.trim().is_empty() => s,
            Some(other) => {
                return Err(bad(
                    &source,
                    format!("`sweep.name` = {other}: expected a non-empty name"),
                ));
            }
            None => return Err(bad(&source, "`sweep.name` missing: every sweep is named")),
        };
        if let Some(key) = head.keys().next() {
            return Err(bad(
                &source,
                format!("unknown key `sweep.{key}`; expected name"),
            ));
        }
        let mut flat = Vec::new();
        flatten_axes(&source, "", axes, &mut flat)?;
        let mut sweep = Sweep {
            name,
            source: source.clone(),
            settings,
            envs: vec![EnvKind::Pendulum],
            strategies: None,
            models: None,
            seeds: None,
            settings_axes: Vec::new(),
        };
        for (axis, value) in flat {
            let list = |value: Value| -> Result<Vec<Value>> {
                match value {
                    Value::Array(a) if a.is_empty() => Err(bad(
                        &source,
                        format!("axis `{axis}` = []: expected at least one value"),
                    )),
                    Value::Array(a) => Ok(a),
                    other => Err(bad(
                        &source,
                        format!("axis `{axis}` = {other}: expected a list of values"),
                    )),
                }
            };
            match axis.as_str() {
                "env" => sweep.envs = names(&source, &axis, list(value)?)?,
                "strategy" => sweep.strategies = Some(names(&source, &axis, list(value)?)?),
                "model" => sweep.models = Some(names(&source, &axis, list(value)?)?),
                "seeds" => sweep.seeds = Some(seeds(&source, value)?),
                _ => sweep.settings_axes.push((axis.clone(), list(value)?)),
            }
        }
        sweep.settings_axes.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(sweep)
    }

    /// How many points the grid has (checked against [`MAX_POINTS`]).
    pub fn size(&self) -> Result<usize> {
        let lens = [
            self.envs.len(),
            self.strategies.as_ref().map_or(1, Vec::len),
            self.models.as_ref().map_or(1, Vec::len),
            self.seeds.as_ref().map_or(1, Vec::len),
        ]
        .into_iter()
        .chain(self.settings_axes.iter().map(|(_, v)| v.len()));
        let mut n: usize = 1;
        for len in lens {
            n = n
                .checked_mul(len)
                .filter(|&n| n <= MAX_POINTS)
                .ok_or_else(|| {
                    bad(
                        &self.source,
                        format!(
                            "the grid has more than {MAX_POINTS} points; expected at most that"
                        ),
                    )
                })?;
        }
        Ok(n)
    }

    /// Every point, in grid order (system, strategy, model, setting axes by path, seed
    /// innermost), each with its settings merged and checked. Any bad value is an error
    /// naming its axis, before anything runs.
    pub fn points(&self) -> Result<Vec<Point>> {
        let n = self.size()?;
        // Each value alone first, so that an error names the axis that holds it.
        for env in &self.envs {
            merged(*env, vec![self.settings_layer()])
                .map_err(|e| naming(&format!("{} [settings]", self.source), e))?;
            for (path, values) in &self.settings_axes {
                for v in values {
                    let layer = self.axis_layer(path, v)?;
                    let source = layer.source().to_string();
                    merged(*env, vec![self.settings_layer(), layer])
                        .map_err(|e| naming(&source, e))?;
                }
            }
        }
        let strategies: Vec<Option<Strategy>> = match &self.strategies {
            Some(s) => s.iter().copied().map(Some).collect(),
            None => vec![None],
        };
        let models: Vec<Option<ModelKind>> = match &self.models {
            Some(m) => m.iter().copied().map(Some).collect(),
            None => vec![None],
        };
        let seeds: Vec<Option<u64>> = match &self.seeds {
            Some(s) => s.iter().copied().map(Some).collect(),
            None => vec![None],
        };
        let mut points = Vec::with_capacity(n);
        for &env in &self.envs {
            let task_names: Vec<String> =
                env.tasks().iter().map(|t| t.name().to_string()).collect();
            let task_names: Vec<&str> = task_names.iter().map(String::as_str).collect();
            for &strategy in &strategies {
                for &model in &models {
                    for values in self.setting_combinations() {
                        for &seed in &seeds {
                            let mut layers = vec![self.settings_layer()];
                            for (path, v) in &values {
                                layers.push(self.axis_layer(path, v)?);
                            }
                            layers.push(named_layer(&self.source, strategy, model, seed));
                            let config = merged(env, layers)?;
                            config.exploration_task_index(&task_names)?;
                            let name = point_name(env, &config, &values);
                            points.push(Point {
                                index: points.len(),
                                name,
                                env,
                                values: values.clone(),
                                config,
                            });
                        }
                    }
                }
            }
        }
        let mut names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad(
                &self.source,
                format!(
                    "two points are both named `{}`; expected values that differ once written \
                     in a name",
                    w[0]
                ),
            ));
        }
        Ok(points)
    }

    fn settings_layer(&self) -> Layer {
        Layer::new(format!("{} [settings]", self.source), self.settings.clone())
    }

    fn axis_layer(&self, path: &str, value: &Value) -> Result<Layer> {
        let mut tree = value.clone();
        for key in path.rsplit('.') {
            let mut m = Map::new();
            m.insert(key.to_string(), tree);
            tree = Value::Object(m);
        }
        Layer::json(format!("{}: axis `{path}` = {value}", self.source), tree)
    }

    /// Every combination of the setting axes' values, the first axis outermost.
    fn setting_combinations(&self) -> Vec<Vec<(String, Value)>> {
        let mut out: Vec<Vec<(String, Value)>> = vec![Vec::new()];
        for (path, values) in &self.settings_axes {
            out = out
                .into_iter()
                .flat_map(|prefix| {
                    values.iter().map(move |v| {
                        let mut p = prefix.clone();
                        p.push((path.clone(), v.clone()));
                        p
                    })
                })
                .collect();
        }
        out
    }
}

/// `e` with `source` in front, unless it names it already (the merge's errors do; the
/// checks of a merged value, `steps = 0` say, do not).
fn naming(source: &str, e: Error) -> Error {
    let text = e.to_string();
    if text.contains(source) {
        e
    } else {
        Error::Config(format!("{source}: {text}"))
    }
}

/// The settings a point starts from: `rfx explore`'s for the system.
/// The settings `layers` give, where a task to explore on (`exploration_task`) applies only
/// to a strategy that plans one, as in `rfx compare`: a reward-free strategy's run drops it,
/// so one sweep can hold both.
fn merged(env: EnvKind, layers: Vec<Layer>) -> Result<ExplorerConfig> {
    // The strategy the layers name, the last winning, or the preset's (OpAX). A bad name
    // counts as reward-free here and is reported by the merge.
    let strategy = layers
        .iter()
        .filter_map(|l| l.clone().take("strategy"))
        .next_back()
        .map_or(Some(Strategy::Opax), |v| {
            v.as_str().and_then(|s| s.parse::<Strategy>().ok())
        });
    let layers = match strategy {
        Some(s) if s.plans_task() => layers,
        _ => strip_task(layers),
    };
    Ok(preset::explorer_settings(env, layers)?.into_inner())
}

fn strip_task(mut layers: Vec<Layer>) -> Vec<Layer> {
    for l in &mut layers {
        l.take("exploration_task");
    }
    layers
}

fn named_layer(
    source: &str,
    strategy: Option<Strategy>,
    model: Option<ModelKind>,
    seed: Option<u64>,
) -> Layer {
    let mut m = Map::new();
    if let Some(s) = strategy {
        m.insert("strategy".into(), s.name().into());
    }
    if let Some(k) = model {
        m.insert("model".into(), serde_json::json!({ "kind": k.name() }));
    }
    if let Some(s) = seed {
        m.insert("seed".into(), s.into());
    }
    Layer::new(format!("{source}: axes"), m)
}

/// `axes` with nested tables (`[axes.mpc.icem]`) as dotted paths.
fn flatten_axes(
    source: &str,
    prefix: &str,
    axes: Map<String, Value>,
    out: &mut Vec<(String, Value)>,
) -> Result<()> {
    for (key, value) in axes {
        let path = if prefix.is_empty() {
            key
        } else {
            format!("{prefix}.{key}")
        };
        if path.split('.').any(str::is_empty) {
            return Err(bad(
                source,
                format!("axis `{path}`: expected a dotted path of settings"),
            ));
        }
        match value {
            Value::Object(m) if !NAMED_AXES.contains(&path.as_str()) => {
                flatten_axes(source, &path, m, out)?
            }
            v => out.push((path, v)),
        }
    }
    Ok(())
}

fn names<T>(source: &str, axis: &str, values: Vec<Value>) -> Result<Vec<T>>
where
    T: std::str::FromStr<Err = rfx_core::Error>,
{
    values
        .into_iter()
        .map(|v| match v {
            Value::String(s) => s
                .parse::<T>()
                .map_err(|e| bad(source, format!("axis `{axis}`: {e}"))),
            other => Err(Error::ConfigType(format!(
                "{source}: axis `{axis}` = {other}: expected a name (a string)"
            ))),
        })
        .collect()
}

fn seeds(source: &str, value: Value) -> Result<Vec<u64>> {
    let one = |v: &Value| {
        v.as_u64().ok_or_else(|| {
            Error::ConfigType(format!(
                "{source}: axis `seeds` = {v}: expected a count of seeds or a list of seeds \
                 (integers ≥ 0)"
            ))
        })
    };
    let list = match &value {
        Value::Array(a) if a.is_empty() => {
            return Err(bad(source, "axis `seeds` = []: expected at least one seed"));
        }
        Value::Array(a) => a.iter().map(one).collect::<Result<Vec<u64>>>()?,
        v => {
            let n = one(v)?;
            if n == 0 || n > MAX_POINTS as u64 {
                return Err(bad(
                    source,
                    format!("axis `seeds` = {n}: expected a count in 1..={MAX_POINTS}"),
                ));
            }
            (0..n).collect()
        }
    };
    let mut sorted = list.clone();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(bad(
            source,
            format!("axis `seeds`: seed {} twice; expected each once", w[0]),
        ));
    }
    Ok(list)
}

/// A point's name: what tells it apart, in characters every file system takes.
fn point_name(env: EnvKind, config: &ExplorerConfig, values: &[(String, Value)]) -> String {
    let mut parts = vec![
        env.name().to_string(),
        config.strategy.name().to_string(),
        config.model.kind.name().to_string(),
    ];
    for (path, v) in values {
        let text = match v {
            Value::String(s) => s.clone(),
            v => v.to_string(),
        };
        parts.push(format!("{path}={text}"));
    }
    parts.push(format!("s{}", config.seed));
    parts
        .join("-")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Where a sweep writes: `runs/<point>/` for each point (its `run.mcap` and, once
/// finished, `metrics.json`), and the merged table beside them.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepDir {
    root: PathBuf,
}

impl SweepDir {
    /// The output directory `root`, created and checked writable before any run.
    pub fn create(root: impl Into<PathBuf>) -> Result<SweepDir> {
        let root = root.into();
        if root.is_file() {
            return Err(Error::Output {
                what: "sweep output",
                path: root,
                reason: "is a file; expected a directory".into(),
            });
        }
        let runs = root.join("runs");
        std::fs::create_dir_all(&runs).map_err(|e| Error::Output {
            what: "sweep output",
            path: runs.clone(),
            reason: format!("cannot create it: {e}"),
        })?;
        // The merged table's own check: a writable directory.
        OutputFile::new("sweep output", &root.join("results.csv"))?;
        Ok(SweepDir { root })
    }

    /// The root directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A point's directory.
    pub fn point_dir(&self, point: &Point) -> PathBuf {
        self.root.join("runs").join(&point.name)
    }

    /// A point's finished record, if it has one. A record of other settings under the
    /// point's name (another sweep's output, or a file edited since) is an error rather
    /// than a result: reusing it would report other runs.
    pub fn finished(&self, point: &Point) -> Result<Option<RunRecord>> {
        let path = self.point_dir(point).join("metrics.json");
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::file(path, e)),
        };
        let record: RunRecord = serde_json::from_str(&text).map_err(|e| {
            bad(
                &path.display().to_string(),
                format!("not a finished run's metrics ({e}); delete it to run the point again"),
            )
        })?;
        check_record(&path.display().to_string(), point, &record)?;
        Ok(Some(record))
    }

    /// Runs `point` unless it has finished: its log is `run.mcap` in its directory, and
    /// `metrics.json` is written whole once the run ends, so a point killed mid-run has no
    /// metrics and runs again from the start. `check` runs after every episode (its error,
    /// a Ctrl-C say, stops the run). Returns the record and whether it was run now.
    pub fn run_point(
        &self,
        sweep: &Sweep,
        point: &Point,
        check: impl Fn() -> rfx_core::Result<()>,
    ) -> Result<(RunRecord, bool)> {
        if let Some(done) = self.finished(point)? {
            return Ok((done, false));
        }
        let dir = self.point_dir(point);
        std::fs::create_dir_all(&dir).map_err(|e| Error::file(&dir, e))?;
        let metrics = OutputFile::new("sweep metrics", &dir.join("metrics.json"))?;
        let log = dir.join("run.mcap");
        // An attempt that died mid-run left its log (`run.mcap.part` while it was being
        // written, `run.mcap` if it died after): kept beside the new one, not replaced.
        for (name, ext) in [("run.mcap", "mcap"), ("run.mcap.part", "mcap.part")] {
            let old = dir.join(name);
            if old.exists() {
                let kept = (1..)
                    .map(|n| dir.join(format!("run.attempt{n}.{ext}")))
                    .find(|p| !p.exists())
                    .unwrap_or_else(|| dir.join(format!("run.attempt.{ext}")));
                std::fs::rename(&old, &kept).map_err(|e| Error::file(&old, e))?;
            }
        }
        let testbed = crate::testbed::Testbed::builtin(point.env, point.config.seed)?;
        let result = session::run_testbed(
            testbed,
            point.config.clone(),
            Some(&LogTarget::file(log)),
            |_| check(),
        )?;
        let record = RunRecord {
            format: RUN_FORMAT.into(),
            sweep: sweep.name.clone(),
            point: point.name.clone(),
            index: point.index,
            env: result.env,
            values: point.values.clone(),
            config: result.config,
            episodes: result.episodes,
            seconds: result.seconds,
        };
        let text = serde_json::to_string_pretty(&record)
            .map_err(|e| Error::Config(format!("sweep metrics: {e}")))?;
        metrics.write(&text)?;
        Ok((record, true))
    }

    /// Every finished point's record, in grid order (points not finished are left out).
    pub fn records(&self, points: &[Point]) -> Result<Vec<RunRecord>> {
        let mut out = Vec::new();
        for p in points {
            if let Some(r) = self.finished(p)? {
                out.push(r);
            }
        }
        Ok(out)
    }

    /// Rewrites `results.csv` from every finished point: one row per (point, episode,
    /// evaluation set), the point's name and setting axes before `rfx compare`'s columns.
    pub fn write_table(&self, sweep: &Sweep, points: &[Point]) -> Result<PathBuf> {
        let records = self.records(points)?;
        self.write_records(sweep, &records.iter().collect::<Vec<_>>())
    }

    /// Rewrites `results.csv` from `records` (a driver that collects them as runs finish
    /// keeps them rather than reading every point's metrics again).
    pub fn write_records(&self, sweep: &Sweep, records: &[&RunRecord]) -> Result<PathBuf> {
        let text = table_csv(sweep, records)?;
        let out = OutputFile::new("sweep table", &self.root.join("results.csv"))?;
        out.write(&text)?;
        Ok(out.path().to_path_buf())
    }
}

/// Checks that `record` (read from `source`) is `point`'s: a record of other settings under
/// the point's name (another sweep's output, or a file edited since) is an error rather than
/// a result, since reusing it would report other runs.
pub fn check_record(source: &str, point: &Point, record: &RunRecord) -> Result<()> {
    if record.format != RUN_FORMAT || record.config != point.config {
        return Err(bad(
            source,
            format!(
                "holds a run of other settings than point `{}`; expected this sweep's \
                 (another output directory, or delete the point's directory)",
                point.name
            ),
        ));
    }
    Ok(())
}

/// The merged table of `records` (see [`SweepDir::write_table`]).
pub fn table_csv(sweep: &Sweep, records: &[&RunRecord]) -> Result<String> {
    let paths: Vec<&str> = sweep
        .settings_axes
        .iter()
        .map(|(p, _)| p.as_str())
        .collect();
    let runs: Vec<crate::report::RunView<'_>> = records
        .iter()
        .map(|r| crate::report::RunView {
            env: &r.env,
            config: &r.config,
            episodes: &r.episodes,
        })
        .collect();
    let (header, rows, owner) = crate::report::csv_rows(&runs);
    let header: Vec<&str> = ["point"]
        .into_iter()
        .chain(paths.iter().copied())
        .chain(header.iter().map(String::as_str))
        .collect();
    let rows = rows.into_iter().zip(owner).map(|(row, i)| {
        let r = &records[i];
        let mut out = vec![r.point.clone()];
        for p in &paths {
            let v = r.values.iter().find(|(q, _)| q == p).map(|(_, v)| v);
            out.push(match v {
                Some(Value::String(s)) => s.clone(),
                Some(v) => v.to_string(),
                None => String::new(),
            });
        }
        out.extend(row);
        out
    });
    crate::report::csv_text(&header, rows)
}
