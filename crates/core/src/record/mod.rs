//! Run logs: one MCAP file per exploration run, read later in Foxglove, with the official
//! `mcap` readers, or with [`RunLog`].
//!
//! Messages are JSON with a JSON Schema per channel (draft 2020-12, stored in the file), in
//! zstd-compressed chunks. Each channel's messages are one type of [`message`], and its schema
//! is derived from that type. Channels:
//!
//! | topic | when | content |
//! |---|---|---|
//! | `/run/config` | once, first | schema version, rfx version, seed, strategy, system, model, tasks, the full [`ExplorerConfig`](crate::explore::ExplorerConfig) |
//! | `/trajectory` | every real step | observation, action, next observation, termination, every task's reward |
//! | `/uncertainty` | every step once a model exists | σ_ep and σ_al at the visited point, the predicted `Δs`, the prediction error `s' − s − μ`, the information gain |
//! | `/plan` | every MPC step | best objective, iCEM iterations, candidates, seconds, the chosen η (opax) |
//! | `/model` | every episode | dataset sizes, fit loss, calibration α and coverage, fit seconds |
//! | `/metrics` | every episode | max and mean `Σσ_ep` per evaluation set, zero-shot returns, timings |
//! | `/sigma_map` | every episode, with [`Recorder::with_sigma_map`] | `Σσ_ep` on a grid of two state coordinates and, where the grid's truth is known, the model's error `Σ_j \|μ_j − Δs_j\|` on it |
//! | `/tf`, `/scene` | every step | `foxglove.FrameTransforms` and `foxglove.SceneUpdate` of the system's bodies (Foxglove's 3D panel) |
//! | `/results` | after the exploration, with [`Recorder::record_result`] | one result of an analysis of the explored model (`kind` names it; `rfx robust model` writes one per strategy) |
//! | `/rl/iteration` | every iteration of `rfx rl train` | learner (agent, protagonist or adversary), steps, mean return, losses, entropy, KL and its coefficient, A-PPO's regulariser |
//! | `/rl/evaluation` | after `rfx rl` training or attacks | per-episode returns of the agent under one attack (`none`: unattacked), ε, p_attack |
//! | `/run/end` | once, last | `completed` or `failed` with the error |
//!
//! Log time is simulated time: `steps × dt` since the start of the run (episode messages carry
//! the time of the episode's last step), so timestamps are monotonic on every channel.
//!
//! **Crash safety.** The log is written to `NAME.part` and published as `NAME` when the run
//! ends (completed or failed). Chunks close at 256 KiB and at the end of every episode, with
//! the file flushed, so a killed process leaves a `.part` from which every finished episode
//! can be read with [`RunLog::recover`]. A write error (a full disk) stops the run with
//! [`LogProblem::Write`] and the operating system's own error; nothing more is written, and
//! what was flushed before it stays readable in the `.part`.
//!
//! **No file is ever replaced.** `NAME.part` is created exclusively, and publishing links it
//! to `NAME` (an atomic create that fails when `NAME` exists) instead of renaming over it: a
//! file that appeared at `NAME` during the run stays, and the log is published as `NAME-1`
//! (`-2`, …) instead; [`Recorder::finish`] returns the name used. [`Recorder::create_in`]
//! reserves a fresh name the same way, so runs started at once never collide.
//!
//! # Example
//! ```
//! use rfx_core::explore::{EvaluationSet, Explorer, ExplorerConfig};
//! use rfx_core::model::ModelKind;
//! use rfx_core::plan::IcemConfig;
//! use rfx_core::record::{Recorder, RunLog};
//! # use rfx_core::{Bounds, Result, Step, System};
//! # struct Drift { x: f64 }
//! # impl System for Drift {
//! #     fn name(&self) -> &str { "drift" }
//! #     fn observation_dim(&self) -> usize { 1 }
//! #     fn action_dim(&self) -> usize { 1 }
//! #     fn action_bounds(&self) -> Bounds { Bounds::symmetric_unit(1) }
//! #     fn observation_bounds(&self) -> Bounds { Bounds::unbounded(1) }
//! #     fn dt(&self) -> f64 { 0.1 }
//! #     fn reset(&mut self, _: u64) -> Result<Vec<f64>> { self.x = 0.0; Ok(vec![0.0]) }
//! #     fn step(&mut self, a: &[f64]) -> Result<Step> {
//! #         self.x += 0.1 * a[0].clamp(-1.0, 1.0);
//! #         Ok(Step { observation: vec![self.x], terminated: false, reward: None })
//! #     }
//! # }
//! let mut config = ExplorerConfig { episodes: 2, steps: 10, zero_shot_every: 0, ..Default::default() };
//! config.model.kind = ModelKind::Gp;
//! config.mpc.icem = IcemConfig { horizon: 3, population: 8, elites: 2, iterations: 1, ..Default::default() };
//! // The drift's true Δs = 0.1 a: the model is measured against it too.
//! let set = EvaluationSet {
//!     name: "box".into(),
//!     inputs: vec![0.0, 0.5, 0.5, -0.5],
//!     targets: Some(vec![0.05, -0.05]),
//! };
//! let mut explorer = Explorer::new(config, Box::new(Drift { x: 0.0 }), vec![set], vec![])?;
//!
//! let path = std::env::temp_dir().join(format!("rfx-doc-{}.mcap", std::process::id()));
//! let mut recorder = Recorder::create(&path, &explorer)?;
//! let outcome = explorer.run(|event| recorder.record(&event));
//! recorder.finish(outcome.as_ref().err())?;
//! let metrics = outcome?;
//!
//! // The model after each episode, against the truth on the set's two points.
//! assert_eq!(metrics[1].model_error[0].points, 2);
//! let log = RunLog::open(&path)?;
//! assert_eq!(log.episodes, metrics);
//! assert_eq!(log.count("/trajectory"), 20);
//! # std::fs::remove_file(&path).ok();
//! # Ok::<(), rfx_core::Error>(())
//! ```

