//! GP hyperparameters: the settings they start from and are bounded by, their validation, the
//! negative log marginal likelihood with its analytic gradient, and its optimisation per output
//! on a seeded subset.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rayon::prelude::*;

use super::factor::{factor_gram, gram, solve_alpha};
use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};
use crate::model::kernel::{Kernel, KernelKind, sq_dist};
use crate::model::linalg;
use crate::model::optim::{LbfgsConfig, minimize};
use crate::seed;

/// Settings of an exact GP. All hyperparameters are in normalised units (inputs and targets
/// standardised to zero mean and unit variance).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct GpConfig {
    /// Kernel family.
    pub kernel: KernelKind,
    /// Initial lengthscale of every input dimension.
    pub initial_lengthscale: f64,
    /// Initial signal variance.
    pub initial_variance: f64,
    /// Initial (or, with `learn_noise = false`, fixed) noise variance.
    pub noise_variance: f64,
    /// Fit the noise variance with the kernel's hyperparameters.
    pub learn_noise: bool,
    /// Re-optimise the hyperparameters on every `optimize_every`-th fit (1: every fit; 0:
    /// never, keep the initial values). Fits in between keep the hyperparameters and extend
    /// the factor when the data only grew.
    pub optimize_every: usize,
    /// Re-optimise only while the training set holds at most this many points (0: no
    /// limit; the first fit always optimises). Later fits keep the hyperparameters; the
    /// exact GP also keeps its normalisation and extends its factor, so its posterior
    /// variance can only fall as data arrives (see `docs/models.md`, "GP hyperparameters
    /// during exploration").
    pub optimize_until: usize,
    /// Extra starts of each optimisation besides the previous fit's hyperparameters: start
    /// `k` (1-based) has every lengthscale and the signal variance at `10^(k−1)` times their
    /// initial values (clamped to the bounds); the lowest negative log marginal likelihood
    /// wins. Warm starts alone follow the optimum they found on less data and miss better
    /// ones that appear as the data spreads.
    pub restarts: usize,
    /// Largest number of points the marginal likelihood is optimised on; larger sets use a
    /// seeded random subset (the final posterior always uses every point).
    pub max_optimization_points: usize,
    /// The optimiser's settings.
    pub optimizer: LbfgsConfig,
    /// Bounds on each lengthscale.
    pub lengthscale_bounds: (f64, f64),
    /// Bounds on the signal variance.
    pub variance_bounds: (f64, f64),
    /// Bounds on the noise variance (normalised units). The default floor, 10⁻⁴ (a noise std
    /// of 1 % of the targets'), keeps the likelihood from treating simulator data as exact:
    /// at the old 10⁻⁸ floor, exploring GPs on the pendulum swung between hyperparameters
    /// that extrapolated wildly (RESULTS.md, "GP hyperparameters during exploration").
    pub noise_bounds: (f64, f64),
    /// Largest jitter added to the diagonal, relative to the signal variance, before a kernel
    /// matrix is declared not positive definite.
    pub max_jitter: f64,
    /// Seed of the optimisation subset (an explorer mixes it with the run's seed:
    /// [`ModelSpec::for_run`](crate::model::ModelSpec::for_run)).
    pub seed: u64,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            kernel: KernelKind::Rbf,
            initial_lengthscale: 1.0,
            initial_variance: 1.0,
            noise_variance: 1e-2,
            learn_noise: true,
            optimize_every: 1,
            optimize_until: 0,
            restarts: 2,
            max_optimization_points: 1000,
            optimizer: LbfgsConfig {
                max_iterations: 60,
                gradient_tolerance: 1e-4,
                relative_tolerance: 1e-6,
                ..Default::default()
            },
            lengthscale_bounds: (1e-2, 1e3),
            variance_bounds: (1e-3, 1e3),
            noise_bounds: (1e-4, 10.0),
            max_jitter: 1e-3,
            seed: 0,
        }
    }
}

/// Starts beyond this scale the initial values past any sensible bound (10¹⁰).
const MAX_RESTARTS: usize = 10;

fn check_range(name: &str, (lo, hi): (f64, f64)) -> Result<()> {
    if lo.is_finite() && hi.is_finite() && 0.0 < lo && lo <= hi {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("({lo}, {hi})"),
            "finite bounds with 0 < low <= high",
        ))
    }
}

fn check_within(name: &str, value: f64, (lo, hi): (f64, f64)) -> Result<()> {
    if value.is_finite() && lo <= value && value <= hi {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            value,
            format!("a value within its bounds [{lo}, {hi}]"),
        ))
    }
}

