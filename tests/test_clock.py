"""The loop clocks, driven by a scripted fake monotonic clock (no wall time is measured)."""

from __future__ import annotations

import math
from fractions import Fraction
import signal

import numpy as np
import pytest

from hil.runtime.timing_stats import DurationHistogram
from hil.runtime.clocks import (
    LockstepClock,
    OverrunError,
    RealtimeClock,
    make_clock,
)
from hil.config.experiment_config import TimingConfig
from hil.errors import ConfigError, SafetyError
from hil.config.validation import validate

MS = 1_000_000  # ns
US = 1_000  # ns


class FakeTime:
    """A monotonic clock in ns that moves only when read, slept on, or worked on.

    Each read advances it by ``read_ns`` (so a spin loop terminates); ``sleep`` advances it by
    the requested time plus the next scripted oversleep (ns).
    """

    def __init__(self, t0: int = 5_000 * MS, read_ns: int = 0, oversleep=None, on_sleep=None):
        self.t = t0
        self.read_ns = read_ns
        self.oversleep = iter(oversleep) if oversleep is not None else None
        self.on_sleep = on_sleep
        self.sleeps: list[int] = []  # requested sleeps, ns
        self.reads = 0

    def now(self) -> int:
        t = self.t
        self.t += self.read_ns
        self.reads += 1
        return t

    def sleep(self, seconds: float) -> None:
        ns = round(seconds * 1e9)
        assert ns > 0
        self.sleeps.append(ns)
        extra = int(next(self.oversleep)) if self.oversleep is not None else 0
        self.t += ns + extra
        if self.on_sleep is not None:
            self.on_sleep(len(self.sleeps))

    def work(self, ns: int) -> None:
        self.t += ns


def rt_clock(ft: FakeTime, period_s: float = 1e-3, **cfg) -> RealtimeClock:
    return RealtimeClock(period_s, TimingConfig(**cfg), now_ns=ft.now, sleep=ft.sleep)


def nearest_rank(values, q):
    """The smallest value with at least a fraction q of the values at or below it."""
    ordered = sorted(int(v) for v in values)
    rank = max(1, math.ceil(Fraction(str(q)) * len(ordered)))
    return float(ordered[rank - 1])


# --- deadlines -------------------------------------------------------------------------------


def test_deadlines_are_absolute_no_drift_over_1e5_ticks():
    rng = np.random.default_rng(7)
    n = 100_000
    compute = rng.integers(0, 900 * US, n)
    oversleep = rng.integers(0, 15 * US, n + 1)  # always inside the 20 µs spin margin
    ft = FakeTime(read_ns=1 * US, oversleep=oversleep)
    clock = rt_clock(ft, spin_us=20)
    starts = np.empty(n, dtype=np.int64)
    for k in clock.ticks(n):
        starts[k] = clock.last_start_ns
        ft.work(int(compute[k]))
    late = starts - (clock.t0_ns + np.arange(n, dtype=np.int64) * MS)
    # Every tick starts at the first clock reading at or after t0 + k·T (tick 0: the reading
    # after t0), 10^5 ticks on.
    assert late.min() >= 0
    assert late.max() <= ft.read_ns
    # A sleep(period) loop would have drifted by the summed oversleep and compute: > 40 s here.
    assert compute.sum() + oversleep[:n].sum() > 40_000 * MS
    assert clock.stats.ticks == n and clock.stats.overruns == 0 and clock.stats.skipped == 0


def test_tick_zero_is_at_start():
    ft = FakeTime(read_ns=100)
    clock = rt_clock(ft)
    clock.start()
    assert clock.wait() == 0
    # start() read t0, the deadline of tick 0; the next read is one read later
    assert clock.last_start_ns == clock.t0_ns + 100
    assert clock.last_period_error_us == pytest.approx(0.1)
    assert ft.sleeps == []


def test_coarse_sleep_stops_spin_margin_before_the_deadline_then_spins():
    ft = FakeTime(read_ns=1 * US)
    clock = rt_clock(ft, spin_us=250)
    clock.start()
    clock.wait()  # tick 0 starts at t0 + 1 µs, its compute time at t0 + 2 µs
    clock.done()  # read at t0 + 3 µs
    reads_before = ft.reads
    assert clock.wait() == 1
    # wait() read at t0 + 4 µs and asked to sleep until 250 µs before the deadline of tick 1
    assert ft.sleeps == [MS - 250 * US - 4 * US]
    # then spun; that first read had cost 1 µs, so the reads after the sleep are at
    # deadline − 249 µs, −248 µs, ..., deadline: 250 of them; one more starts the compute time
    assert ft.reads - reads_before == 1 + 250 + 1
    assert clock.last_start_ns == clock.t0_ns + MS
    assert clock.last_period_error_us == 0.0


