//! RH-UCRL (Curi, Bogunovic & Krause, 2021) as receding-horizon control, and its ablations.
//!
//! The model is learned over the joint input `(s, a, d)`: the agent's action `a` and an
//! adversary's bounded input `d` (a [`crate::Disturbable`] system's disturbance, explored like
//! any other input). Under hallucinated dynamics `ŝ' = ŝ + μ(ŝ, a, d) + β α σ_ep ∘ η`, two iCEM
//! problems alternate for `rounds` rounds at each step:
//!
//! - the **agent** plans `a` (and, optimistically, `η`) to maximise the task's worst return
//!   over the adversary plans of `d` (with their `η`) found so far at this step;
//! - the **adversary** plans `d` (and, pessimistically, `η`) to minimise it against the agent's
//!   plan; the minimum is that agent plan's pessimistic value.
//!
//! The action applied is the first of the agent plan with the highest pessimistic value, the
//! MPC counterpart of RH-UCRL's output rule (the policy with the largest pessimistic
//! performance). Two choices differ from a plain alternation, both because a sampling
//! adversary misses worst cases: the agent is scored against *every* adversary plan met at
//! this step (a plan answering only the latest one is undone by the next), and that set
//! starts with the warm start and the two constant corners of the adversary's box (all
//! inputs at −1, all at +1), bang-bang pushes being the usual worst case. Without them the
//! edge test in `tests/integration/plan_rhucrl.rs` fails: RH-UCRL is pushed off like
//! H-UCRL.
//!
//! The agent stays optimistic about the model, as in RH-UCRL, where the optimism drives
//! exploration; a controller deployed on a model that is still uncertain should be judged
//! by `Decision::value`, the pessimistic value, or be
//! [`crate::plan::PessimisticMpc`] (max over actions of min over η).
//!
//! [`RobustStrategy`] names the variants that share this loop:
//!
//! | strategy | agent plans | adversary plans |
//! |---|---|---|
//! | `rh-ucrl` | `a`, optimistic `η` | `d`, pessimistic `η` |
//! | `best-response` | `a`, optimistic `η` | `d` under the agent's `η` |
//! | `maximin` | `a` on the mean model | `d` on the mean model |
//! | `h-ucrl` | `a`, optimistic `η` | nothing: `d = 0` |
//! | `domain-randomization` | `a` on the mean model, for the mean return over random constant `d` | nothing |
//! | `epopt` | `a` on the mean model, for the mean of the worst returns over random constant `d` | nothing |
//!
//! The random constant disturbances (`samples` of them, drawn once from the seed; see
//! [`RobustMpc::with_randomization`]) stand in for other physical parameters, a constant push
//! being what a heavier cart or a slope does. Task rewards see the agent's action only.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::error::{Error, Result};
use crate::model::Model;
use crate::plan::icem::Icem;
use crate::plan::mpc::Decision;
use crate::plan::mpc_config::MpcConfig;
use crate::plan::objective::{Objective, Strategy};
use crate::plan::rollout::Rollout;
use crate::system::Bounds;
use crate::task::Task;

crate::name_enum! {
    /// How agent and adversary treat the model's uncertainty. [`RobustStrategy::ALL`] lists
    /// them in the order the comparisons report them.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum RobustStrategy as "robust strategy" {
        /// Optimistic agent, pessimistic adversary.
        RhUcrl => "rh-ucrl" | "rhucrl" | "rh_ucrl",
        /// Both optimistic: the adversary answers under the agent's hallucination.
        BestResponse => "best-response" | "best_response",
        /// Both on the mean model.
        Maximin => "maximin",
        /// No adversary: the optimistic agent alone.
        Hucrl => "h-ucrl" | "hucrl" | "h_ucrl",
        /// The mean return over random constant disturbances, on the mean model.
        DomainRandomization => "domain-randomization"
            | "domain_randomization"
            | "domain-randomisation"
            | "domain_randomisation"
            | "dr",
        /// EPOpt: the mean of the worst fraction of the returns over random constant
        /// disturbances, on the mean model.
        Epopt => "epopt",
    }
    order = [RhUcrl, Hucrl, Maximin, BestResponse, DomainRandomization, Epopt];
}

impl RobustStrategy {
    /// Whether the agent hallucinates optimistically (otherwise it plans on the mean model).
    pub fn agent_eta(self) -> bool {
        matches!(
            self,
            RobustStrategy::RhUcrl | RobustStrategy::BestResponse | RobustStrategy::Hucrl
        )
    }