pub mod message;
mod publish;
mod read;
mod schema;
#[cfg(test)]
mod tests;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use serde_json::Value;

use message::{ChannelMessage, Quaternion, Time, Vector3};

pub use publish::part_path;
use publish::{NAME_ATTEMPTS, candidates, publish};
pub use read::{Cause, ChannelStats, RunEnd, RunLog, Truncation};
pub use schema::SCHEMA_VERSION;

use crate::error::{Error, LogProblem, Result};
use crate::explore::{EpisodeMetrics, Event, Explorer, SigmaMap};
use crate::model::{Model, Prediction};
use crate::system::Body;

/// Chunks close when their uncompressed size passes this, bounding what a crash can lose
/// within an episode.
const CHUNK_BYTES: u64 = 256 * 1024;

/// What the MCAP writer writes into: a file, or a failing disk in tests.
trait Sink: Write + Seek + Send {}
impl<T: Write + Seek + Send> Sink for T {}

/// The file beneath the writer, keeping the first error the operating system returned: after
/// one failed write, mcap answers every later call with an error of its own
/// ("attempted another write after a write method failed") that hides the cause.
struct Disk<W> {
    inner: W,
    first_error: Arc<OnceLock<String>>,
}

impl<W> Disk<W> {
    fn keep<T>(&self, r: std::io::Result<T>) -> std::io::Result<T> {
        if let Err(e) = &r {
            // Only the first error is kept: later ones are consequences.
            let _ = self.first_error.set(e.to_string());
        }
        r
    }
}

impl<W: Write> Write for Disk<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.inner.write(buf);
        self.keep(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.inner.flush();
        self.keep(r)
    }
}

impl<W: Seek> Seek for Disk<W> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        let r = self.inner.seek(pos);
        self.keep(r)
    }
}

/// Writes one run's log; see the [module documentation](self).
pub struct Recorder {
    writer: Option<mcap::Writer<Box<dyn Sink>>>,
    first_error: Arc<OnceLock<String>>,
    failed: bool,
    channels: BTreeMap<&'static str, u16>,
    sequence: BTreeMap<u16, u32>,
    part: PathBuf,
    path: PathBuf,
    strategy: String,
    time: f64,
    episodes: usize,
    task_names: Vec<String>,
    map: Option<SigmaMap>,
    prediction: Prediction,
}

fn log_error(path: &Path, problem: LogProblem, detail: impl std::fmt::Display) -> Error {
    Error::Log {
        path: path.display().to_string(),
        problem,
        detail: detail.to_string(),
    }
}

