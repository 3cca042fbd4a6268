"""One exploration MPC step in JAX (jit + vmap) against rfx's, on this machine, in one run.

    bash bench/setup.sh && bench/.venv/bin/python bench/mpc_step_jax.py

The reference implementation of OpAX is written in JAX; this is the same step written the way
one writes it there: the ensemble's members stacked and mapped with `vmap`, the horizon a
`lax.scan`, the whole step (every iCEM iteration) one `jit`-compiled function.

**The check.** `cargo run --release --example mpc_step -- --dump DIR` writes rfx's fitted
ensemble (its serde JSON: the members' flat f32 parameters, the learned log-variance bounds,
the input and target standardisers) and 64 seeded candidate sequences of (action, η) with the
scores rfx's planner gives them (`Mpc::evaluate`, the rollout `Mpc::act` runs). This script
loads the same weights, rolls the same candidates out through the hallucinated mean
`s + μ + β σ_ep η` with the information-gain reward `Σ_j ½ log(1 + σ_ep² / max(σ_al, 10⁻³)²)`,
and prints the largest relative difference of the scores. rfx's networks run in f32 and its
rollout state in f64; JAX runs both in f32 (its default), so agreement to about 10⁻⁵ relative
is what float tolerance means here. The script fails if it is above 10⁻³.

**The timing.** The step is iCEM as rfx's `Mpc::act` runs it in `mpc_step`: colored noise
(exponent 2, the same spectrum formula), clipping to the box, elites, 30 % of them carried into
the next iteration and (shifted) into the next step, momentum 0.1 on the mean and std, the
mean injected in the last iteration, the same population in every iteration (rfx's decay set
to 1), 1 particle, or 10 with aleatoric sampling for the reference's settings. JAX evaluates
every candidate of every iteration; rfx skips the carried elites' second evaluation (their
scores are repeatable), 2.4 % of the candidates at 500 x 5 (its `candidates_evaluated`
is printed). Rounds alternate between the tools; each is the median of `--repeats` steps
after a compiled warm-up step. The settings are `mpc_step_vs_torch.py`'s:

* `torch-goal`: 500 candidates, 50 elites, 5 iterations, horizon 20, 5 x 4->200->200->200->6;
* `reference`: 500 candidates, 50 elites, 10 iterations, horizon 20, 10 particles with
  aleatoric sampling, 7 x 4->256->256->6 (the reference implementation's pendulum settings).
"""

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from mpc_step_vs_torch import ACT, OBS, SETTINGS, print_rounds

ROOT = Path(__file__).resolve().parents[1]
KEEP, MOMENTUM, NOISE_EXPONENT, INIT_STD = 0.3, 0.1, 2.0, 0.5


def mpc_step_args(s, repeats, dump=None):
    args = [str(ROOT / "target/release/examples/mpc_step"),
            "--population", str(s["population"]), "--elites", str(s["elites"]),
            "--iterations", str(s["iterations"]), "--horizon", str(s["horizon"]),
            "--particles", str(s["particles"]), "--members", str(s["members"]),
            "--hidden", ",".join(map(str, s["hidden"])), "--decay", "1",
            "--repeats", str(repeats)]
    if dump:
        args += ["--dump", str(dump)]
    return args


