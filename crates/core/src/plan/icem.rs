//! iCEM (Pinneri et al., 2020): the cross-entropy method for box-bounded action sequences,
//! with temporally correlated (colored) sampling noise, population decay, elites kept across
//! iterations and MPC steps, and the mean injected as a candidate in the last iteration.
//!
//! The optimiser maximises an objective evaluated on the whole population at once, so that
//! rollouts through a model are one batched prediction per time step.
//!
//! # Example
//! ```
//! use rfx_core::plan::{Icem, IcemConfig};
//!
//! // Maximise −Σ (x − 0.3)² over sequences of horizon 5 in [−1, 1].
//! let config = IcemConfig { horizon: 5, population: 64, elites: 8, iterations: 6, ..Default::default() };
//! let mut icem = Icem::new(config, vec![-1.0], vec![1.0], 0)?;
//! let best = icem.optimize(|cands, n, scores| {
//!     for i in 0..n {
//!         scores[i] = -cands[i * 5..(i + 1) * 5].iter().map(|x| (x - 0.3) * (x - 0.3)).sum::<f64>();
//!     }
//!     Ok(())
//! })?;
//! assert!(best.value > -0.05);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

use crate::error::{Error, Result};
use crate::memory::{Footprint, Need};

/// iCEM settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct IcemConfig {
    /// Planning horizon `H` (steps).
    pub horizon: usize,
    /// Candidates in the first iteration.
    pub population: usize,
    /// Elites the mean and std are refitted on.
    pub elites: usize,
    /// Iterations per optimisation.
    pub iterations: usize,
    /// Population divisor per iteration: `N_i = max(2·elites, N_{i−1} / decay)`.
    pub population_decay: f64,
    /// Fraction of the elites carried into the next iteration (and, shifted, into the next
    /// MPC step).
    pub keep_elites: f64,
    /// Colored-noise exponent γ: power spectrum ∝ 1/f^γ along time (0: white).
    pub noise_exponent: f64,
    /// Initial std of the sampling distribution, relative to half the bound range.
    pub initial_std: f64,
    /// Momentum of the mean/std refit: `new = α·old + (1 − α)·elite statistic`.
    pub momentum: f64,
}

impl Default for IcemConfig {
    fn default() -> Self {
        IcemConfig {
            horizon: 20,
            population: 200,
            elites: 20,
            iterations: 5,
            population_decay: 1.25,
            keep_elites: 0.3,
            noise_exponent: 2.0,
            initial_std: 0.5,
            momentum: 0.1,
        }
    }
}

impl IcemConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.horizon == 0 {
            return Err(Error::invalid("horizon", 0, "at least 1 step"));
        }
        if self.elites == 0 {
            return Err(Error::invalid("elites", 0, "at least 1"));
        }
        if self.population < self.elites {
            return Err(Error::invalid(
                "population",
                self.population,
                format!("at least elites = {}", self.elites),
            ));
        }
        if self.iterations == 0 {
            return Err(Error::invalid("iterations", 0, "at least 1"));
        }
        if !(self.population_decay.is_finite() && self.population_decay >= 1.0) {
            return Err(Error::invalid(
                "population_decay",
                self.population_decay,
                "a finite number >= 1",
            ));
        }
        for (name, v, ok, range) in [
            (
                "keep_elites",
                self.keep_elites,
                (0.0..=1.0).contains(&self.keep_elites),
                "a fraction in [0, 1]",
            ),
            (
                "momentum",
                self.momentum,
                (0.0..1.0).contains(&self.momentum),
                "a number in [0, 1)",
            ),
            (
                "noise_exponent",
                self.noise_exponent,
                self.noise_exponent.is_finite() && self.noise_exponent >= 0.0,
                "a finite number >= 0 (0: white noise)",
            ),
            (
                "initial_std",
                self.initial_std,
                self.initial_std.is_finite() && self.initial_std > 0.0,
                "a finite number > 0",
            ),
        ] {
            if !ok {
                return Err(Error::invalid(name, v, range));
            }
        }
        Ok(())
    }
}

