//! The built-in systems by name, with their tasks: the registry the CLI and the Python module
//! parse user strings with.

use std::fmt;
use std::str::FromStr;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::explore::{EvaluationSet, SigmaMap, ZeroShot};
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

impl EnvKind {
    /// The (θ, θ̇) grid of the uncertainty picture: θ ∈ [−π, π] in 61 steps, θ̇ ∈ [−8, 8] in
    /// 41, zero action (and, for the cart-pole, the cart at rest at the centre).
    pub fn sigma_map(self) -> SigmaMap {
        let pi = std::f64::consts::PI;
        let x: Vec<f64> = (0..61).map(|i| -pi + 2.0 * pi * i as f64 / 60.0).collect();
        let y: Vec<f64> = (0..41).map(|i| -8.0 + 16.0 * i as f64 / 40.0).collect();
        let mut inputs = Vec::new();
        for &w in &y {
            for &th in &x {
                match self {
                    EnvKind::Pendulum => inputs.extend([th.cos(), th.sin(), w, 0.0]),
                    EnvKind::CartPole => inputs.extend([0.0, 0.0, th.cos(), th.sin(), w, 0.0]),
                }
            }
        }
        SigmaMap {
            x_name: "theta".into(),
            y_name: "theta_dot".into(),
            x,
            y,
            inputs,
        }
    }

    /// The points where exploration's progress is measured, `n` uniform draws each (seeded):
    ///
    /// - pendulum `reference`: θ ∈ [−π, π], θ̇ ∈ [−1, 1], u ∈ [−1, 1] (REFERENCE §6), and
    ///   `wide`: θ̇ ∈ [−8, 8] (the whole reachable speed range);
    /// - cart-pole `reference`: x ∈ [−1, 1], ẋ ∈ [−1, 1], θ ∈ [−π, π], θ̇ ∈ [−1, 1],
    ///   u ∈ [−1, 1], and `wide`: x ∈ [−2.4, 2.4], ẋ ∈ [−4, 4], θ̇ ∈ [−8, 8].
    ///
    /// Rows are model inputs: the observation (with θ as cos θ, sin θ) then the action.
    pub fn evaluation_sets(self, n: usize, seed: u64) -> Vec<EvaluationSet> {
        let mut rng = StdRng::seed_from_u64(seed);
        let pi = std::f64::consts::PI;
        let mut set = |name: &str, ranges: &[(f64, f64)]| {
            let mut inputs = Vec::with_capacity(n * (ranges.len() + 1));
            for _ in 0..n {
                let v: Vec<f64> = ranges
                    .iter()
                    .map(|&(a, b)| rng.random_range(a..=b))
                    .collect();
                match self {
                    EnvKind::Pendulum => inputs.extend([v[0].cos(), v[0].sin(), v[1], v[2]]),
                    EnvKind::CartPole => {
                        inputs.extend([v[0], v[1], v[2].cos(), v[2].sin(), v[3], v[4]])
                    }
                }
            }
            EvaluationSet {
                name: name.to_string(),
                inputs,
            }
        };
        match self {
            EnvKind::Pendulum => vec![
                set("reference", &[(-pi, pi), (-1.0, 1.0), (-1.0, 1.0)]),
                set("wide", &[(-pi, pi), (-8.0, 8.0), (-1.0, 1.0)]),
            ],
            EnvKind::CartPole => vec![
                set(
                    "reference",
                    &[
                        (-1.0, 1.0),
                        (-1.0, 1.0),
                        (-pi, pi),
                        (-1.0, 1.0),
                        (-1.0, 1.0),
                    ],
                ),
                set(
                    "wide",
                    &[
                        (-2.4, 2.4),
                        (-4.0, 4.0),
                        (-pi, pi),
                        (-8.0, 8.0),
                        (-1.0, 1.0),
                    ],
                ),
            ],
        }
    }

    /// Each task with a fresh system in its start configuration: the pendulum's tasks start
    /// hanging down; the cart-pole's balance starts upright (Gymnasium's start, terminating)
    /// and its swing-up hanging.
    pub fn zero_shot(self) -> Result<Vec<ZeroShot>> {
        Ok(match self {
            EnvKind::Pendulum => vec![
                ZeroShot {
                    task: Box::new(PendulumSwingUp::default()),
                    system: Box::new(Pendulum::new(PendulumConfig::default())?),
                },
                ZeroShot {
                    task: Box::new(PendulumKeepDown::default()),
                    system: Box::new(Pendulum::new(PendulumConfig::default())?),
                },
            ],
            EnvKind::CartPole => vec![
                ZeroShot {
                    task: Box::new(CartPoleBalance::default()),
                    system: Box::new(CartPole::new(CartPoleConfig::balance())?),
                },
                ZeroShot {
                    task: Box::new(CartPoleSwingUp::default()),
                    system: Box::new(CartPole::new(CartPoleConfig::swing_up())?),
                },
            ],
        })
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
