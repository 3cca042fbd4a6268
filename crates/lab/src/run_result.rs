//! A finished exploration run: its settings, per-episode metrics, log and fitted model.

use std::path::PathBuf;

use rfx_core::Dataset;
use rfx_core::explore::{EpisodeMetrics, ExplorerConfig};
use rfx_core::model::AnyModel;

/// A finished run.
pub struct RunResult {
    /// The system's name.
    pub env: String,
    /// The configuration.
    pub config: ExplorerConfig,
    /// Per-episode metrics.
    pub episodes: Vec<EpisodeMetrics>,
    /// `(set, max, mean)` of `Σ_j σ_ep,j` on each evaluation set before any data, in raw
    /// units: the reference's episode 0 ([`rfx_core::explore::Explorer::before_any_data`]).
    pub before_any_data: Vec<(String, f64, f64)>,
    /// Wall-clock seconds of the whole run.
    pub seconds: f64,
    /// The run's MCAP log, when one was written.
    pub log: Option<PathBuf>,
    /// Seconds spent writing the log (serialising, compressing, flushing).
    pub log_seconds: f64,
    /// The model as fitted after the last episode.
    pub model: AnyModel,
    /// The transitions the model was trained on: every one the run collected but the
    /// calibration's held-out ones (for a run that stopped, with those of the episode it
    /// stopped in).
    pub data: Dataset,
}

impl std::fmt::Debug for RunResult {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunResult")
            .field("env", &self.env)
            .field("episodes", &self.episodes.len())
            .field("seconds", &self.seconds)
            .field("log", &self.log)
            .field("model", &self.model.kind())
            .finish_non_exhaustive()
    }
}
