"""Run logs read by a real client: the official ``mcap`` package decodes every message and
each validates against the JSON Schema its channel carries; ``rfx.logs`` and ``rfx.plot`` on
top of them."""

import io
import json
import os
import random
import struct
import subprocess
import zlib
from collections import Counter
from pathlib import Path

import jsonschema
import pytest
import zstandard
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
    assert names == ["model_error.png", "returns.png", "sigma_map_opax_0.png",
                     "sigma_map_opax_1.png", "sigma_map_random_0.png", "uncertainty.png"]
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob("*.png"))


# Damaged logs: `rfx.logs` keeps exactly the verified chunks before the first damage, as the
# engine's reader does (`rfx inspect --recover`), and both say where they stopped.

def _chunks(data: bytes) -> list[int]:
    """Byte offsets of the chunk records of an undamaged log."""
    out, at = [], 8
    while data[at] != 0x0F:
        if data[at] == 0x06:
            out.append(at)
        at += 9 + struct.unpack_from("<Q", data, at + 1)[0]
    return out


def _rechunked(data: bytes, chunk: int, old: bytes, new: bytes) -> bytes:
    """The log with ``old`` replaced by ``new`` (as long) inside chunk ``chunk``'s records, the
    chunk compressed again with a valid CRC: damaged content in an intact-looking chunk."""
    at = _chunks(data)[chunk]
    (length,) = struct.unpack_from("<Q", data, at + 1)
    body = data[at + 9: at + 9 + length]
    start, end, size, _crc, clen = struct.unpack_from("<QQQII", body)
    records = zstandard.ZstdDecompressor().decompress(body[40 + clen:], max_output_size=size)
    assert records.count(old) == 1 and len(old) == len(new)
    records = records.replace(old, new)
    packed = zstandard.ZstdCompressor().compress(records)
    body = (struct.pack("<QQQII", start, end, len(records), zlib.crc32(records), clen)
            + body[32: 32 + clen] + struct.pack("<Q", len(packed)) + packed)
    return data[:at] + struct.pack("<BQ", 0x06, len(body)) + body + data[at + 9 + length:]


def _engine_stop(path: Path) -> str | None:
    """The `recovery stopped at ...` line of `rfx inspect --recover`, without its prefix."""
    out = subprocess.run([rfx_binary(), "inspect", "--recover", path], check=True,
                         capture_output=True, text=True).stdout
    lines = [line for line in out.splitlines() if line.startswith("recovery ")]
    return lines[0][len("recovery "):] if lines else None


def _where(stopped: str | None) -> tuple[str, str] | None:
    """Where reading stopped and what it kept, from ``str(Stopped)`` or the engine's line (the
    reasons' details come from different libraries: zstd's, serde's or Python's errors)."""
    if stopped is None:
        return None
    return stopped.split(": ", 1)[0], stopped.rsplit("; kept ", 1)[1]


def _recovered(path: Path, data: bytes) -> rfx.logs.Run:
    path.write_bytes(data)
    with pytest.raises(rfx.logs.LogError, match="corrupt|truncated"):
        rfx.logs.load(path)
    run = rfx.logs.load(path, recover=True)
    # Both readers keep the same records and say the same about where they stopped.
    assert _where(_engine_stop(path)) == _where(str(run.stopped))
    return run


def test_a_chunk_with_a_wrong_crc_and_valid_json_is_not_recovered(logs, tmp_path):
    data = bytearray(logs[0].read_bytes())
    full = rfx.logs.load(logs[0])
    chunk = _chunks(bytes(data))[2]  # chunk 0: the configuration; chunk k: episode k - 1
    data[chunk + 9 + 24] ^= 0x01
    run = _recovered(tmp_path / "crc.mcap", bytes(data))
    s = run.stopped
    assert (s.offset, s.record, s.chunks, s.episodes, s.cause) == (chunk, "chunk", 2, 1,
                                                                   "chunk-crc")
    assert run.messages("/metrics") == full.messages("/metrics")[:1]
    assert run.messages("/trajectory") == full.messages("/trajectory")[:30]
    assert not run.complete


def test_bad_json_after_intact_episodes_keeps_them(logs, tmp_path):
    data = logs[0].read_bytes()
    full = rfx.logs.load(logs[0])
    # Chunk 3 holds episode 2: its /metrics message loses a colon.
    bad = _rechunked(data, 3, b'"zero_shot_seconds":', b'"zero_shot_seconds" ')
    run = _recovered(tmp_path / "json.mcap", bad)
    assert (run.stopped.chunks, run.stopped.episodes, run.stopped.cause) == (3, 2, "damaged")
    assert "on /metrics is not JSON" in run.stopped.reason
    assert run.messages("/metrics") == full.messages("/metrics")[:2]
    assert len(run.messages("/trajectory")) == 60
    # A message that is JSON but not its channel's type (here, a required key missing) is
    # damage as well.
    bad = _rechunked(data, 2, b'"holdout_size":', b'"holdout_sizX":')
    run = _recovered(tmp_path / "typed.mcap", bad)
    assert (run.stopped.chunks, run.stopped.episodes) == (2, 1)
    assert "not a valid /model message" in run.stopped.reason
    # Compressed again unchanged, every chunk is kept.
    same = tmp_path / "same.mcap"
    same.write_bytes(_rechunked(data, 3, b'"zero_shot_seconds":', b'"zero_shot_seconds":'))
    run = rfx.logs.load(same, recover=True)
    assert run.stopped is None and run.messages("/metrics") == full.messages("/metrics")
    assert _engine_stop(same) is None


def test_both_readers_stop_at_the_same_record_after_random_damage(logs, tmp_path):
    data = logs[0].read_bytes()
    rng = random.Random(17)
    for case in range(40):
        damaged = bytearray(data)
        if case % 2:
            damaged = damaged[: rng.randrange(len(data))]
        else:
            for _ in range(rng.randint(1, 3)):
                damaged[rng.randrange(len(data))] ^= rng.randint(1, 255)
        path = tmp_path / f"case{case}.mcap"
        path.write_bytes(bytes(damaged))
        try:
            run = rfx.logs.load(path, recover=True)
        except rfx.logs.LogError:
            out = subprocess.run([rfx_binary(), "inspect", "--recover", path],
                                 capture_output=True)
            assert out.returncode == 2, case
            continue
        engine = _engine_stop(path)
        assert _where(engine) == _where(run.stopped and str(run.stopped)), (case, engine)
