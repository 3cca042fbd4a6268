//! Generalised advantage estimation, GAE(λ) (Schulman et al., 2016).
//!
//! For a rollout segment with rewards `r_t` and value estimates `V(s_t)`, the TD residual is
//! `δ_t = r_t + γ V_next − V(s_t)` and the advantage `A_t = δ_t + γ λ A_{t+1}`, with the
//! recursion cut where an episode ends. How it ends decides `V_next`:
//! - **terminated** (the pole fell, the MDP reached an absorbing state): nothing follows,
//!   `V_next = 0`;
//! - **truncated** (a time limit or the end of the segment): the episode would have gone on,
//!   so `V_next` is the value of the observation it stopped in, which the caller provides.
//!
//! Treating a time limit as a termination biases the value towards short horizons; the
//! distinction is why [`End`] carries the bootstrap value.
//!
//! # Example
//! ```
//! use rfx_rl::gae::{End, Gae};
//!
//! let gae = Gae::new(0.5, 1.0)?;
//! // Two steps, the second terminating: A_1 = 2 − 1 = 1, A_0 = (1 + 0.5·1 − 1) + 0.5·A_1 = 1.
//! let (mut adv, mut ret) = (vec![0.0; 2], vec![0.0; 2]);
//! gae.compute(&[1.0, 2.0], &[1.0, 1.0], &[End::Continue, End::Terminated], &mut adv, &mut ret)?;
//! assert_eq!(adv, [1.0, 1.0]);
//! assert_eq!(ret, [2.0, 2.0]); // advantage + value: the critic's regression target
//! # Ok::<(), rfx_core::Error>(())
//! ```

use rfx_core::error::{Error, Result, check_all_finite};

/// How the episode stands after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum End {
    /// The episode goes on: the next step of the segment follows from this one.
    Continue,
    /// The episode ended in an absorbing state: no value follows.
    Terminated,
    /// The episode was cut (time limit, or the segment's last step while it still runs):
    /// bootstrap with this value of the observation it stopped in.
    Truncated(f64),
}

/// GAE(λ) with discount `gamma`; both in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gae {
    gamma: f64,
    lambda: f64,
}

impl Gae {
    /// Checks that `gamma` and `lambda` lie in [0, 1].
    pub fn new(gamma: f64, lambda: f64) -> Result<Gae> {
        for (name, value) in [("gamma", gamma), ("gae_lambda", lambda)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(Error::InvalidOption {
                    name: name.into(),
                    value: value.to_string(),
                    expected: "a number in [0, 1]".into(),
                });
            }
        }
        Ok(Gae { gamma, lambda })
    }

    /// The discount γ.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The trace parameter λ.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// Writes the advantages and the returns (advantage + value) of one environment's segment
    /// of `rewards.len()` steps. The segment's last step must not be [`End::Continue`]: a
    /// segment that stops while its episode runs ends in [`End::Truncated`] with the value of
    /// the observation it stopped in.
    pub fn compute(
        &self,
        rewards: &[f64],
        values: &[f64],
        ends: &[End],
        advantages: &mut [f64],
        returns: &mut [f64],
    ) -> Result<()> {
        let n = rewards.len();
        for (what, got) in [
            ("values of the segment's states", values.len()),
            ("episode ends of the segment", ends.len()),
            ("advantages buffer", advantages.len()),
            ("returns buffer", returns.len()),
        ] {
            if got != n {
                return Err(Error::Dimension {
                    what,
                    expected: n,
                    got,
                });
            }
        }
        check_all_finite("rewards", rewards)?;
        check_all_finite("values", values)?;
        for (index, end) in ends.iter().enumerate() {
            if let End::Truncated(value) = *end
                && !value.is_finite()
            {
                return Err(Error::NonFinite {
                    what: "bootstrap value of a truncated episode",
                    index,
                    value,
                });
            }
        }
        if ends.last() == Some(&End::Continue) {
            return Err(Error::InvalidOption {
                name: "last episode end of the segment".into(),
                value: "Continue".into(),
                expected: "Terminated, or Truncated with the value of the last observation".into(),
            });
        }
        let mut next_advantage = 0.0;
        for t in (0..n).rev() {
            let (next_value, carry) = match ends[t] {
                // The last step is never `Continue` (checked above), so `t + 1 < n` here.
                End::Continue => (values[t + 1], 1.0),
                End::Terminated => (0.0, 0.0),
                End::Truncated(v) => (v, 0.0),
            };
            let delta = rewards[t] + self.gamma * next_value - values[t];
            let advantage = delta + self.gamma * self.lambda * carry * next_advantage;
            advantages[t] = advantage;
            returns[t] = advantage + values[t];
            next_advantage = advantage;
        }
        Ok(())
    }
}
