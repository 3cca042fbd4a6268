//! Parametric policies as flat parameter vectors, so searchers can treat them as points.

use rfx_core::error::{Error, Result};

use crate::net::dense;

/// A policy family; the parameters live in a flat vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// `a = clip(W s + b, −1, 1)`: `d_a × d_s` weights (row-major) then `d_a` biases, the
    /// layout of a [`Net`](crate::net::Net) of sizes `[d_s, d_a]`.
    Linear,
    /// One tanh hidden layer of `hidden` units and a tanh output: `W₁, b₁, W₂, b₂`, the
    /// layout of a [`Net`](crate::net::Net) of sizes `[d_s, hidden, d_a]`.
    Mlp {
        /// Hidden units.
        hidden: usize,
    },
}

impl PolicyKind {
    /// Number of parameters for `ds` observations and `da` actions.
    pub fn params(self, ds: usize, da: usize) -> Result<usize> {
        if ds == 0 || da == 0 {
            return Err(Error::invalid(
                "policy dimensions",
                format!("{ds} observations, {da} actions"),
                "both at least 1",
            ));
        }
        match self {
            PolicyKind::Linear => Ok(da * ds + da),
            PolicyKind::Mlp { hidden: 0 } => {
                Err(Error::invalid("mlp policy hidden units", 0, "at least 1"))
            }
            // Checked: a `hidden` from the settings must not wrap into a small count.
            PolicyKind::Mlp { hidden } => (ds + 1 + da)
                .checked_mul(hidden)
                .and_then(|n| n.checked_add(da))
                .ok_or_else(|| Error::Memory {
                    setting: format!("mlp policy hidden units = {hidden}"),
                    bytes: None,
                    available: rfx_core::memory::total_memory(),
                }),
        }
    }

    /// Writes the action for `obs` into `out` (`d_a` values, each in [−1, 1]).
    pub fn act(self, params: &[f64], ds: usize, obs: &[f64], out: &mut [f64]) -> Result<()> {
        let da = out.len();
        let n = self.params(ds, da)?;
        if params.len() != n || obs.len() != ds {
            return Err(Error::Dimension {
                what: "policy parameters and observation",
                expected: n + ds,
                got: params.len() + obs.len(),
            });
        }
        // The layers of a `Net` of sizes `[ds, da]` or `[ds, hidden, da]`, same layout, with
        // the output squashed into the action box: clipped when linear, tanh after a hidden layer.
        match self {
            PolicyKind::Linear => {
                let (w, b) = params.split_at(da * ds);
                dense(w, b, ds, obs, out, |z| z.clamp(-1.0, 1.0));
            }
            PolicyKind::Mlp { hidden } => {
                let (w1, rest) = params.split_at(hidden * ds);
                let (b1, rest) = rest.split_at(hidden);
                let (w2, b2) = rest.split_at(da * hidden);
                let mut h = vec![0.0; hidden];
                dense(w1, b1, ds, obs, &mut h, f64::tanh);
                dense(w2, b2, hidden, &h, out, f64::tanh);
            }
        }
        if out.iter().any(|v| !v.is_finite()) {
            return Err(Error::Numerical {
                what: "policy",
                reason: "the action is not finite (parameters or observation too large)".into(),
            });
        }
        Ok(())
    }
}
