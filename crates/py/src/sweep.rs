//! Sweeps (`rfx.sweep`): the grid, one point's run, and the merged table. The scheduling (a
//! process pool, Ray) is the Python driver's; each worker runs one point through
//! [`PySweep::run`].

use std::path::PathBuf;

use pyo3::prelude::*;
use rfx_lab::sweep::{Point, RunRecord, Sweep, SweepDir, check_record};

use crate::errors;
use crate::settings::to_json;
use crate::system::Raised;

/// A sweep read once and every point checked: what the driver and each worker hold.
#[pyclass(module = "rfx._rfx", name = "Sweep", frozen)]
pub struct PySweep {
    sweep: Sweep,
    points: Vec<Point>,
}

impl PySweep {
    fn point(&self, index: usize) -> PyResult<&Point> {
        self.points.get(index).ok_or_else(|| {
            errors::config(
                "sweep point",
                format!(
                    "{index}: expected an index below the grid's {}",
                    self.points.len()
                ),
            )
        })
    }
}

#[pymethods]
impl PySweep {
    /// The sweep `spec_json` (its tables as JSON text, read from `source`).
    #[new]
    fn new(source: String, spec_json: String) -> PyResult<Self> {
        let value: serde_json::Value = serde_json::from_str(&spec_json)
            .map_err(|e| errors::config(&source, format!("not a sweep: {e}")))?;
        let sweep = Sweep::from_value(&source, value).map_err(errors::lab)?;
        let points = sweep.points().map_err(errors::lab)?;
        Ok(PySweep { sweep, points })
    }

    /// The sweep's name.
    #[getter]
    fn name(&self) -> String {
        self.sweep.name.clone()
    }

    /// The points as JSON text (`index`, `name`, `env`, `values`, `config`), in grid order.
    fn points_json(&self) -> PyResult<String> {
        let points: Vec<serde_json::Value> = self
            .points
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
        to_json("sweep points", &points)
    }

    /// Runs point `index` into `out` (skipped when it has finished), with the GIL released
    /// and Ctrl-C checked after every event: the record as JSON text, and whether it ran now.
    fn run(&self, py: Python<'_>, index: usize, out: PathBuf) -> PyResult<(String, bool)> {
        let point = self.point(index)?;
        let dir = SweepDir::create(out).map_err(errors::lab)?;
        let raised = Raised::default();
        let outcome = raised.detach(py, || {
            dir.run_point(&self.sweep, point, || raised.check_signals())
        })?;
        let (record, ran) = outcome.map_err(errors::lab)?;
        Ok((to_json("sweep record", &record)?, ran))
    }

    /// The merged table under `out`, holding every point already finished there (each
    /// record checked against its point's settings).
    fn table(slf: Py<Self>, py: Python<'_>, out: PathBuf) -> PyResult<SweepTable> {
        let this = slf.get();
        let dir = SweepDir::create(out).map_err(errors::lab)?;
        let records = this
            .points
            .iter()
            .map(|p| dir.finished(p))
            .collect::<rfx_lab::Result<Vec<_>>>()
            .map_err(errors::lab)?;
        Ok(SweepTable {
            sweep: slf.clone_ref(py),
            dir,
            records,
        })
    }
}

/// The records a driver has collected, written as one table (`results.csv`) from memory:
/// a finished run adds its record, nothing is read back from disk.
#[pyclass(module = "rfx._rfx", name = "SweepTable")]
pub struct SweepTable {
    sweep: Py<PySweep>,
    dir: SweepDir,
    records: Vec<Option<RunRecord>>,
}

#[pymethods]
impl SweepTable {
    /// Each point's record as JSON text (`null` for the points not finished), in grid order.
    fn records_json(&self) -> PyResult<String> {
        to_json("sweep records", &self.records)
    }

    /// How many points have finished.
    #[getter]
    fn finished(&self) -> usize {
        self.records.iter().flatten().count()
    }

    /// Adds point `index`'s finished record (JSON text, as [`PySweep::run`] returns it).
    fn add(&mut self, index: usize, record_json: &str) -> PyResult<()> {
        let sweep = self.sweep.get();
        let point = sweep.point(index)?;
        let what = format!("point `{}`'s record", point.name);
        let record: RunRecord = serde_json::from_str(record_json)
            .map_err(|e| errors::config(&what, format!("not a finished run's metrics: {e}")))?;
        check_record(&what, point, &record).map_err(errors::lab)?;
        if let Some(slot) = self.records.get_mut(index) {
            *slot = Some(record);
        }
        Ok(())
    }

    /// Rewrites `results.csv` from the records held; its path.
    fn write(&self) -> PyResult<PathBuf> {
        let records: Vec<&RunRecord> = self.records.iter().flatten().collect();
        self.dir
            .write_records(&self.sweep.get().sweep, &records)
            .map_err(errors::lab)
    }
}
