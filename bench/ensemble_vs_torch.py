"""The rfx probabilistic ensemble against the same network in PyTorch (CPU), in one run.

    bash bench/setup.sh && bench/.venv/bin/python bench/ensemble_vs_torch.py

Network: 5 members of 4 -> 200 -> 200 -> 200 -> 12 (mean and log-variance of 6 outputs), swish
(SiLU), PETS soft-bounded log-variance, Gaussian NLL + 0.01 (sum max - sum min), AdamW
(lr 1e-3, weight decay 1e-4). Timed, as the median of the repeats after a warm-up:

* forward: the ensemble mean, epistemic std and aleatoric std of 10,000 rows;
* epoch: one pass of every member over 2,000 samples in batches of 64 (each member its own
  permutation), forward + backward + AdamW step.

PyTorch runs with ``torch.set_num_threads(THREADS)``; rfx with a rayon pool of the same size
(``RAYON_NUM_THREADS``). Two PyTorch layouts are timed: the members batched into one
``baddbmm`` per layer (the fast way, as in PETS/MBPO code) and one ``nn.Sequential`` per
member in a loop; ratios are against the faster of the two. rfx's numbers come from
``cargo run --release --example ensemble_timings``. Rounds alternate between rfx and the two
PyTorch layouts, so that load from other processes hits all of them alike; each number is the
median over the rounds of the per-round medians, with the smallest and largest round beside
it; the speed-ups are taken per round (rounds alternate) and given the same way.
"""

import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

import torch
from torch import nn

ROOT = Path(__file__).resolve().parents[1]
INPUTS, OUTPUTS, HIDDEN, MEMBERS = 4, 6, 200, 5
ROWS, SAMPLES, BATCH = 10_000, 2_000, 64


def data(rows: int) -> tuple[torch.Tensor, torch.Tensor]:
    i = torch.arange(rows * INPUTS, dtype=torch.float64)
    x = (torch.sin(i * 0.618) * 2.0).reshape(rows, INPUTS)
    y = torch.stack([torch.cos(x[:, j % INPUTS] * (j + 1)) for j in range(OUTPUTS)], dim=1)
    return x.float(), y.float()


def soft_bound(raw, max_lv, min_lv):
    lv = max_lv - nn.functional.softplus(max_lv - raw)
    return min_lv + nn.functional.softplus(lv - min_lv)


def nll(mean, logvar, y):
    return (0.5 * ((mean - y) ** 2 * torch.exp(-logvar) + logvar)).sum(-1).mean()


class BatchedEnsemble(nn.Module):
    """All members in one tensor per layer: (members, in, out)."""

    def __init__(self):
        super().__init__()
        sizes = [INPUTS, HIDDEN, HIDDEN, HIDDEN, 2 * OUTPUTS]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for i, o in zip(sizes[:-1], sizes[1:]):
            bound = (6.0 / i) ** 0.5
            self.weights.append(nn.Parameter(torch.empty(MEMBERS, i, o).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.zeros(MEMBERS, 1, o)))
        self.max_lv = nn.Parameter(torch.full((MEMBERS, 1, OUTPUTS), 0.5))
        self.min_lv = nn.Parameter(torch.full((MEMBERS, 1, OUTPUTS), -10.0))

    def forward(self, x):  # x: (members, rows, inputs)
        last = len(self.weights) - 1
        for l, (w, b) in enumerate(zip(self.weights, self.biases)):
            x = torch.baddbmm(b, x, w)
            if l < last:
                x = nn.functional.silu(x)
        mean, raw = x[..., :OUTPUTS], x[..., OUTPUTS:]
        return mean, soft_bound(raw, self.max_lv, self.min_lv)


class Member(nn.Module):
    def __init__(self):
        super().__init__()
        self.body = nn.Sequential(
            nn.Linear(INPUTS, HIDDEN), nn.SiLU(),
            nn.Linear(HIDDEN, HIDDEN), nn.SiLU(),
            nn.Linear(HIDDEN, HIDDEN), nn.SiLU(),
            nn.Linear(HIDDEN, 2 * OUTPUTS),
        )
        self.max_lv = nn.Parameter(torch.full((OUTPUTS,), 0.5))
        self.min_lv = nn.Parameter(torch.full((OUTPUTS,), -10.0))

    def forward(self, x):
        out = self.body(x)
        return out[:, :OUTPUTS], soft_bound(out[:, OUTPUTS:], self.max_lv, self.min_lv)


def summarise(means, logvars):
    """Ensemble mean, epistemic std, aleatoric std from (members, rows, dim)."""
    mu = means.mean(0)
    return mu, means.std(0, unbiased=False), torch.exp(logvars).mean(0).sqrt()


