//! Derivative-free policy search for parametric policies: random search (ARS), the
//! cross-entropy method and a genetic algorithm, with a robust objective.
//!
//! A candidate's score is `R̄ − alpha_r · σ_R − alpha_pi · σ_π`: `R̄` and `σ_R` are the mean
//! and spread of its return over `episodes` rollouts (other seeds: other start states,
//! noise, parameters), `σ_π` the spread of `R̄` over `perturbations` copies of the parameters
//! jittered by `perturbation_std` (how flat the optimum is). With both α at 0 it is the plain
//! mean return.
//!
//! Every rollout's seed is a function of the search seed, the iteration and the candidate,
//! and candidates are evaluated in parallel with rayon; the result does not depend on the
//! thread count.
//!
//! # Example
//! ```
//! use rfx_rl::robust::{PolicyKind, SearchConfig, SearchMethod, search};
//! # use rfx_core::{Bounds, Result, Step, System, Task};
//! # struct Point { x: f64 }
//! # impl System for Point {
//! #     fn name(&self) -> &str { "point" }
//! #     fn observation_dim(&self) -> usize { 1 }
//! #     fn action_dim(&self) -> usize { 1 }
//! #     fn action_bounds(&self) -> Bounds { Bounds::symmetric_unit(1) }
//! #     fn observation_bounds(&self) -> Bounds { Bounds::unbounded(1) }
//! #     fn dt(&self) -> f64 { 0.1 }
//! #     fn reset(&mut self, _: u64) -> Result<Vec<f64>> { self.x = 1.0; Ok(vec![1.0]) }
//! #     fn step(&mut self, a: &[f64]) -> Result<Step> {
//! #         self.x += 0.1 * a[0].clamp(-1.0, 1.0);
//! #         Ok(Step { observation: vec![self.x], terminated: false, reward: None })
//! #     }
//! # }
//! # struct Home;
//! # impl Task for Home {
//! #     fn name(&self) -> &str { "home" }
//! #     fn observation_dim(&self) -> usize { 1 }
//! #     fn action_dim(&self) -> usize { 1 }
//! #     fn reward_batch(&self, o: &[f64], _: &[f64], out: &mut [f64]) -> Result<()> {
//! #         for (r, x) in out.iter_mut().zip(o) { *r = -x * x; }
//! #         Ok(())
//! #     }
//! # }
//! // A point at x = 1 rewarded −x²: the policy u = −k x with k > 0 brings it home.
//! let config = SearchConfig { method: SearchMethod::Cem, iterations: 10, steps: 50, ..Default::default() };
//! let found = search(&|| Ok(Box::new(Point { x: 0.0 }) as Box<dyn System>), &Home, PolicyKind::Linear, &config)?;
//! assert!(found.params[0] < 0.0);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::policy::PolicyKind;
use rfx_core::error::{Error, Result};
use rfx_core::memory::{Footprint, Need};
use rfx_core::seed::derive;
use rfx_core::system::System;
use rfx_core::task::Task;

/// Builds a fresh copy of the system a policy is evaluated on.
pub type SystemFactory<'a> = dyn Fn() -> Result<Box<dyn System>> + Sync + 'a;

rfx_core::name_enum! {
    /// The search algorithm.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum SearchMethod as "search method" {
        /// Augmented random search (Mania et al., 2018): antithetic directions, the best
        /// `elites` of them, steps scaled by the spread of their returns.
        Ars => "ars" | "random-search",
        /// Cross-entropy method: a diagonal Gaussian refitted to the elites each iteration.
        Cem => "cem",
        /// Genetic algorithm: truncation selection, uniform crossover, Gaussian mutation,
        /// the best kept unchanged.
        Ga => "ga" | "genetic",
    }
}

/// Settings of a search.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SearchConfig {
    /// The algorithm.
    pub method: SearchMethod,
    /// Iterations.
    pub iterations: usize,
    /// Candidates per iteration (ARS: directions, each evaluated at ±).
    pub population: usize,
    /// Candidates kept per iteration.
    pub elites: usize,
    /// Initial sampling std of the parameters (CEM, GA) or exploration noise ν (ARS).
    pub noise_std: f64,
    /// ARS step size α.
    pub step_size: f64,
    /// Rollouts per evaluation.
    pub episodes: usize,
    /// Steps per rollout.
    pub steps: usize,
    /// Weight of the spread of returns over rollouts.
    pub alpha_r: f64,
    /// Weight of the spread of mean returns over parameter perturbations.
    pub alpha_pi: f64,
    /// Std of the parameter perturbations.
    pub perturbation_std: f64,
    /// Score on the worst fraction of the episodes only (EPOpt's ε; 1 = all of them). With a
    /// randomised system (other masses each episode) and many episodes this optimises the
    /// lower tail of the parameter distribution rather than its average.
    pub worst_fraction: f64,
    /// Perturbed copies per evaluation when `alpha_pi > 0`.
    pub perturbations: usize,
    /// The search's seed.
    pub seed: u64,
}

