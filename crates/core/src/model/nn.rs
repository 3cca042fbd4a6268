//! Dense multilayer perceptrons in `f32` with a Gaussian head, for the ensemble.
//!
//! A network maps a batch of rows to a mean and a log-variance per output dimension:
//! `swish` hidden layers, a linear output layer of width `2 × output_dim` (mean, raw
//! log-variance), then a variance head ([`VarianceHead`]). Forward and backward passes are
//! batched matrix products (faer's GEMM on row-major buffers, sequential, so that results do
//! not depend on the thread count) into a preallocated [`Workspace`]. [`AdamW`] updates the
//! flat parameter vector in place.
//!
//! All parameters live in one flat `Vec<f32>` ([`Mlp::params`]) described by
//! [`Mlp::layers`]; the learned log-variance bounds, when used, sit at the end.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rand::RngExt;
use rand::rngs::StdRng;
use rand_distr::Distribution;

use self::activation::{
    HeadGrad, Nll, SoftBounds, SoftplusStd, SumRows, Swish, SwishGrad, SwishKeep,
};
pub use self::adamw::AdamW;
use crate::error::{Error, Result};

mod activation;
mod adamw;

/// How a network's weights are drawn; biases start at zero either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum WeightInit {
    /// He-uniform, `U(±√(6/fan_in))`, for the swish layers and Glorot-uniform,
    /// `U(±√(6/(fan_in + fan_out)))`, for the linear output layer.
    #[default]
    HeUniform,
    /// LeCun-normal for every layer: a normal of variance `1/fan_in` truncated at two standard
    /// deviations, its scale raised so that the truncated draw keeps that variance (flax's
    /// `Dense` default, which the reference implementation's networks use). Half He's variance
    /// per layer: untrained members disagree less, so σ far from the data starts lower.
    LecunNormal,
}

/// The std of a unit normal truncated to ±2: LeCun-normal divides by it.
const TRUNCATED_STD: f32 = 0.879_625_7;

/// How the raw second half of the output layer becomes a log-variance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum VarianceHead {
    /// PETS: `lv = max − softplus(max − raw)`, then `lv = min + softplus(lv − min)`, with
    /// `max` and `min` learned per output dimension and penalised by
    /// `penalty · (Σ max − Σ min)` so that the bounds tighten around the data.
    #[default]
    SoftBoundedLogVar,
    /// As the reference implementation: `σ = softplus(raw) + 1e-3`, `lv = 2 ln σ`.
    Softplus,
}

/// Floor added to the softplus std of [`VarianceHead::Softplus`].
pub const SOFTPLUS_MIN_STD: f32 = 1e-3;
/// Initial learned log-variance bounds of [`VarianceHead::SoftBoundedLogVar`] (normalised
/// units, as in PETS).
pub const INITIAL_LOGVAR_BOUNDS: (f32, f32) = (-10.0, 0.5);

const HALF_LN_2PI: f32 = 0.918_938_5;

/// One dense layer's place in the flat parameter vector: `weights` is `inputs × outputs`
/// row-major (so a batch goes through as `X · W + b`), followed elsewhere by `outputs`
/// biases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Layer {
    /// Width of the layer's input.
    pub inputs: usize,
    /// Width of the layer's output.
    pub outputs: usize,
    /// Offset of the weights in [`Mlp::params`].
    pub weights: usize,
    /// Offset of the biases in [`Mlp::params`].
    pub biases: usize,
}

/// A swish MLP with a Gaussian head.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mlp {
    input_dim: usize,
    output_dim: usize,
    head: VarianceHead,
    layers: Vec<Layer>,
    /// Offset of `max` log-variance (then `min`), when the head learns bounds.
    bounds: Option<usize>,
    params: Vec<f32>,
}

impl Mlp {
    /// A network `input_dim → hidden… → 2·output_dim`, initialised from `rng`: He-uniform
    /// weights for the swish layers, Glorot-uniform for the linear output layer, zero biases.
    pub fn new(
        input_dim: usize,
        hidden: &[usize],
        output_dim: usize,
        head: VarianceHead,
        rng: &mut StdRng,
    ) -> Result<Self> {
        Mlp::with_init(
            input_dim,
            hidden,
            output_dim,
            head,
            WeightInit::HeUniform,
            rng,
        )
    }

