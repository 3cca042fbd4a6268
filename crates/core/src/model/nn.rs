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

use crate::error::{Error, Result};

/// How the raw second half of the output layer becomes a log-variance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum VarianceHead {
    /// PETS: `lv = max − softplus(max − raw)`, then `lv = min + softplus(lv − min)`, with
    /// `max` and `min` learned per output dimension and penalised by
    /// `penalty · (Σ max − Σ min)` so that the bounds tighten around the data.
    #[default]
    SoftBoundedLogVar,
    /// REFERENCE §4: `σ = softplus(raw) + 1e-3`, `lv = 2 ln σ`.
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
            let limit = if l == last {
                (6.0 / (layer.inputs + layer.outputs) as f32).sqrt()
            } else {
                (6.0 / layer.inputs as f32).sqrt()
            };
            for w in &mut params[layer.weights..layer.biases] {
                *w = rng.random_range(-limit..limit);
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
                    arch.dispatch(|| swish_keep(z, s, a));
                } else {
                    arch.dispatch(|| swish(z, a));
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
            None => {
                for lv in logvar.iter_mut() {
                    *lv = 2.0 * (softplus(*lv) + SOFTPLUS_MIN_STD).ln();
                }
            }
        }
    }

    /// Mean Gaussian negative log-likelihood per row of the last forward pass against `y`
    /// (summed over output dimensions), without the bounds penalty.
    pub fn nll(&self, y: &[f32], rows: usize, ws: &Workspace) -> f32 {
        let n = rows * self.output_dim;
        let mut total = 0.0f32;
        for ((m, lv), t) in ws.mean[..n].iter().zip(&ws.logvar[..n]).zip(&y[..n]) {
            let r = m - t;
            total += 0.5 * (r * r * fast_exp(-lv) + lv) + HALF_LN_2PI;
        }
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
    /// to every parameter, left in `ws.grads`.
    pub fn loss_and_grad(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        penalty: f32,
        ws: &mut Workspace,
    ) -> f32 {
        self.forward(x, rows, ws, true);
        let loss = self.nll(y, rows, ws) + self.bounds_penalty(penalty);
        self.backward(x, y, rows, penalty, ws);
        loss
    }

    fn backward(&self, x: &[f32], y: &[f32], rows: usize, penalty: f32, ws: &mut Workspace) {
        let d = self.output_dim;
        let inv_rows = 1.0 / rows.max(1) as f32;
        ws.grads.fill(0.0);
        // Gradient of the loss with respect to the raw output layer, through the head.
        let delta = &mut ws.delta[0][..rows * 2 * d];
        for r in 0..rows {
            let raw = &ws.head_raw[r * 2 * d..(r + 1) * 2 * d];
            let g = &mut delta[r * 2 * d..(r + 1) * 2 * d];
            for j in 0..d {
                let i = r * d + j;
                let (m, lv) = (ws.mean[i], ws.logvar[i]);
                let res = m - y[i];
                let precision = fast_exp(-lv);
                g[j] = res * precision * inv_rows;
                let dlv = 0.5 * (1.0 - res * res * precision) * inv_rows;
                g[d + j] = match self.bounds {
                    Some(b) => {
                        let (max, min) = (self.params[b + j], self.params[b + d + j]);
                        let s_upper = sigmoid(max - raw[d + j]);
                        let upper = max - softplus(max - raw[d + j]);
                        let s_lower = sigmoid(upper - min);
                        // lv = min + sp(upper − min), upper = max − sp(max − raw).
                        ws.grads[b + j] += dlv * s_lower * (1.0 - s_upper);
                        ws.grads[b + d + j] += dlv * (1.0 - s_lower);
                        dlv * s_lower * s_upper
                    }
                    None => {
                        let sigma = softplus(raw[d + j]) + SOFTPLUS_MIN_STD;
                        dlv * 2.0 * sigmoid(raw[d + j]) / sigma
                    }
                };
            }
        }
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

/// AdamW (Loshchilov & Hutter): Adam with weight decay decoupled from the gradient, as
/// PyTorch's `torch.optim.AdamW` (β = (0.9, 0.999), ε = 1e-8).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamW {
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
}

impl AdamW {
    const BETA1: f32 = 0.9;
    const BETA2: f32 = 0.999;
    const EPS: f32 = 1e-8;

    /// Zero moments for `len` parameters.
    pub fn new(len: usize) -> Self {
        AdamW {
            m: vec![0.0; len],
            v: vec![0.0; len],
            t: 0,
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One update of `params` by `grads`; weight decay applies to `params[..decay_len]` only
    /// (the learned bounds are not shrunk towards zero).
    pub fn step(&mut self, params: &mut [f32], grads: &[f32], lr: f32, wd: f32, decay_len: usize) {
        self.t += 1;
        let t = self.t.min(i32::MAX as u64) as i32;
        let c1 = 1.0 - Self::BETA1.powi(t);
        let c2 = 1.0 - Self::BETA2.powi(t);
        let step = lr / c1;
        let c2_sqrt = c2.sqrt();
        pulp::Arch::new().dispatch(AdamWUpdate {
            params,
            grads,
            m: &mut self.m,
            v: &mut self.v,
            decay_len,
            decay: 1.0 - lr * wd,
            moments: (step, c2_sqrt),
        });
    }
}

/// `lv = min + softplus(max − softplus(max − raw) − min)` over rows × dimensions in place,
/// with the bounds repeated per row. A [`pulp::WithSimd`] rather than a closure: its body is
/// inlined into the dispatched function and compiles for the CPU's vector width, where a
/// closure that is not inlined stays at SSE2.
struct SoftBounds<'a> {
    logvar: &'a mut [f32],
    hi: &'a [f32],
    lo: &'a [f32],
}

impl pulp::WithSimd for SoftBounds<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for ((lv, &h), &l) in self.logvar.iter_mut().zip(self.hi).zip(self.lo) {
            let upper = h - softplus(h - *lv);
            *lv = l + softplus(upper - l);
        }
    }
}

