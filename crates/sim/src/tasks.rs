//! The downstream tasks of the built-in systems.

use std::f64::consts::PI;

use rfx_core::task::check_batch;
use rfx_core::{Result, Task};

use crate::pendulum::wrap;

/// Pendulum swing-up (Gymnasium's reward): `−(wrap(θ)² + 0.1 θ̇² + 0.001 u²)` with `u` the
/// torque in N·m. Zero-shot episodes start hanging down.
#[derive(Debug, Clone, Copy)]
pub struct PendulumSwingUp {
    /// Torque of the action 1.0 (N·m), to turn actions into `u`.
    pub max_torque: f64,
}

/// Pendulum keep-down: the swing-up reward about the hanging position,
/// `−(wrap(θ − π)² + 0.1 θ̇² + 0.001 u²)`.
#[derive(Debug, Clone, Copy)]
pub struct PendulumKeepDown {
    /// Torque of the action 1.0 (N·m).
    pub max_torque: f64,
}

impl Default for PendulumSwingUp {
    fn default() -> Self {
        PendulumSwingUp { max_torque: 2.0 }
    }
}

impl Default for PendulumKeepDown {
    fn default() -> Self {
        PendulumKeepDown { max_torque: 2.0 }
    }
}

fn pendulum_cost(obs: &[f64], action: f64, max_torque: f64, target: f64) -> f64 {
    let (c, s, thd) = match obs {
        [c, s, thd] => (*c, *s, *thd),
        _ => return f64::NAN,
    };
    let err = wrap(s.atan2(c) - target);
    let u = max_torque * action.clamp(-1.0, 1.0);
    -(err * err + 0.1 * thd * thd + 0.001 * u * u)
}

fn pendulum_batch(
    task: &dyn Task,
    target: f64,
    max_torque: f64,
    observations: &[f64],
    actions: &[f64],
    out: &mut [f64],
) -> Result<()> {
    check_batch(task, observations, actions, out)?;
    for ((r, o), a) in out
        .iter_mut()
        .zip(observations.chunks_exact(3))
        .zip(actions)
    {
        *r = pendulum_cost(o, *a, max_torque, target);
    }
    Ok(())
}

impl Task for PendulumSwingUp {
    fn name(&self) -> &str {
        "swing-up"
    }
    fn observation_dim(&self) -> usize {
        3
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        pendulum_batch(self, 0.0, self.max_torque, observations, actions, out)
    }
}

impl Task for PendulumKeepDown {
    fn name(&self) -> &str {
        "keep-down"
    }
    fn observation_dim(&self) -> usize {
        3
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        pendulum_batch(self, PI, self.max_torque, observations, actions, out)
    }
}

/// Cart-pole balance (Gymnasium's reward): 1 while `|x| ≤ track_limit` and `|θ| ≤ 12°`,
/// else 0. Zero-shot episodes start upright.
#[derive(Debug, Clone, Copy)]
pub struct CartPoleBalance {
    /// Half the track's length (m).
    pub track_limit: f64,
    /// Largest pole angle still counted as balanced (rad).
    pub angle_limit: f64,
}

impl Default for CartPoleBalance {
    fn default() -> Self {
        CartPoleBalance {
            track_limit: 2.4,
            angle_limit: 12.0_f64.to_radians(),
        }
    }
}

impl Task for CartPoleBalance {
    fn name(&self) -> &str {
        "balance"
    }
    fn observation_dim(&self) -> usize {
        5
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        check_batch(self, observations, actions, out)?;
        for (r, o) in out.iter_mut().zip(observations.chunks_exact(5)) {
            let theta = o[3].atan2(o[2]);
            let alive = o[0].abs() <= self.track_limit && theta.abs() <= self.angle_limit;
            *r = if alive { 1.0 } else { 0.0 };
        }
        Ok(())
    }
}

