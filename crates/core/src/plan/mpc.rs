//! Model-predictive control through a learned model: one planner (iCEM), one batched rollout,
//! and the exploration strategies as data.
//!
//! A candidate is a sequence of `H` actions, plus, for the optimistic strategies, `H` vectors
//! η ∈ [−1, 1]^{d_s}. Rolling it out through the model uses the hallucinated step
//! `ŝ' = ŝ + μ(ŝ, a) + β · α ∘ σ_ep(ŝ, a) ∘ η` (the model predicts `Δs`; `α` is the calibration
//! scale per dimension). The whole population is advanced with one `predict` per time step.
//!
//! The exploration objective is `Σ_t Σ_j ½ log(1 + σ_ep,j² / max(σ_al,j, floor)²)`, the
//! information-gain bound of the OpAX paper with its ½ (the reference code drops it, which only
//! scales the objective); the floor keeps a near-noise-free model from turning the ratio
//! infinite.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::icem::Icem;
use super::mpc_config::MpcConfig;
use super::objective::{Objective, Strategy};
use super::rollout::Rollout;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::system::Bounds;
use crate::task::Task;

/// One control decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// The action to execute.
    pub action: Vec<f64>,
    /// The first step's η of the best sequence (optimised strategies), else empty.
    pub eta: Vec<f64>,
    /// The actions of the sequence `value` was scored on, `horizon × action_dim` row-major
    /// (its first step is `action`): what the planner expects to do from here. Empty for
    /// `random`.
    pub plan: Vec<f64>,
    /// The best sequence's objective (0 for `random`): the sum over the horizon of the
    /// per-step objective, undiscounted, with no terminal term (and minus the safety
    /// penalties, when the configuration has constraints).
    pub value: f64,
    /// iCEM iterations.
    pub iterations: usize,
    /// Candidates evaluated.
    pub evaluated: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// A receding-horizon controller for one strategy.
pub struct Mpc {
    strategy: Strategy,
    config: MpcConfig,
    obs_dim: usize,
    actions: Bounds,
    icem: Icem,
    rng: StdRng,
}