def median_seconds(repeats: int, f) -> float:
    f()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def time_batched(repeats: int) -> tuple[float, float]:
    model = BatchedEnsemble()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-4)
    x, y = data(SAMPLES)
    query, _ = data(ROWS)

    def epoch():
        order = torch.stack([torch.randperm(SAMPLES) for _ in range(MEMBERS)])
        for start in range(0, SAMPLES, BATCH):
            idx = order[:, start:start + BATCH]
            mean, logvar = model(x[idx])
            loss = nll(mean, logvar, y[idx]) * MEMBERS
            loss = loss + 0.01 * (model.max_lv.sum() - model.min_lv.sum())
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()

    def forward():
        with torch.no_grad():
            summarise(*model(query.expand(MEMBERS, ROWS, INPUTS)))

    return median_seconds(repeats, forward), median_seconds(repeats, epoch)


def time_looped(repeats: int) -> tuple[float, float]:
    members = [Member() for _ in range(MEMBERS)]
    opts = [torch.optim.AdamW(m.parameters(), lr=1e-3, weight_decay=1e-4) for m in members]
    x, y = data(SAMPLES)
    query, _ = data(ROWS)

    def epoch():
        for m, opt in zip(members, opts):
            order = torch.randperm(SAMPLES)
            for start in range(0, SAMPLES, BATCH):
                idx = order[start:start + BATCH]
                mean, logvar = m(x[idx])
                loss = nll(mean, logvar, y[idx]) + 0.01 * (m.max_lv.sum() - m.min_lv.sum())
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()

    def forward():
        with torch.no_grad():
            outs = [m(query) for m in members]
            summarise(torch.stack([o[0] for o in outs]), torch.stack([o[1] for o in outs]))

    return median_seconds(repeats, forward), median_seconds(repeats, epoch)


def rfx_timings(repeats: int, threads: int) -> dict:
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--example", "ensemble_timings", "--",
         str(repeats)],
        cwd=ROOT, env=env, check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    subprocess.run(["cargo", "build", "--release", "--quiet", "--example", "ensemble_timings"],
                   cwd=ROOT, check=True)
    runs = {"rfx": [], "batched": [], "looped": []}
    for _ in range(args.rounds):
        runs["rfx"].append(rfx_timings(args.repeats, args.threads))
        runs["batched"].append(time_batched(args.repeats))
        runs["looped"].append(time_looped(args.repeats))
    rfx = {key: statistics.median(r[key] for r in runs["rfx"])
           for key, value in runs["rfx"][0].items() if isinstance(value, float)}
    rfx["threads"] = runs["rfx"][0]["threads"]
    per_round = {
        "rfx": [(r["forward_s"], r["epoch_s"]) for r in runs["rfx"]],
        "batched": runs["batched"],
        "looped": runs["looped"],
    }
    flops = rfx["forward_gflops"] * rfx["forward_s"]
    print(f"torch {torch.__version__}, {args.threads} threads, "
          f"median [min, max] of {args.rounds} alternating rounds x {args.repeats} repeats")
    print(f"network {MEMBERS} x {INPUTS}->{HIDDEN}->{HIDDEN}->{HIDDEN}->{2 * OUTPUTS}; "
          f"forward {ROWS} rows ({flops:.2f} GFLOP), epoch {SAMPLES} samples batch {BATCH}")
    print(f"{'':26}{'forward (ms)':>26}{'GFLOP/s':>9}{'epoch (ms)':>26}")
    names = {"rfx": "rfx", "batched": "torch batched (baddbmm)", "looped": "torch per-member loop"}
    for key, name in names.items():
        fwd = [r[0] for r in per_round[key]]
        ep = [r[1] for r in per_round[key]]
        print(f"{name:26}{spread_ms(fwd):>26}{flops / statistics.median(fwd):9.1f}"
              f"{spread_ms(ep):>26}")
    # Speed-ups per round, against the faster torch layout of that round (rounds alternate,
    # so each ratio compares runs made seconds apart).
    fwd_up = [min(b[0], l[0]) / r[0]
              for r, b, l in zip(per_round["rfx"], runs["batched"], runs["looped"])]
    ep_up = [min(b[1], l[1]) / r[1]
             for r, b, l in zip(per_round["rfx"], runs["batched"], runs["looped"])]
    print(f"{'speed-up of rfx':26}{spread_x(fwd_up):>26}{'':9}{spread_x(ep_up):>26}"
          "   (per round, against the faster torch layout)")
    print(f"faer f32 GEMM 256x200x200: {rfx['gemm_seq_gflops']:.1f} GFLOP/s on one thread, "
          f"{rfx['gemm_parallel_gflops']:.1f} on {rfx['threads']}; the rfx forward reaches "
          f"{100 * rfx['forward_fraction_of_gemm_peak']:.0f}% of the latter")


def spread_ms(seconds: list[float]) -> str:
    """`median [min, max]` in milliseconds."""
    return (f"{statistics.median(seconds) * 1e3:.1f} "
            f"[{min(seconds) * 1e3:.1f}, {max(seconds) * 1e3:.1f}]")


def spread_x(ratios: list[float]) -> str:
    """`median× [min, max]`."""
    return f"{statistics.median(ratios):.2f}x [{min(ratios):.2f}, {max(ratios):.2f}]"

if __name__ == "__main__":
    main()
