//! A probabilistic ensemble of swish MLPs (PETS, Chua et al. 2018; REFERENCE §4).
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
//! `σ·scale`).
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

use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use super::nn::{AdamW, Mlp, VarianceHead, Workspace, fast_exp};
use super::{FitReport, MemberPredictions, Model, Prediction, Samples, batch_rows};
use crate::data::Standardizer;
use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};
use crate::seed::derive;

/// Rows per prediction chunk: fixed (never derived from the thread count) so that results do
/// not depend on how rayon splits the work.
const PREDICT_CHUNK: usize = 256;

/// Seed streams of the ensemble, mixed with [`EnsembleConfig::seed`].
mod stream {
    pub const INIT: u64 = 0xE5_0001;
    pub const TRAIN: u64 = 0xE5_0002;
    pub const SPLIT: u64 = 0xE5_0003;
}

/// How each member's training set is drawn from the data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Bootstrap {
    /// Every member trains on all rows; diversity comes from initialisation and batch order.
    None,
    /// Every row is repeated a Poisson(1) number of times (the online bootstrap).
    Poisson,
    /// `n` rows drawn with replacement (PETS).
    #[default]
    Resample,
}

/// Options of [`Ensemble`]. The defaults are the PETS variant of REFERENCE §4 sized as the
/// benchmark network (`4 → 200 → 200 → 200 → 6` for the cart-pole).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnsembleConfig {
    /// Number of members `K` (default 5, as PETS).
    pub members: usize,
    /// Widths of the swish hidden layers (default `[200, 200, 200]`, as PETS).
    pub hidden: Vec<usize>,
    /// AdamW learning rate (default 1e-3, as PETS; REFERENCE §4 uses 5e-4 with 7 members).
    pub learning_rate: f64,
    /// Decoupled weight decay of AdamW (default 1e-4, REFERENCE §4).
    pub weight_decay: f64,
    /// Minibatch size (default 64, REFERENCE §4).
    pub batch_size: usize,
    /// Passes over each member's training set per fit (default 50, REFERENCE §4).
    pub epochs: usize,
    /// Cap on gradient steps per member per fit (default 5000, REFERENCE §4).
    pub max_steps: usize,
    /// How members resample the data (default [`Bootstrap::Resample`], PETS).
    pub bootstrap: Bootstrap,
    /// Fraction of rows held out (the same rows for every member) to stop each member early
    /// and keep its best weights; 0 (the default) trains on everything for `epochs`. Ignored
    /// when it would leave either part empty.
    pub validation_fraction: f64,
    /// Epochs without a better held-out loss before a member stops (default 5).
    pub patience: usize,
    /// How the network parameterises the variance (default soft-bounded log-variance, PETS).
    pub variance: VarianceHead,
    /// Weight of `Σ max − Σ min` of the learned log-variance bounds (default 0.01, PETS).
    pub logvar_penalty: f64,
    /// Continue from the current weights when refitting (default `true`).
    pub warm_start: bool,
    /// Seed of initialisation, bootstrap, batch order and validation split.
    pub seed: u64,
}

impl Default for EnsembleConfig {
    fn default() -> Self {
        EnsembleConfig {
            members: 5,
            hidden: vec![200, 200, 200],
            learning_rate: 1e-3,
            weight_decay: 1e-4,
            batch_size: 64,
            epochs: 50,
            max_steps: 5000,
            bootstrap: Bootstrap::default(),
            validation_fraction: 0.0,
            patience: 5,
            variance: VarianceHead::default(),
            logvar_penalty: 0.01,
            warm_start: true,
            seed: 0,
        }
    }
}

