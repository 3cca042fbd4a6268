"""rfx.sweep and rfx.compare on Ray: a local instance and a two-node cluster on loopback."""

import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rfx
from quick import quick
from test_sweep import LONG_POINT, SETTINGS, killing_once, long_spec, spec, without_seconds

ray = pytest.importorskip("ray", reason="the Ray backend's tests need Ray (requirements-test)")


def same_bits(a, b, names):
    return all(without_seconds(a.records[n]) == without_seconds(b.records[n]) for n in names)


def test_local_and_ray_give_the_same_bits_per_run(tmp_path):
    grid = spec(strategy=["opax", "random"], seeds=2, **{"mpc.icem.horizon": [4, 6]})
    local = rfx.sweep(grid, out=tmp_path / "local", workers=2, progress=False)
    on_ray = rfx.sweep(grid, out=tmp_path / "ray", backend="ray", address="local", workers=2,
                       cpus_per_run=1, progress=False)
    assert not on_ray.failed and on_ray.finished == local.finished and len(local.finished) == 8
    assert same_bits(local, on_ray, local.finished)
    assert all("node" in w for w in on_ray.placement.values())
    # The merged tables agree too, but for the wall-clock column.
    a, b = local.to_pandas(), on_ray.to_pandas()
    seconds = [c for c in a.columns if "seconds" in c]
    assert a.drop(columns=seconds).equals(b.drop(columns=seconds))
    # Parquet beside the CSV (pyarrow is in the test requirements), the same rows.
    import pandas as pd

    assert pd.read_parquet(tmp_path / "ray" / "results.parquet").drop(columns=seconds).equals(
        b.drop(columns=seconds))
    assert not ray.is_initialized()  # the instance the sweep started is shut down


def test_a_killed_ray_worker_is_retried_and_its_metrics_equal_an_undisturbed_run(tmp_path):
    long, name, out = long_spec(), LONG_POINT, tmp_path / "killed"
    killer, killed = killing_once(out, name)
    result = rfx.sweep(long, out=out, backend="ray", address="local", workers=1, retries=2,
                       progress=False)
    killer.join()
    assert killed and result.finished == [name] and not result.failed
    assert result.placement[name]["pid"] != killed[0]  # another worker ran it again
    undisturbed = rfx.sweep(long, out=tmp_path / "calm", workers=1, progress=False)
    assert same_bits(result, undisturbed, [name])
    # The killed attempt's log is kept beside the finished one.
    assert (out / "runs" / name / "run.mcap").is_file()
    assert any(p.name.startswith("run.attempt1") for p in (out / "runs" / name).iterdir())


@pytest.mark.parametrize("backend", ["local", "ray"])
def test_a_run_that_fails_on_its_own_is_reported_not_retried(tmp_path, backend):
    # Checked settings that diverge in the first fit: the run's own error, not a dead worker.
    grid = spec(seeds=[0], **{"model.ensemble.learning_rate": [1e-3, 1e3]})
    grid["settings"] = dict(SETTINGS, model={"ensemble": {"epochs": 2, "hidden": [16],
                                                          "weight_decay": 0.0}})
    address = "local" if backend == "ray" else None
    result = rfx.sweep(grid, out=tmp_path / "f", backend=backend, address=address, workers=2,
                       retries=2, progress=False)
    assert result.finished == ["pendulum-opax-ensemble-model.ensemble.learning_rate=0.001-s0"]
    (reason,) = result.failed.values()
    assert reason.startswith("ModelError: ensemble")
    # Tried once: the failed point's directory holds one attempt's log, none kept aside.
    failed_dir = tmp_path / "f" / "runs" / next(iter(result.failed))
    assert not any(p.name.startswith("run.attempt") for p in failed_dir.iterdir())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def two_nodes():
    """A head node and a second node, one CPU each, started with ``ray start`` on loopback."""
    exe = shutil.which("ray", path=str(Path(sys.executable).parent))
    assert exe, "the ray command of the test environment"
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--node-ip-address", "127.0.0.1", "--disable-usage-stats"]
    try:
        subprocess.run([exe, "start", "--head", "--port", str(port), "--include-dashboard",
                        "false", *common], check=True, capture_output=True, timeout=120)
        subprocess.run([exe, "start", "--address", address, *common], check=True,
                       capture_output=True, timeout=120)
        yield address
    finally:
        subprocess.run([exe, "stop", "--force"], capture_output=True, timeout=120)


