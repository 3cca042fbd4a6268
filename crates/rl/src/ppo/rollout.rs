//! One PPO iteration's rollout: `envs × steps_per_env` transitions with the current policy,
//! and their GAE(λ) advantages and critic targets.

use super::{Episode, Ppo};
use crate::env::Environment;
use crate::gae::{End, Gae};
use crate::net::Tape;
use rfx_core::error::Result;

/// One iteration's rollout, time-major (`index = step × envs + world`).
pub(super) struct Rollout {
    pub(super) z: Vec<f64>,
    pub(super) actions: Vec<f64>,
    pub(super) log_probs: Vec<f64>,
    pub(super) outputs: Vec<f64>,
    pub(super) advantages: Vec<f64>,
    pub(super) returns: Vec<f64>,
}

impl Ppo {
    pub(super) fn collect(&mut self, env: &mut dyn Environment) -> Result<(Rollout, Vec<Episode>)> {
        let (n, t) = (self.config.envs, self.config.steps_per_env);
        let d = self.agent.policy.observation_dim();
        let space = self.agent.policy.space().clone();
        let (pd, k) = (space.policy_dim(), space.net_outputs());
        let total = n * t;
        let mut z = Vec::with_capacity(total * d);
        let mut actions = Vec::with_capacity(total * pd);
        let mut log_probs = Vec::with_capacity(total);
        let mut outputs = Vec::with_capacity(total * k);
        let mut values = Vec::with_capacity(total);
        let mut rewards = Vec::with_capacity(total);
        let mut ends = Vec::with_capacity(total);
        let mut episodes = Vec::new();
        for _ in 0..t {
            let obs = env.observations().to_vec();
            self.agent.policy.normalizer_mut().update(&obs, n)?;
            let (a, lp, out) = self.agent.policy.sample(&obs, n, &mut self.rng)?;
            let zs = self.agent.policy.normalizer().apply(&obs)?;
            let v = self
                .agent
                .critic
                .forward(&zs, n, &mut Tape::default())?
                .to_vec();
            let step = env.step(&a)?;
            let truncated: Vec<usize> = (0..n).filter(|&i| step.truncated[i]).collect();
            let mut bootstrap = vec![0.0; n];
            if !truncated.is_empty() {
                let rows: Vec<f64> = truncated
                    .iter()
                    .flat_map(|&i| step.final_observations[i * d..(i + 1) * d].iter().copied())
                    .collect();
                let vb = self.agent.values(&rows, truncated.len())?;
                for (&i, v) in truncated.iter().zip(vb) {
                    bootstrap[i] = v;
                }
            }
            for ((&terminated, &truncated), &v) in
                step.terminated.iter().zip(&step.truncated).zip(&bootstrap)
            {
                ends.push(if terminated {
                    End::Terminated
                } else if truncated {
                    End::Truncated(v)
                } else {
                    End::Continue
                });
            }
            z.extend_from_slice(&zs);
            actions.extend_from_slice(&a);
            log_probs.extend_from_slice(&lp);
            outputs.extend_from_slice(&out);
            values.extend_from_slice(&v);
            rewards.extend_from_slice(&step.rewards);
            episodes.extend(step.ended.into_iter().map(Episode::from));
        }
        self.steps += total as u64;
        // The rollout's last step bootstraps from the critic wherever the episode goes on.
        let last = self.agent.values(env.observations(), n)?;
        for (i, v) in last.into_iter().enumerate() {
            let e = &mut ends[(t - 1) * n + i];
            if *e == End::Continue {
                *e = End::Truncated(v);
            }
        }
        let gae = Gae::new(self.config.gamma, self.config.lambda)?;
        let mut advantages = vec![0.0; total];
        let mut returns = vec![0.0; total];
        let (mut r_w, mut v_w, mut e_w) = (vec![0.0; t], vec![0.0; t], vec![End::Continue; t]);
        let (mut a_w, mut ret_w) = (vec![0.0; t], vec![0.0; t]);
        for i in 0..n {
            for s in 0..t {
                r_w[s] = rewards[s * n + i];
                v_w[s] = values[s * n + i];
                e_w[s] = ends[s * n + i];
            }
            gae.compute(&r_w, &v_w, &e_w, &mut a_w, &mut ret_w)?;
            for s in 0..t {
                advantages[s * n + i] = a_w[s];
                returns[s * n + i] = ret_w[s];
            }
        }
        Ok((
            Rollout {
                z,
                actions,
                log_probs,
                outputs,
                advantages,
                returns,
            },
            episodes,
        ))
    }
}