impl EnsembleConfig {
    /// Checks every option; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        if self.members == 0 {
            return Err(Error::invalid("members", self.members, "at least 1"));
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(Error::invalid(
                "hidden",
                format!("{:?}", self.hidden),
                "at least one hidden layer, every width at least 1",
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return Err(Error::invalid(
                "learning_rate",
                self.learning_rate,
                "a finite number > 0",
            ));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(Error::invalid(
                "weight_decay",
                self.weight_decay,
                "a finite number >= 0",
            ));
        }
        // AdamW scales the weights by 1 − lr·wd per step: the pair is at fault, not one of them.
        if self.learning_rate * self.weight_decay >= 1.0 {
            return Err(Error::invalid(
                "learning_rate · weight_decay",
                format!(
                    "{} · {} = {}",
                    self.learning_rate,
                    self.weight_decay,
                    self.learning_rate * self.weight_decay
                ),
                "a product < 1 (AdamW's decay multiplies the weights by 1 − learning_rate · weight_decay)",
            ));
        }
        for (name, value) in [
            ("batch_size", self.batch_size),
            ("epochs", self.epochs),
            ("max_steps", self.max_steps),
            ("patience", self.patience),
        ] {
            if value == 0 {
                return Err(Error::invalid(name, value, "at least 1"));
            }
        }
        if !(self.validation_fraction.is_finite() && (0.0..1.0).contains(&self.validation_fraction))
        {
            return Err(Error::invalid(
                "validation_fraction",
                self.validation_fraction,
                "a number in [0, 1)",
            ));
        }
        if !(self.logvar_penalty.is_finite() && self.logvar_penalty >= 0.0) {
            return Err(Error::invalid(
                "logvar_penalty",
                self.logvar_penalty,
                "a finite number >= 0",
            ));
        }
        Ok(())
    }

    /// Parameters of one member for `din` inputs and `dout` outputs (the layout of
    /// [`Mlp::new`]), `None` when the count overflows.
    pub fn member_parameters(&self, din: usize, dout: usize) -> Option<u64> {
        let out = 2 * dout as u64;
        let widths = std::iter::once(din as u64)
            .chain(self.hidden.iter().map(|&h| h as u64))
            .chain(std::iter::once(out));
        let mut total = 0u64;
        let mut previous: Option<u64> = None;
        for w in widths {
            if let Some(p) = previous {
                total = total.checked_add(p.checked_mul(w)?.checked_add(w)?)?;
            }
            previous = Some(w);
        }
        match self.variance {
            VarianceHead::SoftBoundedLogVar => total.checked_add(out),
            VarianceHead::Softplus => Some(total),
        }
    }

    /// A lower bound of the memory a fit on `rows` rows of `din` inputs and `dout` outputs
    /// holds: every member's weights with AdamW's two moments, one member's gradient, and the
    /// training data as `f32` with its row order.
    pub fn footprint(&self, din: usize, dout: usize, rows: usize) -> Footprint {
        let mut f = Footprint::default();
        let hidden = format!("hidden = {:?}", self.hidden);
        match self
            .member_parameters(din, dout)
            .and_then(|p| usize::try_from(p).ok())
        {
            Some(p) => {
                f.add(Need::count(
                    &format!("ensemble members × parameters per member ({hidden})"),
                    &[self.members, p],
                    "parameters (f32 weights and two AdamW moments)",
                    12,
                ));
                f.add(Need::count(
                    &format!("ensemble gradient ({hidden})"),
                    &[p],
                    "parameters",
                    4,
                ));
            }
            None => {
                f.add(Need::bytes(
                    format!(
                        "ensemble parameters per member ({hidden}, {din} inputs, {dout} outputs)"
                    ),
                    None,
                ));
            }
        }
        let row = (din + dout) * 4 + 8;
        f.add(Need::count("ensemble training rows", &[rows], "rows", row));
        f
    }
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

/// Prediction buffers kept between calls: a planner predicts a few hundred rows a hundred
/// times per step, and fresh megabyte-sized buffers each time cost page faults and zeroing
/// (≈ 14 % of an MPC step). Buffers are per chunk and fully overwritten before they are
/// read, so reuse cannot change a result.
#[derive(Default)]
struct ScratchPool(std::sync::Mutex<Vec<Scratch>>);

impl ScratchPool {
    fn take(&self, net: &Mlp, members: usize) -> Scratch {
        let reused = self.0.lock().ok().and_then(|mut pool| pool.pop());
        match reused {
            Some(s) if s.fits(net, members) => s,
            _ => Scratch::new(net, members, PREDICT_CHUNK),
        }
    }

    fn give(&self, scratch: Scratch) {
        if let Ok(mut pool) = self.0.lock() {
            pool.push(scratch);
        }
    }

    fn clear(&self) {
        if let Ok(mut pool) = self.0.lock() {
            pool.clear();
        }
    }
}

impl Clone for ScratchPool {
    fn clone(&self) -> Self {
        ScratchPool::default()
    }
}

impl PartialEq for ScratchPool {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for ScratchPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ScratchPool")
    }
}

/// A pooled [`Scratch`] that goes back to its pool when dropped.
struct Pooled<'a> {
    pool: &'a ScratchPool,
    scratch: Option<Scratch>,
}

impl Drop for Pooled<'_> {
    fn drop(&mut self) {
        if let Some(s) = self.scratch.take() {
            self.pool.give(s);
        }
    }
}

