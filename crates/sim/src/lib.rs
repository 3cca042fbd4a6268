//! `rfx-sim`: the built-in systems of rfx on the rapier2d physics engine.
//!
//! - [`Pendulum`]: Gymnasium's `Pendulum-v1` physics (tasks [`PendulumSwingUp`],
//!   [`PendulumKeepDown`]);
//! - [`CartPole`]: Gymnasium's cart-pole with a continuous force (tasks [`CartPoleBalance`],
//!   [`CartPoleSwingUp`]);
//! - [`Arm`]: a planar two-link arm, MuJoCo's reacher without its armature (tasks [`ArmReach`],
//!   [`ArmHold`]);
//! - [`ode`]: the same dynamics as analytic ODEs, the oracles the rapier worlds are tested
//!   against;
//! - options every system shares: [`ObservationNoise`], [`Randomization`] of physical
//!   parameters at reset, and a bounded disturbance input ([`rfx_core::Disturbable`]).
//!
//! All three use rapier's reduced-coordinate (multibody) joints: they keep energy and never
//! drift apart at these time steps, unlike impulse joints.
//!
//! # Example
//! ```
//! use rfx_core::System;
//! use rfx_sim::{Pendulum, PendulumConfig};
//!
//! let mut pendulum = Pendulum::new(PendulumConfig::default())?;
//! let obs = pendulum.reset(0)?; // hanging down: (cos π, sin π, 0)
//! assert!((obs[0] + 1.0).abs() < 1e-6);
//! let step = pendulum.step(&[1.0])?; // full torque, counter-clockwise
//! assert!(step.observation[2] > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod arm;
pub mod cartpole;
pub mod error;
pub mod noise;
pub mod ode;
pub mod pendulum;
pub mod randomize;
pub mod systems;
pub mod tasks;
pub mod truth;
mod world;

pub use arm::{Arm, ArmConfig, ArmParams, ArmStart};
pub use cartpole::{CartPole, CartPoleConfig, CartPoleParams, CartPoleStart, TrackMode};
pub use error::{Error, Result};
pub use noise::ObservationNoise;
pub use pendulum::{Pendulum, PendulumConfig, PendulumParams, PendulumStart};
pub use randomize::{Multiplier, Randomization};
pub use systems::{EnvKind, SystemConfig};
pub use tasks::{
    ArmHold, ArmReach, CartPoleBalance, CartPoleSwingUp, PendulumKeepDown, PendulumSwingUp,
};
