//! A probabilistic ensemble of swish MLPs (PETS, Chua et al. 2018).
//!
//! Each of the `K` members predicts a Gaussian `N(μₖ(z), σₖ²(z))` over the normalised change
//! of state and is trained by minimising the Gaussian negative log-likelihood (summed over
//! output dimensions, averaged over a minibatch) with AdamW. The ensemble reports
//!
//! * mean `μ = (1/K) Σ μₖ`,
//! * epistemic std `σ_ep = sqrt((1/K) Σ (μₖ − μ)²)`, the spread of the member means,
//! * aleatoric std `σ_al = sqrt((1/K) Σ σₖ²)`, the members' average noise,
//!
//! all in the caller's units: inputs are standardised and targets are standardised before
//! training, and predictions undo the target standardisation (`μ·scale + shift`,
//! `σ·scale`). An output whose every training target is the same value is predicted as
//! that value with no epistemic spread (its aleatoric std stays the members'), since the data
//! give no sign that anything moves it.
//!
//! Members train in parallel (one rayon task per member, each with its own seeded stream and
//! sequential matrix products), and prediction splits rows into fixed-size chunks, so results
//! are bit-identical for the same seed whatever the number of threads.
//!
//! **Warm start**: by default a refit continues from the current weights and optimiser state
//! (the standardisation is refitted on the new data), as PETS and MBPO do between episodes;
//! set [`EnsembleConfig::warm_start`] to `false` to reinitialise every fit. A fit that fails
//! leaves the model as it was.
//!
//! # Example
//! ```
//! use rfx_core::{Ensemble, EnsembleConfig, Model, Samples};
//!
//! let x: Vec<f64> = (0..128).map(|i| -2.0 + 4.0 * i as f64 / 127.0).collect();
//! let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
//! let mut model = Ensemble::new(EnsembleConfig {
//!     members: 3,
//!     hidden: vec![32, 32],
//!     learning_rate: 3e-3,
//!     epochs: 150,
//!     ..EnsembleConfig::default()
//! })?;
//! let report = model.fit(Samples::new(&x, &y, 1, 1)?)?;
//! assert_eq!(report.samples, 128);
//!
//! let p = model.predict(&[0.5, 6.0])?;
//! assert!((p.mean[0] - 0.5f64.sin()).abs() < 0.15);
//! // Far from the data the members disagree.
//! assert!(p.epistemic_std[1] > p.epistemic_std[0]);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use std::time::Instant;

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rayon::prelude::*;

use super::exp::fast_exp;
use super::nn::{AdamW, Mlp, Workspace};
use super::{FitReport, MemberPredictions, Model, Prediction, Samples, batch_rows};
use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::seed::derive;

mod config;
mod scratch;
mod train;

pub use self::config::{Bootstrap, EnsembleConfig};
use self::scratch::{HALVES, MIN_HALF_ROWS, Pooled, Scratch, ScratchPool};
use self::train::{MemberOutcome, TrainSet, normalised_f32};

/// Rows per prediction chunk: fixed (never derived from the thread count) so that results do
/// not depend on how rayon splits the work.
const PREDICT_CHUNK: usize = 256;

/// Seed streams of the ensemble, mixed with [`EnsembleConfig::seed`].
mod stream {
    pub const INIT: u64 = 0xE5_0001;
    pub const TRAIN: u64 = 0xE5_0002;
    pub const SPLIT: u64 = 0xE5_0003;
}

/// One network and its optimiser state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Member {
    net: Mlp,
    opt: AdamW,
}

/// What the normalisation and dimensions of a fitted ensemble are.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Fitted {
    inputs: Standardizer,
    targets: Standardizer,
    /// Outputs whose every training target was the same value (a Reacher's target position,
    /// which no action moves): predicted as that value, with no epistemic spread, so that
    /// exploration neither seeks information nor hallucinates drift where the data show none.
    #[serde(default)]
    constant: Vec<bool>,
}

impl Fitted {
    /// Sets the constant outputs of row-major `rows` (`constant.len()` wide) to `value(j)`;
    /// off the per-element loops, and nothing to do for the usual fit without one.
    fn fix_constant(&self, rows: &mut [f64], value: impl Fn(usize) -> f64) {
        let d = self.constant.len();
        if d == 0 || !self.constant.contains(&true) {
            return;
        }
        for row in rows.chunks_exact_mut(d) {
            for (j, v) in row.iter_mut().enumerate() {
                if self.constant[j] {
                    *v = value(j);
                }
            }
        }
    }
}

