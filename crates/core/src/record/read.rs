//! Reading run logs back: strict for finished files, lenient for crashed ones.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde_json::Value;

use super::message::{self, ModelFit};
use super::schema::SCHEMA_VERSION;
use super::{log_error, part_path};
use crate::error::{LogProblem, Result};
use crate::explore::{EpisodeMetrics, ExplorerConfig};

/// Per-channel statistics of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelStats {
    /// The topic.
    pub topic: String,
    /// The schema's name.
    pub schema: String,
    /// Messages read.
    pub messages: usize,
    /// Log time of the first and the last message (simulated seconds).
    pub first_time: f64,
    /// See `first_time`.
    pub last_time: f64,
}

/// How a run ended, from its `/run/end` message.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEnd {
    /// Every episode ran.
    Completed,
    /// The run stopped with this error.
    Failed(String),
}

/// A run log read into memory; see the [module documentation](super).
#[derive(Debug, Clone)]
pub struct RunLog {
    /// The file read.
    pub path: PathBuf,
    /// The `/run/config` message: schema version, rfx version, seed, system, model, tasks and
    /// the full configuration under `"config"`.
    pub header: Value,
    /// Every complete episode's metrics, as the explorer returned them.
    pub episodes: Vec<EpisodeMetrics>,
    /// Per-channel statistics, in topic order.
    pub channels: Vec<ChannelStats>,
    /// `None` when the file has no `/run/end` (the writer did not finish).
    pub end: Option<RunEnd>,
    /// Why reading stopped before the end of the file (recovery only).
    pub truncated: Option<String>,
    messages: BTreeMap<String, Vec<(f64, Value)>>,
}

impl RunLog {
    /// Reads a finished log. A file that ends early is [`LogProblem::Truncated`] (read it
    /// with [`RunLog::recover`]); damaged records are [`LogProblem::Corrupt`].
    pub fn open(path: &Path) -> Result<Self> {
        Self::read(path, false)
    }

    /// Reads every complete chunk of a log, finished or not: a crashed run's `NAME.part`, or
    /// `NAME` when only `NAME.part` exists. Episodes whose messages were all flushed come
    /// back; [`RunLog::truncated`] says where reading stopped.
    pub fn recover(path: &Path) -> Result<Self> {
        let part = part_path(path);
        if !path.exists() && part.exists() {
            return Self::read(&part, true);
        }
        Self::read(path, true)
    }