def test_no_sleep_when_the_deadline_is_within_the_spin_margin():
    ft = FakeTime(read_ns=1 * US)
    clock = rt_clock(ft, spin_us=250)
    clock.start()
    clock.wait()
    ft.work(800 * US)  # tick 0 ends 199 µs before the deadline of tick 1
    clock.wait()
    assert ft.sleeps == []
    assert clock.last_start_ns == clock.t0_ns + MS


def test_without_spin_the_oversleep_is_the_period_error():
    ft = FakeTime(oversleep=[37 * US, 0, 412 * US])
    clock = rt_clock(ft, spin_us=0)
    errors = [clock.last_period_error_us for _ in clock.ticks(4)]
    assert errors == [0.0, 37.0, 0.0, 412.0]
    # the 37 µs late tick 1 does not shift tick 2: its sleep is shorter by those 37 µs
    assert ft.sleeps == [MS, MS - 37 * US, MS]
    assert clock.last_start_ns == clock.t0_ns + 3 * MS + 412 * US


# --- overrun policies ------------------------------------------------------------------------


def run_script(clock: RealtimeClock, ft: FakeTime, n: int, compute: dict[int, int]):
    """Run ticks; return [(k, period_error_us)]; tick k computes compute.get(k, 0) ns."""
    seen = []
    for k in clock.ticks(n):
        seen.append((k, clock.last_period_error_us))
        ft.work(compute.get(k, 0))
    return seen


def test_count_runs_late_ticks_and_keeps_the_schedule():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="count")
    seen = run_script(clock, ft, 12, {5: 3_500 * US})
    assert [k for k, _ in seen] == list(range(12))
    # tick 5 ends at t0 + 8.5 ms: ticks 6, 7, 8 catch up back to back, then the schedule holds
    assert [e for _, e in seen] == [0.0] * 6 + [2500.0, 1500.0, 500.0] + [0.0] * 3
    s = clock.stats
    assert (s.overruns, s.max_consecutive_overruns, s.skipped, s.compute_overruns) == (2, 2, 0, 1)
    assert (s.worst_late_ns, s.worst_late_tick) == (2_500 * US, 6)
    assert clock.summary()["period_error_us"]["max"] == 2500.0


def test_threshold_below_one_period():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="count", overrun_threshold_us=400)
    run_script(clock, ft, 12, {5: 3_500 * US})
    assert clock.stats.overruns == 3  # 2.5 ms, 1.5 ms and 0.5 ms late are all past 400 µs
    assert clock.summary()["overrun_threshold_us"] == 400.0


def test_skip_drops_missed_deadlines_and_jumps_to_the_next_one_ahead():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="skip")
    seen = run_script(clock, ft, 14, {5: 3_500 * US})
    # tick 5 ends at t0 + 8.5 ms: 6, 7, 8 are dropped, tick 9 runs on time at t0 + 9 ms
    assert [k for k, _ in seen] == [0, 1, 2, 3, 4, 5, 9, 10, 11, 12, 13]
    assert all(e == 0.0 for _, e in seen)
    s = clock.stats
    assert (s.ticks, s.skipped, s.overruns) == (11, 3, 1)
    assert (s.worst_late_ns, s.worst_late_tick) == (2_500 * US, 6)  # dropped, still reported
    summary = clock.summary()
    assert summary["period_error_us"]["max"] == 0.0 and summary["worst_late_us"] == 2500.0


def test_skip_with_a_threshold_below_one_period():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="skip", overrun_threshold_us=200)
    seen = run_script(clock, ft, 10, {5: 1_500 * US})
    # tick 6 would start 500 µs late: dropped; tick 7's deadline is the next ahead
    assert [k for k, _ in seen] == [0, 1, 2, 3, 4, 5, 7, 8, 9]
    assert clock.stats.skipped == 1


def test_skip_past_the_end_stops_without_running_extra_ticks():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="skip")
    seen = run_script(clock, ft, 8, {5: 3_500 * US})
    assert [k for k, _ in seen] == [0, 1, 2, 3, 4, 5]
    assert clock.stats.skipped == 2  # ticks 6 and 7; none beyond the run's end
    assert ft.t < clock.t0_ns + 9 * MS  # did not wait for tick 9


def test_stop_raises_after_n_periods_missed_in_a_row():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="stop", max_consecutive_overruns=3)
    seen = []
    with pytest.raises(OverrunError) as info:
        for k in clock.ticks(20):
            seen.append(k)
            ft.work(4_500 * US if k == 5 else 0)
    # tick 5 ends at t0 + 9.5 ms: tick 6 is 3.5 ms late and not run, the deadlines of 7-9 have
    # passed too: four periods missed in a row, three allowed
    assert seen == [0, 1, 2, 3, 4, 5]
    err = info.value
    assert isinstance(err, SafetyError)
    assert (err.first_tick, err.tick, err.consecutive, err.late_us) == (6, 9, 4, 500.0)
    assert (err.threshold_us, err.period_us) == (1000.0, 1000.0)
    assert "ticks 6–9 missed 4 periods" in str(err) and "computed for 4500 µs" in str(err)


