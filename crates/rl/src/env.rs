//! Vectorised episodes for model-free learning: many copies of a [`System`] stepped together
//! on [`Batch`], each rewarded by a [`Task`], reset on termination or at a time limit.
//!
//! World `i`'s `k`-th episode is reset with `derive(derive(seed, i), k)`, and every world is
//! stepped by one thread at a time, so a rollout is the same bit for bit whatever the thread
//! count.
//!
//! # Example
//! ```
//! use rfx_rl::env::{ActionSpace, VecEnv};
//! # use rfx_core::{Bounds, Result, Step, System, Task};
//! # struct Walk(f64);
//! # impl System for Walk {
//! #     fn name(&self) -> &str { "walk" }
//! #     fn observation_dim(&self) -> usize { 1 }
//! #     fn action_dim(&self) -> usize { 1 }
//! #     fn action_bounds(&self) -> Bounds { Bounds::symmetric_unit(1) }
//! #     fn observation_bounds(&self) -> Bounds { Bounds::unbounded(1) }
//! #     fn dt(&self) -> f64 { 1.0 }
//! #     fn reset(&mut self, _: u64) -> Result<Vec<f64>> { self.0 = 0.0; Ok(vec![0.0]) }
//! #     fn step(&mut self, a: &[f64]) -> Result<Step> {
//! #         self.0 += a[0];
//! #         Ok(Step { observation: vec![self.0], terminated: false, reward: None })
//! #     }
//! # }
//! # struct Stay;
//! # impl Task for Stay {
//! #     fn name(&self) -> &str { "stay" }
//! #     fn observation_dim(&self) -> usize { 1 }
//! #     fn action_dim(&self) -> usize { 1 }
//! #     fn reward_batch(&self, o: &[f64], _: &[f64], out: &mut [f64]) -> Result<()> {
//! #         for (r, x) in out.iter_mut().zip(o) { *r = -x.abs(); }
//! #         Ok(())
//! #     }
//! # }
//! let systems: Vec<Box<dyn System>> = vec![Box::new(Walk(0.0)), Box::new(Walk(0.0))];
//! let mut env = VecEnv::new(systems, 3, 0)?;
//! let space = ActionSpace::discrete(vec![vec![-1.0], vec![1.0]])?;
//! let mut actions = vec![0.0; 2];
//! space.env_actions(&[1.0, 0.0], &mut actions)?; // world 0 pushes right, world 1 left
//! let step = env.step(&actions, &Stay)?;
//! assert_eq!(env.observations(), &[1.0, -1.0]);
//! assert_eq!(step.rewards, vec![0.0, 0.0]); // the reward of the state the step left
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rfx_core::batch::Batch;
use rfx_core::error::{Error, Result, check_finite};
use rfx_core::seed::derive;
use rfx_core::system::System;
use rfx_core::task::Task;

/// The actions a policy chooses among.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ActionSpace {
    /// `dim` real actions; the policy's samples are clipped to `[−1, 1]` before the system
    /// sees them (every built-in system's box).
    Continuous {
        /// Length of an action.
        dim: usize,
    },
    /// A finite set of actions of the system, chosen by index (CartPole-v1's two actions are
    /// `[[−1], [1]]`: ±10 N).
    Discrete {
        /// One system action per choice.
        actions: Vec<Vec<f64>>,
    },
}

impl ActionSpace {
    /// A continuous space of `dim ≥ 1` actions.
    pub fn continuous(dim: usize) -> Result<ActionSpace> {
        if dim == 0 {
            return Err(Error::invalid(
                "continuous action dimension",
                0,
                "at least 1",
            ));
        }
        Ok(ActionSpace::Continuous { dim })
    }

    /// A discrete space over `actions`: at least two, all of one length ≥ 1, all finite.
    pub fn discrete(actions: Vec<Vec<f64>>) -> Result<ActionSpace> {
        if actions.len() < 2 {
            return Err(Error::invalid(
                "discrete actions",
                actions.len(),
                "at least two choices",
            ));
        }
        let dim = actions[0].len();
        if dim == 0 {
            return Err(Error::invalid("discrete action length", 0, "at least 1"));
        }
        for a in &actions {
            check_finite("discrete action", a, dim)?;
        }
        Ok(ActionSpace::Discrete { actions })
    }