/// Per output column of `targets` (`dim` wide, row-major), whether every value is the same.
fn constant_columns(targets: &[f64], dim: usize) -> Vec<bool> {
    let mut first = targets.chunks_exact(dim);
    let Some(head) = first.next() else {
        return vec![false; dim];
    };
    let mut same = vec![true; dim];
    for row in first {
        for ((s, x), h) in same.iter_mut().zip(row).zip(head) {
            *s &= x == h;
        }
    }
    same
}

/// A probabilistic ensemble of MLPs; see the [module documentation](self).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Ensemble {
    config: EnsembleConfig,
    members: Vec<Member>,
    fitted: Option<Fitted>,
    /// Number of successful fits, mixed into the training streams so that successive fits
    /// see fresh batch orders.
    fits: u64,
    #[serde(skip)]
    scratch: ScratchPool,
}

impl Ensemble {
    /// An unfitted ensemble; the options are validated here.
    pub fn new(config: EnsembleConfig) -> Result<Self> {
        config.validate()?;
        // The smallest network these settings can build (one input, one output, no data):
        // refusing it here keeps `members`/`hidden` too large for this machine from growing
        // memory until the first fit aborts.
        config.footprint(0, 1, 1).check()?;
        Ok(Ensemble {
            config,
            members: Vec::new(),
            fitted: None,
            fits: 0,
            scratch: ScratchPool::default(),
        })
    }

    /// The options.
    pub fn config(&self) -> &EnsembleConfig {
        &self.config
    }

    /// Successful fits so far.
    pub fn fits(&self) -> u64 {
        self.fits
    }

    fn fitted(&self) -> Result<&Fitted> {
        self.fitted
            .as_ref()
            .ok_or(Error::NotFitted { model: "ensemble" })
    }

    /// The ensemble before any data, for `input_dim` inputs and `output_dim` outputs: the
    /// members a first fit starts from (drawn from the seed) behind identity normalisers, so
    /// it predicts in raw units what the untrained networks output. The reference's curves
    /// start at this model (their episode 0).
    pub fn untrained(&self, input_dim: usize, output_dim: usize) -> Result<Ensemble> {
        self.config.footprint(0, input_dim, output_dim).check()?;
        Ok(Ensemble {
            config: self.config.clone(),
            members: self.fresh_members(input_dim, output_dim)?,
            fitted: Some(Fitted {
                inputs: Standardizer::identity(input_dim),
                targets: Standardizer::identity(output_dim),
                constant: Vec::new(),
            }),
            fits: 0,
            scratch: ScratchPool::default(),
        })
    }

    fn fresh_members(&self, input_dim: usize, output_dim: usize) -> Result<Vec<Member>> {
        (0..self.config.members)
            .map(|k| {
                let seed = derive(derive(self.config.seed, stream::INIT), k as u64);
                let net = Mlp::with_init(
                    input_dim,
                    &self.config.hidden,
                    output_dim,
                    self.config.variance,
                    self.config.init,
                    &mut StdRng::seed_from_u64(seed),
                )?;
                let opt = AdamW::new(net.params().len());
                Ok(Member { net, opt })
            })
            .collect()
    }

