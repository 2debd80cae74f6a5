"""RunLog: the loop's side of the run log, and the writer thread behind it.

The loop calls :meth:`RunLog.record` once per tick. That call only appends the tick and the
values to a Python list (about a quarter of a microsecond); every ``batch_ticks`` ticks, or
when the writer asks for it, the list is handed to a bounded queue. A writer thread turns the
batches into NumPy arrays, encodes them as MCAP messages and writes one chunk every
``flush_interval_s`` of wall time. No disk I/O ever happens in the loop thread.

Crash safety: shortly (5 ms) before each flush is due the writer asks the loop to hand over its
partial batches, and flushes as soon as they have come, so at every flush everything passed to
``record()`` more than about ``flush_interval_s`` + 5 ms earlier is in the file (one ``write()``,
already in the kernel). The hand-over is the loop's record stage, so the flush runs right after
it, in the time the loop waits for its next tick, not inside a tick.
A SIGKILL therefore loses at most ~60 ms of ticks with the default 50 ms interval. (Power
loss is a different matter: ``fsync_interval_s`` bounds what the disk may not yet hold.)

When the writer cannot keep up (the queue is full), ``overflow`` decides:

- ``"block"`` (default; right for lockstep): the loop waits for room up to
  ``block_timeout_s``, then :class:`~hil.errors.LogOverflowError` is raised from
  ``record()``. Lockstep just slows down to the writer's pace; a dead disk becomes an error.
- ``"drop"`` (for real time, where waiting would break the period): the batch is dropped,
  counted in :attr:`RunLog.dropped`, and reported as a ``log_overflow`` event (tick range and
  count) and in the summary. Nothing is lost silently.

An exception in the writer thread (disk full, unconvertible values) is raised as
:class:`~hil.errors.LogError` from the next ``record()`` hand-over and from ``close()``; what was
written before it stays readable (:func:`hil.log.read_log` reads up to a truncated tail). A run
ends on it with exit code 5 (``EXIT_LOG``), outputs safe first.
"""

from __future__ import annotations

import collections
import datetime as _dt
import math
import queue
import struct
import threading
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import yaml

import hil
from hil.errors import LogError, LogOverflowError
from hil.log.layout import (
    FORMAT_NAME,
    FORMAT_VERSION,
    LEVELS,
    SUMMARY_METADATA,
    RowLayout,
    event_message,
    level_of,
    to_json,
    write_preamble,
)
from hil.log.mcapfile import COMPRESSIONS, McapFile, message_records

__all__ = ["RunLog", "OVERFLOW_POLICIES"]

OVERFLOW_POLICIES = ("block", "drop")

_SIGNALS = 0
_TIMING = 1
_STOP = object()
_MAX_PENDING_EVENTS = 10_000
_MAX_CHUNK_TICKS = 20_000  # flush early past this many pending rows (bounds chunk size)