    fn adversary_eta(self) -> bool {
        matches!(self, RobustStrategy::RhUcrl)
    }

    /// Whether an adversary is searched against the agent.
    pub fn has_adversary(self) -> bool {
        matches!(
            self,
            RobustStrategy::RhUcrl | RobustStrategy::BestResponse | RobustStrategy::Maximin
        )
    }

    /// Whether the agent is scored over random constant disturbances.
    pub fn randomized(self) -> bool {
        matches!(
            self,
            RobustStrategy::DomainRandomization | RobustStrategy::Epopt
        )
    }

    /// The agent's score from its returns against each disturbance: the worst, or for the
    /// randomised strategies the mean (of the worst `worst_fraction`, for EPOpt).
    pub fn aggregate(self, returns: &mut [f64], worst_fraction: f64) -> f64 {
        let n = returns.len().max(1);
        let fraction = match self {
            RobustStrategy::DomainRandomization => 1.0,
            RobustStrategy::Epopt => worst_fraction,
            _ => return returns.iter().copied().fold(f64::INFINITY, f64::min),
        };
        // Summed from the worst up in both cases, so that EPOpt over every push is domain
        // randomisation bit for bit.
        returns.sort_by(f64::total_cmp);
        let m = ((fraction * n as f64).ceil() as usize).clamp(1, n);
        returns.iter().take(m).sum::<f64>() / m as f64
    }
}

/// A task on the joint input that rewards the agent's part only.
struct AgentTask<'a> {
    task: &'a dyn Task,
    da: usize,
    dd: usize,
}

impl Task for AgentTask<'_> {
    fn name(&self) -> &str {
        self.task.name()
    }
    fn observation_dim(&self) -> usize {
        self.task.observation_dim()
    }
    fn action_dim(&self) -> usize {
        self.da + self.dd
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        let mut agent = Vec::with_capacity(actions.len() / (self.da + self.dd) * self.da);
        for row in actions.chunks_exact(self.da + self.dd) {
            agent.extend_from_slice(&row[..self.da]);
        }
        self.task.reward_batch(observations, &agent, out)
    }
}

/// RH-UCRL and its ablations as a receding-horizon controller.
pub struct RobustMpc {
    strategy: RobustStrategy,
    config: MpcConfig,
    ds: usize,
    agent_bounds: Bounds,
    dd: usize,
    agent: Icem,
    adversary: Icem,
    rounds: usize,
    /// The adversary's current plan, `horizon × (dd + ds)`: `d`, then its `η` (0 unless it
    /// plans one).
    adversary_plan: Vec<f64>,
    /// Random constant disturbances of the randomised strategies.
    constants: Vec<Vec<f64>>,
    worst_fraction: f64,
    seed: u64,
    rng: StdRng,
}

