"""Reading rfx run logs (MCAP files of JSON messages) with the official ``mcap`` package.

    run = rfx.logs.load("runs/20261213-140000_pendulum_opax_s0.mcap")
    run.max_sigma("reference")      # numpy array, one value per episode
    run.returns("swing-up")         # (episodes, returns) where the task was evaluated
    run.messages("/trajectory")     # list of dicts, in file order
    run.arrays("/trajectory")       # the same as numpy columns: {"observation": (n, d), ...}

A crashed run leaves ``NAME.mcap.part``; ``load(..., recover=True)`` reads every complete
chunk of it (pass either name). Reading uses only ``mcap`` and ``numpy``, never the engine.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rfx.errors import LogError

SCHEMA_VERSION = 1

__all__ = ["Run", "LogError", "load"]


@dataclass
class Run:
    """One run log in memory."""

    path: Path
    header: dict
    channels: dict[str, list[dict]] = field(default_factory=dict)
    complete: bool = True

    @property
    def strategy(self) -> str:
        return self.header.get("strategy", "")

    @property
    def seed(self) -> int:
        return int(self.header.get("seed", 0))

    @property
    def system(self) -> str:
        return self.header.get("system", {}).get("name", "")

    def messages(self, topic: str) -> list[dict]:
        return self.channels.get(topic, [])

    def arrays(self, topic: str) -> dict[str, np.ndarray]:
        """A channel as columns: one numpy array per numeric field (vectors become rows of a
        2-D array), e.g. ``run.arrays("/trajectory")["observation"]`` of shape (steps, d)."""
        rows = self.messages(topic)
        out: dict[str, np.ndarray] = {}
        for key in rows[0] if rows else {}:
            values = [r.get(key) for r in rows]
            if all(isinstance(v, (int, float, bool)) for v in values):
                out[key] = np.array(values)
            elif all(isinstance(v, list) and all(isinstance(x, (int, float)) for x in v)
                     for v in values) and len({len(v) for v in values}) == 1:
                out[key] = np.array(values, dtype=float)
        return out

    def episodes(self) -> np.ndarray:
        return np.array([m["episode"] for m in self.messages("/metrics")], dtype=int)

    def max_sigma(self, evaluation_set: str = "reference", stat: str = "max") -> np.ndarray:
        """Per episode, the max (or ``stat="mean"``) of ``sum_j sigma_ep`` on a set."""
        out = []
        for m in self.messages("/metrics"):
            values = [u[stat] for u in m["uncertainty"] if u["set"] == evaluation_set]
            if not values:
                raise KeyError(f"no evaluation set {evaluation_set!r} in {self.path}")
            out.append(values[0])
        return np.array(out, dtype=float)

    def returns(self, task: str) -> tuple[np.ndarray, np.ndarray]:
        """Episodes where ``task`` was solved zero-shot, and its returns there."""
        eps, rets = [], []
        for m in self.messages("/metrics"):
            for z in m["zero_shot"]:
                if z["task"] == task:
                    eps.append(m["episode"])
                    rets.append(z["return"])
        return np.array(eps, dtype=int), np.array(rets, dtype=float)

    def sigma_map(self, episode: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """``(x, y, sigma[y, x], message)`` of the ``/sigma_map`` after ``episode``."""
        for m in self.messages("/sigma_map"):
            if m["episode"] == episode:
                return (np.array(m["x"]), np.array(m["y"]), np.array(m["sigma"]), m)
        raise KeyError(f"no /sigma_map for episode {episode} in {self.path}")


def _read(path: Path, recover: bool):
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Message, Schema

    with open(path, "rb") as f:
        head = f.read(8)
        f.seek(0, 2)
        size = f.tell()
        f.seek(max(0, size - 8))
        tail = f.read(8)
        f.seek(0)
        magic = b"\x89MCAP0\r\n"
        if head != magic:
            raise LogError(f"{path}: not an MCAP file")
        finished = tail == magic and size > 16
        if not finished and not recover:
            raise LogError(f"{path}: truncated (the writer did not finish); use recover=True")
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        messages: list[tuple[Schema | None, Channel, Message]] = []
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    ch = channels[record.channel_id]
                    messages.append((schemas.get(ch.schema_id), ch, record))
        except Exception as e:  # the reader raises several types at a truncation
            if not recover:
                raise LogError(f"{path}: corrupt: {e}") from e
            finished = False
    return messages, finished


def load(path: str | Path, *, recover: bool = False) -> Run:
    """Reads a run log; ``recover=True`` also reads an unfinished (crashed) run's log."""
    path = Path(path)
    if recover and not path.exists():
        part = path.with_name(path.name + ".part")
        if part.exists():
            path = part
    if not path.exists():
        raise LogError(f"{path}: no such file")
    messages, finished = _read(path, recover)
    run = Run(path=path, header={}, complete=finished)
    for _schema, channel, message in messages:
        version = channel.metadata.get("rfx_schema_version")
        if version is not None and int(version) > SCHEMA_VERSION:
            raise LogError(
                f"{path}: log schema version {version}; this rfx reads up to {SCHEMA_VERSION}"
            )
        try:
            value = json.loads(message.data)
        except ValueError as e:
            raise LogError(f"{path}: message on {channel.topic} is not JSON: {e}") from e
        run.channels.setdefault(channel.topic, []).append(value)
    configs = run.messages("/run/config")
    if not configs:
        raise LogError(f"{path}: no /run/config message: not an rfx run log")
    run.header = configs[0]
    # Episodes are complete when both their /model and /metrics messages arrived.
    n = min(len(run.messages("/model")), len(run.messages("/metrics")))
    run.channels["/model"] = run.messages("/model")[:n]
    run.channels["/metrics"] = run.messages("/metrics")[:n]
    return run
