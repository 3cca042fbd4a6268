//! Safety constraints on predicted states: the linear [`StateConstraint`]s planners and the
//! safety filter check, and the pessimistic [`Safety`] settings of the sampling MPC.

use crate::error::{Error, Result};

/// A linear constraint on predicted states, `coefficients · s ≤ bound`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StateConstraint {
    /// One coefficient per state dimension.
    pub coefficients: Vec<f64>,
    /// The right-hand side.
    pub bound: f64,
}

impl StateConstraint {
    /// `s_index ≤ bound`.
    pub fn upper(dim: usize, index: usize, bound: f64) -> Self {
        let mut coefficients = vec![0.0; dim];
        if let Some(c) = coefficients.get_mut(index) {
            *c = 1.0;
        }
        StateConstraint {
            coefficients,
            bound,
        }
    }

    /// `s_index ≥ bound`.
    pub fn lower(dim: usize, index: usize, bound: f64) -> Self {
        let mut c = Self::upper(dim, index, -bound);
        for v in &mut c.coefficients {
            *v = -*v;
        }
        c
    }

    /// How far `state` is outside (0 inside).
    pub fn violation(&self, state: &[f64]) -> f64 {
        let v: f64 = self
            .coefficients
            .iter()
            .zip(state)
            .map(|(a, s)| a * s)
            .sum();
        (v - self.bound).max(0.0)
    }
}

/// Safe planning: linear state constraints `c · s ≤ b`, checked pessimistically along every
/// candidate's rollout.
///
/// At predicted step `t` the constraint must hold over the box `ŝ_t ± beta · α ∘ w_t`, with
/// `w_t = Σ_{τ<t} σ_ep(ŝ_τ, a_τ)` the epistemic stds summed along the rollout: errors of
/// successive steps add up (at worst linearly), so the box widens with the horizon and with
/// distance from the data. The worst case is `c · ŝ_t + beta Σ_j |c_j| α_j w_t,j`. A
/// candidate loses `penalty · (1 + v)` per step whose worst case exceeds the bound by `v`,
/// so any safe candidate beats every unsafe one once `penalty` dwarfs the objective, and
/// among unsafe ones the least unsafe wins. The box is centred on the rolled-out state (for
/// OpAX the hallucinated one), which the planner may already have pushed by up to the same
/// width: conservative by design. Summed stds ignore how the dynamics stretch or shrink
/// earlier errors; a Lipschitz factor would make the bound rigorous and much wider.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Safety {
    /// The constraints, on observations.
    pub constraints: Vec<crate::plan::StateConstraint>,
    /// Confidence scale on the calibrated epistemic std.
    pub beta: f64,
    /// Score lost per possibly violating step.
    pub penalty: f64,
    /// A convex-MPC safety filter on the planner's chosen action (see
    /// [`crate::plan::filter`]), with the same constraints and `beta`; none by default.
    pub filter: Option<crate::plan::FilterConfig>,
}

impl Default for Safety {
    fn default() -> Self {
        Safety {
            constraints: Vec::new(),
            beta: 2.0,
            penalty: 1e4,
            filter: None,
        }
    }
}

impl Safety {
    /// `|s_index| ≤ limit`, the usual box limit, as two constraints.
    pub fn symmetric_limit(dim: usize, index: usize, limit: f64) -> Self {
        Safety {
            constraints: vec![
                crate::plan::StateConstraint::upper(dim, index, limit),
                crate::plan::StateConstraint::lower(dim, index, -limit),
            ],
            ..Default::default()
        }
    }

    /// Checks every field against the observation dimension.
    pub fn validate(&self, obs_dim: Option<usize>) -> Result<()> {
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(Error::invalid("beta", self.beta, "finite and >= 0"));
        }
        if !(self.penalty.is_finite() && self.penalty > 0.0) {
            return Err(Error::invalid("penalty", self.penalty, "finite and > 0"));
        }
        if let Some(filter) = &self.filter {
            filter.validate(obs_dim).map_err(|e| e.within("filter"))?;
        }
        for c in &self.constraints {
            crate::error::check_finite("safety constraint", &c.coefficients, c.coefficients.len())?;
            if c.bound.is_nan() {
                return Err(Error::invalid("constraints.bound", c.bound, "not NaN"));
            }
            if let Some(d) = obs_dim
                && c.coefficients.len() != d
            {
                return Err(Error::Dimension {
                    what: "safety constraint coefficients",
                    expected: d,
                    got: c.coefficients.len(),
                });
            }
        }
        Ok(())
    }

    /// Whether the observation breaks any constraint.
    pub fn violated(&self, observation: &[f64]) -> bool {
        self.constraints
            .iter()
            .any(|c| c.violation(observation) > 0.0)
    }
}
