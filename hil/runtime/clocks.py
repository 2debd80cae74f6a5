"""The loop's clocks: when tick k starts, and how well that went.

Tick k belongs to the experiment time t_k = k·T_s. Three clocks share one interface:

- :class:`BoardPacedClock` starts tick k when the board's sample k arrives (a hardware-timed
  single-point loop, NI's term): the board's sample clock is the schedule, and the host is late
  when the tick starts long after the board took the sample. Drivers with ``board_paced``.
- :class:`RealtimeClock` starts tick k at the absolute monotonic instant ``t0 + k·T`` (T in whole
  nanoseconds). It never sleeps "one period": it sleeps coarsely until ``spin_us`` before the
  deadline, then spins on the clock to the deadline, so sleeping late never accumulates.
- :class:`LockstepClock` does not wait at all (the emulator is advanced one exchange per tick, as
  fast as the CPU allows); it still measures compute time.

Two figures are taken every tick, both in nanoseconds on the monotonic clock:

- **period error** ``e_k``: how late tick k started: ``start_k − deadline_k`` with the runtime's
  clock (cyclictest's "latency"), ``start_k − sampled_k`` with board pacing (from the instant
  the board took sample k: transport, wake-up and decoding). Real time only.
- **compute time** ``c_k``: from the tick starting to :meth:`Clock.done`, the tick's own work.

An **overrun** is a tick that starts more than ``overrun_threshold_us`` late (default: one
period, i.e. the next tick was already due); the policy of :class:`TimingConfig` decides what
happens (``stop`` by default: a late tick goes on to the newest sample or the next deadline
ahead, and the run ends cleanly after ``max_consecutive_overruns`` periods missed with no two
kept in a row between them).
A **compute overrun** (compute time above the period) is a diagnostic of real-time runs.

The clocks keep the raw figures in lists and bin them into their histograms in the slack before
a tick (:meth:`Clock.idle`, with the loop's stage times), never inside one.

Usage, with the stop flag set from a signal handler::

    clock = make_clock("realtime", 1e-3, TimingConfig())
    signal.signal(signal.SIGINT, lambda *_: clock.request_stop("SIGINT"))
    for k in clock.ticks(n_ticks):
        tick(k)                      # clock.done() is called when the body returns
    print(clock.summary())
"""

from __future__ import annotations

import abc
import math
import time
from typing import Callable, Iterator, Literal

import numpy as np

from hil.config.experiment_config import TimingConfig
from hil.deadline import sleep_then_spin
from hil.errors import EXIT_INTERRUPTED, LinkError, SafetyError
from hil.runtime.timing_stats import LoopStats

__all__ = ["OverrunError", "Clock", "BoardPacedClock", "RealtimeClock", "LockstepClock", "make_clock"]

#: the slack (ns) before a tick that the clock spends on binning statistics (:meth:`Clock.idle`)
IDLE_MIN_NS = 400_000
#: figures held before the clock bins them in slack, and before it must, slack or not
FOLD_EVERY = 256
PENDING_MAX = 4096

class OverrunError(SafetyError):
    """The loop missed ``consecutive`` periods without keeping two in a row in between (policy
    ``stop``).

    ``first_tick``..``tick`` span the periods missed (ticks that started late, the ones passed
    over after them, ticks due while the one before was still running), ``late_us`` how late
    the last one was,
    ``threshold_us`` and ``period_us`` the limits in force.
    """

    def __init__(self, tick: int, consecutive: int, late_us: float, threshold_us: float,
                 period_us: float, last_compute_us: float, first_tick: int | None = None):
        self.tick = tick
        self.first_tick = tick - consecutive + 1 if first_tick is None else first_tick
        self.consecutive = consecutive
        self.late_us = late_us
        self.threshold_us = threshold_us
        self.period_us = period_us
        super().__init__(
            f"loop overrun: ticks {self.first_tick}–{tick} missed {consecutive} periods "
            f"({period_us:.0f} µs) without two kept in a row between them: started more than "
            f"{threshold_us:.0f} µs late, "
            f"passed over for a newer sample, or due while the tick before was still running; the last "
            f"was {late_us:.0f} µs late; the tick before it computed for {last_compute_us:.0f} µs"
        )