/// `sum += Σ rows`, row by row in order (a bias gradient).
struct SumRows<'a> {
    rows: &'a [f32],
    sum: &'a mut [f32],
}

impl pulp::WithSimd for SumRows<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        if self.sum.is_empty() {
            return;
        }
        for row in self.rows.chunks_exact(self.sum.len()) {
            for (g, v) in self.sum.iter_mut().zip(row) {
                *g += v;
            }
        }
    }
}

/// `grad ·= swish'(z) = σ(z) (1 + z (1 − σ(z)))`, from the kept `z` and `σ(z)`.
struct SwishGrad<'a> {
    grad: &'a mut [f32],
    z: &'a [f32],
    s: &'a [f32],
}

impl pulp::WithSimd for SwishGrad<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for ((g, z), s) in self.grad.iter_mut().zip(self.z).zip(self.s) {
            *g *= s * (1.0 + z * (1.0 - s));
        }
    }
}

/// AdamW's update: `params[..decay_len]` multiplied by `decay` first, then the Adam step
/// on every parameter; `moments` = (`lr / (1 − β₁ᵗ)`, `√(1 − β₂ᵗ)`). Two ranges without a
/// per-parameter branch, so that both loops vectorise. A [`pulp::WithSimd`] for the reason given
/// at [`SoftBounds`].
struct AdamWUpdate<'a> {
    params: &'a mut [f32],
    grads: &'a [f32],
    m: &'a mut [f32],
    v: &'a mut [f32],
    decay_len: usize,
    decay: f32,
    moments: (f32, f32),
}

impl pulp::WithSimd for AdamWUpdate<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let at = self.decay_len.min(self.params.len());
        let (p_decay, p_rest) = self.params.split_at_mut(at);
        let (g_decay, g_rest) = self.grads.split_at(at.min(self.grads.len()));
        let (m_decay, m_rest) = self.m.split_at_mut(at.min(self.m.len()));
        let (v_decay, v_rest) = self.v.split_at_mut(at.min(self.v.len()));
        adamw_range(p_decay, g_decay, m_decay, v_decay, self.decay, self.moments);
        // `p · 1` is exact: the parameters past `decay_len` are not decayed.
        adamw_range(p_rest, g_rest, m_rest, v_rest, 1.0, self.moments);
    }
}

