//! Zero-shot control: a task's reward planned with the learned model alone and run on the
//! true system.

use super::config::ZeroShotPlanner;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::plan::{Mpc, MpcConfig, Objective, PessimisticMpc, Strategy};
use crate::seed;
use crate::system::System;
use crate::task::Task;
use crate::value_check::{ValueCheck, window_returns};

/// A downstream task and the true system it is solved on.
pub struct ZeroShot {
    /// The task whose reward is planned for.
    pub task: Box<dyn Task>,
    /// A fresh system in the task's start configuration.
    pub system: Box<dyn System>,
}

/// The seed the explorer solves zero-shot task `k` with, for a run of seed `run_seed`: the same
/// for every episode, so that the returns of two episodes differ by their models alone.
pub fn zero_shot_seed(run_seed: u64, k: usize) -> u64 {
    seed::derive(run_seed, 5000 + k as u64)
}

/// A zero-shot episode on the true system.
#[derive(Debug, Clone, PartialEq)]
pub struct ZeroShotRun {
    /// The task's return.
    pub value: f64,
    /// The visited `(s, a)`, row-major (`steps × (observation_dim + action_dim)`).
    pub inputs: Vec<f64>,
    /// What followed each: the true `Δs = s' − s` (`steps × observation_dim`).
    pub targets: Vec<f64>,
    /// The task's reward at each step, `r(s_t, a_t)`; they sum to `value`.
    pub rewards: Vec<f64>,
    /// The value the planner predicted at each step for its plan over the next `horizon`
    /// steps ([`Decision::value`]: the mean model's return, or the pessimistic one).
    pub predicted: Vec<f64>,
    /// Each step's plan: `steps × horizon × action_dim` actions, row-major, from the state of
    /// that step (its first action is the one executed).
    pub plans: Vec<f64>,
    /// The planner's horizon.
    pub horizon: usize,
    /// Whether the episode ended by termination rather than by its step limit.
    pub terminated: bool,
}

impl ZeroShotRun {
    /// Each step's predicted value against the true return of the `horizon` steps that
    /// followed it in the episode ([`crate::value_check::window_returns`]: full windows only,
    /// or every step's when the episode terminated).
    pub fn window_check(&self) -> Result<ValueCheck> {
        let truth = window_returns(&self.rewards, self.horizon, self.terminated)?;
        ValueCheck::compare(&self.predicted[..truth.len()], &truth)
    }
}

/// Plans a task's reward with the learned model alone (`planner`; `scale` is the calibration
/// α used by the pessimistic planner) and runs it on the true system for `steps` steps (or
/// until the episode terminates); returns the return, the transitions visited and what the
/// planner predicted at each step. The return is the task's reward, or the system's own
/// ([`crate::Step::reward`]) for a task whose [`Task::is_system_reward`] says so.
pub fn solve_zero_shot(
    model: &dyn Model,
    z: &mut ZeroShot,
    planner: ZeroShotPlanner,
    scale: &[f64],
    config: &MpcConfig,
    steps: usize,
    seed: u64,
) -> Result<ZeroShotRun> {
    let ds = z.system.observation_dim();
    let bounds = z.system.action_bounds();
    enum Planner {
        Mean(Box<Mpc>),
        Pessimistic(Box<PessimisticMpc>),
    }
    let mut plan = match planner {
        ZeroShotPlanner::Mean => Planner::Mean(Box::new(Mpc::new(
            Strategy::Mean,
            config.clone(),
            ds,
            bounds,
            seed,
        )?)),
        ZeroShotPlanner::Pessimistic => Planner::Pessimistic(Box::new(PessimisticMpc::new(
            config.clone(),
            ds,
            bounds,
            2,
            seed,
        )?)),
    };
    let ones = vec![1.0; ds];
    let mut obs = z.system.reset(seed)?;
    let mut run = ZeroShotRun {
        value: 0.0,
        inputs: Vec::new(),
        targets: Vec::new(),
        rewards: Vec::new(),
        predicted: Vec::new(),
        plans: Vec::new(),
        horizon: config.icem.horizon,
        terminated: false,
    };
    for _ in 0..steps {
        let d = match &mut plan {
            Planner::Mean(m) => m.act(model, &ones, &obs, Objective::Task(z.task.as_ref()))?,
            Planner::Pessimistic(p) => p.act(model, scale, &obs, z.task.as_ref())?,
        };
        let own = if z.task.is_system_reward() {
            None
        } else {
            Some(z.task.reward(&obs, &d.action)?)
        };
        let next = z.system.step(&d.action)?;
        // A task that names the system's own reward is scored by it on the true system.
        let reward = match own {
            Some(r) => r,
            None => next.reward.ok_or_else(|| Error::Task {
                task: z.task.name().to_string(),
                reason: format!(
                    "its return is the system's own reward, but '{}' gives none",
                    z.system.name()
                ),
            })?,
        };
        run.value += reward;
        run.rewards.push(reward);
        run.predicted.push(d.value);
        run.plans.extend(&d.plan);
        run.inputs.extend(&obs);
        run.inputs.extend(&d.action);
        run.targets
            .extend(next.observation.iter().zip(&obs).map(|(n, o)| n - o));
        obs = next.observation;
        if next.terminated {
            run.terminated = true;
            break;
        }
    }
    Ok(run)
}
