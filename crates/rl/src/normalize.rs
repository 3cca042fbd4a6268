//! Running observation statistics, for normalising a policy's inputs while it learns.
//!
//! PPO's inputs change scale as the policy reaches new states (a swinging pendulum's θ̇ goes
//! from ±1 to ±8), so the mean and variance are updated from every rollout batch. Batches are
//! merged with Chan et al.'s pairwise formula, in f64: a batch of any size adds its count,
//! mean and sum of squared deviations without a second pass over earlier data. Merging the
//! same batches in the same order gives the same bits; callers keep that order fixed (the
//! environments' index order), whatever the thread count.
//!
//! # Example
//! ```
//! use rfx_rl::normalize::RunningStats;
//!
//! let mut stats = RunningStats::new(1, 10.0)?;
//! stats.update(&[1.0, 3.0], 2)?; // two rows of one value
//! assert_eq!((stats.mean()[0], stats.variance()[0]), (2.0, 1.0));
//! let mut out = [0.0];
//! stats.normalize(&[4.0], &mut out)?;
//! assert!((out[0] - 2.0).abs() < 1e-6); // (4 − 2) / √(1 + ε)
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rfx_core::error::{Error, Result, check_all_finite, check_finite};

/// Added to the variance before dividing, so that a constant input maps to 0, not NaN.
const VARIANCE_FLOOR: f64 = 1e-8;

/// Per-dimension count, mean and sum of squared deviations of every row seen.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunningStats {
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
    clip: f64,
}

impl RunningStats {
    /// Statistics over `dim` values per row; normalised values are clipped to ±`clip`.
    pub fn new(dim: usize, clip: f64) -> Result<RunningStats> {
        if dim == 0 {
            return Err(Error::InvalidOption {
                name: "observation dimension".into(),
                value: "0".into(),
                expected: "at least 1".into(),
            });
        }
        if clip.is_nan() || clip <= 0.0 {
            return Err(Error::InvalidOption {
                name: "observation clip".into(),
                value: clip.to_string(),
                expected: "a positive number (infinity for no clipping)".into(),
            });
        }
        Ok(RunningStats {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
            clip,
        })
    }

    /// Values per row.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Rows seen.
    pub fn count(&self) -> f64 {
        self.count
    }

    /// The mean of every row seen (zeros before the first update).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The population variance of every row seen (zeros before the first update).
    pub fn variance(&self) -> Vec<f64> {
        if self.count == 0.0 {
            return vec![0.0; self.dim()];
        }
        self.m2.iter().map(|m| m / self.count).collect()
    }

    /// Adds `rows` rows of `dim` values (row-major).
    pub fn update(&mut self, batch: &[f64], rows: usize) -> Result<()> {
        let dim = self.dim();
        let expected = rows.checked_mul(dim).ok_or_else(|| Error::InvalidOption {
            name: "rows of the observation batch".into(),
            value: rows.to_string(),
            expected: "a batch whose size fits in memory".into(),
        })?;
        check_finite("observation batch (rows × dimension)", batch, expected)?;
        if rows == 0 {
            return Ok(());
        }
        let n = rows as f64;
        let total = self.count + n;
        for j in 0..dim {
            let column = batch.iter().skip(j).step_by(dim);
            let batch_mean = column.clone().sum::<f64>() / n;
            let batch_m2: f64 = column.map(|x| (x - batch_mean) * (x - batch_mean)).sum();
            let delta = batch_mean - self.mean[j];
            self.mean[j] += delta * n / total;
            self.m2[j] += batch_m2 + delta * delta * self.count * n / total;
        }
        self.count = total;
        Ok(())
    }

    /// Writes `(x − mean) / √(variance + 10⁻⁸)`, clipped to ±clip, for one or more rows.
    pub fn normalize(&self, x: &[f64], out: &mut [f64]) -> Result<()> {
        let dim = self.dim();
        if !x.len().is_multiple_of(dim) {
            return Err(Error::Dimension {
                what: "observations to normalise (a whole number of rows)",
                expected: x.len().div_ceil(dim) * dim,
                got: x.len(),
            });
        }
        if out.len() != x.len() {
            return Err(Error::Dimension {
                what: "normalised observations buffer",
                expected: x.len(),
                got: out.len(),
            });
        }
        check_all_finite("observations to normalise", x)?;
        let variance = self.variance();
        for (i, (o, v)) in out.iter_mut().zip(x).enumerate() {
            let j = i % dim;
            let z = (v - self.mean[j]) / (variance[j] + VARIANCE_FLOOR).sqrt();
            *o = z.clamp(-self.clip, self.clip);
        }
        Ok(())
    }

    /// The gradient with respect to the raw inputs `x` of a loss whose gradient with respect
    /// to `normalize(x)` is `grad_z`: `grad_z / √(variance + 10⁻⁸)`, and 0 where the clip
    /// holds the normalised value.
    pub fn backprop(&self, x: &[f64], grad_z: &[f64], grad_x: &mut [f64]) -> Result<()> {
        let dim = self.dim();
        if grad_z.len() != x.len() || grad_x.len() != x.len() || !x.len().is_multiple_of(dim) {
            return Err(Error::Dimension {
                what: "normaliser gradient buffers (rows × dimension)",
                expected: x.len(),
                got: grad_z.len().min(grad_x.len()),
            });
        }
        let variance = self.variance();
        for (i, ((g, gz), v)) in grad_x.iter_mut().zip(grad_z).zip(x).enumerate() {
            let j = i % dim;
            let inv = 1.0 / (variance[j] + VARIANCE_FLOOR).sqrt();
            let z = (v - self.mean[j]) * inv;
            *g = if z.abs() < self.clip { gz * inv } else { 0.0 };
        }
        Ok(())
    }
}