    /// As [`Mlp::new`], with the weights drawn as `init` says.
    pub fn with_init(
        input_dim: usize,
        hidden: &[usize],
        output_dim: usize,
        head: VarianceHead,
        init: WeightInit,
        rng: &mut StdRng,
    ) -> Result<Self> {
        if input_dim == 0 || output_dim == 0 {
            return Err(Error::invalid(
                "network dimensions",
                format!("input {input_dim}, output {output_dim}"),
                "both at least 1",
            ));
        }
        if hidden.is_empty() || hidden.contains(&0) {
            return Err(Error::invalid(
                "hidden sizes",
                format!("{hidden:?}"),
                "at least one hidden layer, every width at least 1",
            ));
        }
        let mut widths = Vec::with_capacity(hidden.len() + 2);
        widths.push(input_dim);
        widths.extend_from_slice(hidden);
        widths.push(2 * output_dim);
        let mut layers = Vec::with_capacity(widths.len() - 1);
        let mut offset = 0usize;
        // Checked: widths from a user's settings must not wrap into a small buffer.
        let overflow = || crate::Error::Memory {
            setting: format!(
                "network parameters (input {input_dim}, hidden = {hidden:?}, output {output_dim})"
            ),
            bytes: None,
            available: crate::memory::total_memory(),
        };
        for pair in widths.windows(2) {
            let (inputs, outputs) = (pair[0], pair[1]);
            let weights = inputs.checked_mul(outputs).ok_or_else(overflow)?;
            let biases = offset.checked_add(weights).ok_or_else(overflow)?;
            layers.push(Layer {
                inputs,
                outputs,
                weights: offset,
                biases,
            });
            offset = biases.checked_add(outputs).ok_or_else(overflow)?;
        }
        let bounds = match head {
            VarianceHead::SoftBoundedLogVar => Some(offset),
            VarianceHead::Softplus => None,
        };
        let total = offset
            .checked_add(bounds.map_or(0, |_| 2 * output_dim))
            .ok_or_else(overflow)?;
        let mut params = crate::memory::try_vec(
            || format!("network parameters (hidden = {hidden:?})"),
            total,
            0.0f32,
        )?;
        let last = layers.len() - 1;
        for (l, layer) in layers.iter().enumerate() {
            let weights = &mut params[layer.weights..layer.biases];
            match init {
                WeightInit::HeUniform => {
                    let limit = if l == last {
                        (6.0 / (layer.inputs + layer.outputs) as f32).sqrt()
                    } else {
                        (6.0 / layer.inputs as f32).sqrt()
                    };
                    for w in weights {
                        *w = rng.random_range(-limit..limit);
                    }
                }
                WeightInit::LecunNormal => {
                    let std = (1.0 / layer.inputs as f32).sqrt() / TRUNCATED_STD;
                    for w in weights {
                        *w = std * truncated_unit_normal(rng);
                    }
                }
            }
        }
        if let Some(b) = bounds {
            let (min, max) = INITIAL_LOGVAR_BOUNDS;
            params[b..b + output_dim].fill(max);
            params[b + output_dim..b + 2 * output_dim].fill(min);
        }
        Ok(Mlp {
            input_dim,
            output_dim,
            head,
            layers,
            bounds,
            params,
        })
    }

    /// Width of an input row.
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// Number of predicted dimensions (the output layer is twice as wide).
    pub fn output_dim(&self) -> usize {
        self.output_dim
    }

    /// The variance head.
    pub fn head(&self) -> VarianceHead {
        self.head
    }

    /// The dense layers, input first.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Offset of the learned `max` log-variances in [`Mlp::params`] (`min` follows), if any.
    pub fn bounds_offset(&self) -> Option<usize> {
        self.bounds
    }

    /// Offset where the learned bounds start (the end of the dense layers' parameters):
    /// weight decay applies before it.
    pub fn dense_len(&self) -> usize {
        self.bounds.unwrap_or(self.params.len())
    }

    /// The flat parameter vector.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// The flat parameter vector, mutable (optimisers, tests).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Widest layer output, for sizing workspaces.
    fn max_width(&self) -> usize {
        self.layers.iter().map(|l| l.outputs).max().unwrap_or(0)
    }