def test_stop_goes_on_to_the_next_deadline_after_a_stall_shorter_than_the_bound():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="stop", max_consecutive_overruns=3)
    # each stall ends 2.5 ms after its tick's deadline: the next tick (1.5 ms late) is not run,
    # the one after it passed over, the third is on time: two periods missed, then one kept
    seen = [k for k, _ in run_script(clock, ft, 30, {5: 2_500 * US, 15: 2_500 * US, 25: 2_500 * US})]
    assert seen == [k for k in range(30) if k not in (6, 7, 16, 17, 26, 27)]
    assert clock.stats.overruns == 3 and clock.stats.skipped == 6
    # three stalls: three runs of late ticks, the unit cyclictest counts late wake-ups in
    assert clock.stats.overrun_runs == 3 and clock.summary()["overrun_runs"] == 3


def test_stop_ends_a_loop_whose_ticks_take_longer_than_the_period():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_policy="stop", max_consecutive_overruns=20)
    with pytest.raises(OverrunError) as info:
        for k in clock.ticks(1000):
            ft.work(1_500 * US if k >= 100 else 0)
    # from 101 on, four deadlines in five are missed (due while the tick before is still running,
    # late, or passed over); the fifth (105, 110, ...), skipped to, starts on time, but the next is
    # missed again: no two kept in a row, so the run of 20 missed goes on to tick 124
    err = info.value
    assert (err.first_tick, err.tick, err.consecutive) == (101, 124, 20)
    assert "ticks 101–124 missed 20 periods" in str(err)


def test_compute_overrun_counted_separately():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0, overrun_threshold_us=900)
    run_script(clock, ft, 5, {1: 1_100 * US, 3: 999 * US})
    # tick 1 computed longer than a period; tick 2 then started 100 µs late (no overrun)
    assert clock.stats.compute_overruns == 1
    assert clock.stats.overruns == 0


# --- statistics ------------------------------------------------------------------------------


def test_statistics_of_a_scripted_run_are_exact():
    rng = np.random.default_rng(3)
    n = 2_000
    late = rng.integers(0, 2_048, n)  # the histogram is exact below 2048 ns
    late[0] = 0  # tick 0 starts at t0 with a clock that costs nothing to read
    compute = rng.integers(0, 2_048, n)
    compute[-1] = 1_700 * US  # one large value: exact as the max
    ft = FakeTime(oversleep=late[1:])
    clock = rt_clock(ft, spin_us=0)
    run_script(clock, ft, n, {k: int(c) for k, c in enumerate(compute)})
    s = clock.summary()
    for key, values in (("period_error_us", late), ("compute_us", compute)):
        for q, name in ((0.5, "p50"), (0.99, "p99"), (0.999, "p999")):
            assert s[key][name] == nearest_rank(values, q) / 1e3, (key, name)
        assert s[key]["max"] == values.max() / 1e3
        assert s[key]["min"] == values.min() / 1e3
        assert s[key]["mean"] == pytest.approx(values.mean() / 1e3, rel=1e-12)
    assert s["ticks"] == n
    assert s["overruns"] == 0
    assert s["compute_overruns"] == 1


