"""Reading rfx run logs (MCAP files of JSON messages) with the official ``mcap`` package.

    run = rfx.logs.load("runs/20261213-140000_pendulum_opax_s0.mcap")
    run.max_sigma("reference")      # numpy array, one value per episode
    run.returns("swing-up")         # (episodes, returns) where the task was evaluated
    run.model_error("reference")    # mean error of the model against the true transitions
    run.coverage("reference")       # how often the calibrated interval holds the truth
    run.sigma_map(9), run.error_map(9)   # (x, y, grid[y, x], message) after episode 9
    run.messages("/trajectory")     # list of dicts, in file order
    run.arrays("/trajectory")       # the same as numpy columns: {"observation": (n, d), ...}

A crashed run leaves ``NAME.mcap.part``; ``load(..., recover=True)`` reads it (pass either
name), or any damaged log, up to the first record that fails its verification: a chunk is used
only as a whole, after its CRC, its records, their JSON and the per-episode messages' types
are checked, exactly as the engine's reader (``rfx inspect --recover``) does; ``run.stopped``
says where and why reading stopped. Reading uses only ``mcap`` and ``numpy``, never the
engine.
"""

from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rfx.errors import LogError

SCHEMA_VERSION = 1

__all__ = ["Run", "Stopped", "LogError", "load"]