impl RobustMpc {
    /// A controller for observations of `obs_dim`, agent actions in `agent_bounds` and
    /// `disturbance_dim` adversary inputs in `[−1, 1]`; `rounds` alternations per step.
    pub fn new(
        strategy: RobustStrategy,
        config: MpcConfig,
        obs_dim: usize,
        agent_bounds: Bounds,
        disturbance_dim: usize,
        rounds: usize,
        seed: u64,
    ) -> Result<Self> {
        config.validate()?;
        if rounds == 0 || obs_dim == 0 || disturbance_dim == 0 {
            return Err(Error::invalid(
                "robust mpc rounds/obs_dim/disturbance_dim",
                format!("{rounds}/{obs_dim}/{disturbance_dim}"),
                "each at least 1",
            ));
        }
        let (ds, dd) = (obs_dim, disturbance_dim);
        let mut low = agent_bounds.low().to_vec();
        let mut high = agent_bounds.high().to_vec();
        if low.iter().chain(&high).any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "robust mpc action bounds",
                format!("{low:?} .. {high:?}"),
                "finite bounds",
            ));
        }
        if strategy.agent_eta() {
            low.extend(std::iter::repeat_n(-1.0, ds));
            high.extend(std::iter::repeat_n(1.0, ds));
        }
        let agent = Icem::new(
            config.icem.clone(),
            low,
            high,
            crate::seed::derive(seed, 31),
        )?;
        let width = dd + if strategy.adversary_eta() { ds } else { 0 };
        let adversary = Icem::new(
            config.icem.clone(),
            vec![-1.0; width],
            vec![1.0; width],
            crate::seed::derive(seed, 32),
        )?;
        RobustMpc {
            strategy,
            adversary_plan: vec![0.0; config.icem.horizon * (dd + ds)],
            config,
            ds,
            agent_bounds,
            dd,
            agent,
            adversary,
            rounds,
            constants: Vec::new(),
            worst_fraction: 0.25,
            seed,
            rng: StdRng::seed_from_u64(crate::seed::derive(seed, 33)),
        }
        .with_randomization(8, 0.25)
    }

    /// Sets the randomised strategies' `samples` constant disturbances (drawn uniformly in
    /// the box from the seed) and EPOpt's `worst_fraction`; the defaults are 8 and 0.25.
    pub fn with_randomization(mut self, samples: usize, worst_fraction: f64) -> Result<Self> {
        if samples == 0 {
            return Err(Error::invalid("robust mpc samples", 0, "at least 1"));
        }
        if !(worst_fraction > 0.0 && worst_fraction <= 1.0) {
            return Err(Error::invalid(
                "robust mpc worst_fraction",
                worst_fraction,
                "in (0, 1]",
            ));
        }
        let mut rng = StdRng::seed_from_u64(crate::seed::derive(self.seed, 34));
        self.constants = (0..samples)
            .map(|_| (0..self.dd).map(|_| rng.random_range(-1.0..=1.0)).collect())
            .collect();
        self.worst_fraction = worst_fraction;
        Ok(self)
    }

    /// The strategy.
    pub fn strategy(&self) -> RobustStrategy {
        self.strategy
    }

    /// Forgets the warm starts (at the start of an episode).
    pub fn reset(&mut self) {
        self.agent.reset();
        self.adversary.reset();
        self.adversary_plan.fill(0.0);
    }

    /// Plans from `observation` for `task` (on agent actions) with `model`, which predicts
    /// `Δs` from `(s, a, d)`. `value` is the chosen plan's pessimistic return (for `h-ucrl`,
    /// its optimistic one); `eta` is empty.
    pub fn act(
        &mut self,
        model: &dyn Model,
        scale: &[f64],
        observation: &[f64],
        task: &dyn Task,
    ) -> Result<Decision> {
        let start = Instant::now();
        let (ds, da, dd) = (self.ds, self.agent_bounds.dim(), self.dd);
        crate::error::check_finite("robust mpc observation", observation, ds)?;
        crate::error::check_finite("robust mpc calibration scale", scale, ds)?;
        if model.input_dim().is_some_and(|d| d != ds + da + dd) {
            return Err(Error::Dimension {
                what: "robust mpc model input (state + action + disturbance)",
                expected: ds + da + dd,
                got: model.input_dim().unwrap_or(0),
            });
        }
        if task.observation_dim() != ds || task.action_dim() != da {
            return Err(Error::Dimension {
                what: "robust mpc task (observation + agent action)",
                expected: ds + da,
                got: task.observation_dim() + task.action_dim(),
            });
        }
        let joint = AgentTask { task, da, dd };
        let h = self.config.icem.horizon;
        let strategy = self.strategy;
        let agent_w = da + if strategy.agent_eta() { ds } else { 0 };
        let adv_w = dd + if strategy.adversary_eta() { ds } else { 0 };
        // The joint model's "action" is (a, d); η rides along as in H-UCRL's rollout.
        let mut rollout = Rollout::new(Strategy::Hucrl, &self.config, ds, da + dd, scale);
        let scoring = rollout.scores();
        let mut full = Vec::new();
        let mut best: Option<(Vec<f64>, f64)> = None;
        let (mut iterations, mut evaluated) = (0, 0);
        let rng = &mut self.rng;
        // The adversary plans met so far this step: the warm start, the corners below, then each round's best
        // response. The agent scores a candidate by its worst return over all of them, so an
        // answer to one adversary plan cannot be undone by the next (a double-oracle view of
        // the max-min; planning against the latest plan alone oscillates).
        // The box's two constant corners (every input at −1, every input at +1, no η) join
        // from the start: bang-bang pushes are often the worst, and a sampling search that
        // starts from last step's plan can miss them.
        let constant = |d: &[f64]| {
            let mut plan = vec![0.0; h * (dd + ds)];
            for t in 0..h {
                plan[t * (dd + ds)..t * (dd + ds) + dd].copy_from_slice(d);
            }
            plan
        };
        let mut adversaries: Vec<Vec<f64>> = if strategy.randomized() {
            self.constants.iter().map(|d| constant(d)).collect()
        } else {
            vec![self.adversary_plan.clone()]
        };
        if strategy.has_adversary() {
            adversaries.push(constant(&vec![-1.0; dd]));
            adversaries.push(constant(&vec![1.0; dd]));
        }
        let worst_fraction = self.worst_fraction;
        // Scores per adversary plan, adversary-major (`n` per plan), reused across iterations.
        let mut each: Vec<f64> = Vec::new();
        let mut column = Vec::new();
        for _ in 0..self.rounds {
            let plan = self.agent.optimize_scored(scoring, |cands, n, scores| {
                each.clear();
                for adversary_plan in &adversaries {
                    assemble(&mut full, n, h, ds, |i, t| {
                        let c = &cands[(i * h + t) * agent_w..(i * h + t + 1) * agent_w];
                        let d = &adversary_plan[t * (dd + ds)..(t + 1) * (dd + ds)];
                        let eta: &[f64] = if strategy.agent_eta() { &c[da..] } else { &[] };
                        [&c[..da], &d[..dd], eta]
                    });
                    rollout.evaluate(
                        model,
                        observation,
                        &full,
                        n,
                        Objective::Task(&joint),
                        rng,
                        scores,
                    )?;
                    each.extend_from_slice(&scores[..n]);
                }
                for (i, score) in scores[..n].iter_mut().enumerate() {
                    column.clear();
                    column.extend(each.iter().skip(i).step_by(n).copied());
                    *score = strategy.aggregate(&mut column, worst_fraction);
                }
                Ok(())
            })?;
            iterations += plan.iterations;
            evaluated += plan.evaluated * adversaries.len();
            let agent_plan = plan.best;
            if !strategy.has_adversary() {
                best = Some((agent_plan, plan.value));
                break;
            }
            let adv = self
                .adversary
                .optimize_scored(scoring, |cands, n, scores| {
                    assemble(&mut full, n, h, ds, |i, t| {
                        let c = &cands[(i * h + t) * adv_w..(i * h + t + 1) * adv_w];
                        let a = &agent_plan[t * agent_w..(t + 1) * agent_w];
                        let eta: &[f64] = match strategy {
                            RobustStrategy::RhUcrl => &c[dd..],
                            RobustStrategy::BestResponse => &a[da..],
                            _ => &[],
                        };
                        [&a[..da], &c[..dd], eta]
                    });
                    rollout.evaluate(
                        model,
                        observation,
                        &full,
                        n,
                        Objective::Task(&joint),
                        rng,
                        scores,
                    )?;
                    scores[..n].iter_mut().for_each(|s| *s = -*s);
                    Ok(())
                })?;
            iterations += adv.iterations;
            evaluated += adv.evaluated;
            // Worst over the adversary plans known (the agent's score) and the new answer.
            let value = (-adv.value).min(plan.value);
            for t in 0..h {
                let c = &adv.best[t * adv_w..(t + 1) * adv_w];
                let slot = &mut self.adversary_plan[t * (dd + ds)..(t + 1) * (dd + ds)];
                slot[..dd].copy_from_slice(&c[..dd]);
                if strategy.adversary_eta() {
                    slot[dd..].copy_from_slice(&c[dd..]);
                }
            }
            adversaries.push(self.adversary_plan.clone());
            if best.as_ref().is_none_or(|(_, v)| value > *v) {
                best = Some((agent_plan, value));
            }
        }
        let (plan, value) = best.ok_or_else(|| Error::Plan {
            planner: "robust mpc",
            reason: "no round ran".into(),
        })?;
        self.agent.shift();
        self.adversary.shift();
        let len = self.adversary_plan.len();
        self.adversary_plan.copy_within(dd + ds..len, 0);
        Ok(Decision {
            action: plan[..da].to_vec(),
            eta: Vec::new(),
            plan: plan
                .chunks_exact(agent_w)
                .flat_map(|c| &c[..da])
                .copied()
                .collect(),
            value,
            iterations,
            evaluated,
            seconds: start.elapsed().as_secs_f64(),
        })
    }
}

/// Fills `full` with `n` joint candidates of `h` steps, each step `[a, d, η]` from
/// `part(candidate, step)`; an empty η stands for `ds` zeros (no hallucination).
fn assemble<'a>(
    full: &mut Vec<f64>,
    n: usize,
    h: usize,
    ds: usize,
    part: impl Fn(usize, usize) -> [&'a [f64]; 3],
) {
    full.clear();
    for i in 0..n {
        for t in 0..h {
            let [a, d, eta] = part(i, t);
            full.extend_from_slice(a);
            full.extend_from_slice(d);
            if eta.is_empty() {
                full.extend(std::iter::repeat_n(0.0, ds));
            } else {
                full.extend_from_slice(eta);
            }
        }
    }
}