impl GpConfig {
    /// Checks every field; an invalid one is an [`Error::InvalidOption`] naming it.
    pub fn validate(&self) -> Result<()> {
        check_range("lengthscale_bounds", self.lengthscale_bounds)?;
        check_range("variance_bounds", self.variance_bounds)?;
        check_range("noise_bounds", self.noise_bounds)?;
        check_within(
            "initial_lengthscale",
            self.initial_lengthscale,
            self.lengthscale_bounds,
        )?;
        check_within(
            "initial_variance",
            self.initial_variance,
            self.variance_bounds,
        )?;
        check_within("noise_variance", self.noise_variance, self.noise_bounds)?;
        if self.restarts > MAX_RESTARTS {
            return Err(Error::invalid(
                "restarts",
                self.restarts,
                format!("at most {MAX_RESTARTS} (start k scales the initial values by 10^(k-1))"),
            ));
        }
        if self.max_optimization_points < 2 {
            return Err(Error::invalid(
                "max_optimization_points",
                self.max_optimization_points,
                "at least 2",
            ));
        }
        if !(self.max_jitter.is_finite() && self.max_jitter >= 0.0) {
            return Err(Error::invalid(
                "max_jitter",
                self.max_jitter,
                "a finite number >= 0",
            ));
        }
        Ok(())
    }
}

impl GpConfig {
    /// A lower bound of the memory an exact GP on `rows` rows of `din` inputs and `dout`
    /// outputs holds: one `rows × rows` Cholesky factor per output, the data (raw and
    /// normalised) and one prediction chunk's cross-kernel.
    pub fn footprint(&self, rows: usize, din: usize, dout: usize) -> Footprint {
        let mut f = Footprint::default();
        f.add(Need::count(
            "gp training rows² × outputs",
            &[rows, rows, dout],
            "kernel entries",
            8,
        ));
        f.add(Need::count(
            "gp training rows",
            &[rows],
            "rows",
            16 * (din + dout),
        ));
        f.add(Need::count(
            "gp training rows × prediction chunk",
            &[rows, super::predict::CHUNK],
            "kernel entries",
            8,
        ));
        f
    }

    /// Whether fit number `fits` (counted from 0) on `rows` points re-optimises the
    /// hyperparameters (`optimize_every`, `optimize_until`).
    pub fn optimization_due(&self, fits: usize, rows: usize) -> bool {
        self.optimize_every > 0
            && fits.is_multiple_of(self.optimize_every)
            && (self.optimize_until == 0 || rows <= self.optimize_until || fits == 0)
    }

    /// The configured starting hyperparameters for `d` inputs.
    pub fn initial_hyperparameters(&self, d: usize) -> Result<Hyperparameters> {
        Ok(Hyperparameters {
            kernel: Kernel::new(
                self.kernel,
                vec![self.initial_lengthscale; d],
                self.initial_variance,
            )?,
            noise_variance: self.noise_variance,
        })
    }
}

/// The hyperparameters of one output's GP.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Hyperparameters {
    /// The kernel, with lengthscales and signal variance.
    pub kernel: Kernel,
    /// Observation-noise variance.
    pub noise_variance: f64,
}

/// Checks hyperparameters supplied by a caller.
pub(crate) fn validate_hyperparameters(hyper: &[Hyperparameters]) -> Result<()> {
    for h in hyper {
        Kernel::new(
            h.kernel.kind,
            h.kernel.lengthscales.clone(),
            h.kernel.variance,
        )?;
        if !(h.noise_variance.is_finite() && h.noise_variance > 0.0) {
            return Err(Error::invalid(
                "gp noise_variance",
                h.noise_variance,
                "a finite number > 0",
            ));
        }
    }
    Ok(())
}

/// The kept hyperparameters when they match `outputs` GPs on `d` inputs of the configured
/// kernel, else the configured start.
pub(crate) fn hyperparameters_for(
    config: &GpConfig,
    kept: Vec<Hyperparameters>,
    d: usize,
    outputs: usize,
) -> Result<Vec<Hyperparameters>> {
    let compatible = kept.len() == outputs
        && kept
            .iter()
            .all(|h| h.kernel.dim() == d && h.kernel.kind == config.kernel);
    if compatible {
        return Ok(kept);
    }
    (0..outputs)
        .map(|_| config.initial_hyperparameters(d))
        .collect()
}

