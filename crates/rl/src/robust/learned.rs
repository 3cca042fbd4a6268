//! RH-UCRL as policy search on a learned model (Curi, Bogunovic & Krause, 2021), and the
//! baselines under the same interface.
//!
//! The model predicts `Δs` from `(s, a, d)`: the agent's action and an adversary's bounded
//! input (learned by exploring [`rfx_core::JointInputs`]). Rollouts run on hallucinated dynamics
//! `ŝ' = ŝ + μ(ŝ, a, d) + β α σ_ep(ŝ, a, d) ∘ η(ŝ)`, where the agent policy `π`, the adversary
//! policy `π̄` and the hallucination `η` are parametric policies of the state (the agent's
//! of the kind asked for, `π̄` and `η` linear, every output clipped to `[−1, 1]`). Each round
//! alternates two derivative-free searches ([`search_from`], warm-started from the last round):
//!
//! - the **agent** searches `π` (with an optimistic `η`) for the largest worst-case return over
//!   the adversaries met so far, which start as the box's constant corners (all inputs −1, all
//!   +1);
//! - the **adversary** searches `π̄` (with a pessimistic `η̄`) for the smallest return of that
//!   agent.
//!
//! The agent's *pessimistic value* is its worst return over every adversary met, each with its
//! own hallucination; the policy returned is the round's agent with the largest, RH-UCRL's
//! output rule. [`RobustStrategy`] selects the variant:
//!
//! | strategy | agent's `η` | adversaries | agent's score |
//! |---|---|---|---|
//! | `rh-ucrl` | optimistic | searched, pessimistic `η̄` | worst over them |
//! | `best-response` | optimistic | searched under the agent's `η` | worst over them |
//! | `maximin` | none (mean model) | searched on the mean model | worst over them |
//! | `h-ucrl` | optimistic | none: `d = 0` | that return |
//! | `domain-randomization` | none | `samples` random constant `d` | mean over them |
//! | `epopt` | none | `samples` random constant `d` | mean of the worst `worst_fraction` |
//!
//! Constant disturbances are the learned-model counterpart of other physical parameters (a
//! constant push is what a heavier cart or a slope does), which is how the RH-UCRL paper
//! treats parameter robustness. Every return is the mean over the given start states, rolled
//! out together in one batch per step; the result does not depend on the thread count.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::policy::PolicyKind;
use super::search::{SearchConfig, SearchResult, search_from};
use rfx_core::error::{Error, Result, check_finite};
use rfx_core::memory::{Footprint, Need};
use rfx_core::model::{Model, Prediction};
use rfx_core::plan::RobustStrategy;
use rfx_core::seed::derive;
use rfx_core::task::Task;

/// Settings of a robust policy search on a learned model.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelSearchConfig {
    /// Which variant.
    pub strategy: RobustStrategy,
    /// The agent's policy family.
    pub policy: PolicyKind,
    /// Agent/adversary alternations; strategies without a searched adversary run as many
    /// warm-started agent searches, so that every strategy gets the same agent budget.
    pub rounds: usize,
    /// Width of the hallucinated set, in calibrated standard deviations.
    pub beta: f64,
    /// The agent's search; `steps` is the rollout length, `episodes` is not used (every
    /// evaluation rolls out all start states).
    pub agent: SearchConfig,
    /// The adversary's search, likewise; its `steps` is also the rollout length of the
    /// pessimistic values.
    pub adversary: SearchConfig,
    /// Random constant disturbances per evaluation (domain randomisation, EPOpt).
    pub samples: usize,
    /// EPOpt's ε: the fraction of the disturbances, the worst, that is scored.
    pub worst_fraction: f64,
}

impl Default for ModelSearchConfig {
    fn default() -> Self {
        let search = SearchConfig {
            iterations: 15,
            population: 8,
            elites: 4,
            episodes: 1,
            ..Default::default()
        };
        ModelSearchConfig {
            strategy: RobustStrategy::RhUcrl,
            policy: PolicyKind::Linear,
            rounds: 3,
            beta: 1.0,
            agent: search.clone(),
            adversary: SearchConfig { seed: 1, ..search },
            samples: 8,
            worst_fraction: 0.25,
        }
    }
}

