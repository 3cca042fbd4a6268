//! The chunked batch prediction the exact and sparse GPs share: shape checks, fixed chunks of
//! rows predicted in parallel, normalisation of inputs and outputs, and the finiteness check.
//! Each model supplies the per-chunk arithmetic in normalised units.

use rayon::prelude::*;

use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::model::{Prediction, batch_rows};

/// Rows predicted together: the unit of parallel work, fixed so that results do not depend on
/// the number of threads.
pub(crate) const CHUNK: usize = 256;

/// What a fitted GP contributes to [`predict_chunked`].
pub(super) struct Normalised<'a> {
    /// Length of an input row.
    pub input_dim: usize,
    /// Number of outputs.
    pub output_dim: usize,
    /// The input normalisation.
    pub input_norm: &'a Standardizer,
    /// The target normalisation.
    pub target_norm: &'a Standardizer,
}

/// The names errors of [`predict_chunked`] use.
pub(super) struct Names {
    /// The model, for shape and not-fitted errors (`"gp"`).
    pub model: &'static str,
    /// A prediction with stds (`"gp prediction"`).
    pub prediction: &'static str,
    /// A prediction of the mean alone (`"gp prediction mean"`).
    pub mean: &'static str,
}

/// Predicts `inputs` into `out` by chunks of [`CHUNK`] rows: each chunk is normalised, handed to
/// `chunk(xs, mean, epistemic, aleatoric)` (`xs` the normalised `c × d` rows, the outputs
/// `c × m` row-major in normalised units; the stds only when `with_std`), and mapped back to
/// the caller's units.
pub(super) fn predict_chunked<F>(
    names: &Names,
    fitted: Option<Normalised<'_>>,
    inputs: &[f64],
    out: &mut Prediction,
    with_std: bool,
    chunk: F,
) -> Result<()>
where
    F: Fn(&[f64], &mut [f64], &mut [f64], &mut [f64]) + Sync,
{
    let (rows, d) = batch_rows(names.model, fitted.as_ref().map(|f| f.input_dim), inputs)?;
    let f = fitted.ok_or(Error::NotFitted { model: names.model })?;
    let m = f.output_dim;
    out.resize(rows, m);
    inputs
        .par_chunks(CHUNK * d)
        .zip(out.mean.par_chunks_mut(CHUNK * m))
        .zip(out.epistemic_std.par_chunks_mut(CHUNK * m))
        .zip(out.aleatoric_std.par_chunks_mut(CHUNK * m))
        .try_for_each(|(((xin, mean), ep), al)| {
            let mut xs = xin.to_vec();
            f.input_norm.transform(&mut xs)?;
            chunk(&xs, mean, ep, al);
            f.target_norm.inverse(mean)?;
            if with_std {
                f.target_norm.scale_stds(ep)?;
                f.target_norm.scale_stds(al)?;
            }
            Ok::<(), Error>(())
        })?;
    if with_std {
        out.check_finite(names.prediction)
    } else {
        crate::error::check_all_finite(names.mean, &out.mean)
    }
}