#[inline(always)]
fn adamw_range(
    params: &mut [f32],
    grads: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    decay: f32,
    (step, c2_sqrt): (f32, f32),
) {
    for (((p, g), m), v) in params.iter_mut().zip(grads).zip(m).zip(v) {
        *p *= decay;
        *m = AdamW::BETA1 * *m + (1.0 - AdamW::BETA1) * g;
        *v = AdamW::BETA2 * *v + (1.0 - AdamW::BETA2) * g * g;
        *p -= step * *m / (v.sqrt() / c2_sqrt + AdamW::EPS);
    }
}

/// `ln(1 + eˣ)` without overflow for large `x`, from branch-free pieces.
#[inline(always)]
pub(crate) fn softplus(x: f32) -> f32 {
    x.max(0.0) + ln_1p_unit(fast_exp(-x.abs()))
}

#[inline(always)]
pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + fast_exp(-x))
}

/// `ln(1 + u)` for `u ∈ [0, 1]`: `2 atanh(s)` with `s = u / (2 + u) ≤ 1/3`, whose odd series
/// converges fast enough that seven terms reach f32 precision, with no branch or libm call.
#[inline(always)]
fn ln_1p_unit(u: f32) -> f32 {
    let s = u / (2.0 + u);
    let s2 = s * s;
    let p = 1.0 / 13.0f32;
    let p = p * s2 + 1.0 / 11.0;
    let p = p * s2 + 1.0 / 9.0;
    let p = p * s2 + 1.0 / 7.0;
    let p = p * s2 + 1.0 / 5.0;
    let p = p * s2 + 1.0 / 3.0;
    let p = p * s2 + 1.0;
    2.0 * s * p
}

/// `eˣ` to about 2 ulp for `x` in `[−87, 88]` (clamped outside), written branch-free so that
/// loops over it vectorise; libm's `expf` is a call per element and dominated the forward pass.
#[inline(always)]
pub(crate) fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    // n = round(x / ln 2) via the 1.5·2²³ trick: in [2²³, 2²⁴) the float's low bits are n
    // itself, so the integer exponent needs no (saturating, scalar) float-to-int cast.
    let magic = 12_582_912.0f32;
    let shifted = x * LOG2E + magic;
    let n = shifted - magic;
    let ni = shifted.to_bits().wrapping_sub(magic.to_bits());
    let r = x - n * LN2_HI - n * LN2_LO;
    // Minimax polynomial for eʳ on |r| ≤ ln2/2 (Cephes expf coefficients).
    let p = 1.987_569_1e-4f32;
    let p = p * r + 1.398_199_9e-3;
    let p = p * r + 8.333_452e-3;
    let p = p * r + 4.166_579_6e-2;
    let p = p * r + 1.666_666_5e-1;
    let p = p * r + 5e-1;
    let er = p * r * r + r + 1.0;
    let scale = f32::from_bits(ni.wrapping_add(127) << 23);
    er * scale
}

/// `a = z · σ(z)`.
#[inline(always)]
fn swish(z: &[f32], a: &mut [f32]) {
    for (a, z) in a.iter_mut().zip(z) {
        *a = z / (1.0 + fast_exp(-z));
    }
}