impl ModelSearchConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.agent.validate()?;
        self.adversary.validate()?;
        if self.rounds == 0 {
            return Err(Error::invalid("model search rounds", 0, "at least 1"));
        }
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(Error::invalid(
                "model search beta",
                self.beta,
                "finite and >= 0",
            ));
        }
        if self.samples == 0 {
            return Err(Error::invalid("model search samples", 0, "at least 1"));
        }
        if !(self.worst_fraction > 0.0 && self.worst_fraction <= 1.0) {
            return Err(Error::invalid(
                "model search worst_fraction",
                self.worst_fraction,
                "in (0, 1]",
            ));
        }
        Ok(())
    }
}

impl ModelSearchConfig {
    /// A lower bound of the memory a search on a model of `ds` states, `da` actions and `dd`
    /// disturbances from `starts` start states holds: both searches, the random constant
    /// disturbances and one evaluation's batched rollout of every play from every start.
    pub fn footprint(&self, ds: usize, da: usize, dd: usize, starts: usize) -> Result<Footprint> {
        let eta = PolicyKind::Linear.params(ds, ds)?;
        let agent = self.policy.params(ds, da)?.saturating_add(eta);
        let adversary = PolicyKind::Linear.params(ds, dd)?.saturating_add(eta);
        let mut f = self.agent.footprint(agent);
        f.extend(self.adversary.footprint(adversary));
        // Plays per evaluation: the random constants, or the box's two corners and every
        // adversary found before the last round.
        let plays = if self.strategy.randomized() {
            self.samples
        } else if self.strategy.has_adversary() {
            self.rounds.saturating_add(1)
        } else {
            1
        };
        if self.strategy.randomized() {
            f.add(Need::count(
                "model search samples × disturbances",
                &[self.samples, dd],
                "values",
                8,
            ));
        }
        // States, inputs, actions, rewards, totals and the prediction's three arrays.
        let row = (ds + (ds + da + dd) + da + 2 + 3 * ds) * 8;
        f.add(Need::count(
            "model search plays × starts",
            &[plays, starts],
            "rollout rows",
            row,
        ));
        Ok(f)
    }
}

/// One round of the search.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Round {
    /// The agent's score in its search (optimistic for the strategies with an optimistic `η`).
    pub score: f64,
    /// The agent's pessimistic value: its worst return over every adversary met in any round
    /// (without a searched adversary, its score).
    pub pessimistic: f64,
    /// The agent: policy parameters, then its `η` policy's when it has one.
    pub agent: Vec<f64>,
    /// The adversary found this round (empty without one): `π̄`, then `η̄` when it has one.
    pub adversary: Vec<f64>,
}

/// What a robust search on a model found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobustPolicy {
    /// The policy's parameters (for the agent's [`PolicyKind`]), to run on the real system.
    pub params: Vec<f64>,
    /// Its pessimistic value on the model.
    pub value: f64,
    /// The round it comes from.
    pub round: usize,
    /// Every round.
    pub rounds: Vec<Round>,
    /// Model rollouts run (one per start state).
    pub rollouts: usize,
}

/// Where a rollout's disturbance comes from.
#[derive(Clone, Copy)]
enum Push<'a> {
    Zero,
    Policy(&'a [f64]),
    Constant(&'a [f64]),
}

/// One way of playing the agent: a disturbance source and the hallucination's parameters
/// (`None`: the mean model).
#[derive(Clone, Copy)]
struct Play<'a> {
    push: Push<'a>,
    eta: Option<&'a [f64]>,
}

/// Batched rollouts of one agent policy on the model.
struct Rollouts<'a> {
    model: &'a dyn Model,
    scale: &'a [f64],
    beta: f64,
    task: &'a dyn Task,
    policy: PolicyKind,
    starts: &'a [Vec<f64>],
    steps: usize,
    ds: usize,
    da: usize,
    dd: usize,
}

