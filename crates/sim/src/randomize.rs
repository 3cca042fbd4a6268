//! Seeded randomisation of physical parameters at every reset (domain randomisation,
//! robustness sweeps).

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::error::{Error, Result, positive};

/// A range `[low, high]` of multipliers applied to a nominal parameter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Multiplier {
    /// Smallest multiplier (> 0).
    pub low: f64,
    /// Largest multiplier (≥ `low`).
    pub high: f64,
}

impl Multiplier {
    /// The range `[low, high]`.
    pub fn new(low: f64, high: f64) -> Self {
        Multiplier { low, high }
    }

    fn validate(&self, name: &str) -> Result<()> {
        positive(&format!("{name} multiplier low"), self.low)?;
        positive(&format!("{name} multiplier high"), self.high)?;
        if self.low > self.high {
            return Err(Error::invalid(
                format!("{name} multiplier range"),
                format!("[{}, {}]", self.low, self.high),
                "low <= high",
            ));
        }
        Ok(())
    }

    fn draw(&self, rng: &mut StdRng) -> f64 {
        if self.low == self.high {
            self.low
        } else {
            rng.random_range(self.low..=self.high)
        }
    }
}

/// Which parameters to randomise at each reset, each uniformly within its multiplier range.
/// Unset fields keep their nominal value.
///
/// - `mass`: the pendulum's mass, the cart-pole's pole mass;
/// - `length`: the pendulum's length, the cart-pole's pole half-length;
/// - `damping`: the viscous damping of the (pole) hinge;
/// - `friction`: the cart-pole's viscous cart friction (the pendulum has none).
///
/// Multipliers scale the nominal value, so randomising a damping or friction whose nominal
/// value is 0 has no effect.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Randomization {
    /// Mass multiplier range.
    pub mass: Option<Multiplier>,
    /// Length multiplier range.
    pub length: Option<Multiplier>,
    /// Hinge damping multiplier range.
    pub damping: Option<Multiplier>,
    /// Cart friction multiplier range.
    pub friction: Option<Multiplier>,
}

/// Multipliers drawn for one episode (1 where not randomised).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Draw {
    /// Mass multiplier.
    pub mass: f64,
    /// Length multiplier.
    pub length: f64,
    /// Damping multiplier.
    pub damping: f64,
    /// Friction multiplier.
    pub friction: f64,
}

impl Default for Draw {
    fn default() -> Self {
        Draw {
            mass: 1.0,
            length: 1.0,
            damping: 1.0,
            friction: 1.0,
        }
    }
}

impl Randomization {
    pub(crate) fn validate(&self, has_friction: bool) -> Result<()> {
        for (name, m) in [
            ("mass", self.mass),
            ("length", self.length),
            ("damping", self.damping),
            ("friction", self.friction),
        ] {
            if let Some(m) = m {
                m.validate(name)?;
            }
        }
        if !has_friction && self.friction.is_some() {
            return Err(Error::invalid(
                "randomization.friction",
                "set",
                "unset: this system has no friction parameter (use damping)",
            ));
        }
        Ok(())
    }

    /// Draws one set of multipliers from the parameter stream of `seed`.
    pub fn draw(&self, seed: u64) -> Draw {
        let mut rng = StdRng::seed_from_u64(rfx_core::seed::derive(
            seed,
            rfx_core::seed::stream::PARAMETERS,
        ));
        let mut pick = |m: Option<Multiplier>| m.map_or(1.0, |m| m.draw(&mut rng));
        Draw {
            mass: pick(self.mass),
            length: pick(self.length),
            damping: pick(self.damping),
            friction: pick(self.friction),
        }
    }

    /// `true` when no parameter is randomised.
    pub fn is_empty(&self) -> bool {
        self.mass.is_none()
            && self.length.is_none()
            && self.damping.is_none()
            && self.friction.is_none()
    }
}