impl Mpc {
    /// A controller for a system with `obs_dim` observations and these action bounds.
    pub fn new(
        strategy: Strategy,
        config: MpcConfig,
        obs_dim: usize,
        actions: Bounds,
        seed: u64,
    ) -> Result<Self> {
        config.validate()?;
        if obs_dim == 0 || actions.dim() == 0 {
            return Err(Error::invalid(
                "mpc dimensions",
                format!("obs {obs_dim}, actions {}", actions.dim()),
                "both at least 1",
            ));
        }
        let mut lower = actions.low().to_vec();
        let mut upper = actions.high().to_vec();
        if lower.iter().chain(&upper).any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "mpc action bounds",
                format!("{lower:?} .. {upper:?}"),
                "finite bounds",
            ));
        }
        if strategy.optimises_eta() {
            lower.extend(std::iter::repeat_n(-1.0, obs_dim));
            upper.extend(std::iter::repeat_n(1.0, obs_dim));
        }
        let icem = Icem::new(
            config.icem.clone(),
            lower,
            upper,
            crate::seed::derive(seed, 11),
        )?;
        Ok(Mpc {
            strategy,
            config,
            obs_dim,
            actions,
            icem,
            rng: StdRng::seed_from_u64(crate::seed::derive(seed, 12)),
        })
    }

    /// The strategy.
    pub fn strategy(&self) -> Strategy {
        self.strategy
    }

    /// Forgets the warm start (at the start of an episode).
    pub fn reset(&mut self) {
        self.icem.reset();
    }

    fn check_objective(&self, model: &dyn Model, objective: Objective<'_>) -> Result<()> {
        if self.strategy == Strategy::Hucrl && matches!(objective, Objective::InformationGain) {
            return Err(Error::invalid(
                "strategy",
                "hucrl",
                "a task objective (H-UCRL optimises a task's reward)",
            ));
        }
        if self.strategy.samples_members() && model.members() < 2 {
            return Err(Error::invalid(
                "strategy",
                "pets",
                format!(
                    "a model with members (an ensemble); '{}' has {}",
                    model.name(),
                    model.members()
                ),
            ));
        }
        Ok(())
    }

    /// The scores [`Mpc::act`]'s planner gives `candidates` from `observation`: `n` sequences
    /// of `horizon` steps, each step the action and, for strategies that optimise η, the η
    /// (`n × horizon × (actions [+ observations])`, row-major). For checking the planner's
    /// objective against another implementation, or ranking plans of one's own. Draws from
    /// the same noise stream as `act` (ORX, PETS, aleatoric particles).
    pub fn evaluate(
        &mut self,
        model: &dyn Model,
        scale: &[f64],
        observation: &[f64],
        candidates: &[f64],
        objective: Objective<'_>,
    ) -> Result<Vec<f64>> {
        let (da, ds) = (self.actions.dim(), self.obs_dim);
        crate::error::check_finite("mpc observation", observation, ds)?;
        crate::error::check_finite("mpc calibration scale", scale, ds)?;
        if self.strategy == Strategy::Random {
            return Err(Error::invalid(
                "strategy",
                "random",
                "a planning strategy (random does not score plans)",
            ));
        }
        self.check_objective(model, objective)?;
        let per_candidate = self.icem.config().horizon * self.icem.dim();
        if candidates.is_empty() || !candidates.len().is_multiple_of(per_candidate) {
            return Err(Error::Dimension {
                what: "mpc candidates (a multiple of horizon × step values)",
                expected: per_candidate,
                got: candidates.len(),
            });
        }
        if let Some(i) = candidates.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "mpc candidates",
                candidates[i],
                format!("finite values (value {i} is not)"),
            ));
        }
        let n = candidates.len() / per_candidate;
        let mut scores = vec![0.0; n];
        let mut rollout = Rollout::new(self.strategy, &self.config, ds, da, scale)
            .with_action_cost(self.actions.low(), self.actions.high());
        rollout.evaluate(
            model,
            observation,
            candidates,
            n,
            objective,
            &mut self.rng,
            &mut scores,
        )?;
        Ok(scores)
    }

    /// Plans from `observation` and returns the first action; warm-starts the next call.
    ///
    /// `scale` is the calibration scale α per observation dimension. `objective` is the
    /// information gain for exploration or a task's reward.
    pub fn act(
        &mut self,
        model: &dyn Model,
        scale: &[f64],
        observation: &[f64],
        objective: Objective<'_>,
    ) -> Result<Decision> {
        let start = Instant::now();
        let da = self.actions.dim();
        let ds = self.obs_dim;
        crate::error::check_finite("mpc observation", observation, ds)?;
        crate::error::check_finite("mpc calibration scale", scale, ds)?;
        if self.strategy == Strategy::Random {
            let action = (0..da)
                .map(|j| {
                    self.rng
                        .random_range(self.actions.low()[j]..=self.actions.high()[j])
                })
                .collect();
            return Ok(Decision {
                action,
                eta: Vec::new(),
                plan: Vec::new(),
                value: 0.0,
                iterations: 0,
                evaluated: 0,
                seconds: start.elapsed().as_secs_f64(),
            });
        }
        self.check_objective(model, objective)?;
        let mut rollout = Rollout::new(self.strategy, &self.config, ds, da, scale)
            .with_action_cost(self.actions.low(), self.actions.high());
        let rng = &mut self.rng;
        let plan = self
            .icem
            .optimize_scored(rollout.scores(), |cands, n, scores| {
                rollout.evaluate(model, observation, cands, n, objective, rng, scores)
            })?;
        let step = self.icem.dim();
        let first = &plan.best[..step];
        let action = first[..da].to_vec();
        let eta = if self.strategy.optimises_eta() {
            first[da..].to_vec()
        } else {
            Vec::new()
        };
        let actions = plan
            .best
            .chunks_exact(step)
            .flat_map(|c| &c[..da])
            .copied()
            .collect();
        self.icem.shift();
        Ok(Decision {
            action,
            eta,
            plan: actions,
            value: plan.value,
            iterations: plan.iterations,
            evaluated: plan.evaluated,
            seconds: start.elapsed().as_secs_f64(),
        })
    }
}

/// The policy the theory guarantees for zero-shot tasks: maximise over actions the task
/// return minimised over η (RH-UCRL's MPC variant without an adversary input). Two iCEM
/// problems alternate for `rounds` rounds per step: the agent plans actions against the
/// adversary's current η sequence, then the adversary plans η against those actions. The
/// action executed is the first of the agent iterate with the highest pessimistic value.
pub struct PessimisticMpc {
    config: MpcConfig,
    obs_dim: usize,
    actions: Bounds,
    agent: Icem,
    adversary: Icem,
    rounds: usize,
    eta: Vec<f64>,
    rng: StdRng,
}