class RunLog:
    """A crash-safe per-tick log of one run, written as MCAP by a background thread.

    path:             file to create (``<run dir>/log.mcap``, see ``LOG_FILENAME``)
    columns:          names of the deterministic per-tick signals, in ``record()`` order
    timing_columns:   names of the wall-clock figures, in ``record_timing()`` order
    metadata:         run metadata. ``config`` (the resolved config: YAML/JSON text, or a
                      mapping that is dumped as YAML), ``seed`` (int or None), ``version``
                      (default ``hil.__version__``); any other key is kept as JSON.
    period_s:         tick period T_s (s); message time of tick k is k·T_s
    flush_interval_s: wall time between flushes to disk (s); bounds what a SIGKILL loses
    batch_ticks:      ticks per hand-over from the loop thread at most
    queue_ticks:      queue capacity in ticks of each stream (``queue_ticks // batch_ticks``
                      batches of signals, as many of timing)
    overflow:         ``"block"`` or ``"drop"``, see the module docstring
    block_timeout_s:  longest wait for queue room under ``"block"`` before LogOverflowError
    compression:      chunk compression, ``"zstd"``, ``"lz4"`` or ``"none"``
    fsync_interval_s: fsync the file at most this often (s); None never (SIGKILL-safe anyway)
    monotonic:        the clock of the flush schedule (s; time.monotonic), for tests

    The file, its header and all metadata are written by the constructor (so a bad path fails
    here, and a log killed at any later point still says what run it was). ``start()`` starts
    the writer thread; ``close()`` drains, writes the summary and the MCAP index, and joins.
    Use from one loop thread; ``event()`` may also be called from other threads.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        columns: Sequence[str],
        timing_columns: Sequence[str] = (),
        metadata: Mapping[str, Any],
        period_s: float = 0.001,
        flush_interval_s: float = 0.05,
        batch_ticks: int = 100,
        queue_ticks: int = 10_000,
        overflow: str = "block",
        block_timeout_s: float = 1.0,
        compression: str = "zstd",
        fsync_interval_s: float | None = 1.0,
        monotonic: Callable[[], float] = time.monotonic,
    ):
        if not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be > 0, got {flush_interval_s!r}")
        if batch_ticks < 1 or queue_ticks < batch_ticks:
            raise ValueError(
                f"need 1 <= batch_ticks <= queue_ticks, got {batch_ticks} and {queue_ticks}"
            )
        if overflow not in OVERFLOW_POLICIES:
            raise ValueError(f"overflow must be one of {OVERFLOW_POLICIES}, got {overflow!r}")
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
        self.path = Path(path)
        self._monotonic = monotonic  # the writer's flush schedule (s); injected in tests
        self.period_s = float(period_s)
        self._period_ns = int(round(period_s * 1e9))
        if self._period_ns < 1:
            raise ValueError(f"period_s must be at least 1 ns, got {period_s!r}")
        self._signals = RowLayout.build(columns, "Signals")
        self._timing = RowLayout.build(timing_columns, "Timing") if timing_columns else None
        self._ncols = len(self._signals.columns)
        self._pack_signals = struct.Struct(f"<{self._ncols}d").pack
        self._pack_timing = struct.Struct(f"<{len(timing_columns)}d").pack
        self._ntiming = len(self._timing.columns) if self._timing else -1  # -1: none declared
        self._batch = int(batch_ticks)
        self._overflow = overflow
        self._block_timeout_s = float(block_timeout_s)
        self._flush_interval_s = float(flush_interval_s)
        self._fsync_interval_s = fsync_interval_s

        # Loop-thread state.
        self._sig_ticks: list[int] = []
        self._sig_rows: list[Any] = []
        self._tim_ticks: list[int] = []
        self._tim_rows: list[Any] = []
        self._want_sig = False  # set by the writer: hand over the partial batch
        self._want_tim = False
        self._closed = False
        self._dropped = {"signals": 0, "timing": 0}
        self._drop_range: dict[str, list[int]] = {}  # stream -> [count, first, last] unreported

        # Shared state.
        streams = 2 if self._timing is not None else 1
        self._queue: queue.Queue = queue.Queue(maxsize=streams * (int(queue_ticks) // self._batch))
        self._events: collections.deque = collections.deque()
        self._events_dropped = 0
        self._listeners: list = []
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._summary: Mapping[str, Any] | None = None

        # Writer-thread state.
        self._stats = {"signals": 0, "timing": 0, "events": 0, "chunks": 0, "max_queue": 0}
        self._first_tick: int | None = None
        self._last_tick: int | None = None
        self._busy_s = 0.0  # wall time spent converting and writing (includes GIL waits)
        self._cpu_s = 0.0  # CPU time of the writer thread

        self._wall_start_ns = time.time_ns()
        run, config_text = self._run_record(metadata)
        try:
            self._file = McapFile(self.path, compression=compression, library=_library())
        except OSError as exc:
            raise LogError(f"{self.path}: cannot create the log: {exc.strerror or exc}") from None
        try:
            self._channels = write_preamble(self._file, run, config_text, self._signals, self._timing)
        except OSError as exc:
            self._file.close()
            raise LogError(f"{self.path}: cannot write the log: {exc.strerror or exc}") from None
        except BaseException:
            self._file.close()
            raise

    # ---------------------------------------------------------------- loop thread

    @property
    def columns(self) -> tuple[str, ...]:
        return self._signals.columns

    @property
    def timing_columns(self) -> tuple[str, ...]:
        return self._timing.columns if self._timing else ()

    @property
    def dropped(self) -> int:
        """Signal ticks that could not be queued (0 in a normal run)."""
        return self._dropped["signals"]

    def start(self) -> None:
        """Start the writer thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="hil-log-writer", daemon=True)
            self._thread.start()

    @property
    def thread_id(self) -> int | None:
        """The writer thread's native id (for scheduling it), once started."""
        return self._thread.native_id if self._thread is not None else None

    def record(self, tick: int, values: Sequence[float]) -> None:
        """Record the signals of ``tick`` (>= 0, increasing), one float per column.

        Never touches the disk. A tuple of floats is the cheapest ``values``; a list, an
        ndarray or any other sequence is copied. Raises ValueError on a wrong length,
        LogError if the writer has failed or the log is closed, LogOverflowError under
        ``overflow="block"`` when the writer is stuck.
        """
        if type(values) is not tuple:
            values = values.tolist() if type(values) is np.ndarray else tuple(values)
        if len(values) != self._ncols:
            self._bad_row("record", values, self._ncols)
        self._sig_ticks.append(tick)
        self._sig_rows.append(values)
        if len(self._sig_ticks) >= self._batch or self._want_sig:
            self._want_sig = False
            ticks, rows = self._sig_ticks, self._sig_rows
            self._sig_ticks, self._sig_rows = [], []
            self._put(_SIGNALS, ticks, rows)

    def record_timing(self, tick: int, values: Sequence[float]) -> None:
        """Record the wall-clock figures of ``tick``, one float per timing column."""
        if type(values) is not tuple:
            values = values.tolist() if type(values) is np.ndarray else tuple(values)
        if len(values) != self._ntiming:
            self._bad_row("record_timing", values, self._ntiming)
        self._tim_ticks.append(tick)
        self._tim_rows.append(values)
        if len(self._tim_ticks) >= self._batch or self._want_tim:
            self._want_tim = False
            ticks, rows = self._tim_ticks, self._tim_rows
            self._tim_ticks, self._tim_rows = [], []
            self._put(_TIMING, ticks, rows)

    def event(self, tick: int, kind: str, text: str, **fields: Any) -> None:
        """Log an event of ``tick``: ``kind`` is a short word (``start``, ``stop``, ``fault``,
        ...), ``text`` a sentence for people, ``fields`` JSON-able details. The level shown
        in Foxglove's Log panel follows the kind (faults are errors) unless ``level=`` (one
        of debug, info, warning, error, fatal) is given. Thread-safe; never blocks."""
        if self._closed:
            raise LogError(f"{self.path}: event() after close()")
        level = fields.pop("level", None) or level_of(kind)
        if level not in LEVELS:
            raise ValueError(f"level must be one of {tuple(LEVELS)}, got {level!r}")
        if len(self._events) >= _MAX_PENDING_EVENTS:
            self._events_dropped += 1
            return
        event = (int(tick), str(kind), str(text), level, fields)
        self._events.append(event)
        for listener in self._listeners:
            try:
                listener(*event)
            except Exception:  # a live viewer never costs the log an event
                pass

    def add_event_listener(self, listener) -> None:
        """Call ``listener(tick, kind, text, level, fields)`` with every event logged from now on,
        on the thread that logs it (the live Foxglove server's ``/events``); it must not block."""
        self._listeners.append(listener)

    def close(self, *, summary: Mapping[str, Any] | None = None, timeout_s: float = 10.0) -> None:
        """Hand over what is pending, write the summary and the MCAP index, join the writer.

        ``summary`` (JSON-able) is stored in the log next to the writer's own statistics.
        Idempotent. Raises LogError if the writer failed or did not finish in ``timeout_s``.
        """
        if self._closed:
            return
        self._closed = True
        self._ncols = self._ntiming = -1  # any later record() fails its length check
        self._summary = summary
        self.start()  # a writer that was never started still drains the queue and finishes
        try:
            if self._sig_ticks:
                self._put(_SIGNALS, self._sig_ticks, self._sig_rows)
            if self._tim_ticks:
                self._put(_TIMING, self._tim_ticks, self._tim_rows)
        finally:
            self._sig_ticks, self._sig_rows, self._tim_ticks, self._tim_rows = [], [], [], []
            self._report_drops()
            if self._error is None:  # a failed writer no longer drains the queue
                try:
                    self._queue.put(_STOP, timeout=timeout_s)
                except queue.Full:
                    pass
            self._thread.join(timeout_s)
        if self._thread.is_alive():
            raise LogError(f"{self.path}: log writer did not finish within {timeout_s} s")
        if self._error is not None:
            raise LogError(f"{self.path}: log writer failed: {self._error}") from self._error

    def __enter__(self) -> "RunLog":
        self.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def _bad_row(self, method: str, values, expected: int):
        if self._closed:
            raise LogError(f"{self.path}: {method}() after close()")
        if expected < 0:
            raise ValueError(f"{method}(): this log was opened without timing_columns")
        raise ValueError(f"{method}(): expected {expected} values, got {len(values)}")

    def _put(self, kind: int, ticks: list, rows: list) -> None:
        if self._error is not None:
            raise LogError(f"{self.path}: log writer failed: {self._error}") from self._error
        item = (kind, ticks, rows)
        stream = "signals" if kind == _SIGNALS else "timing"
        if self._overflow == "block":
            try:
                self._queue.put(item, timeout=self._block_timeout_s)
            except queue.Full:
                self._count_drop(stream, ticks)
                self._report_drops()
                raise LogOverflowError(
                    f"{self.path}: log writer fell behind: queue full for {self._block_timeout_s} s "
                    f"at tick {ticks[0]} (disk too slow or writer stalled); "
                    f"{len(ticks)} {stream} ticks not logged"
                ) from None
        else:
            try:
                self._queue.put_nowait(item)
            except queue.Full:
                self._count_drop(stream, ticks)
                return
            if self._drop_range:
                self._report_drops()

    def _count_drop(self, stream: str, ticks: list) -> None:
        self._dropped[stream] += len(ticks)
        rng = self._drop_range.get(stream)
        if rng is None:
            self._drop_range[stream] = [len(ticks), ticks[0], ticks[-1]]
        else:
            rng[0] += len(ticks)
            rng[2] = ticks[-1]

    def _report_drops(self) -> None:
        for stream, (count, first, last) in self._drop_range.items():
            self._events.append(
                (
                    int(first),
                    "log_overflow",
                    f"log writer fell behind: {count} {stream} ticks dropped ({first}..{last})",
                    "warning",
                    {"stream": stream, "dropped": count, "first_tick": first, "last_tick": last},
                )
            )
        self._drop_range.clear()

    # ---------------------------------------------------------------- preamble

    def _run_record(self, metadata: Mapping[str, Any]) -> tuple[dict[str, Any], str | None]:
        meta = dict(metadata)
        config = meta.pop("config", None)
        run: dict[str, Any] = {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "version": meta.pop("version", hil.__version__),
            "seed": meta.pop("seed", None),
            "period_s": self.period_s,
            "columns": list(self.columns),
            "timing_columns": list(self.timing_columns),
            "start_wall_time": _dt.datetime.fromtimestamp(
                self._wall_start_ns / 1e9, tz=_dt.timezone.utc
            ).isoformat(),
            "start_wall_time_ns": self._wall_start_ns,
        }
        for key, value in meta.items():
            if key in run:
                raise ValueError(f"metadata key {key!r} is reserved by the log")
            run[key] = value
        config_text = None
        if config is not None:
            config_text = config if isinstance(config, str) else yaml.safe_dump(
                _plain_mapping(config), sort_keys=False, allow_unicode=True
            )
        return run, config_text

    # ---------------------------------------------------------------- writer thread

    def _run(self) -> None:
        try:
            self._write_loop()
        except BaseException as exc:  # reported to the loop at its next hand-over
            self._error = exc
            self._file.close()

    def _write_loop(self) -> None:
        interval = self._flush_interval_s
        grace = min(0.005, interval / 4)  # ask for partial batches this long before a flush
        pending: dict[int, list] = {_SIGNALS: [], _TIMING: []}
        n_pending = 0
        monotonic = self._monotonic
        now = monotonic()
        next_flush = now + interval
        next_fsync = now + (self._fsync_interval_s or math.inf)
        requested = False
        awaiting: set[int] = set()  # the streams whose partial batches were asked for, not yet come
        cpu0 = time.thread_time()
        while True:
            now = monotonic()
            if now >= next_flush or n_pending >= _MAX_CHUNK_TICKS:
                self._flush(pending)
                n_pending = 0
                if self._fsync_interval_s is not None and now >= next_fsync:
                    self._file.fsync()
                    next_fsync = now + self._fsync_interval_s
                next_flush = now + interval
                requested = False
                awaiting.clear()
                continue
            if not requested and now >= next_flush - grace:
                # only the streams the loop holds rows of: before tick 0 (the writer starts
                # before the warm-up) a request would make tick 0 hand over a batch of one, its
                # costliest part
                awaiting = {kind for kind, rows in ((_SIGNALS, self._sig_ticks), (_TIMING, self._tim_ticks)) if rows}
                self._want_sig, self._want_tim = _SIGNALS in awaiting, _TIMING in awaiting
                requested = True
            wake = next_flush if requested else next_flush - grace
            try:
                item = self._queue.get(timeout=max(0.0, wake - now))
            except queue.Empty:
                continue
            if item is _STOP:
                break
            self._stats["max_queue"] = max(self._stats["max_queue"], self._queue.qsize() + 1)
            t0 = time.perf_counter()
            kind, ticks, rows = item
            pending[kind].append(self._convert(kind, ticks, rows))
            n_pending += len(ticks)
            self._busy_s += time.perf_counter() - t0
            if awaiting and kind in awaiting:
                awaiting.discard(kind)
                if not awaiting:
                    # every partial batch asked for is here: flush now, right after the loop's
                    # record stage handed the last one over, in the loop's idle time (on the
                    # timer the flush held the interpreter inside a tick 1 time in 3)
                    next_flush = now
        while True:  # close() queued everything before _STOP; nothing should be left
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if item is not _STOP:
                kind, ticks, rows = item
                pending[kind].append(self._convert(kind, ticks, rows))
        self._flush(pending)
        self._cpu_s = time.thread_time() - cpu0
        self._file.add_metadata(
            SUMMARY_METADATA,
            {"summary": to_json(self._summary), "log": to_json(self._log_stats())},
        )
        self._file.finish(fsync=self._fsync_interval_s is not None)

    def _convert(self, kind: int, ticks: list, rows: list) -> tuple[np.ndarray, np.ndarray]:
        # struct packs a row of Python floats 2-3x faster than np.array() converts a list of
        # tuples, and this runs with the GIL held, in competition with the loop.
        pack = self._pack_signals if kind == _SIGNALS else self._pack_timing
        try:
            t = np.array(ticks, dtype=np.int64)
            v = np.frombuffer(b"".join([pack(*row) for row in rows]), dtype=np.float64)
        except (TypeError, ValueError, OverflowError, struct.error) as exc:
            raise LogError(
                f"ticks {ticks[0]}..{ticks[-1]}: values must be numbers ({exc})"
            ) from None
        if t.ndim != 1 or (len(t) and t.min() < 0):
            raise LogError(f"ticks {ticks[0]}..{ticks[-1]}: ticks must be integers >= 0")
        if kind == _SIGNALS:
            self._first_tick = int(t[0]) if self._first_tick is None else self._first_tick
            self._last_tick = int(t[-1])
        return t, v.reshape(len(t), -1)

    def _flush(self, pending: dict[int, list]) -> None:
        t0 = time.perf_counter()
        parts = []
        for kind, layout, channel, stat in (
            (_SIGNALS, self._signals, self._channels.signals, "signals"),
            (_TIMING, self._timing, self._channels.timing, "timing"),
        ):
            blocks = pending[kind]
            if not blocks:
                continue
            ticks = np.concatenate([b[0] for b in blocks])
            values = np.concatenate([b[1] for b in blocks])
            parts.append(layout.part(channel, ticks, values, self._period_ns))
            self._stats[stat] += len(ticks)
            blocks.clear()
        events = []
        while self._events:
            events.append(self._events.popleft())
        if events:
            messages = [event_message(*e, self._period_ns) for e in events]
            parts.append(message_records(self._channels.events, messages))
            self._stats["events"] += len(events)
        if parts:
            self._file.write_chunk(parts)
            self._stats["chunks"] += 1
        self._busy_s += time.perf_counter() - t0

    def _log_stats(self) -> dict[str, Any]:
        return {
            "ticks": self._stats["signals"],
            "timing_ticks": self._stats["timing"],
            "events": self._stats["events"],
            "first_tick": self._first_tick,
            "last_tick": self._last_tick,
            "dropped": self._dropped["signals"],
            "dropped_timing": self._dropped["timing"],
            "events_dropped": self._events_dropped,
            "chunks": self._stats["chunks"],
            "max_queue_batches": self._stats["max_queue"],
            "queue_batches": self._queue.maxsize,
            "writer_busy_s": round(self._busy_s, 6),
            "writer_cpu_s": round(self._cpu_s, 6),
            "wall_duration_s": round((time.time_ns() - self._wall_start_ns) / 1e9, 6),
            "flush_interval_s": self._flush_interval_s,
        }


def _plain_mapping(obj: Any) -> Any:
    """Plain dicts/lists for yaml.safe_dump (pydantic models are dumped first)."""
    if hasattr(obj, "model_dump"):
        obj = obj.model_dump(mode="json")
    if isinstance(obj, Mapping):
        return {str(k): _plain_mapping(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain_mapping(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _library() -> str:
    return f"pneuhil {hil.__version__} (hil.log)"
