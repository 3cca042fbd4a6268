"""rfx's exact and sparse GPs against scikit-learn's GaussianProcessRegressor, in one run.

    bash bench/setup.sh && bench/.venv/bin/python bench/gp_vs_sklearn.py

The problem is the one of ``bench/rust/gp_timings.rs``: 4 inputs uniform in [-1, 1]^4, 3 smooth
outputs with noise, one independent GP per output (scikit-learn: one regressor per output, each
with ConstantKernel * RBF(ARD) + WhiteKernel and normalize_y, i.e. the same model as rfx's
default). Timed on both sides, with the same thread count (2 here: OpenBLAS uses every core,
rayon too):

- fit with fixed hyperparameters (sklearn: ``optimizer=None``);
- fit with hyperparameter optimisation (sklearn: its default L-BFGS-B, no restarts; rfx: its
  L-BFGS, with ``max_optimization_points = N`` so both optimise on every point);
- predict mean and std for 10,000 queries.

rfx is timed by the ``gp_timings`` example (``bench/rust/gp_timings.rs``, release build), which
also reports faer's f64 GEMM throughput and the sparse GP's prediction time for 100,000 queries
(M = 300).
"""

import argparse
import json
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np
import sklearn
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

ROOT = Path(__file__).resolve().parents[1]
TIMINGS = ROOT / "target" / "release" / "examples" / "gp_timings"


def problem(n: int, seed: int):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.0, 1.0, size=(n, 4))
    e = rng.uniform(-0.01, 0.01, size=(n, 3))
    y = np.stack(
        [
            np.sin(2 * x[:, 0]) + x[:, 1] * x[:, 2] + e[:, 0],
            np.cos(3 * x[:, 1] * x[:, 3]) + e[:, 1],
            x[:, 0] ** 2 - x[:, 3] + 0.5 * x[:, 2] + e[:, 2],
        ],
        axis=1,
    )
    return x, y


def kernel():
    return ConstantKernel(1.0, (1e-3, 1e3)) * RBF(np.ones(4), (1e-2, 1e3)) + WhiteKernel(
        1e-2, (1e-8, 10.0)
    )


def fit_all(x, y, optimize: bool):
    models = []
    for j in range(y.shape[1]):
        gp = GaussianProcessRegressor(
            kernel=kernel(), normalize_y=True, optimizer="fmin_l_bfgs_b" if optimize else None
        )
        gp.fit(x, y[:, j])
        models.append(gp)
    return models


def timed(f, repeats: int):
    times = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return sorted(times)[len(times) // 2], out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="500,1000,2000,4000")
    parser.add_argument("--queries", type=int, default=10_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--max-optimized", type=int, default=2000,
        help="largest N at which sklearn's optimised fit is timed (it grows as N^3 per iteration)",
    )
    args = parser.parse_args()
    if not TIMINGS.exists():
        raise SystemExit(f"{TIMINGS} is missing: run bash bench/setup.sh first")
    warnings.filterwarnings("ignore", category=ConvergenceWarning)
    sizes = [int(s) for s in args.sizes.split(",")]

    rfx_lines = subprocess.run(
        [str(TIMINGS), "--sizes", args.sizes, "--queries", str(args.queries),
         "--repeats", str(args.repeats)],
        check=True, capture_output=True, text=True,
    ).stdout.splitlines()
    rfx = [json.loads(line) for line in rfx_lines if line.startswith("{")]
    gemm = next(r for r in rfx if r["kind"] == "gemm_f64")
    ours = {r["n"]: r for r in rfx if r["kind"] == "gp"}
    sparse = next(r for r in rfx if r["kind"] == "sparse_gp")

    q, _ = problem(args.queries, 99)
    print(f"scikit-learn {sklearn.__version__}, numpy {np.__version__}; "
          f"faer f64 GEMM {gemm['gflops']:.1f} GFLOP/s on {gemm['threads']} threads")
    print(f"{'N':>5} | {'fixed fit s (sk / rfx / x)':>28} | {'optimised fit s (sk / rfx / x)':>32} | "
          f"{'predict 10k s (sk / rfx / x)':>30} | var GFLOP/s (% GEMM)")
    for n in sizes:
        x, y = problem(n, n)
        t_fixed, _ = timed(lambda: fit_all(x, y, False), args.repeats)
        if n <= args.max_optimized:
            t_opt, models = timed(lambda: fit_all(x, y, True), 1)
        else:
            t_opt, models = float("nan"), fit_all(x, y, False)
        t_pred, _ = timed(lambda: [m.predict(q, return_std=True) for m in models], args.repeats)
        r = ours[n]
        print(
            f"{n:>5} | {t_fixed:8.3f} / {r['fit_fixed_s']:7.3f} / {t_fixed / r['fit_fixed_s']:6.1f}x | "
            f"{t_opt:9.2f} / {r['fit_optimized_s']:7.2f} / {t_opt / r['fit_optimized_s']:6.1f}x | "
            f"{t_pred:8.3f} / {r['predict_s']:7.3f} / {t_pred / r['predict_s']:6.1f}x | "
            f"{r['variance_gflops']:6.1f} ({100 * r['fraction_of_gemm']:.0f} %)"
        )
    print(f"sparse GP (M = {sparse['inducing']}, N = {sparse['n']}, 3 outputs): "
          f"predict {sparse['queries']} queries in {sparse['predict_s']:.3f} s, fit {sparse['fit_s']:.2f} s")


if __name__ == "__main__":
    main()
