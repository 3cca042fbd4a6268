//! The thing being explored: [`System`], its [`Bounds`], and the optional [`Disturbable`] input.

use crate::error::{Error, Result, check_finite};

/// A box `[low, high]` per dimension; infinite ends mean "unbounded".
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bounds {
    low: Vec<f64>,
    high: Vec<f64>,
}

impl Bounds {
    /// A box from its lower and upper ends; both must have the same length, no NaN, and
    /// `low ≤ high` everywhere.
    pub fn new(low: Vec<f64>, high: Vec<f64>) -> Result<Self> {
        if low.len() != high.len() {
            return Err(Error::Dimension {
                what: "bounds (high)",
                expected: low.len(),
                got: high.len(),
            });
        }
        for (i, (l, h)) in low.iter().zip(&high).enumerate() {
            if l.is_nan() || h.is_nan() || l > h {
                return Err(Error::invalid(
                    format!("bounds[{i}]"),
                    format!("[{l}, {h}]"),
                    "low <= high, neither NaN",
                ));
            }
        }
        Ok(Bounds { low, high })
    }

    /// The box `[-1, 1]^dim`, the action space of every built-in system.
    pub fn symmetric_unit(dim: usize) -> Self {
        Bounds {
            low: vec![-1.0; dim],
            high: vec![1.0; dim],
        }
    }

    /// An unbounded box of `dim` dimensions.
    pub fn unbounded(dim: usize) -> Self {
        Bounds {
            low: vec![f64::NEG_INFINITY; dim],
            high: vec![f64::INFINITY; dim],
        }
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Lower ends.
    pub fn low(&self) -> &[f64] {
        &self.low
    }

    /// Upper ends.
    pub fn high(&self) -> &[f64] {
        &self.high
    }

    /// Checks `values` (right length, all finite) and writes them clipped to the box into `out`.
    pub fn clip_into(&self, what: &'static str, values: &[f64], out: &mut [f64]) -> Result<()> {
        check_finite(what, values, self.dim())?;
        if out.len() != self.dim() {
            return Err(Error::Dimension {
                what: "clip output",
                expected: self.dim(),
                got: out.len(),
            });
        }
        for (((o, v), l), h) in out.iter_mut().zip(values).zip(&self.low).zip(&self.high) {
            *o = v.clamp(*l, *h);
        }
        Ok(())
    }
}

/// Checks `values` (length `out.len()`, all finite) and writes them clipped to `[-1, 1]` into
/// `out`: the action space of every built-in system, without allocating a [`Bounds`].
pub fn clip_unit_into(what: &'static str, values: &[f64], out: &mut [f64]) -> Result<()> {
    check_finite(what, values, out.len())?;
    for (o, v) in out.iter_mut().zip(values) {
        *o = v.clamp(-1.0, 1.0);
    }
    Ok(())
}

/// What one call to [`System::step`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step (with observation noise, if the system has any).
    pub observation: Vec<f64>,
    /// `true` when the episode ended on its own (a cart-pole leaving its track, say);
    /// the system must be reset before the next step.
    pub terminated: bool,
    /// The reward the system itself gives this step, for systems that define one (a
    /// Gymnasium environment's); `None` for the built-in systems, whose rewards are tasks.
    pub reward: Option<f64>,
}

/// One rigid body of a system's picture, for visualisers (Foxglove's 3D panel through the run
/// log): a box of `size` (m) centred at `position`, turned by `angle` (rad) about the y axis.
/// The built-in systems move in the x–z plane, z up.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// A stable name, used as the frame and entity id.
    pub name: &'static str,
    /// The box's centre (m).
    pub position: [f64; 3],
    /// Rotation about +y (rad): 0 leaves the box's z axis pointing up.
    pub angle: f64,
    /// Edge lengths along the box's own x, y, z axes (m).
    pub size: [f64; 3],
}

/// A dynamical system rfx can explore: the only view of the world the explorer has.
///
/// Actions outside [`System::action_bounds`] are clipped; actions of the wrong length or with
/// NaN/inf entries are rejected with a typed [`Error`].
pub trait System: Send {
    /// A short name, such as `"pendulum"`.
    fn name(&self) -> &str;
    /// Length of an observation.
    fn observation_dim(&self) -> usize;
    /// Length of an action.
    fn action_dim(&self) -> usize;
    /// The box actions are clipped to.
    fn action_bounds(&self) -> Bounds;
    /// Where observations can lie (infinite where unbounded).
    fn observation_bounds(&self) -> Bounds;
    /// Time between two observations, in seconds.
    fn dt(&self) -> f64;
    /// Starts a new episode; every random draw of the episode (start state, noise, parameters)
    /// is a function of `seed`.
    fn reset(&mut self, seed: u64) -> Result<Vec<f64>>;
    /// Applies `action` for one time step.
    fn step(&mut self, action: &[f64]) -> Result<Step>;
    /// The bodies' poses at `observation`, for pictures; empty (the default) when the system
    /// has none.
    fn bodies(&self, observation: &[f64]) -> Vec<Body> {
        let _ = observation;
        Vec::new()
    }
}

