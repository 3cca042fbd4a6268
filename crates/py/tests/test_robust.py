"""``rfx.robust``: the ``rfx robust`` experiments from Python, on settings small enough to run
in seconds. The report holds what the CLI writes, the log holds the report's results, and bad
settings are ``ConfigError``s."""

import json

import pytest

import rfx
import rfx.logs

SEARCH = {"iterations": 2, "population": 4, "elites": 2, "steps": 50}
TINY = {
    "eval_episodes": 2,
    "scales": [0.5, 1.0],
    "search": {"steps": 50},
    "adversary": SEARCH,
    "model": {
        "explore_episodes": 3,
        "inducing_points": 20,
        "starts": 2,
        "strategies": ["rh-ucrl", "h-ucrl"],
        "search": {"rounds": 1, "agent": SEARCH, "adversary": SEARCH},
    },
}


def test_the_model_experiment_reports_logs_and_plots(tmp_path):
    report = rfx.robust("model", methods=["ars"], seeds=1, first_seed=2, config=TINY,
                        log=tmp_path, progress=False)
    assert report.experiment == "model"
    assert report.config["model"]["strategies"] == ["rh-ucrl", "h-ucrl"]
    assert [r["strategy"] for r in report.results] == ["rh-ucrl", "h-ucrl"]
    assert all(r["seed"] == 2 for r in report.results), report.results
    assert "| rh-ucrl |" in report.markdown and "| h-ucrl |" in report.markdown
    rows = report.csv.splitlines()
    assert rows[0] == "method,seed,strategy,measure,scale,value"
    # 2 strategies × (model value, average, worst case, 2 sweep points).
    assert len(rows) == 1 + 10, rows
    assert all(r.startswith("ars,2,") for r in rows[1:])
    # The seed's run log holds the exploration and the same results, number for number.
    run = rfx.logs.load(tmp_path / "model_seed2.mcap")
    assert len(run.messages("/metrics")) == 3
    assert [m["result"] for m in run.messages("/results")] == report.results
    saved = report.save(tmp_path / "model.json")
    assert json.loads(saved.read_text()) == report.results
    pytest.importorskip("matplotlib")
    report.plot(tmp_path / "model.png")
    assert (tmp_path / "model.png").stat().st_size > 10_000


def test_the_same_seed_gives_the_same_report(tmp_path):
    run = lambda: rfx.robust("adversary", methods="ars", seeds=1, config=TINY, progress=False)
    a, b = run(), run()
    assert a.results == b.results
    assert a.results[0]["worst_case"]["worst"] <= a.results[0]["worst_case"]["average"]
    pytest.importorskip("matplotlib")
    a.plot(tmp_path / "adversary.png")
    assert (tmp_path / "adversary.png").stat().st_size > 10_000


def test_bad_settings_are_config_errors():
    with pytest.raises(rfx.ConfigError, match="unknown robust experiment 'sweeps'"):
        rfx.robust("sweeps", progress=False)
    with pytest.raises(rfx.ConfigError, match="nosie_levels"):
        rfx.robust("noise", nosie_levels=[0.0], progress=False)
    with pytest.raises(rfx.ConfigError, match="adversary_bound"):
        rfx.robust("adversary", adversary_bound=-1.0, progress=False)
    with pytest.raises(rfx.ConfigError, match="search method"):
        rfx.robust("sweep", methods=["sgd"], progress=False)
    with pytest.raises(rfx.ConfigError, match="log directory"):
        rfx.robust("sweep", config=TINY, seeds=1, log="logs", progress=False)
    assert rfx.robust_config()["model"]["bound"] == 5.0
    assert rfx.robust_config(model={"bound": 3.0})["model"]["bound"] == 3.0


def test_ctrl_c_stops_the_experiment_and_finishes_its_log(tmp_path, ctrl_c):
    # 400 exploration episodes would take minutes; the press lands within the first seconds.
    long = dict(TINY, model=dict(TINY["model"], explore_episodes=400))
    with ctrl_c(), pytest.raises(KeyboardInterrupt):
        rfx.robust("model", methods=["ars"], seeds=1, config=long, log=tmp_path, progress=False)
    run = rfx.logs.load(tmp_path / "model_seed0.mcap")
    end = run.messages("/run/end")[0]
    assert end["status"] == "failed" and "interrupted" in end["error"]
    assert 0 < len(run.messages("/metrics")) < 400