    /// Predicts chunk `x` (`rows × input_dim`) through every member into the output slices.
    /// `members_in_parallel` (for a call whose rows fill one chunk, which would otherwise use
    /// one thread) runs the members, each in two halves of its rows, side by side: every task
    /// writes its own slots and the reduction runs in member order after, so the bits are
    /// the same either way.
    #[allow(clippy::too_many_arguments)]
    fn predict_chunk(
        &self,
        fitted: &Fitted,
        scratch: &mut Scratch,
        x: &[f64],
        mean: &mut [f64],
        epistemic: &mut [f64],
        aleatoric: &mut [f64],
        members_in_parallel: bool,
    ) {
        let d = fitted.targets.dim();
        let n = mean.len();
        let rows = n / d;
        scratch.normalise(&fitted.inputs, x);
        let k = self.members.len();
        let Scratch {
            x: xs,
            ws,
            stride,
            means,
            variances,
        } = scratch;
        let stride = *stride;
        let din = fitted.inputs.dim();
        // Rows `x` of one member through `ws`, into that member's `means` / `variances`.
        let one = |member: &Member,
                   x: &[f32],
                   ws: &mut Workspace,
                   means: &mut [f64],
                   vars: &mut [f64]| {
            let r = x.len() / din.max(1);
            member.net.forward(x, r, ws, false);
            for (dst, src) in means.iter_mut().zip(&ws.mean[..r * d]) {
                *dst = *src as f64;
            }
            // The log-variance is bounded, so the f32 exponential cannot overflow.
            pulp::Arch::new().dispatch(Variances {
                logvar: &ws.logvar[..r * d],
                out: vars,
            });
        };
        if members_in_parallel {
            // The first parallel call of a pooled scratch grows its workspaces to one per
            // task; the chunked path, which runs members one after another, keeps one.
            if let (Some(first), Some(member)) = (ws.first(), self.members.first()) {
                let chunk = first.rows();
                ws.resize_with(k * HALVES, || Workspace::new(&member.net, chunk));
            }
            // Each member's rows in halves, so that 5 members on 2 threads make 10 tasks
            // rather than 3 rounds of 2. Rows are independent, so the bits do not change.
            let halves = if rows >= 2 * MIN_HALF_ROWS { HALVES } else { 1 };
            let half = rows.div_ceil(halves);
            self.members
                .par_iter()
                .zip(ws.par_chunks_mut(HALVES))
                .zip(
                    means
                        .par_chunks_mut(stride)
                        .zip(variances.par_chunks_mut(stride)),
                )
                .for_each(|((member, wss), (means, vars))| {
                    xs[..rows * din]
                        .par_chunks(half * din)
                        .zip(wss.par_iter_mut())
                        .zip(
                            means[..n]
                                .par_chunks_mut(half * d)
                                .zip(vars[..n].par_chunks_mut(half * d)),
                        )
                        .for_each(|((x, ws), (m, v))| one(member, x, ws, m, v));
                });
        } else if let Some(shared) = ws.first_mut() {
            // One after another, through one workspace: it stays in cache.
            for (member, (m, v)) in self
                .members
                .iter()
                .zip(means.chunks_mut(stride).zip(variances.chunks_mut(stride)))
            {
                one(member, &xs[..rows * din], shared, &mut m[..n], &mut v[..n]);
            }
        }
        let (shift, scale) = (fitted.targets.mean(), fitted.targets.scale());
        let inv_k = 1.0 / k as f64;
        for i in 0..n {
            let member_means = (0..k).map(|m| means[m * stride + i]);
            let mu = member_means.clone().sum::<f64>() * inv_k;
            let spread = member_means.map(|v| (v - mu) * (v - mu)).sum::<f64>() * inv_k;
            let var_sum = (0..k).fold(0.0, |acc, m| acc + variances[m * stride + i]);
            let j = i % d;
            mean[i] = mu * scale[j] + shift[j];
            epistemic[i] = spread.sqrt() * scale[j];
            aleatoric[i] = (var_sum * inv_k).sqrt() * scale[j];
        }
        fitted.fix_constant(mean, |j| shift[j]);
        fitted.fix_constant(epistemic, |_| 0.0);
    }
}

