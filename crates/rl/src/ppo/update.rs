//! PPO's update: minibatch epochs of the policy objective, A-PPO's regulariser and the
//! critic's loss, each minibatch's gradient summed over fixed chunks in chunk order.

use rand::RngExt;
use rand::seq::SliceRandom;
use rayon::prelude::*;

use super::rollout::Rollout;
use super::{Iteration, ObjectiveKind, Ppo};
use crate::adam::clip_global_norm;
use crate::dist::{Categorical, Gaussian};
use crate::env::ActionSpace;
use crate::net::Tape;
use crate::policy::Policy;
use rfx_core::error::Result;

/// Rows of a minibatch whose gradient one task computes.
const CHUNK: usize = 16;

/// The gradient and losses of one chunk of a minibatch.
struct ChunkGrad {
    actor: Vec<f64>,
    log_std: Vec<f64>,
    critic: Vec<f64>,
    policy_loss: f64,
    value_loss: f64,
    clipped: usize,
    regularizer: f64,
}

impl Ppo {
    pub(super) fn update(&mut self, r: &Rollout, remaining: f64) -> Result<Iteration> {
        let total = r.log_probs.len();
        let d = self.agent.policy.observation_dim();
        let n_actor = self.agent.policy.actor().param_count();
        let n_std = self.agent.policy.log_std().len();
        // The ball in normalised units: the normaliser's scale maps raw radii into it.
        let z_radius: Option<Vec<f64>> = self.config.regularizer.as_ref().map(|reg| {
            let scale = reg.scale(1.0 - remaining);
            let var = self
                .agent
                .policy
                .normalizer()
                .stats()
                .filter(|s| s.count() > 0.0)
                .map(|s| s.variance());
            reg.radius
                .iter()
                .enumerate()
                .map(|(j, e)| match &var {
                    Some(v) => scale * e / (v[j] + 1e-8).sqrt(),
                    None => scale * e,
                })
                .collect()
        });
        let mut index: Vec<usize> = (0..total).collect();
        let (mut policy_loss, mut value_loss, mut clipped, mut reg_sum) = (0.0, 0.0, 0, 0.0);
        for epoch in 0..self.config.epochs {
            index.shuffle(&mut self.rng);
            let last_epoch = epoch + 1 == self.config.epochs;
            if last_epoch {
                (policy_loss, value_loss, clipped, reg_sum) = (0.0, 0.0, 0, 0.0);
            }
            let mut batches = 0usize;
            for batch in index.chunks(self.config.minibatch) {
                let m = batch.len();
                let adv = normalized(batch.iter().map(|&i| r.advantages[i]));
                let noise: Vec<f64> = if z_radius.is_some() {
                    (0..m * d)
                        .map(|_| self.rng.random_range(-1.0..=1.0))
                        .collect()
                } else {
                    Vec::new()
                };
                let grads: Vec<ChunkGrad> = batch
                    .par_chunks(CHUNK)
                    .enumerate()
                    .map(|(c, rows)| {
                        let lo = c * CHUNK;
                        let noise = if noise.is_empty() {
                            &[][..]
                        } else {
                            &noise[lo * d..(lo + rows.len()) * d]
                        };
                        self.chunk_grad(
                            r,
                            rows,
                            &adv[lo..lo + rows.len()],
                            m,
                            z_radius.as_deref(),
                            noise,
                        )
                    })
                    .collect::<Vec<Result<ChunkGrad>>>()
                    .into_iter()
                    .collect::<Result<_>>()?;
                let mut g_actor = vec![0.0; n_actor + n_std];
                let mut g_critic = vec![0.0; self.agent.critic.param_count()];
                for g in &grads {
                    for (a, b) in g_actor.iter_mut().zip(g.actor.iter().chain(&g.log_std)) {
                        *a += b;
                    }
                    for (a, b) in g_critic.iter_mut().zip(&g.critic) {
                        *a += b;
                    }
                    if last_epoch {
                        policy_loss += g.policy_loss;
                        value_loss += g.value_loss;
                        clipped += g.clipped;
                        reg_sum += g.regularizer;
                    }
                }
                clip_global_norm(&mut g_actor, self.config.max_grad_norm);
                clip_global_norm(&mut g_critic, self.config.max_grad_norm);
                let mut params = Vec::with_capacity(n_actor + n_std);
                params.extend_from_slice(self.agent.policy.actor().params());
                params.extend_from_slice(self.agent.policy.log_std());
                self.actor_opt.step(&mut params, &g_actor)?;
                self.agent
                    .policy
                    .actor_mut()
                    .params_mut()
                    .copy_from_slice(&params[..n_actor]);
                self.agent
                    .policy
                    .log_std_mut()
                    .copy_from_slice(&params[n_actor..]);
                self.critic_opt
                    .step(self.agent.critic.params_mut(), &g_critic)?;
                batches += 1;
            }
            if last_epoch {
                let b = batches.max(1) as f64;
                policy_loss /= b;
                value_loss /= b;
                reg_sum /= b;
            }
        }
        let (kl, entropy) = self.kl_and_entropy(r)?;
        let beta_used = self.beta;
        if self.config.objective.kind == ObjectiveKind::AdaptiveKl {
            let target = self.config.objective.kl_target;
            if kl > 1.5 * target {
                self.beta *= 2.0;
            } else if kl < target / 1.5 {
                self.beta /= 2.0;
            }
        }
        Ok(Iteration {
            iteration: 0,
            steps: 0,
            episodes: Vec::new(),
            policy_loss,
            value_loss,
            entropy,
            kl,
            beta: beta_used,
            clip_fraction: clipped as f64 / total as f64,
            regularizer: reg_sum,
            lr: 0.0,
        })
    }

