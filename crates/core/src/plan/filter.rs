//! A predictive safety filter: the action a planner proposes is kept when a safe way to
//! continue exists, and otherwise replaced by the nearest action that has one.
//!
//! At each step the filter looks for a *backup plan* of `horizon` actions whose first action is
//! as close as possible to the proposal and along which the model's mean keeps every state
//! constraint tightened by the confidence box of [`crate::plan::Safety`]
//! (`a·ŝ_t ≤ b − β Σ_j |a_j| α_j w_t,j`, with `w_t` the epistemic stds summed along the plan),
//! ending in the `terminal` set (for example a cart at rest), from where staying safe is easy.
//! The problem is solved as sequential QPs by [`ConvexMpc`] on the model's linearised mean.
//!
//! The check comes first: the proposal followed by the previous step's backup plan (shifted by
//! one step) is rolled out, and if it is safe the proposal passes untouched, with no QP. This
//! is what makes the filter *recursive*: a backup plan found once stays available at the next
//! step as long as the model does not change its mind, so the system is never steered into a
//! state from which no safe continuation is predicted. The margins are computed along that
//! first rollout and kept for the QPs of the step. When no safe plan exists (the start is
//! already outside, or the model's box is too wide) the least unsafe one is used, the soft
//! constraints of [`ConvexMpc`] ranking degrees of violation, and
//! [`Filtered::predicted_violation`] says how far outside it is predicted to go.
//!
//! # Example
//! ```
//! use rfx_core::model::{FitReport, Model, Prediction, Samples};
//! use rfx_core::plan::{FilterConfig, SafetyFilter, StateConstraint};
//! use rfx_core::Bounds;
//!
//! /// A double integrator, Δ(x, v) = (v·dt, u·dt), known exactly.
//! struct Integrator;
//! impl Model for Integrator {
//!     fn name(&self) -> &'static str { "integrator" }
//!     fn input_dim(&self) -> Option<usize> { Some(3) }
//!     fn output_dim(&self) -> Option<usize> { Some(2) }
//!     fn fit(&mut self, _: Samples<'_>) -> rfx_core::Result<FitReport> { Ok(FitReport::default()) }
//!     fn predict_into(&self, x: &[f64], out: &mut Prediction) -> rfx_core::Result<()> {
//!         out.resize(x.len() / 3, 2);
//!         for (r, row) in x.chunks_exact(3).enumerate() {
//!             out.mean[2 * r] = 0.1 * row[1];
//!             out.mean[2 * r + 1] = 0.1 * row[2];
//!         }
//!         Ok(())
//!     }
//! }
//!
//! let mut filter = SafetyFilter::new(FilterConfig { horizon: 20, ..Default::default() })?;
//! let wall = [StateConstraint::upper(2, 0, 1.0)]; // x ≤ 1
//! let bounds = Bounds::symmetric_unit(1);
//! // At x = 0.8 moving right at 0.9, pushing on cannot stop in time: the filter brakes.
//! let out = filter.project(&Integrator, &[1.0, 1.0], &[0.8, 0.9], &[1.0], &wall, 2.0, &bounds)?;
//! assert!(out.intervened && out.action[0] < 0.0);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use crate::error::{Error, Result};
use crate::model::{Model, Prediction};
use crate::plan::convex::{
    ConvexMpc, ConvexMpcConfig, Limits, Tracking, clip_rows, validate_constraint,
};
use crate::plan::safety::StateConstraint;
use crate::plan::{ConvexPlan, QpStatus};
use crate::system::Bounds;

