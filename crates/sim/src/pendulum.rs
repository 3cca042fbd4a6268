//! The pendulum of Gymnasium's `Pendulum-v1`, as a rod on a rapier hinge.

use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::system::clip_unit_into;
use rfx_core::{Bounds, Disturbable, Step, System};

use crate::error::{Result, check_shared_options, into_core, non_negative, positive};
use crate::noise::{NoiseSource, ObservationNoise};
use crate::randomize::Randomization;
use crate::world::{Chain, Dof, LinkSpec};

/// Physical parameters of the pendulum; the defaults are Gymnasium's `Pendulum-v1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PendulumParams {
    /// Gravitational acceleration (m/s²), default 10.
    pub gravity: f64,
    /// Rod mass (kg), default 1.
    pub mass: f64,
    /// Rod length (m), default 1; the rod is uniform and pivoted at one end.
    pub length: f64,
    /// Viscous hinge damping (N·m·s/rad), default 0.
    pub damping: f64,
    /// Angular speeds are clipped to `±max_speed` (rad/s) after every step, default 8.
    pub max_speed: f64,
    /// Torque (N·m) of the action 1.0, default 2.
    pub max_torque: f64,
    /// Time step (s), default 0.05.
    pub dt: f64,
}

impl Default for PendulumParams {
    fn default() -> Self {
        PendulumParams {
            gravity: 10.0,
            mass: 1.0,
            length: 1.0,
            damping: 0.0,
            max_speed: 8.0,
            max_torque: 2.0,
            dt: 0.05,
        }
    }
}

impl PendulumParams {
    fn validate(&self) -> Result<()> {
        non_negative("gravity", self.gravity)?;
        positive("mass", self.mass)?;
        positive("length", self.length)?;
        non_negative("damping", self.damping)?;
        positive("max_speed", self.max_speed)?;
        non_negative("max_torque", self.max_torque)?;
        positive("dt", self.dt)
    }
}

/// Where an episode of the pendulum starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PendulumStart {
    /// Hanging down at rest (θ = π, θ̇ = 0): the exploration start of the reference.
    #[default]
    Down,
    /// Upright at rest (θ = 0, θ̇ = 0).
    Up,
    /// Gymnasium's reset: θ ~ U[−π, π], θ̇ ~ U[−1, 1], drawn from the reset seed.
    Random,
}

/// Everything that configures a [`Pendulum`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PendulumConfig {
    /// Nominal physical parameters.
    pub params: PendulumParams,
    /// Start state of each episode.
    pub start: PendulumStart,
    /// Additive observation noise on `(cos θ, sin θ, θ̇)`.
    pub noise: Option<ObservationNoise>,
    /// Parameters redrawn at every reset.
    pub randomization: Randomization,
    /// Torque (N·m) of the disturbance 1.0 applied through [`Disturbable`], default 0.
    pub disturbance_bound: f64,
    /// Integration sub-steps of rapier per time step, default 1 (Gymnasium's own update, see
    /// the crate docs); more sub-steps converge to the continuous dynamics at first order.
    pub substeps: usize,
}

impl Default for PendulumConfig {
    fn default() -> Self {
        PendulumConfig {
            params: PendulumParams::default(),
            start: PendulumStart::Down,
            noise: None,
            randomization: Randomization::default(),
            disturbance_bound: 0.0,
            substeps: 1,
        }
    }
}

/// Gymnasium's pendulum on rapier2d.
///
/// Observation `(cos θ, sin θ, θ̇)` with θ = 0 upright and counter-clockwise positive (as in
/// Gymnasium); one action in `[−1, 1]` (clipped) scaled to `±max_torque`. The angular speed is
/// clipped to `±max_speed` at the end of each step (Gymnasium clips it just before its position
/// update; the two agree whenever the clip is inactive). Episodes never terminate.
pub struct Pendulum {
    config: PendulumConfig,
    params: PendulumParams,
    chain: Chain,
    noise: NoiseSource,
}

impl Pendulum {
    /// Builds the pendulum, rejecting invalid parameters and options.
    pub fn new(config: PendulumConfig) -> Result<Self> {
        config.params.validate()?;
        check_shared_options(
            &config.randomization,
            false,
            config.noise.as_ref(),
            3,
            config.disturbance_bound,
            config.substeps,
        )?;
        let params = config.params;
        let chain = build(&params, config.substeps)?;
        let mut pendulum = Pendulum {
            noise: NoiseSource::new(config.noise.clone()),
            config,
            params,
            chain,
        };
        pendulum.set_state(PI, 0.0)?;
        Ok(pendulum)
    }

    /// The configuration this pendulum was built with.
    pub fn config(&self) -> &PendulumConfig {
        &self.config
    }

    /// The parameters of the current episode (nominal ones times the randomisation draw).
    pub fn params(&self) -> &PendulumParams {
        &self.params
    }

    /// The noise-free state `(θ, θ̇)`, θ wrapped to `(−π, π]`.
    pub fn state(&self) -> Result<[f64; 2]> {
        let (q, v) = self.chain.state::<1>()?;
        Ok([wrap(q[0]), v[0]])
    }