impl IcemConfig {
    /// A lower bound of the memory an optimiser over `dim` values per step holds: the first
    /// iteration's candidates, their scores and order, and the colored-noise tables, which
    /// grow with the square of the horizon.
    pub fn footprint(&self, dim: usize) -> Footprint {
        let mut f = Footprint::default();
        f.add(Need::count(
            "icem population × horizon × dims",
            &[self.population, self.horizon, dim],
            "candidate values",
            8,
        ));
        f.add(Need::count(
            "icem population",
            &[self.population],
            "scores and indices",
            16,
        ));
        f.add(Need::count(
            "icem colored-noise tables (horizon/2 + 1) × horizon × 2",
            &[self.horizon / 2 + 1, self.horizon, 2],
            "entries",
            8,
        ));
        f
    }
}

/// The result of one optimisation.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The best sequence found, `horizon × dim` row-major.
    pub best: Vec<f64>,
    /// Its objective value.
    pub value: f64,
    /// Iterations run.
    pub iterations: usize,
    /// Candidates evaluated in all.
    pub evaluated: usize,
}

/// Whether an objective gives a candidate the same score each time it is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scores {
    /// The same bits every time (no noise drawn): a score once computed is reused.
    Repeatable,
    /// Each evaluation draws noise: every candidate is scored afresh.
    Redrawn,
}

/// iCEM over sequences of `horizon` vectors of `dim` values in `[lower, upper]`.
#[derive(Debug)]
pub struct Icem {
    config: IcemConfig,
    lower: Vec<f64>,
    upper: Vec<f64>,
    mean: Vec<f64>,
    std: Vec<f64>,
    /// Elites kept from the previous optimisation, already shifted one step.
    carried: Vec<Vec<f64>>,
    rng: StdRng,
    noise: ColoredNoise,
}

impl Icem {
    /// A planner for sequences in the box `[lower, upper]^horizon` (one bound per dimension).
    pub fn new(config: IcemConfig, lower: Vec<f64>, upper: Vec<f64>, seed: u64) -> Result<Self> {
        config.validate().map_err(|e| e.within("icem"))?;
        if lower.is_empty() || lower.len() != upper.len() {
            return Err(Error::Dimension {
                what: "icem bounds (one lower and one upper per dimension)",
                expected: lower.len().max(1),
                got: upper.len(),
            });
        }
        if lower
            .iter()
            .zip(&upper)
            .any(|(l, u)| !(l.is_finite() && u.is_finite() && l < u))
        {
            return Err(Error::invalid(
                "icem bounds",
                format!("{lower:?} .. {upper:?}"),
                "finite bounds with lower < upper",
            ));
        }
        // Before the noise tables (quadratic in the horizon) and any candidate buffer.
        config.footprint(lower.len()).check()?;
        let noise = ColoredNoise::new(config.horizon, config.noise_exponent);
        let mut icem = Icem {
            lower,
            upper,
            mean: Vec::new(),
            std: Vec::new(),
            carried: Vec::new(),
            rng: StdRng::seed_from_u64(seed),
            noise,
            config,
        };
        icem.reset();
        Ok(icem)
    }

    /// Dimension of one step's vector.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// The configuration.
    pub fn config(&self) -> &IcemConfig {
        &self.config
    }

    /// Forgets the warm start: mean at the box centre, std at its initial value.
    pub fn reset(&mut self) {
        let h = self.config.horizon;
        self.mean = (0..h)
            .flat_map(|_| {
                self.lower
                    .iter()
                    .zip(&self.upper)
                    .map(|(l, u)| 0.5 * (l + u))
            })
            .collect();
        self.reset_std();
        self.carried.clear();
    }

    fn reset_std(&mut self) {
        let h = self.config.horizon;
        let s = self.config.initial_std;
        self.std = (0..h)
            .flat_map(|_| {
                self.lower
                    .iter()
                    .zip(&self.upper)
                    .map(move |(l, u)| s * 0.5 * (u - l))
            })
            .collect();
    }

    /// Moves the warm start one step forward (after executing the first action): the mean and
    /// the carried elites are shifted, their last step repeated; the std is reset.
    pub fn shift(&mut self) {
        let d = self.dim();
        shift_one(&mut self.mean, d);
        for e in &mut self.carried {
            shift_one(e, d);
        }
        self.reset_std();
    }