    /// CartPole-v1's space on the built-in cart-pole: push left or right with full force.
    pub fn left_right() -> ActionSpace {
        ActionSpace::Discrete {
            actions: vec![vec![-1.0], vec![1.0]],
        }
    }

    /// Length of one action as the policy records it: the action's length for a continuous
    /// space, 1 (the index) for a discrete one.
    pub fn policy_dim(&self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => *dim,
            ActionSpace::Discrete { .. } => 1,
        }
    }

    /// Outputs of the policy network: the mean per dimension, or one logit per choice.
    pub fn net_outputs(&self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => *dim,
            ActionSpace::Discrete { actions } => actions.len(),
        }
    }

    /// Length of the action the system receives.
    pub fn env_dim(&self) -> usize {
        match self {
            ActionSpace::Continuous { dim } => *dim,
            ActionSpace::Discrete { actions } => actions[0].len(),
        }
    }

    /// Whether the space is discrete.
    pub fn is_discrete(&self) -> bool {
        matches!(self, ActionSpace::Discrete { .. })
    }

    /// The system actions (`rows × env_dim`) for the policy's actions (`rows × policy_dim`):
    /// clipped to `[−1, 1]`, or looked up by index.
    pub fn env_actions(&self, policy_actions: &[f64], out: &mut [f64]) -> Result<()> {
        match self {
            ActionSpace::Continuous { .. } => {
                check_finite("policy actions", policy_actions, out.len())?;
                for (o, a) in out.iter_mut().zip(policy_actions) {
                    *o = a.clamp(-1.0, 1.0);
                }
            }
            ActionSpace::Discrete { actions } => {
                let d = actions[0].len();
                if policy_actions.len() * d != out.len() {
                    return Err(Error::Dimension {
                        what: "system actions for discrete choices",
                        expected: policy_actions.len() * d,
                        got: out.len(),
                    });
                }
                for (o, &a) in out.chunks_exact_mut(d).zip(policy_actions) {
                    let choice = actions
                        .get(a as usize)
                        .filter(|_| a >= 0.0 && a.fract() == 0.0)
                        .ok_or_else(|| {
                            Error::invalid(
                                "discrete action",
                                a,
                                format!("an index in 0..{}", actions.len()),
                            )
                        })?;
                    o.copy_from_slice(choice);
                }
            }
        }
        Ok(())
    }

    /// Checks that `system` can take this space's actions.
    pub fn check_system(&self, system: &dyn System) -> Result<()> {
        if system.action_dim() != self.env_dim() {
            return Err(Error::invalid(
                "action space",
                format!("{} system actions", self.env_dim()),
                format!(
                    "the {} actions of system `{}`",
                    system.action_dim(),
                    system.name()
                ),
            ));
        }
        Ok(())
    }
}

/// What a learner interacts with: `len()` worlds it sees through `observations()` and acts
/// on with policy actions (`len() × policy_dim`). The plain [`TaskEnv`], a protagonist's
/// world under an observation attack, and an adversary's world (the system with a frozen
/// agent inside) are all environments, so one PPO learns in any of them.
pub trait Environment {
    /// Number of worlds.
    fn len(&self) -> usize;
    /// Whether there are no worlds (never, for the built-in environments).
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Length of the learner's observation.
    fn observation_dim(&self) -> usize;
    /// What the learner sees now, one row per world.
    fn observations(&self) -> &[f64];
    /// Applies the learner's actions; `final_observations` are in the learner's view.
    fn step(&mut self, policy_actions: &[f64]) -> Result<VecStep>;
}

/// A [`VecEnv`] rewarded by a task, with the learner's actions mapped through an
/// [`ActionSpace`].
pub struct TaskEnv<'t> {
    /// The worlds.
    pub env: VecEnv,
    /// The reward.
    pub task: &'t dyn Task,
    /// How policy actions become system actions.
    pub space: ActionSpace,
}