/// Re-optimises every output's hyperparameters, in parallel, on the seeded subset of fit
/// number `fit`; `y` holds one column of `n` normalised targets per output. Returns the new
/// hyperparameters and the largest iteration count of an output (summed over its starts).
pub(crate) fn optimize_outputs(
    config: &GpConfig,
    hyper: &[Hyperparameters],
    x: &[f64],
    d: usize,
    y: &[f64],
    fit: usize,
) -> Result<(Vec<Hyperparameters>, usize)> {
    let n = x.len() / d;
    let subset = subset_rows(
        n,
        config.max_optimization_points,
        seed::derive(config.seed, fit as u64),
    );
    let xs: Vec<f64> = subset
        .iter()
        .flat_map(|&i| x[i * d..(i + 1) * d].iter().copied())
        .collect();
    let results: Vec<(Hyperparameters, usize)> = hyper
        .par_iter()
        .enumerate()
        .map(|(j, h)| {
            let ys: Vec<f64> = subset.iter().map(|&i| y[j * n + i]).collect();
            optimize_hyper(config, h, &xs, d, &ys)
        })
        .collect::<Result<_>>()?;
    let iterations = results.iter().map(|r| r.1).max().unwrap_or(0);
    Ok((results.into_iter().map(|r| r.0).collect(), iterations))
}

