//! Convex MPC on a learned model: sequential quadratic programs solved by clarabel.
//!
//! Each control step tracks a target state with a quadratic cost under box constraints on the
//! actions and linear constraints `a·s ≤ b` on the predicted states:
//!
//! 1. roll the model's mean out from the current state along the nominal action sequence
//!    (the previous step's plan shifted by one, or zeros);
//! 2. linearise there: `s_{t+1} ≈ s̄_{t+1} + A_t δs_t + B_t δu_t` with `A_t = I + ∂μ/∂s`,
//!    `B_t = ∂μ/∂a` from [`Model::mean_jacobian_into`];
//! 3. solve the QP in `(δs, δu, slack)` with the equality-constrained (sparse) formulation,
//!    `|δu| ≤ Δ` as a trust region;
//! 4. accept the step when the nonlinear rollout's cost fell (then keep `Δ`), otherwise halve
//!    `Δ`; stop when the step is below `tolerance`, `Δ` collapses, or after `iterations`.
//!
//! State constraints are **soft**: each carries a slack `e ≥ 0` in `a·s − e ≤ b`, charged
//! `slack_penalty · (e + e²)` in the cost. A state that already violates a constraint (an
//! infeasible start) therefore still gets a plan — the one that returns inside fastest at
//! that price — and [`ConvexPlan::max_violation`] reports how far outside it predicts to be.
//! A penalty of `1e4` against unit-scale tracking costs makes the constraints hard whenever
//! they can be met. Action bounds are hard (they always can be).
//!
//! # Example
//! ```
//! use rfx_core::model::{Model, Prediction, FitReport, Samples};
//! use rfx_core::plan::convex::{ConvexMpc, ConvexMpcConfig, Tracking};
//! use rfx_core::Bounds;
//!
//! /// A double integrator, Δs = (v·dt, u·dt).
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
//! let mut mpc = ConvexMpc::new(ConvexMpcConfig::default())?;
//! let track = Tracking::new(vec![0.0, 0.0], vec![1.0, 0.1], vec![0.01])?;
//! let plan = mpc.plan(&Integrator, &[1.0, 0.0], &track, &[], &Bounds::symmetric_unit(1))?;
//! assert!(plan.action[0] < 0.0); // push back towards the origin
//! # Ok::<(), rfx_core::Error>(())
//! ```

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

use super::safety::StateConstraint;
use crate::error::{Error, Result};
use crate::model::{Model, Prediction};
use crate::system::Bounds;

/// Settings of the convex MPC.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ConvexMpcConfig {
    /// Steps planned ahead.
    pub horizon: usize,
    /// Most QPs per control step (sequential convex programming iterations).
    pub iterations: usize,
    /// Initial trust region: the largest change of any action per iteration.
    pub trust_region: f64,
    /// Stop once no action changes by more than this.
    pub tolerance: f64,
    /// Weight of the final state's tracking cost, relative to the stage cost.
    pub terminal_weight: f64,
    /// Price of a unit of constraint violation (linear and quadratic).
    pub slack_penalty: f64,
    /// Most interior-point iterations per QP.
    pub solver_iterations: u32,
}

impl Default for ConvexMpcConfig {
    fn default() -> Self {
        ConvexMpcConfig {
            horizon: 20,
            iterations: 5,
            trust_region: 1.0,
            tolerance: 1e-4,
            terminal_weight: 10.0,
            slack_penalty: 1e4,
            solver_iterations: 100,
        }
    }
}

impl ConvexMpcConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if self.horizon == 0 {
            return Err(Error::invalid("convex mpc horizon", 0, "at least 1 step"));
        }
        if self.iterations == 0 {
            return Err(Error::invalid("convex mpc iterations", 0, "at least 1"));
        }
        for (name, v) in [
            ("convex mpc trust_region", self.trust_region),
            ("convex mpc tolerance", self.tolerance),
            ("convex mpc slack_penalty", self.slack_penalty),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(name, v, "finite and > 0"));
            }
        }
        if !(self.terminal_weight.is_finite() && self.terminal_weight >= 0.0) {
            return Err(Error::invalid(
                "convex mpc terminal_weight",
                self.terminal_weight,
                "finite and >= 0",
            ));
        }
        if self.solver_iterations == 0 {
            return Err(Error::invalid(
                "convex mpc solver_iterations",
                0,
                "at least 1",
            ));
        }
        Ok(())
    }
}

