//! Transitions collected on a system, and the normalisation models learn in.
//!
//! Models learn the change of observation `Δs = s' − s` from the input `z = (s, a)`; both are
//! stored row-major in contiguous buffers so that fitting and batched prediction read them
//! without copying.

use std::ops::Range;

use crate::error::{Error, Result, check_finite};

/// All transitions collected so far, grouped by episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Dataset {
    observation_dim: usize,
    action_dim: usize,
    /// `n × (observation_dim + action_dim)`: observation then action.
    inputs: Vec<f64>,
    /// `n × observation_dim`: next observation minus observation.
    targets: Vec<f64>,
    /// Row ranges of each episode, in order.
    episodes: Vec<Range<usize>>,
}

impl Dataset {
    /// An empty dataset for a system with these dimensions (both at least 1).
    pub fn new(observation_dim: usize, action_dim: usize) -> Result<Self> {
        if observation_dim == 0 || action_dim == 0 {
            return Err(Error::invalid(
                "dataset dimensions",
                format!("observation_dim {observation_dim}, action_dim {action_dim}"),
                "both at least 1",
            ));
        }
        Ok(Dataset {
            observation_dim,
            action_dim,
            inputs: Vec::new(),
            targets: Vec::new(),
            episodes: Vec::new(),
        })
    }

    /// Length of an observation.
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// Length of an action.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Length of a model input `(s, a)`.
    pub fn input_dim(&self) -> usize {
        self.observation_dim + self.action_dim
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.targets.len() / self.observation_dim
    }

    /// `true` when no transition has been added.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// Inputs `(s, a)`, row-major `len() × input_dim()`.
    pub fn inputs(&self) -> &[f64] {
        &self.inputs
    }

    /// Targets `s' − s`, row-major `len() × observation_dim()`.
    pub fn targets(&self) -> &[f64] {
        &self.targets
    }

    /// Row ranges of the episodes, in the order they were started.
    pub fn episodes(&self) -> &[Range<usize>] {
        &self.episodes
    }

    /// Starts a new episode: the following transitions belong to it.
    pub fn start_episode(&mut self) {
        let n = self.len();
        self.episodes.push(n..n);
    }

    /// Appends one transition to the current episode (starting one if there is none).
    /// Every value must be finite and every slice of the right length; on error nothing is
    /// added.
    pub fn push(&mut self, observation: &[f64], action: &[f64], next: &[f64]) -> Result<()> {
        check_finite("dataset observation", observation, self.observation_dim)?;
        check_finite("dataset action", action, self.action_dim)?;
        check_finite("dataset next observation", next, self.observation_dim)?;
        if self.episodes.is_empty() {
            self.start_episode();
        }
        self.inputs.extend_from_slice(observation);
        self.inputs.extend_from_slice(action);
        self.targets
            .extend(next.iter().zip(observation).map(|(n, o)| n - o));
        let n = self.len();
        if let Some(last) = self.episodes.last_mut() {
            last.end = n;
        }
        Ok(())
    }
}

/// Per-column affine normalisation `(x − mean) / scale`, fitted on a row-major matrix.
///
/// Columns with (near) zero spread get scale 1, so that constant inputs, such as an action
/// that never varied, stay finite instead of dividing by zero.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Standardizer {
    mean: Vec<f64>,
    scale: Vec<f64>,
}

impl Standardizer {
    /// Spreads below this are treated as zero.
    pub const MIN_SCALE: f64 = 1e-8;

    /// Fits the mean and standard deviation of each of the `dim` columns of `rows`.
    pub fn fit(rows: &[f64], dim: usize) -> Result<Self> {
        if dim == 0 || rows.is_empty() || !rows.len().is_multiple_of(dim) {
            return Err(Error::invalid(
                "standardizer data",
                format!("{} values for dimension {dim}", rows.len()),
                "a non-empty multiple of the dimension",
            ));
        }
        let n = (rows.len() / dim) as f64;
        let mut mean = vec![0.0; dim];
        for row in rows.chunks_exact(dim) {
            for (m, x) in mean.iter_mut().zip(row) {
                *m += x / n;
            }
        }
        let mut var = vec![0.0; dim];
        for row in rows.chunks_exact(dim) {
            for ((v, x), m) in var.iter_mut().zip(row).zip(&mean) {
                *v += (x - m) * (x - m) / n;
            }
        }
        let scale = var
            .iter()
            .map(|v| {
                let s = v.sqrt();
                if s.is_finite() && s > Self::MIN_SCALE {
                    s
                } else {
                    1.0
                }
            })
            .collect();
        Ok(Standardizer { mean, scale })
    }

