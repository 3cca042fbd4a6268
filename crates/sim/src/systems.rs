//! The built-in systems by name with their tasks and settings: the registry the CLI and the
//! Python module parse user strings with.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::explore::{EvaluationSet, SigmaMap, ZeroShot};
use rfx_core::{System, Task};

use crate::arm::{Arm, ArmConfig, ArmParams};
use crate::cartpole::{CartPole, CartPoleConfig};
use crate::error::Result;
use crate::pendulum::{Pendulum, PendulumConfig};
use crate::tasks::{
    ArmHold, ArmReach, CartPoleBalance, CartPoleSwingUp, PendulumKeepDown, PendulumSwingUp,
};

rfx_core::name_enum! {
    /// A built-in system.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum EnvKind as "environment" {
        /// [`Pendulum`] with [`PendulumConfig::default`].
        Pendulum => "pendulum",
        /// [`CartPole`] with [`CartPoleConfig::default`] (hanging start, clamped track).
        CartPole => "cartpole" | "cart-pole",
        /// [`Arm`] with [`ArmConfig::default`] (horizontal, stretched start).
        Arm => "arm" | "reacher",
    }
}

impl EnvKind {
    /// The system with its default configuration.
    pub fn make(self) -> Result<Box<dyn System>> {
        Ok(match self {
            EnvKind::Pendulum => Box::new(Pendulum::new(PendulumConfig::default())?),
            EnvKind::CartPole => Box::new(CartPole::new(CartPoleConfig::default())?),
            EnvKind::Arm => Box::new(Arm::new(ArmConfig::default())?),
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
            EnvKind::Arm => vec![Box::new(ArmReach::default()), Box::new(ArmHold::default())],
        }
    }
}

impl EnvKind {
    /// The grid of the uncertainty picture, with zero action: for the pendulum and the
    /// cart-pole (θ, θ̇), θ ∈ [−π, π] in 61 steps and θ̇ ∈ [−8, 8] in 41 (the cart at rest at
    /// the centre); for the arm (q1, q2), q1 ∈ [−π, π] in 61 steps and q2 ∈ [−π, π] in 41, at
    /// rest (the default lengths' fingertip). Without its true transitions:
    /// [`SystemConfig::sigma_map`](crate::SystemConfig::sigma_map) adds them.
    pub fn sigma_map(self) -> SigmaMap {
        let pi = std::f64::consts::PI;
        let x: Vec<f64> = (0..61).map(|i| -pi + 2.0 * pi * i as f64 / 60.0).collect();
        let y: Vec<f64> = match self {
            EnvKind::Pendulum | EnvKind::CartPole => {
                (0..41).map(|i| -8.0 + 16.0 * i as f64 / 40.0).collect()
            }
            EnvKind::Arm => (0..41).map(|i| -pi + 2.0 * pi * i as f64 / 40.0).collect(),
        };
        let arm = ArmParams::default();
        let mut inputs = Vec::new();
        for &w in &y {
            for &th in &x {
                match self {
                    EnvKind::Pendulum => inputs.extend([th.cos(), th.sin(), w, 0.0]),
                    EnvKind::CartPole => inputs.extend([0.0, 0.0, th.cos(), th.sin(), w, 0.0]),
                    EnvKind::Arm => {
                        let [tx, ty] = arm.fingertip(th, w);
                        inputs.extend([th.cos(), th.sin(), w.cos(), w.sin(), 0.0, 0.0, tx, ty]);
                        inputs.extend([0.0, 0.0]);
                    }
                }
            }
        }
        let (x_name, y_name) = match self {
            EnvKind::Pendulum | EnvKind::CartPole => ("theta", "theta_dot"),
            EnvKind::Arm => ("q1", "q2"),
        };
        SigmaMap {
            x_name: x_name.into(),
            y_name: y_name.into(),
            x,
            y,
            inputs,
            targets: None,
        }
    }

