//! A planar two-link arm (a reacher) on two rapier hinges, in the horizontal plane by default.

use std::f64::consts::PI;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rfx_core::system::clip_unit_into;
use rfx_core::{Bounds, Disturbable, Step, System};

use crate::error::{Result, check_shared_options, into_core, non_negative, positive};
use crate::noise::{NoiseSource, ObservationNoise};
use crate::pendulum::wrap;
use crate::randomize::Randomization;
use crate::world::{Chain, Dof, LinkSpec};

/// Physical parameters of the arm: two uniform rods, joint 1 at the origin and joint 2 at the
/// end of link 1, each driven by a torque. Index 0 is the shoulder's (link 1), index 1 the
/// elbow's (link 2).
///
/// The lengths are MuJoCo's `Reacher` (0.1 m and 0.11 m to the fingertip). MuJoCo's reacher
/// hides its links' inertia under an armature of 1 kg·m² per joint, which decouples the
/// joints; these rods have none, so each joint feels the other's inertia and the centrifugal
/// and Coriolis couplings. The torques and the damping are sized against the rods' inertia:
/// full torque holds 5 rad/s against the damping, and the speeds settle over 4–70 steps
/// (the elbow's fastest, with the shoulder free and the arm stretched, is 0.08 s), so that one
/// step changes a speed by at most ≈1 rad/s and a single rapier sub-step stays within 0.3 rad/s
/// of the continuous dynamics. Only the ratios of masses, torques and damping matter: scaling
/// all three by one factor leaves the motion unchanged.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArmParams {
    /// Gravitational acceleration (m/s²) along −y in the arm's plane, default 0 (a horizontal
    /// arm, as MuJoCo's reacher); a positive value makes it a vertical double pendulum.
    pub gravity: f64,
    /// Link lengths (m), default (0.1, 0.11).
    pub lengths: [f64; 2],
    /// Link masses (kg), default (1, 1); each link is a uniform rod, with inertia
    /// `m l² / 12` about its centre.
    pub masses: [f64; 2],
    /// Viscous damping of each joint (N·m·s/rad), default (0.02, 0.01): with no gravity it is
    /// what bounds the speeds (about `max_torque / damping`, 5 rad/s, at full torque).
    pub damping: [f64; 2],
    /// Torque (N·m) of the action 1.0 on each joint, default (0.1, 0.05).
    pub max_torque: [f64; 2],
    /// Joint speeds are clipped to `±max_speed` (rad/s) after every step, default 10.
    pub max_speed: f64,
    /// Time step (s), default 0.02 (MuJoCo's `Reacher-v5`).
    pub dt: f64,
}

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams {
            gravity: 0.0,
            lengths: [0.1, 0.11],
            masses: [1.0, 1.0],
            damping: [0.02, 0.01],
            max_torque: [0.1, 0.05],
            max_speed: 10.0,
            dt: 0.02,
        }
    }
}

impl ArmParams {
    fn validate(&self) -> Result<()> {
        non_negative("gravity", self.gravity)?;
        for i in 0..2 {
            positive(&format!("lengths[{i}]"), self.lengths[i])?;
            positive(&format!("masses[{i}]"), self.masses[i])?;
            non_negative(&format!("damping[{i}]"), self.damping[i])?;
            non_negative(&format!("max_torque[{i}]"), self.max_torque[i])?;
        }
        positive("max_speed", self.max_speed)?;
        positive("dt", self.dt)
    }

    /// The fingertip (end of link 2) at joint angles `(q1, q2)`, relative to the shoulder.
    pub fn fingertip(&self, q1: f64, q2: f64) -> [f64; 2] {
        let [l1, l2] = self.lengths;
        [
            l1 * q1.cos() + l2 * (q1 + q2).cos(),
            l1 * q1.sin() + l2 * (q1 + q2).sin(),
        ]
    }
}

/// Where an episode of the arm starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ArmStart {
    /// Stretched along +x at rest (q1 = q2 = 0): the same start for every episode, so that
    /// zero-shot returns compare across runs.
    #[default]
    Stretched,
    /// At rest at q1, q2 ~ U[−π, π], drawn from the reset seed.
    Random,
}

/// Everything that configures an [`Arm`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArmConfig {
    /// Nominal physical parameters.
    pub params: ArmParams,
    /// Start state of each episode.
    pub start: ArmStart,
    /// Additive observation noise on the 8 observation values.
    pub noise: Option<ObservationNoise>,
    /// Parameters redrawn at every reset (`mass`, `length` and `damping` scale both links').
    pub randomization: Randomization,
    /// Torque (N·m) on each joint of the disturbance 1.0 applied through [`Disturbable`],
    /// default 0.
    pub disturbance_bound: f64,
    /// Integration sub-steps of rapier per time step, default 1; more sub-steps converge to the
    /// continuous dynamics at first order.
    pub substeps: usize,
}