    /// The loss gradients of minibatch rows `rows` (global rollout indices); `adv` their
    /// normalised advantages, `m` the minibatch size every mean divides by.
    fn chunk_grad(
        &self,
        r: &Rollout,
        rows: &[usize],
        adv: &[f64],
        m: usize,
        z_radius: Option<&[f64]>,
        noise: &[f64],
    ) -> Result<ChunkGrad> {
        let policy = &self.agent.policy;
        let space = policy.space();
        let d = policy.observation_dim();
        let (pd, k) = (space.policy_dim(), space.net_outputs());
        let c = rows.len();
        let inv_m = 1.0 / m as f64;
        let z: Vec<f64> = rows
            .iter()
            .flat_map(|&i| r.z[i * d..(i + 1) * d].iter().copied())
            .collect();
        let mut tape = Tape::default();
        let out = policy.actor().forward(&z, c, &mut tape)?.to_vec();
        let mut d_out = vec![0.0; c * k];
        let mut d_log_std = vec![0.0; policy.log_std().len()];
        let (mut policy_loss, mut clipped) = (0.0, 0usize);
        for (j, &i) in rows.iter().enumerate() {
            let new = &out[j * k..(j + 1) * k];
            let old = &r.outputs[i * k..(i + 1) * k];
            let action = &r.actions[i * pd..(i + 1) * pd];
            let ratio = (policy.log_prob(new, action) - r.log_probs[i]).exp();
            let a = adv[j];
            // ∂loss/∂ log π(a|s) of this row, before the 1/m of the mean.
            let (loss, d_logp) = match self.config.objective.kind {
                ObjectiveKind::Clip => {
                    let range = self.config.objective.clip_range;
                    let clamped = ratio.clamp(1.0 - range, 1.0 + range);
                    if (ratio - clamped).abs() > 0.0 {
                        clipped += 1;
                    }
                    if ratio * a <= clamped * a {
                        (-ratio * a, -ratio * a)
                    } else {
                        (-clamped * a, 0.0)
                    }
                }
                ObjectiveKind::AdaptiveKl => (-ratio * a, -ratio * a),
            };
            policy_loss += loss * inv_m;
            let row_grad = &mut d_out[j * k..(j + 1) * k];
            let ent = self.config.entropy_coef;
            match space {
                ActionSpace::Continuous { .. } => {
                    let g_new = Gaussian {
                        mean: new,
                        log_std: policy.log_std(),
                    };
                    g_new.log_prob_grad(action, d_logp * inv_m, row_grad, &mut d_log_std);
                    for s in d_log_std.iter_mut() {
                        *s -= ent * inv_m;
                    }
                    if self.beta > 0.0 {
                        let g_old = Gaussian {
                            mean: old,
                            log_std: policy.log_std(),
                        };
                        // The old log-std is the one the data was collected with; the policy
                        // stores only the current one, so the KL term treats the std as
                        // unchanged within an update and penalises the mean's move.
                        g_old.kl_grad_mean(&g_new, self.beta * inv_m, row_grad);
                    }
                }
                ActionSpace::Discrete { .. } => {
                    let c_new = Categorical::new(new);
                    c_new.log_prob_grad(action[0] as usize, d_logp * inv_m, row_grad);
                    if ent > 0.0 {
                        c_new.entropy_grad(-ent * inv_m, row_grad);
                    }
                    if self.beta > 0.0 {
                        Categorical::new(old).kl_grad_other(&c_new, self.beta * inv_m, row_grad);
                    }
                }
            }
        }
        let mut g_actor = vec![0.0; policy.actor().param_count()];
        policy.actor().backward(&tape, &d_out, &mut g_actor, None)?;
        let mut regularizer = 0.0;
        if let (Some(reg), Some(radius)) = (&self.config.regularizer, z_radius) {
            let (value, _) = regularizer_grad(
                policy,
                &z,
                &out,
                radius,
                noise,
                reg.steps,
                reg.weight * inv_m,
                &mut g_actor,
            )?;
            regularizer = value * inv_m;
        }
        // The critic.
        let mut tape_v = Tape::default();
        let v = self.agent.critic.forward(&z, c, &mut tape_v)?.to_vec();
        let mut d_v = vec![0.0; c];
        let mut value_loss = 0.0;
        for (j, &i) in rows.iter().enumerate() {
            let err = v[j] - r.returns[i];
            value_loss += err * err * inv_m;
            d_v[j] = 2.0 * err * inv_m;
        }
        let mut g_critic = vec![0.0; self.agent.critic.param_count()];
        self.agent
            .critic
            .backward(&tape_v, &d_v, &mut g_critic, None)?;
        Ok(ChunkGrad {
            actor: g_actor,
            log_std: d_log_std,
            critic: g_critic,
            policy_loss,
            value_loss,
            clipped,
            regularizer,
        })
    }

