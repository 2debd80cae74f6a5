"""The driver interface: what the runtime knows of a board.

A driver speaks channels, volts, counts and timestamps, never pressures or metres. The same
contract is implemented by the emulator driver (rigsim over ZeroMQ) and the serial DAQ driver.

Lifecycle::

    with make_driver(...) as drv:      # __enter__ calls open() and returns the driver
        inv = drv.inventory            # channel inventory from the handshake
        sample = drv.read()            # inputs at tick 0
        for k in ...:
            drv.write({"valve1/command_v": 5.2})
            sample = drv.read()        # inputs at tick k+1
    # leaving the block puts the outputs in their safe state, then closes the link

Timing semantics, identical for every driver:

- **lockstep**: ``write(outputs)`` at tick k hands the outputs to the board, which holds them over
  [t_k, t_k+1) and samples its inputs at t_k+1; the next ``read()`` returns that sample. The first
  ``read()`` after ``open()`` returns the sample at t_0. One exchange per tick.
- **realtime**: the board runs on its own sample clock, started by ``start()`` (before it the
  board holds its first sample). A *board-paced* driver (``board_paced``) lets that clock pace
  the loop: ``next_sample()`` blocks until the board's next sample arrives, numbered by the
  board, and ``read()`` returns it; gaps in the numbers are lost samples, counted. Otherwise the
  runtime's own clock paces the loop and ``read()`` returns the most recent sample.
  ``write()`` hands the outputs over at once, without waiting for an answer.

Channel names say what and which: ``chamber1/pressure_v``, ``valve1/command_v``, ``encoder``.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Mapping

from hil.wire.channels import InputSample, Inventory

__all__ = ["LinkStats", "Driver", "BoardClock"]


@dataclass
class LinkStats:
    """Link statistics a driver keeps; every counter starts at zero when the link opens."""

    requests: int = 0
    replies: int = 0
    timeouts: int = 0
    errors: int = 0
    crc_errors: int = 0
    dropped: int = 0
    duplicates: int = 0
    late: int = 0
    resyncs: int = 0
    bytes_out: int = 0
    bytes_in: int = 0
    rtt_us_max: float = 0.0
    rtt_us_sum: float = 0.0

    def note_rtt(self, rtt_us: float) -> None:
        self.rtt_us_sum += rtt_us
        if rtt_us > self.rtt_us_max:
            self.rtt_us_max = rtt_us

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "rtt_us_sum"}
        d["rtt_us_mean"] = self.rtt_us_sum / self.replies if self.replies else 0.0
        return d


class BoardClock:
    """Maps a board's sample stamps onto the host's monotonic clock (ns).

    A sample the board stamps ``b`` reaches the host at ``a = b + offset + delay`` with a delay
    that is never negative. The least ``a − b`` over the last ``window`` samples estimates the
    offset (from the least-delayed sample), and follows a slow drift between the two clocks;
    the sample was taken at ``b + offset`` host time. With ``same_clock`` (an emulator on this
    machine stamping with the same monotonic clock) the stamps are host times already.
    """

    def __init__(self, same_clock: bool = False, window: int = 1000) -> None:
        self.same_clock = same_clock
        self.window = window
        self._n = 0
        self._cur = None
        self._prev = None

    def host_ns(self, board_ns: int, arrival_ns: int) -> int:
        if self.same_clock:
            return board_ns
        d = arrival_ns - board_ns
        if self._cur is None or d < self._cur:
            self._cur = d
        self._n += 1
        if self._n >= self.window:
            self._prev, self._cur, self._n = self._cur, None, 0
        best = self._cur if self._prev is None else (self._prev if self._cur is None else min(self._cur, self._prev))
        return board_ns + best


class Driver(abc.ABC):
    """The contract every board driver implements (see the module docstring for timing)."""

    #: A short URL-like description of the far side, used in error messages.
    endpoint: str = ""
    #: Real time: the board's sample clock can pace the loop (``next_sample`` is implemented).
    board_paced: bool = False
    #: real time, after :meth:`start`: when the board takes the run's tick-0 sample, on this host's
    #: monotonic clock (ns), if the board told; None: now, or not known
    first_sample_ns: int | None = None

    def __init__(self) -> None:
        self._inventory: Inventory | None = None
        self.link = LinkStats()

    @property
    def inventory(self) -> Inventory:
        if self._inventory is None:
            raise RuntimeError("driver is not open")
        return self._inventory

    @abc.abstractmethod
    def open(self) -> Inventory:
        """Connect, perform the handshake and return the channel inventory."""

    def prepare(self) -> None:
        """Start what takes long to start (a spawned emulator process) without waiting for it,
        so the caller can do its own set-up meanwhile; :meth:`open` waits. Optional."""

    def start(self) -> None:
        """Real time: start the board's sample clock; its current sample is the run's tick 0.
        Lockstep boards have no clock of their own: nothing to do."""

    def next_sample(self, timeout_s: float, *, newest: bool = False) -> InputSample:
        """Real time, board-paced: block until the board's next sample has arrived and return it
        (``read()`` returns it too, until the next call); with ``newest``, skip any older ones
        already queued. Its ``sampled_ns`` is the instant the board took it, on this host's
        monotonic clock. Raises :class:`~hil.errors.LinkError` if none arrives in ``timeout_s``."""
        raise NotImplementedError(f"{type(self).__name__} cannot pace the loop by its samples")

    def service_threads(self) -> list[int]:
        """Native ids of the threads that carry this driver's samples to the loop (a socket
        library's I/O threads), which a real-time run raises to the loop's priority; none by
        default (a driver doing its I/O in the loop's own thread)."""
        return []

    def pending(self) -> bool:
        """Real time, board-paced: a sample has arrived that ``next_sample`` has not returned yet."""
        return False

    def poll_latest(self) -> InputSample:
        """Real time, paced by the runtime's clock: the newest sample that has arrived. Drivers of
        streaming boards drain their queue here; the default is :meth:`read`."""
        return self.read()

    @abc.abstractmethod
    def read(self) -> InputSample:
        """Return the inputs of the current sample instant (see timing semantics)."""

    @abc.abstractmethod
    def write(self, outputs: Mapping[str, float]) -> None:
        """Set analog outputs (V) by channel name; channels not named keep their value."""

    @abc.abstractmethod
    def safe(self) -> None:
        """Put every output in its safe state now. Must not raise if the link is already gone."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the link (and any process the driver started). Idempotent."""

    def stats(self) -> dict:
        """Link statistics as a plain dict (for ``summary.json``)."""
        return self.link.to_dict()

    def __enter__(self) -> "Driver":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.safe()
        finally:
            self.close()