/// The `/run/config` of an exploration run.
fn explorer_header(explorer: &Explorer) -> Result<message::RunConfig> {
    let config = explorer.config();
    let system = explorer.system();
    let bounds = system.action_bounds();
    Ok(message::RunConfig {
        config: serde_json::to_value(config).map_err(|e| {
            Error::invalid("run configuration", e, "settings that serialise to JSON")
        })?,
        evaluation_sets: explorer.set_names(),
        model: explorer.model().name().to_string(),
        rfx_version: env!("CARGO_PKG_VERSION").to_string(),
        schema_version: SCHEMA_VERSION,
        seed: config.seed,
        strategy: config.strategy.name().to_string(),
        system: message::SystemInfo {
            action_dim: system.action_dim(),
            action_high: bounds.high().to_vec(),
            action_low: bounds.low().to_vec(),
            dt: system.dt(),
            name: system.name().to_string(),
            observation_dim: system.observation_dim(),
        },
        tasks: explorer.task_names(),
    })
}

impl Recorder {
    /// Creates `PATH.part` and writes the run's configuration. Fails before any compute is
    /// spent when the file cannot be created or `path` (or its `.part`) already exists.
    pub fn create(path: &Path, explorer: &Explorer) -> Result<Self> {
        Self::create_with(path, explorer_header(explorer)?)
    }

    /// [`Recorder::create`] for a run that is not an exploration (model-free training, say):
    /// `/run/config` is `header`, whose `config` holds that run's own settings.
    pub fn create_with(path: &Path, header: message::RunConfig) -> Result<Self> {
        let part = part_path(path);
        if path.is_dir() {
            return Err(log_error(
                path,
                LogProblem::Create,
                "is a directory; expected the path of a new .mcap file",
            ));
        }
        if path.exists() {
            return Err(log_error(
                path,
                LogProblem::Create,
                "a file is already there; choose another path or remove it",
            ));
        }
        let file = File::create_new(&part).map_err(|e| {
            let detail = if e.kind() == std::io::ErrorKind::AlreadyExists {
                "a file is already there (another run writing this log, or one that \
                 crashed: read it with `rfx inspect --recover`); choose another path"
                    .to_string()
            } else {
                e.to_string()
            };
            log_error(&part, LogProblem::Create, detail)
        })?;
        Self::start(path, part, file, header)
    }

    /// Creates a log under the first free name of `PATH`, `STEM-1.EXT`, `STEM-2.EXT`, … (a
    /// name is taken when the file or its `.part` exists), reserved atomically by creating its
    /// `.part` exclusively, so that runs started at once get distinct names.
    pub fn create_unique(path: &Path, explorer: &Explorer) -> Result<Self> {
        Self::create_unique_with(path, explorer_header(explorer)?)
    }

    /// [`Recorder::create_unique`] with the header of [`Recorder::create_with`].
    pub fn create_unique_with(path: &Path, header: message::RunConfig) -> Result<Self> {
        for candidate in candidates(path) {
            if candidate.exists() {
                continue;
            }
            let part = part_path(&candidate);
            match File::create_new(&part) {
                Ok(file) => return Self::start(&candidate, part, file, header),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(log_error(&part, LogProblem::Create, e)),
            }
        }
        Err(log_error(
            path,
            LogProblem::Create,
            format!("all of {NAME_ATTEMPTS} names derived from it are taken"),
        ))
    }

    fn start(path: &Path, part: PathBuf, file: File, header: message::RunConfig) -> Result<Self> {
        let first_error = Arc::new(OnceLock::new());
        let disk = Disk {
            inner: file,
            first_error: first_error.clone(),
        };
        Self::start_on(
            path,
            part,
            Box::new(BufWriter::new(disk)),
            first_error,
            header,
        )
    }

