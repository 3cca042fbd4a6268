//! Model families by name ([`ModelKind`]) and what to build ([`ModelSpec`]): the family with
//! the settings of each.

use super::{
    AnyModel, Ensemble, EnsembleConfig, GaussianProcess, GpConfig, SparseGaussianProcess,
    SparseGpConfig,
};
use crate::error::Result;
use crate::memory::Footprint;
use crate::seed::derive;

crate::name_enum! {
    /// The model family, by name.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum ModelKind as "model" {
        /// Exact GP.
        Gp => "gp",
        /// Sparse (VFE) GP.
        SparseGp => "sparse-gp",
        /// Probabilistic ensemble.
        Ensemble => "ensemble",
    }
}

/// Which model to build, with the settings of each family.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ModelSpec {
    /// The family used.
    pub kind: ModelKind,
    /// Exact GP settings.
    pub gp: GpConfig,
    /// Sparse GP settings.
    pub sparse_gp: SparseGpConfig,
    /// Ensemble settings.
    pub ensemble: EnsembleConfig,
}

impl Default for ModelSpec {
    fn default() -> Self {
        ModelSpec {
            kind: ModelKind::Ensemble,
            gp: GpConfig::default(),
            sparse_gp: SparseGpConfig::default(),
            ensemble: EnsembleConfig::default(),
        }
    }
}

impl ModelSpec {
    /// Checks the settings of the family used (`kind`); an error names them from here
    /// (`ensemble.learning_rate`).
    pub fn validate(&self) -> Result<()> {
        match self.kind {
            ModelKind::Gp => self.gp.validate().map_err(|e| e.within("gp")),
            ModelKind::SparseGp => self.sparse_gp.validate().map_err(|e| e.within("sparse_gp")),
            ModelKind::Ensemble => self.ensemble.validate().map_err(|e| e.within("ensemble")),
        }
    }

    /// A lower bound of the memory the configured family holds fitted on `rows` rows of
    /// `din` inputs and `dout` outputs (see each family's `footprint`).
    pub fn footprint(&self, rows: usize, din: usize, dout: usize) -> Footprint {
        match self.kind {
            ModelKind::Gp => self.gp.footprint(rows, din, dout),
            ModelKind::SparseGp => self.sparse_gp.footprint(rows, din, dout),
            ModelKind::Ensemble => self.ensemble.footprint(rows, din, dout),
        }
    }

    /// Members a prediction reports per row (PETS rolls out each): the ensemble's, else 1.
    pub fn members(&self) -> usize {
        match self.kind {
            ModelKind::Ensemble => self.ensemble.members,
            ModelKind::Gp | ModelKind::SparseGp => 1,
        }
    }

    /// The settings of the model of a run with seed `run_seed`: each family's own seed
    /// mixed with the run's, so that runs of different seeds start from different weights
    /// (and draw different optimisation subsets and batches), while the same pair of seeds
    /// gives the same model.
    pub fn for_run(&self, run_seed: u64) -> ModelSpec {
        let mut spec = self.clone();
        spec.ensemble.seed = derive(run_seed, spec.ensemble.seed);
        spec.gp.seed = derive(run_seed, spec.gp.seed);
        spec.sparse_gp.gp.seed = derive(run_seed, spec.sparse_gp.gp.seed);
        spec
    }

    /// Builds the model (validating its settings), unfitted.
    pub fn build(&self) -> Result<AnyModel> {
        Ok(match self.kind {
            ModelKind::Gp => AnyModel::Gp(GaussianProcess::new(self.gp.clone())?),
            ModelKind::SparseGp => {
                AnyModel::SparseGp(SparseGaussianProcess::new(self.sparse_gp.clone())?)
            }
            ModelKind::Ensemble => AnyModel::Ensemble(Ensemble::new(self.ensemble.clone())?),
        })
    }
}
