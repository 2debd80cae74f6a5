"""The real-time board inside the host's process (rigsim.inprocess): its sample clock runs on an
injected clock here, so each test says exactly when the host writes and waits.

What it must keep: a write in time acts over the whole period it answers, so a host that is
always in time sees the lockstep board's samples bit for bit; a late write is counted and the
periods before it hold the old outputs; samples due while the host was away are taken at once,
queued in order at their own instants, and dropped past the queue's bound (a gap the host sees).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.emulator import EmulatorDriver
from hil.config.rig import load_rig
from hil.errors import ProtocolError
from hil.wire.rigsim_protocol import PROTOCOL_VERSION, sample_from_wire
from rigsim.inprocess import InProcessSampleClock
from rigsim.server import SPIN_NS, START_LEAD_PERIODS, STREAM_HWM, BoardService

ROOT = Path(__file__).resolve().parent.parent
RIG = ROOT / "configs" / "rigs" / "cylinder.yaml"
MS = 1_000_000
US = 1_000


class FakeTime:
    """Monotonic ns that moves 1 µs per reading (so a spin ends) and by each sleep."""

    def __init__(self, t: int = 10_000 * MS) -> None:
        self.t = t
        self.sleeps: list[int] = []

    def now(self) -> int:
        self.t += US
        return self.t

    def sleep(self, s: float) -> None:
        self.sleeps.append(round(s * 1e9))
        self.t += round(s * 1e9)

    def until(self, t: int) -> None:
        self.t = max(self.t, t)


def service(mode: str, seed: int = 3) -> BoardService:
    svc = BoardService(RIG, load_rig(RIG), seed=seed, mode=mode)
    svc.handle({"v": PROTOCOL_VERSION, "op": "hello"})
    svc.handle({"v": PROTOCOL_VERSION, "op": "configure", "seed": seed})
    return svc


def outputs(svc: BoardService, k: int) -> dict[str, float]:
    """A valve command that changes every tick (so a period integrated with the wrong one shows)."""
    return {name: 5.0 + 2.0 * np.sin(0.05 * k + i) for i, name in enumerate(svc.board.outputs())}


def same(a, b) -> bool:
    return (a.tick, a.analog, a.encoders) == (b.tick, b.analog, b.encoders)


def lockstep_samples(writes: list[dict], seed: int = 3) -> list:
    """The lockstep board's samples 0..len(writes), write k held over period k."""
    svc = service("lockstep", seed)
    got = [svc.board.latest]
    for k, out in enumerate(writes):
        reply = svc.handle({"v": PROTOCOL_VERSION, "op": "step", "tick": k, "outputs": out})
        got.append(sample_from_wire(reply["sample"]))
    return got


def started(ft: FakeTime) -> tuple[BoardService, InProcessSampleClock, int]:
    svc = service("realtime")
    clock = InProcessSampleClock(svc, now_ns=ft.now, sleep=ft.sleep)
    first = clock.start()
    return svc, clock, first


def test_a_host_in_time_sees_the_lockstep_samples_at_their_instants():
    ft = FakeTime()
    svc, clock, first = started(ft)
    assert first == clock.instant(0) and first - ft.t == pytest.approx(START_LEAD_PERIODS * MS, abs=5 * US)
    writes = [outputs(svc, k) for k in range(40)]
    seen = []
    for k, out in enumerate(writes):
        instant, sample = clock.next_sample()
        assert sample.tick == k and instant == first + k * MS
        assert instant <= ft.t < instant + 5 * US  # handed over on its instant: slept, then spun
        seen.append(sample)
        ft.t += 150 * US  # the host's tick
        clock.write(k, out)
    seen.append(clock.next_sample()[1])
    expected = lockstep_samples(writes)
    assert all(same(a, b) for a, b in zip(seen, expected)) and len(seen) == len(expected)
    # each wait slept to SPIN_NS before the instant (the first from start, the rest from the write)
    assert ft.sleeps[1:] == [MS - 150 * US - SPIN_NS - 2 * US] * 40
    assert (svc.late_ticks, svc.late_writes, clock.dropped) == (0, 0, 0)