impl Default for SearchConfig {
    fn default() -> Self {
        SearchConfig {
            method: SearchMethod::Ars,
            iterations: 30,
            population: 16,
            elites: 4,
            noise_std: 0.5,
            step_size: 0.5,
            episodes: 2,
            steps: 200,
            alpha_r: 0.0,
            alpha_pi: 0.0,
            perturbation_std: 0.05,
            worst_fraction: 1.0,
            perturbations: 4,
            seed: 0,
        }
    }
}

impl SearchConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("search iterations", self.iterations),
            ("search population", self.population),
            ("search elites", self.elites),
            ("search episodes", self.episodes),
            ("search steps", self.steps),
        ] {
            if v == 0 {
                return Err(Error::invalid(name, 0, "at least 1"));
            }
        }
        if self.elites > self.population {
            return Err(Error::invalid(
                "search elites",
                self.elites,
                format!("at most the population ({})", self.population),
            ));
        }
        for (name, v) in [
            ("search noise_std", self.noise_std),
            ("search step_size", self.step_size),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(name, v, "finite and > 0"));
            }
        }
        for (name, v) in [
            ("search alpha_r", self.alpha_r),
            ("search alpha_pi", self.alpha_pi),
            ("search perturbation_std", self.perturbation_std),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(name, v, "finite and >= 0"));
            }
        }
        if !(self.worst_fraction > 0.0 && self.worst_fraction <= 1.0) {
            return Err(Error::invalid(
                "search worst_fraction",
                self.worst_fraction,
                "in (0, 1]",
            ));
        }
        if self.alpha_pi > 0.0 && self.perturbations < 2 {
            return Err(Error::invalid(
                "search perturbations",
                self.perturbations,
                "at least 2 when alpha_pi > 0",
            ));
        }
        Ok(())
    }
}

impl SearchConfig {
    /// A lower bound of the memory a search over `params` parameters holds: the
    /// per-iteration history, one iteration's candidates (ARS evaluates each direction at ±)
    /// with their scores, and one evaluation's returns.
    pub fn footprint(&self, params: usize) -> Footprint {
        let mut f = Footprint::default();
        f.add(Need::count(
            "search iterations",
            &[self.iterations],
            "history values",
            8,
        ));
        f.add(Need::count(
            "search population × parameters × 2",
            &[self.population, params, 2],
            "candidate values",
            8,
        ));
        f.add(Need::count(
            "search episodes",
            &[self.episodes],
            "returns",
            8,
        ));
        if self.alpha_pi > 0.0 {
            f.add(Need::count(
                "search perturbations",
                &[self.perturbations],
                "mean returns",
                8,
            ));
        }
        f
    }
}

/// What a search found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SearchResult {
    /// The best parameters.
    pub params: Vec<f64>,
    /// Their robust score.
    pub score: f64,
    /// Their mean return.
    pub mean_return: f64,
    /// Best score after each iteration.
    pub history: Vec<f64>,
    /// Rollouts run.
    pub rollouts: usize,
}

/// A candidate's evaluation.
#[derive(Debug, Clone, Copy)]
struct Score {
    score: f64,
    mean: f64,
}

fn keep_best(params: &[f64], s: Score, best: &mut (Vec<f64>, f64, f64)) {
    if s.score > best.1 {
        *best = (params.to_vec(), s.score, s.mean);
    }
}

/// Mean and population std of `values`.
pub(crate) fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The return of `params` on one fresh system from `seed`.
pub fn episode_return(
    make: &SystemFactory<'_>,
    task: &dyn Task,
    policy: PolicyKind,
    params: &[f64],
    steps: usize,
    seed: u64,
) -> Result<f64> {
    let mut system = make()?;
    let (ds, da) = (system.observation_dim(), system.action_dim());
    let mut obs = system.reset(seed)?;
    let mut action = vec![0.0; da];
    let mut total = 0.0;
    for _ in 0..steps {
        policy.act(params, ds, &obs, &mut action)?;
        total += task.reward(&obs, &action)?;
        let step = system.step(&action)?;
        obs = step.observation;
        if step.terminated {
            break;
        }
    }
    Ok(total)
}

/// One rollout's return of some parameters from a seed: what a search maximises.
pub type Episode<'a> = dyn Fn(&[f64], u64) -> Result<f64> + Sync + 'a;

struct Evaluator<'a> {
    episode: &'a Episode<'a>,
    config: &'a SearchConfig,
}

