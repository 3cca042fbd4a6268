//! Run logs: one MCAP file per exploration run, read later in Foxglove, with the official
//! `mcap` readers, or with [`RunLog`].
//!
//! Messages are JSON with a JSON Schema per channel (draft 2020-12, stored in the file), in
//! zstd-compressed chunks. Channels:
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

mod read;
mod schema;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

pub use read::{ChannelStats, RunEnd, RunLog};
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
        let header = json!({
            "schema_version": SCHEMA_VERSION,
            "rfx_version": env!("CARGO_PKG_VERSION"),
            "seed": config.seed,
            "strategy": config.strategy.name(),
            "system": {
                "name": system.name(),
                "observation_dim": system.observation_dim(),
                "action_dim": system.action_dim(),
                "dt": system.dt(),
                "action_low": bounds.low(),
                "action_high": bounds.high(),
            },
            "model": explorer.model().name(),
            "tasks": explorer.task_names(),
            "evaluation_sets": explorer.set_names(),
            "config": serde_json::to_value(config)
                .map_err(|e| log_error(&part, LogProblem::Write, e))?,
        });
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
        recorder.write("/run/config", 0.0, &header)?;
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

    fn write(&mut self, topic: &'static str, time: f64, message: &Value) -> Result<()> {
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
                let reward_map: serde_json::Map<String, Value> = self
                    .task_names
                    .iter()
                    .zip(rewards.iter())
                    .map(|(n, r)| (n.clone(), json!(r)))
                    .collect();
                self.write(
                    "/trajectory",
                    *time,
                    &json!({
                        "episode": episode, "step": step, "time": time,
                        "observation": observation, "action": decision.action,
                        "next_observation": next, "terminated": terminated,
                        "rewards": reward_map,
                    }),
                )?;
                if let (Some(p), Some(gain)) = (prediction, information_gain) {
                    let error: Vec<f64> = next
                        .iter()
                        .zip(observation.iter())
                        .zip(&p.mean)
                        .map(|((n, o), m)| n - o - m)
                        .collect();
                    self.write(
                        "/uncertainty",
                        *time,
                        &json!({
                            "episode": episode, "step": step, "time": time,
                            "epistemic_std": p.epistemic_std, "aleatoric_std": p.aleatoric_std,
                            "predicted_delta": p.mean, "prediction_error": error,
                            "information_gain": gain,
                        }),
                    )?;
                }
                let strategy = self.strategy.clone();
                self.write(
                    "/plan",
                    *time,
                    &json!({
                        "episode": episode, "step": step, "time": time,
                        "strategy": if decision.iterations == 0 { "random" } else { &strategy },
                        "value": decision.value, "iterations": decision.iterations,
                        "candidates": decision.evaluated, "seconds": decision.seconds,
                        "eta": decision.eta,
                    }),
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
        self.write(
            "/model",
            time,
            &json!({
                "episode": m.episode, "time": time,
                "train_size": m.train_size, "holdout_size": m.holdout_size,
                "loss": m.fit_loss, "alpha": m.alpha, "coverage": m.coverage,
                "fit_seconds": m.fit_seconds,
            }),
        )?;
        let uncertainty: Vec<Value> = m
            .uncertainty
            .iter()
            .map(|(set, max, mean)| json!({"set": set, "max": max, "mean": mean}))
            .collect();
        let zero_shot: Vec<Value> = m
            .zero_shot
            .iter()
            .map(|(task, ret)| json!({"task": task, "return": ret}))
            .collect();
        self.write(
            "/metrics",
            time,
            &json!({
                "episode": m.episode, "time": time,
                "uncertainty": uncertainty, "zero_shot": zero_shot,
                "information_gain": m.information_gain, "plan_seconds": m.plan_seconds,
                "zero_shot_seconds": m.zero_shot_seconds, "violations": m.violations,
                "interventions": m.interventions,
            }),
        )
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
        let rows: Vec<&[f64]> = sums.chunks(map.x.len().max(1)).collect();
        let time = self.time;
        self.write(
            "/sigma_map",
            time,
            &json!({
                "episode": episode, "time": time, "x_name": map.x_name, "y_name": map.y_name,
                "x": map.x, "y": map.y, "sigma": rows,
            }),
        )
    }

    fn write_scene(&mut self, time: f64, bodies: &[Body]) -> Result<()> {
        if bodies.is_empty() {
            return Ok(());
        }
        let nanos = nanoseconds(time);
        let stamp = json!({"sec": nanos / 1_000_000_000, "nsec": nanos % 1_000_000_000});
        let rotation = |angle: f64| json!({"x": 0.0, "y": (0.5 * angle).sin(), "z": 0.0, "w": (0.5 * angle).cos()});
        let transforms: Vec<Value> = bodies
            .iter()
            .map(|b| {
                json!({
                    "timestamp": stamp, "parent_frame_id": "world", "child_frame_id": b.name,
                    "translation": {"x": b.position[0], "y": b.position[1], "z": b.position[2]},
                    "rotation": rotation(b.angle),
                })
            })
            .collect();
        self.write("/tf", time, &json!({ "transforms": transforms }))?;
        let entities: Vec<Value> = bodies
            .iter()
            .map(|b| {
                json!({
                    "timestamp": stamp, "frame_id": "world", "id": b.name,
                    "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false,
                    "metadata": [], "arrows": [], "spheres": [], "cylinders": [], "lines": [],
                    "triangles": [], "texts": [], "models": [],
                    "cubes": [{
                        "pose": {
                            "position": {"x": b.position[0], "y": b.position[1], "z": b.position[2]},
                            "orientation": rotation(b.angle),
                        },
                        "size": {"x": b.size[0], "y": b.size[1], "z": b.size[2]},
                        "color": {"r": 0.2, "g": 0.5, "b": 0.9, "a": 1.0},
                    }],
                })
            })
            .collect();
        self.write(
            "/scene",
            time,
            &json!({"deletions": [], "entities": entities}),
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
            "/results",
            time,
            &json!({"kind": kind, "time": time, "result": result}),
        )?;
        self.flush()
    }

    /// Writes `/run/end` (`completed` when `error` is `None`), the summary and index, and
    /// renames `NAME.part` to `NAME`; returns the final path.
    pub fn finish(mut self, error: Option<&Error>) -> Result<PathBuf> {
        let end = json!({
            "status": if error.is_none() { "completed" } else { "failed" },
            "episodes": self.episodes,
            "error": error.map(|e| e.to_string()),
        });
        let time = self.time;
        self.write("/run/end", time, &end)?;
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
