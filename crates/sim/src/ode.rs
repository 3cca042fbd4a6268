//! Analytic equations of motion of the built-in systems, integrated with classical RK4.
//!
//! These are the oracles the rapier worlds are tested against: the same continuous dynamics,
//! written independently of the physics engine, in `f64`, with small RK4 sub-steps so their
//! own integration error is negligible (≈1e-10 per step at the default 20 sub-steps).

use crate::arm::ArmParams;
use crate::cartpole::CartPoleParams;
use crate::pendulum::PendulumParams;

/// One classical Runge–Kutta step of size `h` for `ẏ = f(y)`.
fn rk4<const N: usize>(y: [f64; N], h: f64, f: impl Fn(&[f64; N]) -> [f64; N]) -> [f64; N] {
    let add = |a: &[f64; N], b: &[f64; N], s: f64| -> [f64; N] {
        let mut out = *a;
        for (o, bi) in out.iter_mut().zip(b) {
            *o += s * bi;
        }
        out
    };
    let k1 = f(&y);
    let k2 = f(&add(&y, &k1, h / 2.0));
    let k3 = f(&add(&y, &k2, h / 2.0));
    let k4 = f(&add(&y, &k3, h));
    let mut out = y;
    for i in 0..N {
        out[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// The pendulum as an ODE in `(θ, θ̇)`, θ = 0 upright, counter-clockwise positive:
/// `I θ̈ = m g (l/2) sin θ + τ − b θ̇` with `I = m l² / 3` (a uniform rod pivoted at one end).
#[derive(Debug, Clone, Copy)]
pub struct PendulumOde {
    /// Physical parameters (`dt` is the step length).
    pub params: PendulumParams,
    /// RK4 sub-steps per `dt`.
    pub substeps: usize,
}

impl PendulumOde {
    /// The oracle for `params` with 20 RK4 sub-steps per step.
    pub fn new(params: PendulumParams) -> Self {
        PendulumOde {
            params,
            substeps: 20,
        }
    }

    /// `(θ̇, θ̈)` at `state` under joint torque `torque` (N·m).
    pub fn derivative(&self, state: &[f64; 2], torque: f64) -> [f64; 2] {
        let p = &self.params;
        let inertia = p.mass * p.length * p.length / 3.0;
        let gravity = p.mass * p.gravity * p.length / 2.0 * state[0].sin();
        [
            state[1],
            (gravity + torque - p.damping * state[1]) / inertia,
        ]
    }

    /// Integrates one step of `dt` under constant `torque`, then clips the speed to
    /// `±max_speed` as the simulator does.
    pub fn step(&self, state: [f64; 2], torque: f64) -> [f64; 2] {
        let n = self.substeps.max(1);
        let h = self.params.dt / n as f64;
        let [th, thd] = (0..n).fold(state, |y, _| rk4(y, h, |s| self.derivative(s, torque)));
        [th, thd.clamp(-self.params.max_speed, self.params.max_speed)]
    }

    /// Mechanical energy `½ I θ̇² + m g (l/2) cos θ` (zero potential at the pivot's height).
    pub fn energy(&self, state: &[f64; 2]) -> f64 {
        let p = &self.params;
        let inertia = p.mass * p.length * p.length / 3.0;
        0.5 * inertia * state[1] * state[1] + p.mass * p.gravity * p.length / 2.0 * state[0].cos()
    }
}

/// The cart-pole as an ODE in `(x, ẋ, θ, θ̇)` with Gymnasium's conventions (θ = 0 upright,
/// positive when the pole leans towards +x), for a uniform pole of half-length `L`:
/// ```text
/// (M + m) ẍ + m L cos θ θ̈ − m L sin θ θ̇² = F − c ẋ
/// m L cos θ ẍ + (4/3) m L² θ̈ − m g L sin θ = −b θ̇
/// ```
/// (with `c = b = 0` these are exactly Gymnasium's CartPole equations).
#[derive(Debug, Clone, Copy)]
pub struct CartPoleOde {
    /// Physical parameters (`dt` is the step length).
    pub params: CartPoleParams,
    /// RK4 sub-steps per `dt`.
    pub substeps: usize,
}

impl CartPoleOde {
    /// The oracle for `params` with 20 RK4 sub-steps per step.
    pub fn new(params: CartPoleParams) -> Self {
        CartPoleOde {
            params,
            substeps: 20,
        }
    }

    /// `(ẋ, ẍ, θ̇, θ̈)` at `state` under cart force `force` (N).
    pub fn derivative(&self, state: &[f64; 4], force: f64) -> [f64; 4] {
        let p = &self.params;
        let (m_c, m_p, l) = (p.cart_mass, p.pole_mass, p.half_length);
        let [_, xd, th, thd] = *state;
        let (s, c) = th.sin_cos();
        // Mass matrix [[a, b], [b, d]] and right-hand side (r1, r2).
        let a = m_c + m_p;
        let b = m_p * l * c;
        let d = 4.0 / 3.0 * m_p * l * l;
        let r1 = force - p.cart_friction * xd + m_p * l * s * thd * thd;
        let r2 = m_p * p.gravity * l * s - p.pole_damping * thd;
        let det = a * d - b * b;
        let xdd = (d * r1 - b * r2) / det;
        let thdd = (a * r2 - b * r1) / det;
        [xd, xdd, thd, thdd]
    }

    /// Integrates one step of `dt` under constant `force`, ignoring the track limits.
    pub fn step(&self, state: [f64; 4], force: f64) -> [f64; 4] {
        let n = self.substeps.max(1);
        let h = self.params.dt / n as f64;
        (0..n).fold(state, |y, _| rk4(y, h, |s| self.derivative(s, force)))
    }

    /// Mechanical energy (zero potential at the pivot's height).
    pub fn energy(&self, state: &[f64; 4]) -> f64 {
        let p = &self.params;
        let (m_c, m_p, l) = (p.cart_mass, p.pole_mass, p.half_length);
        let [_, xd, th, thd] = *state;
        let kinetic = 0.5 * (m_c + m_p) * xd * xd
            + m_p * l * th.cos() * xd * thd
            + 0.5 * (4.0 / 3.0) * m_p * l * l * thd * thd;
        kinetic + m_p * p.gravity * l * th.cos()
    }
}

/// The two-link arm as an ODE in `(q1, q2, q̇1, q̇2)` (q2 relative to link 1), the standard
/// two-link manipulator equations for rods with their centres of mass at `c_i = l_i / 2`:
/// ```text
/// M(q) q̈ + C(q, q̇) q̇ + B q̇ + G(q) = τ
/// M11 = I1 + I2 + m1 c1² + m2 (l1² + c2² + 2 l1 c2 cos q2)
/// M12 = I2 + m2 (c2² + l1 c2 cos q2),  M22 = I2 + m2 c2²
/// C(q, q̇) q̇ = h (−2 q̇1 q̇2 − q̇2², q̇1²),  h = m2 l1 c2 sin q2
/// G = g (m1 c1 cos q1 + m2 (l1 cos q1 + c2 cos(q1 + q2)), m2 c2 cos(q1 + q2))
/// ```
/// with `B = diag(damping)` and gravity along −y. `inertias` are the `I_i` about the centres
/// of mass, `m_i l_i² / 12` for uniform rods ([`ArmOde::new`]); they are fields so that a test
/// can show that a wrong inertia is caught.
#[derive(Debug, Clone, Copy)]
pub struct ArmOde {
    /// Physical parameters (`dt` is the step length).
    pub params: ArmParams,
    /// Rotational inertia of each link about its centre of mass (kg·m²).
    pub inertias: [f64; 2],
    /// RK4 sub-steps per `dt`.
    pub substeps: usize,
}

impl ArmOde {
    /// The oracle for `params` (uniform rods) with 20 RK4 sub-steps per step.
    pub fn new(params: ArmParams) -> Self {
        let [l1, l2] = params.lengths;
        let [m1, m2] = params.masses;
        ArmOde {
            params,
            inertias: [m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0],
            substeps: 20,
        }
    }

    /// The mass matrix `(M11, M12, M22)` at elbow angle `q2`.
    pub fn mass_matrix(&self, q2: f64) -> [f64; 3] {
        let p = &self.params;
        let [l1, l2] = p.lengths;
        let [m1, m2] = p.masses;
        let [i1, i2] = self.inertias;
        let (c1, c2) = (l1 / 2.0, l2 / 2.0);
        let k = m2 * l1 * c2 * q2.cos();
        let m22 = i2 + m2 * c2 * c2;
        [
            i1 + m1 * c1 * c1 + m22 + m2 * l1 * l1 + 2.0 * k,
            m22 + k,
            m22,
        ]
    }

    /// `(q̇1, q̇2, q̈1, q̈2)` at `state` under joint torques `torque` (N·m).
    pub fn derivative(&self, state: &[f64; 4], torque: [f64; 2]) -> [f64; 4] {
        let p = &self.params;
        let [l1, l2] = p.lengths;
        let [m1, m2] = p.masses;
        let [q1, q2, v1, v2] = *state;
        let (c1, c2) = (l1 / 2.0, l2 / 2.0);
        let [a, b, d] = self.mass_matrix(q2);
        let h = m2 * l1 * c2 * q2.sin();
        let g2 = p.gravity * m2 * c2 * (q1 + q2).cos();
        let g1 = p.gravity * (m1 * c1 + m2 * l1) * q1.cos() + g2;
        let r1 = torque[0] + h * (2.0 * v1 * v2 + v2 * v2) - p.damping[0] * v1 - g1;
        let r2 = torque[1] - h * v1 * v1 - p.damping[1] * v2 - g2;
        let det = a * d - b * b;
        [v1, v2, (d * r1 - b * r2) / det, (a * r2 - b * r1) / det]
    }

    /// Integrates one step of `dt` under constant `torque`, then clips the speeds to
    /// `±max_speed` as the simulator does.
    pub fn step(&self, state: [f64; 4], torque: [f64; 2]) -> [f64; 4] {
        let n = self.substeps.max(1);
        let h = self.params.dt / n as f64;
        let [q1, q2, v1, v2] = (0..n).fold(state, |y, _| rk4(y, h, |s| self.derivative(s, torque)));
        let s = self.params.max_speed;
        [q1, q2, v1.clamp(-s, s), v2.clamp(-s, s)]
    }

    /// Mechanical energy `½ q̇ᵀ M(q) q̇` plus the potential (zero at the shoulder's height).
    pub fn energy(&self, state: &[f64; 4]) -> f64 {
        let p = &self.params;
        let [l1, l2] = p.lengths;
        let [m1, m2] = p.masses;
        let [q1, q2, v1, v2] = *state;
        let [a, b, d] = self.mass_matrix(q2);
        let kinetic = 0.5 * (a * v1 * v1 + 2.0 * b * v1 * v2 + d * v2 * v2);
        let height2 = l1 * q1.sin() + l2 / 2.0 * (q1 + q2).sin();
        kinetic + p.gravity * (m1 * l1 / 2.0 * q1.sin() + m2 * height2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_gymnasium_cartpole_acceleration() {
        // Gymnasium's closed form, written out independently.
        let ode = CartPoleOde::new(CartPoleParams::default());
        let p = ode.params;
        let state: [f64; 4] = [0.3, -0.4, 0.7, 1.1];
        let force = 3.0;
        let total = p.cart_mass + p.pole_mass;
        let pml = p.pole_mass * p.half_length;
        let (s, c) = state[2].sin_cos();
        let temp = (force + pml * state[3] * state[3] * s) / total;
        let thacc = (p.gravity * s - c * temp)
            / (p.half_length * (4.0 / 3.0 - p.pole_mass * c * c / total));
        let xacc = temp - pml * thacc * c / total;
        let d = ode.derivative(&state, force);
        assert!((d[1] - xacc).abs() < 1e-12, "{} vs {xacc}", d[1]);
        assert!((d[3] - thacc).abs() < 1e-12, "{} vs {thacc}", d[3]);
    }

    #[test]
    fn matches_gymnasium_pendulum_acceleration() {
        let ode = PendulumOde::new(PendulumParams::default());
        let d = ode.derivative(&[0.4, 0.0], 1.5);
        let gym = 3.0 * 10.0 / 2.0 * 0.4f64.sin() + 3.0 * 1.5;
        assert!((d[1] - gym).abs() < 1e-12);
    }

    #[test]
    fn arm_matches_the_textbook_stretched_inertia_and_decouples_without_coupling() {
        // Stretched (q2 = 0) the arm is one rod of two parts: M11 is its inertia about the
        // shoulder, m1 l1²/3 + m2 l2²/12 + m2 (l1 + l2/2)².
        let ode = ArmOde::new(ArmParams::default());
        let p = ode.params;
        let [l1, l2] = p.lengths;
        let [m1, m2] = p.masses;
        let [m11, m12, m22] = ode.mass_matrix(0.0);
        let about_shoulder =
            m1 * l1 * l1 / 3.0 + m2 * l2 * l2 / 12.0 + m2 * (l1 + l2 / 2.0).powi(2);
        assert!(
            (m11 - about_shoulder).abs() < 1e-15,
            "{m11} vs {about_shoulder}"
        );
        assert!((m22 - m2 * l2 * l2 / 3.0).abs() < 1e-15);
        assert!((m12 - (m22 + m2 * l1 * l2 / 2.0)).abs() < 1e-15);
        // At rest with no gravity, an elbow torque alone turns the elbow forwards and the
        // shoulder backwards (the reaction through the coupling).
        let d = ode.derivative(&[0.3, 0.0, 0.0, 0.0], [0.0, 0.1]);
        assert!(d[3] > 0.0 && d[2] < 0.0, "{d:?}");
        // The damped, unforced arm loses energy.
        let mut s = [0.0, 1.0, 3.0, -2.0];
        let e0 = ode.energy(&s);
        for _ in 0..200 {
            s = ode.step(s, [0.0, 0.0]);
        }
        assert!(ode.energy(&s) < 0.5 * e0);
    }

    #[test]
    fn rk4_conserves_energy() {
        let ode = PendulumOde::new(PendulumParams::default());
        let mut s = [2.0, 0.5];
        let e0 = ode.energy(&s);
        for _ in 0..1000 {
            s = ode.step(s, 0.0);
        }
        assert!((ode.energy(&s) - e0).abs() < 1e-6 * e0.abs().max(1.0));
    }
}