impl PessimisticMpc {
    /// A max-min controller; `rounds` alternations per step (at least 1).
    pub fn new(
        config: MpcConfig,
        obs_dim: usize,
        actions: Bounds,
        rounds: usize,
        seed: u64,
    ) -> Result<Self> {
        config.validate()?;
        if rounds == 0 || obs_dim == 0 {
            return Err(Error::invalid(
                "pessimistic mpc rounds/obs_dim",
                format!("{rounds}/{obs_dim}"),
                "both at least 1",
            ));
        }
        let agent = Icem::new(
            config.icem.clone(),
            actions.low().to_vec(),
            actions.high().to_vec(),
            crate::seed::derive(seed, 21),
        )?;
        let adversary = Icem::new(
            config.icem.clone(),
            vec![-1.0; obs_dim],
            vec![1.0; obs_dim],
            crate::seed::derive(seed, 22),
        )?;
        Ok(PessimisticMpc {
            eta: vec![0.0; config.icem.horizon * obs_dim],
            config,
            obs_dim,
            actions,
            agent,
            adversary,
            rounds,
            rng: StdRng::seed_from_u64(crate::seed::derive(seed, 23)),
        })
    }

    /// Plans from `observation` for `task`; `value` is the chosen plan's pessimistic return.
    pub fn act(
        &mut self,
        model: &dyn Model,
        scale: &[f64],
        observation: &[f64],
        task: &dyn Task,
    ) -> Result<Decision> {
        let start = Instant::now();
        let (ds, da) = (self.obs_dim, self.actions.dim());
        crate::error::check_finite("mpc observation", observation, ds)?;
        crate::error::check_finite("mpc calibration scale", scale, ds)?;
        let h = self.config.icem.horizon;
        let mut rollout = Rollout::new(Strategy::Hucrl, &self.config, ds, da, scale);
        let scoring = rollout.scores();
        let mut full = Vec::new();
        let mut best: Option<(Vec<f64>, f64)> = None;
        let (mut iterations, mut evaluated) = (0, 0);
        let rng = &mut self.rng;
        for _ in 0..self.rounds {
            let eta = &self.eta;
            let plan = self.agent.optimize_scored(scoring, |cands, n, scores| {
                combine(&mut full, cands, eta, n, h, da, ds, true);
                rollout.evaluate(
                    model,
                    observation,
                    &full,
                    n,
                    Objective::Task(task),
                    rng,
                    scores,
                )
            })?;
            let actions = plan.best;
            let adv = self
                .adversary
                .optimize_scored(scoring, |cands, n, scores| {
                    combine(&mut full, cands, &actions, n, h, da, ds, false);
                    rollout.evaluate(
                        model,
                        observation,
                        &full,
                        n,
                        Objective::Task(task),
                        rng,
                        scores,
                    )?;
                    scores[..n].iter_mut().for_each(|s| *s = -*s);
                    Ok(())
                })?;
            iterations += plan.iterations + adv.iterations;
            evaluated += plan.evaluated + adv.evaluated;
            let pessimistic = -adv.value;
            self.eta = adv.best;
            if best.as_ref().is_none_or(|(_, v)| pessimistic > *v) {
                best = Some((actions, pessimistic));
            }
        }
        let (actions, value) = best.ok_or_else(|| Error::Plan {
            planner: "pessimistic mpc",
            reason: "no round ran".into(),
        })?;
        let eta = self.eta[..ds].to_vec();
        self.agent.shift();
        self.adversary.shift();
        let len = self.eta.len();
        self.eta.copy_within(ds..len, 0);
        Ok(Decision {
            action: actions[..da].to_vec(),
            eta,
            plan: actions,
            value,
            iterations,
            evaluated,
            seconds: start.elapsed().as_secs_f64(),
        })
    }
}

/// Builds `n` full candidates (`da + ds` per step) from `n` partial ones and one fixed
/// sequence: the partial ones are the actions when `partial_is_action`, else the η.
#[allow(clippy::too_many_arguments)]
fn combine(
    out: &mut Vec<f64>,
    partial: &[f64],
    fixed: &[f64],
    n: usize,
    h: usize,
    da: usize,
    ds: usize,
    partial_is_action: bool,
) {
    out.clear();
    let (pw, fw) = if partial_is_action {
        (da, ds)
    } else {
        (ds, da)
    };
    for i in 0..n {
        for t in 0..h {
            let p = &partial[(i * h + t) * pw..(i * h + t + 1) * pw];
            let f = &fixed[t * fw..(t + 1) * fw];
            if partial_is_action {
                out.extend_from_slice(p);
                out.extend_from_slice(f);
            } else {
                out.extend_from_slice(f);
                out.extend_from_slice(p);
            }
        }
    }
}
