//! DQN and Double DQN for discrete actions.
//!
//! An ε-greedy behaviour policy (ε decays linearly from `epsilon_start` to `epsilon_end` over
//! `exploration_fraction` of training) fills a replay buffer; every `train_every` steps,
//! `gradient_steps` minibatches fit `Q(s, a)` to `r + γ (1 − terminated) Q'(s', a*)` with the
//! Huber loss, where `Q'` is a target network that follows the online one by soft updates
//! `θ' ← τ θ + (1 − τ) θ'`, and `a* = argmax Q'(s', ·)` (DQN) or `argmax Q(s', ·)` (Double
//! DQN, which removes the max's upward bias). A time limit is not a termination: its target
//! bootstraps.
//!
//! As in PPO, a minibatch's gradient is a sum over fixed chunks added in order, so training
//! is the same whatever the thread count.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::adam::{Adam, clip_global_norm};
use crate::dist::Categorical;
use crate::env::{ActionSpace, Environment};
use crate::net::{Activation, Net, Tape};
use crate::policy::Agent;
use crate::ppo::Episode;
use rfx_core::error::{Error, Result};
use rfx_core::memory::Need;
use rfx_core::seed::derive;

const CHUNK: usize = 16;

/// DQN's settings. The defaults are the source document's Double-DQN table (minibatch 32,
/// replay 100 000, τ 0.01, learning rate 2.5·10⁻⁴, γ 0.98) on 64×64 ReLU networks.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Worlds stepped together.
    pub envs: usize,
    /// Replay buffer capacity (transitions).
    pub buffer: usize,
    /// Transitions per minibatch (at most `buffer`).
    pub minibatch: usize,
    /// Discount γ.
    pub gamma: f64,
    /// Adam's learning rate.
    pub lr: f64,
    /// Soft target update rate τ ∈ (0, 1].
    pub tau: f64,
    /// Gradient steps between two target updates.
    pub target_every: usize,
    /// Environment steps (all worlds) before the first gradient step.
    pub learning_starts: usize,
    /// Vector steps between two training rounds.
    pub train_every: usize,
    /// Minibatches per training round.
    pub gradient_steps: usize,
    /// Share of training over which ε decays.
    pub exploration_fraction: f64,
    /// ε at the start.
    pub epsilon_start: f64,
    /// ε after the decay.
    pub epsilon_end: f64,
    /// Hidden layers of the Q-network.
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Double DQN's target (`argmax` by the online network).
    pub double: bool,
    /// Gradient norm clip.
    pub max_grad_norm: f64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            envs: 1,
            buffer: 100_000,
            minibatch: 32,
            gamma: 0.98,
            lr: 2.5e-4,
            tau: 0.01,
            target_every: 1,
            learning_starts: 1000,
            train_every: 1,
            gradient_steps: 1,
            exploration_fraction: 0.1,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            hidden: vec![64, 64],
            activation: Activation::Relu,
            double: true,
            max_grad_norm: 10.0,
        }
    }
}

impl DqnConfig {
    /// Checks every setting against an observation size, before anything is allocated.
    pub fn validate(&self, observation_dim: usize) -> Result<()> {
        for (name, v) in [
            ("dqn envs", self.envs),
            ("dqn buffer", self.buffer),
            ("dqn minibatch", self.minibatch),
            ("dqn target_every", self.target_every),
            ("dqn train_every", self.train_every),
            ("dqn gradient_steps", self.gradient_steps),
        ] {
            if v == 0 {
                return Err(Error::invalid(name, 0, "at least 1"));
            }
        }
        if self.minibatch > self.buffer {
            return Err(Error::invalid(
                "dqn minibatch",
                self.minibatch,
                format!("at most the replay buffer's {} transitions", self.buffer),
            ));
        }
        Need::count(
            "dqn buffer × transition values",
            &[self.buffer, 2 * observation_dim.max(1) + 3],
            "values",
            8,
        )
        .check()?;
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(Error::invalid(
                "dqn gamma",
                self.gamma,
                "a number in [0, 1]",
            ));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(Error::invalid("dqn tau", self.tau, "a number in (0, 1]"));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(Error::invalid("dqn lr", self.lr, "a finite number > 0"));
        }
        if !(self.max_grad_norm.is_finite() && self.max_grad_norm > 0.0) {
            return Err(Error::invalid(
                "dqn max_grad_norm",
                self.max_grad_norm,
                "a finite number > 0",
            ));
        }
        for (name, v) in [
            ("dqn exploration_fraction", self.exploration_fraction),
            ("dqn epsilon_start", self.epsilon_start),
            ("dqn epsilon_end", self.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::invalid(name, v, "a number in [0, 1]"));
            }
        }
        if self.hidden.contains(&0) {
            return Err(Error::invalid(
                "dqn hidden",
                format!("{:?}", self.hidden),
                "layer sizes of at least 1",
            ));
        }
        Ok(())
    }
}