/// A seeded subset of `k` of `n` rows, in increasing order (all rows when `n <= k`).
pub(super) fn subset_rows(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    if n <= k {
        return idx;
    }
    let mut rng = StdRng::seed_from_u64(seed);
    for i in 0..k {
        let j = rand::RngExt::random_range(&mut rng, i..n);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx.sort_unstable();
    idx
}

/// Parameter vector: `[log ℓ₁ … log ℓ_d, log σ_f², (log σ_n²)]`.
fn pack(h: &Hyperparameters, learn_noise: bool) -> Vec<f64> {
    let mut p: Vec<f64> = h.kernel.lengthscales.iter().map(|l| l.ln()).collect();
    p.push(h.kernel.variance.ln());
    if learn_noise {
        p.push(h.noise_variance.ln());
    }
    p
}

fn unpack(p: &[f64], kind: KernelKind, d: usize, fixed_noise: Option<f64>) -> Hyperparameters {
    Hyperparameters {
        kernel: Kernel {
            kind,
            lengthscales: p[..d].iter().map(|v| v.exp()).collect(),
            variance: p[d].exp(),
        },
        noise_variance: fixed_noise.unwrap_or_else(|| p[d + 1].exp()),
    }
}

/// Negative log marginal likelihood and its gradient w.r.t. the packed log-parameters, or
/// `None` when the kernel matrix cannot be factorised.
///
/// With `W = K⁻¹ − α αᵀ`, `∂/∂θ = ½ tr(W ∂K/∂θ)`; every derivative is a per-pair factor times
/// a kernel quantity, so one pass over the lower triangle accumulates all of them.
pub(crate) fn nlml_and_gradient(
    h: &Hyperparameters,
    x: &[f64],
    y: &[f64],
    learn_noise: bool,
    max_jitter: f64,
    grad: &mut [f64],
) -> Option<f64> {
    let d = h.kernel.dim();
    let n = y.len();
    let s = h.kernel.scale_inputs(x);
    let k_lower = gram(&h.kernel, &s);
    let (chol, _) =
        factor_gram(&k_lower, n, h.noise_variance, h.kernel.variance, max_jitter).ok()?;
    let (alpha, nlml) = solve_alpha(&chol, n, y);
    let mut w = linalg::inverse_from_cholesky(&chol, n);
    grad.fill(0.0);
    let mut trace_w = 0.0;
    for j in 0..n {
        let sj = &s[j * d..(j + 1) * d];
        let col = &mut w[j * n..(j + 1) * n];
        let kcol = &k_lower[j * n..(j + 1) * n];
        for i in j..n {
            let si = &s[i * d..(i + 1) * d];
            let wij = col[i] - alpha[i] * alpha[j];
            // Off-diagonal pairs appear twice in the trace.
            let weight = if i == j { 0.5 * wij } else { wij };
            if i == j {
                trace_w += wij;
            }
            let k = kcol[i];
            let r2 = sq_dist(si, sj);
            let g = weight * h.kernel.lengthscale_factor(r2, k);
            for dd in 0..d {
                let diff = si[dd] - sj[dd];
                grad[dd] += g * diff * diff;
            }
            grad[d] += weight * k;
        }
    }
    if learn_noise {
        grad[d + 1] = 0.5 * h.noise_variance * trace_w;
    }
    Some(nlml)
}

fn optimize_hyper(
    config: &GpConfig,
    start: &Hyperparameters,
    x: &[f64],
    d: usize,
    y: &[f64],
) -> Result<(Hyperparameters, usize)> {
    let learn_noise = config.learn_noise;
    let fixed_noise = (!learn_noise).then_some(config.noise_variance);
    let mut x0 = pack(start, learn_noise);
    let (ll, lu) = config.lengthscale_bounds;
    let (vl, vu) = config.variance_bounds;
    let (nl, nu) = config.noise_bounds;
    let mut lower = vec![ll.ln(); d];
    let mut upper = vec![lu.ln(); d];
    lower.push(vl.ln());
    upper.push(vu.ln());
    if learn_noise {
        lower.push(nl.ln());
        upper.push(nu.ln());
    }
    for ((v, l), u) in x0.iter_mut().zip(&lower).zip(&upper) {
        *v = v.clamp(*l, *u);
    }
    let kind = config.kernel;
    let objective = |p: &[f64], g: &mut [f64]| {
        let h = unpack(p, kind, d, fixed_noise);
        nlml_and_gradient(&h, x, y, learn_noise, config.max_jitter, g)
    };
    // The restarts: the initial values scaled by 1, 10, …, minus any equal to the warm start.
    let fresh = config.initial_hyperparameters(d)?;
    let mut restarts: Vec<Vec<f64>> = Vec::with_capacity(config.restarts);
    for k in 0..config.restarts {
        let factor = 10f64.powi(k as i32);
        let mut h = fresh.clone();
        h.kernel.lengthscales.iter_mut().for_each(|l| *l *= factor);
        h.kernel.variance *= factor;
        let mut p = pack(&h, learn_noise);
        for ((v, l), u) in p.iter_mut().zip(&lower).zip(&upper) {
            *v = v.clamp(*l, *u);
        }
        if p != x0 && !restarts.contains(&p) {
            restarts.push(p);
        }
    }
    // Every start is tried; a failed one (e.g. a kernel matrix that cannot be factorised
    // from a stale warm start) is skipped, and the lowest objective wins, the earliest on
    // ties. Only when every start fails is the last failure returned.
    let mut best = minimize(objective, &x0, &lower, &upper, &config.optimizer);
    let mut iterations = best.as_ref().map_or(0, |m| m.iterations);
    for start in &restarts {
        let found = minimize(objective, start, &lower, &upper, &config.optimizer);
        iterations += found.as_ref().map_or(0, |m| m.iterations);
        best = match (best, found) {
            (Ok(b), Ok(m)) if m.value < b.value => Ok(m),
            (Ok(b), _) => Ok(b),
            (Err(_), found) => found,
        };
    }
    let best = best?;
    Ok((unpack(&best.x, kind, d, fixed_noise), iterations))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marginal_likelihood_gradient_matches_finite_differences() {
        let d = 2;
        let n = 25;
        let x: Vec<f64> = (0..n * d)
            .map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0)
            .collect();
        let y: Vec<f64> = (0..n)
            .map(|i| (x[i * d] * 2.0).sin() + 0.3 * x[i * d + 1])
            .collect();
        for kind in [KernelKind::Rbf, KernelKind::Matern52] {
            let h = Hyperparameters {
                kernel: Kernel::new(kind, vec![0.7, 1.9], 1.4).unwrap(),
                noise_variance: 0.05,
            };
            let p = pack(&h, true);
            let mut g = vec![0.0; p.len()];
            nlml_and_gradient(&h, &x, &y, true, 0.0, &mut g).unwrap();
            for k in 0..p.len() {
                let eps = 1e-5;
                let mut pp = p.clone();
                pp[k] += eps;
                let mut pm = p.clone();
                pm[k] -= eps;
                let mut scratch = vec![0.0; p.len()];
                let fp =
                    nlml_and_gradient(&unpack(&pp, kind, d, None), &x, &y, true, 0.0, &mut scratch)
                        .unwrap();
                let fm =
                    nlml_and_gradient(&unpack(&pm, kind, d, None), &x, &y, true, 0.0, &mut scratch)
                        .unwrap();
                let fd = (fp - fm) / (2.0 * eps);
                assert!(
                    (fd - g[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "{kind} parameter {k}: analytic {} vs finite difference {fd}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn subsets_are_seeded_sorted_and_distinct() {
        let a = subset_rows(100, 10, 7);
        assert_eq!(a, subset_rows(100, 10, 7));
        assert_ne!(a, subset_rows(100, 10, 8));
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(subset_rows(5, 10, 0), vec![0, 1, 2, 3, 4]);
    }
}
