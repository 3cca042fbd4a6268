"""rfx's PPO and DQN against Stable-Baselines3 on CartPole-v1, in one run.

    bash bench/setup.sh                            # bench/.venv (SB3, PyTorch)
    VIRTUAL_ENV=$PWD/.venv PATH=$PWD/.venv/bin:$PATH \
        .venv/bin/maturin develop --release --locked -m crates/py/Cargo.toml   # rfx, release
    bench/.venv/bin/python bench/rl_vs_sb3.py --rounds 3

Three sides train for the same number of environment steps (100 000 by default) and then
play 20 deterministic episodes: rfx on its own CartPole-v1 (`cartpole`: the rapier cart-pole
with two actions, stepped in Rust), rfx on Gymnasium's CartPole-v1 through `rfx.rl` (the
environment SB3 steps, one Python call per step), and SB3. Each side is timed by wall clock: PyTorch with
``torch.set_num_threads(THREADS)``, rfx with ``RAYON_NUM_THREADS=THREADS``. Per run the script
reports:
- the training time and throughput (steps/s);
- the steps and wall time at which training first "solved" the task: the mean return of
  the episodes finished in the last window reached 475 (SB3: its last 20 episodes, rfx: the
  episodes of the last PPO iteration or DQN report);
- the final deterministic return.

Settings:
- SB3 PPO uses its defaults (n_steps 2048, batch 64, 10 epochs, 64×64 tanh) on one
  environment.
- rfx PPO uses the same numbers, but on 8 worlds of 256 steps (a 2048-step rollout too).
- DQN uses rfx's defaults on both sides (`rfx rl train --algorithm dqn --print-config`: the
  source document's table, 64×64 ReLU, minibatch 32, buffer 100 000, learning rate 2.5·10⁻⁴,
  γ 0.98, soft target updates τ 0.01 every step, one gradient step per environment step after
  1 000, ε from 1 to 0.05 over 10 %, Huber loss, gradient norm clipped at 10). SB3's `DQN` is
  vanilla DQN (its target takes the max of the target network), so rfx runs `dqn`, not
  `ddqn`.

The rounds alternate between the two, so that load from other processes hits both alike.
Medians over the rounds are reported, with the spread (min–max).
"""

import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOLVED = 475.0

RFX_SNIPPET = r"""
import json, sys, time
import rfx.rl
algorithm, steps, seed, env = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
t0 = time.perf_counter()
agent = rfx.rl.train(env, algorithm, steps=steps, seed=seed, progress=False,
                     config={"evaluation": {"std_episodes": 5}})
seconds = time.perf_counter() - t0
solved = None
for h in agent.history:
    if h["mean_return"] is not None and h["mean_return"] >= 475.0:
        solved = h["steps"]
        break
print(json.dumps({"seconds": seconds, "solved_steps": solved,
                  "final": float(agent.evaluate(episodes=20).mean())}))
"""


def rfx_run(algorithm: str, steps: int, seed: int, threads: int, world: str) -> dict:
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run(
        [str(ROOT / ".venv/bin/python"), "-c", RFX_SNIPPET, algorithm, str(steps), str(seed),
         world],
        check=True, capture_output=True, text=True, env=env,
    )
    r = json.loads(out.stdout.strip().splitlines()[-1])
    # The time to solve is read off the steps: training runs at a constant rate.
    r["solved_seconds"] = (r["solved_steps"] / steps * r["seconds"]
                           if r["solved_steps"] is not None else None)
    return r


def sb3_run(algorithm: str, steps: int, seed: int, threads: int) -> dict:
    import gymnasium as gym
    import numpy as np
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor

    torch.set_num_threads(threads)

    class Solved(BaseCallback):
        def __init__(self):
            super().__init__()
            self.returns, self.at, self.t0, self.seconds = [], None, time.perf_counter(), None

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self.returns.append(info["episode"]["r"])
                    if (self.at is None and len(self.returns) >= 20
                            and np.mean(self.returns[-20:]) >= SOLVED):
                        self.at = self.num_timesteps
                        self.seconds = time.perf_counter() - self.t0
            return True

    env = Monitor(gym.make("CartPole-v1"))
    if algorithm == "ppo":
        model = PPO("MlpPolicy", env, seed=seed, device="cpu", verbose=0)
    else:
        model = DQN("MlpPolicy", env, seed=seed, device="cpu", verbose=0,
                    learning_rate=2.5e-4, batch_size=32, buffer_size=100_000,
                    learning_starts=1000, gamma=0.98, tau=0.01, target_update_interval=1,
                    train_freq=1, gradient_steps=1, exploration_fraction=0.1,
                    exploration_initial_eps=1.0, exploration_final_eps=0.05,
                    max_grad_norm=10.0, policy_kwargs={"net_arch": [64, 64]})
    callback = Solved()
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=callback)
    seconds = time.perf_counter() - t0
    returns = []
    test = gym.make("CartPole-v1")
    for episode in range(20):
        obs, _ = test.reset(seed=10_000 + episode)
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, _ = test.step(action)
            total += r
            done = terminated or truncated
        returns.append(total)
    return {"seconds": seconds, "solved_steps": callback.at, "solved_seconds": callback.seconds,
            "final": float(np.mean(returns))}


def spread(values: list) -> str:
    v = [x for x in values if x is not None]
    if not v:
        return "not solved"
    return f"{statistics.median(v):.1f} ({min(v):.1f}–{max(v):.1f}, {len(v)}/{len(values)})"


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--algorithms", default="ppo,dqn")
    args = p.parse_args()
    for algorithm in args.algorithms.split(","):
        runs = {"rfx": [], "rfx-gym": [], "sb3": []}
        for seed in range(args.rounds):
            runs["rfx"].append(rfx_run(algorithm, args.steps, seed, args.threads, "cartpole"))
            runs["rfx-gym"].append(
                rfx_run(algorithm, args.steps, seed, args.threads, "CartPole-v1"))
            runs["sb3"].append(sb3_run(algorithm, args.steps, seed, args.threads))
            print(algorithm, seed, json.dumps({k: v[-1] for k, v in runs.items()}), flush=True)
        print(f"\n{algorithm}, {args.steps} steps, {args.threads} threads, {args.rounds} seeds")
        for side, rs in runs.items():
            print(f"  {side}: train {spread([r['seconds'] for r in rs])} s, "
                  f"{spread([args.steps / r['seconds'] for r in rs])} steps/s, "
                  f"solved at {spread([r['solved_steps'] for r in rs])} steps / "
                  f"{spread([r['solved_seconds'] for r in rs])} s, "
                  f"final return {spread([r['final'] for r in rs])}")
        for side in ("rfx", "rfx-gym"):
            ratio = [s["seconds"] / r["seconds"] for r, s in zip(runs[side], runs["sb3"])]
            print(f"  training time, SB3 / {side}: {spread(ratio)}")


if __name__ == "__main__":
    main()