impl Model for Ensemble {
    fn name(&self) -> &'static str {
        "ensemble"
    }

    fn input_dim(&self) -> Option<usize> {
        self.fitted.as_ref().map(|f| f.inputs.dim())
    }

    fn output_dim(&self) -> Option<usize> {
        self.fitted.as_ref().map(|f| f.targets.dim())
    }

    fn input_scaling(&self) -> Option<(&[f64], &[f64])> {
        self.fitted
            .as_ref()
            .map(|f| (f.inputs.mean(), f.inputs.scale()))
    }

    fn output_scale(&self) -> Option<&[f64]> {
        self.fitted.as_ref().map(|f| f.targets.scale())
    }

    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport> {
        let start = Instant::now();
        let (din, dout, n) = (data.input_dim(), data.output_dim(), data.len());
        self.config.footprint(n, din, dout).check()?;
        let inputs = Standardizer::fit(data.inputs(), din)?;
        let targets = Standardizer::fit(data.targets(), dout)?;
        let x = normalised_f32(&inputs, data.inputs(), "ensemble inputs")?;
        let y = normalised_f32(&targets, data.targets(), "ensemble targets")?;

        let mut order: Vec<usize> = (0..n).collect();
        let mut held_out = (self.config.validation_fraction * n as f64).floor() as usize;
        if held_out >= n {
            held_out = 0;
        }
        if held_out > 0 {
            let seed = derive(derive(self.config.seed, stream::SPLIT), self.fits);
            order.shuffle(&mut StdRng::seed_from_u64(seed));
        }
        let (validation, train) = order.split_at(held_out);
        let set = TrainSet {
            x: &x,
            y: &y,
            input_dim: din,
            output_dim: dout,
            train,
            validation,
        };

        let warm = self.config.warm_start
            && self.input_dim() == Some(din)
            && self.output_dim() == Some(dout)
            && self.members.len() == self.config.members;
        // Train copies, so that a failed fit leaves the model untouched.
        let mut members = if warm {
            self.members.clone()
        } else {
            self.fresh_members(din, dout)?
        };
        let config = &self.config;
        let train_stream = derive(derive(config.seed, stream::TRAIN), self.fits);
        let outcomes: Vec<MemberOutcome> = members
            .par_iter_mut()
            .enumerate()
            .map(|(k, member)| member.train(&set, config, derive(train_stream, k as u64)))
            .collect();
        for (k, (member, outcome)) in members.iter().zip(&outcomes).enumerate() {
            if !outcome.loss.is_finite() || !member.net.is_finite() {
                return Err(Error::Numerical {
                    what: "ensemble fit",
                    reason: format!(
                        "member {k} diverged (training loss {}); try a smaller learning rate",
                        outcome.loss
                    ),
                });
            }
        }
        let k = outcomes.len() as f64;
        let loss = outcomes.iter().map(|o| o.loss).sum::<f64>() / k;
        let validation_loss = (!validation.is_empty())
            .then(|| outcomes.iter().filter_map(|o| o.validation).sum::<f64>() / k);
        let iterations = outcomes.iter().map(|o| o.steps).max().unwrap_or(0);

        self.members = members;
        let constant = constant_columns(data.targets(), dout);
        self.fitted = Some(Fitted {
            inputs,
            targets,
            constant,
        });
        self.scratch.clear();
        self.fits += 1;
        Ok(FitReport {
            samples: n,
            loss,
            validation_loss,
            iterations,
            incremental: warm,
            jitter: 0.0,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    fn predict_into(&self, inputs: &[f64], out: &mut Prediction) -> Result<()> {
        let (rows, din) = batch_rows("ensemble", self.input_dim(), inputs)?;
        let fitted = self.fitted()?;
        let dout = fitted.targets.dim();
        out.resize(rows, dout);
        let Some(first) = self.members.first() else {
            return Err(Error::NotFitted { model: "ensemble" });
        };
        if rows == 0 {
            return Ok(());
        }
        let k = self.members.len();
        // A call whose rows fill one chunk has nothing to split but its members.
        let one_chunk = rows <= PREDICT_CHUNK && rayon::current_num_threads() > 1;
        inputs
            .par_chunks(PREDICT_CHUNK * din)
            .zip(out.mean.par_chunks_mut(PREDICT_CHUNK * dout))
            .zip(out.epistemic_std.par_chunks_mut(PREDICT_CHUNK * dout))
            .zip(out.aleatoric_std.par_chunks_mut(PREDICT_CHUNK * dout))
            .for_each_init(
                || Pooled {
                    pool: &self.scratch,
                    scratch: Some(self.scratch.take(&first.net, k)),
                },
                |pooled, (((x, mean), ep), al)| {
                    if let Some(scratch) = pooled.scratch.as_mut() {
                        self.predict_chunk(fitted, scratch, x, mean, ep, al, one_chunk);
                    }
                },
            );
        out.check_finite("ensemble")
    }

    /// Analytic: the average of the members' mean-head Jacobians (each in f32, as their
    /// forward pass), summed in f64 as the predicted mean is.
    fn mean_jacobian_into(&self, inputs: &[f64], out: &mut Vec<f64>) -> Result<()> {
        let (rows, din) = batch_rows("ensemble", self.input_dim(), inputs)?;
        let fitted = self.fitted()?;
        let dout = fitted.targets.dim();
        let Some(first) = self.members.first() else {
            return Err(Error::NotFitted { model: "ensemble" });
        };
        out.clear();
        out.resize(rows * dout * din, 0.0);
        if rows == 0 {
            return Ok(());
        }
        let k = self.members.len();
        let (x_scale, y_scale) = (fitted.inputs.scale(), fitted.targets.scale());
        let block = dout * din;
        inputs
            .par_chunks(PREDICT_CHUNK * din)
            .zip(out.par_chunks_mut(PREDICT_CHUNK * block))
            .for_each_init(
                || {
                    let pooled = Pooled {
                        pool: &self.scratch,
                        scratch: Some(self.scratch.take(&first.net, k)),
                    };
                    (pooled, vec![0.0f32; PREDICT_CHUNK * block])
                },
                |(pooled, member_jac), (x, jac)| {
                    let Some(scratch) = pooled.scratch.as_mut() else {
                        return;
                    };
                    let member_jac = &mut member_jac[..jac.len()];
                    scratch.normalise(&fitted.inputs, x);
                    for member in &self.members {
                        let net = &member.net;
                        net.mean_jacobian(
                            &scratch.x,
                            x.len() / din,
                            &mut scratch.ws[0],
                            member_jac,
                        );
                        for (acc, g) in jac.iter_mut().zip(member_jac.iter()) {
                            *acc += *g as f64;
                        }
                    }
                    // μ = (1/K) Σ μ̃ₖ(x̃) σ_y + m_y with x̃ = (x − m_x) / σ_x.
                    for (i, g) in jac.iter_mut().enumerate() {
                        let (j, kk) = ((i / din) % dout, i % din);
                        *g = *g / k as f64 * y_scale[j] / x_scale[kk];
                    }
                    // Rows of `dout × din`: a constant output's derivatives are zero.
                    if fitted.constant.contains(&true) {
                        for (i, g) in jac.iter_mut().enumerate() {
                            if fitted.constant[(i / din) % dout] {
                                *g = 0.0;
                            }
                        }
                    }
                },
            );
        super::gp::check_jacobian("ensemble", out)
    }

    fn members(&self) -> usize {
        self.config.members
    }

    fn predict_members_into(&self, inputs: &[f64], out: &mut MemberPredictions) -> Result<()> {
        let (rows, din) = batch_rows("ensemble", self.input_dim(), inputs)?;
        let fitted = self.fitted()?;
        let dout = fitted.targets.dim();
        out.resize(self.members.len(), rows, dout);
        if rows == 0 {
            return Ok(());
        }
        let (shift, scale) = (fitted.targets.mean(), fitted.targets.scale());
        out.mean
            .par_chunks_mut(rows * dout)
            .zip(out.std.par_chunks_mut(rows * dout))
            .zip(self.members.par_iter())
            .for_each(|((means, stds), member)| {
                inputs
                    .par_chunks(PREDICT_CHUNK * din)
                    .zip(means.par_chunks_mut(PREDICT_CHUNK * dout))
                    .zip(stds.par_chunks_mut(PREDICT_CHUNK * dout))
                    .for_each_init(
                        || Scratch::new(&member.net, 1, rows),
                        |scratch, ((x, mean), std)| {
                            scratch.normalise(&fitted.inputs, x);
                            let n = mean.len();
                            member
                                .net
                                .forward(&scratch.x, n / dout, &mut scratch.ws[0], false);
                            pulp::Arch::new().dispatch(Denormalise {
                                ws: &scratch.ws[0],
                                scale,
                                shift,
                                mean,
                                std,
                            });
                            fitted.fix_constant(mean, |j| shift[j]);
                        },
                    );
            });
        for values in [&out.mean, &out.std] {
            if let Some(index) = values.iter().position(|v| !v.is_finite()) {
                return Err(Error::Numerical {
                    what: "ensemble",
                    reason: format!("member prediction at index {index} is not finite"),
                });
            }
        }
        Ok(())
    }
}

/// `out = e^lv` in f64, under pulp's dispatch (the exponential's multiply-adds are fused
/// there, a library call outside it).
struct Variances<'a> {
    logvar: &'a [f32],
    out: &'a mut [f64],
}

impl pulp::WithSimd for Variances<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        for (dst, lv) in self.out.iter_mut().zip(self.logvar) {
            *dst = fast_exp(*lv) as f64;
        }
    }
}

