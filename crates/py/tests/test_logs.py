"""Run logs read by a real client: the official ``mcap`` package decodes every message and
each validates against the JSON Schema its channel carries; ``rfx.logs`` and ``rfx.plot`` on
top of them."""

import json
import os
import subprocess
from collections import Counter
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

import rfx.logs
import rfx.plot

ROOT = Path(__file__).resolve().parents[3]
TINY = """
episodes = 3
steps = 30
zero_shot_every = 2
zero_shot_steps = 30
[model.ensemble]
hidden = [16]
epochs = 3
[mpc.icem]
horizon = 5
population = 20
elites = 4
iterations = 2
[zero_shot_mpc.icem]
horizon = 5
population = 20
elites = 4
iterations = 2
"""


def rfx_binary() -> Path:
    if "RFX_BIN" in os.environ:
        return Path(os.environ["RFX_BIN"])
    for profile in ("debug", "release"):
        path = ROOT / "target" / profile / "rfx"
        if path.exists():
            return path
    pytest.fail("no rfx binary: run `cargo build` (or set RFX_BIN)")


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> list[Path]:
    d = tmp_path_factory.mktemp("runs")
    config = d / "tiny.toml"
    config.write_text(TINY)
    paths = []
    for strategy, seed in [("opax", 0), ("opax", 1), ("random", 0)]:
        path = d / f"{strategy}_{seed}.mcap"
        subprocess.run(
            [rfx_binary(), "explore", "--config", config, "--strategy", strategy,
             "--seed", str(seed), "--log", path],
            check=True, capture_output=True,
        )
        paths.append(path)
    return paths


def test_the_official_reader_decodes_every_message_and_each_matches_its_schema(logs):
    counts = Counter()
    with open(logs[0], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            validator = jsonschema.Draft202012Validator(json.loads(schema.data))
            validator.validate(json.loads(message.data))
            counts[channel.topic] += 1
    assert summary.statistics.message_count == sum(counts.values())
    assert counts["/trajectory"] == 90 and counts["/plan"] == 90 and counts["/scene"] == 90
    assert counts["/uncertainty"] == 60 and counts["/metrics"] == 3 and counts["/sigma_map"] == 3
    assert counts["/run/config"] == 1 and counts["/run/end"] == 1
    schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert schemas["/scene"] == "foxglove.SceneUpdate"


def test_schemas_reject_a_malformed_message(logs):
    with open(logs[0], "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["/trajectory"]):
            bad = json.loads(message.data)
            bad["observation"] = "not a list"
            with pytest.raises(jsonschema.ValidationError):
                jsonschema.validate(bad, json.loads(schema.data))
            break


def test_logs_load_the_metrics_the_cli_printed(logs):
    run = rfx.logs.load(logs[0])
    assert run.complete and run.strategy == "opax" and run.system == "pendulum"
    sigma = run.max_sigma("reference")
    assert sigma.shape == (3,) and (sigma > 0).all()
    episodes, swing = run.returns("swing-up")
    assert list(episodes) == [0, 2] and swing.shape == (2,)
    x, y, grid, _ = run.sigma_map(2)
    assert grid.shape == (len(y), len(x)) == (41, 61)
    # `rfx inspect` reads the same file and prints the same last max sigma.
    out = subprocess.run([rfx_binary(), "inspect", logs[0]], check=True,
                         capture_output=True, text=True).stdout
    assert f"{sigma[-1]:.4f}" in out


def test_a_truncated_log_is_refused_then_recovered(logs, tmp_path):
    data = logs[0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(rfx.logs.LogError, match="truncated"):
        rfx.logs.load(cut)
    run = rfx.logs.load(cut, recover=True)
    assert not run.complete and len(run.messages("/metrics")) < 3
    other = tmp_path / "notes.mcap"
    other.write_text("not a log")
    with pytest.raises(rfx.logs.LogError, match="not an MCAP file"):
        rfx.logs.load(other)


def test_plots_are_written(logs, tmp_path):
    assert rfx.plot.main([*map(str, logs), "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == ["returns.png", "sigma_map_opax_0.png", "sigma_map_opax_1.png",
                     "sigma_map_random_0.png", "uncertainty.png"]
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob("*.png"))
