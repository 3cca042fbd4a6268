//! The value a planner predicted for its plan, against the return the true system gave.
//!
//! At step `t` a receding-horizon planner scores its plan over its horizon `H` on the model:
//! `value_t = Σ_{k<H} r(ŝ_{t+k}, a_{t+k})`, undiscounted, with no terminal term
//! ([`crate::plan::Decision::value`]). Two true returns can be held against it:
//! - **the window**: the rewards the episode collected over steps `t … t+H−1`
//!   ([`window_returns`]). Only the first of those actions is the plan's: the planner replans
//!   at every step, so this measures the planner's forecast of its own closed loop;
//! - **open loop**: the plan itself run on the true system from `s_t` (its `H` actions, no
//!   replanning), the exact check of "the value predicted for this plan". It needs a system
//!   that can be put in any state; `rfx_sim::SystemConfig::open_loop_returns` computes it for
//!   the built-in systems.
//!
//! A pessimistic planner's value (max over actions of min over η) is a lower bound on the
//! open-loop return when the true dynamics lie inside the confidence set it minimised over,
//! and its adversary found that minimum; [`ValueCheck::below`] counts how often the truth fell
//! under it.
//!
//! # Example
//! ```
//! use rfx_core::value_check::{ValueCheck, window_returns};
//!
//! // Five true rewards, horizon 2: the windows start at steps 0 … 3.
//! let truth = window_returns(&[1.0, 2.0, 3.0, 4.0, 5.0], 2, false)?;
//! assert_eq!(truth, [3.0, 5.0, 7.0, 9.0]);
//! let check = ValueCheck::compare(&[2.0, 6.0, 7.0, 1.0], &truth)?;
//! assert_eq!((check.windows, check.below), (4, 1)); // only 5 < 6
//! assert_eq!((check.mean_predicted, check.mean_true), (4.0, 6.0));
//! # Ok::<(), rfx_core::Error>(())
//! ```

use crate::error::{Error, Result};

/// Predicted values against true returns, window by window.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ValueCheck {
    /// Windows compared.
    pub windows: usize,
    /// Windows whose true return fell strictly below the predicted value.
    pub below: usize,
    /// Mean predicted value over the windows (NaN without windows).
    pub mean_predicted: f64,
    /// Mean true return over the windows (NaN without windows).
    pub mean_true: f64,
}

impl ValueCheck {
    /// Compares `predicted[i]` with `truth[i]` for every `i`; both must have the same length
    /// and be finite.
    pub fn compare(predicted: &[f64], truth: &[f64]) -> Result<ValueCheck> {
        if predicted.len() != truth.len() {
            return Err(Error::Dimension {
                what: "true returns beside the predicted values",
                expected: predicted.len(),
                got: truth.len(),
            });
        }
        crate::error::check_all_finite("predicted plan values", predicted)?;
        crate::error::check_all_finite("true returns", truth)?;
        let n = predicted.len();
        let below = predicted.iter().zip(truth).filter(|(p, t)| t < p).count();
        let mean = |v: &[f64]| {
            if n == 0 {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / n as f64
            }
        };
        Ok(ValueCheck {
            windows: n,
            below,
            mean_predicted: mean(predicted),
            mean_true: mean(truth),
        })
    }

    /// The fraction of windows whose true return fell below the prediction; `None` without
    /// windows.
    pub fn fraction_below(&self) -> Option<f64> {
        (self.windows > 0).then(|| self.below as f64 / self.windows as f64)
    }
}

/// The true return of every full `horizon`-step window of an episode's per-step `rewards`:
/// entry `t` is `Σ_{k<horizon} rewards[t+k]`.
///
/// An episode cut off by its step limit has `rewards.len() − horizon + 1` full windows (none
/// when it is shorter than the horizon): a later window's remaining rewards were never
/// collected. An episode that `terminated` has one window per step: nothing follows its end,
/// so the rewards past it count as 0 (the return the task gives), and every window is known.
pub fn window_returns(rewards: &[f64], horizon: usize, terminated: bool) -> Result<Vec<f64>> {
    if horizon == 0 {
        return Err(Error::invalid("window horizon", 0, "at least 1 step"));
    }
    let n = rewards.len();
    let starts = if terminated {
        n
    } else {
        (n + 1).saturating_sub(horizon)
    };
    Ok((0..starts)
        .map(|t| rewards[t..(t + horizon).min(n)].iter().sum())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_of_an_episode_cut_off_by_its_step_limit() {
        let r = [1.0, -2.0, 0.5, 4.0];
        assert_eq!(window_returns(&r, 1, false).unwrap(), r);
        assert_eq!(window_returns(&r, 3, false).unwrap(), [-0.5, 2.5]);
        assert_eq!(window_returns(&r, 4, false).unwrap(), [3.5]);
        // Shorter than one horizon: no window is known.
        assert!(window_returns(&r, 5, false).unwrap().is_empty());
        assert!(window_returns(&[], 2, false).unwrap().is_empty());
        assert!(window_returns(&r, 0, false).is_err());
    }

    #[test]
    fn a_terminated_episode_counts_nothing_after_its_end() {
        // Balance-style 0/1 rewards, terminated after 4 steps, horizon 3.
        let r = [1.0, 1.0, 1.0, 0.0];
        assert_eq!(window_returns(&r, 3, true).unwrap(), [3.0, 2.0, 1.0, 0.0]);
        // Shorter than the horizon, still one window per step.
        assert_eq!(window_returns(&r[..2], 5, true).unwrap(), [2.0, 1.0]);
        assert!(window_returns(&[], 5, true).unwrap().is_empty());
    }

    #[test]
    fn below_is_strict_and_the_means_are_over_the_windows() {
        let c = ValueCheck::compare(&[3.0, 2.0, -1.0], &[3.0, 1.0, 0.0]).unwrap();
        assert_eq!((c.windows, c.below), (3, 1));
        assert_eq!(c.fraction_below(), Some(1.0 / 3.0));
        assert_eq!((c.mean_predicted, c.mean_true), (4.0 / 3.0, 4.0 / 3.0));
        let empty = ValueCheck::compare(&[], &[]).unwrap();
        assert_eq!((empty.windows, empty.fraction_below()), (0, None));
        assert!(empty.mean_true.is_nan());
        assert!(ValueCheck::compare(&[1.0], &[]).is_err());
        assert!(ValueCheck::compare(&[f64::NAN], &[0.0]).is_err());
    }
}
