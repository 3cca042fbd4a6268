//! The built-in systems by name, with their tasks: the registry the CLI and the Python module
//! parse user strings with.

use std::fmt;
use std::str::FromStr;

use rfx_core::{Error as CoreError, System, Task};

use crate::cartpole::{CartPole, CartPoleConfig};
use crate::error::Result;
use crate::pendulum::{Pendulum, PendulumConfig};
use crate::tasks::{CartPoleBalance, CartPoleSwingUp, PendulumKeepDown, PendulumSwingUp};

/// A built-in system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvKind {
    /// [`Pendulum`] with [`PendulumConfig::default`].
    Pendulum,
    /// [`CartPole`] with [`CartPoleConfig::default`] (hanging start, clamped track).
    CartPole,
}

impl EnvKind {
    /// Every built-in system.
    pub const ALL: [EnvKind; 2] = [EnvKind::Pendulum, EnvKind::CartPole];

    /// The name users type.
    pub fn name(self) -> &'static str {
        match self {
            EnvKind::Pendulum => "pendulum",
            EnvKind::CartPole => "cartpole",
        }
    }

    /// Every valid name.
    pub fn names() -> Vec<&'static str> {
        EnvKind::ALL.iter().map(|e| e.name()).collect()
    }

    /// The system with its default configuration.
    pub fn make(self) -> Result<Box<dyn System>> {
        Ok(match self {
            EnvKind::Pendulum => Box::new(Pendulum::new(PendulumConfig::default())?),
            EnvKind::CartPole => Box::new(CartPole::new(CartPoleConfig::default())?),
        })
    }

    /// The downstream tasks of the system, with default parameters.
    pub fn tasks(self) -> Vec<Box<dyn Task>> {
        match self {
            EnvKind::Pendulum => vec![
                Box::new(PendulumSwingUp::default()),
                Box::new(PendulumKeepDown::default()),
            ],
            EnvKind::CartPole => vec![
                Box::new(CartPoleBalance::default()),
                Box::new(CartPoleSwingUp::default()),
            ],
        }
    }
}

impl fmt::Display for EnvKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EnvKind {
    type Err = CoreError;

    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let key = s.trim().to_ascii_lowercase();
        EnvKind::ALL
            .into_iter()
            .find(|e| e.name() == key || (key == "cart-pole" && *e == EnvKind::CartPole))
            .ok_or_else(|| CoreError::unknown("environment", s, &EnvKind::names()))
    }
}
