//! Gymnasium's cart-pole with a continuous force, as a cart on a rapier slider carrying a pole
//! on a rapier hinge.

use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::system::clip_unit_into;
use rfx_core::{Bounds, Disturbable, Error as CoreError, Step, System};

use crate::error::{Result, check_shared_options, into_core, non_negative, positive};
use crate::noise::{NoiseSource, ObservationNoise};
use crate::pendulum::wrap;
use crate::randomize::Randomization;
use crate::world::{Chain, Dof, LinkSpec};

/// Physical parameters of the cart-pole; the defaults are Gymnasium's `CartPole-v1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CartPoleParams {
    /// Gravitational acceleration (m/s²), default 9.8.
    pub gravity: f64,
    /// Cart mass (kg), default 1.0.
    pub cart_mass: f64,
    /// Pole mass (kg), default 0.1; the pole is a uniform rod.
    pub pole_mass: f64,
    /// Half the pole's length (m), default 0.5.
    pub half_length: f64,
    /// Force (N) of the action 1.0, default 10.
    pub max_force: f64,
    /// Time step (s), default 0.02.
    pub dt: f64,
    /// Viscous friction between cart and track (N·s/m), default 0.
    pub cart_friction: f64,
    /// Viscous damping of the pole's hinge (N·m·s/rad), default 0.
    pub pole_damping: f64,
    /// Half the track's length (m), default 2.4.
    pub track_limit: f64,
}

impl Default for CartPoleParams {
    fn default() -> Self {
        CartPoleParams {
            gravity: 9.8,
            cart_mass: 1.0,
            pole_mass: 0.1,
            half_length: 0.5,
            max_force: 10.0,
            dt: 0.02,
            cart_friction: 0.0,
            pole_damping: 0.0,
            track_limit: 2.4,
        }
    }
}

impl CartPoleParams {
    fn validate(&self) -> Result<()> {
        non_negative("gravity", self.gravity)?;
        positive("cart_mass", self.cart_mass)?;
        positive("pole_mass", self.pole_mass)?;
        positive("half_length", self.half_length)?;
        non_negative("max_force", self.max_force)?;
        positive("dt", self.dt)?;
        non_negative("cart_friction", self.cart_friction)?;
        non_negative("pole_damping", self.pole_damping)?;
        positive("track_limit", self.track_limit)
    }
}

/// Where an episode of the cart-pole starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CartPoleStart {
    /// Gymnasium's reset: all four of `(x, ẋ, θ, θ̇)` uniform in `[−0.05, 0.05]` (from the seed).
    Upright,
    /// Pole hanging straight down, everything at rest (θ = π).
    #[default]
    Hanging,
}

/// What happens when the cart reaches the end of its track (`|x| = track_limit`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TrackMode {
    /// The episode terminates (Gymnasium's balance task).
    Terminate,
    /// The cart stops dead at the end stop (an inelastic impact: the cart's speed is removed
    /// and the pole's angular speed changes by the matching impulse,
    /// `Δθ̇ = −3 cos θ Δẋ / (4 L)`); the episode goes on and the hit is counted.
    #[default]
    Clamp,
}

/// Everything that configures a [`CartPole`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CartPoleConfig {
    /// Nominal physical parameters.
    pub params: CartPoleParams,
    /// Start state of each episode.
    pub start: CartPoleStart,
    /// Behaviour at the end of the track.
    pub track: TrackMode,
    /// The episode terminates when `|θ|` exceeds this (rad); Gymnasium uses 12°.
    pub angle_limit: Option<f64>,
    /// Additive observation noise on `(x, ẋ, cos θ, sin θ, θ̇)`.
    pub noise: Option<ObservationNoise>,
    /// Parameters redrawn at every reset.
    pub randomization: Randomization,
    /// Force (N) on the cart of the disturbance 1.0 applied through [`Disturbable`], default 0.
    pub disturbance_bound: f64,
    /// Integration sub-steps of rapier per time step, default 1; more sub-steps converge to the
    /// continuous dynamics at first order.
    pub substeps: usize,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        CartPoleConfig::swing_up()
    }
}

impl CartPoleConfig {
    /// Exploration and swing-up: hanging start, cart clamped at the track ends, no termination.
    /// This is the default.
    pub fn swing_up() -> Self {
        CartPoleConfig {
            params: CartPoleParams::default(),
            start: CartPoleStart::Hanging,
            track: TrackMode::Clamp,
            angle_limit: None,
            noise: None,
            randomization: Randomization::default(),
            disturbance_bound: 0.0,
            substeps: 1,
        }
    }

    /// Gymnasium's balance problem: upright start, termination off the track or past 12°.
    pub fn balance() -> Self {
        CartPoleConfig {
            start: CartPoleStart::Upright,
            track: TrackMode::Terminate,
            angle_limit: Some(12.0_f64.to_radians()),
            ..CartPoleConfig::swing_up()
        }
    }
}