    /// Runs the iterations. `objective(candidates, n, scores)` gets `n` sequences
    /// (`n × horizon × dim`, row-major) and writes `n` values to maximise. A non-finite score
    /// is an error naming the candidate. Every candidate is evaluated, the carried elites again
    /// in each iteration: right for an objective that draws noise.
    pub fn optimize<F>(&mut self, objective: F) -> Result<Plan>
    where
        F: FnMut(&[f64], usize, &mut [f64]) -> Result<()>,
    {
        self.optimize_scored(Scores::Redrawn, objective)
    }

    /// [`Icem::optimize`], told whether the objective gives a candidate the same score every
    /// time: with [`Scores::Repeatable`], the elites carried from one iteration to the next
    /// keep their scores instead of being evaluated again.
    pub fn optimize_scored<F>(&mut self, scoring: Scores, mut objective: F) -> Result<Plan>
    where
        F: FnMut(&[f64], usize, &mut [f64]) -> Result<()>,
    {
        let c = &self.config;
        let len = c.horizon * self.dim();
        let mut population = c.population;
        let mut best: Option<(Vec<f64>, f64)> = None;
        let mut evaluated = 0;
        let mut candidates: Vec<f64> = Vec::new();
        let mut scores: Vec<f64> = Vec::new();
        let keep = ((c.elites as f64) * c.keep_elites).round() as usize;
        let iterations = c.iterations;
        let dim = self.dim();
        // Scores of `carried`, when they are known: never for the elites of the previous step
        // (they were shifted), and with a repeatable objective from the second iteration on.
        let mut carried_scores: Option<Vec<f64>> = None;
        for it in 0..iterations {
            let carried = std::mem::take(&mut self.carried);
            let inject = it + 1 == iterations;
            let sampled = population
                .saturating_sub(carried.len() + usize::from(inject))
                .max(1);
            let n = sampled + carried.len() + usize::from(inject);
            candidates.clear();
            crate::memory::try_reserve(&mut candidates, n * len, || {
                format!(
                    "icem candidates × horizon × dims = {n} × {} × {dim}",
                    c.horizon
                )
            })?;
            for _ in 0..sampled {
                let start = candidates.len();
                candidates.resize(start + len, 0.0);
                self.noise
                    .sample(&mut self.rng, dim, &mut candidates[start..]);
                for (k, v) in candidates[start..].iter_mut().enumerate() {
                    let j = k % self.lower.len();
                    *v = (self.mean[k] + self.std[k] * *v).clamp(self.lower[j], self.upper[j]);
                }
            }
            // The carried elites last, so that the candidates to evaluate are a prefix.
            if inject {
                candidates.extend_from_slice(&self.mean);
            }
            for e in &carried {
                candidates.extend_from_slice(e);
            }
            scores.clear();
            scores.resize(n, 0.0);
            let fresh = match carried_scores.take() {
                Some(known) if known.len() == carried.len() => {
                    let fresh = n - carried.len();
                    scores[fresh..].copy_from_slice(&known);
                    fresh
                }
                _ => n,
            };
            objective(&candidates[..fresh * len], fresh, &mut scores[..fresh])?;
            if let Some(i) = scores.iter().position(|s| !s.is_finite()) {
                return Err(Error::Plan {
                    planner: "icem objective",
                    reason: format!("candidate {i} of iteration {it} scored {}", scores[i]),
                });
            }
            evaluated += fresh;
            let mut order: Vec<usize> = (0..n).collect();
            // Stable sort with a total order: ties keep the sampling order, so results repeat.
            order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
            let top = &order[..c.elites.min(n)];
            if best.as_ref().is_none_or(|(_, v)| scores[top[0]] > *v) {
                best = Some((
                    candidates[top[0] * len..(top[0] + 1) * len].to_vec(),
                    scores[top[0]],
                ));
            }
            let k = top.len() as f64;
            for t in 0..len {
                let m = top.iter().map(|&i| candidates[i * len + t]).sum::<f64>() / k;
                let v = top
                    .iter()
                    .map(|&i| (candidates[i * len + t] - m).powi(2))
                    .sum::<f64>()
                    / k;
                self.mean[t] = c.momentum * self.mean[t] + (1.0 - c.momentum) * m;
                self.std[t] = c.momentum * self.std[t] + (1.0 - c.momentum) * v.sqrt();
            }
            let kept = &top[..keep.min(top.len())];
            self.carried = kept
                .iter()
                .map(|&i| candidates[i * len..(i + 1) * len].to_vec())
                .collect();
            if scoring == Scores::Repeatable {
                carried_scores = Some(kept.iter().map(|&i| scores[i]).collect());
            }
            population = ((population as f64 / c.population_decay) as usize).max(2 * c.elites);
        }
        let (best, value) = best.ok_or_else(|| Error::Plan {
            planner: "icem",
            reason: "no candidate was evaluated".into(),
        })?;
        Ok(Plan {
            best,
            value,
            iterations,
            evaluated,
        })
    }
}

