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
//! | `/sigma_map` | every episode, with [`Recorder::with_sigma_map`] | `Σσ_ep` on a grid of two state coordinates |
//! | `/tf`, `/scene` | every step | `foxglove.FrameTransforms` and `foxglove.SceneUpdate` of the system's bodies (Foxglove's 3D panel) |
//! | `/results` | after the exploration, with [`Recorder::record_result`] | one result of an analysis of the explored model (`kind` names it; `rfx robust model` writes one per strategy) |
//! | `/run/end` | once, last | `completed` or `failed` with the error |
//!
//! Log time is simulated time: `steps × dt` since the start of the run (episode messages carry
//! the time of the episode's last step), so timestamps are monotonic on every channel.
//!
//! **Crash safety.** The log is written to `NAME.part` and renamed to `NAME` when the run
//! ends (completed or failed). Chunks close at 256 KiB and at the end of every episode, with
//! the file flushed, so a killed process leaves a `.part` from which every finished episode
//! can be read with [`RunLog::recover`]. A write error (a full disk) stops the run with
//! [`LogProblem::Write`]; what was flushed before it stays readable.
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
//! #         Ok(Step { observation: vec![self.x], terminated: false })
//! #     }
//! # }
//! let mut config = ExplorerConfig { episodes: 2, steps: 10, zero_shot_every: 0, ..Default::default() };
//! config.model.kind = ModelKind::Gp;
//! config.mpc.icem = IcemConfig { horizon: 3, population: 8, elites: 2, iterations: 1, ..Default::default() };
//! let set = EvaluationSet { name: "box".into(), inputs: vec![0.0, 0.5, 0.5, -0.5] };
//! let mut explorer = Explorer::new(config, Box::new(Drift { x: 0.0 }), vec![set], vec![])?;
//!
//! let path = std::env::temp_dir().join(format!("rfx-doc-{}.mcap", std::process::id()));
//! let mut recorder = Recorder::create(&path, &explorer)?;
//! let outcome = explorer.run(|event| recorder.record(&event));
//! recorder.finish(outcome.as_ref().err())?;
//! let metrics = outcome?;
//!
//! let log = RunLog::open(&path)?;
//! assert_eq!(log.episodes, metrics);
//! assert_eq!(log.count("/trajectory"), 20);
//! # std::fs::remove_file(&path).ok();
//! # Ok::<(), rfx_core::Error>(())
//! ```

pub mod message;
mod read;
mod schema;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde_json::Value;

use message::{ChannelMessage, Quaternion, Time, Vector3};

pub use read::{Cause, ChannelStats, RunEnd, RunLog, Truncation};
pub use schema::SCHEMA_VERSION;

use crate::error::{Error, LogProblem, Result};
use crate::explore::{EpisodeMetrics, Event, Explorer, SigmaMap};
use crate::model::{Model, Prediction};
use crate::system::Body;

/// Chunks close when their uncompressed size passes this, bounding what a crash can lose
/// within an episode.
const CHUNK_BYTES: u64 = 256 * 1024;

/// Writes one run's log; see the [module documentation](self).
pub struct Recorder {
    writer: Option<mcap::Writer<BufWriter<File>>>,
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

/// `path` with `.part` appended to its file name.
pub fn part_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".part");
    PathBuf::from(name)
}