/// The cart-pole on rapier2d.
///
/// Observation `(x, ẋ, cos θ, sin θ, θ̇)` with Gymnasium's conventions (θ = 0 upright, positive
/// when the pole leans towards +x); one action in `[−1, 1]` (clipped) scaled to `±max_force`
/// on the cart.
pub struct CartPole {
    config: CartPoleConfig,
    params: CartPoleParams,
    chain: Chain,
    noise: NoiseSource,
    terminated: bool,
    track_hits: usize,
}

impl CartPole {
    /// Builds the cart-pole, rejecting invalid parameters and options.
    pub fn new(config: CartPoleConfig) -> Result<Self> {
        config.params.validate()?;
        check_shared_options(
            &config.randomization,
            true,
            config.noise.as_ref(),
            5,
            config.disturbance_bound,
            config.substeps,
        )?;
        if let Some(limit) = config.angle_limit {
            positive("angle_limit", limit)?;
        }
        let params = config.params;
        let chain = build(&params, config.substeps)?;
        let mut cartpole = CartPole {
            noise: NoiseSource::new(config.noise.clone()),
            config,
            params,
            chain,
            terminated: false,
            track_hits: 0,
        };
        cartpole.set_state([0.0, 0.0, PI, 0.0])?;
        Ok(cartpole)
    }

    /// The configuration this cart-pole was built with.
    pub fn config(&self) -> &CartPoleConfig {
        &self.config
    }

    /// The parameters of the current episode (nominal ones times the randomisation draw).
    pub fn params(&self) -> &CartPoleParams {
        &self.params
    }

    /// How many times the cart hit a track end this episode ([`TrackMode::Clamp`]).
    pub fn track_hits(&self) -> usize {
        self.track_hits
    }

    /// The noise-free state `(x, ẋ, θ, θ̇)` in Gymnasium's conventions, θ wrapped to `(−π, π]`.
    pub fn state(&self) -> Result<[f64; 4]> {
        let (q, v) = self.chain.state::<2>()?;
        Ok(from_joints(q, v))
    }

    /// Puts the cart-pole at `(x, ẋ, θ, θ̇)` (Gymnasium's conventions).
    pub fn set_state(&mut self, state: [f64; 4]) -> Result<()> {
        rfx_core::error::check_finite("cart-pole state", &state, 4)?;
        let [x, xd, th, thd] = state;
        self.terminated = false;
        self.chain.set_state(&[x, -wrap(th)], &[xd, -thd])
    }

    fn observe(&mut self, state: [f64; 4]) -> Vec<f64> {
        let [x, xd, th, thd] = state;
        let mut obs = vec![x, xd, th.cos(), th.sin(), thd];
        self.noise.apply(&mut obs);
        obs
    }

    fn try_step(&mut self, action: &[f64], disturbance: &[f64]) -> Result<Step> {
        if self.terminated {
            return Err(CoreError::EpisodeTerminated {
                system: "cartpole".into(),
            }
            .into());
        }
        let mut a = [0.0];
        clip_unit_into("cart-pole action", action, &mut a)?;
        let mut d = [0.0];
        clip_unit_into("cart-pole disturbance", disturbance, &mut d)?;
        let force = self.params.max_force * a[0] + self.config.disturbance_bound * d[0];
        self.chain.set_load(0, [force, 0.0], 0.0)?;
        self.chain.step();
        let (q, v) = self.chain.state::<2>()?;
        let mut state = from_joints(q, v);
        let limit = self.params.track_limit;
        let off_track = state[0].abs() > limit;
        match self.config.track {
            TrackMode::Terminate => self.terminated |= off_track,
            TrackMode::Clamp if off_track => {
                state = track_impact(state, limit, self.params.half_length);
                self.track_hits += 1;
                let [x, xd, th, thd] = state;
                self.chain.set_state(&[x, -th], &[xd, -thd])?;
            }
            // Re-wrapping keeps the hinge angle small so that f32 coordinates stay precise.
            TrackMode::Clamp if q[1].abs() > PI => {
                let [x, xd, th, thd] = state;
                self.chain.set_state(&[x, -th], &[xd, -thd])?;
            }
            TrackMode::Clamp => {}
        }
        if let Some(max_angle) = self.config.angle_limit {
            self.terminated |= state[2].abs() > max_angle;
        }
        Ok(Step {
            observation: self.observe(state),
            terminated: self.terminated,
            reward: None,
        })
    }

