"""The scale of what each built-in system's model predicts, behind the cart-pole's criterion.

    python3 scripts/criterion_scale.py      # needs numpy (the test venv has it)

The pendulum's criterion is the reference implementation's plateau: raw max Σσ_ep ≤ 0.03 and
mean true error ≤ 0.005 on its reference set. Both are read here as fractions of the mean
Σ_j |Δs_j| over that set (what a model that always predicts "no change" gets wrong), and
the cart-pole's criterion takes the same fractions of its own reference set's mean. Both
systems are stepped with the reference's own equations (Gymnasium's Pendulum-v1 and
CartPole-v1, explicit Euler), which rfx's rapier systems are tested against, from
200 000 points drawn uniformly from the boxes of rfx's `reference` sets.
"""

import numpy as np

N = 200_000
rng = np.random.default_rng(0)


def pendulum():
    th = rng.uniform(-np.pi, np.pi, N)
    thd = rng.uniform(-1, 1, N)
    u = 2 * rng.uniform(-1, 1, N)
    nthd = np.clip(thd + (15 * np.sin(th) + 3 * u) * 0.05, -8, 8)
    nth = th + nthd * 0.05
    return (np.abs(np.cos(nth) - np.cos(th)) + np.abs(np.sin(nth) - np.sin(th))
            + np.abs(nthd - thd)).mean()


def cartpole():
    g, cart, pole, half, force, dt = 9.8, 1.0, 0.1, 0.5, 10.0, 0.02
    x, xd = rng.uniform(-1, 1, N), rng.uniform(-1, 1, N)
    th, thd = rng.uniform(-np.pi, np.pi, N), rng.uniform(-1, 1, N)
    f = force * rng.uniform(-1, 1, N)
    total, pml = cart + pole, pole * half
    temp = (f + pml * thd**2 * np.sin(th)) / total
    thacc = (g * np.sin(th) - np.cos(th) * temp) / (half * (4 / 3 - pole * np.cos(th)**2 / total))
    xacc = temp - pml * thacc * np.cos(th) / total
    nx, nxd, nth, nthd = x + dt * xd, xd + dt * xacc, th + dt * thd, thd + dt * thacc
    return (np.abs(nx - x) + np.abs(nxd - xd) + np.abs(np.cos(nth) - np.cos(th))
            + np.abs(np.sin(nth) - np.sin(th)) + np.abs(nthd - thd)).mean()


p, c = pendulum(), cartpole()
sigma, error = 0.03 / p, 0.005 / p
print(f"pendulum: mean Σ|Δs| {p:.4f}; 0.03 is {100 * sigma:.2f} % of it, 0.005 {100 * error:.2f} %")
print(f"cart-pole: mean Σ|Δs| {c:.4f}; the same fractions: max Σσ_ep ≤ {sigma * c:.4f}, "
      f"mean error ≤ {error * c:.4f}")