def test_histogram_bins_cover_every_value_once_with_stated_resolution():
    rng = np.random.default_rng(11)
    values = np.concatenate([np.arange(0, 5000), rng.integers(0, 2**62, 5000),
                             2 ** np.arange(0, 62), 2 ** np.arange(1, 62) - 1])
    for v in map(int, values):
        i = DurationHistogram.index(v)
        lo, hi = DurationHistogram.bin_range(i)
        assert lo <= v <= hi
        assert hi - lo + 1 <= max(1, v // 1024)  # width ≤ v/1024, so midpoint within v/2048
        assert 0 <= i < DurationHistogram._NBINS
    # consecutive bins tile the integers without gaps
    for i in range(2040, 6000):
        assert DurationHistogram.bin_range(i + 1)[0] == DurationHistogram.bin_range(i)[1] + 1


def test_histogram_quantiles_within_resolution_on_wide_values():
    rng = np.random.default_rng(5)
    values = rng.lognormal(mean=np.log(50_000), sigma=1.5, size=20_000).astype(np.int64)
    h = DurationHistogram()
    for v in values:
        h.add(int(v))
    for q in (0.0, 0.1, 0.5, 0.9, 0.99, 0.999, 1.0):
        true = nearest_rank(values, q)
        (got,) = h.quantiles((q,))
        assert abs(got - true) <= true / 2048 + 0.5, q
    assert h.max == values.max() and h.min == values.min() and h.total == values.sum()
    assert h.quantiles((1.0,)) == [float(values.max())]


def test_empty_histogram_and_summary_before_any_tick():
    h = DurationHistogram()
    assert all(v is None for v in h.summary_us().values())
    assert all(math.isnan(v) for v in h.quantiles((0.5, 0.99)))
    s = RealtimeClock(1e-3).summary()
    assert s["ticks"] == 0 and s["realtime_factor"] is None and s["period_error_us"]["p99"] is None


# --- lockstep --------------------------------------------------------------------------------


def test_lockstep_never_waits_and_measures_compute():
    ft = FakeTime()

    def no_sleep(_s):
        raise AssertionError("lockstep must not sleep")

    clock = make_clock("lockstep", 1e-3, now_ns=ft.now, sleep=no_sleep)
    assert isinstance(clock, LockstepClock)
    ks = []
    for k in clock.ticks(50):
        ks.append(k)
        ft.work(10 * US * (k % 5))
        assert math.isnan(clock.last_period_error_us)
    assert ks == list(range(50))
    s = clock.summary()
    assert s["period_error_us"] is None and s["worst_late_us"] is None
    assert s["compute_us"]["max"] == 40.0 and s["compute_us"]["mean"] == 20.0
    # 50 ticks of 1 ms took 50 × 20 µs of fake time: 1000 times faster than real time
    assert s["realtime_factor"] == pytest.approx(50.0)


# --- explicit API and stop flag --------------------------------------------------------------


def test_explicit_wait_done():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0)
    clock.start()
    assert clock.wait() == 0
    ft.work(300 * US)
    clock.done()
    clock.done()  # idempotent
    assert clock.last_compute_us == 300.0
    assert clock.wait() == 1
    assert clock.wait() == 2  # wait() closes a tick that done() was not called for
    clock.fold()  # the histograms are binned in slack (or here, on demand)
    assert clock.stats.compute.n == 2 and clock.stats.ticks == 3


def test_request_stop_ends_the_loop_before_the_next_tick():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0)
    ks = []
    for k in clock.ticks():
        ks.append(k)
        if k == 3:
            clock.request_stop("SIGINT")
            clock.request_stop("later reason")
    assert ks == [0, 1, 2, 3]
    assert clock.stop_requested and clock.stop_reason == "SIGINT"
    assert clock.summary()["stop_reason"] == "SIGINT"
    clock.fold()
    assert clock.stats.compute.n == 4  # the last tick's compute time was recorded


def test_stop_from_a_signal_handler_during_the_sleep():
    ft = FakeTime()
    clock = rt_clock(ft, spin_us=0)
    previous = signal.signal(signal.SIGUSR1, lambda *_: clock.request_stop("SIGUSR1"))
    try:
        ft.on_sleep = lambda count: signal.raise_signal(signal.SIGUSR1) if count == 5 else None
        ks = list(clock.ticks(100))
    finally:
        signal.signal(signal.SIGUSR1, previous)
    assert ks == [0, 1, 2, 3, 4]  # the tick being waited for when the stop came does not run
    assert clock.stop_reason == "SIGUSR1"


# --- config ----------------------------------------------------------------------------------


def test_timing_config_defaults_and_threshold():
    cfg = TimingConfig()
    assert cfg.overrun_policy == "stop" and cfg.max_consecutive_overruns == 20 and cfg.overrun_threshold_us is None
    assert cfg.threshold_ns(1 * MS) == 1 * MS
    assert TimingConfig(overrun_threshold_us=250).threshold_ns(1 * MS) == 250 * US


@pytest.mark.parametrize(
    "data, path",
    [
        ({"overrun_policy": "ignore"}, "loop.timing.overrun_policy"),
        ({"sched_fifo_priority": 120}, "loop.timing.sched_fifo_priority"),
        ({"cpu_affinity": [0, 0]}, "loop.timing.cpu_affinity"),
        ({"cpu_affinity": []}, "loop.timing.cpu_affinity"),
        ({"spin_us": -1}, "loop.timing.spin_us"),
        ({"max_consecutive_overruns": 0}, "loop.timing.max_consecutive_overruns"),
        ({"spin": 100}, "loop.timing.spin"),
    ],
)
def test_timing_config_rejects_bad_values_with_the_key_path(data, path):
    with pytest.raises(ConfigError) as info:
        validate(TimingConfig, data, prefix="loop.timing")
    assert info.value.path == path


def test_bad_period_and_mode():
    with pytest.raises(ValueError):
        RealtimeClock(0.0)
    with pytest.raises(ValueError):
        LockstepClock(float("nan"))
    with pytest.raises(ValueError):
        make_clock("fast", 1e-3)
