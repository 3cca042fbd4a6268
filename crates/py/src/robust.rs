//! `robust`: the experiments of `rfx robust`, without the GIL.

use std::path::PathBuf;

use pyo3::prelude::*;
use rfx_lab::robust::{Experiment, RobustConfig};
use rfx_rl::robust::SearchMethod;

use crate::system::Raised;
use crate::{conv, errors, settings};

/// Settings layers as Python passes them: `(source, format, text)`.
type Layers = Vec<(String, String, String)>;

/// The robustness settings: the defaults with `layers` merged over them.
#[pyfunction]
#[pyo3(signature = (layers = Vec::new()))]
pub fn robust_config(layers: Layers) -> PyResult<String> {
    settings::to_json("robust config", &config_for(layers)?)
}

fn config_for(layers: Layers) -> PyResult<RobustConfig> {
    rfx_lab::robust::configure(settings::layers(layers)?).map_err(errors::lab)
}

/// Runs `experiment` for every method and the seeds `first_seed … first_seed + seeds − 1`;
/// returns the report's Markdown, JSON and CSV. Progress lines go to stderr; Ctrl-C raises
/// `KeyboardInterrupt` before the next method's run or exploration step.
#[pyfunction]
#[pyo3(signature = (experiment, layers = Vec::new(), methods = vec!["ars".to_owned(), "cem".to_owned(), "ga".to_owned()], seeds = 3, first_seed = 0, log = None, progress = true))]
#[allow(clippy::too_many_arguments)] // mirrors the Python keyword arguments
pub fn robust_run(
    py: Python<'_>,
    experiment: &str,
    layers: Layers,
    methods: Vec<String>,
    seeds: u64,
    first_seed: u64,
    log: Option<PathBuf>,
    progress: bool,
) -> PyResult<(String, String, String)> {
    let experiment: Experiment = experiment.parse().map_err(errors::core)?;
    let config = config_for(layers)?;
    let methods = methods
        .iter()
        .map(|m| m.parse::<SearchMethod>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(errors::core)?;
    let seeds = conv::seed_range(first_seed, seeds)?;
    let raised = Raised::default();
    let outcome = raised.detach(py, || {
        rfx_lab::robust::run(
            experiment,
            &config,
            &methods,
            seeds,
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
    })?;
    let report = outcome.map_err(errors::lab)?;
    let json = report.json().map_err(errors::lab)?;
    let csv = report.csv().map_err(errors::lab)?;
    Ok((report.markdown(), json, csv))
}
