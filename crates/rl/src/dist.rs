//! The action distributions of PPO's policies, with the gradients its losses need.
//!
//! - [`Gaussian`]: a diagonal Gaussian with the network's output as mean and a log standard
//!   deviation per action dimension that does not depend on the state (a separate parameter
//!   vector), for continuous actions;
//! - [`Categorical`]: a softmax over the network's outputs (logits), for discrete actions.
//!
//! Each gives the log-probability of an action, the entropy and the KL divergence between
//! two members of the family, and their gradients with respect to the distribution's
//! parameters (mean and log-std, or logits), which the network's backward pass then carries
//! to its weights and, for the state-adversarial regulariser, to its input.
//!
//! # Example
//! ```
//! use rfx_rl::dist::{Categorical, Gaussian};
//!
//! // A standard normal: log p(0) = −½ log 2π.
//! let g = Gaussian { mean: &[0.0], log_std: &[0.0] };
//! assert!((g.log_prob(&[0.0]) + 0.5 * (2.0 * std::f64::consts::PI).ln()).abs() < 1e-12);
//! // Two equal logits: each action has probability ½.
//! let c = Categorical::new(&[3.0, 3.0]);
//! assert!((c.log_prob(1) - 0.5f64.ln()).abs() < 1e-12);
//! ```

/// ½ log 2π.
const HALF_LOG_TWO_PI: f64 = 0.918_938_533_204_672_7;

/// A diagonal Gaussian over one action: `N(mean, exp(log_std)²)` per dimension.
#[derive(Debug, Clone, Copy)]
pub struct Gaussian<'a> {
    /// The mean of each action dimension.
    pub mean: &'a [f64],
    /// The log standard deviation of each action dimension.
    pub log_std: &'a [f64],
}

impl Gaussian<'_> {
    /// `log p(action)`.
    pub fn log_prob(&self, action: &[f64]) -> f64 {
        self.mean
            .iter()
            .zip(self.log_std)
            .zip(action)
            .map(|((m, s), a)| {
                let z = (a - m) * (-s).exp();
                -0.5 * z * z - s - HALF_LOG_TWO_PI
            })
            .sum()
    }

    /// Adds `scale · ∂ log p(action) / ∂(mean, log_std)` to the two gradient slices.
    pub fn log_prob_grad(
        &self,
        action: &[f64],
        scale: f64,
        d_mean: &mut [f64],
        d_log_std: &mut [f64],
    ) {
        for ((((m, s), a), dm), ds) in self
            .mean
            .iter()
            .zip(self.log_std)
            .zip(action)
            .zip(d_mean.iter_mut())
            .zip(d_log_std.iter_mut())
        {
            let inv_var = (-2.0 * s).exp();
            let diff = a - m;
            *dm += scale * diff * inv_var;
            *ds += scale * (diff * diff * inv_var - 1.0);
        }
    }

    /// The entropy, `Σ (log_std + ½ log 2πe)`; its gradient with respect to each log-std is 1.
    pub fn entropy(&self) -> f64 {
        self.log_std.iter().map(|s| s + 0.5 + HALF_LOG_TWO_PI).sum()
    }

    /// `KL(self ‖ other)`.
    pub fn kl(&self, other: &Gaussian<'_>) -> f64 {
        let mut kl = 0.0;
        for (((m0, s0), m1), s1) in self
            .mean
            .iter()
            .zip(self.log_std)
            .zip(other.mean)
            .zip(other.log_std)
        {
            let ratio = (2.0 * (s0 - s1)).exp();
            let diff = m0 - m1;
            kl += s1 - s0 + 0.5 * (ratio + diff * diff * (-2.0 * s1).exp()) - 0.5;
        }
        kl
    }

    /// Adds `scale · ∂ KL(self ‖ other) / ∂(other.mean, other.log_std)` to the two slices: the
    /// gradient with respect to the *second* argument, the one a PPO update moves (the first is
    /// the policy that collected the data) and the one the adversarial regulariser moves
    /// (π at the perturbed state, against π at the true state).
    pub fn kl_grad_other(
        &self,
        other: &Gaussian<'_>,
        scale: f64,
        d_mean: &mut [f64],
        d_log_std: &mut [f64],
    ) {
        self.kl_grad_mean(other, scale, d_mean);
        for (((m0, s0), (m1, s1)), ds) in self
            .mean
            .iter()
            .zip(self.log_std)
            .zip(other.mean.iter().zip(other.log_std))
            .zip(d_log_std.iter_mut())
        {
            let inv_var1 = (-2.0 * s1).exp();
            let diff = m1 - m0;
            *ds += scale * (1.0 - (2.0 * s0).exp() * inv_var1 - diff * diff * inv_var1);
        }
    }

    /// Adds `scale · ∂KL(self ‖ other)/∂ other.mean` to `d_mean` (the other's log-std held
    /// fixed: what the PPO penalty and the SA regulariser need).
    pub fn kl_grad_mean(&self, other: &Gaussian<'_>, scale: f64, d_mean: &mut [f64]) {
        for (((m0, m1), s1), dm) in self
            .mean
            .iter()
            .zip(other.mean)
            .zip(other.log_std)
            .zip(d_mean.iter_mut())
        {
            *dm += scale * (m1 - m0) * (-2.0 * s1).exp();
        }
    }
}

