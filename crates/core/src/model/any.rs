//! A fitted model of any built-in family, as one value: what [`ModelSpec::build`] returns,
//! what the explorer holds, and what is saved (its serde form is
//! `{"kind": "gp" | "sparse-gp" | "ensemble", "state": …}`).
//!
//! [`ModelSpec::build`]: crate::model::ModelSpec::build

use std::any::Any;

use super::{
    Ensemble, FitReport, GaussianProcess, MemberPredictions, Model, ModelKind, Prediction, Samples,
    SparseGaussianProcess,
};
use crate::error::{Error, Result};

/// A model of one of the built-in families. It implements [`Model`] by delegating every
/// method to the model it holds, so it predicts bit for bit as that model does.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", content = "state", rename_all = "kebab-case")]
pub enum AnyModel {
    /// An exact GP.
    Gp(GaussianProcess),
    /// A sparse (VFE) GP.
    SparseGp(SparseGaussianProcess),
    /// A probabilistic ensemble.
    Ensemble(Ensemble),
}

impl AnyModel {
    /// The model held, as a trait object of its concrete type (so it can be downcast).
    pub fn as_model(&self) -> &dyn Model {
        match self {
            AnyModel::Gp(m) => m,
            AnyModel::SparseGp(m) => m,
            AnyModel::Ensemble(m) => m,
        }
    }

    /// The model held, mutably.
    pub fn as_model_mut(&mut self) -> &mut dyn Model {
        match self {
            AnyModel::Gp(m) => m,
            AnyModel::SparseGp(m) => m,
            AnyModel::Ensemble(m) => m,
        }
    }

    /// The model held, boxed as its concrete type (so the box can be downcast).
    pub fn into_boxed(self) -> Box<dyn Model> {
        match self {
            AnyModel::Gp(m) => Box::new(m),
            AnyModel::SparseGp(m) => Box::new(m),
            AnyModel::Ensemble(m) => Box::new(m),
        }
    }

    /// The family.
    pub fn kind(&self) -> ModelKind {
        match self {
            AnyModel::Gp(_) => ModelKind::Gp,
            AnyModel::SparseGp(_) => ModelKind::SparseGp,
            AnyModel::Ensemble(_) => ModelKind::Ensemble,
        }
    }

    /// Predicts `inputs` (`rows × input_dim`) with the model as it stands before any data, in
    /// raw units: the ensemble's members as drawn from its seed behind identity normalisers
    /// ([`Ensemble::untrained`]); a GP's prior with its initial hyperparameters (mean 0,
    /// epistemic std `√initial_variance`, aleatoric std `√noise_variance` in every output).
    /// The reference's uncertainty curves start at this point.
    pub fn predict_before_any_data(
        &self,
        input_dim: usize,
        output_dim: usize,
        inputs: &[f64],
        out: &mut Prediction,
    ) -> Result<()> {
        if input_dim == 0 || !inputs.len().is_multiple_of(input_dim) {
            return Err(Error::invalid(
                "inputs before any data",
                format!("{} values", inputs.len()),
                format!("a non-empty multiple of input_dim = {input_dim}"),
            ));
        }
        let gp = match self {
            AnyModel::Ensemble(m) => {
                return m
                    .untrained(input_dim, output_dim)?
                    .predict_into(inputs, out);
            }
            AnyModel::Gp(m) => m.config(),
            AnyModel::SparseGp(m) => &m.config().gp,
        };
        crate::error::check_all_finite("inputs before any data", inputs)?;
        out.resize(inputs.len() / input_dim, output_dim);
        out.mean.fill(0.0);
        out.epistemic_std.fill(gp.initial_variance.sqrt());
        out.aleatoric_std.fill(gp.noise_variance.sqrt());
        Ok(())
    }