    fn kl_and_entropy(&self, r: &Rollout) -> Result<(f64, f64)> {
        let policy = &self.agent.policy;
        let total = r.log_probs.len();
        let out = policy
            .actor()
            .forward(&r.z, total, &mut Tape::default())?
            .to_vec();
        let k = policy.space().net_outputs();
        let (mut kl, mut entropy) = (0.0, 0.0);
        for (new, old) in out.chunks_exact(k).zip(r.outputs.chunks_exact(k)) {
            match policy.space() {
                ActionSpace::Continuous { .. } => {
                    let g_old = Gaussian {
                        mean: old,
                        log_std: policy.log_std(),
                    };
                    let g_new = Gaussian {
                        mean: new,
                        log_std: policy.log_std(),
                    };
                    kl += g_old.kl(&g_new);
                    entropy += g_new.entropy();
                }
                ActionSpace::Discrete { .. } => {
                    let c_new = Categorical::new(new);
                    kl += Categorical::new(old).kl(&c_new);
                    entropy += c_new.entropy();
                }
            }
        }
        Ok((kl / total as f64, entropy / total as f64))
    }
}

/// Mean 0, std 1 (unchanged for fewer than two values or a constant batch).
fn normalized(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let v: Vec<f64> = values.collect();
    if v.len() < 2 {
        return v;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (v.len() - 1) as f64;
    let std = var.sqrt() + 1e-8;
    v.iter().map(|x| (x - mean) / std).collect()
}

/// The perturbed (normalised) observations that maximise `KL(π(·|s) ‖ π(·|s̄))` in the box
/// `|s̄ − z| ≤ radius`, by `steps` projected sign-gradient steps from `z + noise ∘ radius`
/// (`noise` in `[−1, 1]`, one value per entry of `z`).
pub fn maximize_divergence(
    policy: &Policy,
    z: &[f64],
    clean: &[f64],
    radius: &[f64],
    noise: &[f64],
    steps: usize,
) -> Result<Vec<f64>> {
    let d = radius.len();
    let rows = z.len() / d.max(1);
    let mut zbar: Vec<f64> = z
        .iter()
        .zip(noise)
        .enumerate()
        .map(|(i, (x, u))| x + u * radius[i % d])
        .collect();
    let mut tape = Tape::default();
    let (mut out, mut d_out, mut d_z) = (Vec::new(), Vec::new(), vec![0.0; zbar.len()]);
    for _ in 0..steps {
        out.clear();
        out.extend_from_slice(policy.actor().forward(&zbar, rows, &mut tape)?);
        d_out.clear();
        d_out.resize(out.len(), 0.0);
        policy.divergence_rows(clean, &out, 1.0, &mut d_out);
        policy.actor().input_gradient(&tape, &d_out, &mut d_z)?;
        for (i, (x, g)) in zbar.iter_mut().zip(&d_z).enumerate() {
            let r = radius[i % d];
            let centre = z[i];
            *x = (*x + 2.5 * r / steps as f64 * g.signum()).clamp(centre - r, centre + r);
        }
    }
    Ok(zbar)
}

/// A-PPO's regulariser on rows `z` (normalised observations, policy outputs `clean` there):
/// finds s̄ by [`maximize_divergence`] and adds `scale ·` the gradient of
/// `Σ_rows KL(π(·|s) ‖ π(·|s̄))` with respect to the actor's parameters (π(·|s) held fixed)
/// to `grad`. Returns the sum of the KLs and the s̄ found.
#[allow(clippy::too_many_arguments)]
pub fn regularizer_grad(
    policy: &Policy,
    z: &[f64],
    clean: &[f64],
    radius: &[f64],
    noise: &[f64],
    steps: usize,
    scale: f64,
    grad: &mut [f64],
) -> Result<(f64, Vec<f64>)> {
    let d = policy.observation_dim();
    let rows = z.len() / d;
    let zbar = maximize_divergence(policy, z, clean, radius, noise, steps)?;
    let mut tape = Tape::default();
    let out = policy.actor().forward(&zbar, rows, &mut tape)?.to_vec();
    let mut d_out = vec![0.0; out.len()];
    let total = policy.divergence_rows(clean, &out, scale, &mut d_out);
    policy.actor().backward(&tape, &d_out, grad, None)?;
    Ok((total, zbar))
}