impl Rollouts<'_> {
    /// The mean return over the start states of `agent` under each play.
    fn returns(&self, agent: &[f64], plays: &[Play<'_>]) -> Result<Vec<f64>> {
        let (ds, da, dd) = (self.ds, self.da, self.dd);
        let k = self.starts.len();
        let rows = plays.len() * k;
        let din = ds + da + dd;
        let mut states: Vec<f64> = Vec::with_capacity(rows * ds);
        for _ in plays {
            for s in self.starts {
                states.extend_from_slice(s);
            }
        }
        let mut inputs = vec![0.0; rows * din];
        let mut actions = vec![0.0; rows * da];
        let mut rewards = vec![0.0; rows];
        let mut totals = vec![0.0; rows];
        let mut eta = vec![0.0; ds];
        let mut prediction = Prediction::default();
        let mean_only = plays.iter().all(|p| p.eta.is_none());
        for t in 0..self.steps {
            for r in 0..rows {
                let s = &states[r * ds..(r + 1) * ds];
                let input = &mut inputs[r * din..(r + 1) * din];
                input[..ds].copy_from_slice(s);
                let (a, d) = input[ds..].split_at_mut(da);
                self.policy.act(agent, ds, s, a)?;
                match plays[r / k].push {
                    Push::Zero => d.fill(0.0),
                    Push::Policy(p) => PolicyKind::Linear.act(p, ds, s, d)?,
                    Push::Constant(c) => d.copy_from_slice(c),
                }
                actions[r * da..(r + 1) * da].copy_from_slice(a);
            }
            if mean_only {
                self.model.predict_mean_into(&inputs, &mut prediction)?;
            } else {
                self.model.predict_into(&inputs, &mut prediction)?;
            }
            self.task.reward_batch(&states, &actions, &mut rewards)?;
            for (total, r) in totals.iter_mut().zip(&rewards) {
                *total += r;
            }
            for r in 0..rows {
                let s = &mut states[r * ds..(r + 1) * ds];
                match plays[r / k].eta {
                    Some(p) => PolicyKind::Linear.act(p, ds, s, &mut eta)?,
                    None => eta.fill(0.0),
                }
                for j in 0..ds {
                    let i = r * ds + j;
                    s[j] += prediction.mean[i];
                    if plays[r / k].eta.is_some() {
                        s[j] += self.beta * self.scale[j] * prediction.epistemic_std[i] * eta[j];
                    }
                }
            }
            if states.iter().any(|v| !v.is_finite()) {
                return Err(Error::Numerical {
                    what: "model rollout",
                    reason: format!("a state is not finite at step {t}"),
                });
            }
        }
        Ok(totals
            .chunks_exact(k)
            .map(|c| c.iter().sum::<f64>() / k as f64)
            .collect())
    }
}