def rfx_step(s, threads, repeats, dump=None):
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    out = subprocess.run(mpc_step_args(s, repeats, dump), cwd=ROOT, env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def load_model(path, jnp):
    """rfx's serde JSON of a fitted ensemble as stacked JAX arrays."""
    m = json.loads(Path(path).read_text())
    nets = [member["net"] for member in m["members"]]
    layers = nets[0]["layers"]
    ws, bs = [], []
    for layer in layers:
        i, o, w0, b0 = layer["inputs"], layer["outputs"], layer["weights"], layer["biases"]
        ws.append(jnp.stack([jnp.asarray(n["params"][w0:b0], jnp.float32).reshape(i, o)
                             for n in nets]))
        bs.append(jnp.stack([jnp.asarray(n["params"][b0:b0 + o], jnp.float32) for n in nets]))
    d = nets[0]["output_dim"]
    b = nets[0]["bounds"]
    if nets[0]["head"] != "SoftBoundedLogVar" or b is None:
        raise SystemExit(f"expected the soft-bounded head, got {nets[0]['head']}")
    hi = jnp.stack([jnp.asarray(n["params"][b:b + d], jnp.float32) for n in nets])
    lo = jnp.stack([jnp.asarray(n["params"][b + d:b + 2 * d], jnp.float32) for n in nets])
    f = m["fitted"]
    norm = {k: (jnp.asarray(f[k]["mean"], jnp.float32), jnp.asarray(f[k]["scale"], jnp.float32))
            for k in ("inputs", "targets")}
    return dict(ws=ws, bs=bs, hi=hi, lo=lo, norm=norm)


def random_model(s, seed, jnp, np):
    """Weights of the right shapes for timing (the time does not depend on their values)."""
    rng = np.random.default_rng(seed)
    sizes = [OBS + ACT, *s["hidden"], 2 * OBS]
    k = s["members"]
    ws = [jnp.asarray(rng.uniform(-(6 / i) ** 0.5, (6 / i) ** 0.5, (k, i, o)), jnp.float32)
          for i, o in zip(sizes[:-1], sizes[1:])]
    bs = [jnp.zeros((k, o), jnp.float32) for o in sizes[1:]]
    ones = lambda n: (jnp.zeros(n, jnp.float32), jnp.ones(n, jnp.float32))
    return dict(ws=ws, bs=bs, hi=jnp.full((k, OBS), 0.5, jnp.float32),
                lo=jnp.full((k, OBS), -10.0, jnp.float32),
                norm={"inputs": ones(OBS + ACT), "targets": ones(OBS)})


def build(jax, jnp):
    """The ensemble prediction and the rollout objective as JAX functions."""

    def member(ws, bs, hi, lo, x):
        h = x
        for layer, (w, b) in enumerate(zip(ws, bs)):
            h = h @ w + b
            if layer < len(ws) - 1:
                h = jax.nn.silu(h)
        mu, raw = h[:, :OBS], h[:, OBS:]
        upper = hi - jax.nn.softplus(hi - raw)
        return mu, lo + jax.nn.softplus(upper - lo)

    def predict(model, x):
        (mx, sx), (my, sy) = model["norm"]["inputs"], model["norm"]["targets"]
        mu_k, lv_k = jax.vmap(member, in_axes=(0, 0, 0, 0, None))(
            model["ws"], model["bs"], model["hi"], model["lo"], (x - mx) / sx)
        mu = mu_k.mean(0)
        ep = jnp.sqrt(((mu_k - mu) ** 2).mean(0)) * sy
        al = jnp.sqrt(jnp.exp(lv_k).mean(0)) * sy
        return mu * sy + my, ep, al

    def objective(model, start, cands, key, particles, beta, floor):
        """Mean score over particles of each candidate (`n × H × (ACT + OBS)`)."""
        n = cands.shape[0]
        rep = jnp.repeat(cands, particles, axis=0)
        state0 = jnp.broadcast_to(start, (n * particles, OBS))

        def step(carry, t):
            state, key = carry
            c = rep[:, t]
            mean, ep, al = predict(model, jnp.concatenate([state, c[:, :ACT]], axis=1))
            gain = 0.5 * jnp.log1p(ep ** 2 / jnp.maximum(al, floor) ** 2).sum(1)
            state = state + mean + beta * ep * c[:, ACT:]
            if particles > 1:
                key, sub = jax.random.split(key)
                state = state + al * jax.random.normal(sub, state.shape)
            return (state, key), gain

        _, gains = jax.lax.scan(step, (state0, key), jnp.arange(cands.shape[1]))
        return gains.sum(0).reshape(n, particles).mean(1)

    return predict, objective


def colored_noise_basis(h, jnp, np):
    """rfx's colored-noise construction: unit-variance sums of cos/sin with power-law weights."""
    kmax = h // 2
    freqs = np.arange(kmax + 1)
    amp = np.where(freqs == 0, 1.0, np.maximum(freqs, 1) ** (-NOISE_EXPONENT / 2))
    edge = (freqs == 0) | ((h % 2 == 0) & (freqs == kmax))
    w = np.where(edge, 1.0, np.sqrt(2.0))
    t = np.arange(h)
    cos = np.cos(2 * np.pi * np.outer(freqs, t) / h) * (amp * w)[:, None]
    sin = np.sin(2 * np.pi * np.outer(freqs, t) / h) * (amp * w)[:, None]
    norm = np.sqrt((cos ** 2).sum(0).mean() + (sin ** 2).sum(0).mean())
    return jnp.asarray(cos / norm, jnp.float32), jnp.asarray(sin / norm, jnp.float32), edge


def make_step(s, jax, jnp, np, objective):
    pop, elites, iters, h, particles = (s[k] for k in
                                        ("population", "elites", "iterations", "horizon",
                                         "particles"))
    dim = ACT + OBS
    keep = round(elites * KEEP)
    cos, sin, edge = colored_noise_basis(h, jnp, np)
    edge = jnp.asarray(edge)
    start = jnp.asarray([-1.0, 0.0, 0.0], jnp.float32)

    def sample(key, n):
        ka, kb = jax.random.split(key)
        a = jax.random.normal(ka, (n, cos.shape[0], dim))
        b = jnp.where(edge[None, :, None], 0.0, jax.random.normal(kb, (n, cos.shape[0], dim)))
        return jnp.einsum("nkd,kt->ntd", a, cos) - jnp.einsum("nkd,kt->ntd", b, sin)

    @jax.jit
    def step(model, mean, carried, key):
        std = jnp.full((h, dim), INIT_STD, jnp.float32)
        best, best_value = mean, -jnp.inf
        for it in range(iters):
            inject = it + 1 == iters
            sampled = pop - keep - int(inject)
            key, k_noise, k_obj = jax.random.split(key, 3)
            cands = jnp.clip(mean + std * sample(k_noise, sampled), -1.0, 1.0)
            parts = [cands, carried] + ([mean[None]] if inject else [])
            cands = jnp.concatenate(parts, axis=0)
            value = objective(model, start, cands, k_obj, particles, 1.0, 1e-3)
            order = jnp.argsort(-value)
            top = cands[order[:elites]]
            better = value[order[0]] > best_value
            best = jnp.where(better, cands[order[0]], best)
            best_value = jnp.where(better, value[order[0]], best_value)
            mean = MOMENTUM * mean + (1 - MOMENTUM) * top.mean(0)
            std = MOMENTUM * std + (1 - MOMENTUM) * top.std(0)
            carried = top[:keep]
        shift = lambda x: jnp.concatenate([x[..., 1:, :], x[..., -1:, :]], axis=-2)
        return best, best_value, shift(mean), shift(carried)

    def init():
        return (jnp.zeros((h, dim), jnp.float32),
                jnp.zeros((keep, h, dim), jnp.float32))

    return step, init


def check(jax, jnp, predict_objective, threads):
    s = dict(SETTINGS["torch-goal"], population=64, elites=8, iterations=1)
    with tempfile.TemporaryDirectory() as d:
        rfx_step(s, threads, 1, dump=d)
        model = load_model(Path(d) / "model.json", jnp)
        c = json.loads((Path(d) / "check.json").read_text())
    if c["strategy"] != "opax" or c["step"] != ACT + OBS:
        raise SystemExit(f"unexpected dump: {c['strategy']} step {c['step']}")
    cands = jnp.asarray(c["candidates"], jnp.float32).reshape(-1, c["horizon"], c["step"])
    start = jnp.asarray(c["observation"], jnp.float32)
    mine = predict_objective(model, start, cands, jax.random.PRNGKey(0), 1, c["beta"],
                             c["noise_floor"])
    want = jnp.asarray(c["scores"])
    rel = float(jnp.max(jnp.abs(mine - want) / jnp.abs(want)))
    print(f"objective check: {cands.shape[0]} candidates x horizon {c['horizon']}, "
          f"5 x 4->200->200->200->6 from rfx's fitted weights: largest relative difference "
          f"{rel:.2e} (scores {float(want.min()):.4f} .. {float(want.max()):.4f})")
    if not rel < 1e-3:
        raise SystemExit("the JAX objective is not rfx's")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--settings", default="torch-goal,reference")
    a = p.parse_args()
    os.environ.setdefault("XLA_FLAGS", f"--xla_force_host_platform_device_count=1 "
                          f"intra_op_parallelism_threads={a.threads}")
    import jax
    import jax.numpy as jnp
    import numpy as np

    subprocess.run(["cargo", "build", "--quiet", "--release", "--example", "mpc_step"],
                   cwd=ROOT, check=True)
    print(f"threads {a.threads}, jax {jax.__version__}, devices {jax.devices()}")
    _, objective = build(jax, jnp)
    check(jax, jnp, jax.jit(objective, static_argnums=(4,)), a.threads)
    for name in a.settings.split(","):
        s = SETTINGS[name]
        model = random_model(s, 0, jnp, np)
        step, init = make_step(s, jax, jnp, np, objective)
        state = {"mean": None, "carried": None, "key": jax.random.PRNGKey(0)}
        state["mean"], state["carried"] = init()

        def jax_once():
            state["key"], k = jax.random.split(state["key"])
            best, value, state["mean"], state["carried"] = step(model, state["mean"],
                                                                 state["carried"], k)
            best.block_until_ready()

        t = time.perf_counter()
        jax_once()
        compile_s = time.perf_counter() - t
        rounds = {"rfx": [], "jax": []}
        evaluated = None
        for _ in range(a.rounds):
            out = rfx_step(s, a.threads, a.repeats)
            rounds["rfx"].append(out["step_s"])
            evaluated = out["candidates_evaluated"]
            times = []
            for _ in range(a.repeats):
                t = time.perf_counter()
                jax_once()
                times.append(time.perf_counter() - t)
            rounds["jax"].append(statistics.median(times))
        print(f"{name}: {json.dumps(s)}")
        print(f"  jax: first call (compile + run) {compile_s:.1f} s; evaluates "
              f"{s['population'] * s['iterations']} candidates per step, rfx {evaluated}")
        print_rounds(rounds)


if __name__ == "__main__":
    main()