impl Default for ArmConfig {
    fn default() -> Self {
        ArmConfig {
            params: ArmParams::default(),
            start: ArmStart::Stretched,
            noise: None,
            randomization: Randomization::default(),
            disturbance_bound: 0.0,
            substeps: 1,
        }
    }
}

/// The planar two-link arm on rapier2d.
///
/// Observation `(cos q1, sin q1, cos q2, sin q2, q̇1, q̇2, x, y)`: q1 the angle of link 1 from
/// +x, q2 that of link 2 relative to link 1, both counter-clockwise positive, and `(x, y)` the
/// fingertip relative to the shoulder. Two actions in `[−1, 1]` (clipped) scaled to
/// `±max_torque` on the shoulder and the elbow. Joint speeds are clipped to `±max_speed` at
/// the end of each step. Episodes never terminate.
pub struct Arm {
    config: ArmConfig,
    params: ArmParams,
    chain: Chain,
    noise: NoiseSource,
}

impl Arm {
    /// Builds the arm, rejecting invalid parameters and options.
    pub fn new(config: ArmConfig) -> Result<Self> {
        config.params.validate()?;
        check_shared_options(
            &config.randomization,
            false,
            config.noise.as_ref(),
            8,
            config.disturbance_bound,
            config.substeps,
        )?;
        let params = config.params;
        let chain = build(&params, config.substeps)?;
        Ok(Arm {
            noise: NoiseSource::new(config.noise.clone()),
            config,
            params,
            chain,
        })
    }

    /// The configuration this arm was built with.
    pub fn config(&self) -> &ArmConfig {
        &self.config
    }

    /// The parameters of the current episode (nominal ones times the randomisation draw).
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// The noise-free state `(q1, q2, q̇1, q̇2)`, angles wrapped to `(−π, π]`.
    pub fn state(&self) -> Result<[f64; 4]> {
        let (q, v) = self.chain.state::<2>()?;
        Ok([wrap(q[0]), wrap(q[1]), v[0], v[1]])
    }

    /// Puts the arm at `(q1, q2, q̇1, q̇2)`.
    pub fn set_state(&mut self, state: [f64; 4]) -> Result<()> {
        rfx_core::error::check_finite("arm state", &state, 4)?;
        let [q1, q2, v1, v2] = state;
        self.chain.set_state(&[wrap(q1), wrap(q2)], &[v1, v2])
    }

    fn observe(&mut self, [q1, q2, v1, v2]: [f64; 4]) -> Vec<f64> {
        let [x, y] = self.params.fingertip(q1, q2);
        let mut obs = vec![q1.cos(), q1.sin(), q2.cos(), q2.sin(), v1, v2, x, y];
        self.noise.apply(&mut obs);
        obs
    }

    fn try_step(&mut self, action: &[f64], disturbance: &[f64]) -> Result<Step> {
        let mut a = [0.0; 2];
        clip_unit_into("arm action", action, &mut a)?;
        let mut d = [0.0; 2];
        clip_unit_into("arm disturbance", disturbance, &mut d)?;
        let bound = self.config.disturbance_bound;
        let tau = [0, 1].map(|i| self.params.max_torque[i] * a[i] + bound * d[i]);
        // The loads are torques on the links: the elbow's motor turns link 2 by τ2 and pushes
        // back on link 1 by −τ2, which gives the joint torques (τ1, τ2).
        self.chain.set_load(0, [0.0, 0.0], tau[0] - tau[1])?;
        self.chain.set_load(1, [0.0, 0.0], tau[1])?;
        self.chain.step();
        let (q, v) = self.chain.state::<2>()?;
        let s = self.params.max_speed;
        let speed = v.map(|w| w.clamp(-s, s));
        // Re-wrapping keeps the angles small so that f32 coordinates stay precise.
        let angle = q.map(|a| if a.abs() > PI { wrap(a) } else { a });
        if speed != v || angle != q {
            self.chain.set_state(&angle, &speed)?;
        }
        Ok(Step {
            observation: self.observe([angle[0], angle[1], speed[0], speed[1]]),
            terminated: false,
            reward: None,
        })
    }