/// Searches a policy for `task` on `model` (inputs `(s, a, d)` with `agent_dim` actions and
/// `disturbance_dim` disturbances, outputs `Δs`; `scale` is the calibration per state
/// dimension), from the start states `starts`, robust in the sense of `config.strategy`.
///
/// # Example
/// ```
/// use rfx_rl::robust::{ModelSearchConfig, search_on_model};
/// use rfx_core::plan::RobustStrategy;
/// # use rfx_core::{FitReport, Model, Prediction, Result, Samples, Task};
/// # struct Drift; // Δs = 0.1 (a + 0.5 d), known exactly
/// # impl Model for Drift {
/// #     fn name(&self) -> &'static str { "drift" }
/// #     fn input_dim(&self) -> Option<usize> { Some(3) }
/// #     fn output_dim(&self) -> Option<usize> { Some(1) }
/// #     fn fit(&mut self, _: Samples<'_>) -> Result<FitReport> { Ok(FitReport::default()) }
/// #     fn predict_into(&self, x: &[f64], out: &mut Prediction) -> Result<()> {
/// #         out.resize(x.len() / 3, 1);
/// #         for (i, r) in x.chunks_exact(3).enumerate() {
/// #             out.mean[i] = 0.1 * (r[1] + 0.5 * r[2]);
/// #             out.epistemic_std[i] = 0.0;
/// #             out.aleatoric_std[i] = 0.0;
/// #         }
/// #         Ok(())
/// #     }
/// # }
/// # struct Home;
/// # impl Task for Home {
/// #     fn name(&self) -> &str { "home" }
/// #     fn observation_dim(&self) -> usize { 1 }
/// #     fn action_dim(&self) -> usize { 1 }
/// #     fn reward_batch(&self, o: &[f64], _: &[f64], out: &mut [f64]) -> Result<()> {
/// #         for (r, x) in out.iter_mut().zip(o) { *r = -x * x; }
/// #         Ok(())
/// #     }
/// # }
/// // A point pushed by an adversary at half the agent's strength: a feedback u = −k x holds it.
/// let mut config = ModelSearchConfig { strategy: RobustStrategy::RhUcrl, rounds: 2, ..Default::default() };
/// config.agent.steps = 30;
/// config.adversary.steps = 30;
/// let found = search_on_model(&Drift, &[1.0], &Home, &[vec![1.0], vec![-1.0]], 1, 1, &config)?;
/// assert!(found.params[0] < 0.0, "{found:?}");
/// assert!(found.value > -30.0);
/// # Ok::<(), rfx_core::Error>(())
/// ```
#[allow(clippy::too_many_arguments)]
pub fn search_on_model(
    model: &dyn Model,
    scale: &[f64],
    task: &dyn Task,
    starts: &[Vec<f64>],
    agent_dim: usize,
    disturbance_dim: usize,
    config: &ModelSearchConfig,
) -> Result<RobustPolicy> {
    config.validate()?;
    let (da, dd) = (agent_dim, disturbance_dim);
    let ds = task.observation_dim();
    if starts.is_empty() {
        return Err(Error::invalid("model search start states", 0, "at least 1"));
    }
    for s in starts {
        check_finite("model search start state", s, ds)?;
    }
    check_finite("model search calibration scale", scale, ds)?;
    if da == 0 || dd == 0 || task.action_dim() != da {
        return Err(Error::Dimension {
            what: "model search agent and disturbance inputs (task actions, at least 1 each)",
            expected: task.action_dim() + dd.max(1),
            got: da + dd,
        });
    }
    if model.input_dim() != Some(ds + da + dd) {
        return Err(Error::Dimension {
            what: "model search model input (state + action + disturbance; 0: not fitted)",
            expected: ds + da + dd,
            got: model.input_dim().unwrap_or(0),
        });
    }
    if model.output_dim() != Some(ds) {
        return Err(Error::Dimension {
            what: "model search model output (the state change)",
            expected: ds,
            got: model.output_dim().unwrap_or(0),
        });
    }
    config.footprint(ds, da, dd, starts.len())?.check()?;
    let strategy = config.strategy;
    let agent_eta = strategy.agent_eta();
    let searched = strategy.has_adversary();
    let n_pi = config.policy.params(ds, da)?;
    let n_eta = PolicyKind::Linear.params(ds, ds)?;
    let n_adv = PolicyKind::Linear.params(ds, dd)?;
    let adv_eta = strategy == RobustStrategy::RhUcrl;
    let mut rollouts = 0usize;
    let run = |steps: usize| Rollouts {
        model,
        scale,
        beta: config.beta,
        task,
        policy: config.policy,
        starts,
        steps,
        ds,
        da,
        dd,
    };
    let agent_run = run(config.agent.steps);
    let adversary_run = run(config.adversary.steps);
    let one = |c: &SearchConfig, round: usize| SearchConfig {
        episodes: 1,
        seed: derive(c.seed, round as u64),
        ..c.clone()
    };

    // Constant disturbances: the box's corners for the searched adversaries, random draws
    // for domain randomisation and EPOpt.
    let constants: Vec<Vec<f64>> = if strategy.randomized() {
        let mut rng = StdRng::seed_from_u64(derive(config.agent.seed, 77));
        (0..config.samples)
            .map(|_| (0..dd).map(|_| rng.random_range(-1.0..=1.0)).collect())
            .collect()
    } else if searched {
        vec![vec![-1.0; dd], vec![1.0; dd]]
    } else {
        Vec::new()
    };
    let mut adversaries: Vec<Vec<f64>> = Vec::new();
    let mut theta = vec![0.0; n_pi + if agent_eta { n_eta } else { 0 }];
    let mut phi = vec![0.0; n_adv + if adv_eta { n_eta } else { 0 }];
    let mut rounds = Vec::new();
    for round in 0..config.rounds {
        // The agent: its worst (DR: mean, EPOpt: tail mean) return over the adversaries.
        let agent_score = |p: &[f64], _seed: u64| -> Result<f64> {
            let eta = agent_eta.then(|| &p[n_pi..]);
            let mut plays: Vec<Play<'_>> = constants
                .iter()
                .map(|c| Play {
                    push: Push::Constant(c),
                    eta,
                })
                .chain(adversaries.iter().map(|a| Play {
                    push: Push::Policy(&a[..n_adv]),
                    eta,
                }))
                .collect();
            if plays.is_empty() {
                plays.push(Play {
                    push: Push::Zero,
                    eta,
                });
            }
            let mut rets = agent_run.returns(&p[..n_pi], &plays)?;
            Ok(strategy.aggregate(&mut rets, config.worst_fraction))
        };
        let found: SearchResult =
            search_from(theta.clone(), &agent_score, &one(&config.agent, round))?;
        rollouts += found.rollouts * starts.len() * (constants.len() + adversaries.len()).max(1);
        theta = found.params;
        let mut round_record = Round {
            score: found.score,
            pessimistic: found.score,
            agent: theta.clone(),
            adversary: Vec::new(),
        };
        if searched {
            let agent_pi = &theta[..n_pi];
            let agent_eta_p = agent_eta.then(|| &theta[n_pi..]);
            let adversary_score = |p: &[f64], _seed: u64| -> Result<f64> {
                let eta = match strategy {
                    RobustStrategy::RhUcrl => Some(&p[n_adv..]),
                    RobustStrategy::BestResponse => agent_eta_p,
                    _ => None,
                };
                let play = Play {
                    push: Push::Policy(&p[..n_adv]),
                    eta,
                };
                Ok(-adversary_run.returns(agent_pi, &[play])?[0])
            };
            let adv = search_from(
                phi.clone(),
                &adversary_score,
                &one(&config.adversary, round),
            )?;
            rollouts += adv.rollouts * starts.len();
            phi = adv.params;
            adversaries.push(phi.clone());
            round_record.adversary = phi.clone();
        }
        rounds.push(round_record);
    }
    if searched {
        // Each round's agent against every adversary met in any round, each adversary with
        // its own hallucination (the corners on the mean model; best response under the
        // agent's η): an adversary found late often beats an early agent that looked safe.
        for record in &mut rounds {
            let agent_eta_p = agent_eta.then(|| &record.agent[n_pi..]);
            let mut plays: Vec<Play<'_>> = constants
                .iter()
                .map(|c| Play {
                    push: Push::Constant(c),
                    eta: None,
                })
                .collect();
            plays.extend(adversaries.iter().map(|a| Play {
                push: Push::Policy(&a[..n_adv]),
                eta: match strategy {
                    RobustStrategy::RhUcrl => Some(&a[n_adv..]),
                    RobustStrategy::BestResponse => agent_eta_p,
                    _ => None,
                },
            }));
            let values = adversary_run.returns(&record.agent[..n_pi], &plays)?;
            rollouts += plays.len() * starts.len();
            record.pessimistic = values.iter().copied().fold(f64::INFINITY, f64::min);
        }
    }
    let (best, record) = rounds
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.pessimistic.total_cmp(&b.1.pessimistic))
        .ok_or_else(|| Error::Plan {
            planner: "model search",
            reason: "no round ran".into(),
        })?;
    Ok(RobustPolicy {
        params: record.agent[..n_pi].to_vec(),
        value: record.pessimistic,
        round: best,
        rollouts,
        rounds: rounds.clone(),
    })
}