    fn start_on(
        path: &Path,
        part: PathBuf,
        sink: Box<dyn Sink>,
        first_error: Arc<OnceLock<String>>,
        header: message::RunConfig,
    ) -> Result<Self> {
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(format!("rfx {}", env!("CARGO_PKG_VERSION")))
            .create(sink)
            .map_err(|e| log_error(&part, LogProblem::Create, e))?;
        let mut recorder = Recorder {
            writer: Some(writer),
            first_error,
            failed: false,
            channels: BTreeMap::new(),
            sequence: BTreeMap::new(),
            part,
            path: path.to_path_buf(),
            strategy: header.strategy.clone(),
            time: 0.0,
            episodes: 0,
            task_names: header.tasks.clone(),
            map: None,
            prediction: Prediction::default(),
        };
        let started = recorder
            .register()
            .and_then(|()| recorder.write(0.0, &header))
            .and_then(|()| recorder.flush());
        if let Err(e) = started {
            // Nothing of the run is in it yet: leave no `.part` to be mistaken for a crash.
            drop(recorder.writer.take());
            let _ = std::fs::remove_file(&recorder.part);
            return Err(e);
        }
        Ok(recorder)
    }

    /// Also logs `Σσ_ep` over `map`'s grid after every fit (`/sigma_map`), for heat maps, and
    /// the model's error there when `map` has its true transitions.
    pub fn with_sigma_map(mut self, map: SigmaMap) -> Self {
        self.map = Some(map);
        self
    }

    fn register(&mut self) -> Result<()> {
        let metadata =
            BTreeMap::from([("rfx_schema_version".to_string(), SCHEMA_VERSION.to_string())]);
        for spec in schema::channels() {
            let text = serde_json::to_vec(&spec.schema)
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
            let added = match self.writer.as_mut() {
                Some(w) => w
                    .add_schema(spec.schema_name, "jsonschema", &text)
                    .and_then(|schema| w.add_channel(schema, spec.topic, "json", &metadata)),
                None => return Ok(()),
            };
            let id = self.disk(added)?;
            self.channels.insert(spec.topic, id);
        }
        Ok(())
    }

    /// Passes `r` on, turning a writer error into [`LogProblem::Write`] with the operating
    /// system's error when there was one; after any, the log takes no more writes.
    fn disk<T>(&mut self, r: mcap::McapResult<T>) -> Result<T> {
        r.map_err(|e| {
            self.failed = true;
            self.write_error(&e)
        })
    }

    fn write_error(&self, e: &dyn std::fmt::Display) -> Error {
        let cause = match self.first_error.get() {
            Some(os) => os.clone(),
            None => e.to_string(),
        };
        log_error(
            &self.part,
            LogProblem::Write,
            format!(
                "{cause}; the log takes no more writes, and the episodes flushed before this \
                 stay readable with `rfx inspect --recover`"
            ),
        )
    }

