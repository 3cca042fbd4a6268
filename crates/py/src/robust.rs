//! `robust`: the experiments of `rfx robust`, without the GIL.

use std::path::PathBuf;

use pyo3::prelude::*;
use rfx::robust::{Experiment, RobustConfig};
use rfx_core::robust::SearchMethod;

use crate::system::Raised;
use crate::{errors, settings};

/// The robustness settings: the defaults with `config` (JSON) merged over them.
#[pyfunction]
#[pyo3(signature = (config = "{}"))]
pub fn robust_config(config: &str) -> PyResult<String> {
    settings::to_json("robust config", &config_for(config)?)
}

fn config_for(config: &str) -> PyResult<RobustConfig> {
    let c: RobustConfig = settings::merged("config", &RobustConfig::default(), config)?;
    c.validate().map_err(errors::facade)?;
    Ok(c)
}

/// Runs `experiment` for every method and the seeds `first_seed … first_seed + seeds − 1`;
/// returns the report's Markdown, JSON and CSV. Progress lines go to stderr; Ctrl-C raises
/// `KeyboardInterrupt` before the next method's run or exploration step.
#[pyfunction]
#[pyo3(signature = (experiment, config = "{}", methods = vec!["ars".to_owned(), "cem".to_owned(), "ga".to_owned()], seeds = 3, first_seed = 0, log = None, progress = true))]
#[allow(clippy::too_many_arguments)] // mirrors the Python keyword arguments
pub fn robust_run(
    py: Python<'_>,
    experiment: &str,
    config: &str,
    methods: Vec<String>,
    seeds: u64,
    first_seed: u64,
    log: Option<PathBuf>,
    progress: bool,
) -> PyResult<(String, String, String)> {
    let experiment: Experiment = experiment.parse().map_err(errors::core)?;
    let config = config_for(config)?;
    let methods = methods
        .iter()
        .map(|m| m.parse::<SearchMethod>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(errors::core)?;
    let end = first_seed.checked_add(seeds).ok_or_else(|| {
        errors::config(
            "seeds",
            format!("first_seed {first_seed} + seeds {seeds} overflows"),
        )
    })?;
    let raised = Raised::default();
    let outcome = py.detach(|| {
        rfx::robust::run(
            experiment,
            &config,
            &methods,
            first_seed..end,
            log.as_deref(),
            |line| {
                if progress {
                    eprintln!("{line}");
                }
            },
            // Ctrl-C lands before the next search or exploration step; a run log open then
            // is finished with the interruption.
            || raised.check_signals(),
        )
    });
    if let Some(original) = raised.take() {
        return Err(original);
    }
    let report = outcome.map_err(errors::facade)?;
    Ok((report.markdown, report.json, report.csv))
}