    /// Forward pass over the first `rows` rows of `x` (`rows × input_dim`), leaving the
    /// mean and log-variance (`rows × output_dim`) in `ws.mean` / `ws.logvar`. With `train`,
    /// the intermediate values the backward pass needs are kept.
    pub fn forward(&self, x: &[f32], rows: usize, ws: &mut Workspace, train: bool) {
        debug_assert!(rows <= ws.rows && x.len() >= rows * self.input_dim);
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            let (done, rest) = ws.post.split_at_mut(l);
            let input: &[f32] = if l == 0 {
                &x[..rows * layer.inputs]
            } else {
                &done[l - 1][..rows * layer.inputs]
            };
            let z = if l == last {
                &mut ws.head_raw[..rows * layer.outputs]
            } else {
                &mut ws.pre[l][..rows * layer.outputs]
            };
            let bias = &self.params[layer.biases..layer.biases + layer.outputs];
            for row in z.chunks_exact_mut(layer.outputs) {
                row.copy_from_slice(bias);
            }
            gemm(
                z,
                Accum::Add,
                MatRef::from_row_major_slice(input, rows, layer.inputs),
                MatRef::from_row_major_slice(
                    &self.params[layer.weights..layer.biases],
                    layer.inputs,
                    layer.outputs,
                ),
            );
            if l < last {
                let a = &mut rest[0][..rows * layer.outputs];
                // The loops vectorise far wider with the CPU's SIMD features enabled; pulp
                // picks them at run time. Lane-wise IEEE operations give the same bits at
                // every width.
                let arch = pulp::Arch::new();
                if train {
                    let s = &mut ws.sig[l][..rows * layer.outputs];
                    arch.dispatch(SwishKeep { z, s, a });
                } else {
                    arch.dispatch(Swish { z, a });
                }
            }
        }
        self.head_forward(rows, ws);
    }

    fn head_forward(&self, rows: usize, ws: &mut Workspace) {
        let d = self.output_dim;
        let n = rows * d;
        for (r, raw) in ws.head_raw[..rows * 2 * d].chunks_exact(2 * d).enumerate() {
            ws.mean[r * d..(r + 1) * d].copy_from_slice(&raw[..d]);
            ws.logvar[r * d..(r + 1) * d].copy_from_slice(&raw[d..]);
        }
        let logvar = &mut ws.logvar[..n];
        match self.bounds {
            Some(b) => {
                let (max, min) = (&self.params[b..b + d], &self.params[b + d..b + 2 * d]);
                let (hi, lo) = (&mut ws.bound_hi[..n], &mut ws.bound_lo[..n]);
                for (h, l) in hi.chunks_exact_mut(d).zip(lo.chunks_exact_mut(d)) {
                    h.copy_from_slice(max);
                    l.copy_from_slice(min);
                }
                // One flat loop over rows × dimensions, the bounds repeated per row, so that
                // it vectorises (the per-row loop over a few dimensions did not); the same
                // operations per element, so the same bits.
                pulp::Arch::new().dispatch(SoftBounds { logvar, hi, lo });
            }
            None => pulp::Arch::new().dispatch(SoftplusStd {
                logvar,
                min_std: SOFTPLUS_MIN_STD,
            }),
        }
    }

    /// Mean Gaussian negative log-likelihood per row of the last forward pass against `y`
    /// (summed over output dimensions), without the bounds penalty.
    pub fn nll(&self, y: &[f32], rows: usize, ws: &Workspace) -> f32 {
        let n = rows * self.output_dim;
        let total = pulp::Arch::new().dispatch(Nll {
            mean: &ws.mean[..n],
            logvar: &ws.logvar[..n],
            y: &y[..n],
        });
        total / rows.max(1) as f32
    }

    /// `penalty · (Σ max − Σ min)` of the learned bounds (0 without them).
    pub fn bounds_penalty(&self, penalty: f32) -> f32 {
        match self.bounds {
            Some(b) => {
                let d = self.output_dim;
                let max: f32 = self.params[b..b + d].iter().sum();
                let min: f32 = self.params[b + d..b + 2 * d].iter().sum();
                penalty * (max - min)
            }
            None => 0.0,
        }
    }

    /// The training loss `nll + bounds_penalty` on `rows` rows and its gradient with respect
    /// to every parameter, left in `ws.grads`. With `beta > 0` the gradient is β-NLL's
    /// (Seitzer et al., 2022): each element's NLL gradient weighted by its predicted variance
    /// to the power β, the weight held constant, so that points the network calls noisy
    /// still pull the mean (β = 1: the mean's gradient is the squared error's). The returned
    /// loss is the unweighted one.
    pub fn loss_and_grad(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        penalty: f32,
        beta: f32,
        ws: &mut Workspace,
    ) -> f32 {
        self.forward(x, rows, ws, true);
        let loss = self.nll(y, rows, ws) + self.bounds_penalty(penalty);
        self.backward(x, y, rows, penalty, beta, ws);
        loss
    }

    fn backward(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        penalty: f32,
        beta: f32,
        ws: &mut Workspace,
    ) {
        let d = self.output_dim;
        let inv_rows = 1.0 / rows.max(1) as f32;
        ws.grads.fill(0.0);
        // Gradient of the loss with respect to the raw output layer, through the head.
        let bounds = self.bounds.map(|b| {
            let (bounds, grads) = (&self.params[b..b + 2 * d], &mut ws.grads[b..b + 2 * d]);
            (bounds, grads)
        });
        pulp::Arch::new().dispatch(HeadGrad {
            delta: &mut ws.delta[0][..rows * 2 * d],
            head_raw: &ws.head_raw[..rows * 2 * d],
            mean: &ws.mean[..rows * d],
            logvar: &ws.logvar[..rows * d],
            y: &y[..rows * d],
            bounds,
            dims: d,
            min_std: SOFTPLUS_MIN_STD,
            inv_rows,
            beta,
        });
        if let Some(b) = self.bounds {
            for j in 0..d {
                ws.grads[b + j] += penalty;
                ws.grads[b + d + j] -= penalty;
            }
        }
        let mut current = 0;
        for l in (0..self.layers.len()).rev() {
            let layer = self.layers[l];
            let (k, n) = (layer.inputs, layer.outputs);
            let (first, second) = ws.delta.split_at_mut(1);
            let (dz, da) = if current == 0 {
                (&first[0][..rows * n], &mut second[0])
            } else {
                (&second[0][..rows * n], &mut first[0])
            };
            let input: &[f32] = if l == 0 {
                &x[..rows * k]
            } else {
                &ws.post[l - 1][..rows * k]
            };
            let (dw, db) = ws.grads[layer.weights..layer.biases + n].split_at_mut(k * n);
            gemm(
                dw,
                Accum::Replace,
                MatRef::from_row_major_slice(input, rows, k).transpose(),
                MatRef::from_row_major_slice(dz, rows, n),
            );
            let arch = pulp::Arch::new();
            arch.dispatch(SumRows { rows: dz, sum: db });
            if l > 0 {
                let da = &mut da[..rows * k];
                gemm(
                    da,
                    Accum::Replace,
                    MatRef::from_row_major_slice(dz, rows, n),
                    MatRef::from_row_major_slice(&self.params[layer.weights..layer.biases], k, n)
                        .transpose(),
                );
                let (z, s) = (&ws.pre[l - 1][..rows * k], &ws.sig[l - 1][..rows * k]);
                arch.dispatch(SwishGrad { grad: da, z, s });
                current = 1 - current;
            }
        }
    }

    /// Jacobian of the mean head with respect to the input at the first `rows` rows of `x`,
    /// into `out` (`rows × output_dim × input_dim`, `∂μ_j/∂x_k` of row `r` at
    /// `(r · output_dim + j) · input_dim + k`). One forward pass keeps the pre-activations,
    /// then one reverse pass per output dimension (inputs usually outnumber outputs, and the
    /// backward buffers of `ws` already have the right shapes). Overwrites `ws`.
    pub fn mean_jacobian(&self, x: &[f32], rows: usize, ws: &mut Workspace, out: &mut [f32]) {
        debug_assert!(out.len() >= rows * self.output_dim * self.input_dim);
        self.forward(x, rows, ws, true);
        let (d, din) = (self.output_dim, self.input_dim);
        let last = self.layers.len() - 1;
        let top = self.layers[last];
        let top_weights = &self.params[top.weights..top.biases];
        for j in 0..d {
            // ∂μ_j/∂(last hidden activation): column j of the output weights, on every row.
            let mut current = 0;
            for row in ws.delta[0][..rows * top.inputs].chunks_exact_mut(top.inputs) {
                for (i, g) in row.iter_mut().enumerate() {
                    *g = top_weights[i * top.outputs + j];
                }
            }
            for l in (0..last).rev() {
                let layer = self.layers[l];
                let (k, n) = (layer.inputs, layer.outputs);
                let [first, second] = &mut ws.delta;
                let (da, dprev) = if current == 0 {
                    (first, second)
                } else {
                    (second, first)
                };
                let da = &mut da[..rows * n];
                let (z, s) = (&ws.pre[l][..rows * n], &ws.sig[l][..rows * n]);
                pulp::Arch::new().dispatch(SwishGrad { grad: da, z, s });
                gemm(
                    &mut dprev[..rows * k],
                    Accum::Replace,
                    MatRef::from_row_major_slice(da, rows, n),
                    MatRef::from_row_major_slice(&self.params[layer.weights..layer.biases], k, n)
                        .transpose(),
                );
                current = 1 - current;
            }
            let grad = &ws.delta[current][..rows * din];
            for (r, g) in grad.chunks_exact(din).enumerate() {
                out[(r * d + j) * din..][..din].copy_from_slice(g);
            }
        }
    }

    /// `true` when every parameter is finite.
    pub fn is_finite(&self) -> bool {
        self.params.iter().all(|p| p.is_finite())
    }
}

