"""The real-time emulated board inside the host's process: a sample clock on the host's own clock.

``rigsim serve --mode realtime`` is a process of its own whose sample clock wakes every period
and pushes the sample to the host, whose loop then wakes on its arrival: a tick is late when
either of the two wakes late. Here the board lives in the host's process and its sample clock is
the host's monotonic clock: sample k is taken at t0 + k·T, and the host's wait for it is the
one wake-up of the tick, as with a DAQ board whose sample clock is a crystal. It measures the
runtime alone (``bench/bench_timing.py``), and runs real time where a second process cannot.

The plant, the board and its channels are the server's (:class:`rigsim.server.BoardService`,
whose ``board`` this clock drives); so are the rules of time:

- the write answering sample k, when it comes before instant k+1, acts over the whole period
  from k on: the plant integrates that period with it when the host next asks for a sample,
  before the instant, while the host would be waiting anyway;
- a write that comes after instant k+1 is late (``late_writes``): the periods whose instants
  passed before it ran with the outputs held, and it acts from the next one;
- when the host falls behind, the samples whose instants have passed are taken at once, counted
  in ``late_ticks``, and queued for the host in order, up to ``STREAM_HWM``; beyond that the
  newest are dropped, as the server's socket drops them, and the host sees the gap;
- the board's watchdog is checked at every sample, as on the server.
"""

from __future__ import annotations

import collections
import time
from typing import Callable, Mapping

from hil.deadline import sleep_then_spin
from hil.wire.channels import InputSample
from rigsim.board import VirtualBoard
from rigsim.server import SPIN_NS, START_LEAD_PERIODS, STREAM_HWM, BoardService

__all__ = ["InProcessSampleClock"]


class InProcessSampleClock:
    """The sample clock of ``service``'s board, in this process (see the module docstring).

    ``now_ns`` and ``sleep`` (seconds) are injected by tests; ``spin_ns`` is how long before an
    instant the wait stops sleeping and spins, so that the instant does not depend on the
    kernel's wake-up slack.
    """

    def __init__(self, service: BoardService, *, spin_ns: int = SPIN_NS,
                 now_ns: Callable[[], int] = time.monotonic_ns, sleep: Callable[[float], None] = time.sleep):
        self.service = service
        self.period_ns = service.period_ns
        self.spin_ns = int(spin_ns)
        self._now = now_ns
        self._sleep = sleep
        self.epoch_ns = 0  # instant of sample 0 (monotonic ns), set by start()
        #: samples taken and not yet handed to the host: (instant ns, sample), oldest first
        self.queue: collections.deque[tuple[int, InputSample]] = collections.deque()
        self.dropped = 0  # samples taken while the queue was full (the host sees gaps)

    @property
    def board(self) -> VirtualBoard:
        return self.service.board  # a configure replaces it

    @property
    def running(self) -> bool:
        """The clock runs from :meth:`start` until :meth:`stop` (or a configure, reset or bye)."""
        return self.service.running

    def instant(self, tick: int) -> int:
        """When sample ``tick`` is taken (monotonic ns)."""
        return self.epoch_ns + tick * self.period_ns

    def start(self, lead_periods: int = START_LEAD_PERIODS) -> int:
        """Start the clock: the board's current sample is taken ``lead_periods`` periods from now,
        as a hardware-timed board takes its first sample on a clock edge after its trigger.
        Returns that instant (monotonic ns)."""
        board = self.board
        self.epoch_ns = self._now() + (lead_periods - board.tick) * self.period_ns
        board.last_write_tick = board.tick  # the watchdog counts from the start
        self.queue.clear()
        self.queue.append((self.instant(board.tick), board.latest))
        self.service.running = True
        return self.instant(board.tick)

    def stop(self) -> None:
        self.service.running = False
        self.queue.clear()

    def _take(self) -> None:
        """Integrate one period with the outputs as they are and take its sample."""
        board = self.board
        board.step()
        board.check_watchdog()
        if len(self.queue) >= STREAM_HWM:
            self.dropped += 1
        else:
            self.queue.append((self.instant(board.tick), board.latest))

    def catch_up(self, now: int) -> None:
        """Take, late, every sample whose instant has passed by ``now`` and that is not taken yet."""
        while self.instant(self.board.tick + 1) <= now:
            self._take()
            self.service.late_ticks += 1

    def write(self, tick: int, outputs: Mapping[str, float]) -> None:
        """The host's outputs answering sample ``tick``. Raises the board's UnknownChannel and
        NonFiniteOutput (after applying what it can, the refused channels at their safe value)."""
        if self.running:
            self.catch_up(self._now())  # the periods due before this write ran with the outputs held
        board = self.board
        try:
            board.set_outputs(outputs)
        finally:
            if self.running and tick < board.tick:
                self.service.late_writes += 1

    def pending(self) -> bool:
        """A sample is due or queued: the host would not wait for the next one."""
        return bool(self.queue) or (self.running and self.instant(self.board.tick + 1) <= self._now())

    def next_sample(self) -> tuple[int, InputSample]:
        """The next sample and its instant, once the instant has come (sleep, then spin)."""
        if not self.running:
            raise RuntimeError("the sample clock is not running (start() first)")
        if not self.queue:
            self._take()  # ahead of its instant: the period the latest write answered
        now = sleep_then_spin(self.queue[0][0], self.spin_ns, self._now(), now_ns=self._now, sleep=self._sleep)
        self.catch_up(now)
        return self.queue.popleft()

    def newest(self) -> tuple[int, InputSample] | None:
        """Clock pacing: the newest sample taken by now (older queued ones are passed over), or
        None when none has been taken since the last call."""
        if self.running:
            self.catch_up(self._now())
        if not self.queue:
            return None
        got = self.queue[-1]
        self.queue.clear()
        return got