fn shift_one(seq: &mut [f64], d: usize) {
    let len = seq.len();
    seq.copy_within(d..len, 0);
    let last = len - d;
    if last >= d {
        seq.copy_within(last - d..last, last);
    }
}

/// Gaussian sequences with power spectrum ∝ 1/f^γ, unit variance per step, built from their
/// Fourier coefficients (a direct real inverse DFT: horizons are short).
#[derive(Debug, Clone)]
pub struct ColoredNoise {
    horizon: usize,
    /// Amplitude of each frequency `k = 0 … H/2`, already divided by the series' std.
    amplitude: Vec<f64>,
    /// `cos(2π k t / H)` and `sin(2π k t / H)`, `[k * H + t]`.
    cos: Vec<f64>,
    sin: Vec<f64>,
}

impl ColoredNoise {
    /// Noise for sequences of `horizon` steps with exponent `gamma` (0: white).
    pub fn new(horizon: usize, gamma: f64) -> Self {
        let h = horizon.max(1);
        let kmax = h / 2;
        // Frequencies below 1/H carry the amplitude of 1/H (no divergence at f = 0).
        let raw: Vec<f64> = (0..=kmax)
            .map(|k| {
                let f = (k.max(1) as f64) / h as f64;
                f.powf(-gamma / 2.0)
            })
            .collect();
        // Var(x_t) = (1/H²) [a₀² + Σ_{0<k<H/2} 4 a_k² / 2 · 2 ... ]: computed exactly below.
        let mut var = 0.0;
        for (k, a) in raw.iter().enumerate() {
            let weight = if k == 0 || (h.is_multiple_of(2) && k == kmax) {
                1.0
            } else {
                2.0
            };
            var += weight * a * a;
        }
        let scale = (var / (h as f64 * h as f64)).sqrt();
        let amplitude = raw.iter().map(|a| a / scale / h as f64).collect();
        let mut cos = vec![0.0; (kmax + 1) * h];
        let mut sin = vec![0.0; (kmax + 1) * h];
        for k in 0..=kmax {
            for t in 0..h {
                let w = 2.0 * std::f64::consts::PI * (k * t) as f64 / h as f64;
                cos[k * h + t] = w.cos();
                sin[k * h + t] = w.sin();
            }
        }
        ColoredNoise {
            horizon: h,
            amplitude,
            cos,
            sin,
        }
    }

    /// Fills `out` (`horizon × dim`, row-major) with one independent sequence per dimension.
    pub fn sample(&self, rng: &mut StdRng, dim: usize, out: &mut [f64]) {
        let h = self.horizon;
        let kmax = h / 2;
        out.fill(0.0);
        for j in 0..dim {
            for k in 0..=kmax {
                let edge = k == 0 || (h.is_multiple_of(2) && k == kmax);
                let a: f64 = StandardNormal.sample(rng);
                let b: f64 = if edge {
                    0.0
                } else {
                    StandardNormal.sample(rng)
                };
                // Interior frequencies appear twice (k and H − k): factor √2 on unit-variance
                // cos/sin pairs keeps the weights of the variance formula above.
                let w = if edge { 1.0 } else { std::f64::consts::SQRT_2 };
                let amp = self.amplitude[k] * w;
                for t in 0..h {
                    out[t * dim + j] += amp * (a * self.cos[k * h + t] - b * self.sin[k * h + t]);
                }
            }
        }
    }
}