/// A quadratic tracking cost: `Σ_t (s_t − target)ᵀ diag(q) (s_t − target) + u_tᵀ diag(r) u_t`,
/// the final state weighted `terminal_weight` times more.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    target: Vec<f64>,
    q: Vec<f64>,
    r: Vec<f64>,
    /// `(u_ref, w)`: adds `w ‖u_0 − u_ref‖²` (the safety filter's distance to a proposal).
    first: Option<(Vec<f64>, f64)>,
}

impl Tracking {
    /// `q` per state dimension (≥ 0), `r` per action dimension (> 0, so the QP is strictly
    /// convex in the actions).
    pub fn new(target: Vec<f64>, q: Vec<f64>, r: Vec<f64>) -> Result<Self> {
        if q.len() != target.len() {
            return Err(Error::Dimension {
                what: "tracking state weights",
                expected: target.len(),
                got: q.len(),
            });
        }
        crate::error::check_finite("tracking target", &target, target.len())?;
        if let Some(v) = q.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(Error::invalid(
                "tracking state weight",
                v,
                "finite and >= 0",
            ));
        }
        if r.is_empty() {
            return Err(Error::invalid(
                "tracking action weights",
                "[]",
                "one per action",
            ));
        }
        if let Some(v) = r.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(Error::invalid(
                "tracking action weight",
                v,
                "finite and > 0",
            ));
        }
        Ok(Tracking {
            target,
            q,
            r,
            first: None,
        })
    }

    /// Adds `weight · ‖u_0 − reference‖²` to the cost of the first action.
    pub(crate) fn with_first_action(mut self, reference: Vec<f64>, weight: f64) -> Self {
        self.first = Some((reference, weight));
        self
    }

    fn first_cost(&self, action: &[f64]) -> f64 {
        match &self.first {
            Some((reference, w)) => {
                w * action
                    .iter()
                    .zip(reference)
                    .map(|(u, r)| (u - r) * (u - r))
                    .sum::<f64>()
            }
            None => 0.0,
        }
    }

    /// The target state.
    pub fn target(&self) -> &[f64] {
        &self.target
    }

    fn stage(&self, state: &[f64], action: &[f64], weight: f64) -> f64 {
        let s: f64 = state
            .iter()
            .zip(&self.target)
            .zip(&self.q)
            .map(|((s, t), q)| q * (s - t) * (s - t))
            .sum();
        let a: f64 = action.iter().zip(&self.r).map(|(u, r)| r * u * u).sum();
        weight * s + a
    }
}

/// How the last QP of a control step ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum QpStatus {
    /// Solved to the solver's tolerances.
    Solved,
    /// Solved to its reduced tolerances.
    AlmostSolved,
    /// Stopped at its iteration or time limit with the best iterate.
    MaxIterations,
}

/// One control step's result.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexPlan {
    /// The first action, to apply now.
    pub action: Vec<f64>,
    /// The whole planned sequence, `horizon × action_dim`.
    pub actions: Vec<f64>,
    /// The model's predicted states along it, `(horizon + 1) × state_dim` from the start.
    pub states: Vec<f64>,
    /// Cost of the plan on the model (tracking plus penalised violations).
    pub cost: f64,
    /// Largest predicted constraint violation along the plan (0: every constraint holds).
    pub max_violation: f64,
    /// QPs solved.
    pub iterations: usize,
    /// Interior-point iterations, summed over the QPs.
    pub solver_iterations: u32,
    /// The last QP's status.
    pub status: QpStatus,
}

/// Convex MPC with its warm start (the previous plan, shifted).
#[derive(Debug, Clone)]
pub struct ConvexMpc {
    config: ConvexMpcConfig,
    nominal: Vec<f64>,
}

