//! The batched rollout of a population of candidates through a learned model, shared by the
//! exploration MPC and RH-UCRL: one `predict` per time step for the whole population, with the
//! strategy's hallucination, the objective and the safety penalty.

use rand::RngExt;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

use super::icem::Scores;
use super::mpc_config::MpcConfig;
use super::objective::{Objective, Strategy};
use crate::error::{Error, Result};
use crate::model::{MemberPredictions, Model, Prediction};

/// Buffers for rolling out a population; reused across iterations.
pub(crate) struct Rollout<'a> {
    strategy: Strategy,
    config: &'a MpcConfig,
    ds: usize,
    da: usize,
    scale: &'a [f64],
    states: Vec<f64>,
    inputs: Vec<f64>,
    actions: Vec<f64>,
    rewards: Vec<f64>,
    row_scores: Vec<f64>,
    /// Summed epistemic stds per row and dimension (the safety box).
    widths: Vec<f64>,
    prediction: Prediction,
    members: MemberPredictions,
}

impl<'a> Rollout<'a> {
    pub(crate) fn new(
        strategy: Strategy,
        config: &'a MpcConfig,
        ds: usize,
        da: usize,
        scale: &'a [f64],
    ) -> Self {
        Rollout {
            strategy,
            config,
            ds,
            da,
            scale,
            states: Vec::new(),
            inputs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            row_scores: Vec::new(),
            widths: Vec::new(),
            prediction: Prediction::default(),
            members: MemberPredictions::default(),
        }
    }

    /// Whether a rollout draws noise: aleatoric samples, ORX's η or PETS's member per row.
    /// Without any, a candidate's particles are identical (one is rolled out for all) and its
    /// score is the same every time it is evaluated.
    pub(crate) fn draws_noise(&self) -> bool {
        self.config.sample_aleatoric || matches!(self.strategy, Strategy::Orx | Strategy::Pets)
    }

    /// [`Scores`] of this rollout's objective, for iCEM.
    pub(crate) fn scores(&self) -> Scores {
        if self.draws_noise() {
            Scores::Redrawn
        } else {
            Scores::Repeatable
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn evaluate(
        &mut self,
        model: &dyn Model,
        start: &[f64],
        candidates: &[f64],
        n: usize,
        objective: Objective<'_>,
        rng: &mut StdRng,
        scores: &mut [f64],
    ) -> Result<()> {
        let (ds, da) = (self.ds, self.da);
        let step = if self.strategy.optimises_eta() {
            da + ds
        } else {
            da
        };
        let horizon = candidates.len() / (n * step);
        // Row r rolls out candidate r / particles; identical particles are one row.
        let particles = if self.draws_noise() {
            self.config.particles
        } else {
            1
        };
        let rows = n * particles;
        self.states.clear();
        for _ in 0..rows {
            self.states.extend_from_slice(start);
        }
        self.row_scores.clear();
        self.row_scores.resize(rows, 0.0);
        if self.config.safety.is_some() {
            self.widths.clear();
            self.widths.resize(rows * ds, 0.0);
        }
        self.inputs.resize(rows * (ds + da), 0.0);
        self.actions.resize(rows * da, 0.0);
        self.rewards.resize(rows, 0.0);
        let beta = self.config.beta;
        let floor = self.config.noise_floor;
        let reward = self.config.reward;
        // A task on the mean model reads no std: η = 0, no noise, no information gain.
        let mean_only = self.strategy == Strategy::Mean
            && matches!(objective, Objective::Task(_))
            && !self.config.sample_aleatoric;
        for t in 0..horizon {
            for r in 0..rows {
                let i = r / particles;
                let c = &candidates[(i * horizon + t) * step..(i * horizon + t) * step + da];
                self.inputs[r * (ds + da)..r * (ds + da) + ds]
                    .copy_from_slice(&self.states[r * ds..(r + 1) * ds]);
                self.inputs[r * (ds + da) + ds..(r + 1) * (ds + da)].copy_from_slice(c);
                self.actions[r * da..(r + 1) * da].copy_from_slice(c);
            }
            if mean_only {
                model.predict_mean_into(&self.inputs, &mut self.prediction)?;
            } else {
                model.predict_into(&self.inputs, &mut self.prediction)?;
            }
            let p = &self.prediction;
            match objective {
                Objective::InformationGain => {
                    for (r, score) in self.row_scores.iter_mut().enumerate() {
                        *score += reward.of(p, r, floor);
                    }
                }
                Objective::Task(task) => {
                    task.reward_batch(&self.states, &self.actions, &mut self.rewards)?;
                    for (score, r) in self.row_scores.iter_mut().zip(&self.rewards) {
                        *score += r;
                    }
                }
            }
            if self.strategy == Strategy::Pets {
                model.predict_members_into(&self.inputs, &mut self.members)?;
                let k = self.members.members();
                for r in 0..rows {
                    let m = rng.random_range(0..k);
                    let mean = self.members.member_mean(m, r);
                    for (s, d) in self.states[r * ds..(r + 1) * ds].iter_mut().zip(mean) {
                        *s += d;
                    }
                }
            } else {
                for r in 0..rows {
                    let i = r / particles;
                    for j in 0..ds {
                        let eta = match self.strategy {
                            Strategy::Opax | Strategy::Hucrl => {
                                candidates[(i * horizon + t) * step + da + j]
                            }
                            Strategy::Orx => rng.random_range(-1.0..=1.0),
                            _ => 0.0,
                        };
                        let k = r * ds + j;
                        self.states[k] += if mean_only {
                            p.mean[k]
                        } else {
                            p.mean[k] + beta * self.scale[j] * p.epistemic_std[k] * eta
                        };
                    }
                }
            }
            if self.config.sample_aleatoric {
                for (s, sd) in self.states.iter_mut().zip(&p.aleatoric_std) {
                    let e: f64 = StandardNormal.sample(rng);
                    *s += sd * e;
                }
            }
            if let Some(safety) = &self.config.safety {
                // Mean-only rollouts have no std: their box is the point itself.
                if !mean_only {
                    for (w, sd) in self.widths.iter_mut().zip(&p.epistemic_std) {
                        *w += sd;
                    }
                }
                for (r, score) in self.row_scores.iter_mut().enumerate() {
                    let state = &self.states[r * ds..(r + 1) * ds];
                    let width = &self.widths[r * ds..(r + 1) * ds];
                    for c in &safety.constraints {
                        let mut worst = -c.bound;
                        for (j, a) in c.coefficients.iter().enumerate() {
                            worst +=
                                a * state[j] + safety.beta * a.abs() * self.scale[j] * width[j];
                        }
                        if worst > 0.0 {
                            *score -= safety.penalty * (1.0 + worst);
                        }
                    }
                }
            }
            if let Some(k) = self.states.iter().position(|v| !v.is_finite()) {
                return Err(Error::Numerical {
                    what: "model rollout",
                    reason: format!(
                        "candidate {} reached a non-finite state at step {t}",
                        k / ds / particles
                    ),
                });
            }
        }
        for (i, score) in scores[..n].iter_mut().enumerate() {
            *score = self.row_scores[i * particles..(i + 1) * particles]
                .iter()
                .sum::<f64>()
                / particles as f64;
        }
        Ok(())
    }
}
