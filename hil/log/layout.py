"""What a run log holds and how it is laid out: topics, metadata records, per-tick message layout.

A run log is an MCAP file (https://mcap.dev) with three channels:

- ``/signals``: one message per tick with the deterministic signals (reference, measured and
  estimated signals, pressures, controller output, valve commands, controller internals).
- ``/timing``: one message per tick with wall-clock figures (compute time, period error, ...),
  kept apart so that two lockstep runs of one config give bit-identical ``/signals``.
- ``/events``: start, stop reason, faults, overflow reports, as JSON ``foxglove.Log`` messages.

Per-tick messages are ROS 2 CDR (schema encoding ``ros2msg``, message encoding ``cdr``), which
Foxglove and PlotJuggler decode without ROS installed. A message is the 4-byte CDR
little-endian encapsulation header, an ``int64 tick`` and one ``float64`` per column: every
field is 8 bytes and 8-aligned, so a message has a fixed size and a whole batch of ticks is
one NumPy structured array. A column name ``valve1/command_v`` becomes the nested field
``valve1.command_v``; each path segment is mapped to a valid ROS 2 field name (lower case,
``[a-z][a-z0-9_]*``, no double or trailing underscore). The original names, in the caller's
order, are kept in the channel metadata, and the reader uses those.

The message time (log and publish time) is the tick time ``tick · T_s`` in nanoseconds from the
start of the run, and the message sequence is the tick (mod 2^32): both deterministic.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from hil.log.mcapfile import ChunkPart, McapFile

__all__ = [
    "LOG_FILENAME",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "SIGNALS_TOPIC",
    "TIMING_TOPIC",
    "EVENTS_TOPIC",
    "RUN_METADATA",
    "CONFIG_METADATA",
    "SUMMARY_METADATA",
    "OP_MESSAGE",
    "CDR_LE_HEADER",
    "EVENT_SCHEMA_NAME",
    "EVENT_SCHEMA",
    "event_payload",
    "LEVELS",
    "level_of",
    "RowLayout",
    "Channels",
    "write_preamble",
    "event_message",
    "record_dtype",
    "ros_field_name",
    "to_json",
]

LOG_FILENAME = "log.mcap"
"""File name of the log inside a run directory."""

FORMAT_NAME = "pneuhil-log"
FORMAT_VERSION = 1

SIGNALS_TOPIC = "/signals"
TIMING_TOPIC = "/timing"
EVENTS_TOPIC = "/events"

RUN_METADATA = "pneuhil.run"  # version, seed, period, columns, wall start time, caller's extras
CONFIG_METADATA = "pneuhil.config"  # the resolved config as text
SUMMARY_METADATA = "pneuhil.summary"  # written by close(): caller's summary and writer stats

OP_MESSAGE = 0x05
CDR_LE_HEADER = np.array([0x00, 0x01, 0x00, 0x00], dtype=np.uint8)  # CDR, little endian

_SCHEMA_PACKAGE = "pneuhil"
_SEPARATOR = "=" * 80
_RESERVED = "tick"

# foxglove.Log levels, so that /events shows in Foxglove's Log panel.
LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
_KIND_LEVELS = {
    "fault": "error",
    "error": "error",
    "safety": "error",
    "log_overflow": "warning",
    "overrun": "warning",
    "warning": "warning",
}

EVENT_SCHEMA_NAME = "foxglove.Log"
EVENT_SCHEMA = {
    "title": "foxglove.Log",
    "description": "A pneuhil run event (start, stop reason, fault, ...) as a foxglove.Log entry",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "description": "Tick time since the start of the run",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
        },
        "level": {"type": "integer", "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string", "description": "Human-readable text"},
        "name": {"type": "string", "description": "Event kind: start, stop, fault, log_overflow, ..."},
        "file": {"type": "string"},
        "line": {"type": "integer"},
        "tick": {"type": "integer", "description": "Tick the event belongs to"},
        "fields": {"type": "object", "description": "Structured details of the event"},
    },
}


def level_of(kind: str) -> str:
    """Default level of an event kind: faults are errors, overflow and overruns warnings."""
    return _KIND_LEVELS.get(kind, "info")


def to_json(obj: Any) -> str:
    """JSON text for metadata and events: NumPy scalars become numbers, non-finite floats
    become the strings ``"nan"``, ``"inf"``, ``"-inf"`` (JSON has no NaN), unknown objects
    their ``str()``."""
    return json.dumps(_plain(obj), separators=(",", ":"), allow_nan=False, default=str)


def _plain(obj: Any) -> Any:
    if isinstance(obj, float) or isinstance(obj, np.floating):
        x = float(obj)
        return x if math.isfinite(x) else repr(x)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [_plain(v) for v in obj.tolist()]
    return obj


def ros_field_name(segment: str) -> str:
    """A valid ROS 2 field name for one path segment of a column name.

    Lower case; characters outside ``[a-z0-9_]`` become ``_``; runs of ``_`` collapse and
    leading/trailing ones go; a name that does not start with a letter gets an ``f_`` prefix.
    ``"command_v" -> "command_v"``, ``"F_ext" -> "f_ext"``, ``"2nd" -> "f_2nd"``.
    """
    s = re.sub(r"[^a-z0-9_]", "_", segment.lower())
    s = re.sub(r"_+", "_", s).strip("_")
    if not s:
        return "f"
    if not s[0].isalpha():
        s = "f_" + s
    return s


def _type_suffix(field: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in field.split("_"))


@dataclass(frozen=True)
class RowLayout:
    """On-disk layout of one per-tick topic.

    columns:          names in the caller's order (the order of ``record()`` values)
    payload_columns:  names in message field order (columns grouped by path prefix)
    perm:             ``payload_columns[i] == columns[perm[i]]``
    schema_name:      ROS 2 type name of the message, e.g. ``pneuhil/msg/Signals``
    schema_text:      concatenated ``ros2msg`` definition (root type, then nested types)
    record_dtype:     packed NumPy dtype of one whole MCAP Message record for one tick
    """

    columns: tuple[str, ...]
    payload_columns: tuple[str, ...]
    perm: np.ndarray
    schema_name: str
    schema_text: str
    record_dtype: np.dtype

    @classmethod
    def build(cls, columns: Sequence[str], type_name: str) -> "RowLayout":
        """Lay out ``columns``; ValueError names the columns that cannot coexist."""
        columns = tuple(columns)
        if not columns:
            raise ValueError("a per-tick topic needs at least one column")
        tree = _column_tree(columns)
        sections: list[str] = []
        used_types = {type_name}

        def emit(node: dict, type_id: str, is_root: bool) -> None:
            lines = ["int64 tick"] if is_root else [f"MSG: {_SCHEMA_PACKAGE}/{type_id}"]
            nested: list[tuple[dict, str]] = []
            for field, child in node.items():
                if isinstance(child, dict):
                    sub = type_id + _type_suffix(field)
                    while sub in used_types:
                        sub += "X"
                    used_types.add(sub)
                    lines.append(f"{_SCHEMA_PACKAGE}/{sub} {field}")
                    nested.append((child, sub))
                else:
                    lines.append(f"float64 {field}")
            sections.append("\n".join(lines) + "\n")
            for child, sub in nested:
                emit(child, sub, False)

        emit(tree, type_name, True)
        # CDR lays nested structs out in place: the payload order is a depth-first walk.
        perm = _leaf_order(tree)
        text = f"\n{_SEPARATOR}\n".join(sections)
        return cls(
            columns=columns,
            payload_columns=tuple(columns[i] for i in perm),
            perm=np.asarray(perm, dtype=np.intp),
            schema_name=f"{_SCHEMA_PACKAGE}/msg/{type_name}",
            schema_text=text,
            record_dtype=record_dtype(len(columns)),
        )

    @property
    def record_size(self) -> int:
        """Bytes of one Message record (opcode and length prefix included)."""
        return self.record_dtype.itemsize

    def part(self, channel_id: int, ticks: np.ndarray, values: np.ndarray, period_ns: int) -> ChunkPart:
        """Message records for ``ticks`` (int64, shape (n,)) and ``values`` (float64, shape
        (n, len(columns)), caller's column order), ready for ``McapFile.write_chunk``."""
        n = len(ticks)
        rec = np.empty(n, dtype=self.record_dtype)
        rec["opcode"] = OP_MESSAGE
        rec["length"] = self.record_size - 9
        rec["channel"] = channel_id
        rec["sequence"] = (ticks & 0xFFFFFFFF).astype(np.uint32)
        log_times = ticks.astype(np.uint64) * np.uint64(period_ns)
        rec["log_time"] = log_times
        rec["publish_time"] = log_times
        rec["encapsulation"] = CDR_LE_HEADER
        rec["tick"] = ticks
        rec["values"] = values[:, self.perm]
        offsets = np.arange(n, dtype=np.uint64) * np.uint64(self.record_size)
        return ChunkPart(channel_id, rec.tobytes(), log_times, offsets)

    def channel_metadata(self) -> dict[str, str]:
        """Channel metadata that lets a reader map message fields back to column names."""
        return {
            "columns": json.dumps(list(self.columns)),
            "payload_columns": json.dumps(list(self.payload_columns)),
        }


@dataclass(frozen=True)
class Channels:
    """Channel ids of one log file (``timing`` is 0 when there are no timing columns)."""

    signals: int
    timing: int
    events: int


def write_preamble(
    file: McapFile,
    run: Mapping[str, Any],
    config_text: str | None,
    signals: RowLayout,
    timing: RowLayout | None,
) -> Channels:
    """Write what a log starts with: the run record (values as JSON), the config text, and
    the schemas and channels of ``/signals``, ``/timing`` (if any) and ``/events``."""
    file.add_metadata(RUN_METADATA, {str(k): to_json(v) for k, v in run.items()})
    if config_text is not None:
        file.add_metadata(CONFIG_METADATA, {"text": config_text, "format": "yaml"})
    sid = file.add_schema(signals.schema_name, "ros2msg", signals.schema_text.encode())
    sig = file.add_channel(SIGNALS_TOPIC, "cdr", sid, signals.channel_metadata())
    tim = 0
    if timing is not None:
        tid = file.add_schema(timing.schema_name, "ros2msg", timing.schema_text.encode())
        tim = file.add_channel(TIMING_TOPIC, "cdr", tid, timing.channel_metadata())
    eid = file.add_schema(EVENT_SCHEMA_NAME, "jsonschema", to_json(EVENT_SCHEMA).encode())
    return Channels(sig, tim, file.add_channel(EVENTS_TOPIC, "json", eid))


def event_message(
    tick: int, kind: str, text: str, level: str, fields: Mapping[str, Any], period_ns: int
) -> tuple[int, int, bytes]:
    """``(log_time_ns, sequence, JSON payload)`` of one event, as a ``foxglove.Log``."""
    log_time = max(int(tick), 0) * period_ns
    return log_time, int(tick), event_payload(tick, kind, text, level, fields, log_time)


def event_payload(tick: int, kind: str, text: str, level: str, fields: Mapping[str, Any], stamp_ns: int) -> bytes:
    """The JSON ``foxglove.Log`` of one event, stamped ``stamp_ns`` (the log: ns since the start of
    the run; the live Foxglove server: wall-clock ns, as its signals)."""
    body = {
        "timestamp": {"sec": stamp_ns // 1_000_000_000, "nsec": stamp_ns % 1_000_000_000},
        "level": LEVELS[level],
        "message": text,
        "name": kind,
        "file": "",
        "line": 0,
        "tick": int(tick),
        "fields": dict(fields),
    }
    return to_json(body).encode()


def record_dtype(n_values: int) -> np.dtype:
    """Packed dtype of one MCAP Message record carrying one tick of ``n_values`` floats."""
    return np.dtype(
        [
            ("opcode", "u1"),
            ("length", "<u8"),
            ("channel", "<u2"),
            ("sequence", "<u4"),
            ("log_time", "<u8"),
            ("publish_time", "<u8"),
            ("encapsulation", "u1", (4,)),
            ("tick", "<i8"),
            ("values", "<f8", (n_values,)),
        ]
    )


def _column_tree(columns: Sequence[str]) -> dict:
    """Nested dict field -> column index (leaf) or dict (group), in first-appearance order."""
    root: dict = {}
    owner: dict[tuple[str, ...], str] = {(_RESERVED,): "(the tick field)"}
    root[_RESERVED] = -1
    for index, name in enumerate(columns):
        if not isinstance(name, str) or not name:
            raise ValueError(f"column names must be non-empty strings, got {name!r}")
        parts = name.split("/")
        if any(not p for p in parts):
            raise ValueError(f"column {name!r}: empty path segment")
        fields = [ros_field_name(p) for p in parts]
        node, path = root, ()
        for field in fields[:-1]:
            path += (field,)
            child = node.get(field)
            if child is None:
                child = node[field] = {}
                owner[path] = name
            elif not isinstance(child, dict):
                raise ValueError(
                    f"columns {owner[path]!r} and {name!r} clash: {'/'.join(path)} would be "
                    "both a value and a group"
                )
            node = child
        path += (fields[-1],)
        if fields[-1] in node:
            what = "a group" if isinstance(node[fields[-1]], dict) else "a column"
            raise ValueError(
                f"column {name!r} maps to field {'.'.join(path)}, already taken by {what} "
                f"from {owner[path]!r}"
            )
        node[fields[-1]] = index
        owner[path] = name
    del root[_RESERVED]
    return root


def _leaf_order(node: dict) -> list[int]:
    out: list[int] = []
    for child in node.values():
        if isinstance(child, dict):
            out.extend(_leaf_order(child))
        else:
            out.append(child)
    return out