impl Evaluator<'_> {
    /// Rollouts of `params` with seeds from `key`: the mean return and its spread.
    fn returns(&self, params: &[f64], key: u64) -> Result<(f64, f64)> {
        let rets = (0..self.config.episodes)
            .map(|e| (self.episode)(params, derive(key, e as u64)))
            .collect::<Result<Vec<_>>>()?;
        if self.config.worst_fraction < 1.0 {
            let mut sorted = rets;
            sorted.sort_by(f64::total_cmp);
            let k = ((self.config.worst_fraction * sorted.len() as f64).ceil() as usize).max(1);
            return Ok(mean_std(&sorted[..k]));
        }
        Ok(mean_std(&rets))
    }

    fn score(&self, params: &[f64], key: u64) -> Result<Score> {
        let c = self.config;
        let (mean, spread) = self.returns(params, key)?;
        let mut score = mean - c.alpha_r * spread;
        if c.alpha_pi > 0.0 {
            let mut rng = StdRng::seed_from_u64(derive(key, 1 << 20));
            let means = (0..c.perturbations)
                .map(|k| {
                    let jittered: Vec<f64> = params
                        .iter()
                        .map(|p| {
                            let e: f64 = StandardNormal.sample(&mut rng);
                            p + c.perturbation_std * e
                        })
                        .collect();
                    Ok(self
                        .returns(&jittered, derive(key, (1 << 21) + k as u64))?
                        .0)
                })
                .collect::<Result<Vec<_>>>()?;
            score -= c.alpha_pi * mean_std(&means).1;
        }
        if !score.is_finite() {
            return Err(Error::Plan {
                planner: "policy search",
                reason: format!("a candidate's score is {score}"),
            });
        }
        Ok(Score { score, mean })
    }

    /// Scores a batch in parallel; candidate `i` of iteration `it` draws seeds from
    /// `(it, i)`, or from `it` alone with `common` (the same episodes for every candidate).
    fn batch(&self, candidates: &[Vec<f64>], it: usize, common: bool) -> Result<Vec<Score>> {
        candidates
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let key = derive(self.config.seed, it as u64);
                self.score(p, if common { key } else { derive(key, i as u64) })
            })
            .collect()
    }
}

/// Searches for policy parameters that maximise the robust score of `task` on systems built
/// by `make`, starting from zeros.
pub fn search(
    make: &SystemFactory<'_>,
    task: &dyn Task,
    policy: PolicyKind,
    config: &SearchConfig,
) -> Result<SearchResult> {
    config.validate()?;
    let probe = make()?;
    let (ds, da) = (probe.observation_dim(), probe.action_dim());
    if task.observation_dim() != ds || task.action_dim() != da {
        return Err(Error::Dimension {
            what: "task (observation + action) for the system",
            expected: ds + da,
            got: task.observation_dim() + task.action_dim(),
        });
    }
    let n = policy.params(ds, da)?;
    let steps = config.steps;
    let episode =
        move |params: &[f64], seed: u64| episode_return(make, task, policy, params, steps, seed);
    search_params(n, &episode, config)
}

/// The search itself, over `n` parameters scored by `episode` (one rollout's return from a
/// seed), starting from zeros: [`search`] for anything that is not a policy on a system,
/// such as an adversary against a fixed one.
pub fn search_params(
    n: usize,
    episode: &Episode<'_>,
    config: &SearchConfig,
) -> Result<SearchResult> {
    search_from(vec![0.0; n], episode, config)
}