/// `dst = lhs · rhs` (or `+=`), dst row-major `lhs.nrows() × rhs.ncols()`.
fn gemm(dst: &mut [f32], accum: Accum, lhs: MatRef<'_, f32>, rhs: MatRef<'_, f32>) {
    let (m, n) = (lhs.nrows(), rhs.ncols());
    if m == 0 || n == 0 {
        return;
    }
    if lhs.ncols() == 0 {
        if matches!(accum, Accum::Replace) {
            dst.fill(0.0);
        }
        return;
    }
    matmul(
        MatMut::from_row_major_slice_mut(dst, m, n),
        accum,
        lhs,
        rhs,
        1.0f32,
        Par::Seq,
    );
}

/// Buffers for forward and backward passes of up to `rows` rows through one architecture.
#[derive(Debug, Clone)]
pub struct Workspace {
    rows: usize,
    pre: Vec<Vec<f32>>,
    sig: Vec<Vec<f32>>,
    post: Vec<Vec<f32>>,
    head_raw: Vec<f32>,
    /// Predicted means of the last forward pass, `rows × output_dim`, normalised units.
    pub mean: Vec<f32>,
    /// Predicted log-variances of the last forward pass, `rows × output_dim`.
    pub logvar: Vec<f32>,
    /// The learned log-variance bounds repeated per row, `rows × output_dim` each.
    bound_hi: Vec<f32>,
    bound_lo: Vec<f32>,
    delta: [Vec<f32>; 2],
    /// Gradient of the last [`Mlp::loss_and_grad`], laid out like [`Mlp::params`].
    pub grads: Vec<f32>,
}