/// Settings of the safety filter.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FilterConfig {
    /// Length of the backup plan (steps): long enough to come to rest from any speed
    /// the planner may reach.
    pub horizon: usize,
    /// Most QPs per step.
    pub iterations: usize,
    /// Constraints the backup plan must end in, on top of the path constraints: a set from
    /// where the system can stay safe (e.g. `|ẋ| ≤ 0.5`).
    pub terminal: Vec<StateConstraint>,
    /// Weight of the backup plan's actions against the distance to the proposal (weight 1);
    /// small, so the filter changes the proposal rather than the backup when it can.
    pub regularisation: f64,
    /// Price of a unit of predicted violation (see [`ConvexMpcConfig::slack_penalty`]).
    pub slack_penalty: f64,
    /// A first action further than this from the proposal (in any component) replaces it
    /// and counts as an intervention; closer, the proposal is applied as it is (the rest is
    /// the interior-point solver's tolerance, not a correction).
    pub tolerance: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            horizon: 30,
            iterations: 3,
            terminal: Vec::new(),
            regularisation: 1e-3,
            slack_penalty: 1e4,
            tolerance: 1e-3,
        }
    }
}

impl FilterConfig {
    /// Checks every field; `obs_dim` checks the terminal constraints' length too.
    pub fn validate(&self, obs_dim: Option<usize>) -> Result<()> {
        if self.horizon == 0 {
            return Err(Error::invalid("horizon", 0, "at least 1 step"));
        }
        if self.iterations == 0 {
            return Err(Error::invalid("iterations", 0, "at least 1"));
        }
        if !(self.slack_penalty.is_finite() && self.slack_penalty > 0.0) {
            return Err(Error::invalid(
                "slack_penalty",
                self.slack_penalty,
                "finite and > 0",
            ));
        }
        for (name, v) in [
            ("regularisation", self.regularisation),
            ("tolerance", self.tolerance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(name, v, "finite and > 0"));
            }
        }
        for c in &self.terminal {
            match obs_dim {
                Some(d) => validate_constraint(c, d)?,
                None => validate_constraint(c, c.coefficients.len())?,
            }
        }
        Ok(())
    }

    fn mpc_config(&self) -> ConvexMpcConfig {
        ConvexMpcConfig {
            horizon: self.horizon,
            iterations: self.iterations,
            // The whole box: the filter must be free to reverse the proposal in one QP.
            trust_region: 2.0,
            slack_penalty: self.slack_penalty,
            terminal_weight: 1.0,
            ..ConvexMpcConfig::default()
        }
    }
}

/// What the filter did with one proposal.
#[derive(Debug, Clone, PartialEq)]
pub struct Filtered {
    /// The action to apply.
    pub action: Vec<f64>,
    /// Whether it differs from the proposal (by more than the tolerance).
    pub intervened: bool,
    /// Largest predicted violation of the tightened constraints along the backup plan
    /// (0: a safe continuation is predicted).
    pub predicted_violation: f64,
    /// QPs solved (0 when the proposal passed the check).
    pub iterations: usize,
    /// The last QP's status (`Solved` when none ran).
    pub status: QpStatus,
}

/// The safety filter, holding its backup plan between steps.
#[derive(Debug, Clone)]
pub struct SafetyFilter {
    config: FilterConfig,
    mpc: ConvexMpc,
}

impl SafetyFilter {
    /// A filter; the configuration is validated here.
    pub fn new(config: FilterConfig) -> Result<Self> {
        config.validate(None)?;
        let mpc = ConvexMpc::new(config.mpc_config())?;
        Ok(SafetyFilter { config, mpc })
    }

    /// The settings.
    pub fn config(&self) -> &FilterConfig {
        &self.config
    }

    /// Forgets the backup plan (call at a new episode).
    pub fn reset(&mut self) {
        self.mpc.reset();
    }