/// A Q-network agent: greedy in its Q-values. For the divergence attack its action
/// distribution is the softmax of the Q-values; its value is `max_a Q(s, a)`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QAgent {
    /// The discrete action space.
    pub space: ActionSpace,
    /// `Q(s, ·)`, one output per action.
    pub q: Net,
}

impl QAgent {
    fn q_and_grad(
        &self,
        observations: &[f64],
        rows: usize,
        d_out: impl Fn(&[f64], &mut [f64]) -> f64,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let mut tape = Tape::default();
        let q = self.q.forward(observations, rows, &mut tape)?.to_vec();
        let k = self.q.output_dim();
        let mut g = vec![0.0; q.len()];
        let values: Vec<f64> = q
            .chunks_exact(k)
            .zip(g.chunks_exact_mut(k))
            .map(|(row, gr)| d_out(row, gr))
            .collect();
        let mut d_x = vec![0.0; observations.len()];
        self.q.input_gradient(&tape, &g, &mut d_x)?;
        Ok((values, d_x))
    }
}

fn argmax(row: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in row.iter().enumerate() {
        if *v > row[best] {
            best = i;
        }
    }
    best
}

impl Agent for QAgent {
    fn observation_dim(&self) -> usize {
        self.q.input_dim()
    }
    fn space(&self) -> &ActionSpace {
        &self.space
    }
    fn act(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>> {
        let q = self.outputs(observations, rows)?;
        Ok(q.chunks_exact(self.q.output_dim())
            .map(|row| argmax(row) as f64)
            .collect())
    }
    fn outputs(&self, observations: &[f64], rows: usize) -> Result<Vec<f64>> {
        Ok(self
            .q
            .forward(observations, rows, &mut Tape::default())?
            .to_vec())
    }
    fn divergence(
        &self,
        clean_outputs: &[f64],
        perturbed: &[f64],
        rows: usize,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let k = self.q.output_dim();
        if clean_outputs.len() != rows * k {
            return Err(Error::Dimension {
                what: "Q-values at the true states",
                expected: rows * k,
                got: clean_outputs.len(),
            });
        }
        let row = std::cell::Cell::new(0usize);
        self.q_and_grad(perturbed, rows, |q, g| {
            let i = row.get();
            row.set(i + 1);
            let p = Categorical::new(&clean_outputs[i * k..(i + 1) * k]);
            let c = Categorical::new(q);
            p.kl_grad_other(&c, 1.0, g);
            p.kl(&c)
        })
    }
    fn value(&self, observations: &[f64], rows: usize) -> Result<(Vec<f64>, Vec<f64>)> {
        self.q_and_grad(observations, rows, |q, g| {
            let best = argmax(q);
            g[best] = 1.0;
            q[best]
        })
    }
}

/// What one report period of DQN did.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DqnReport {
    /// Environment steps so far.
    pub steps: u64,
    /// Gradient steps so far.
    pub updates: u64,
    /// Episodes that ended in the period.
    pub episodes: Vec<Episode>,
    /// Mean Huber loss of the period's minibatches (0 before learning starts).
    pub loss: f64,
    /// Mean Q of the actions taken in the minibatches.
    pub mean_q: f64,
    /// ε at the end of the period.
    pub epsilon: f64,
}

impl DqnReport {
    /// The mean return of the episodes that ended in the period, if any did.
    pub fn mean_return(&self) -> Option<f64> {
        (!self.episodes.is_empty()).then(|| {
            self.episodes.iter().map(|e| e.reward).sum::<f64>() / self.episodes.len() as f64
        })
    }
}

