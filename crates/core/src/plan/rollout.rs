//! The batched rollout of a population of candidates through a learned model, shared by the
//! exploration MPC and RH-UCRL: one `predict` per time step for the whole population, with the
//! strategy's hallucination, the objective and the safety penalty.

use rand::RngExt;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

use super::icem::Scores;
use super::mpc_config::MpcConfig;
use super::objective::{Objective, Strategy};
use crate::error::Result;
use crate::model::{MemberPredictions, Model, Prediction};

/// A state magnitude no physical system reaches in its own units: beyond it a rollout has run
/// away (and its f32 network inputs would soon overflow).
const RUNAWAY: f64 = 1e9;

/// The score of a candidate whose rollout diverged: below every real one, and far enough from
/// `f64::MIN` that the robust planners' sums and means of several such scores stay finite
/// (iCEM refuses a non-finite score). A pessimistic adversary counts a runaway as the worst
/// case for the agent; the trust region keeps rollouts from running away at all.
pub(crate) const DIVERGED_SCORE: f64 = -1e300;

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
    /// Each row's state before the step, to fall back on when the step diverges.
    previous: Vec<f64>,
    /// Rows whose rollout diverged: scored as the worst candidate.
    diverged: Vec<bool>,
    /// Summed epistemic stds per row and dimension (the safety box).
    widths: Vec<f64>,
    prediction: Prediction,
    members: MemberPredictions,
    /// Each action's (centre, half-width), for the action cost; empty: no cost.
    action_box: Vec<(f64, f64)>,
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
            previous: Vec::new(),
            diverged: Vec::new(),
            widths: Vec::new(),
            prediction: Prediction::default(),
            members: MemberPredictions::default(),
            action_box: Vec::new(),
        }
    }

    /// Charges the exploration reward [`MpcConfig::action_cost`] for actions, rescaled by
    /// these bounds (when the cost is set).
    pub(crate) fn with_action_cost(mut self, low: &[f64], high: &[f64]) -> Self {
        if self.config.action_cost > 0.0 {
            self.action_box = low
                .iter()
                .zip(high)
                .map(|(l, h)| (0.5 * (l + h), (0.5 * (h - l)).max(f64::MIN_POSITIVE)))
                .collect();
        }
        self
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
        self.diverged.clear();
        self.diverged.resize(rows, false);
        let trust = self.trust_box(model);
        let cap = self.sigma_caps(model);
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
            self.previous.clone_from(&self.states);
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
                    let cost = self.config.action_cost;
                    for (r, score) in self.row_scores.iter_mut().enumerate() {
                        *score += reward.of(p, r, floor, cap.as_deref());
                        if !self.action_box.is_empty() {
                            let a = &self.actions[r * da..(r + 1) * da];
                            let effort: f64 = a
                                .iter()
                                .zip(&self.action_box)
                                .map(|(v, (mid, half))| ((v - mid) / half).powi(2))
                                .sum();
                            *score -= cost * effort;
                        }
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
            if let Some((lo, hi)) = &trust {
                for row in self.states.chunks_exact_mut(ds) {
                    for ((v, l), h) in row.iter_mut().zip(lo).zip(hi) {
                        *v = v.clamp(*l, *h);
                    }
                }
            }
            // A hallucinated state that ran away (non-finite, or beyond any physical scale)
            // ends its candidate's chances, not the run: the row keeps its last state, so that
            // the model's next inputs stay finite, and its candidate scores worst.
            for (r, row) in self.states.chunks_exact_mut(ds).enumerate() {
                if row.iter().any(|v| !v.is_finite() || v.abs() > RUNAWAY) {
                    self.diverged[r] = true;
                    row.copy_from_slice(&self.previous[r * ds..(r + 1) * ds]);
                }
            }
        }
        for (i, score) in scores[..n].iter_mut().enumerate() {
            let rows = i * particles..(i + 1) * particles;
            *score = if self.diverged[rows.clone()].iter().any(|&d| d) {
                DIVERGED_SCORE
            } else {
                self.row_scores[rows].iter().sum::<f64>() / particles as f64
            };
        }
        Ok(())
    }

    /// Each output's cap on σ_ep in the exploration reward, `sigma_cap · scale`.
    fn sigma_caps(&self, model: &dyn Model) -> Option<Vec<f64>> {
        let c = self.config.sigma_cap?;
        let scale = model.output_scale()?;
        (scale.len() == self.ds).then(|| scale.iter().map(|s| c * s).collect())
    }

    /// The box `mean ± k · scale` of the model's state inputs, with `k` the trust region.
    fn trust_box(&self, model: &dyn Model) -> Option<(Vec<f64>, Vec<f64>)> {
        let k = self.config.trust_region?;
        let (mean, scale) = model.input_scaling()?;
        if mean.len() < self.ds || scale.len() < self.ds {
            return None;
        }
        let lo = (0..self.ds).map(|j| mean[j] - k * scale[j]).collect();
        let hi = (0..self.ds).map(|j| mean[j] + k * scale[j]).collect();
        Some((lo, hi))
    }
}
