//! Observation noise: `o = s + β·ε`, `ε ~ N(0, diag(σ²))`.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{Error, Result, non_negative};

/// Additive Gaussian noise on observations, with a per-dimension standard deviation `std`
/// and a global scale `scale` (the β of the robustness literature).
///
/// The noise is drawn from a stream derived from the reset seed, so an episode's noise is
/// reproducible and independent of the start-state draw.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObservationNoise {
    /// σ per observation dimension (all ≥ 0).
    pub std: Vec<f64>,
    /// β, multiplying every σ (≥ 0; 0 turns the noise off).
    pub scale: f64,
}

impl ObservationNoise {
    /// Noise with standard deviation `scale · std[i]` on dimension `i`.
    pub fn new(std: Vec<f64>, scale: f64) -> Self {
        ObservationNoise { std, scale }
    }

    pub(crate) fn validate(&self, observation_dim: usize) -> Result<()> {
        if self.std.len() != observation_dim {
            return Err(Error::invalid(
                "observation noise std",
                format!("{} values", self.std.len()),
                format!("{observation_dim} values, one per observation dimension"),
            ));
        }
        for (i, s) in self.std.iter().enumerate() {
            non_negative(&format!("observation noise std[{i}]"), *s)?;
        }
        non_negative("observation noise scale", self.scale)
    }
}

/// The noise generator of one episode.
pub(crate) struct NoiseSource {
    spec: Option<ObservationNoise>,
    rng: StdRng,
}

impl NoiseSource {
    pub fn new(spec: Option<ObservationNoise>) -> Self {
        NoiseSource {
            spec,
            rng: StdRng::seed_from_u64(0),
        }
    }

    pub fn reseed(&mut self, seed: u64) {
        self.rng = StdRng::seed_from_u64(rfx_core::seed::derive(
            seed,
            rfx_core::seed::stream::OBSERVATION_NOISE,
        ));
    }

    /// Adds noise to `observation` in place.
    pub fn apply(&mut self, observation: &mut [f64]) {
        if let Some(spec) = &self.spec {
            if spec.scale == 0.0 {
                return;
            }
            for (o, s) in observation.iter_mut().zip(&spec.std) {
                let e: f64 = StandardNormal.sample(&mut self.rng);
                *o += spec.scale * s * e;
            }
        }
    }
}