class Clock(abc.ABC):
    """What the loop uses: ``start``, then ``wait`` / work / ``done`` per tick, or ``ticks()``.

    ``now_ns`` is the monotonic clock in integer ns (injected in tests). ``last_start_ns`` is the
    monotonic instant tick ``k`` started; ``last_period_error_us`` and ``last_compute_us`` are
    the figures of the latest tick, for a per-tick timing log.
    """

    kind = "clock"

    def __init__(self, period_s: float, *, now_ns: Callable[[], int] = time.monotonic_ns):
        if not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"period_s must be a positive number of seconds, got {period_s!r}")
        self.period_s = period_s
        self.period_ns = round(period_s * 1e9)
        if self.period_ns < 1:
            raise ValueError(f"period_s must be at least 1 ns, got {period_s!r}")
        self._now = now_ns
        self.stats = LoopStats()
        self.stop_requested = False
        self.stop_reason: str | None = None
        self.stop_exit_code = EXIT_INTERRUPTED
        self.t0_ns: int | None = None
        self.next_tick = 0
        self.last_tick = -1
        self.last_start_ns = 0
        self.last_period_error_us = math.nan
        self.last_compute_us = math.nan
        self._in_tick = False
        self._work_start_ns = 0
        self._end_ns: int | None = None
        self._late: list[int] = []  # period errors not binned yet (ns)
        self._compute: list[int] = []  # compute times not binned yet (ns)
        self._board_send: list[int] = []  # board pacing: the board's send lateness, not binned yet (ns)
        self._board_part: int | None = None  # the current tick's board send lateness, when known (ns)
        #: periods missed (from tick ``_missed_from``): late starts, the periods passed
        #: over after them, and starts the tick before was still running at (a slow tick body)
        self._missed_run = 0
        self._missed_from = -1
        self._kept_last = True
        self.arrival_ns = 0  # board pacing: when the current tick's sample arrived (0: not known)
        #: more statistics to bin in the slack before a tick (the loop's stage times)
        self.also_fold: Callable[[], None] | None = None
        #: board pacing, policies 'skip' and 'stop': called with (k, sample) for each sample
        #: passed over, so the loop keeps its estimators and controller on the board's clock
        self.on_skipped: Callable[[int, object], None] | None = None

    def start(self) -> None:
        """Take t0 (the deadline of tick 0) now; resets nothing else."""
        self.t0_ns = self._now()

    def request_stop(self, reason: str = "stop requested", exit_code: int = EXIT_INTERRUPTED) -> None:
        """Ask the loop to end before its next tick, with the exit code the run should end with.
        The first request wins. Safe to call from a signal handler or another thread."""
        if not self.stop_requested:
            self.stop_reason = reason
            self.stop_exit_code = exit_code
            self.stop_requested = True

    @abc.abstractmethod
    def wait(self, limit: int | None = None) -> int:
        """Block until the next tick is due and start it; return its index k.

        If that index would be ``>= limit`` (possible under 'skip'), return it without waiting
        for it or starting it.
        """

    def done(self) -> None:
        """The current tick's work is finished: record its compute time (idempotent)."""
        if not self._in_tick:
            return
        now = self._now()
        self._in_tick = False
        self._end_ns = now
        c = now - self._work_start_ns
        self._compute.append(c)
        if c > self.period_ns:
            self.stats.compute_overruns += 1
        self.last_compute_us = c / 1e3
        if len(self._compute) >= PENDING_MAX:
            self.fold()

    def fold(self) -> None:
        """Bin the figures held so far into the histograms (and the loop's, through ``also_fold``)."""
        if self._compute:
            self.stats.compute.add_many(np.array(self._compute, dtype=np.int64))
            self._compute.clear()
        if self._late:
            self.stats.period_error.add_many(np.array(self._late, dtype=np.int64))
            self._late.clear()
        if self._board_send:
            self.stats.board_send.add_many(np.array(self._board_send, dtype=np.int64))
            self._board_send.clear()
        if self.also_fold is not None:
            self.also_fold()

    def idle(self, slack_ns: int) -> bool:
        """The clock has ``slack_ns`` before it must act: bin statistics if that is enough.
        True if it did (the caller's reading of the clock is then out of date)."""
        if slack_ns >= IDLE_MIN_NS and len(self._compute) >= FOLD_EVERY:
            self.fold()
            return True
        return False

    def _lateness_summary(self) -> dict:
        """The real-time clocks' common summary: period error, the worst tick, the policy (µs)."""
        return {"period_error_us": self.stats.period_error.summary_us(),
                "worst_late_us": self.stats.worst_late_ns / 1e3, "worst_late_tick": self.stats.worst_late_tick,
                "overrun_policy": self.policy, "overrun_threshold_us": self.threshold_ns / 1e3}

    def _overrun(self, k: int, late: int, now: int) -> bool:
        """Book a late start of tick k (``late`` ns); raise under 'stop' when too many in a row.
        True if it was an overrun."""
        s = self.stats
        if late <= self.threshold_ns:
            s.consecutive_overruns = 0
            self._kept_or_missed(k, late, now, now - late)
            return False
        if s.consecutive_overruns == 0:
            s.overrun_runs += 1
            if self._board_part is not None and 2 * self._board_part > late:
                s.overrun_runs_board += 1
        s.overruns += 1
        s.consecutive_overruns += 1
        s.max_consecutive_overruns = max(s.max_consecutive_overruns, s.consecutive_overruns)
        if late > s.worst_late_ns:
            s.worst_late_ns, s.worst_late_tick = late, k
        self._kept_or_missed(k, late, now, now - late)
        return True

    def _kept_or_missed(self, k: int, late: int, now: int, instant: int) -> None:
        """Tick k, due at ``instant``, starts ``late`` ns late. It misses its period when later
        than the threshold or when the tick before was still running at its instant (a tick body
        longer than the period); otherwise it keeps it, and two kept in a row end a run of missed
        periods (one alone may be a deadline skipped to, with time to spare)."""
        if late > self.threshold_ns or (self._end_ns is not None and self._end_ns > instant):
            self._missed(1, k, late, now)
            return
        if self._kept_last:
            self._missed_run = 0
        self._kept_last = True

    def _missed(self, n: int, k: int, late: int, now: int) -> None:
        """``n`` more periods missed, up to tick k (``late`` ns late); under 'stop',
        ``max_consecutive_overruns`` of them raise :class:`OverrunError`."""
        if self._missed_run == 0:
            self._missed_from = k - n + 1
        self._missed_run += n
        self._kept_last = False
        if self.policy == "stop" and self._missed_run >= self.config.max_consecutive_overruns:
            self._end_ns = now
            raise OverrunError(k, self._missed_run, late / 1e3, self.threshold_ns / 1e3,
                               self.period_ns / 1e3, self.last_compute_us, first_tick=self._missed_from)

    def _started(self, k: int, late: int, now: int) -> None:
        """Tick k starts ``late`` ns late (real time)."""
        s = self.stats
        self._late.append(late)
        if late > s.worst_late_ns:
            s.worst_late_ns, s.worst_late_tick = late, k
        self.last_period_error_us = late / 1e3
        self._begin(k, now)

    def ticks(self, n: int | None = None) -> Iterator[int]:
        """Yield tick indices k < n (endless if ``n`` is None) until a stop is requested.

        Calls :meth:`start` if needed and :meth:`done` after each body. A stop requested while
        waiting takes effect before the tick it waited for. Under 'skip' fewer than n ticks may
        run; the last still ends by ``t_n``.
        """
        if self.t0_ns is None:
            self.start()
        while not self.stop_requested and (n is None or self.next_tick < n):
            k = self.wait(n)
            if (n is not None and k >= n) or self.stop_requested:
                self._in_tick = False  # begun but not run: no compute time to record
                self._end_ns = self._now()
                break
            yield k
            self.done()

    __iter__ = ticks

    def _begin(self, k: int, start_ns: int) -> None:
        self.last_tick = k
        self.next_tick = k + 1
        self.last_start_ns = start_ns
        self.stats.ticks += 1
        self._in_tick = True
        # read again so that compute time is the tick's work, not this bookkeeping
        self._work_start_ns = self._now()

    def summary(self) -> dict:
        """The run's timing figures (µs); None where not applicable or not yet measured.

        ``realtime_factor`` is the experiment time the ticks covered, (last tick + 1)·T, over the
        wall time from the clock's start (tick 0's deadline) to the end of the last tick: ≈ 1 in
        real time, how many times faster than real time in lockstep.
        """
        self.fold()
        s = self.stats
        ended = self._end_ns is not None and self.t0_ns is not None
        elapsed = (self._end_ns - self.t0_ns) / 1e9 if ended else 0.0
        sched = (self.last_tick + 1) * self.period_s
        return {
            "clock": self.kind,
            "period_us": self.period_ns / 1e3,
            "ticks": s.ticks,
            "skipped": s.skipped,
            "overruns": s.overruns,
            "max_consecutive_overruns": s.max_consecutive_overruns,
            "overrun_runs": s.overrun_runs,
            "compute_overruns": s.compute_overruns,
            "worst_late_us": None,
            "worst_late_tick": None,
            "period_error_us": None,
            "compute_us": s.compute.summary_us(),
            "elapsed_s": elapsed,
            "realtime_factor": sched / elapsed if elapsed > 0 else None,
            "stop_reason": self.stop_reason,
        }