/// A softmax distribution over `logits.len()` actions, with its log-probabilities computed
/// once (shifted by the largest logit, so that no exponential overflows).
#[derive(Debug, Clone, PartialEq)]
pub struct Categorical {
    log_probs: Vec<f64>,
}

impl Categorical {
    /// The distribution of the given logits (finite; the caller checks the network's output).
    pub fn new(logits: &[f64]) -> Categorical {
        let max = logits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let log_sum = logits.iter().map(|l| (l - max).exp()).sum::<f64>().ln() + max;
        Categorical {
            log_probs: logits.iter().map(|l| l - log_sum).collect(),
        }
    }

    /// Number of actions.
    pub fn len(&self) -> usize {
        self.log_probs.len()
    }

    /// Whether there are no actions.
    pub fn is_empty(&self) -> bool {
        self.log_probs.is_empty()
    }

    /// `log p(action)`; `-inf` for an action out of range.
    pub fn log_prob(&self, action: usize) -> f64 {
        self.log_probs
            .get(action)
            .copied()
            .unwrap_or(f64::NEG_INFINITY)
    }

    /// The probabilities.
    pub fn probs(&self) -> Vec<f64> {
        self.log_probs.iter().map(|l| l.exp()).collect()
    }

    /// The most probable action (the first of equals).
    pub fn mode(&self) -> usize {
        let mut best = 0;
        for (i, l) in self.log_probs.iter().enumerate() {
            if *l > self.log_probs[best] {
                best = i;
            }
        }
        best
    }

    /// Adds `scale · ∂ log p(action) / ∂ logits`: `scale · (1[i = action] − p_i)`.
    pub fn log_prob_grad(&self, action: usize, scale: f64, d_logits: &mut [f64]) {
        for (i, (d, l)) in d_logits.iter_mut().zip(&self.log_probs).enumerate() {
            let indicator = if i == action { 1.0 } else { 0.0 };
            *d += scale * (indicator - l.exp());
        }
    }

    /// The entropy, `−Σ p log p`.
    pub fn entropy(&self) -> f64 {
        -self.log_probs.iter().map(|l| l.exp() * l).sum::<f64>()
    }

    /// Adds `scale · ∂ entropy / ∂ logits`: `−scale · p_i (log p_i + H)`.
    pub fn entropy_grad(&self, scale: f64, d_logits: &mut [f64]) {
        let h = self.entropy();
        for (d, l) in d_logits.iter_mut().zip(&self.log_probs) {
            *d -= scale * l.exp() * (l + h);
        }
    }

    /// `KL(self ‖ other)`.
    pub fn kl(&self, other: &Categorical) -> f64 {
        self.log_probs
            .iter()
            .zip(&other.log_probs)
            .map(|(l0, l1)| l0.exp() * (l0 - l1))
            .sum()
    }

    /// Adds `scale · ∂ KL(self ‖ other) / ∂ other's logits`: `scale · (q_i − p_i)`, with `p`
    /// this distribution and `q` the other.
    pub fn kl_grad_other(&self, other: &Categorical, scale: f64, d_logits: &mut [f64]) {
        for ((d, l0), l1) in d_logits
            .iter_mut()
            .zip(&self.log_probs)
            .zip(&other.log_probs)
        {
            *d += scale * (l1.exp() - l0.exp());
        }
    }
}