/// [`search_params`] started from `start` instead of zeros (ARS's first iterate, CEM's first
/// mean, the centre of GA's first population): a warm start from an earlier search. The start
/// is scored too, after the search on episodes of its own, and is returned when no candidate
/// scored higher.
pub fn search_from(
    start: Vec<f64>,
    episode: &Episode<'_>,
    config: &SearchConfig,
) -> Result<SearchResult> {
    config.validate()?;
    let n = start.len();
    if n == 0 {
        return Err(Error::invalid("search parameters", 0, "at least 1"));
    }
    rfx_core::error::check_finite("search start", &start, n)?;
    config.footprint(n).check()?;
    let eval = Evaluator { episode, config };
    let mut rng = StdRng::seed_from_u64(derive(config.seed, 99));
    let gauss = |rng: &mut StdRng| -> f64 { StandardNormal.sample(rng) };
    let per_eval = config.episodes
        * if config.alpha_pi > 0.0 {
            1 + config.perturbations
        } else {
            1
        };
    let mut rollouts = 0;
    let mut history = Vec::with_capacity(config.iterations);
    let mut best = (start.clone(), f64::NEG_INFINITY, 0.0);
    match config.method {
        SearchMethod::Ars => {
            let mut theta = start.clone();
            for it in 0..config.iterations {
                let dirs: Vec<Vec<f64>> = (0..config.population)
                    .map(|_| (0..n).map(|_| gauss(&mut rng)).collect())
                    .collect();
                let cands: Vec<Vec<f64>> = dirs
                    .iter()
                    .flat_map(|d| {
                        [1.0, -1.0].map(|sign| {
                            theta
                                .iter()
                                .zip(d)
                                .map(|(t, x)| t + sign * config.noise_std * x)
                                .collect::<Vec<f64>>()
                        })
                    })
                    .collect();
                // ± pairs share their episodes, so their difference measures the direction.
                let scores = eval.batch(&cands, it, true)?;
                rollouts += cands.len() * per_eval;
                for (c, s) in cands.iter().zip(&scores) {
                    keep_best(c, *s, &mut best);
                }
                let mut order: Vec<usize> = (0..config.population).collect();
                order.sort_by(|&a, &b| {
                    let ka = scores[2 * a].score.max(scores[2 * a + 1].score);
                    let kb = scores[2 * b].score.max(scores[2 * b + 1].score);
                    kb.total_cmp(&ka)
                });
                let top = &order[..config.elites];
                let used: Vec<f64> = top
                    .iter()
                    .flat_map(|&k| [scores[2 * k].score, scores[2 * k + 1].score])
                    .collect();
                let sigma = mean_std(&used).1.max(1e-8);
                for &k in top {
                    let diff = scores[2 * k].score - scores[2 * k + 1].score;
                    for (t, d) in theta.iter_mut().zip(&dirs[k]) {
                        *t += config.step_size / (config.elites as f64 * sigma) * diff * d;
                    }
                }
                let s = eval.score(&theta, derive(config.seed, 1 << 30 | it as u64))?;
                rollouts += per_eval;
                keep_best(&theta, s, &mut best);
                history.push(best.1);
            }
        }
        SearchMethod::Cem => {
            let mut mean = start.clone();
            let mut std = vec![config.noise_std; n];
            for it in 0..config.iterations {
                let cands: Vec<Vec<f64>> = (0..config.population)
                    .map(|_| {
                        mean.iter()
                            .zip(&std)
                            .map(|(m, s)| m + s * gauss(&mut rng))
                            .collect()
                    })
                    .collect();
                let scores = eval.batch(&cands, it, false)?;
                rollouts += cands.len() * per_eval;
                let mut order: Vec<usize> = (0..cands.len()).collect();
                order.sort_by(|&a, &b| scores[b].score.total_cmp(&scores[a].score));
                for &k in &order[..config.elites] {
                    keep_best(&cands[k], scores[k], &mut best);
                }
                let elites: Vec<&Vec<f64>> =
                    order[..config.elites].iter().map(|&k| &cands[k]).collect();
                for j in 0..n {
                    let col: Vec<f64> = elites.iter().map(|e| e[j]).collect();
                    let (m, s) = mean_std(&col);
                    // Smoothed, with a floor so the search does not collapse early.
                    mean[j] = 0.3 * mean[j] + 0.7 * m;
                    std[j] = (0.3 * std[j] + 0.7 * s).max(0.02 * config.noise_std);
                }
                history.push(best.1);
            }
        }
        SearchMethod::Ga => {
            let mut population: Vec<Vec<f64>> = (0..config.population)
                .map(|_| {
                    start
                        .iter()
                        .map(|s| s + config.noise_std * gauss(&mut rng))
                        .collect()
                })
                .collect();
            for it in 0..config.iterations {
                let scores = eval.batch(&population, it, false)?;
                rollouts += population.len() * per_eval;
                let mut order: Vec<usize> = (0..population.len()).collect();
                order.sort_by(|&a, &b| scores[b].score.total_cmp(&scores[a].score));
                keep_best(&population[order[0]], scores[order[0]], &mut best);
                let parents: Vec<Vec<f64>> = order[..config.elites]
                    .iter()
                    .map(|&k| population[k].clone())
                    .collect();
                let mut next = vec![best.0.clone()];
                while next.len() < config.population {
                    let a = &parents[rng.random_range(0..parents.len())];
                    let b = &parents[rng.random_range(0..parents.len())];
                    let child = a
                        .iter()
                        .zip(b)
                        .map(|(x, y)| {
                            let gene = if rng.random_bool(0.5) { *x } else { *y };
                            gene + 0.3 * config.noise_std * gauss(&mut rng)
                        })
                        .collect();
                    next.push(child);
                }
                population = next;
                history.push(best.1);
            }
        }
    }
    // The start is scored last, so it cannot steer the search (GA's elite, say); it is
    // returned when no candidate beat it.
    let first = eval.score(&start, derive(config.seed, 1 << 31))?;
    rollouts += per_eval;
    keep_best(&start, first, &mut best);
    Ok(SearchResult {
        params: best.0,
        score: best.1,
        mean_return: best.2,
        history,
        rollouts,
    })
}