/// A ring buffer of transitions.
struct Replay {
    dim: usize,
    capacity: usize,
    len: usize,
    next: usize,
    obs: Vec<f64>,
    next_obs: Vec<f64>,
    actions: Vec<usize>,
    rewards: Vec<f64>,
    terminal: Vec<bool>,
}

impl Replay {
    fn new(capacity: usize, dim: usize) -> Replay {
        Replay {
            dim,
            capacity,
            len: 0,
            next: 0,
            obs: vec![0.0; capacity * dim],
            next_obs: vec![0.0; capacity * dim],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            terminal: vec![false; capacity],
        }
    }

    fn push(&mut self, obs: &[f64], action: usize, reward: f64, next: &[f64], terminal: bool) {
        let (i, d) = (self.next, self.dim);
        self.obs[i * d..(i + 1) * d].copy_from_slice(obs);
        self.next_obs[i * d..(i + 1) * d].copy_from_slice(next);
        self.actions[i] = action;
        self.rewards[i] = reward;
        self.terminal[i] = terminal;
        self.next = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }
}

/// Trains a Q-network in `env` (whose actions must be a discrete `space`) for at least
/// `total_steps` environment steps; `on_report` is called every `report_every` steps.
pub fn train(
    config: DqnConfig,
    env: &mut dyn Environment,
    space: ActionSpace,
    total_steps: u64,
    report_every: u64,
    seed: u64,
    mut on_report: impl FnMut(&DqnReport, &QAgent) -> Result<()>,
) -> Result<(QAgent, Vec<DqnReport>)> {
    let d = env.observation_dim();
    config.validate(d)?;
    if env.len() != config.envs {
        return Err(Error::invalid(
            "dqn environment",
            format!("{} worlds", env.len()),
            format!("{} worlds (dqn envs)", config.envs),
        ));
    }
    let ActionSpace::Discrete { actions } = &space else {
        return Err(Error::invalid(
            "dqn action space",
            "continuous",
            "a discrete action space",
        ));
    };
    let k = actions.len();
    let mut sizes = vec![d];
    sizes.extend_from_slice(&config.hidden);
    sizes.push(k);
    let mut agent = QAgent {
        space: space.clone(),
        q: Net::new(&sizes, config.activation, derive(seed, 1))?,
    };
    let mut target = agent.q.clone();
    let mut opt = Adam::new(agent.q.param_count(), config.lr)?;
    let mut rng = StdRng::seed_from_u64(derive(seed, 2));
    let mut replay = Replay::new(config.buffer, d);
    let n = config.envs;
    let vector_steps = total_steps.div_ceil(n as u64).max(1);
    let decay_steps = (config.exploration_fraction * total_steps as f64).max(1.0);
    let report_every = report_every.max(1);
    let (mut steps, mut updates) = (0u64, 0u64);
    let mut history = Vec::new();
    let mut period = DqnReport {
        steps: 0,
        updates: 0,
        episodes: Vec::new(),
        loss: 0.0,
        mean_q: 0.0,
        epsilon: config.epsilon_start,
    };
    let (mut batches, mut next_report) = (0u64, report_every);
    for t in 0..vector_steps {
        let frac = (steps as f64 / decay_steps).min(1.0);
        let epsilon = config.epsilon_start + frac * (config.epsilon_end - config.epsilon_start);
        let obs = env.observations().to_vec();
        let greedy = agent.act(&obs, n)?;
        let chosen: Vec<f64> = greedy
            .iter()
            .map(|&g| {
                if rng.random::<f64>() < epsilon {
                    rng.random_range(0..k) as f64
                } else {
                    g
                }
            })
            .collect();
        let step = env.step(&chosen)?;
        for i in 0..n {
            replay.push(
                &obs[i * d..(i + 1) * d],
                chosen[i] as usize,
                step.rewards[i],
                &step.final_observations[i * d..(i + 1) * d],
                step.terminated[i],
            );
        }
        period
            .episodes
            .extend(step.ended.iter().map(|&e| Episode::from(e)));
        steps += n as u64;
        if steps >= config.learning_starts as u64
            && replay.len >= config.minibatch
            && (t + 1).is_multiple_of(config.train_every as u64)
        {
            for _ in 0..config.gradient_steps {
                let batch: Vec<usize> = (0..config.minibatch)
                    .map(|_| rng.random_range(0..replay.len))
                    .collect();
                let (loss, mean_q, grad) =
                    minibatch_grad(&agent.q, &target, &replay, &batch, &config)?;
                let mut grad = grad;
                clip_global_norm(&mut grad, config.max_grad_norm);
                opt.step(agent.q.params_mut(), &grad)?;
                updates += 1;
                if updates.is_multiple_of(config.target_every as u64) {
                    for (t, p) in target.params_mut().iter_mut().zip(agent.q.params()) {
                        *t = config.tau * p + (1.0 - config.tau) * *t;
                    }
                }
                period.loss += loss;
                period.mean_q += mean_q;
                batches += 1;
            }
        }
        if steps >= next_report || t + 1 == vector_steps {
            let b = batches.max(1) as f64;
            period.loss /= b;
            period.mean_q /= b;
            period.steps = steps;
            period.updates = updates;
            period.epsilon = epsilon;
            on_report(&period, &agent)?;
            history.push(std::mem::replace(
                &mut period,
                DqnReport {
                    steps: 0,
                    updates: 0,
                    episodes: Vec::new(),
                    loss: 0.0,
                    mean_q: 0.0,
                    epsilon,
                },
            ));
            batches = 0;
            next_report = steps + report_every;
        }
    }
    Ok((agent, history))
}