    /// Filters `proposal` at `state`: `constraints` hold along the backup plan on the box of
    /// half-width `beta · scale ∘ w_t` (`scale` the calibration α per state dimension).
    #[allow(clippy::too_many_arguments)] // the pieces of one safety question
    pub fn project(
        &mut self,
        model: &dyn Model,
        scale: &[f64],
        state: &[f64],
        proposal: &[f64],
        constraints: &[StateConstraint],
        beta: f64,
        action_bounds: &Bounds,
    ) -> Result<Filtered> {
        let (ds, da) = (state.len(), action_bounds.dim());
        let h = self.config.horizon;
        crate::error::check_finite("safety filter proposal", proposal, da)?;
        crate::error::check_finite("safety filter scale", scale, ds)?;
        if !(beta.is_finite() && beta >= 0.0) {
            return Err(Error::invalid(
                "safety filter beta",
                beta,
                "finite and >= 0",
            ));
        }
        let tracking = Tracking::new(
            vec![0.0; ds],
            vec![0.0; ds],
            vec![self.config.regularisation; da],
        )?
        .with_first_action(proposal.to_vec(), 1.0);
        let probe = Limits {
            path: constraints,
            terminal: &self.config.terminal,
            ..Limits::default()
        };
        self.mpc
            .check(model, state, &tracking, &probe, action_bounds)?;

        let mut u = self.mpc.warm_start(action_bounds);
        u[..da].copy_from_slice(proposal);
        clip_rows(&mut u[..da], action_bounds);
        let (states, stds, jac) = rollout_with_stds(model, scale, state, &u, da)?;
        let per_constraint: Vec<Vec<f64>> = constraints
            .iter()
            .map(|c| worst_case(&c.coefficients, &stds, &jac, ds, ds + da, h))
            .collect();
        // Laid out step-major, as `Limits` reads them.
        let path_margins: Vec<f64> = (0..h)
            .flat_map(|t| per_constraint.iter().map(move |w| beta * w[t]))
            .collect();
        if let Some(v) = path_margins.iter().find(|v| !v.is_finite()) {
            return Err(Error::Plan {
                planner: "safety filter margin",
                reason: format!("a constraint's margin is {v}"),
            });
        }
        let limits = Limits {
            path: constraints,
            path_margins: &path_margins,
            terminal: &self.config.terminal,
            terminal_margins: &[],
        };
        let safe = (1..=h).all(|t| {
            let st = &states[t * ds..(t + 1) * ds];
            limits.at(t, h).all(|(c, m)| {
                let v: f64 = c.coefficients.iter().zip(st).map(|(a, s)| a * s).sum();
                v <= c.bound - m
            })
        });
        if safe {
            self.mpc.set_nominal(u);
            return Ok(Filtered {
                action: proposal.to_vec(),
                intervened: false,
                predicted_violation: 0.0,
                iterations: 0,
                status: QpStatus::Solved,
            });
        }
        let plan: ConvexPlan =
            self.mpc
                .solve(model, state, u, &tracking, &limits, action_bounds)?;
        let intervened = plan
            .action
            .iter()
            .zip(proposal)
            .any(|(a, p)| (a - p).abs() > self.config.tolerance);
        // Within the tolerance the difference is the solver's, not a correction.
        let action = if intervened {
            plan.action
        } else {
            proposal.to_vec()
        };
        Ok(Filtered {
            action,
            intervened,
            predicted_violation: plan.max_violation,
            iterations: plan.iterations,
            status: plan.status,
        })
    }
}

/// The mean rollout along `u` (`(h + 1) × ds` states), the calibrated epistemic stds
/// `α ∘ σ_ep` at each step (`h × ds`) and the mean's Jacobians there (`h × ds × (ds + da)`).
fn rollout_with_stds(
    model: &dyn Model,
    scale: &[f64],
    state: &[f64],
    u: &[f64],
    da: usize,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let ds = state.len();
    let h = u.len() / da;
    let din = ds + da;
    let mut states = Vec::with_capacity((h + 1) * ds);
    let mut stds = Vec::with_capacity(h * ds);
    states.extend_from_slice(state);
    let mut inputs = Vec::with_capacity(h * din);
    let mut p = Prediction::default();
    for t in 0..h {
        let row = inputs.len();
        inputs.extend_from_slice(&states[t * ds..(t + 1) * ds]);
        inputs.extend_from_slice(&u[t * da..(t + 1) * da]);
        model.predict_into(&inputs[row..], &mut p)?;
        for i in 0..ds {
            let next = states[t * ds + i] + p.mean[i];
            if !next.is_finite() {
                return Err(Error::Numerical {
                    what: "safety filter rollout",
                    reason: format!("the model predicted a non-finite state at step {t}"),
                });
            }
            states.push(next);
            stds.push(scale[i] * p.epistemic_std[i]);
        }
    }
    let mut jac = Vec::new();
    model.mean_jacobian_into(&inputs, &mut jac)?;
    Ok((states, stds, jac))
}

