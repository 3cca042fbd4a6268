//! The three model families as one Python class, `rfx._rfx.Model`; `rfx.models` gives each
//! family its own class.

use pyo3::prelude::*;
use rfx_core::Prediction;
use rfx_core::model::{
    AnyModel, CalibrationConfig, Ensemble, EnsembleConfig, GaussianProcess, GpConfig, ModelKind,
    Samples, SparseGaussianProcess, SparseGpConfig,
};

use crate::{conv, errors, settings};

/// A model of one family with its settings; fitted, queried and calibrated on numpy arrays.
#[pyclass(module = "rfx._rfx", name = "Model")]
pub struct Model {
    pub(crate) inner: AnyModel,
}

#[pymethods]
impl Model {
    /// `kind` is `gp`, `sparse-gp` or `ensemble`; `config` a JSON object merged over the
    /// family's default settings.
    #[new]
    #[pyo3(signature = (kind, config = "{}"))]
    fn new(kind: &str, config: &str) -> PyResult<Self> {
        let kind: ModelKind = kind.parse().map_err(errors::core)?;
        let inner = match kind {
            ModelKind::Gp => AnyModel::Gp(
                GaussianProcess::new(settings::merged("gp", &GpConfig::default(), config)?)
                    .map_err(errors::core)?,
            ),
            ModelKind::SparseGp => AnyModel::SparseGp(
                SparseGaussianProcess::new(settings::merged(
                    "sparse-gp",
                    &SparseGpConfig::default(),
                    config,
                )?)
                .map_err(errors::core)?,
            ),
            ModelKind::Ensemble => AnyModel::Ensemble(
                Ensemble::new(settings::merged(
                    "ensemble",
                    &EnsembleConfig::default(),
                    config,
                )?)
                .map_err(errors::core)?,
            ),
        };
        Ok(Model { inner })
    }

    /// The family's name.
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.as_model().name()
    }

    /// Input and output widths once fitted.
    #[getter]
    fn dims(&self) -> Option<(usize, usize)> {
        let m = self.inner.as_model();
        m.input_dim().zip(m.output_dim())
    }

    /// Fits on `x` (`n × d_in`) and `y` (`n × d_out`) without holding the GIL; returns the
    /// fit report as JSON.
    fn fit(
        &mut self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
    ) -> PyResult<String> {
        let xs = conv::matrix(x, "X", None)?;
        let ys = conv::matrix(y, "Y", None)?;
        if xs.rows != ys.rows {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "Y: expected {} rows (one per row of X), got {}",
                xs.rows, ys.rows
            )));
        }
        let (xv, yv) = (xs.values()?, ys.values()?);
        let (d_in, d_out) = (xs.cols, ys.cols);
        let model = self.inner.as_model_mut();
        let report = py
            .detach(|| {
                let samples = Samples::new(xv, yv, d_in, d_out)?;
                model.fit(samples)
            })
            .map_err(errors::core)?;
        settings::to_json("fit report", &report)
    }

    /// `(mean, epistemic_std, aleatoric_std)` at `x`, each `n × d_out`.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let p = self.predict_native(py, x)?;
        let (rows, d) = (p.rows(), p.dim());
        Ok((
            conv::to_array(py, p.mean, rows, d)?,
            conv::to_array(py, p.epistemic_std, rows, d)?,
            conv::to_array(py, p.aleatoric_std, rows, d)?,
        ))
    }

    /// Calibrates the epistemic std on held-out `(x, y)` (see `rfx_core::model::calibrate`);
    /// `config` is a JSON object over the default calibration settings. With
    /// `epistemic_only`, as the explorer does, the aleatoric std is left out of the
    /// predictive. Returns the calibration as JSON.
    #[pyo3(signature = (x, y, config = "{}", epistemic_only = true))]
    fn calibrate(
        &self,
        py: Python<'_>,
        x: &Bound<'_, PyAny>,
        y: &Bound<'_, PyAny>,
        config: &str,
        epistemic_only: bool,
    ) -> PyResult<String> {
        let config: CalibrationConfig =
            settings::merged("calibration", &CalibrationConfig::default(), config)?;
        let mut p = self.predict_native(py, x)?;
        let ys = conv::matrix(y, "Y", Some(p.dim()))?;
        if ys.rows != p.rows() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "Y: expected {} rows (one per row of X), got {}",
                p.rows(),
                ys.rows
            )));
        }
        if epistemic_only {
            p.aleatoric_std.fill(0.0);
        }
        let targets = ys.values()?;
        let cal = py
            .detach(|| rfx_core::model::calibrate::calibrate(&p, targets, &config))
            .map_err(errors::core)?;
        settings::to_json("calibration", &cal)
    }

    /// The settings as JSON.
    fn config_json(&self) -> PyResult<String> {
        match &self.inner {
            AnyModel::Gp(m) => settings::to_json("gp", m.config()),
            AnyModel::SparseGp(m) => settings::to_json("sparse-gp", m.config()),
            AnyModel::Ensemble(m) => settings::to_json("ensemble", m.config()),
        }
    }

    /// The full state (settings, fitted parameters) as JSON: what pickling stores.
    fn state_json(&self) -> PyResult<String> {
        settings::to_json("model state", &self.inner)
    }

    /// A model from [`Model::state_json`]'s output.
    #[staticmethod]
    fn from_state_json(state: &str) -> PyResult<Self> {
        let inner: AnyModel =
            serde_json::from_str(state).map_err(|e| errors::config("model state", e))?;
        Ok(Model { inner })
    }
}

impl Model {
    fn predict_native(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<Prediction> {
        let model = self.inner.as_model();
        let width = model.input_dim().ok_or_else(|| {
            errors::core(rfx_core::Error::NotFitted {
                model: model.name(),
            })
        })?;
        let xs = conv::matrix(x, "X", Some(width))?;
        let xv = xs.values()?;
        py.detach(|| model.predict(xv)).map_err(errors::core)
    }
}