impl Recorder {
    /// Creates `PATH.part` and writes the run's configuration. Fails before any compute is
    /// spent when the file cannot be created or `path` (or its `.part`) already exists.
    pub fn create(path: &Path, explorer: &Explorer) -> Result<Self> {
        let part = part_path(path);
        for p in [path, &part] {
            if p.exists() {
                return Err(log_error(
                    p,
                    LogProblem::Create,
                    "a file is already there; choose another path or remove it",
                ));
            }
        }
        let file = File::create_new(&part).map_err(|e| log_error(&part, LogProblem::Create, e))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(format!("rfx {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| log_error(&part, LogProblem::Create, e))?;
        let config = explorer.config();
        let system = explorer.system();
        let bounds = system.action_bounds();
        let header = message::RunConfig {
            config: serde_json::to_value(config)
                .map_err(|e| log_error(&part, LogProblem::Write, e))?,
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
        };
        let mut recorder = Recorder {
            writer: Some(writer),
            channels: BTreeMap::new(),
            sequence: BTreeMap::new(),
            part,
            path: path.to_path_buf(),
            strategy: config.strategy.name().to_string(),
            time: 0.0,
            episodes: 0,
            task_names: explorer.task_names(),
            map: None,
            prediction: Prediction::default(),
        };
        recorder.register()?;
        recorder.write(0.0, &header)?;
        recorder.flush()?;
        Ok(recorder)
    }

    /// Also logs `Σσ_ep` over `map`'s grid after every fit (`/sigma_map`), for heat maps.
    pub fn with_sigma_map(mut self, map: SigmaMap) -> Self {
        self.map = Some(map);
        self
    }

    fn register(&mut self) -> Result<()> {
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        let metadata =
            BTreeMap::from([("rfx_schema_version".to_string(), SCHEMA_VERSION.to_string())]);
        for spec in schema::channels() {
            let text = serde_json::to_vec(&spec.schema)
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
            let schema = w
                .add_schema(spec.schema_name, "jsonschema", &text)
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
            let id = w
                .add_channel(schema, spec.topic, "json", &metadata)
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
            self.channels.insert(spec.topic, id);
        }
        Ok(())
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
        let Some(w) = self.writer.as_mut() else {
            return Err(log_error(
                &self.part,
                LogProblem::Write,
                "the log is finished",
            ));
        };
        let data =
            serde_json::to_vec(message).map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
        let sequence = self.sequence.entry(channel_id).or_insert(0);
        *sequence += 1;
        let nanos = nanoseconds(time);
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: *sequence,
                log_time: nanos,
                publish_time: nanos,
            },
            &data,
        )
        .map_err(|e| log_error(&self.part, LogProblem::Write, e))
    }

    fn flush(&mut self) -> Result<()> {
        if let Some(w) = self.writer.as_mut() {
            w.flush()
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
        }
        Ok(())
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
        let d = self.prediction.dim().max(1);
        let sums: Vec<f64> = self
            .prediction
            .epistemic_std
            .chunks_exact(d)
            .map(|r| r.iter().sum())
            .collect();
        let sigma = sums
            .chunks(map.x.len().max(1))
            .map(<[f64]>::to_vec)
            .collect();
        let time = self.time;
        self.write(
            time,
            &message::SigmaMap {
                episode,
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

    /// Writes `/run/end` (`completed` when `error` is `None`), the summary and index, and
    /// renames `NAME.part` to `NAME`; returns the final path.
    pub fn finish(mut self, error: Option<&Error>) -> Result<PathBuf> {
        let end = message::RunEnd {
            episodes: self.episodes,
            error: error.map(|e| e.to_string()),
            status: if error.is_none() {
                message::Status::Completed
            } else {
                message::Status::Failed
            },
        };
        let time = self.time;
        self.write(time, &end)?;
        if let Some(mut w) = self.writer.take() {
            w.finish()
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
            let mut inner = w.into_inner();
            std::io::Write::flush(&mut inner)
                .map_err(|e| log_error(&self.part, LogProblem::Write, e))?;
        }
        std::fs::rename(&self.part, &self.path)
            .map_err(|e| log_error(&self.path, LogProblem::Write, e))?;
        Ok(self.path.clone())
    }

    /// Where the log is being written (`NAME.part` until [`Recorder::finish`]).
    pub fn part(&self) -> &Path {
        &self.part
    }
}

fn nanoseconds(seconds: f64) -> u64 {
    (seconds.max(0.0) * 1e9).round() as u64
}