impl ConvexMpc {
    /// A planner; the configuration is validated here.
    pub fn new(config: ConvexMpcConfig) -> Result<Self> {
        config.validate()?;
        Ok(ConvexMpc {
            config,
            nominal: Vec::new(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &ConvexMpcConfig {
        &self.config
    }

    /// Forgets the warm start (call at a new episode).
    pub fn reset(&mut self) {
        self.nominal.clear();
    }

    /// Replaces the warm start (the safety filter's accepted sequence).
    pub(crate) fn set_nominal(&mut self, u: Vec<f64>) {
        self.nominal = u;
    }

    /// Plans from `state` with `model`, which predicts `Δs` from `(s, a)`.
    pub fn plan(
        &mut self,
        model: &dyn Model,
        state: &[f64],
        tracking: &Tracking,
        constraints: &[StateConstraint],
        action_bounds: &Bounds,
    ) -> Result<ConvexPlan> {
        let limits = Limits {
            path: constraints,
            ..Limits::default()
        };
        self.check(model, state, tracking, &limits, action_bounds)?;
        let u = self.warm_start(action_bounds);
        self.solve(model, state, u, tracking, &limits, action_bounds)
    }

    /// Checks the problem's dimensions and values before any solve.
    pub(crate) fn check(
        &self,
        model: &dyn Model,
        state: &[f64],
        tracking: &Tracking,
        limits: &Limits<'_>,
        action_bounds: &Bounds,
    ) -> Result<()> {
        let ds = state.len();
        let da = action_bounds.dim();
        crate::error::check_finite("convex mpc state", state, ds)?;
        if model.input_dim() != Some(ds + da) || model.output_dim() != Some(ds) {
            return Err(Error::Dimension {
                what: "convex mpc model input (state + action)",
                expected: ds + da,
                got: model.input_dim().unwrap_or(0),
            });
        }
        if tracking.target.len() != ds || tracking.r.len() != da {
            return Err(Error::Dimension {
                what: "convex mpc tracking weights (state, action)",
                expected: ds + da,
                got: tracking.target.len() + tracking.r.len(),
            });
        }
        for c in limits.path.iter().chain(limits.terminal) {
            validate_constraint(c, ds)?;
        }
        let (low, high) = (action_bounds.low(), action_bounds.high());
        if low.iter().chain(high).any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "convex mpc action bounds",
                format!("{low:?} to {high:?}"),
                "finite",
            ));
        }
        Ok(())
    }

    /// The previous plan shifted by one step (its last action repeated), clipped into the
    /// bounds; zeros (clipped) without one.
    pub(crate) fn warm_start(&self, action_bounds: &Bounds) -> Vec<f64> {
        let da = action_bounds.dim();
        let h = self.config.horizon;
        let mut u = vec![0.0; h * da];
        if self.nominal.len() == h * da {
            u[..(h - 1) * da].copy_from_slice(&self.nominal[da..]);
            u[(h - 1) * da..].copy_from_slice(&self.nominal[(h - 1) * da..]);
        }
        clip_rows(&mut u, action_bounds);
        u
    }

    /// Sequential convex programming from the nominal sequence `u` (`horizon × da`, inside
    /// the bounds); the problem was checked by [`Self::check`].
    pub(crate) fn solve(
        &mut self,
        model: &dyn Model,
        state: &[f64],
        mut u: Vec<f64>,
        tracking: &Tracking,
        limits: &Limits<'_>,
        action_bounds: &Bounds,
    ) -> Result<ConvexPlan> {
        let ds = state.len();
        let da = action_bounds.dim();
        let h = self.config.horizon;
        let (low, high) = (action_bounds.low(), action_bounds.high());
        let mut scratch = Prediction::default();
        let mut s = rollout(model, state, &u, da, &mut scratch)?;
        let mut cost = self.cost(tracking, limits, &s, &u, ds, da);
        let mut radius = self.config.trust_region;
        let mut iterations = 0;
        let mut solver_iterations = 0;
        let mut status = QpStatus::Solved;
        let mut jac = Vec::new();
        while iterations < self.config.iterations {
            iterations += 1;
            let inputs: Vec<f64> = (0..h)
                .flat_map(|t| {
                    s[t * ds..(t + 1) * ds]
                        .iter()
                        .chain(&u[t * da..(t + 1) * da])
                        .copied()
                })
                .collect();
            model.mean_jacobian_into(&inputs, &mut jac)?;
            let qp = self.qp(&jac, &s, &u, tracking, limits, low, high, radius, ds, da);
            let (du, its, st) = qp.solve(self.config.solver_iterations)?;
            solver_iterations += its;
            status = st;
            let mut candidate = u.clone();
            for ((c, d), (l, hi)) in candidate
                .iter_mut()
                .zip(&du)
                .zip(low.iter().cycle().zip(high.iter().cycle()))
            {
                *c = (*c + d).clamp(*l, *hi);
            }
            let step = du.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            let s_new = rollout(model, state, &candidate, da, &mut scratch)?;
            let new_cost = self.cost(tracking, limits, &s_new, &candidate, ds, da);
            if new_cost <= cost {
                u = candidate;
                s = s_new;
                cost = new_cost;
            } else {
                // The linearisation overpromised: retry from the same nominal, closer in.
                radius *= 0.5;
            }
            if step < self.config.tolerance || radius < self.config.tolerance {
                break;
            }
        }
        let max_violation = (1..=h)
            .flat_map(|t| {
                let st = &s[t * ds..(t + 1) * ds];
                limits.at(t, h).map(move |(c, m)| violation(c, m, st))
            })
            .fold(0.0, f64::max);
        self.nominal = u.clone();
        Ok(ConvexPlan {
            action: u[..da].to_vec(),
            actions: u,
            states: s,
            cost,
            max_violation,
            iterations,
            solver_iterations,
            status,
        })
    }

    /// The plan's cost on the model: what a step must lower to be accepted.
    fn cost(
        &self,
        tracking: &Tracking,
        limits: &Limits<'_>,
        s: &[f64],
        u: &[f64],
        ds: usize,
        da: usize,
    ) -> f64 {
        let h = self.config.horizon;
        let rho = self.config.slack_penalty;
        let stages: f64 = (0..h)
            .map(|t| {
                let next = &s[(t + 1) * ds..(t + 2) * ds];
                let w = if t + 1 == h {
                    self.config.terminal_weight
                } else {
                    1.0
                };
                let penalty: f64 = limits
                    .at(t + 1, h)
                    .map(|(c, m)| {
                        let e = violation(c, m, next);
                        rho * (e + e * e)
                    })
                    .sum();
                tracking.stage(next, &u[t * da..(t + 1) * da], w) + penalty
            })
            .sum();
        stages + tracking.first_cost(&u[..da])
    }

    /// The QP of one iteration around the nominal `(s, u)`.
    #[allow(clippy::too_many_arguments)] // the pieces of one QP
    fn qp(
        &self,
        jac: &[f64],
        s: &[f64],
        u: &[f64],
        tracking: &Tracking,
        limits: &Limits<'_>,
        low: &[f64],
        high: &[f64],
        radius: f64,
        ds: usize,
        da: usize,
    ) -> Qp {
        let h = self.config.horizon;
        // One slack per constraint slot and step; terminal slots are used at the last step only
        // (elsewhere their slack sits at its optimum, 0).
        let nc = limits.path.len() + limits.terminal.len();
        let din = ds + da;
        // Variables: δs_1..δs_H (H·ds), then δu_0..δu_{H−1} (H·da), then slacks (H·nc).
        let xs = |t: usize, i: usize| (t - 1) * ds + i;
        let xu = |t: usize, i: usize| h * ds + t * da + i;
        let xe = |t: usize, c: usize| h * ds + h * da + (t - 1) * nc + c;
        let n = h * (ds + da + nc);
        let rho = self.config.slack_penalty;
        let mut p = vec![0.0; n];
        let mut q = vec![0.0; n];
        for t in 1..=h {
            let w = if t == h {
                self.config.terminal_weight
            } else {
                1.0
            };
            for i in 0..ds {
                let qi = w * tracking.q[i];
                p[xs(t, i)] = 2.0 * qi;
                q[xs(t, i)] = 2.0 * qi * (s[t * ds + i] - tracking.target[i]);
            }
            for c in 0..nc {
                p[xe(t, c)] = 2.0 * rho;
                q[xe(t, c)] = rho;
            }
        }
        for t in 0..h {
            for i in 0..da {
                p[xu(t, i)] = 2.0 * tracking.r[i];
                q[xu(t, i)] = 2.0 * tracking.r[i] * u[t * da + i];
            }
        }
        if let Some((reference, w)) = &tracking.first {
            for i in 0..da {
                p[xu(0, i)] += 2.0 * w;
                q[xu(0, i)] += 2.0 * w * (u[i] - reference[i]);
            }
        }
        // Constraint rows, gathered as triplets (row, column, value) and right-hand sides.
        let mut rows = Triplets::default();
        let mut b = Vec::new();
        // Dynamics: δs_{t+1} − A_t δs_t − B_t δu_t = 0, with A_t = I + ∂μ/∂s (δs_0 = 0).
        for t in 0..h {
            for j in 0..ds {
                let r = b.len();
                rows.push(r, xs(t + 1, j), 1.0);
                let jrow = &jac[(t * ds + j) * din..(t * ds + j + 1) * din];
                if t > 0 {
                    for (k, dk) in jrow[..ds].iter().enumerate() {
                        let a = dk + if j == k { 1.0 } else { 0.0 };
                        rows.push(r, xs(t, k), -a);
                    }
                }
                for k in 0..da {
                    rows.push(r, xu(t, k), -jrow[ds + k]);
                }
                b.push(0.0);
            }
        }
        let equalities = b.len();
        // Action box intersected with the trust region: each δu within both.
        for t in 0..h {
            for i in 0..da {
                let now = u[t * da + i];
                rows.push(b.len(), xu(t, i), 1.0);
                b.push((high[i] - now).min(radius).max(0.0));
                rows.push(b.len(), xu(t, i), -1.0);
                b.push((now - low[i]).min(radius).max(0.0));
            }
        }
        // Soft state constraints: a·δs_t − e ≤ b − m − a·s̄_t, and e ≥ 0.
        for t in 1..=h {
            let st = &s[t * ds..(t + 1) * ds];
            for (ci, (c, m)) in limits.slots(t, h) {
                let r = b.len();
                for (k, a) in c.coefficients.iter().enumerate() {
                    if *a != 0.0 {
                        rows.push(r, xs(t, k), *a);
                    }
                }
                rows.push(r, xe(t, ci), -1.0);
                let now: f64 = c.coefficients.iter().zip(st).map(|(a, v)| a * v).sum();
                b.push(c.bound - m - now);
            }
            for ci in 0..nc {
                rows.push(b.len(), xe(t, ci), -1.0);
                b.push(0.0);
            }
        }
        Qp {
            p,
            q,
            a: rows,
            b,
            equalities,
            n,
            actions: (h * ds, h * da),
        }
    }
}

/// The state constraints of one problem: `path` at every predicted step and `terminal` at
/// the last, each optionally tightened by a margin (`a·s ≤ b − m`).
#[derive(Default)]
pub(crate) struct Limits<'a> {
    /// Enforced at steps `1..=horizon`.
    pub path: &'a [StateConstraint],
    /// `horizon × path.len()` margins, or empty for none.
    pub path_margins: &'a [f64],
    /// Enforced at the last step only.
    pub terminal: &'a [StateConstraint],
    /// `terminal.len()` margins, or empty for none.
    pub terminal_margins: &'a [f64],
}