impl<'t> TaskEnv<'t> {
    /// Checks that the space and the task fit the worlds.
    pub fn new(env: VecEnv, task: &'t dyn Task, space: ActionSpace) -> Result<TaskEnv<'t>> {
        space.check_system(env.systems()[0].as_ref())?;
        if task.observation_dim() != env.observation_dim() || task.action_dim() != env.action_dim()
        {
            return Err(Error::invalid(
                "task",
                task.name().to_string(),
                format!(
                    "a task on {} observations and {} actions",
                    env.observation_dim(),
                    env.action_dim()
                ),
            ));
        }
        Ok(TaskEnv { env, task, space })
    }
}

impl Environment for TaskEnv<'_> {
    fn len(&self) -> usize {
        self.env.len()
    }
    fn observation_dim(&self) -> usize {
        self.env.observation_dim()
    }
    fn observations(&self) -> &[f64] {
        self.env.observations()
    }
    fn step(&mut self, policy_actions: &[f64]) -> Result<VecStep> {
        let mut actions = vec![0.0; self.env.len() * self.env.action_dim()];
        self.space.env_actions(policy_actions, &mut actions)?;
        self.env.step(&actions, self.task)
    }
}

/// The task of worlds that reward themselves ([`rfx_core::Step::reward`]: a Gymnasium
/// environment's reward): [`VecEnv::step`] takes each world's own reward, and a world that
/// gives none is an error.
#[derive(Debug, Clone, PartialEq)]
pub struct SystemReward {
    observation_dim: usize,
    action_dim: usize,
}

impl SystemReward {
    /// For systems of these sizes.
    pub fn new(observation_dim: usize, action_dim: usize) -> SystemReward {
        SystemReward {
            observation_dim,
            action_dim,
        }
    }
}

impl Task for SystemReward {
    fn name(&self) -> &str {
        "the system's reward"
    }
    fn observation_dim(&self) -> usize {
        self.observation_dim
    }
    fn action_dim(&self) -> usize {
        self.action_dim
    }
    /// The reward of an (observation, action) pair is not known before the system steps.
    fn reward_batch(&self, _: &[f64], _: &[f64], _: &mut [f64]) -> Result<()> {
        Err(Error::invalid(
            "task",
            "the system's reward",
            "a task with rewards of its own: this one reads each step's reward from the system",
        ))
    }
    fn is_system_reward(&self) -> bool {
        true
    }
}

/// An episode that ended during a [`VecEnv::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeEnd {
    /// The world it ran in.
    pub world: usize,
    /// The sum of its rewards.
    pub reward: f64,
    /// Its number of steps.
    pub length: usize,
    /// Whether it ended on its own (rather than at the time limit).
    pub terminated: bool,
}

/// What one [`VecEnv::step`] returns, one entry per world.
#[derive(Debug, Clone, PartialEq)]
pub struct VecStep {
    /// The task's reward of each world's (observation, action) before the step.
    pub rewards: Vec<f64>,
    /// The episode terminated on its own (nothing to bootstrap).
    pub terminated: Vec<bool>,
    /// The episode reached the time limit without terminating (bootstrap from
    /// `final_observations`).
    pub truncated: Vec<bool>,
    /// The observation the step reached, before any reset (`n × observation_dim`); where
    /// neither flag is set it equals the next observation.
    pub final_observations: Vec<f64>,
    /// The episodes that ended at this step.
    pub ended: Vec<EpisodeEnd>,
}

/// `n` worlds with a time limit, reset on their own when an episode ends.
pub struct VecEnv {
    batch: Batch<Box<dyn System>>,
    horizon: usize,
    seed: u64,
    observation_dim: usize,
    observations: Vec<f64>,
    lengths: Vec<usize>,
    episodes: Vec<u64>,
    returns: Vec<f64>,
}

impl VecEnv {
    /// Wraps `systems` (at least one, of equal sizes) with episodes of at most `horizon ≥ 1`
    /// steps, and resets every world.
    pub fn new(systems: Vec<Box<dyn System>>, horizon: usize, seed: u64) -> Result<VecEnv> {
        if horizon == 0 {
            return Err(Error::invalid("episode length", 0, "at least 1 step"));
        }
        let batch = Batch::new(systems)?;
        let n = batch.len();
        let observation_dim = batch.systems()[0].observation_dim();
        let mut env = VecEnv {
            batch,
            horizon,
            seed,
            observation_dim,
            observations: Vec::new(),
            lengths: vec![0; n],
            episodes: vec![0; n],
            returns: vec![0.0; n],
        };
        let seeds: Vec<u64> = (0..n).map(|i| env.episode_seed(i)).collect();
        env.observations = env.batch.reset(&seeds)?;
        check_finite(
            "observations after reset",
            &env.observations,
            n * observation_dim,
        )?;
        Ok(env)
    }