class BoardPacedClock(Clock):
    """Tick k starts when the board's sample k arrives (``driver.next_sample``).

    The board's sample clock is the schedule (the runtime starts it with ``driver.start`` just
    before the first tick), and tick k's period error is the time from the board taking sample k (``sampled_ns``, on this host's clock)
    to the tick starting. Gaps in the board's sample numbers are lost samples: their ticks do not
    run (``skipped``); more than ``lost_samples_budget`` of them end the run as a link failure.
    Overrun policies (overrun: period error > threshold):

    - ``count``: the late tick runs; the samples that queued meanwhile run next, back to back.
    - ``skip``: a late tick jumps to the newest sample already queued; the older ones are not
      controlled, but still pass through :attr:`on_skipped` (the loop's estimators and controller).
    - ``stop`` (default): like skip, but ``max_consecutive_overruns`` periods missed, with no two
      kept in a row between them (late starts, the samples passed over after them, samples due
      while the tick before was still running) raise :class:`OverrunError`.

    ``timeout_s`` is the longest wait for a sample before the link counts as lost.
    """

    kind = "board"

    def __init__(self, driver, period_s: float, config: TimingConfig | None = None, *, timeout_s: float = 1.0,
                 now_ns: Callable[[], int] = time.monotonic_ns):
        super().__init__(period_s, now_ns=now_ns)
        if not getattr(driver, "board_paced", False):
            raise ValueError(f"{type(driver).__name__} cannot pace the loop by its samples")
        self.driver = driver
        self.config = config = config if config is not None else TimingConfig()
        self.threshold_ns = config.threshold_ns(self.period_ns)
        self.policy = config.overrun_policy
        self.timeout_s = float(timeout_s)
        self.lost = 0
        self._expect_ns: int | None = None  # when the next sample is due, by the last one

    def wait(self, limit: int | None = None) -> int:
        if self.t0_ns is None:
            self.start()
        self.done()
        if self._expect_ns is not None:
            self.idle(self._expect_ns - self._now())
        sample = self.driver.next_sample(self.timeout_s)
        self.arrival_ns = now = self._now()
        late = now - sample.sampled_ns if sample.sampled_ns is not None else 0
        self._book_send(sample)
        self._count_lost(sample.tick - self.next_tick, sample.tick, now)
        if self._overrun(sample.tick, late, now) and self.policy != "count" and self.driver.pending():
            sample = self._skip_to_newest(sample, limit)
            now = self._now()
            late = now - sample.sampled_ns if sample.sampled_ns is not None else 0
            self._book_send(sample)
            self._kept_or_missed(sample.tick, late, now, sample.sampled_ns or now)
        k = sample.tick
        self.stats.skipped += max(k - self.next_tick, 0)
        if limit is not None and k >= limit:
            self.next_tick = k
            return k
        self._expect_ns = (sample.sampled_ns or now) + self.period_ns
        self._started(k, late, now)
        return k

    def _count_lost(self, lost: int, tick: int, now: int) -> None:
        """``lost`` samples never arrived before sample ``tick``; past the budget, a link failure."""
        if lost <= 0:
            return
        self.lost += lost
        if self.lost > self.config.lost_samples_budget:
            self._end_ns = now
            raise LinkError(f"the board's stream lost {self.lost} samples (more than "
                            f"loop.timing.lost_samples_budget = {self.config.lost_samples_budget}); "
                            f"the last gap was before sample {tick}", endpoint=self.driver.endpoint)

    def _skip_to_newest(self, sample, limit: int | None):
        """Policies 'skip' and 'stop': pass over the queued samples to the newest one and return
        it. Each one passed over goes to :attr:`on_skipped` first, oldest first: its control is not run, but
        the loop's estimators (regressions over the last n samples, taken one period apart) and
        the controller's states (integrals, observers, stepped by one period per sample) still
        see it, as they would have under 'count'."""
        first = prev = sample.tick  # the late one: :meth:`_overrun` has counted it missed
        while self.driver.pending() and (limit is None or sample.tick + 1 < limit):
            if sample.tick != first:  # this one, and any lost before it, missed their periods too
                now = self._now()
                self._missed(sample.tick - prev, sample.tick, now - (sample.sampled_ns or now), now)
            if self.on_skipped is not None:
                self.on_skipped(sample.tick, sample)
            prev = sample.tick
            sample = self.driver.next_sample(0.0)
            self._count_lost(sample.tick - prev - 1, sample.tick, self._now())
        return sample

    def _book_send(self, sample) -> None:
        """Note how late the board sent ``sample`` (when it says), for the summary and for telling
        whose lateness a run of overruns began with."""
        if sample.sent_ns is not None and sample.sampled_ns is not None:
            self._board_part = sample.sent_ns - sample.sampled_ns
            self._board_send.append(self._board_part)
        else:
            self._board_part = None

    def summary(self) -> dict:
        out = super().summary()
        known = self.stats.board_send.n > 0  # (the summary has binned every figure)
        out.update(self._lateness_summary(), lost_samples=self.lost,
                   board_send_us=self.stats.board_send.summary_us() if known else None,
                   overrun_runs_board=self.stats.overrun_runs_board if known else None)
        return out