impl<'a> Limits<'a> {
    /// `(slot, (constraint, margin))` active at step `t` of `h`; slots index the slacks.
    fn slots(
        &self,
        t: usize,
        h: usize,
    ) -> impl Iterator<Item = (usize, (&'a StateConstraint, f64))> {
        let np = self.path.len();
        let (pm, tm) = (self.path_margins, self.terminal_margins);
        let path = self
            .path
            .iter()
            .enumerate()
            .map(move |(c, k)| (c, (k, pm.get((t - 1) * np + c).copied().unwrap_or(0.0))));
        let terminal = self
            .terminal
            .iter()
            .enumerate()
            .filter(move |_| t == h)
            .map(move |(c, k)| (np + c, (k, tm.get(c).copied().unwrap_or(0.0))));
        path.chain(terminal)
    }

    /// `(constraint, margin)` active at step `t` of `h`.
    pub(crate) fn at(
        &self,
        t: usize,
        h: usize,
    ) -> impl Iterator<Item = (&'a StateConstraint, f64)> {
        self.slots(t, h).map(|(_, cm)| cm)
    }
}

/// How far `state` is outside `a·s ≤ b − margin` (0 inside).
fn violation(c: &StateConstraint, margin: f64, state: &[f64]) -> f64 {
    let v: f64 = c.coefficients.iter().zip(state).map(|(a, s)| a * s).sum();
    (v - c.bound + margin).max(0.0)
}

/// A constraint's shape and values against the state dimension.
pub(crate) fn validate_constraint(c: &StateConstraint, ds: usize) -> Result<()> {
    if c.coefficients.len() != ds {
        return Err(Error::Dimension {
            what: "state constraint coefficients",
            expected: ds,
            got: c.coefficients.len(),
        });
    }
    crate::error::check_finite("state constraint", &c.coefficients, ds)?;
    if c.bound.is_nan() {
        return Err(Error::invalid("state constraint bound", c.bound, "not NaN"));
    }
    Ok(())
}

/// Clips every `da`-row of `u` into the bounds.
pub(crate) fn clip_rows(u: &mut [f64], action_bounds: &Bounds) {
    let (low, high) = (action_bounds.low(), action_bounds.high());
    for row in u.chunks_exact_mut(action_bounds.dim()) {
        for ((v, l), hi) in row.iter_mut().zip(low).zip(high) {
            *v = v.clamp(*l, *hi);
        }
    }
}

/// The mean rollout from `state` along `u`: `(horizon + 1) × ds` states.
fn rollout(
    model: &dyn Model,
    state: &[f64],
    u: &[f64],
    da: usize,
    scratch: &mut Prediction,
) -> Result<Vec<f64>> {
    let ds = state.len();
    let h = u.len() / da;
    let mut s = Vec::with_capacity((h + 1) * ds);
    s.extend_from_slice(state);
    let mut input = vec![0.0; ds + da];
    for t in 0..h {
        input[..ds].copy_from_slice(&s[t * ds..(t + 1) * ds]);
        input[ds..].copy_from_slice(&u[t * da..(t + 1) * da]);
        model.predict_mean_into(&input, scratch)?;
        for i in 0..ds {
            let next = s[t * ds + i] + scratch.mean[i];
            if !next.is_finite() {
                return Err(Error::Numerical {
                    what: "convex mpc rollout",
                    reason: format!("the model predicted a non-finite state at step {t}"),
                });
            }
            s.push(next);
        }
    }
    Ok(s)
}

#[derive(Default)]
struct Triplets {
    row: Vec<usize>,
    col: Vec<usize>,
    val: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        self.row.push(r);
        self.col.push(c);
        self.val.push(v);
    }