/// `a = z · σ(z)`, keeping `σ(z)` for the backward pass.
#[inline(always)]
fn swish_keep(z: &[f32], s: &mut [f32], a: &mut [f32]) {
    for ((a, s), z) in a.iter_mut().zip(s.iter_mut()).zip(z) {
        let sig = 1.0 / (1.0 + fast_exp(-z));
        *s = sig;
        *a = z * sig;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// An independent f64 implementation of the loss by plain loops over the flat parameters.
    fn loss_f64(net: &Mlp, params: &[f64], x: &[f64], y: &[f64], rows: usize, pen: f64) -> f64 {
        let sp = |v: f64| v.max(0.0) + (-v.abs()).exp().ln_1p();
        let d = net.output_dim();
        let mut total = 0.0;
        for r in 0..rows {
            let mut a: Vec<f64> = x[r * net.input_dim()..(r + 1) * net.input_dim()].to_vec();
            for (l, layer) in net.layers().iter().enumerate() {
                let mut z = vec![0.0; layer.outputs];
                for (o, zo) in z.iter_mut().enumerate() {
                    *zo = params[layer.biases + o];
                    for (i, ai) in a.iter().enumerate() {
                        *zo += ai * params[layer.weights + i * layer.outputs + o];
                    }
                }
                a = if l + 1 < net.layers().len() {
                    z.iter().map(|v| v / (1.0 + (-v).exp())).collect()
                } else {
                    z
                };
            }
            for j in 0..d {
                let raw = a[d + j];
                let lv = match net.bounds_offset() {
                    Some(b) => {
                        let (max, min) = (params[b + j], params[b + d + j]);
                        let upper = max - sp(max - raw);
                        min + sp(upper - min)
                    }
                    None => 2.0 * (sp(raw) + SOFTPLUS_MIN_STD as f64).ln(),
                };
                let res = a[j] - y[r * d + j];
                total += 0.5 * (res * res * (-lv).exp() + lv) + HALF_LN_2PI as f64;
            }
        }
        let mut loss = total / rows as f64;
        if let Some(b) = net.bounds_offset() {
            let max: f64 = params[b..b + d].iter().sum();
            let min: f64 = params[b + d..b + 2 * d].iter().sum();
            loss += pen * (max - min);
        }
        loss
    }

    fn check_gradient(head: VarianceHead) {
        let mut rng = StdRng::seed_from_u64(3);
        let mut net = Mlp::new(3, &[6, 5], 2, head, &mut rng).unwrap();
        if let Some(b) = net.bounds_offset() {
            // Tight bounds so that both soft limits bend the raw output on some rows.
            let p = net.params_mut();
            p[b..b + 2].copy_from_slice(&[0.3, 0.1]);
            p[b + 2..b + 4].copy_from_slice(&[-0.4, -0.2]);
        }
        // Non-zero biases so their gradients are exercised away from the initialisation.
        let dense = net.dense_len();
        for p in &mut net.params_mut()[..dense] {
            *p += rng.random_range(-0.3f32..0.3);
        }
        let rows = 9;
        let x: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
        let y: Vec<f32> = (0..rows * 2).map(|_| rng.random_range(-1.5..1.5)).collect();
        let pen = 0.01;
        let mut ws = Workspace::new(&net, rows);
        let loss = net.loss_and_grad(&x, &y, rows, pen, &mut ws);

        let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let y64: Vec<f64> = y.iter().map(|&v| v as f64).collect();
        let mut p64: Vec<f64> = net.params().iter().map(|&v| v as f64).collect();
        let reference = loss_f64(&net, &p64, &x64, &y64, rows, pen as f64);
        // The f32 forward agrees with the f64 loops to f32 rounding.
        assert!(
            (loss as f64 - reference).abs() < 1e-5 * (1.0 + reference.abs()),
            "{loss} vs {reference}"
        );
        // Central differences on the f64 reference are accurate to ~h² ≈ 1e-10 relative, so
        // the comparison measures the f32 analytic gradient, whose rounding error is ~1e-6
        // of the largest terms; 1e-3 relative (plus 1e-5 absolute for near-zero entries)
        // is far above that and far below what a wrong derivative gives (O(1) relative).
        let h = 1e-5;
        let mut kinds = std::collections::BTreeSet::new();
        for i in 0..p64.len() {
            let keep = p64[i];
            p64[i] = keep + h;
            let up = loss_f64(&net, &p64, &x64, &y64, rows, pen as f64);
            p64[i] = keep - h;
            let down = loss_f64(&net, &p64, &x64, &y64, rows, pen as f64);
            p64[i] = keep;
            let numeric = (up - down) / (2.0 * h);
            let analytic = ws.grads[i] as f64;
            let kind = kind_of(&net, i);
            assert!(
                (numeric - analytic).abs() <= 1e-3 * numeric.abs().max(analytic.abs()) + 1e-5,
                "{kind} parameter {i}: finite difference {numeric}, backward {analytic}"
            );
            if numeric.abs() > 1e-3 {
                kinds.insert(kind);
            }
        }
        // Every kind of parameter had a gradient large enough to be checked meaningfully.
        let expected = match head {
            VarianceHead::SoftBoundedLogVar => 8,
            VarianceHead::Softplus => 6,
        };
        assert_eq!(kinds.len(), expected, "{kinds:?}");
    }

    fn kind_of(net: &Mlp, i: usize) -> String {
        if let Some(b) = net.bounds_offset()
            && i >= b
        {
            return if i < b + net.output_dim() {
                "max log-variance".into()
            } else {
                "min log-variance".into()
            };
        }
        for (l, layer) in net.layers().iter().enumerate() {
            if i < layer.biases {
                return format!("layer {l} weight");
            }
            if i < layer.biases + layer.outputs {
                return format!("layer {l} bias");
            }
        }
        unreachable!()
    }

    #[test]
    fn gradient_matches_finite_differences_with_soft_bounds() {
        check_gradient(VarianceHead::SoftBoundedLogVar);
    }

    #[test]
    fn gradient_matches_finite_differences_with_softplus_std() {
        check_gradient(VarianceHead::Softplus);
    }

    /// The mean head by plain f64 loops, for the Jacobian test.
    fn mean_f64(net: &Mlp, x: &[f64]) -> Vec<f64> {
        let p = net.params();
        let mut a = x.to_vec();
        for (l, layer) in net.layers().iter().enumerate() {
            let z: Vec<f64> = (0..layer.outputs)
                .map(|o| {
                    let w = |i: usize| p[layer.weights + i * layer.outputs + o] as f64;
                    p[layer.biases + o] as f64
                        + a.iter().enumerate().map(|(i, v)| v * w(i)).sum::<f64>()
                })
                .collect();
            a = if l + 1 < net.layers().len() {
                z.iter().map(|v| v / (1.0 + (-v).exp())).collect()
            } else {
                z
            };
        }
        a.truncate(net.output_dim());
        a
    }

    #[test]
    fn mean_jacobian_matches_finite_differences() {
        let mut rng = StdRng::seed_from_u64(4);
        let mut net = Mlp::new(3, &[7, 5], 2, VarianceHead::default(), &mut rng).unwrap();
        let dense = net.dense_len();
        for p in &mut net.params_mut()[..dense] {
            *p += rng.random_range(-0.3f32..0.3);
        }
        let rows = 6;
        let x: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut ws = Workspace::new(&net, rows);
        let mut jac = vec![0.0f32; rows * 2 * 3];
        net.mean_jacobian(&x, rows, &mut ws, &mut jac);
        let h = 1e-5;
        for r in 0..rows {
            let row: Vec<f64> = x[r * 3..(r + 1) * 3].iter().map(|&v| v as f64).collect();
            for k in 0..3 {
                let (mut up, mut down) = (row.clone(), row.clone());
                up[k] += h;
                down[k] -= h;
                let (fu, fd) = (mean_f64(&net, &up), mean_f64(&net, &down));
                for j in 0..2 {
                    let numeric = (fu[j] - fd[j]) / (2.0 * h);
                    let analytic = jac[(r * 2 + j) * 3 + k] as f64;
                    assert!(
                        (numeric - analytic).abs() < 1e-4 * (1.0 + numeric.abs()),
                        "row {r} ∂μ{j}/∂x{k}: {numeric} vs {analytic}"
                    );
                }
            }
        }
    }

    #[test]
    fn fast_exp_is_accurate() {
        let mut worst = 0.0f32;
        let mut x = -80.0f32;
        while x < 80.0 {
            let rel = (fast_exp(x) - x.exp()).abs() / x.exp();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 1e-6, "relative error {worst}");
        assert!(fast_exp(-1e4) >= 0.0 && fast_exp(1e4).is_finite());
        assert_eq!(fast_exp(0.0), 1.0);
        let mut x = -30.0f32;
        while x < 30.0 {
            let exact = (x as f64).exp().ln_1p();
            let rel = (softplus(x) as f64 - exact).abs() / exact;
            assert!(rel < 1e-6, "softplus({x}): relative error {rel}");
            let exact = 1.0 / (1.0 + (-x as f64).exp());
            assert!((sigmoid(x) as f64 - exact).abs() < 1e-6 * exact + 1e-12);
            x += 0.0173;
        }
        assert_eq!(softplus(1e4), 1e4);
    }

    #[test]
    fn adamw_moves_against_the_gradient_and_decays_weights() {
        let mut opt = AdamW::new(2);
        let mut p = [1.0f32, 1.0];
        opt.step(&mut p, &[1.0, 0.0], 0.1, 0.5, 1);
        // First Adam step is lr·sign(g); decay shrinks by lr·wd before it.
        assert!((p[0] - (0.95 - 0.1)).abs() < 1e-6, "{}", p[0]);
        assert_eq!(p[1], 1.0);
        assert_eq!(opt.steps(), 1);
    }

    #[test]
    fn adamw_gives_the_bits_of_the_plain_per_parameter_loop() {
        let len = 37;
        let decay_len = 29;
        let grads: Vec<f32> = (0..len).map(|i| (i as f32 * 0.7).sin()).collect();
        let mut fast: Vec<f32> = (0..len).map(|i| (i as f32 * 0.3).cos()).collect();
        let mut plain = fast.clone();
        let (mut m, mut v) = (vec![0.0f32; len], vec![0.0f32; len]);
        let mut opt = AdamW::new(len);
        let (lr, wd) = (3e-3f32, 0.1f32);
        for t in 1..=5 {
            opt.step(&mut fast, &grads, lr, wd, decay_len);
            let c1 = 1.0 - AdamW::BETA1.powi(t);
            let c2 = 1.0 - AdamW::BETA2.powi(t);
            for i in 0..len {
                if i < decay_len {
                    plain[i] *= 1.0 - lr * wd;
                }
                m[i] = AdamW::BETA1 * m[i] + (1.0 - AdamW::BETA1) * grads[i];
                v[i] = AdamW::BETA2 * v[i] + (1.0 - AdamW::BETA2) * grads[i] * grads[i];
                plain[i] -= lr / c1 * m[i] / (v[i].sqrt() / c2.sqrt() + AdamW::EPS);
            }
        }
        let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&plain));
    }

    #[test]
    fn the_variance_head_gives_each_row_the_scalar_formula() {
        let mut rng = StdRng::seed_from_u64(3);
        let (din, dout, rows) = (3, 5, 23);
        let mut net = Mlp::new(din, &[8], dout, VarianceHead::default(), &mut rng).unwrap();
        let b = net.bounds_offset().unwrap();
        // Bounds that differ per dimension, so a mis-repeated bound shows.
        for j in 0..dout {
            net.params_mut()[b + j] = 0.5 - 0.3 * j as f32;
            net.params_mut()[b + dout + j] = -8.0 + j as f32;
        }
        let x: Vec<f32> = (0..rows * din)
            .map(|i| (i as f32 * 0.9).sin() * 4.0)
            .collect();
        let mut ws = Workspace::new(&net, rows);
        net.forward(&x, rows, &mut ws, false);
        for r in 0..rows {
            for j in 0..dout {
                let raw = ws.head_raw[r * 2 * dout + dout + j];
                let (max, min) = (net.params()[b + j], net.params()[b + dout + j]);
                let upper = max - softplus(max - raw);
                let want = min + softplus(upper - min);
                assert_eq!(
                    ws.logvar[r * dout + j].to_bits(),
                    want.to_bits(),
                    "row {r}, dim {j}"
                );
                assert_eq!(ws.mean[r * dout + j], ws.head_raw[r * 2 * dout + j]);
            }
        }
    }

    #[test]
    fn training_steps_reduce_the_loss() {
        let mut rng = StdRng::seed_from_u64(1);
        let mut net = Mlp::new(1, &[16, 16], 1, VarianceHead::default(), &mut rng).unwrap();
        let rows = 32;
        let x: Vec<f32> = (0..rows).map(|i| i as f32 / 8.0 - 2.0).collect();
        let y: Vec<f32> = x.iter().map(|v| v.sin()).collect();
        let mut ws = Workspace::new(&net, rows);
        let mut opt = AdamW::new(net.params().len());
        let first = net.loss_and_grad(&x, &y, rows, 0.01, &mut ws);
        let mut last = first;
        for _ in 0..300 {
            last = net.loss_and_grad(&x, &y, rows, 0.01, &mut ws);
            let decay = net.dense_len();
            opt.step(net.params_mut(), &ws.grads, 1e-2, 1e-4, decay);
        }
        assert!(last < first - 1.0, "{first} → {last}");
        assert!(net.is_finite());
    }

    #[test]
    fn bad_architectures_are_rejected() {
        let mut rng = StdRng::seed_from_u64(0);
        let head = VarianceHead::default();
        assert!(Mlp::new(0, &[4], 1, head, &mut rng).is_err());
        assert!(Mlp::new(2, &[], 1, head, &mut rng).is_err());
        assert!(Mlp::new(2, &[4, 0], 1, head, &mut rng).is_err());
    }
}