impl Workspace {
    /// Buffers for batches of up to `rows` rows through `net`'s architecture.
    pub fn new(net: &Mlp, rows: usize) -> Self {
        let hidden = &net.layers[..net.layers.len() - 1];
        let buffers = || hidden.iter().map(|l| vec![0.0; rows * l.outputs]).collect();
        let d = net.output_dim;
        let wide = rows * net.max_width().max(net.input_dim);
        Workspace {
            rows,
            pre: buffers(),
            sig: buffers(),
            post: buffers(),
            head_raw: vec![0.0; rows * 2 * d],
            mean: vec![0.0; rows * d],
            logvar: vec![0.0; rows * d],
            bound_hi: vec![0.0; rows * d],
            bound_lo: vec![0.0; rows * d],
            delta: [vec![0.0; wide], vec![0.0; wide]],
            grads: vec![0.0; net.params.len()],
        }
    }

    /// The largest batch these buffers hold.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Whether these buffers are [`Workspace::new`]`(net, rows)`'s shape.
    pub fn fits(&self, net: &Mlp, rows: usize) -> bool {
        let hidden = &net.layers[..net.layers.len() - 1];
        self.rows == rows
            && self.pre.len() == hidden.len()
            && self
                .pre
                .iter()
                .zip(hidden)
                .all(|(b, l)| b.len() == rows * l.outputs)
            && self.mean.len() == rows * net.output_dim
            && self.grads.len() == net.params.len()
    }
}

/// A unit normal draw truncated to ±2, by rejection (4.6 % of draws are redrawn).
fn truncated_unit_normal(rng: &mut StdRng) -> f32 {
    loop {
        let z: f64 = rand_distr::StandardNormal.sample(rng);
        if z.abs() <= 2.0 {
            return z as f32;
        }
    }
}
#[cfg(test)]
mod tests;