@dataclass
class Run:
    """One run log in memory."""

    path: Path
    header: dict
    channels: dict[str, list[dict]] = field(default_factory=dict)
    complete: bool = True
    #: Where and why ``load(..., recover=True)`` stopped before the end of the data section
    #: (``None`` when it read every record up to it); see :class:`Stopped`.
    stopped: "Stopped | None" = None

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

    def error_set_names(self) -> list[str]:
        """The sets the model was measured against the truth on (evaluation sets with true
        transitions, then zero-shot tasks by name); empty for logs written before rfx
        measured it."""
        return _error_set_names(self.messages("/metrics"))

    def model_error(self, set: str = "reference", stat: str = "mean",
                    per_dim: bool = False) -> np.ndarray:
        """Per episode, the ``stat`` (``"max"`` or ``"mean"``) over the set's points of the
        model's error ``sum_j |mu_j - ds_j|`` against the true transitions; NaN in episodes
        without it (a task not evaluated). ``per_dim=True``: episodes x d, the mean
        ``|mu_j - ds_j|`` per output."""
        return _model_error(self.messages("/metrics"), set, stat, per_dim, str(self.path))

    def coverage(self, set: str = "reference", per_dim: bool = False) -> np.ndarray:
        """Per episode, the fraction of the set's points whose true transition lies inside the
        calibrated interval ``mu_j +/- beta alpha_j sigma_ep,j`` in every output at once
        (``per_dim=True``: episodes x d, per output); NaN in episodes without it."""
        return _coverage(self.messages("/metrics"), set, per_dim, str(self.path))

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
        m = self._map(episode)
        return (np.array(m["x"]), np.array(m["y"]), np.array(m["sigma"], dtype=float), m)

    def has_error_map(self) -> bool:
        """Whether the ``/sigma_map`` messages hold the model's error beside σ (a grid with
        its true transitions, logged by an rfx that measured it)."""
        return any(m.get("error") is not None for m in self.messages("/sigma_map"))

    def error_map(self, episode: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """``(x, y, error[y, x], message)``: the model's error ``sum_j |mu_j - ds_j|`` against
        the true transitions on the ``/sigma_map`` grid after ``episode``, the grid of
        :meth:`sigma_map`."""
        m = self._map(episode)
        if m.get("error") is None:
            raise KeyError(f"the /sigma_map of episode {episode} in {self.path} has no error "
                           "grid (a grid without its truth, or a log written before rfx "
                           "measured it)")
        return (np.array(m["x"]), np.array(m["y"]), np.array(m["error"], dtype=float), m)

    def _map(self, episode: int) -> dict:
        for m in self.messages("/sigma_map"):
            if m["episode"] == episode:
                return m
        raise KeyError(f"no /sigma_map for episode {episode} in {self.path}")


# The model against the truth, from per-episode metrics (``rfx.explore``'s and the logs'
# ``/metrics`` messages hold the same ``model_error`` entries): the one reading of them.

def _error_set_names(episodes: list[dict]) -> list[str]:
    """The sets with a ``model_error`` entry in any of ``episodes``, in order of appearance."""
    names: list[str] = []
    for m in episodes:
        for e in m.get("model_error") or []:
            if e["set"] not in names:
                names.append(e["set"])
    return names


def _episode_error(m: dict, name: str) -> dict | None:
    """An episode's ``model_error`` entry of set ``name``, ``None`` when it has none."""
    return next((e for e in m.get("model_error") or [] if e["set"] == name), None)


def _set_errors(episodes: list[dict], name: str, where: str) -> list[dict | None]:
    """Per episode, the ``model_error`` entry of set ``name`` (``None`` where the episode has
    none); a ``KeyError`` naming the measured sets when no episode has one."""
    per = [_episode_error(m, name) for m in episodes]
    if episodes and all(e is None for e in per):
        measured = _error_set_names(episodes)
        why = (f"it was measured on {measured}" if measured else
               "it was not measured (a foreign environment without eval_targets, or a log "
               "written before rfx measured it)")
        raise KeyError(f"no model error against the truth on set {name!r} in {where}; {why}")
    return per


def _rows(per: list[dict | None], key: str) -> np.ndarray:
    """``key`` of each entry as rows of an episodes x d array, NaN rows where missing."""
    d = next(len(e[key]) for e in per if e is not None)
    return np.array([e[key] if e is not None else [np.nan] * d for e in per],
                    dtype=float).reshape(len(per), d)


def _model_error(episodes: list[dict], name: str, stat: str, per_dim: bool,
                where: str) -> np.ndarray:
    if stat not in ("max", "mean"):
        raise ValueError(f"stat: expected 'max' or 'mean', got {stat!r}")
    per = _set_errors(episodes, name, where)
    if not per:
        return np.zeros((0, 0) if per_dim else 0)
    if per_dim:
        if stat != "mean":
            raise ValueError("stat: per_dim=True gives the mean error per output; "
                             f"got stat={stat!r}")
        return _rows(per, "per_dim")
    return np.array([np.nan if e is None else e[stat] for e in per], dtype=float)


def _coverage(episodes: list[dict], name: str, per_dim: bool, where: str) -> np.ndarray:
    per = _set_errors(episodes, name, where)
    if not per:
        return np.zeros((0, 0) if per_dim else 0)
    if per_dim:
        return _rows(per, "coverage")
    return np.array([np.nan if e is None else e["coverage_joint"] for e in per], dtype=float)


_MAGIC = b"\x89MCAP0\r\n"
# The largest decompressed chunk read: rfx's chunks close at 256 KiB; the bound keeps a damaged
# size field from allocating without limit (as the Rust reader's).
_RECORD_LIMIT = 1 << 28
_NAMES = {
    0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message",
    0x06: "chunk", 0x07: "message index", 0x08: "chunk index", 0x09: "attachment",
    0x0A: "attachment index", 0x0B: "statistics", 0x0C: "metadata", 0x0D: "metadata index",
    0x0E: "summary offset", 0x0F: "data end",
}
_HEADER, _FOOTER, _CHUNK, _MESSAGE_INDEX, _DATA_END = 0x01, 0x02, 0x06, 0x07, 0x0F


@dataclass(frozen=True)
class Stopped:
    """Where and why recovery stopped before the end of a log's data section: every record
    before ``offset`` was verified and kept, nothing from ``offset`` on was used.

    ``record`` names the record there (``"chunk"``, ``"message index"``, ... or ``"end of
    file"``), ``chunks`` counts the chunks kept (and is the failed chunk's index), ``episodes``
    the complete episodes kept; ``cause`` is ``"ends"`` (the file ends: the writer did not
    finish), ``"chunk-crc"`` (the chunk's records do not match its CRC), ``"no-crc"`` (a chunk
    without a CRC, which cannot be verified) or ``"damaged"`` (a record that does not parse or
    decompress, or a message that is not JSON or not its channel's type); ``reason`` says it
    in words."""

    offset: int
    record: str
    chunks: int
    episodes: int
    cause: str
    reason: str

    def place(self) -> str:
        if self.record == "chunk":
            return f"chunk {self.chunks} (byte {self.offset})"
        return f"the {self.record} at byte {self.offset}"

    def __str__(self) -> str:
        def n(k: int, what: str) -> str:
            return f"{k} {what}" if k == 1 else f"{k} {what}s"
        return (f"stopped at {self.place()}: {self.reason}; kept {n(self.chunks, 'chunk')}, "
                f"{n(self.episodes, 'complete episode')}")


class _Damage(Exception):
    """A record that fails its verification, with its cause (see :class:`Stopped`)."""

    def __init__(self, reason: str, cause: str = "damaged"):
        super().__init__(reason)
        self.cause = cause


def _conforms(value, schema: dict, root: dict) -> bool:
    """Whether ``value`` has the type the channel's JSON Schema describes: the subset rfx's
    derived schemas use (types, required keys, properties, items, minimum, enum, $ref)."""
    ref = schema.get("$ref")
    if isinstance(ref, str) and ref.startswith("#/$defs/"):
        schema = root.get("$defs", {}).get(ref[len("#/$defs/"):], {})
    for key in ("anyOf", "oneOf"):
        if key in schema and not any(_conforms(value, s, root) for s in schema[key]):
            return False
    if "enum" in schema and value not in schema["enum"]:
        return False
    types = schema.get("type")
    if types is not None:
        kinds = {
            "null": value is None,
            "boolean": isinstance(value, bool),
            "integer": isinstance(value, int) and not isinstance(value, bool),
            "number": isinstance(value, (int, float)) and not isinstance(value, bool),
            "string": isinstance(value, str),
            "array": isinstance(value, list),
            "object": isinstance(value, dict),
        }
        if not any(kinds.get(t, False) for t in ([types] if isinstance(types, str) else types)):
            return False
    if "minimum" in schema and isinstance(value, (int, float)) and value < schema["minimum"]:
        return False
    if isinstance(value, dict):
        if any(k not in value for k in schema.get("required", [])):
            return False
        for k, s in schema.get("properties", {}).items():
            if k in value and not _conforms(value[k], s, root):
                return False
    if isinstance(value, list) and isinstance(schema.get("items"), dict):
        return all(_conforms(v, schema["items"], root) for v in value)
    return True


def _exact(what: str, body: bytes, used: int | None) -> None:
    if used != len(body):
        raise _Damage(f"the {what} record's {len(body)} bytes do not parse as one")


def _strings(body: bytes, count: int) -> int | None:
    """Bytes used by ``count`` length-prefixed UTF-8 strings at the start of ``body``."""
    at = 0
    for _ in range(count):
        if at + 4 > len(body):
            return None
        (n,) = struct.unpack_from("<I", body, at)
        try:
            body[at + 4: at + 4 + n].decode("utf-8")
        except UnicodeDecodeError:
            return None
        at += 4 + n
    return at


class _Walk:
    """The records accepted so far by one pass over a file; mirrors the Rust reader
    (``rfx_core::record::RunLog``) rule for rule, so both keep the same records."""

    def __init__(self, path: Path):
        self.path = path
        self.schemas: dict[int, tuple] = {}
        self.channels: dict[int, tuple[str, int]] = {}
        self.json_schemas: dict[int, dict | None] = {}
        self.topics: dict[str, list[dict]] = {}
        self.models: list[dict] = []
        self.metrics: list[dict] = []
        self.chunks = 0
        self.data_end: int | None = None

    @property
    def episodes(self) -> int:
        return min(len(self.models), len(self.metrics))

    def data_section(self, data: bytes) -> Stopped | None:
        """Reads the data section up to its data end record, accepting each verified chunk;
        returns where it stopped early, if it did."""
        at, first = len(_MAGIC), True
        while True:
            rest = len(data) - at

            def stop(record: str, reason: str, cause: str = "ends") -> Stopped:
                return Stopped(at, record, self.chunks, self.episodes, cause, reason)

            if rest == 0:
                return stop("end of file",
                            "the file ends without a data end record: the writer did not finish")
            if rest < 9:
                return stop("end of file", f"the file ends inside a record's opcode and length "
                                           f"({rest} of 9 bytes)")
            opcode, length = struct.unpack_from("<BQ", data, at)
            name = _NAMES.get(opcode, "unknown")
            if length > rest - 9:
                return stop(name, f"the {name} record needs {length} bytes, the file has "
                                  f"{rest - 9} after its opcode and length")
            body = data[at + 9: at + 9 + length]
            try:
                if first:
                    if opcode != _HEADER:
                        raise _Damage(f"the first record is a {name} record, not the header")
                    _exact("header", body, _strings(body, 2))
                elif opcode == _CHUNK:
                    self._accept(self._chunk(body))
                elif opcode == _MESSAGE_INDEX:
                    used = None
                    if len(body) >= 6:
                        (n,) = struct.unpack_from("<I", body, 2)
                        used = 6 + n if n % 16 == 0 else None
                    _exact("message index", body, used)
                elif opcode == _DATA_END:
                    crc = struct.unpack_from("<I", body)[0] if len(body) == 4 else 0
                    _exact("data end", body, 4 if crc != 0 else None)
                    self.data_end = at
                    return None
                else:
                    raise _Damage(f"a {name} record (opcode {opcode:#04x}) in the data section, "
                                  "where rfx writes only its header, chunks and their message "
                                  "indexes")
            except _Damage as d:
                return stop(name, str(d), d.cause)
            first = False
            at += 9 + length

    def _chunk(self, body: bytes):
        """Verifies one chunk record's body and returns what it adds; raises :class:`_Damage`."""
        from mcap.records import Channel, Chunk, Message, Schema
        from mcap.stream_reader import CRCValidationError, get_chunk_data_stream

        if len(body) < 32:
            raise _Damage("the chunk header does not parse: it is cut short")
        start, end, size, crc, clen = struct.unpack_from("<QQQII", body)
        if 40 + clen > len(body):
            raise _Damage("the chunk header does not parse: its compression name is too long")
        (csize,) = struct.unpack_from("<Q", body, 32 + clen)
        if 40 + clen + csize != len(body):
            raise _Damage(f"the chunk record is {len(body)} bytes, its header says "
                          f"{40 + clen} + {csize}")
        if crc == 0:
            raise _Damage("the chunk has no CRC, so it cannot be verified", "no-crc")
        try:
            compression = body[32: 32 + clen].decode("utf-8")
        except UnicodeDecodeError as e:
            raise _Damage(f"the chunk header does not parse: {e}") from None
        if size > _RECORD_LIMIT:
            raise _Damage(f"the chunk does not decompress or decode: {size} bytes is too large")
        chunk = Chunk(compression=compression, data=body[40 + clen:], message_start_time=start,
                      message_end_time=end, uncompressed_crc=crc, uncompressed_size=size)
        # mcap decompresses the chunk and checks its CRC before any record is parsed.
        try:
            stream, n = get_chunk_data_stream(chunk, validate_crc=True)
        except CRCValidationError as e:
            raise _Damage(f"CRC mismatch: the chunk stores {e.expected:#010x}, its records hash "
                          f"to {e.actual:#010x}", "chunk-crc") from None
        except Exception as e:  # zstandard and lz4 raise their own types
            raise _Damage(f"the chunk does not decompress or decode: {e}") from None
        if n != size:
            raise _Damage(f"the chunk does not decompress or decode: {n} bytes, its header says "
                          f"{size}")
        schemas: dict[int, tuple] = {}
        channels: dict[int, tuple[str, int]] = {}
        messages: list[tuple[str, dict]] = []
        models: list[dict] = []
        metrics: list[dict] = []
        times: list[int] = []
        i = 0
        while stream.count < n:
            try:
                opcode, length = stream.read1(), stream.read8()
                before = stream.count
                if opcode == 0x03:
                    record = Schema.read(stream)
                elif opcode == 0x04:
                    record = Channel.read(stream)
                elif opcode == 0x05:
                    if length < 22:
                        raise _Damage(f"record {i} of the chunk is shorter than a message header")
                    record = Message.read(stream, length)
                else:
                    raise _Damage(f"record {i} of the chunk is a {_NAMES.get(opcode, 'unknown')} "
                                  "record")
                if stream.count - before != length:
                    raise _Damage(f"record {i} of the chunk is not its stated length")
            except _Damage:
                raise
            except Exception as e:
                raise _Damage(f"the chunk does not decompress or decode: {e}") from None
            if isinstance(record, Schema):
                schema = (record.name, record.encoding, record.data)
                known = self.schemas.get(record.id, schemas.get(record.id))
                if record.id == 0 or (known is not None and known != schema):
                    raise _Damage(f"schema {record.id} (record {i} of the chunk) is 0 or redefined")
                schemas[record.id] = schema
            elif isinstance(record, Channel):
                version = record.metadata.get("rfx_schema_version")
                if version is not None and (not version.isdigit() or int(version) > SCHEMA_VERSION):
                    raise LogError(f"{self.path}: log schema version {version}; this rfx reads "
                                   f"up to {SCHEMA_VERSION}: upgrade rfx")
                channel = (record.topic, record.schema_id)
                known = self.channels.get(record.id, channels.get(record.id))
                schema_known = (record.schema_id == 0 or record.schema_id in self.schemas
                                or record.schema_id in schemas)
                if not schema_known or (known is not None and known != channel):
                    raise _Damage(f"channel {record.id} (record {i} of the chunk) has an unknown "
                                  "schema or is redefined")
                channels[record.id] = channel
            else:
                channel = self.channels.get(record.channel_id, channels.get(record.channel_id))
                if channel is None:
                    raise _Damage(f"message {record.sequence} (record {i} of the chunk) is on "
                                  f"unknown channel {record.channel_id}")
                topic = channel[0]
                try:
                    value = json.loads(record.data)
                except (ValueError, UnicodeDecodeError) as e:
                    raise _Damage(
                        f"message {record.sequence} on {topic} is not JSON: {e}") from None
                if topic in ("/model", "/metrics"):
                    stored = self.schemas.get(channel[1], schemas.get(channel[1]))
                    root = json.loads(stored[2]) if stored and stored[2] else {}
                    if not _conforms(value, root, root):
                        raise _Damage(f"message {record.sequence}: not a valid {topic} message")
                    (models if topic == "/model" else metrics).append(value)
                times.append(record.log_time)
                messages.append((topic, value))
            i += 1
        # The header's time range is outside the CRC: it must match the messages it covers.
        if times and (start, end) != (min(times), max(times)):
            raise _Damage(f"the chunk header's time range {start}..{end} ns is not its messages' "
                          f"{min(times)}..{max(times)} ns")
        for f, m in zip(self.models + models, self.metrics + metrics):
            if f["episode"] != m["episode"]:
                raise _Damage(f"/model of episode {f['episode']} is paired with /metrics of "
                              f"episode {m['episode']}")
        return schemas, channels, messages, models, metrics

    def _accept(self, content) -> None:
        schemas, channels, messages, models, metrics = content
        self.schemas.update(schemas)
        self.channels.update(channels)
        for topic, value in messages:
            self.topics.setdefault(topic, []).append(value)
        self.models += models
        self.metrics += metrics
        self.chunks += 1


def _whole_file_crcs(data: bytes, data_end: int) -> str | None:
    """What is wrong with a finished file's data-section and summary CRCs, its summary's
    framing, its footer and its end magic (rfx writes both CRCs, so both must be there)."""
    footer = len(data) - len(_MAGIC) - 29
    if footer < data_end + 13 or struct.unpack_from("<BQ", data, footer) != (_FOOTER, 20):
        return "no footer before the end magic"
    _, _, summary_crc = struct.unpack_from("<QQI", data, footer + 9)
    (data_crc,) = struct.unpack_from("<I", data, data_end + 9)
    if zlib.crc32(data[:data_end]) != data_crc:
        return "the data section does not match its CRC"
    at = data_end + 13
    while at < footer:
        (length,) = struct.unpack_from("<Q", data, at + 1) if at + 9 <= footer else (None,)
        if length is None or at + 9 + length > footer:
            return f"the summary record at byte {at} does not end before the footer"
        at += 9 + length
    summary = data[data_end + 13: footer + 25]  # through the footer's summary_offset_start
    if at != footer or summary_crc == 0 or zlib.crc32(summary) != summary_crc:
        return "the summary does not match its CRC"
    return None


def _read(path: Path, recover: bool) -> tuple[_Walk, Stopped | None, bool]:
    data = path.read_bytes()
    if not data.startswith(_MAGIC):
        raise LogError(f"{path}: not an MCAP file")
    finished = len(data) >= 2 * len(_MAGIC) and data.endswith(_MAGIC)
    if not finished and not recover:
        raise LogError(f"{path}: truncated (the writer did not finish); use recover=True")
    walk = _Walk(path)
    stopped = walk.data_section(data)
    if stopped is not None and (not recover or walk.chunks == 0):
        if stopped.cause == "ends" and not finished:
            kind, hint = "truncated", ""
        elif recover:
            kind, hint = "corrupt", ": nothing before it to recover"
        else:
            kind, hint = "corrupt", "; recover=True reads the records before it"
        raise LogError(f"{path}: {kind}: {stopped.place()}: {stopped.reason}{hint}")
    if stopped is None and not recover and walk.data_end is not None:
        wrong = _whole_file_crcs(data, walk.data_end)
        if wrong:
            raise LogError(f"{path}: corrupt: {wrong}")
    return walk, stopped, finished


def load(path: str | Path, *, recover: bool = False) -> Run:
    """Reads a run log. ``recover=True`` also reads a damaged or unfinished (crashed) run's
    log: the chunks up to the first record that fails its verification, with
    :attr:`Run.stopped` saying where and why reading stopped."""
    path = Path(path)
    if recover and not path.exists():
        part = path.with_name(path.name + ".part")
        if part.exists():
            path = part
    if not path.exists():
        raise LogError(f"{path}: no such file")
    walk, stopped, finished = _read(path, recover)
    run = Run(path=path, header={}, channels=walk.topics, complete=finished and stopped is None,
              stopped=stopped)
    configs = run.messages("/run/config")
    if not configs:
        raise LogError(f"{path}: no /run/config message: not an rfx run log")
    run.header = configs[0]
    version = run.header.get("schema_version")
    if not isinstance(version, int) or version > SCHEMA_VERSION:
        raise LogError(f"{path}: log schema version {version}; this rfx reads up to "
                       f"{SCHEMA_VERSION}")
    # Episodes are complete when both their /model and /metrics messages arrived.
    n = walk.episodes
    run.channels["/model"] = run.messages("/model")[:n]
    run.channels["/metrics"] = run.messages("/metrics")[:n]
    return run
