"""Timing statistics of a run: streaming histograms of durations, the loop's counters, and the
time each stage of each tick takes.

All durations are integer nanoseconds on the monotonic clock; summaries are in µs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["DurationHistogram", "LoopStats", "StageTimes", "STAGES"]


class DurationHistogram:
    """A streaming histogram of durations in integer ns: exact counts, fixed memory (~0.5 MB).

    Bins are log-linear: one bin per nanosecond below 2048 ns, then 1024 bins per octave, so a
    value is known to within 1/2048 of itself (±0.5 µs at 1 ms, ±5 ns at 10 µs). ``min``,
    ``max``, ``mean`` and the count are exact; quantiles (nearest rank) are exact to that
    resolution and never outside [min, max]. Negative inputs are recorded as 0.
    """

    _SUB_BITS = 10
    _NBINS = (64 - _SUB_BITS) << _SUB_BITS

    __slots__ = ("counts", "n", "total", "min", "max")

    def __init__(self) -> None:
        self.counts = np.zeros(self._NBINS, dtype=np.int64)
        self.n = 0
        self.total = 0
        self.min = 0
        self.max = 0

    @classmethod
    def index(cls, v: int) -> int:
        """The bin of ``v`` ns (``v >= 0``)."""
        e = v.bit_length() - cls._SUB_BITS - 1
        if e <= 0:
            return v
        return (e << cls._SUB_BITS) + (v >> e)

    @classmethod
    def bin_range(cls, i: int) -> tuple[int, int]:
        """The integers ``[lo, hi]`` (ns) that fall in bin ``i``."""
        if i < 2 << cls._SUB_BITS:
            return i, i
        e = (i >> cls._SUB_BITS) - 1
        lo = (i - (e << cls._SUB_BITS)) << e
        return lo, lo + (1 << e) - 1

    def add(self, v: int) -> None:
        """Record one duration of ``v`` ns."""
        if v < 0:
            v = 0
        self.counts[self.index(v)] += 1
        if self.n == 0 or v < self.min:
            self.min = v
        if v > self.max:
            self.max = v
        self.n += 1
        self.total += v

    def add_many(self, values: np.ndarray) -> None:
        """Record every duration of the int64 array ``values`` (ns) at once (NumPy, vectorised)."""
        if values.size == 0:
            return
        v = np.maximum(values.astype(np.int64, copy=False), 0)
        # the bit length, exact below 2**53 ns (104 days): frexp's exponent of a positive integer
        e = np.frexp(v.astype(np.float64))[1].astype(np.int64) - self._SUB_BITS - 1
        idx = np.where(e <= 0, v, (np.maximum(e, 0) << self._SUB_BITS) + (v >> np.maximum(e, 0)))
        np.add.at(self.counts, idx, 1)
        lo, hi = int(v.min()), int(v.max())
        if self.n == 0 or lo < self.min:
            self.min = lo
        if hi > self.max:
            self.max = hi
        self.n += int(v.size)
        self.total += int(v.sum())

    def count_above(self, ns: int) -> int:
        """How many durations were longer than ``ns`` (exact to the bin holding ``ns``)."""
        return int(self.counts[self.index(max(int(ns), 0)) + 1:].sum())

    def quantiles(self, qs: tuple[float, ...]) -> list[float]:
        """Nearest-rank quantiles (ns) for each q in [0, 1]; NaN when empty."""
        if self.n == 0:
            return [math.nan] * len(qs)
        cum = np.cumsum(self.counts)
        out = []
        for q in qs:
            rank = max(1, math.ceil(round(q * self.n, 6)))  # round: 0.999·n must not become n·0.999+ε
            i = int(np.searchsorted(cum, rank))
            lo, hi = self.bin_range(i)
            out.append(min(max((lo + hi) / 2, self.min), self.max))
        return out

    def summary_us(self) -> dict[str, float | None]:
        """``{"p50", "p99", "p999", "max", "min", "mean"}`` in µs (all None when empty)."""
        keys = ("p50", "p99", "p999", "max", "min", "mean")
        if self.n == 0:
            return dict.fromkeys(keys)
        p50, p99, p999 = self.quantiles((0.5, 0.99, 0.999))
        values = (p50, p99, p999, self.max, self.min, self.total / self.n)
        return {k: v / 1e3 for k, v in zip(keys, values)}


@dataclass
class LoopStats:
    """Live counters of a clock; read them any time, the clock updates them every tick."""

    ticks: int = 0  #: ticks run (wait() returned)
    skipped: int = 0  #: tick indices dropped by policy 'skip'
    overruns: int = 0  #: late starts beyond the threshold (under 'skip': detections)
    consecutive_overruns: int = 0  #: current run of overruns
    max_consecutive_overruns: int = 0
    #: runs of consecutive overruns: each starts with one late start; its other ticks are the
    #: samples that queued meanwhile, run back to back (cyclictest's unit: one late wake-up)
    overrun_runs: int = 0
    #: board pacing, when the board stamps when it sent each sample: the runs of overruns whose
    #: first late tick was more than half the board's doing (it sent the sample late)
    overrun_runs_board: int = 0
    compute_overruns: int = 0  #: ticks whose compute time exceeded the period
    worst_late_ns: int = 0  #: the latest start seen, including starts that 'skip' dropped
    worst_late_tick: int = -1  #: the tick index of that start
    period_error: DurationHistogram = field(default_factory=DurationHistogram)
    compute: DurationHistogram = field(default_factory=DurationHistogram)
    #: board pacing: from a sample's instant to the board sending it (rigsim stamps it)
    board_send: DurationHistogram = field(default_factory=DurationHistogram)

#: the stages of a tick, in order (the loop stamps the clock between them). ``receive`` is the
#: time from the board's sample arriving to the tick starting (board pacing: decoding and the
#: clock's bookkeeping; 0 otherwise); the others are the loop's own statements.
STAGES = ("receive", "read", "measure", "reference", "control", "actuate", "limits", "write", "record", "hooks")


class StageTimes:
    """Where each tick goes: the duration of every stage of every tick, in fixed memory.

    The loop hands over one tuple of ``len(STAGES) + 1`` monotonic stamps (ns) per tick
    (:meth:`add`, a list store); every ``block`` ticks, or earlier whenever the clock has slack
    before a tick (:meth:`fold`), the rows are differenced and binned with NumPy into one
    :class:`DurationHistogram` per stage, and one for ``work``: the host's whole work on the
    tick, from the sample's arrival to the end of the hooks.
    """

    def __init__(self, block: int = 1024) -> None:
        self.block = block
        self._rows: list[tuple[int, ...] | None] = [None] * block
        self._i = 0
        self.stages = {name: DurationHistogram() for name in STAGES}
        self.work = DurationHistogram()
        self.first_work_ns: int | None = None  # the first tick's work (a warm start keeps it ordinary)

    def add(self, stamps: tuple[int, ...]) -> None:
        i = self._i
        if self.first_work_ns is None:
            self.first_work_ns = stamps[-1] - stamps[0]
        self._rows[i] = stamps
        self._i = i + 1
        if i + 1 == self.block:
            self.fold()

    @property
    def pending(self) -> int:
        """Rows not binned yet."""
        return self._i

    def fold(self) -> None:
        """Bin the rows held so far (a few hundred µs for a full block)."""
        n = self._i
        if not n:
            return
        rows = np.array(self._rows[:n], dtype=np.int64)
        d = np.diff(rows, axis=1)
        for j, h in enumerate(self.stages.values()):
            h.add_many(d[:, j])
        self.work.add_many(rows[:, -1] - rows[:, 0])
        self._i = 0

    def summary_us(self) -> dict:
        """``{stage: {p50, p99, p999, max, min, mean}}`` in µs, ``work``, and ``first_tick_work``."""
        self.fold()
        out = {name: h.summary_us() for name, h in self.stages.items()}
        out["work"] = self.work.summary_us()
        out["first_tick_work"] = None if self.first_work_ns is None else self.first_work_ns / 1e3
        return out