/// Cart-pole swing-up (the PETS reward, for a pole of length `ℓ = 2L`):
/// `exp(−‖tip − (0, ℓ)‖² / ℓ²) − 0.01 ‖a‖²`, with the tip at `(x + ℓ sin θ, ℓ cos θ)` relative to
/// the track and `a` the action in `[−1, 1]`. PETS's own pole (ℓ = 0.6) gives its formula.
/// Zero-shot episodes start hanging.
#[derive(Debug, Clone, Copy)]
pub struct CartPoleSwingUp {
    /// Half the pole's length (m).
    pub half_length: f64,
}

impl Default for CartPoleSwingUp {
    fn default() -> Self {
        CartPoleSwingUp { half_length: 0.5 }
    }
}

impl Task for CartPoleSwingUp {
    fn name(&self) -> &str {
        "swing-up"
    }
    fn observation_dim(&self) -> usize {
        5
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        check_batch(self, observations, actions, out)?;
        let len = 2.0 * self.half_length;
        for ((r, o), a) in out
            .iter_mut()
            .zip(observations.chunks_exact(5))
            .zip(actions)
        {
            let (dx, dy) = (o[0] + len * o[3], len * o[2] - len);
            let a = a.clamp(-1.0, 1.0);
            *r = (-(dx * dx + dy * dy) / (len * len)).exp() - 0.01 * a * a;
        }
        Ok(())
    }
}

/// Arm reach: bring the fingertip to a fixed point,
/// `−‖(x, y) − target‖ − control_cost ‖a‖²` with `a` the action in `[−1, 1]²` (MuJoCo's
/// reacher reward, with a fixed target and a smaller control weight). Zero-shot episodes
/// start stretched along +x, 0.26 m from the default target.
#[derive(Debug, Clone, Copy)]
pub struct ArmReach {
    /// The point to reach (m), relative to the shoulder.
    pub target: [f64; 2],
    /// Weight of `‖a‖²`.
    pub control_cost: f64,
}

impl Default for ArmReach {
    fn default() -> Self {
        ArmReach {
            target: [0.0, 0.15],
            control_cost: 0.01,
        }
    }
}

impl Task for ArmReach {
    fn name(&self) -> &str {
        "reach"
    }
    fn observation_dim(&self) -> usize {
        8
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        check_batch(self, observations, actions, out)?;
        for ((r, o), a) in out
            .iter_mut()
            .zip(observations.chunks_exact(8))
            .zip(actions.chunks_exact(2))
        {
            let distance = (o[6] - self.target[0]).hypot(o[7] - self.target[1]);
            *r = -distance - self.control_cost * unit_squared(a);
        }
        Ok(())
    }
}

/// Arm hold: reach a joint pose and keep it,
/// `−(wrap(q1 − q1*)² + wrap(q2 − q2*)²) − speed_cost (q̇1² + q̇2²) − control_cost ‖a‖²`
/// (the pendulum's form, with `a` the action in `[−1, 1]²`). Zero-shot episodes start
/// stretched along +x.
#[derive(Debug, Clone, Copy)]
pub struct ArmHold {
    /// The pose `(q1*, q2*)` (rad).
    pub pose: [f64; 2],
    /// Weight of the squared joint speeds.
    pub speed_cost: f64,
    /// Weight of `‖a‖²`.
    pub control_cost: f64,
}

impl Default for ArmHold {
    fn default() -> Self {
        ArmHold {
            pose: [PI / 2.0, -PI / 2.0],
            speed_cost: 0.01,
            control_cost: 0.01,
        }
    }
}