    /// The points where exploration's progress is measured, `n` uniform draws each (seeded):
    ///
    /// - pendulum `reference`: θ ∈ [−π, π], θ̇ ∈ [−1, 1], u ∈ [−1, 1] (the reference implementation's box), and
    ///   `wide`: θ̇ ∈ [−8, 8] (the whole reachable speed range);
    /// - cart-pole `reference`: x ∈ [−1, 1], ẋ ∈ [−1, 1], θ ∈ [−π, π], θ̇ ∈ [−1, 1],
    ///   u ∈ [−1, 1], and `wide`: x ∈ [−2.4, 2.4], ẋ ∈ [−4, 4], θ̇ ∈ [−8, 8];
    /// - arm `reference`: q1, q2 ∈ [−π, π], q̇1, q̇2 ∈ [−1, 1], u ∈ [−1, 1]², and `wide`:
    ///   q̇1, q̇2 ∈ [−5, 5] (the speeds full torque reaches against the damping).
    ///
    /// Rows are model inputs: the observation (with each angle as its cosine and sine, and the
    /// arm's fingertip from the default lengths) then the action. Their true transitions come
    /// from [`SystemConfig::true_transitions`](crate::SystemConfig), and
    /// [`SystemConfig::evaluation_sets`](crate::SystemConfig::evaluation_sets) puts the
    /// fingertip of the configured lengths in.
    pub fn evaluation_sets(self, n: usize, seed: u64) -> Vec<EvaluationSet> {
        let mut rng = StdRng::seed_from_u64(seed);
        let pi = std::f64::consts::PI;
        let arm = ArmParams::default();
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
                    EnvKind::Arm => {
                        let [x, y] = arm.fingertip(v[0], v[1]);
                        let (c1, s1, c2, s2) = (v[0].cos(), v[0].sin(), v[1].cos(), v[1].sin());
                        inputs.extend([c1, s1, c2, s2, v[2], v[3], x, y, v[4], v[5]]);
                    }
                }
            }
            EvaluationSet {
                name: name.to_string(),
                inputs,
                targets: None,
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
            EnvKind::Arm => {
                let set_with = |speed: f64| {
                    [
                        (-pi, pi),
                        (-pi, pi),
                        (-speed, speed),
                        (-speed, speed),
                        (-1.0, 1.0),
                        (-1.0, 1.0),
                    ]
                };
                vec![
                    set("reference", &set_with(1.0)),
                    set("wide", &set_with(5.0)),
                ]
            }
        }
    }

    /// Each task with a fresh system in its start configuration: the pendulum's tasks start
    /// hanging down; the cart-pole's balance starts upright (Gymnasium's start, terminating)
    /// and its swing-up hanging; the arm's reach and hold start stretched along +x.
    pub fn zero_shot(self) -> Result<Vec<ZeroShot>> {
        self.tasks()
            .into_iter()
            .zip(self.zero_shot_systems())
            .map(|(task, config)| {
                Ok(ZeroShot {
                    task,
                    system: config.build()?,
                })
            })
            .collect()
    }

    /// The configuration of each task's system in [`EnvKind::zero_shot`], in its order (to
    /// step the task's true system from any state: [`SystemConfig::open_loop_returns`]).
    pub fn zero_shot_systems(self) -> Vec<SystemConfig> {
        match self {
            EnvKind::Pendulum => vec![SystemConfig::Pendulum(PendulumConfig::default()); 2],
            EnvKind::CartPole => vec![
                SystemConfig::CartPole(CartPoleConfig::balance()),
                SystemConfig::CartPole(CartPoleConfig::swing_up()),
            ],
            EnvKind::Arm => vec![SystemConfig::Arm(ArmConfig::default()); 2],
        }
    }
}

/// A built-in system with its settings.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemConfig {
    /// The pendulum.
    Pendulum(PendulumConfig),
    /// The cart-pole.
    CartPole(CartPoleConfig),
    /// The two-link arm.
    Arm(ArmConfig),
}

impl SystemConfig {
    /// `env` with its default settings (those of [`EnvKind::make`]).
    pub fn default_for(env: EnvKind) -> Self {
        match env {
            EnvKind::Pendulum => SystemConfig::Pendulum(PendulumConfig::default()),
            EnvKind::CartPole => SystemConfig::CartPole(CartPoleConfig::default()),
            EnvKind::Arm => SystemConfig::Arm(ArmConfig::default()),
        }
    }

    /// Which system.
    pub fn kind(&self) -> EnvKind {
        match self {
            SystemConfig::Pendulum(_) => EnvKind::Pendulum,
            SystemConfig::CartPole(_) => EnvKind::CartPole,
            SystemConfig::Arm(_) => EnvKind::Arm,
        }
    }

    /// The system.
    pub fn build(&self) -> Result<Box<dyn System>> {
        Ok(match self {
            SystemConfig::Pendulum(c) => Box::new(Pendulum::new(c.clone())?),
            SystemConfig::CartPole(c) => Box::new(CartPole::new(c.clone())?),
            SystemConfig::Arm(c) => Box::new(Arm::new(c.clone())?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::EnvKind;

    #[test]
    fn names_parse_serialise_and_list_the_choices() {
        for (kind, name) in EnvKind::ALL
            .into_iter()
            .zip(["pendulum", "cartpole", "arm"])
        {
            assert_eq!(kind.name(), name);
            assert_eq!(
                format!(" {} ", name.to_uppercase()).parse::<EnvKind>().ok(),
                Some(kind)
            );
        }
        assert_eq!("Cart-Pole".parse::<EnvKind>().ok(), Some(EnvKind::CartPole));
        assert_eq!("Reacher".parse::<EnvKind>().ok(), Some(EnvKind::Arm));
        let err = "acrobot".parse::<EnvKind>().err().map(|e| e.to_string());
        assert!(
            err.as_deref().is_some_and(|e| e.contains("pendulum")
                && e.contains("cartpole")
                && e.contains("arm")),
            "{err:?}"
        );
    }
}