/// The worst case of `c · e_t` at steps `t = 1..=h` over model errors `|d_τ,i| ≤ std_τ,i`
/// at every earlier step, carried to step `t` by the linearised dynamics:
/// `e_t = Σ_{τ<t} Φ(t, τ+1) d_τ` with `Φ` the product of `A = I + ∂μ/∂s`, so the worst case
/// is `Σ_τ Σ_i |(Φ(t, τ+1)ᵀ c)_i| std_τ,i`. Computed per constraint direction with adjoints
/// (`g ← Aᵀ g` backwards from `t`), which is exact for the linearisation, unlike propagating
/// a box through `|A|`, whose wrapping grows without bound on a swinging pole.
fn worst_case(c: &[f64], stds: &[f64], jac: &[f64], ds: usize, din: usize, h: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(h);
    let mut g = vec![0.0; ds];
    let mut next = vec![0.0; ds];
    for t in 1..=h {
        g.copy_from_slice(c);
        let mut total = 0.0;
        for tau in (0..t).rev() {
            total += g
                .iter()
                .zip(&stds[tau * ds..(tau + 1) * ds])
                .map(|(g, s)| g.abs() * s)
                .sum::<f64>();
            if tau > 0 {
                // g ← A_τᵀ g, A_τ = I + J_τ (state columns).
                for (k, n) in next.iter_mut().enumerate() {
                    *n = g[k]
                        + (0..ds)
                            .map(|i| jac[(tau * ds + i) * din + k] * g[i])
                            .sum::<f64>();
                }
                g.copy_from_slice(&next);
            }
        }
        out.push(total);
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::worst_case;

    /// `Σ_τ Σ_i |(Φ(t, τ+1)ᵀ c)_i| std_τ,i` with the products formed explicitly.
    fn brute(c: &[f64], stds: &[f64], jac: &[f64], ds: usize, din: usize, h: usize) -> Vec<f64> {
        let a = |t: usize, i: usize, k: usize| {
            jac[(t * ds + i) * din + k] + if i == k { 1.0 } else { 0.0 }
        };
        (1..=h)
            .map(|t| {
                (0..t)
                    .map(|tau| {
                        // Φ(t, τ+1) = A_{t−1} ⋯ A_{τ+1} (identity when τ + 1 = t).
                        let mut phi: Vec<f64> = (0..ds * ds)
                            .map(|k| if k / ds == k % ds { 1.0 } else { 0.0 })
                            .collect();
                        for s in tau + 1..t {
                            let mut next = vec![0.0; ds * ds];
                            for i in 0..ds {
                                for k in 0..ds {
                                    next[i * ds + k] =
                                        (0..ds).map(|m| a(s, i, m) * phi[m * ds + k]).sum();
                                }
                            }
                            phi = next;
                        }
                        (0..ds)
                            .map(|k| {
                                let g: f64 = (0..ds).map(|i| c[i] * phi[i * ds + k]).sum();
                                g.abs() * stds[tau * ds + k]
                            })
                            .sum::<f64>()
                    })
                    .sum()
            })
            .collect()
    }

    #[test]
    fn the_adjoint_worst_case_matches_explicit_products() {
        let (ds, da, h) = (3, 1, 6);
        let din = ds + da;
        // Deterministic pseudo-random entries in [−0.5, 0.5].
        let mut x = 0.37_f64;
        let mut next = || {
            x = (x * 9301.0 + 0.49297).fract();
            x - 0.5
        };
        let jac: Vec<f64> = (0..h * ds * din).map(|_| next()).collect();
        let stds: Vec<f64> = (0..h * ds).map(|_| next().abs()).collect();
        let c = [1.0, -0.5, 0.25];
        let fast = worst_case(&c, &stds, &jac, ds, din, h);
        let slow = brute(&c, &stds, &jac, ds, din, h);
        for (f, s) in fast.iter().zip(&slow) {
            assert!(
                (f - s).abs() <= 1e-12 * s.abs().max(1.0),
                "{fast:?} vs {slow:?}"
            );
        }
    }
}