impl Task for ArmHold {
    fn name(&self) -> &str {
        "hold"
    }
    fn observation_dim(&self) -> usize {
        8
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn reward_batch(&self, observations: &[f64], actions: &[f64], out: &mut [f64]) -> Result<()> {
        check_batch(self, observations, actions, out)?;
        for ((r, o), a) in out
            .iter_mut()
            .zip(observations.chunks_exact(8))
            .zip(actions.chunks_exact(2))
        {
            let e1 = wrap(o[1].atan2(o[0]) - self.pose[0]);
            let e2 = wrap(o[3].atan2(o[2]) - self.pose[1]);
            *r = -(e1 * e1 + e2 * e2)
                - self.speed_cost * (o[4] * o[4] + o[5] * o[5])
                - self.control_cost * unit_squared(a);
        }
        Ok(())
    }
}

/// `‖a‖²` of an action clipped to `[−1, 1]` per entry.
fn unit_squared(a: &[f64]) -> f64 {
    a.iter().map(|x| x.clamp(-1.0, 1.0).powi(2)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pendulum_rewards_peak_at_targets() {
        let up = PendulumSwingUp::default();
        let down = PendulumKeepDown::default();
        assert_eq!(up.reward(&[1.0, 0.0, 0.0], &[0.0]).unwrap(), 0.0);
        assert!((down.reward(&[-1.0, 0.0, 0.0], &[0.0]).unwrap()).abs() < 1e-12);
        let hanging = up.reward(&[-1.0, 0.0, 0.0], &[0.0]).unwrap();
        assert!((hanging + PI * PI).abs() < 1e-9);
        // Gymnasium's cost of full torque: 0.001 · 2² = 0.004.
        let r = up.reward(&[1.0, 0.0, 0.0], &[1.0]).unwrap();
        assert!((r + 0.004).abs() < 1e-12);
    }

    #[test]
    fn cartpole_rewards() {
        let bal = CartPoleBalance::default();
        assert_eq!(bal.reward(&[0.0, 0.0, 1.0, 0.0, 0.0], &[0.0]).unwrap(), 1.0);
        assert_eq!(bal.reward(&[2.5, 0.0, 1.0, 0.0, 0.0], &[0.0]).unwrap(), 0.0);
        let tilt = 0.3f64;
        assert_eq!(
            bal.reward(&[0.0, 0.0, tilt.cos(), tilt.sin(), 0.0], &[0.0])
                .unwrap(),
            0.0
        );
        let swing = CartPoleSwingUp::default();
        assert!((swing.reward(&[0.0, 0.0, 1.0, 0.0, 0.0], &[0.0]).unwrap() - 1.0).abs() < 1e-12);
        let hanging = swing.reward(&[0.0, 0.0, -1.0, 0.0, 0.0], &[0.0]).unwrap();
        assert!((hanging - (-4.0f64).exp()).abs() < 1e-12);
    }

    #[test]
    fn arm_rewards_peak_at_targets() {
        let reach = ArmReach::default();
        // Fingertip on the target, no action: 0; full action on both joints: −0.02.
        let on = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.15];
        assert_eq!(reach.reward(&on, &[0.0, 0.0]).unwrap(), 0.0);
        assert!((reach.reward(&on, &[1.0, -3.0]).unwrap() + 0.02).abs() < 1e-12);
        let stretched = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.21, 0.0];
        let r = reach.reward(&stretched, &[0.0, 0.0]).unwrap();
        assert!((r + 0.21f64.hypot(0.15)).abs() < 1e-12, "{r}");
        let hold = ArmHold::default();
        let pose = [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.11, 0.1];
        assert!(hold.reward(&pose, &[0.0, 0.0]).unwrap().abs() < 1e-12);
        // Stretched: both joints π/2 off; moving at 1 rad/s each costs 0.02 more.
        let r = hold.reward(&stretched, &[0.0, 0.0]).unwrap();
        assert!((r + PI * PI / 2.0).abs() < 1e-12, "{r}");
        let moving = [0.0, 1.0, 0.0, -1.0, 1.0, -1.0, 0.11, 0.1];
        assert!((hold.reward(&moving, &[0.0, 0.0]).unwrap() + 0.02).abs() < 1e-12);
        let mut out = [0.0; 2];
        assert!(reach.reward_batch(&on, &[0.0, 0.0], &mut out).is_err());
    }

    #[test]
    fn batch_shapes_are_checked() {
        let up = PendulumSwingUp::default();
        let mut out = [0.0; 2];
        assert!(
            up.reward_batch(&[1.0, 0.0, 0.0], &[0.0, 0.0], &mut out)
                .is_err()
        );
        assert!(
            up.reward_batch(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0], &[0.0], &mut out)
                .is_err()
        );
        up.reward_batch(&[1.0, 0.0, 0.0, -1.0, 0.0, 0.0], &[0.0, 0.0], &mut out)
            .unwrap();
        assert!(out[0] > out[1]);
    }
}
