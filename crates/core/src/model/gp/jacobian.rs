//! The analytic mean Jacobian shared by the exact and sparse GPs.

use rayon::prelude::*;

use super::predict::CHUNK;
use crate::data::Standardizer;
use crate::error::{Error, Result};
#[cfg(doc)]
use crate::model::Model;
use crate::model::batch_rows;
use crate::model::kernel::Kernel;

/// One output's mean in normalised units, `μ̃(x̃) = Σ_p w_p k(x̃/ℓ, t_p)`: the kernel, the
/// scaled points `t` dimension-major and the weights `w`.
pub(crate) type MeanTerms<'a> = (&'a Kernel, &'a [f64], &'a [f64]);

/// The analytic mean Jacobian shared by the exact and sparse GPs (layout of
/// [`Model::mean_jacobian_into`]), one [`MeanTerms`] per output.
pub(crate) fn mean_jacobian(
    model: &'static str,
    input_norm: &Standardizer,
    target_norm: &Standardizer,
    terms: &[MeanTerms<'_>],
    inputs: &[f64],
    out: &mut Vec<f64>,
) -> Result<()> {
    let (rows, d) = batch_rows(model, Some(input_norm.dim()), inputs)?;
    let m = terms.len();
    out.clear();
    out.resize(rows * m * d, 0.0);
    let (x_scale, y_scale) = (input_norm.scale(), target_norm.scale());
    // Rows are independent, so the fixed chunks only spread the work.
    inputs
        .par_chunks(CHUNK * d)
        .zip(out.par_chunks_mut(CHUNK * m * d))
        .try_for_each(|(xin, jac)| {
            let mut xs = xin.to_vec();
            input_norm.transform(&mut xs)?;
            let mut s = vec![0.0; d];
            let mut scratch = Vec::new();
            for (x, jrow) in xs.chunks_exact(d).zip(jac.chunks_exact_mut(m * d)) {
                for (j, ((kernel, t, w), g)) in
                    terms.iter().zip(jrow.chunks_exact_mut(d)).enumerate()
                {
                    s.copy_from_slice(x);
                    kernel.scale_inputs_into(&mut s);
                    kernel.weighted_gradient(t, w, &s, &mut scratch, g);
                    // Chain rule back to the caller's units: s = (x − m_x) / (σ_x ℓ) and
                    // μ = μ̃ σ_y + m_y.
                    for ((g, sx), l) in g.iter_mut().zip(x_scale).zip(&kernel.lengthscales) {
                        *g *= y_scale[j] / (sx * l);
                    }
                }
            }
            Ok::<(), Error>(())
        })?;
    check_jacobian(model, out)
}

/// A non-finite Jacobian entry is a numerical failure of the model, as for predictions.
pub(crate) fn check_jacobian(model: &'static str, jacobian: &[f64]) -> Result<()> {
    match jacobian.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::Numerical {
            what: model,
            reason: format!(
                "mean jacobian value {} at index {index} is not finite",
                jacobian[index]
            ),
        }),
        None => Ok(()),
    }
}