def test_a_two_node_cluster_runs_points_on_both_nodes(tmp_path, two_nodes):
    grid = spec(seeds=4)
    grid["settings"] = dict(SETTINGS, episodes=3, steps=40)
    result = rfx.sweep(grid, out=tmp_path / "two", backend="ray", address=two_nodes,
                       progress=False)
    assert not result.failed and len(result.finished) == 4
    nodes = {w["node"] for w in result.placement.values()}
    assert len(nodes) == 2, result.placement
    # The same bits as on one machine.
    local = rfx.sweep(grid, out=tmp_path / "one", workers=2, progress=False)
    assert same_bits(result, local, local.finished)


def test_compare_on_ray_gives_the_local_results(tmp_path):
    settings = quick(episodes=2, steps=20)
    local = rfx.compare(env="pendulum", strategies=["orx", "random"], seeds=2, processes=2,
                        **settings)
    on_ray = rfx.compare(env="pendulum", strategies=["orx", "random"], seeds=2, processes=2,
                         backend="ray", address="local", log_dir=tmp_path / "logs", **settings)
    assert [(r.strategy, r.seed) for r in on_ray.results] == [
        (r.strategy, r.seed) for r in local.results]
    a, b = local.to_pandas(), on_ray.to_pandas()
    seconds = [c for c in a.columns if "seconds" in c]
    assert a.drop(columns=seconds).equals(b.drop(columns=seconds))
    assert len(list((tmp_path / "logs").glob("*.mcap"))) == 4
    # A run's own error arrives as itself, not wrapped in Ray's, with the runs that finished.
    def failing_reward(obs, action):
        # Local, so that Ray ships it by value. Passes the check on two rows a run makes
        # before it starts; fails when H-UCRL plans on it.
        if len(obs) > 2:
            raise ZeroDivisionError("the exploration task's reward fails")
        return -np.abs(obs[:, 0])

    failing = rfx.Task("fails", failing_reward)
    with pytest.raises(rfx.TaskError, match="task .fails.*reward fails") as failed:
        rfx.compare(env="Pendulum-v1", strategies=["random", "hucrl"], seeds=1, backend="ray",
                    address="local", tasks=[failing], exploration_task="fails", **settings)
    kept = failed.value.comparison.results
    assert [(r.strategy, r.seed) for r in kept] == [("random", 0)]
    alone = rfx.explore(env="Pendulum-v1", strategy="random", seed=0, tasks=[failing],
                        **settings)
    np.testing.assert_array_equal(kept[0].max_sigma("eval"), alone.max_sigma("eval"))



def test_ray_options_are_checked_and_a_missing_ray_is_named(tmp_path, monkeypatch):
    with pytest.raises(rfx.ConfigError, match="address = 'auto' is for backend = 'ray'"):
        rfx.sweep(spec(), out=tmp_path / "a", address="auto")
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(rfx.ConfigError, match=r"needs Ray: pip install 'rfx\[ray\]'"):
        rfx.sweep(spec(), out=tmp_path / "b", backend="ray", progress=False)


def test_the_shell_entry_point_runs_on_ray(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        '[sweep]\nname = "shell"\n[settings]\nepisodes = 1\nsteps = 20\nzero_shot_every = 0\n'
        '[settings.model.ensemble]\nepochs = 2\nhidden = [16]\n[axes]\nseeds = [0, 1]\n')
    out = tmp_path / "o"
    p = subprocess.run([sys.executable, "-m", "rfx.sweep", str(f), "--out", str(out),
                        "--backend", "ray", "--address", "local", "--workers", "2"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "2 to run on Ray (local)" in p.stderr
    assert (out / "runs" / "pendulum-opax-ensemble-s1" / "metrics.json").is_file()