    fn try_reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        if !self.config.randomization.is_empty() {
            let draw = self.config.randomization.draw(seed);
            let nominal = self.config.params;
            self.params = ArmParams {
                masses: nominal.masses.map(|m| m * draw.mass),
                lengths: nominal.lengths.map(|l| l * draw.length),
                damping: nominal.damping.map(|b| b * draw.damping),
                ..nominal
            };
        }
        // A fresh world every episode, as the other systems: moving the old one goes through
        // f32 displacements, which would tie an episode's last bits to the previous one's end.
        self.chain = build(&self.params, self.config.substeps)?;
        let state = match self.config.start {
            ArmStart::Stretched => [0.0; 4],
            ArmStart::Random => {
                let mut rng = StdRng::seed_from_u64(rfx_core::seed::derive(
                    seed,
                    rfx_core::seed::stream::START,
                ));
                [
                    rng.random_range(-PI..PI),
                    rng.random_range(-PI..PI),
                    0.0,
                    0.0,
                ]
            }
        };
        self.set_state(state)?;
        self.noise.reseed(seed);
        let state = self.state()?;
        Ok(self.observe(state))
    }
}

fn build(p: &ArmParams, substeps: usize) -> Result<Chain> {
    let link = |i: usize, anchor: [f64; 2]| LinkSpec {
        dof: Dof::Hinge,
        anchor,
        mass: p.masses[i],
        com: [p.lengths[i] / 2.0, 0.0],
        inertia: p.masses[i] * p.lengths[i] * p.lengths[i] / 12.0,
        damping: p.damping[i],
    };
    Chain::new(
        p.gravity,
        p.dt,
        substeps,
        &[link(0, [0.0, 0.0]), link(1, [p.lengths[0], 0.0])],
    )
}

/// Replaces the fingertip columns (6 and 7) of model-input rows `(observation, action)` with
/// the fingertip of their angles for `params`' lengths.
pub(crate) fn set_fingertips(params: &ArmParams, inputs: &mut [f64]) {
    for row in inputs.chunks_exact_mut(10) {
        let [x, y] = params.fingertip(row[1].atan2(row[0]), row[3].atan2(row[2]));
        row[6] = x;
        row[7] = y;
    }
}

impl System for Arm {
    fn name(&self) -> &str {
        "arm"
    }
    fn observation_dim(&self) -> usize {
        8
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn action_bounds(&self) -> Bounds {
        Bounds::symmetric_unit(2)
    }
    fn observation_bounds(&self) -> Bounds {
        let s = self.params.max_speed;
        let r = self.params.lengths[0] + self.params.lengths[1];
        Bounds::new(
            vec![-1.0, -1.0, -1.0, -1.0, -s, -s, -r, -r],
            vec![1.0, 1.0, 1.0, 1.0, s, s, r, r],
        )
        .unwrap_or_else(|_| Bounds::unbounded(8))
    }
    fn dt(&self) -> f64 {
        self.params.dt
    }
    fn reset(&mut self, seed: u64) -> rfx_core::Result<Vec<f64>> {
        self.try_reset(seed).map_err(|e| into_core("arm", e))
    }
    fn step(&mut self, action: &[f64]) -> rfx_core::Result<Step> {
        self.try_step(action, &[0.0, 0.0])
            .map_err(|e| into_core("arm", e))
    }
    /// The two links in the plane shown as x–z (the arm's y is drawn as z).
    fn bodies(&self, observation: &[f64]) -> Vec<rfx_core::Body> {
        let [c1, s1, c2, s2, ..] = observation else {
            return Vec::new();
        };
        let [l1, l2] = self.params.lengths;
        let q1 = s1.atan2(*c1);
        let q12 = q1 + s2.atan2(*c2);
        let elbow = [l1 * q1.cos(), l1 * q1.sin()];
        // A body's long axis is its z axis turned by `angle` about y: (sin a, cos a) in x–z.
        vec![
            rfx_core::Body {
                name: "link1",
                position: [0.5 * elbow[0], 0.0, 0.5 * elbow[1]],
                angle: PI / 2.0 - q1,
                size: [0.02, 0.02, l1],
            },
            rfx_core::Body {
                name: "link2",
                position: [
                    elbow[0] + 0.5 * l2 * q12.cos(),
                    0.0,
                    elbow[1] + 0.5 * l2 * q12.sin(),
                ],
                angle: PI / 2.0 - q12,
                size: [0.02, 0.02, l2],
            },
        ]
    }
}

impl Disturbable for Arm {
    fn disturbance_dim(&self) -> usize {
        2
    }
    fn step_disturbed(&mut self, action: &[f64], disturbance: &[f64]) -> rfx_core::Result<Step> {
        self.try_step(action, disturbance)
            .map_err(|e| into_core("arm", e))
    }
}