class RealtimeClock(Clock):
    """Absolute deadlines ``t0 + k·T``; coarse sleep to ``spin_us`` before, then spin.

    Overrun policies (overrun: start − deadline > threshold):

    - ``count``: the late tick runs; the schedule is kept, so after a stall the loop runs the
      missed ticks back to back until it is on time again. Every tick index runs; t_k = k·T_s.
    - ``skip``: the late tick is not run; k jumps to the first deadline still ahead and the
      dropped indices are counted in ``skipped``. k keeps meaning t_k = t0 + k·T, so experiment
      time stays wall time but k has gaps. Every tick that runs started within the threshold.
    - ``stop`` (default): like skip, but ``max_consecutive_overruns`` periods missed, with no two
      kept in a row between them (late starts, the deadlines passed over after them, deadlines
      due while the tick before was still running) raise :class:`OverrunError`.

    ``sleep`` takes seconds (``time.sleep``); both it and ``now_ns`` are injected in tests.
    """

    kind = "realtime"

    def __init__(self, period_s: float, config: TimingConfig | None = None, *,
                 now_ns: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep):
        super().__init__(period_s, now_ns=now_ns)
        self.config = config = config if config is not None else TimingConfig()
        self._sleep = sleep
        self._spin_ns = round(config.spin_us * 1e3)
        self.threshold_ns = config.threshold_ns(self.period_ns)
        self.policy = config.overrun_policy

    def wait(self, limit: int | None = None) -> int:
        now_ns, s = self._now, self.stats
        if self.t0_ns is None:
            self.start()
        self.done()
        k = self.next_tick
        while True:
            deadline = self.t0_ns + k * self.period_ns
            now = now_ns()
            if self.idle(deadline - self._spin_ns - now):
                now = now_ns()
            now = sleep_then_spin(deadline, self._spin_ns, now, now_ns=now_ns, sleep=self._sleep)
            late = now - deadline
            if not self._overrun(k, late, now) or self.policy == "count":
                break
            ahead = (now - self.t0_ns) // self.period_ns + 1
            if limit is not None and ahead >= limit:
                s.skipped += max(limit - k, 0)
                self.next_tick = ahead
                return ahead
            s.skipped += ahead - k
            if ahead - k > 1:  # the deadlines passed over after the late one
                self._missed(ahead - k - 1, ahead - 1, now - (self.t0_ns + (ahead - 1) * self.period_ns), now)
            k = ahead
        self._started(k, late, now)
        return k

    def summary(self) -> dict:
        out = super().summary()
        out.update(
            self._lateness_summary(),
            spin_us=self._spin_ns / 1e3,
        )
        return out


