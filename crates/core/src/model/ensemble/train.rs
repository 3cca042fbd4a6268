//! Training one member: bootstrap, minibatches, AdamW steps and the validation loss.

use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};

use super::{Bootstrap, EnsembleConfig, Member};
use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::model::nn::Workspace;

/// The training data as the members see it.
pub(super) struct TrainSet<'a> {
    pub(super) x: &'a [f32],
    pub(super) y: &'a [f32],
    pub(super) input_dim: usize,
    pub(super) output_dim: usize,
    pub(super) train: &'a [usize],
    pub(super) validation: &'a [usize],
}

pub(super) struct MemberOutcome {
    pub(super) steps: usize,
    pub(super) loss: f64,
    pub(super) validation: Option<f64>,
}

impl Member {
    pub(super) fn train(
        &mut self,
        data: &TrainSet<'_>,
        config: &EnsembleConfig,
        seed: u64,
    ) -> MemberOutcome {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut order = bootstrap(data.train, config.bootstrap, &mut rng);
        if order.is_empty() {
            // A Poisson draw can miss every row of a tiny set.
            order = data.train.to_vec();
        }
        let (din, dout) = (data.input_dim, data.output_dim);
        let batch = config
            .batch_size
            .min(order.len().max(data.validation.len()));
        let mut ws = Workspace::new(&self.net, batch);
        let mut xb = vec![0.0f32; batch * din];
        let mut yb = vec![0.0f32; batch * dout];
        let (lr, wd) = (config.learning_rate as f32, config.weight_decay as f32);
        let penalty = config.logvar_penalty as f32;
        let beta = config.nll_beta as f32;
        let decay_len = self.net.dense_len();
        let mut steps = 0;
        let mut last_loss = f64::NAN;
        let mut best: Option<(f64, Vec<f32>)> = None;
        let mut since_best = 0;
        'epochs: for _ in 0..config.epochs {
            order.shuffle(&mut rng);
            let (mut total, mut seen) = (0.0f64, 0usize);
            for rows in order.chunks(batch) {
                if steps >= config.max_steps {
                    if seen > 0 {
                        last_loss = total / seen as f64;
                    }
                    break 'epochs;
                }
                gather(data, rows, &mut xb, &mut yb);
                let loss = self
                    .net
                    .loss_and_grad(&xb, &yb, rows.len(), penalty, beta, &mut ws);
                let nll = loss - self.net.bounds_penalty(penalty);
                self.opt
                    .step(self.net.params_mut(), &ws.grads, lr, wd, decay_len);
                steps += 1;
                total += nll as f64 * rows.len() as f64;
                seen += rows.len();
            }
            last_loss = total / seen.max(1) as f64;
            if !last_loss.is_finite() {
                break;
            }
            if !data.validation.is_empty() {
                let loss = self.evaluate(data, data.validation, &mut ws, &mut xb, &mut yb);
                match &mut best {
                    Some((best_loss, _)) if loss >= *best_loss => {
                        since_best += 1;
                        if since_best >= config.patience {
                            break;
                        }
                    }
                    _ => {
                        best = Some((loss, self.net.params().to_vec()));
                        since_best = 0;
                    }
                }
            }
        }
        let validation = best.map(|(loss, params)| {
            self.net.params_mut().copy_from_slice(&params);
            loss
        });
        MemberOutcome {
            steps,
            loss: last_loss,
            validation,
        }
    }

    /// Mean NLL per row on `rows`, evaluated in batches of the workspace size.
    pub(super) fn evaluate(
        &self,
        data: &TrainSet<'_>,
        rows: &[usize],
        ws: &mut Workspace,
        xb: &mut [f32],
        yb: &mut [f32],
    ) -> f64 {
        let mut total = 0.0f64;
        for chunk in rows.chunks(ws.rows()) {
            gather(data, chunk, xb, yb);
            self.net.forward(xb, chunk.len(), ws, false);
            total += self.net.nll(yb, chunk.len(), ws) as f64 * chunk.len() as f64;
        }
        total / rows.len().max(1) as f64
    }
}

/// Copies rows `rows` of the training set into the batch buffers.
fn gather(data: &TrainSet<'_>, rows: &[usize], xb: &mut [f32], yb: &mut [f32]) {
    let (din, dout) = (data.input_dim, data.output_dim);
    for (b, &r) in rows.iter().enumerate() {
        xb[b * din..(b + 1) * din].copy_from_slice(&data.x[r * din..(r + 1) * din]);
        yb[b * dout..(b + 1) * dout].copy_from_slice(&data.y[r * dout..(r + 1) * dout]);
    }
}

/// A member's training rows (indices into the data, repeated as the bootstrap draws them).
pub(super) fn bootstrap(train: &[usize], kind: Bootstrap, rng: &mut StdRng) -> Vec<usize> {
    match kind {
        Bootstrap::None => train.to_vec(),
        Bootstrap::Resample => (0..train.len())
            .map(|_| train[rng.random_range(0..train.len())])
            .collect(),
        Bootstrap::Poisson => {
            // Knuth's multiplication method; the mean is 1, so a few uniforms per row.
            let limit = (-1.0f64).exp();
            let mut out = Vec::with_capacity(train.len());
            for &row in train {
                let mut p: f64 = rng.random();
                while p > limit {
                    out.push(row);
                    p *= rng.random::<f64>();
                }
            }
            out
        }
    }
}

/// Standardises `values` (`dim` columns) and converts them to `f32`, rejecting values that
/// overflow.
pub(super) fn normalised_f32(
    norm: &Standardizer,
    values: &[f64],
    what: &'static str,
) -> Result<Vec<f32>> {
    let mut buffer = values.to_vec();
    norm.transform(&mut buffer)?;
    let out: Vec<f32> = buffer.iter().map(|&v| v as f32).collect();
    if let Some(index) = out.iter().position(|v| !v.is_finite()) {
        return Err(Error::Numerical {
            what,
            reason: format!("normalised value at index {index} does not fit in f32"),
        });
    }
    Ok(out)
}