    /// The identity normalisation of `dim` columns.
    pub fn identity(dim: usize) -> Self {
        Standardizer {
            mean: vec![0.0; dim],
            scale: vec![1.0; dim],
        }
    }

    /// Number of columns.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Column means.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Column scales (standard deviations, 1 where the column was constant).
    pub fn scale(&self) -> &[f64] {
        &self.scale
    }

    /// Normalises `rows` in place.
    pub fn transform(&self, rows: &mut [f64]) -> Result<()> {
        self.check(rows)?;
        for row in rows.chunks_exact_mut(self.dim()) {
            for ((x, m), s) in row.iter_mut().zip(&self.mean).zip(&self.scale) {
                *x = (*x - m) / s;
            }
        }
        Ok(())
    }

    /// Undoes [`Standardizer::transform`] in place.
    pub fn inverse(&self, rows: &mut [f64]) -> Result<()> {
        self.check(rows)?;
        for row in rows.chunks_exact_mut(self.dim()) {
            for ((x, m), s) in row.iter_mut().zip(&self.mean).zip(&self.scale) {
                *x = *x * s + m;
            }
        }
        Ok(())
    }

    /// Converts standard deviations of normalised values back to the original units in place
    /// (multiplies by the column scales; the means do not shift a spread).
    pub fn scale_stds(&self, rows: &mut [f64]) -> Result<()> {
        self.check(rows)?;
        for row in rows.chunks_exact_mut(self.dim()) {
            for (x, s) in row.iter_mut().zip(&self.scale) {
                *x *= s;
            }
        }
        Ok(())
    }

    fn check(&self, rows: &[f64]) -> Result<()> {
        if self.dim() == 0 || !rows.len().is_multiple_of(self.dim()) {
            return Err(Error::invalid(
                "standardizer rows",
                format!("{} values", rows.len()),
                format!("a multiple of the dimension {}", self.dim()),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_stores_inputs_and_deltas_by_episode() {
        let mut d = Dataset::new(2, 1).unwrap();
        d.push(&[1.0, 2.0], &[0.5], &[1.5, 1.0]).unwrap();
        d.start_episode();
        d.push(&[0.0, 0.0], &[-1.0], &[0.1, 0.2]).unwrap();
        d.push(&[0.1, 0.2], &[1.0], &[0.3, 0.0]).unwrap();
        assert_eq!(d.len(), 3);
        assert_eq!(d.inputs()[..3], [1.0, 2.0, 0.5]);
        assert_eq!(d.targets()[..2], [0.5, -1.0]);
        assert_eq!(d.episodes(), &[0..1, 1..3]);
    }

    #[test]
    fn bad_transitions_are_rejected_and_leave_the_data_unchanged() {
        let mut d = Dataset::new(2, 1).unwrap();
        d.push(&[1.0, 2.0], &[0.5], &[1.5, 1.0]).unwrap();
        let before = d.clone();
        assert!(matches!(
            d.push(&[1.0], &[0.5], &[1.5, 1.0]),
            Err(Error::Dimension {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert!(matches!(
            d.push(&[1.0, 2.0], &[f64::NAN], &[1.5, 1.0]),
            Err(Error::NonFinite { .. })
        ));
        assert!(d.push(&[1.0, 2.0], &[0.0], &[f64::INFINITY, 1.0]).is_err());
        assert_eq!(d, before);
        assert!(Dataset::new(0, 1).is_err());
    }

    #[test]
    fn standardizer_round_trips_and_survives_constant_columns() {
        let rows = [1.0, 5.0, 3.0, 5.0, 5.0, 5.0];
        let s = Standardizer::fit(&rows, 2).unwrap();
        assert_eq!(s.mean(), &[3.0, 5.0]);
        assert_eq!(s.scale()[1], 1.0);
        let mut x = rows;
        s.transform(&mut x).unwrap();
        assert!(x.iter().all(|v| v.is_finite()));
        let column: Vec<f64> = x.iter().step_by(2).copied().collect();
        let var: f64 = column.iter().map(|v| v * v).sum::<f64>() / 3.0;
        assert!((var - 1.0).abs() < 1e-12);
        s.inverse(&mut x).unwrap();
        for (a, b) in x.iter().zip(&rows) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(Standardizer::fit(&[], 2).is_err());
        assert!(Standardizer::fit(&[1.0, 2.0, 3.0], 2).is_err());
        assert!(s.clone().transform(&mut [1.0, 2.0, 3.0]).is_err());
    }
}