    fn write<M: ChannelMessage>(&mut self, time: f64, message: &M) -> Result<()> {
        let topic = M::TOPIC;
        let Some(&channel_id) = self.channels.get(topic) else {
            return Err(log_error(
                &self.part,
                LogProblem::Write,
                format!("no channel {topic}"),
            ));
        };
        if self.failed {
            return Err(self.write_error(&"an earlier write failed"));
        }
        let data =
            serde_json::to_vec(message).map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
        let sequence = self.sequence.entry(channel_id).or_insert(0);
        *sequence += 1;
        let nanos = nanoseconds(time);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time: nanos,
            publish_time: nanos,
        };
        let written = match self.writer.as_mut() {
            Some(w) => w.write_to_known_channel(&header, &data),
            None => {
                return Err(log_error(
                    &self.part,
                    LogProblem::Write,
                    "the log is finished",
                ));
            }
        };
        self.disk(written)
    }

    fn flush(&mut self) -> Result<()> {
        if self.failed {
            return Err(self.write_error(&"an earlier write failed"));
        }
        let flushed = match self.writer.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        };
        self.disk(flushed)
    }

    /// Logs one event of [`Explorer::run`]; episodes are flushed to disk.
    pub fn record(&mut self, event: &Event<'_>) -> Result<()> {
        match event {
            Event::Step {
                episode,
                step,
                time,
                observation,
                decision,
                next,
                terminated,
                prediction,
                information_gain,
                rewards,
                bodies,
            } => {
                self.time = *time;
                let rewards = self
                    .task_names
                    .iter()
                    .zip(rewards.iter())
                    .map(|(n, r)| (n.clone(), *r))
                    .collect();
                self.write(
                    *time,
                    &message::Transition {
                        action: decision.action.clone(),
                        episode: *episode,
                        next_observation: next.to_vec(),
                        observation: observation.to_vec(),
                        rewards,
                        step: *step,
                        terminated: *terminated,
                        time: *time,
                    },
                )?;
                if let (Some(p), Some(gain)) = (prediction, information_gain) {
                    let error: Vec<f64> = next
                        .iter()
                        .zip(observation.iter())
                        .zip(&p.mean)
                        .map(|((n, o), m)| n - o - m)
                        .collect();
                    self.write(
                        *time,
                        &message::Uncertainty {
                            aleatoric_std: p.aleatoric_std.clone(),
                            episode: *episode,
                            epistemic_std: p.epistemic_std.clone(),
                            information_gain: *gain,
                            predicted_delta: p.mean.clone(),
                            prediction_error: error,
                            step: *step,
                            time: *time,
                        },
                    )?;
                }
                let strategy = if decision.iterations == 0 {
                    "random".to_string()
                } else {
                    self.strategy.clone()
                };
                self.write(
                    *time,
                    &message::Plan {
                        candidates: decision.evaluated,
                        episode: *episode,
                        eta: decision.eta.clone(),
                        iterations: decision.iterations,
                        seconds: decision.seconds,
                        step: *step,
                        strategy,
                        time: *time,
                        value: decision.value,
                    },
                )?;
                self.write_scene(*time, bodies)?;
            }
            Event::Fitted { episode, model } => {
                let Some(map) = self.map.take() else {
                    return Ok(());
                };
                let written = self.write_map(*episode, *model, &map);
                self.map = Some(map);
                written?;
            }
            Event::Episode(m) => {
                self.write_episode(m)?;
                self.episodes += 1;
                self.flush()?;
            }
        }
        Ok(())
    }

    fn write_episode(&mut self, m: &EpisodeMetrics) -> Result<()> {
        let time = self.time;
        self.write(time, &message::ModelFit::new(m, time))?;
        self.write(time, &message::EpisodeMetrics::new(m, time))
    }

    fn write_map(&mut self, episode: usize, model: &dyn Model, map: &SigmaMap) -> Result<()> {
        model.predict_into(&map.inputs, &mut self.prediction)?;
        let p = &self.prediction;
        let d = p.dim().max(1);
        let width = map.x.len().max(1);
        let grid = |values: Vec<f64>| values.chunks(width).map(<[f64]>::to_vec).collect();
        let sums: Vec<f64> = p
            .epistemic_std
            .chunks_exact(d)
            .map(|r| r.iter().sum())
            .collect();
        // The error from the same prediction: the grid costs one mean prediction either way.
        let error = match &map.targets {
            Some(truth) if truth.len() != p.mean.len() => {
                return Err(Error::Dimension {
                    what: "true transitions of the sigma map's grid",
                    expected: p.mean.len(),
                    got: truth.len(),
                });
            }
            Some(truth) => Some(grid(
                p.mean
                    .chunks_exact(d)
                    .zip(truth.chunks_exact(d))
                    .map(|(mu, ds)| mu.iter().zip(ds).map(|(m, t)| (m - t).abs()).sum())
                    .collect(),
            )),
            None => None,
        };
        let sigma = grid(sums);
        let time = self.time;
        self.write(
            time,
            &message::SigmaMap {
                episode,
                error,
                sigma,
                time,
                x: map.x.clone(),
                x_name: map.x_name.clone(),
                y: map.y.clone(),
                y_name: map.y_name.clone(),
            },
        )
    }

    fn write_scene(&mut self, time: f64, bodies: &[Body]) -> Result<()> {
        if bodies.is_empty() {
            return Ok(());
        }
        let timestamp = Time::from_nanos(nanoseconds(time));
        let transforms = bodies
            .iter()
            .map(|b| message::FrameTransform {
                child_frame_id: b.name.to_string(),
                parent_frame_id: "world".to_string(),
                rotation: Quaternion::about_y(b.angle),
                timestamp,
                translation: Vector3::from(b.position),
            })
            .collect();
        self.write(time, &message::FrameTransforms { transforms })?;
        let entities = bodies
            .iter()
            .map(|b| message::SceneEntity {
                arrows: Vec::new(),
                cubes: vec![message::CubePrimitive {
                    color: message::Color {
                        a: 1.0,
                        b: 0.9,
                        g: 0.5,
                        r: 0.2,
                    },
                    pose: message::Pose {
                        orientation: Quaternion::about_y(b.angle),
                        position: Vector3::from(b.position),
                    },
                    size: Vector3::from(b.size),
                }],
                cylinders: Vec::new(),
                frame_id: "world".to_string(),
                frame_locked: false,
                id: b.name.to_string(),
                lifetime: Time::default(),
                lines: Vec::new(),
                metadata: Vec::new(),
                models: Vec::new(),
                spheres: Vec::new(),
                texts: Vec::new(),
                timestamp,
                triangles: Vec::new(),
            })
            .collect();
        self.write(
            time,
            &message::SceneUpdate {
                deletions: Vec::new(),
                entities,
            },
        )
    }

    /// Appends one result of an analysis of the explored model to `/results` (at the time of
    /// the last step), flushed at once so that a crash later keeps it. `kind` names the
    /// analysis, `result` is any JSON object.
    pub fn record_result(&mut self, kind: &str, result: &Value) -> Result<()> {
        if !result.is_object() {
            return Err(log_error(
                &self.part,
                LogProblem::Write,
                "a result must be a JSON object",
            ));
        }
        let time = self.time;
        self.write(
            time,
            &message::AnalysisResult {
                kind: kind.to_string(),
                result: result.clone(),
                time,
            },
        )?;
        self.flush()
    }

    /// Appends one iteration of model-free training to `/rl/iteration` at log time `time`
    /// (simulated seconds), flushed at once so that a crash keeps it; counted as an episode
    /// of the run in `/run/end`.
    pub fn record_rl_iteration(
        &mut self,
        time: f64,
        iteration: &message::RlIteration,
    ) -> Result<()> {
        self.time = self.time.max(time);
        self.episodes += 1;
        let t = self.time;
        self.write(t, iteration)?;
        self.flush()
    }

    /// Appends the returns of a trained agent under one attack to `/rl/evaluation`, flushed.
    pub fn record_rl_evaluation(&mut self, evaluation: &message::RlEvaluation) -> Result<()> {
        let t = self.time;
        self.write(t, evaluation)?;
        self.flush()
    }

    /// Writes `/run/end` (`completed` when `error` is `None`), the summary and index, and
    /// publishes `NAME.part` as `NAME` (or, when a file appeared there meanwhile, as the first
    /// free `NAME-k`, never replacing anything); returns the final path. After a failed
    /// write nothing more is written: the error says so, and the `.part` keeps what was
    /// flushed.
    pub fn finish(self, error: Option<&Error>) -> Result<PathBuf> {
        self.finish_message(error.map(|e| e.to_string()))
    }

    /// [`Recorder::finish`] with the error of a failed run as text (for front ends whose
    /// errors are not this crate's).
    pub fn finish_message(mut self, error: Option<String>) -> Result<PathBuf> {
        let failed = error.is_some();
        let end = message::RunEnd {
            episodes: self.episodes,
            error,
            status: if !failed {
                message::Status::Completed
            } else {
                message::Status::Failed
            },
        };
        let time = self.time;
        self.write(time, &end)?;
        if let Some(mut w) = self.writer.take() {
            let finished = w.finish().map(|_| ());
            self.disk(finished)?;
            let mut inner = w.into_inner();
            let flushed = inner.flush().map_err(mcap::McapError::Io);
            self.disk(flushed)?;
        }
        publish(&self.part, &self.path).map_err(|e| {
            log_error(
                &self.path,
                LogProblem::Write,
                format!(
                    "cannot publish the finished {}: {e}; it stays readable there",
                    self.part.display()
                ),
            )
        })
    }

    /// Where the log is being written (`NAME.part` until [`Recorder::finish`]).
    pub fn part(&self) -> &Path {
        &self.part
    }

    /// The name the log is published under when finished (unless a file takes it meanwhile).
    pub fn path(&self) -> &Path {
        &self.path
    }
}

fn nanoseconds(seconds: f64) -> u64 {
    (seconds.max(0.0) * 1e9).round() as u64
}