/// The training data as the members see it.
struct TrainSet<'a> {
    x: &'a [f32],
    y: &'a [f32],
    input_dim: usize,
    output_dim: usize,
    train: &'a [usize],
    validation: &'a [usize],
}

struct MemberOutcome {
    steps: usize,
    loss: f64,
    validation: Option<f64>,
}

impl Ensemble {
    /// An unfitted ensemble; the options are validated here.
    pub fn new(config: EnsembleConfig) -> Result<Self> {
        config.validate()?;
        // The smallest network these settings can build (one input, one output, no data):
        // refusing it here keeps `members`/`hidden` too large for this machine from growing
        // memory until the first fit aborts.
        config.footprint(1, 1, 0).check()?;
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

    fn fresh_members(&self, input_dim: usize, output_dim: usize) -> Result<Vec<Member>> {
        (0..self.config.members)
            .map(|k| {
                let seed = derive(derive(self.config.seed, stream::INIT), k as u64);
                let net = Mlp::new(
                    input_dim,
                    &self.config.hidden,
                    output_dim,
                    self.config.variance,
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
            for (dst, lv) in vars.iter_mut().zip(&ws.logvar[..r * d]) {
                // The log-variance is bounded, so the f32 exponential cannot overflow.
                *dst = fast_exp(*lv) as f64;
            }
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
    }
}

/// Workspaces per member in a prediction's scratch: one per half of a chunk's rows.
const HALVES: usize = 2;
/// A chunk splits its rows in halves across members' tasks from this many rows a half.
const MIN_HALF_ROWS: usize = 16;

/// Per-task buffers for prediction, sized for one chunk.
struct Scratch {
    x: Vec<f32>,
    /// One workspace; [`HALVES`] per member once the scratch has served a call whose members
    /// run side by side.
    ws: Vec<Workspace>,
    stride: usize,
    /// Per member, its means and its aleatoric variances (`stride` each).
    means: Vec<f64>,
    variances: Vec<f64>,
}

impl Scratch {
    fn new(net: &Mlp, members: usize, rows: usize) -> Self {
        let chunk = rows.clamp(1, PREDICT_CHUNK);
        let stride = chunk * net.output_dim();
        Scratch {
            x: vec![0.0; chunk * net.input_dim()],
            ws: vec![Workspace::new(net, chunk)],
            stride,
            means: vec![0.0; members * stride],
            variances: vec![0.0; members * stride],
        }
    }

    /// Whether this buffer serves `members` copies of `net`'s shape.
    fn fits(&self, net: &Mlp, members: usize) -> bool {
        !self.ws.is_empty()
            && self.ws.iter().all(|ws| ws.fits(net, PREDICT_CHUNK))
            && self.x.len() == PREDICT_CHUNK * net.input_dim()
            && self.stride == PREDICT_CHUNK * net.output_dim()
            && self.means.len() == members * self.stride
    }

    fn normalise(&mut self, norm: &Standardizer, x: &[f64]) {
        let d = norm.dim();
        for (row, dst) in x.chunks_exact(d).zip(self.x.chunks_exact_mut(d)) {
            for (((v, out), m), s) in row.iter().zip(dst).zip(norm.mean()).zip(norm.scale()) {
                *out = ((v - m) / s) as f32;
            }
        }
    }
}

impl Member {
    fn train(&mut self, data: &TrainSet<'_>, config: &EnsembleConfig, seed: u64) -> MemberOutcome {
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
                    .loss_and_grad(&xb, &yb, rows.len(), penalty, &mut ws);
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
    fn evaluate(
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
fn bootstrap(train: &[usize], kind: Bootstrap, rng: &mut StdRng) -> Vec<usize> {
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
fn normalised_f32(norm: &Standardizer, values: &[f64], what: &'static str) -> Result<Vec<f32>> {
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

    fn fit(&mut self, data: Samples<'_>) -> Result<FitReport> {
        let start = Instant::now();
        let (din, dout, n) = (data.input_dim(), data.output_dim(), data.len());
        self.config.footprint(din, dout, n).check()?;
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
        self.fitted = Some(Fitted { inputs, targets });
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
                            for i in 0..n {
                                let j = i % dout;
                                let ws = &scratch.ws[0];
                                mean[i] = ws.mean[i] as f64 * scale[j] + shift[j];
                                std[i] = fast_exp(0.5 * ws.logvar[i]) as f64 * scale[j];
                            }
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

#[cfg(test)]
mod tests {
    use super::*;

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