    /// A copy of a built-in model behind a `&dyn Model`; `None` for any other model.
    pub fn from_dyn(model: &dyn Model) -> Option<Self> {
        let any: &dyn Any = model;
        if let Some(m) = any.downcast_ref::<GaussianProcess>() {
            Some(AnyModel::Gp(m.clone()))
        } else if let Some(m) = any.downcast_ref::<SparseGaussianProcess>() {
            Some(AnyModel::SparseGp(m.clone()))
        } else {
            any.downcast_ref::<Ensemble>()
                .map(|m| AnyModel::Ensemble(m.clone()))
        }
    }
}

impl From<GaussianProcess> for AnyModel {
    fn from(model: GaussianProcess) -> Self {
        AnyModel::Gp(model)
    }
}

impl From<SparseGaussianProcess> for AnyModel {
    fn from(model: SparseGaussianProcess) -> Self {
        AnyModel::SparseGp(model)
    }
}

impl From<Ensemble> for AnyModel {
    fn from(model: Ensemble) -> Self {
        AnyModel::Ensemble(model)
    }
}

impl Model for AnyModel {
    fn name(&self) -> &'static str {
        self.as_model().name()
    }

    fn input_dim(&self) -> Option<usize> {
        self.as_model().input_dim()
    }

    fn output_dim(&self) -> Option<usize> {
        self.as_model().output_dim()
    }

    fn input_scaling(&self) -> Option<(&[f64], &[f64])> {
        self.as_model().input_scaling()
    }

    fn output_scale(&self) -> Option<&[f64]> {
        self.as_model().output_scale()
    }

    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport> {
        self.as_model_mut().fit(data)
    }

    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.as_model().predict_into(inputs, out)
    }

    fn predict_mean_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        self.as_model().predict_mean_into(inputs, out)
    }

    fn predict(&self, inputs: &[f64]) -> Result<Prediction> {
        self.as_model().predict(inputs)
    }

    fn mean_jacobian_into(&self, inputs: &[f64], out: &mut Vec<f64>) -> Result<()> {
        self.as_model().mean_jacobian_into(inputs, out)
    }

    fn members(&self) -> usize {
        self.as_model().members()
    }

    fn predict_members_into(&self, inputs: &[f64], out: &mut MemberPredictions) -> Result<()> {
        self.as_model().predict_members_into(inputs, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ModelSpec, Samples};

    fn data() -> (Vec<f64>, Vec<f64>) {
        let x: Vec<f64> = (0..40).map(|i| -1.0 + 2.0 * i as f64 / 39.0).collect();
        let y: Vec<f64> = x.iter().map(|x| (2.0 * x).sin()).collect();
        (x, y)
    }

    #[test]
    fn delegates_bit_for_bit_and_keeps_its_kind() {
        let (x, y) = data();
        let samples = Samples::new(&x, &y, 1, 1).unwrap();
        let queries = [0.3, -0.7, 2.0];
        for kind in ModelKind::ALL {
            let spec = ModelSpec {
                kind,
                ..ModelSpec::default()
            };
            let mut any = spec.build().unwrap();
            assert_eq!(any.kind(), kind);
            assert_eq!(any.name(), kind.name());
            let mut concrete = spec.build().unwrap().into_boxed();
            any.fit(samples).unwrap();
            concrete.fit(samples).unwrap();
            let (a, c) = (
                any.predict(&queries).unwrap(),
                concrete.predict(&queries).unwrap(),
            );
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.mean), bits(&c.mean));
            assert_eq!(bits(&a.epistemic_std), bits(&c.epistemic_std));
            let (mut ja, mut jc) = (Vec::new(), Vec::new());
            any.mean_jacobian_into(&queries, &mut ja).unwrap();
            concrete.mean_jacobian_into(&queries, &mut jc).unwrap();
            assert_eq!(bits(&ja), bits(&jc));
            assert_eq!(any.members(), concrete.members());
            let copy = AnyModel::from_dyn(any.as_model()).unwrap();
            assert_eq!(copy.kind(), kind);
            let json = serde_json::to_value(&any).unwrap();
            assert_eq!(json["kind"], kind.name());
            let back: AnyModel = serde_json::from_value(json).unwrap();
            assert_eq!(back.kind(), kind);
        }
    }
}