    fn try_reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        if !self.config.randomization.is_empty() {
            let draw = self.config.randomization.draw(seed);
            let nominal = self.config.params;
            self.params = CartPoleParams {
                pole_mass: nominal.pole_mass * draw.mass,
                half_length: nominal.half_length * draw.length,
                pole_damping: nominal.pole_damping * draw.damping,
                cart_friction: nominal.cart_friction * draw.friction,
                ..nominal
            };
        }
        // A fresh world every episode: moving the old one to the start state goes through
        // f32 displacements and solver caches, which would make an episode depend (in its
        // last bits) on how the previous one ended.
        self.chain = build(&self.params, self.config.substeps)?;
        let state = match self.config.start {
            CartPoleStart::Hanging => [0.0, 0.0, PI, 0.0],
            CartPoleStart::Upright => {
                let mut rng = StdRng::seed_from_u64(rfx_core::seed::derive(
                    seed,
                    rfx_core::seed::stream::START,
                ));
                let mut u = || rng.random_range(-0.05..=0.05);
                [u(), u(), u(), u()]
            }
        };
        self.set_state(state)?;
        self.track_hits = 0;
        self.noise.reseed(seed);
        Ok(self.observe(state))
    }
}

/// Gymnasium's `(x, ẋ, θ, θ̇)` from rapier's joint coordinates and speeds: rapier's hinge
/// angle is counter-clockwise, Gymnasium's θ clockwise.
fn from_joints(q: [f64; 2], v: [f64; 2]) -> [f64; 4] {
    [q[0], v[0], wrap(-q[1]), -v[1]]
}

/// The state just after the cart hits an end stop: the cart is put at the stop with its
/// outward speed removed; the pole's angular speed receives the impulse the stop transmits
/// through the hinge (`m L cos θ Δẋ + (4/3) m L² Δθ̇ = 0`).
pub fn track_impact(state: [f64; 4], limit: f64, half_length: f64) -> [f64; 4] {
    let [x, xd, th, thd] = state;
    let side = x.signum();
    let dxd = if xd * side > 0.0 { -xd } else { 0.0 };
    let dthd = -3.0 * th.cos() * dxd / (4.0 * half_length);
    [side * limit, xd + dxd, th, thd + dthd]
}

fn build(p: &CartPoleParams, substeps: usize) -> Result<Chain> {
    let cart = LinkSpec {
        dof: Dof::Slider,
        anchor: [0.0, 0.0],
        mass: p.cart_mass,
        com: [0.0, 0.0],
        // The slider locks the cart's rotation; any positive inertia will do.
        inertia: p.cart_mass * 0.1,
        damping: p.cart_friction,
    };
    let l = p.half_length;
    let pole = LinkSpec {
        dof: Dof::Hinge,
        anchor: [0.0, 0.0],
        mass: p.pole_mass,
        com: [0.0, l],
        inertia: p.pole_mass * (2.0 * l) * (2.0 * l) / 12.0,
        damping: p.pole_damping,
    };
    Chain::new(p.gravity, p.dt, substeps, &[cart, pole])
}

impl System for CartPole {
    fn name(&self) -> &str {
        "cartpole"
    }
    fn observation_dim(&self) -> usize {
        5
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn action_bounds(&self) -> Bounds {
        Bounds::symmetric_unit(1)
    }
    fn observation_bounds(&self) -> Bounds {
        let x = self.params.track_limit;
        let inf = f64::INFINITY;
        Bounds::new(
            vec![-x, -inf, -1.0, -1.0, -inf],
            vec![x, inf, 1.0, 1.0, inf],
        )
        .unwrap_or_else(|_| Bounds::unbounded(5))
    }
    fn dt(&self) -> f64 {
        self.params.dt
    }
    fn reset(&mut self, seed: u64) -> rfx_core::Result<Vec<f64>> {
        self.try_reset(seed).map_err(|e| into_core("cartpole", e))
    }
    fn step(&mut self, action: &[f64]) -> rfx_core::Result<Step> {
        self.try_step(action, &[0.0])
            .map_err(|e| into_core("cartpole", e))
    }
    /// The cart on the track (z = 0) and the pole hinged at its centre; θ = 0 is upright.
    fn bodies(&self, observation: &[f64]) -> Vec<rfx_core::Body> {
        let [x, _, c, s, ..] = observation else {
            return Vec::new();
        };
        let half = self.params.half_length;
        vec![
            rfx_core::Body {
                name: "cart",
                position: [*x, 0.0, 0.0],
                angle: 0.0,
                size: [0.5, 0.3, 0.25],
            },
            rfx_core::Body {
                name: "pole",
                position: [x + half * s, 0.0, half * c],
                angle: s.atan2(*c),
                size: [0.05, 0.05, 2.0 * half],
            },
        ]
    }
}

impl Disturbable for CartPole {
    fn disturbance_dim(&self) -> usize {
        1
    }
    fn step_disturbed(&mut self, action: &[f64], disturbance: &[f64]) -> rfx_core::Result<Step> {
        self.try_step(action, disturbance)
            .map_err(|e| into_core("cartpole", e))
    }
}