/// The Huber loss, the mean Q of the taken actions and the loss gradient of one minibatch.
fn minibatch_grad(
    q: &Net,
    target: &Net,
    replay: &Replay,
    batch: &[usize],
    config: &DqnConfig,
) -> Result<(f64, f64, Vec<f64>)> {
    let m = batch.len() as f64;
    let d = replay.dim;
    let parts: Vec<(f64, f64, Vec<f64>)> = batch
        .par_chunks(CHUNK)
        .map(|rows| {
            let c = rows.len();
            let gather = |src: &[f64]| -> Vec<f64> {
                rows.iter()
                    .flat_map(|&i| src[i * d..(i + 1) * d].iter().copied())
                    .collect()
            };
            let (x, x_next) = (gather(&replay.obs), gather(&replay.next_obs));
            let q_next_target = target.forward(&x_next, c, &mut Tape::default())?.to_vec();
            let k = target.output_dim();
            let q_next_online = if config.double {
                Some(q.forward(&x_next, c, &mut Tape::default())?.to_vec())
            } else {
                None
            };
            let mut tape = Tape::default();
            let q_now = q.forward(&x, c, &mut tape)?.to_vec();
            let mut d_out = vec![0.0; q_now.len()];
            let (mut loss, mut mean_q) = (0.0, 0.0);
            for (j, &i) in rows.iter().enumerate() {
                let row_t = &q_next_target[j * k..(j + 1) * k];
                let best = match &q_next_online {
                    Some(online) => argmax(&online[j * k..(j + 1) * k]),
                    None => argmax(row_t),
                };
                let bootstrap = if replay.terminal[i] {
                    0.0
                } else {
                    config.gamma * row_t[best]
                };
                let y = replay.rewards[i] + bootstrap;
                let a = replay.actions[i];
                let err = q_now[j * k + a] - y;
                // Huber with δ = 1.
                let (l, g) = if err.abs() <= 1.0 {
                    (0.5 * err * err, err)
                } else {
                    (err.abs() - 0.5, err.signum())
                };
                loss += l / m;
                mean_q += q_now[j * k + a] / m;
                d_out[j * k + a] = g / m;
            }
            let mut grad = vec![0.0; q.param_count()];
            q.backward(&tape, &d_out, &mut grad, None)?;
            Ok((loss, mean_q, grad))
        })
        .collect::<Vec<Result<_>>>()
        .into_iter()
        .collect::<Result<_>>()?;
    let mut grad = vec![0.0; q.param_count()];
    let (mut loss, mut mean_q) = (0.0, 0.0);
    for (l, mq, g) in parts {
        loss += l;
        mean_q += mq;
        for (a, b) in grad.iter_mut().zip(&g) {
            *a += b;
        }
    }
    Ok((loss, mean_q, grad))
}
