"""One exploration MPC step in rfx against the same iCEM step in NumPy and PyTorch (CPU).

    bash bench/setup.sh && bench/.venv/bin/python bench/mpc_step_vs_torch.py

The step: OpAX on a pendulum-sized ensemble (3 observations + 1 action in, 3 outputs; each
member outputs mean and soft-bounded log-variance), candidates of H steps of (action, eta),
eta in [-1, 1]^3, rolled out through the hallucinated mean `s + mu + beta * sigma_ep * eta`,
scored by the information gain `sum_t sum_j 0.5 log(1 + sigma_ep^2 / max(sigma_al, 1e-3)^2)`,
refitting a Gaussian on the elites each iteration. All members see every candidate: one
batched forward per time step. The NumPy and PyTorch versions are written the way one would
write them in those tools (stacked member weights, one batched matmul per layer, float32) and
do the same work as rfx's `Mpc::act` with `population_decay = 1`: the same population,
horizon, iterations and network. They draw white rather than colored noise, which costs
less, not more.

Two settings are timed:

* `torch-goal`: 500 candidates, 50 elites, 5 iterations, horizon 20, 5 x 4->200->200->200->6
  (the settings of the PyTorch speed goal in BENCHMARKS.md);
* `reference`: 500 candidates, 50 elites, 10 iterations, horizon 20, 10 particles with
  aleatoric sampling, 7 x 4->256->256->6 (the reference implementation's pendulum settings).

Rounds alternate between the tools so that load from other processes hits all of them alike;
each number is the median over rounds of per-round medians, with the smallest and largest
round; speed-ups are per round (rounds alternate) and given the same way. rfx runs as
`cargo run --release --example mpc_step` with `RAYON_NUM_THREADS=THREADS`; PyTorch with
`torch.set_num_threads(THREADS)`; NumPy with its BLAS limited to THREADS threads.
"""

import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OBS, ACT = 3, 1
SETTINGS = {
    "torch-goal": dict(population=500, elites=50, iterations=5, horizon=20, particles=1,
                       members=5, hidden=[200, 200, 200]),
    "reference": dict(population=500, elites=50, iterations=10, horizon=20, particles=10,
                      members=7, hidden=[256, 256]),
}
FLOOR, BETA = 1e-3, 1.0


def weights(xp, members, hidden, rng):
    sizes = [OBS + ACT, *hidden, 2 * OBS]
    ws, bs = [], []
    for i, o in zip(sizes[:-1], sizes[1:]):
        bound = (6.0 / i) ** 0.5
        ws.append(xp(rng.uniform(-bound, bound, (members, i, o)).astype("float32")))
        bs.append(xp(rng.uniform(-0.1, 0.1, (members, 1, o)).astype("float32")))
    return ws, bs


def numpy_step(s, rng, ws, bs):
    import numpy as np

    pop, elites, iters, horizon, particles = (s[k] for k in
                                              ("population", "elites", "iterations", "horizon",
                                               "particles"))
    dim = ACT + OBS
    mean = np.zeros((horizon, dim), np.float32)
    std = np.full((horizon, dim), 0.5, np.float32)
    start = np.array([-1.0, 0.0, 0.0], np.float32)
    best, best_value = None, -np.inf
    members = ws[0].shape[0]
    for _ in range(iters):
        cand = np.clip(mean + std * rng.standard_normal((pop, horizon, dim), dtype=np.float32),
                       -1.0, 1.0)
        rows = pop * particles
        rep = np.repeat(cand, particles, axis=0)
        state = np.broadcast_to(start, (rows, OBS)).copy()
        score = np.zeros(rows, np.float32)
        for t in range(horizon):
            x = np.concatenate([state, rep[:, t, :ACT]], axis=1)
            h = np.broadcast_to(x, (members, rows, OBS + ACT))
            for layer, (w, b) in enumerate(zip(ws, bs)):
                h = h @ w + b
                if layer < len(ws) - 1:
                    h = h / (1.0 + np.exp(-h))
            mu_k, raw = h[..., :OBS], h[..., OBS:]
            logvar = 0.5 - np.logaddexp(0.0, 0.5 - raw)
            logvar = -10.0 + np.logaddexp(0.0, logvar + 10.0)
            mu = mu_k.mean(0)
            ep = mu_k.std(0)
            al = np.sqrt(np.exp(logvar).mean(0))
            score += 0.5 * np.log1p(ep ** 2 / np.maximum(al, FLOOR) ** 2).sum(1)
            state = state + mu + BETA * ep * rep[:, t, ACT:]
            if particles > 1:
                state = state + al * rng.standard_normal(state.shape, dtype=np.float32)
        value = score.reshape(pop, particles).mean(1)
        order = np.argsort(-value)[:elites]
        if value[order[0]] > best_value:
            best_value, best = value[order[0]], cand[order[0]]
        mean, std = cand[order].mean(0), cand[order].std(0)
    return best