class LockstepClock(Clock):
    """No waiting: tick k starts as soon as tick k−1 is done. Compute time is still measured.

    Period error and overruns do not apply: there is no deadline (``last_period_error_us`` is
    NaN; the summary's ``period_error_us``, ``overruns`` and ``compute_overruns`` are None);
    ``realtime_factor`` says how much faster than real time it ran.
    """

    kind = "lockstep"

    def summary(self) -> dict:
        out = super().summary()
        out.update(overruns=None, max_consecutive_overruns=None, overrun_runs=None, compute_overruns=None)
        return out

    def wait(self, limit: int | None = None) -> int:
        if self.t0_ns is None:
            self.start()
        self.done()
        k = self.next_tick
        self.last_start_ns = self._now()
        self._begin(k, self.last_start_ns)
        return k


def make_clock(mode: Literal["realtime", "lockstep"], period_s: float, config: TimingConfig | None = None,
               driver=None, *, timeout_s: float = 1.0, **inject) -> Clock:
    """The clock of a loop in ``mode``: lockstep; or, in real time, paced by the board's samples
    (``config.pacing`` board, or auto with a ``board_paced`` driver) or by the runtime's clock.
    ``timeout_s``: board pacing's longest wait for a sample. ``inject`` passes ``now_ns`` /
    ``sleep`` through (tests)."""
    if mode == "lockstep":
        inject.pop("sleep", None)
        return LockstepClock(period_s, **inject)
    if mode != "realtime":
        raise ValueError(f"unknown clock mode {mode!r}; expected 'realtime' or 'lockstep'")
    config = config if config is not None else TimingConfig()
    pacing = config.pacing
    if pacing == "auto":
        pacing = "board" if getattr(driver, "board_paced", False) else "clock"
    if pacing == "board":
        inject.pop("sleep", None)
        return BoardPacedClock(driver, period_s, config, timeout_s=timeout_s, **inject)
    return RealtimeClock(period_s, config, **inject)