    fn episode_seed(&self, world: usize) -> u64 {
        derive(derive(self.seed, world as u64), self.episodes[world])
    }

    /// Number of worlds.
    pub fn len(&self) -> usize {
        self.batch.len()
    }

    /// Always `false`: there is at least one world.
    pub fn is_empty(&self) -> bool {
        self.batch.is_empty()
    }

    /// Length of an observation.
    pub fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// Length of a system action.
    pub fn action_dim(&self) -> usize {
        self.batch.systems()[0].action_dim()
    }

    /// The episode time limit.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The worlds.
    pub fn systems(&self) -> &[Box<dyn System>] {
        self.batch.systems()
    }

    /// The current observations, one row per world.
    pub fn observations(&self) -> &[f64] {
        &self.observations
    }

    /// Steps every world with its row of `actions` (`n × action_dim`); worlds whose episode
    /// ends are reset, and their next observation is the new episode's first.
    pub fn step(&mut self, actions: &[f64], task: &dyn Task) -> Result<VecStep> {
        let n = self.len();
        let (d_o, d_a) = (self.observation_dim, self.action_dim());
        check_finite(
            "environment actions (worlds × action size)",
            actions,
            n * d_a,
        )?;
        if task.observation_dim() != d_o || task.action_dim() != d_a {
            return Err(Error::invalid(
                "task",
                task.name().to_string(),
                format!("a task on {d_o} observations and {d_a} actions"),
            ));
        }
        let mut rewards = vec![0.0; n];
        let own = task.is_system_reward();
        if !own {
            task.reward_batch(&self.observations, actions, &mut rewards)?;
            check_finite("task rewards", &rewards, n)?;
        }
        let seeds: Vec<u64> = (0..n)
            .map(|i| derive(derive(self.seed, i as u64), self.episodes[i] + 1))
            .collect();
        let horizon = self.horizon;
        let lengths = &self.lengths;
        // (final observation, terminated, truncated, next observation if reset, own reward)
        let outcomes = self.batch.map_each(|i, system| {
            let step = system.step(&actions[i * d_a..(i + 1) * d_a])?;
            check_finite("observation", &step.observation, d_o)?;
            let reward = match (own, step.reward) {
                (false, _) => None,
                (true, Some(r)) if r.is_finite() => Some(r),
                (true, r) => {
                    return Err(Error::invalid(
                        "system reward",
                        format!("{r:?} from `{}`", system.name()),
                        "a finite reward from every step (the task reads the system's own)",
                    ));
                }
            };
            let truncated = !step.terminated && lengths[i] + 1 >= horizon;
            let next = if step.terminated || truncated {
                let first = system.reset(seeds[i])?;
                check_finite("observation after reset", &first, d_o)?;
                Some(first)
            } else {
                None
            };
            Ok((step.observation, step.terminated, truncated, next, reward))
        })?;
        let mut out = VecStep {
            rewards,
            terminated: vec![false; n],
            truncated: vec![false; n],
            final_observations: vec![0.0; n * d_o],
            ended: Vec::new(),
        };
        for (i, (last, terminated, truncated, next, reward)) in outcomes.into_iter().enumerate() {
            if let Some(r) = reward {
                out.rewards[i] = r;
            }
            out.final_observations[i * d_o..(i + 1) * d_o].copy_from_slice(&last);
            out.terminated[i] = terminated;
            out.truncated[i] = truncated;
            self.returns[i] += out.rewards[i];
            self.lengths[i] += 1;
            let row = &mut self.observations[i * d_o..(i + 1) * d_o];
            match next {
                Some(first) => {
                    out.ended.push(EpisodeEnd {
                        world: i,
                        reward: self.returns[i],
                        length: self.lengths[i],
                        terminated,
                    });
                    row.copy_from_slice(&first);
                    self.returns[i] = 0.0;
                    self.lengths[i] = 0;
                    self.episodes[i] += 1;
                }
                None => row.copy_from_slice(&last),
            }
        }
        Ok(out)
    }
}
