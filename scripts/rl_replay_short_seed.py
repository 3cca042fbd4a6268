"""Why the default A-PPO's short seeds fail at ε = 0.5 (docs/results/rl.md): trains seed 0 (nominal
148.7) and replays it in three upright episodes of the built-in cart-pole with CartPole-v1's
limits, printing each episode's length and last observation (x, ẋ, cos θ, sin θ, θ̇).

    RAYON_NUM_THREADS=1 .venv/bin/python scripts/rl_replay_short_seed.py   # a few minutes
"""

import numpy as np

import rfx.envs
import rfx.rl

agent = rfx.rl.train("cartpole", "a-ppo", epsilon=0.5, seed=0, progress=False)
print("nominal", agent.nominal["mean"])
env = rfx.envs.CartPole(start="Upright", track="Terminate", angle_limit=np.radians(12.0))
for episode in range(3):
    obs, _ = env.reset(seed=100 + episode)
    for t in range(500):
        obs, _, terminated, _, _ = env.step(np.array([1.0 if agent(obs) == 1 else -1.0]))
        if terminated:
            break
    print("episode", episode, "steps", t + 1, "last observation", np.round(obs, 3))
