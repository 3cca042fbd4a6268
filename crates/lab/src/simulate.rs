//! Rolling a system out under a fixed policy: the `rfx simulate` command and the `simulate`
//! example.

use std::fmt;
use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::{Error as CoreError, System, Task, seed};

use crate::error::Result;

rfx_core::name_enum! {
    /// A policy that needs no model.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Policy as "policy" {
        /// Uniform random actions within the action bounds.
        Random => "random",
        /// The zero action.
        Zero => "zero",
    }
}

/// One step of a rollout, as handed to the per-step callback.
#[derive(Debug, Clone, Copy)]
pub struct StepRecord<'a> {
    /// Index of the step in the whole rollout.
    pub step: usize,
    /// Index of the episode.
    pub episode: usize,
    /// Observation the action was taken at.
    pub observation: &'a [f64],
    /// The action.
    pub action: &'a [f64],
    /// Reward of each task for (observation, action), in task order.
    pub rewards: &'a [f64],
}

/// What a rollout did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The system's name.
    pub system: String,
    /// The policy.
    pub policy: Policy,
    /// Steps taken.
    pub steps: usize,
    /// Episodes started (a new one after `episode_length` steps or a termination).
    pub episodes: usize,
    /// Episodes that ended by termination.
    pub terminations: usize,
    /// Task names and their mean return per episode.
    pub mean_returns: Vec<(String, f64)>,
    /// Smallest value seen in each observation dimension.
    pub observation_min: Vec<f64>,
    /// Largest value seen in each observation dimension.
    pub observation_max: Vec<f64>,
    /// Wall-clock seconds spent stepping (policy and rewards included).
    pub seconds: f64,
}

impl Summary {
    /// Steps per wall-clock second.
    pub fn steps_per_second(&self) -> f64 {
        if self.seconds > 0.0 {
            self.steps as f64 / self.seconds
        } else {
            f64::INFINITY
        }
    }
}

/// Runs `steps` steps of `policy` on `system`, resetting every `episode_length` steps and at
/// terminations. Episode `i` is reset with a seed derived from `(seed, i)`; the random policy
/// draws from its own stream of `seed`, so the whole rollout is a function of `seed`.
pub fn rollout(
    system: &mut dyn System,
    tasks: &[Box<dyn Task>],
    policy: Policy,
    steps: usize,
    episode_length: usize,
    seed: u64,
    mut on_step: impl FnMut(&StepRecord<'_>),
) -> Result<Summary> {
    if episode_length == 0 {
        return Err(CoreError::invalid("episode_length", 0, "at least 1").into());
    }
    let bounds = system.action_bounds();
    let d_o = system.observation_dim();
    let mut rng = StdRng::seed_from_u64(seed::derive(seed, seed::stream::POLICY));
    let mut action = vec![0.0; system.action_dim()];
    let mut rewards = vec![0.0; tasks.len()];
    let mut totals = vec![0.0; tasks.len()];
    let mut obs_min = vec![f64::INFINITY; d_o];
    let mut obs_max = vec![f64::NEG_INFINITY; d_o];
    let (mut episodes, mut terminations, mut in_episode) = (0, 0, 0);
    let start = Instant::now();
    let mut observation = Vec::new();
    for step in 0..steps {
        if step == 0 || in_episode == episode_length {
            observation = system.reset(seed::derive(seed, episodes as u64))?;
            episodes += 1;
            in_episode = 0;
        }
        for (a, (lo, hi)) in action
            .iter_mut()
            .zip(bounds.low().iter().zip(bounds.high()))
        {
            *a = match policy {
                Policy::Zero => 0.0_f64.clamp(*lo, *hi),
                Policy::Random => rng.random_range(*lo..=*hi),
            };
        }
        for ((r, total), task) in rewards.iter_mut().zip(&mut totals).zip(tasks) {
            *r = task.reward(&observation, &action)?;
            *total += *r;
        }
        for ((lo, hi), o) in obs_min.iter_mut().zip(&mut obs_max).zip(&observation) {
            *lo = lo.min(*o);
            *hi = hi.max(*o);
        }
        on_step(&StepRecord {
            step,
            episode: episodes - 1,
            observation: &observation,
            action: &action,
            rewards: &rewards,
        });
        let next = system.step(&action)?;
        observation = next.observation;
        in_episode += 1;
        if next.terminated {
            terminations += 1;
            in_episode = episode_length;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let mean_returns = tasks
        .iter()
        .zip(&totals)
        .map(|(t, total)| (t.name().to_string(), total / episodes.max(1) as f64))
        .collect();
    Ok(Summary {
        system: system.name().to_string(),
        policy,
        steps,
        episodes,
        terminations,
        mean_returns,
        observation_min: obs_min,
        observation_max: obs_max,
        seconds,
    })
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let fmt_vec = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:+.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        writeln!(f, "system        {}", self.system)?;
        writeln!(f, "policy        {}", self.policy)?;
        writeln!(
            f,
            "steps         {} in {} episodes ({} terminated)",
            self.steps, self.episodes, self.terminations
        )?;
        for (name, ret) in &self.mean_returns {
            writeln!(f, "return/ep     {name:<12} {ret:>10.3}")?;
        }
        writeln!(f, "obs min       {}", fmt_vec(&self.observation_min))?;
        writeln!(f, "obs max       {}", fmt_vec(&self.observation_max))?;
        write!(
            f,
            "speed         {:.0} steps/s ({:.3} s)",
            self.steps_per_second(),
            self.seconds
        )
    }
}