/// One member's normalised mean and log-variance to raw units: `mean = μ scale + shift`,
/// `std = e^(lv/2) scale`, per output dimension (`scale.len()` of them per row).
struct Denormalise<'a> {
    ws: &'a Workspace,
    scale: &'a [f64],
    shift: &'a [f64],
    mean: &'a mut [f64],
    std: &'a mut [f64],
}

impl pulp::WithSimd for Denormalise<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let dout = self.scale.len();
        if dout == 0 {
            return;
        }
        let rows = self
            .mean
            .chunks_exact_mut(dout)
            .zip(self.std.chunks_exact_mut(dout))
            .zip(self.ws.mean.chunks_exact(dout))
            .zip(self.ws.logvar.chunks_exact(dout));
        for (((mean, std), mu), lv) in rows {
            for j in 0..dout {
                mean[j] = mu[j] as f64 * self.scale[j] + self.shift[j];
                std[j] = fast_exp(0.5 * lv[j]) as f64 * self.scale[j];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::train::bootstrap;
    use super::*;
    use crate::model::MemberPredictions;

    #[test]
    fn an_output_the_data_never_move_is_predicted_exactly_with_no_spread() {
        // Output 0 follows sin(x); output 1 is 0.25 in every training row.
        let x: Vec<f64> = (0..64).map(|i| -2.0 + 4.0 * i as f64 / 63.0).collect();
        let y: Vec<f64> = x.iter().flat_map(|v| [v.sin(), 0.25]).collect();
        let mut model = Ensemble::new(EnsembleConfig {
            members: 3,
            hidden: vec![16, 16],
            epochs: 20,
            ..EnsembleConfig::default()
        })
        .unwrap();
        model.fit(Samples::new(&x, &y, 1, 2).unwrap()).unwrap();
        // Far from the data too: nothing there says output 1 moves.
        let q = [-1.0, 0.3, 40.0];
        let p = model.predict(&q).unwrap();
        for r in 0..3 {
            assert_eq!(p.mean[r * 2 + 1], 0.25);
            assert_eq!(p.epistemic_std[r * 2 + 1], 0.0);
            assert!(p.aleatoric_std[r * 2 + 1] > 0.0);
            assert!(p.epistemic_std[r * 2] > 0.0);
        }
        assert!(
            p.epistemic_std[4] > p.epistemic_std[0],
            "{:?}",
            p.epistemic_std
        );
        let mut members = MemberPredictions::default();
        model.predict_members_into(&q, &mut members).unwrap();
        for m in 0..3 {
            for r in 0..3 {
                assert_eq!(members.member_mean(m, r)[1], 0.25);
            }
        }
        let mut jac = Vec::new();
        model.mean_jacobian_into(&q, &mut jac).unwrap();
        // Rows × outputs × inputs: output 1's derivatives are 0, output 0's not all.
        assert!((0..3).all(|r| jac[r * 2 + 1] == 0.0));
        assert!((0..3).any(|r| jac[r * 2] != 0.0));
        // A refit on data where it moves makes it an ordinary output again.
        let y2: Vec<f64> = x.iter().flat_map(|v| [v.sin(), 0.25 + 0.1 * v]).collect();
        model.fit(Samples::new(&x, &y2, 1, 2).unwrap()).unwrap();
        assert!(model.predict(&q).unwrap().epistemic_std[1] > 0.0);
    }

    #[test]
    fn defaults_are_valid_and_round_trip_through_serde() {
        let config = EnsembleConfig::default();
        config.validate().unwrap();
        let json = serde_json::to_string(&config).unwrap();
        assert_eq!(
            serde_json::from_str::<EnsembleConfig>(&json).unwrap(),
            config
        );
        let partial: EnsembleConfig = serde_json::from_str(r#"{"members": 2}"#).unwrap();
        assert_eq!(partial.members, 2);
        assert!(serde_json::from_str::<EnsembleConfig>(r#"{"member": 2}"#).is_err());
    }

    #[test]
    fn poisson_bootstrap_repeats_rows_about_once_on_average() {
        let rows: Vec<usize> = (0..4000).collect();
        let mut rng = StdRng::seed_from_u64(5);
        let drawn = bootstrap(&rows, Bootstrap::Poisson, &mut rng);
        let ratio = drawn.len() as f64 / rows.len() as f64;
        assert!((ratio - 1.0).abs() < 0.05, "{ratio}");
        let missing = rows.len() - {
            let mut d = drawn.clone();
            d.dedup();
            d.len()
        };
        // P(Poisson(1) = 0) = e⁻¹ ≈ 0.368.
        let fraction = missing as f64 / rows.len() as f64;
        assert!((fraction - 0.368).abs() < 0.03, "{fraction}");
    }

    #[test]
    fn serialised_model_predicts_the_same() {
        let x: Vec<f64> = (0..40).map(|i| i as f64 / 10.0).collect();
        let y: Vec<f64> = x.iter().map(|v| v * v).collect();
        let mut model = Ensemble::new(EnsembleConfig {
            members: 2,
            hidden: vec![8],
            epochs: 3,
            ..Default::default()
        })
        .unwrap();
        model.fit(Samples::new(&x, &y, 1, 1).unwrap()).unwrap();
        let json = serde_json::to_string(&model).unwrap();
        let back: Ensemble = serde_json::from_str(&json).unwrap();
        assert_eq!(back.predict(&x).unwrap(), model.predict(&x).unwrap());
    }
}