    /// Puts the pendulum at `(θ, θ̇)`.
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) -> Result<()> {
        rfx_core::error::check_finite("pendulum state", &[theta, theta_dot], 2)?;
        self.chain.set_state(&[wrap(theta)], &[theta_dot])
    }

    fn observe(&mut self, [th, thd]: [f64; 2]) -> Vec<f64> {
        let mut obs = vec![th.cos(), th.sin(), thd];
        self.noise.apply(&mut obs);
        obs
    }

    fn advance(&mut self, torque: f64) -> Result<Vec<f64>> {
        self.chain.set_load(0, [0.0, 0.0], torque)?;
        self.chain.step();
        let (q, v) = self.chain.state::<1>()?;
        let speed = v[0].clamp(-self.params.max_speed, self.params.max_speed);
        // Re-wrapping keeps θ small so that f32 coordinates stay precise on spinning episodes.
        let theta = if q[0].abs() > PI { wrap(q[0]) } else { q[0] };
        if speed != v[0] || theta != q[0] {
            self.chain.set_state(&[theta], &[speed])?;
        }
        Ok(self.observe([theta, speed]))
    }

    fn try_step(&mut self, action: &[f64], disturbance: &[f64]) -> Result<Step> {
        let mut a = [0.0];
        clip_unit_into("pendulum action", action, &mut a)?;
        let mut d = [0.0];
        clip_unit_into("pendulum disturbance", disturbance, &mut d)?;
        let torque = self.params.max_torque * a[0] + self.config.disturbance_bound * d[0];
        Ok(Step {
            observation: self.advance(torque)?,
            terminated: false,
            reward: None,
        })
    }

    fn try_reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        if !self.config.randomization.is_empty() {
            let draw = self.config.randomization.draw(seed);
            let nominal = self.config.params;
            self.params = PendulumParams {
                mass: nominal.mass * draw.mass,
                length: nominal.length * draw.length,
                damping: nominal.damping * draw.damping,
                ..nominal
            };
        }
        // A fresh world every episode: moving the old one to the start state goes through
        // f32 displacements and solver caches, which would make an episode depend (in its
        // last bits) on how the previous one ended.
        self.chain = build(&self.params, self.config.substeps)?;
        let (theta, theta_dot) = match self.config.start {
            PendulumStart::Down => (PI, 0.0),
            PendulumStart::Up => (0.0, 0.0),
            PendulumStart::Random => {
                let mut rng = StdRng::seed_from_u64(rfx_core::seed::derive(
                    seed,
                    rfx_core::seed::stream::START,
                ));
                (rng.random_range(-PI..PI), rng.random_range(-1.0..1.0))
            }
        };
        self.set_state(theta, theta_dot)?;
        self.noise.reseed(seed);
        let state = self.state()?;
        Ok(self.observe(state))
    }
}

fn build(p: &PendulumParams, substeps: usize) -> Result<Chain> {
    let rod = LinkSpec {
        dof: Dof::Hinge,
        anchor: [0.0, 0.0],
        mass: p.mass,
        com: [0.0, p.length / 2.0],
        inertia: p.mass * p.length * p.length / 12.0,
        damping: p.damping,
    };
    Chain::new(p.gravity, p.dt, substeps, &[rod])
}

/// Wraps an angle to `(−π, π]`.
pub fn wrap(angle: f64) -> f64 {
    let a = (angle + PI).rem_euclid(2.0 * PI) - PI;
    if a == -PI { PI } else { a }
}

impl System for Pendulum {
    fn name(&self) -> &str {
        "pendulum"
    }
    fn observation_dim(&self) -> usize {
        3
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> Bounds {
        Bounds::symmetric_unit(1)
    }
    fn observation_bounds(&self) -> Bounds {
        let s = self.params.max_speed;
        Bounds::new(vec![-1.0, -1.0, -s], vec![1.0, 1.0, s])
            .unwrap_or_else(|_| Bounds::unbounded(3))
    }
    fn dt(&self) -> f64 {
        self.params.dt
    }
    fn reset(&mut self, seed: u64) -> rfx_core::Result<Vec<f64>> {
        self.try_reset(seed).map_err(|e| into_core("pendulum", e))
    }
    fn step(&mut self, action: &[f64]) -> rfx_core::Result<Step> {
        self.try_step(action, &[0.0])
            .map_err(|e| into_core("pendulum", e))
    }
    /// The rod, hinged at the origin; θ = 0 points it up.
    fn bodies(&self, observation: &[f64]) -> Vec<rfx_core::Body> {
        let [c, s, ..] = observation else {
            return Vec::new();
        };
        let half = 0.5 * self.params.length;
        vec![rfx_core::Body {
            name: "rod",
            position: [half * s, 0.0, half * c],
            angle: s.atan2(*c),
            size: [0.05, 0.05, self.params.length],
        }]
    }
}

impl Disturbable for Pendulum {
    fn disturbance_dim(&self) -> usize {
        1
    }
    fn step_disturbed(&mut self, action: &[f64], disturbance: &[f64]) -> rfx_core::Result<Step> {
        self.try_step(action, disturbance)
            .map_err(|e| into_core("pendulum", e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_is_in_range() {
        for a in [-10.0, -PI, -1.0, 0.0, PI, 4.0, 100.0] {
            let w = wrap(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!(
                ((w - a) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((w - a) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