def test_a_late_write_is_counted_and_acts_from_the_next_period():
    ft = FakeTime()
    svc, clock, first = started(ft)
    writes = [outputs(svc, k) for k in range(4)]
    _, s0 = clock.next_sample()
    clock.write(0, writes[0])
    _, s1 = clock.next_sample()
    ft.until(clock.instant(2) + 100 * US)  # tick 1 overran: its write comes after sample 2's instant
    clock.write(1, writes[1])
    assert (svc.late_writes, svc.late_ticks) == (1, 1)  # sample 2 was taken late, with the outputs held
    instant, s2 = clock.next_sample()
    assert instant == clock.instant(2) and ft.t > instant  # queued: no wait
    clock.write(2, writes[2])
    _, s3 = clock.next_sample()
    # period 1 (sample 1 to 2) ran with write 0 held; write 1 acted from its arrival until write 2,
    # in time for sample 2, set the outputs of period 2 (as on the server: the latest write wins)
    expected = lockstep_samples([writes[0], writes[0], writes[2]])
    assert [same(a, b) for a, b in zip([s0, s1, s2, s3], expected)] == [True] * 4
    assert svc.late_writes == 1


def test_samples_due_while_the_host_was_away_queue_in_order_and_overflow_as_a_gap():
    ft = FakeTime()
    svc, clock, first = started(ft)
    clock.next_sample()
    clock.write(0, outputs(svc, 0))
    ft.until(clock.instant(5) + 500 * US)  # the host stalls for 4.5 periods
    got = [clock.next_sample() for _ in range(5)]
    assert [s.tick for _, s in got] == [1, 2, 3, 4, 5]
    assert [i for i, _ in got] == [clock.instant(k) for k in range(1, 6)]
    assert svc.late_ticks == 4  # sample 1 was integrated (with the write in time) on the host's return
    assert not clock.pending() and ft.t < clock.instant(6)
    # a stall longer than the queue: the newest samples beyond it are dropped
    clock.write(5, outputs(svc, 5))
    ft.until(clock.instant(6 + STREAM_HWM + 20) + 10 * US)
    ticks = []
    while clock.pending():
        ticks.append(clock.next_sample()[1].tick)
    assert len(ticks) == STREAM_HWM and ticks[0] == 6 and clock.dropped == 20 + 1
    assert clock.next_sample()[1].tick == 6 + STREAM_HWM + 21  # the host sees the gap


def test_the_watchdog_takes_the_outputs_safe_when_the_host_stops_writing():
    ft = FakeTime()
    svc, clock, first = started(ft)
    clock.next_sample()
    clock.write(0, {n: 9.0 for n in svc.board.outputs()})
    n = round(svc.board.watchdog_s * 1000) + 1
    for _ in range(n):
        clock.next_sample()
    safe = dict(zip(svc.board.outputs(), svc.board._neutral.tolist()))
    assert svc.board.watchdog_tripped and svc.board.outputs() == safe and 9.0 not in safe.values()


def test_the_driver_runs_the_in_process_board_in_real_time():
    """EmulatorDriver(inproc://, realtime) on the host's real clock: board-paced samples stamped
    with their instants, a non-finite volt put safe and counted, an unknown channel refused by name."""
    drv = EmulatorDriver(RIG, endpoint="inproc://", mode="realtime", seed=1)
    inv = drv.open()
    try:
        assert inv.mode == "realtime" and drv.board_paced
        drv.start()
        first = drv.first_sample_ns
        names = inv.analog_out_names()
        for k in range(20):
            s = drv.next_sample(1.0)
            assert s.tick == k and s.sampled_ns == first + k * MS and s.truth is not None
            drv.write({n: 6.0 for n in names})
        drv.write({names[0]: float("nan")})
        assert drv.link.errors == 1
        assert drv._t.service.board.outputs()[names[0]] == inv.safe_outputs()[names[0]] != 6.0
        with pytest.raises(ProtocolError, match="no output channel 'valve9'"):
            drv.write({"valve9": 1.0})
        drv.safe()
        st = drv.stats()
        assert st["stream"] == "in-process" and st["dropped"] == 0 and st["board_late_samples"] is not None
    finally:
        drv.close()