def torch_step(s, gen, ws, bs):
    import torch

    pop, elites, iters, horizon, particles = (s[k] for k in
                                              ("population", "elites", "iterations", "horizon",
                                               "particles"))
    dim = ACT + OBS
    f = torch.nn.functional
    with torch.no_grad():
        mean = torch.zeros(horizon, dim)
        std = torch.full((horizon, dim), 0.5)
        start = torch.tensor([-1.0, 0.0, 0.0])
        best, best_value = None, -float("inf")
        members = ws[0].shape[0]
        for _ in range(iters):
            cand = (mean + std * torch.randn(pop, horizon, dim, generator=gen)).clamp(-1, 1)
            rows = pop * particles
            rep = cand.repeat_interleave(particles, dim=0)
            state = start.expand(rows, OBS).clone()
            score = torch.zeros(rows)
            for t in range(horizon):
                x = torch.cat([state, rep[:, t, :ACT]], dim=1).expand(members, rows, OBS + ACT)
                h = x
                for layer, (w, b) in enumerate(zip(ws, bs)):
                    h = torch.baddbmm(b, h, w)
                    if layer < len(ws) - 1:
                        h = f.silu(h)
                mu_k, raw = h[..., :OBS], h[..., OBS:]
                logvar = 0.5 - f.softplus(0.5 - raw)
                logvar = -10.0 + f.softplus(logvar + 10.0)
                mu = mu_k.mean(0)
                ep = mu_k.std(0, correction=0)
                al = logvar.exp().mean(0).sqrt()
                score += 0.5 * torch.log1p(ep ** 2 / al.clamp(min=FLOOR) ** 2).sum(1)
                state = state + mu + BETA * ep * rep[:, t, ACT:]
                if particles > 1:
                    state = state + al * torch.randn(state.shape, generator=gen)
            value = score.reshape(pop, particles).mean(1)
            order = torch.argsort(value, descending=True)[:elites]
            if value[order[0]] > best_value:
                best_value, best = value[order[0]].item(), cand[order[0]]
            mean, std = cand[order].mean(0), cand[order].std(0, correction=0)
        return best


def median_time(fn, repeats):
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def rfx_step(s, threads, repeats):
    args = ["cargo", "run", "--quiet", "--release", "--example", "mpc_step", "--",
            "--population", str(s["population"]), "--elites", str(s["elites"]),
            "--iterations", str(s["iterations"]), "--horizon", str(s["horizon"]),
            "--particles", str(s["particles"]), "--members", str(s["members"]),
            "--hidden", ",".join(map(str, s["hidden"])), "--decay", "1",
            "--repeats", str(repeats)]
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run(args, cwd=ROOT, env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])["step_s"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--settings", default="torch-goal,reference")
    a = p.parse_args()
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(a.threads)
    import numpy as np
    import torch

    torch.set_num_threads(a.threads)
    subprocess.run(["cargo", "build", "--quiet", "--release", "--example", "mpc_step"],
                   cwd=ROOT, check=True)
    print(f"threads {a.threads}, torch {torch.__version__}, numpy {np.__version__}")
    for name in a.settings.split(","):
        s = SETTINGS[name]
        rng = np.random.default_rng(0)
        nw, nb = weights(np.asarray, s["members"], s["hidden"], rng)
        tw = [torch.from_numpy(w) for w in nw]
        tb = [torch.from_numpy(b) for b in nb]
        gen = torch.Generator().manual_seed(0)
        rounds = {"rfx": [], "numpy": [], "torch": []}
        for _ in range(a.rounds):
            rounds["rfx"].append(rfx_step(s, a.threads, a.repeats))
            rounds["numpy"].append(median_time(lambda: numpy_step(s, rng, nw, nb), a.repeats))
            rounds["torch"].append(median_time(lambda: torch_step(s, gen, tw, tb), a.repeats))
        print(f"{name}: {json.dumps(s)}")
        print_rounds(rounds)


def print_rounds(rounds):
    """Per tool (`rounds[tool]`: one time per round, rfx's first), the median [min, max] time
    and rfx's speed-up, taken per round."""
    print(f"  median [min, max] over {len(rounds['rfx'])} alternating rounds; "
          f"speed-ups per round")
    for k, v in rounds.items():
        up = [t / r for t, r in zip(v, rounds["rfx"])]
        print(f"  {k:6s} {statistics.median(v) * 1e3:9.1f} ms [{min(v) * 1e3:.1f}, "
              f"{max(v) * 1e3:.1f}] per MPC step  (rfx speed-up "
              f"{statistics.median(up):.2f}x [{min(up):.2f}, {max(up):.2f}])")


if __name__ == "__main__":
    main()
