//! Analytic equations of motion of the built-in systems, integrated with classical RK4.
//!
//! These are the oracles the rapier worlds are tested against: the same continuous dynamics,
//! written independently of the physics engine, in `f64`, with small RK4 sub-steps so their
//! own integration error is negligible (≈1e-10 per step at the default 20 sub-steps).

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
