//! Sweeps (`rfx.sweep`): the grid and one point's run. The scheduling (a process pool, Ray)
//! is the Python driver's; each worker runs one point through [`sweep_run`].

use std::path::PathBuf;

use pyo3::prelude::*;
use rfx_lab::sweep::{Sweep, SweepDir};

use crate::errors;
use crate::settings::to_json;
use crate::system::Raised;

fn read(source: &str, spec_json: &str) -> PyResult<Sweep> {
    let value: serde_json::Value = serde_json::from_str(spec_json)
        .map_err(|e| errors::config(source, format!("not a sweep: {e}")))?;
    Sweep::from_value(source, value).map_err(errors::lab)
}

/// The sweep `spec_json` (its tables as JSON text) read and every point checked: its name
/// and the points as JSON text (`index`, `name`, `env`, `values`, `config`).
#[pyfunction]
pub fn sweep_points(source: String, spec_json: String) -> PyResult<(String, String)> {
    let sweep = read(&source, &spec_json)?;
    let points = sweep.points().map_err(errors::lab)?;
    let points: Vec<serde_json::Value> = points
        .iter()
        .map(|p| {
            serde_json::json!({
                "index": p.index,
                "name": p.name,
                "env": p.env.name(),
                "values": p.values,
                "config": p.config,
            })
        })
        .collect();
    Ok((sweep.name.clone(), to_json("sweep points", &points)?))
}

/// Runs point `index` of the sweep into `out` (skipped when it has finished), with the GIL
/// released and Ctrl-C checked after every event: the record as JSON text, and whether it
/// ran now.
#[pyfunction]
pub fn sweep_run(
    py: Python<'_>,
    source: String,
    spec_json: String,
    index: usize,
    out: PathBuf,
) -> PyResult<(String, bool)> {
    let sweep = read(&source, &spec_json)?;
    let points = sweep.points().map_err(errors::lab)?;
    let point = points.get(index).ok_or_else(|| {
        errors::config(
            "sweep point",
            format!(
                "{index}: expected an index below the grid's {}",
                points.len()
            ),
        )
    })?;
    let dir = SweepDir::create(out).map_err(errors::lab)?;
    let raised = Raised::default();
    let outcome = raised.detach(py, || {
        dir.run_point(&sweep, point, || raised.check_signals())
    })?;
    let (record, ran) = outcome.map_err(errors::lab)?;
    Ok((to_json("sweep record", &record)?, ran))
}

/// Each point's finished record as JSON text (`null` for the points not finished), checked
/// against the point's settings.
#[pyfunction]
pub fn sweep_records(source: String, spec_json: String, out: PathBuf) -> PyResult<String> {
    let sweep = read(&source, &spec_json)?;
    let points = sweep.points().map_err(errors::lab)?;
    let dir = SweepDir::create(out).map_err(errors::lab)?;
    let records = points
        .iter()
        .map(|p| dir.finished(p))
        .collect::<rfx_lab::Result<Vec<_>>>()
        .map_err(errors::lab)?;
    to_json("sweep records", &records)
}

/// Rewrites the merged table of every finished point under `out`; its path and how many
/// points it holds.
#[pyfunction]
pub fn sweep_table(source: String, spec_json: String, out: PathBuf) -> PyResult<(PathBuf, usize)> {
    let sweep = read(&source, &spec_json)?;
    let points = sweep.points().map_err(errors::lab)?;
    let dir = SweepDir::create(out).map_err(errors::lab)?;
    let finished = dir.records(&points).map_err(errors::lab)?.len();
    let path = dir.write_table(&sweep, &points).map_err(errors::lab)?;
    Ok((path, finished))
}
