//! Adam over `f64` parameters, with the global-norm gradient clipping PPO and DQN use.
//!
//! # Example
//! ```
//! use rfx_rl::adam::{Adam, clip_global_norm};
//!
//! // Minimise (p − 3)²: the gradient is 2 (p − 3).
//! let mut p = [0.0];
//! let mut adam = Adam::new(1, 0.1)?;
//! for _ in 0..500 {
//!     let mut g = [2.0 * (p[0] - 3.0)];
//!     clip_global_norm(&mut g, 0.5);
//!     adam.step(&mut p, &g)?;
//! }
//! assert!((p[0] - 3.0).abs() < 1e-3);
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rfx_core::error::{Error, Result, check_all_finite};

/// Adam's state for one parameter vector (β₁ = 0.9, β₂ = 0.999, ε = 10⁻⁸ added to √v̂, as
/// PyTorch and Stable-Baselines3 do; SB3's PPO sets ε = 10⁻⁵, see [`Adam::with_epsilon`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam {
    lr: f64,
    epsilon: f64,
    m: Vec<f64>,
    v: Vec<f64>,
    steps: u64,
}

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;

impl Adam {
    /// State for `len` parameters and learning rate `lr` (finite, > 0).
    pub fn new(len: usize, lr: f64) -> Result<Adam> {
        Adam::with_epsilon(len, lr, 1e-8)
    }

    /// As [`Adam::new`], with the denominator's `epsilon` (finite, > 0).
    pub fn with_epsilon(len: usize, lr: f64, epsilon: f64) -> Result<Adam> {
        for (name, value) in [("learning rate", lr), ("adam epsilon", epsilon)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::InvalidOption {
                    name: name.into(),
                    value: value.to_string(),
                    expected: "a finite number > 0".into(),
                });
            }
        }
        rfx_core::memory::Need::count("optimiser moments", &[len, 2], "values", 8).check()?;
        Ok(Adam {
            lr,
            epsilon,
            m: vec![0.0; len],
            v: vec![0.0; len],
            steps: 0,
        })
    }

    /// The learning rate.
    pub fn lr(&self) -> f64 {
        self.lr
    }

    /// Sets the learning rate (a schedule's value for the next step).
    pub fn set_lr(&mut self, lr: f64) -> Result<()> {
        if !(lr.is_finite() && lr >= 0.0) {
            return Err(Error::InvalidOption {
                name: "learning rate".into(),
                value: lr.to_string(),
                expected: "a finite number ≥ 0".into(),
            });
        }
        self.lr = lr;
        Ok(())
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One bias-corrected Adam step of `params` down the gradient `grads`.
    pub fn step(&mut self, params: &mut [f64], grads: &[f64]) -> Result<()> {
        for (what, got) in [("parameters", params.len()), ("gradient", grads.len())] {
            if got != self.m.len() {
                return Err(Error::Dimension {
                    what,
                    expected: self.m.len(),
                    got,
                });
            }
        }
        check_all_finite("gradient", grads)?;
        self.steps += 1;
        let t = self.steps as f64;
        let c1 = 1.0 - BETA1.powf(t);
        let c2 = 1.0 - BETA2.powf(t);
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            *m = BETA1 * *m + (1.0 - BETA1) * g;
            *v = BETA2 * *v + (1.0 - BETA2) * g * g;
            *p -= self.lr * (*m / c1) / ((*v / c2).sqrt() + self.epsilon);
        }
        Ok(())
    }
}

/// Scales `grads` so that its Euclidean norm is at most `max_norm` (no change when it is
/// already, or when `max_norm` is infinite); returns the norm before clipping.
pub fn clip_global_norm(grads: &mut [f64], max_norm: f64) -> f64 {
    let norm = grads.iter().map(|g| g * g).sum::<f64>().sqrt();
    if norm > max_norm && norm.is_finite() {
        let scale = max_norm / norm;
        for g in grads.iter_mut() {
            *g *= scale;
        }
    }
    norm
}