    /// Column-compressed `m × n`.
    fn csc(&self, m: usize, n: usize) -> CscMatrix<f64> {
        let mut order: Vec<usize> = (0..self.val.len()).collect();
        order.sort_by_key(|&k| (self.col[k], self.row[k]));
        let mut colptr = vec![0; n + 1];
        for &k in &order {
            colptr[self.col[k] + 1] += 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let rowval = order.iter().map(|&k| self.row[k]).collect();
        let nzval = order.iter().map(|&k| self.val[k]).collect();
        CscMatrix::new(m, n, colptr, rowval, nzval)
    }
}

/// `min ½ zᵀ diag(p) z + qᵀz` s.t. the first `equalities` rows of `A z = b`, the rest `≤`.
struct Qp {
    p: Vec<f64>,
    q: Vec<f64>,
    a: Triplets,
    b: Vec<f64>,
    equalities: usize,
    n: usize,
    /// Offset and length of the action block in `z`.
    actions: (usize, usize),
}

impl Qp {
    fn solve(&self, max_iter: u32) -> Result<(Vec<f64>, u32, QpStatus)> {
        let n = self.n;
        let mut diag = Triplets::default();
        for (i, v) in self.p.iter().enumerate() {
            // A tiny floor keeps P positive definite in directions no cost touches.
            diag.push(i, i, v.max(1e-9));
        }
        let p = diag.csc(n, n);
        let a = self.a.csc(self.b.len(), n);
        let cones = [
            ZeroConeT(self.equalities),
            NonnegativeConeT(self.b.len() - self.equalities),
        ];
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(max_iter)
            .build()
            .map_err(|e| Error::Plan {
                planner: "convex mpc solver settings",
                reason: e.to_string(),
            })?;
        let mut solver =
            DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, settings).map_err(|e| {
                Error::Plan {
                    planner: "convex mpc qp",
                    reason: format!("{e:?}"),
                }
            })?;
        solver.solve();
        let status = match solver.solution.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            other => {
                // With soft state constraints and a box that contains zero, the QP is always
                // feasible; anything else is numerical trouble worth surfacing.
                return Err(Error::Plan {
                    planner: "convex mpc qp",
                    reason: format!("clarabel stopped with {other:?}"),
                });
            }
        };
        let (offset, len) = self.actions;
        let du = solver.solution.x[offset..offset + len].to_vec();
        if du.iter().any(|v| !v.is_finite()) {
            return Err(Error::Plan {
                planner: "convex mpc qp",
                reason: "the solution is not finite".into(),
            });
        }
        Ok((du, solver.solution.iterations, status))
    }
}