    fn read(path: &Path, recover: bool) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| log_error(path, LogProblem::Read, e))?;
        if bytes.len() < mcap::MAGIC.len() || !bytes.starts_with(mcap::MAGIC) {
            return Err(log_error(
                path,
                LogProblem::NotMcap,
                "the file does not start with the MCAP magic bytes",
            ));
        }
        let finished = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
        if !finished && !recover {
            return Err(log_error(
                path,
                LogProblem::Truncated,
                "no footer: the writer did not finish (crashed or still running); \
                 use recovery (`rfx inspect --recover`) to read its complete episodes",
            ));
        }
        let options = mcap::read::Options::IgnoreEndMagic | mcap::read::Options::ValidateChunkCrcs;
        let stream = mcap::MessageStream::new_with_options(&bytes, options)
            .map_err(|e| log_error(path, LogProblem::Corrupt, e))?;
        let mut messages: BTreeMap<String, Vec<(f64, Value)>> = BTreeMap::new();
        let mut schemas: BTreeMap<String, String> = BTreeMap::new();
        let mut truncated = None;
        for item in stream {
            let message = match item {
                Ok(m) => m,
                Err(e) if recover => {
                    truncated = Some(e.to_string());
                    break;
                }
                Err(e) => {
                    let problem = if finished {
                        LogProblem::Corrupt
                    } else {
                        LogProblem::Truncated
                    };
                    return Err(log_error(path, problem, e));
                }
            };
            let topic = message.channel.topic.clone();
            if let Some(v) = message.channel.metadata.get("rfx_schema_version") {
                check_version(path, v.parse::<u64>().ok())?;
            }
            let value: Value = serde_json::from_slice(&message.data).map_err(|e| {
                log_error(
                    path,
                    LogProblem::Corrupt,
                    format!("message {} on {topic} is not JSON: {e}", message.sequence),
                )
            })?;
            schemas.entry(topic.clone()).or_insert_with(|| {
                message
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default()
            });
            messages
                .entry(topic)
                .or_default()
                .push((message.log_time as f64 * 1e-9, value));
        }
        let header = messages
            .get("/run/config")
            .and_then(|m| m.first())
            .map(|(_, v)| v.clone())
            .ok_or_else(|| {
                log_error(
                    path,
                    LogProblem::Corrupt,
                    "no /run/config message: not an rfx run log",
                )
            })?;
        check_version(path, header["schema_version"].as_u64())?;
        let episodes = episodes(path, &messages)?;
        let end = messages
            .get("/run/end")
            .and_then(|m| m.last())
            .map(|(_, v)| match v["status"].as_str() {
                Some("completed") => RunEnd::Completed,
                _ => RunEnd::Failed(v["error"].as_str().unwrap_or("unknown").to_string()),
            });
        let channels = messages
            .iter()
            .map(|(topic, m)| ChannelStats {
                topic: topic.clone(),
                schema: schemas.get(topic).cloned().unwrap_or_default(),
                messages: m.len(),
                first_time: m.first().map_or(0.0, |x| x.0),
                last_time: m.last().map_or(0.0, |x| x.0),
            })
            .collect();
        Ok(RunLog {
            path: path.to_path_buf(),
            header,
            episodes,
            channels,
            end,
            truncated,
            messages,
        })
    }

    /// The messages of `topic` with their log times (simulated seconds), in file order.
    pub fn messages(&self, topic: &str) -> &[(f64, Value)] {
        self.messages.get(topic).map_or(&[], |m| m.as_slice())
    }

    /// How many messages `topic` has.
    pub fn count(&self, topic: &str) -> usize {
        self.messages(topic).len()
    }

    /// The explorer configuration the run used.
    pub fn config(&self) -> Result<ExplorerConfig> {
        serde_json::from_value(self.header["config"].clone())
            .map_err(|e| log_error(&self.path, LogProblem::Corrupt, format!("/run/config: {e}")))
    }

    /// The system's name, from `/run/config`.
    pub fn system(&self) -> &str {
        self.header["system"]["name"].as_str().unwrap_or("")
    }
}

fn check_version(path: &Path, version: Option<u64>) -> Result<()> {
    match version {
        Some(v) if v <= u64::from(SCHEMA_VERSION) => Ok(()),
        Some(v) => Err(log_error(
            path,
            LogProblem::NewerSchema,
            format!(
                "written with log schema version {v}; this rfx reads up to {SCHEMA_VERSION}: \
                 upgrade rfx"
            ),
        )),
        None => Err(log_error(
            path,
            LogProblem::Corrupt,
            "no log schema version",
        )),
    }
}

/// The message `value` of `topic` as its type.
fn typed<M: DeserializeOwned>(path: &Path, topic: &str, value: &Value) -> Result<M> {
    M::deserialize(value).map_err(|e| log_error(path, LogProblem::Corrupt, format!("{topic}: {e}")))
}

/// Joins `/model` and `/metrics` by episode (both are flushed together).
fn episodes(
    path: &Path,
    messages: &BTreeMap<String, Vec<(f64, Value)>>,
) -> Result<Vec<EpisodeMetrics>> {
    let empty = Vec::new();
    let models = messages.get("/model").unwrap_or(&empty);
    let metrics = messages.get("/metrics").unwrap_or(&empty);
    models
        .iter()
        .zip(metrics)
        .map(|((_, fit), (_, m))| {
            let fit: ModelFit = typed(path, "/model", fit)?;
            let m: message::EpisodeMetrics = typed(path, "/metrics", m)?;
            if fit.episode != m.episode {
                return Err(log_error(
                    path,
                    LogProblem::Corrupt,
                    "/model and /metrics disagree on the episode order",
                ));
            }
            Ok(m.join(fit))
        })
        .collect()
}