impl<S: System + ?Sized> System for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn observation_dim(&self) -> usize {
        (**self).observation_dim()
    }
    fn action_dim(&self) -> usize {
        (**self).action_dim()
    }
    fn action_bounds(&self) -> Bounds {
        (**self).action_bounds()
    }
    fn observation_bounds(&self) -> Bounds {
        (**self).observation_bounds()
    }
    fn dt(&self) -> f64 {
        (**self).dt()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step> {
        (**self).step(action)
    }
    fn bodies(&self, observation: &[f64]) -> Vec<Body> {
        (**self).bodies(observation)
    }
}

/// A system with a bounded external disturbance an adversary can apply each step
/// (robust control: RH-UCRL, worst-case evaluation).
///
/// Disturbances are given in `[-1, 1]^disturbance_dim` and scaled by the system's bound;
/// values outside are clipped, NaN/inf rejected.
pub trait Disturbable: System {
    /// Length of a disturbance.
    fn disturbance_dim(&self) -> usize;
    /// Applies `action` and `disturbance` together for one time step.
    fn step_disturbed(&mut self, action: &[f64], disturbance: &[f64]) -> Result<Step>;
}

/// A [`Disturbable`] system whose action is the pair `(a, d)`: the agent's action, then the
/// disturbance in `[−1, 1]`. Explored like any system, it teaches a model `(s, a, d) → Δs`,
/// the model [`crate::plan::RobustMpc`] plans with.
pub struct JointInputs {
    inner: Box<dyn Disturbable>,
    name: String,
    da: usize,
}

impl JointInputs {
    /// Wraps `inner`; its disturbance becomes the last `disturbance_dim` action entries.
    pub fn new(inner: Box<dyn Disturbable>) -> Result<Self> {
        if inner.disturbance_dim() == 0 {
            return Err(Error::invalid(
                "joint inputs",
                inner.name().to_string(),
                "a system with a disturbance input",
            ));
        }
        Ok(JointInputs {
            name: format!("{}+disturbance", inner.name()),
            da: inner.action_dim(),
            inner,
        })
    }

    /// Length of the agent's part of the action.
    pub fn agent_dim(&self) -> usize {
        self.da
    }
}

impl System for JointInputs {
    fn name(&self) -> &str {
        &self.name
    }
    fn observation_dim(&self) -> usize {
        self.inner.observation_dim()
    }
    fn action_dim(&self) -> usize {
        self.da + self.inner.disturbance_dim()
    }
    fn action_bounds(&self) -> Bounds {
        let agent = self.inner.action_bounds();
        let dd = self.inner.disturbance_dim();
        let mut low = agent.low().to_vec();
        let mut high = agent.high().to_vec();
        low.extend(std::iter::repeat_n(-1.0, dd));
        high.extend(std::iter::repeat_n(1.0, dd));
        Bounds { low, high }
    }
    fn observation_bounds(&self) -> Bounds {
        self.inner.observation_bounds()
    }
    fn dt(&self) -> f64 {
        self.inner.dt()
    }
    fn reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step> {
        if action.len() != self.action_dim() {
            return Err(Error::Dimension {
                what: "joint action (agent action + disturbance)",
                expected: self.action_dim(),
                got: action.len(),
            });
        }
        let (a, d) = action.split_at(self.da);
        self.inner.step_disturbed(a, d)
    }
    fn bodies(&self, observation: &[f64]) -> Vec<Body> {
        self.inner.bodies(observation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_checks_length_and_finiteness() {
        let b = Bounds::symmetric_unit(2);
        let mut out = [0.0; 2];
        b.clip_into("action", &[3.0, -0.5], &mut out).unwrap();
        assert_eq!(out, [1.0, -0.5]);
        assert!(matches!(
            b.clip_into("action", &[0.0], &mut out),
            Err(Error::Dimension {
                expected: 2,
                got: 1,
                ..
            })
        ));
        assert!(matches!(
            b.clip_into("action", &[0.0, f64::NAN], &mut out),
            Err(Error::NonFinite { index: 1, .. })
        ));
    }

    #[test]
    fn bounds_reject_inverted_box() {
        assert!(Bounds::new(vec![1.0], vec![0.0]).is_err());
        assert!(Bounds::new(vec![0.0], vec![1.0, 2.0]).is_err());
    }
}
