"""The real-time board's stream, on the board service itself (no socket, no clock): the write
answering the latest sample integrates its period at once, the sample is held back until its
instant, and the physics is that of lockstep with the same outputs."""

from __future__ import annotations

import msgpack
import pytest

from hil.config.rig import load_rig
from hil.wire.rigsim_protocol import request
from rigsim.server import BoardService
from tests.conftest import RIGS

CYL = RIGS / "cylinder.yaml"
OUT = "valve1/command_v"


def command(k: int) -> float:
    return 5.0 + 2.5 * ((k // 40) % 2) - 1.0 * ((k // 25) % 2)  # a square wave the piston follows


def service(mode: str, seed: int = 5) -> BoardService:
    svc = BoardService(CYL, load_rig(CYL), seed=seed, mode=mode)
    assert svc.handle(request("hello"))["ok"]
    assert svc.handle(request("configure", seed=seed))["ok"]
    return svc


def lockstep_samples(n: int, outputs) -> list[dict]:
    svc = service("lockstep")
    out = []
    for k in range(n):
        out.append(svc.handle(request("step", tick=k, outputs={OUT: outputs(k)}))["sample"])
    return out


def unpack_sample(message: bytes) -> dict:
    sample = msgpack.unpackb(message, raw=False)["sample"]
    sample.pop("mono_ns")
    return sample


def test_a_streamed_session_with_writes_in_time_gives_the_lockstep_bits():
    svc = service("realtime")
    assert svc.handle(request("start", stream=True))["tick"] == 0
    got = []
    for k in range(300):
        assert svc.handle(request("write", tick=k, outputs={OUT: command(k)}, ack=False)) is None
        assert svc.ahead is not None and svc.board.tick == k + 1  # integrated on the write's arrival
        assert svc.published_tick == k  # ... but not yet shown: its instant has not come
        assert svc.handle(request("read"))["sample"]["tick"] == k
        assert svc.handle(request("status"))["tick"] == k
        got.append(unpack_sample(svc.take_ahead()))  # the sample clock, at the instant
    assert got == lockstep_samples(300, command)
    assert svc.late_writes == 0


def test_a_write_noted_early_in_the_period_and_integrated_later_gives_the_same_bits():
    """The sample clock defers the integration of an early write to late in the period (the host's
    tick is over by then): the write is noted, the plant not yet advanced; the bits are lockstep's."""
    svc = service("realtime")
    assert svc.handle(request("start", stream=True))["ok"]
    got = []
    for k in range(300):
        svc.defer_step, svc.written = True, False  # what the sample clock does after pushing sample k
        assert svc.handle(request("write", tick=k, outputs={OUT: command(k)}, ack=False)) is None
        assert svc.written and svc.ahead is None and svc.board.tick == k  # noted, not integrated
        svc.defer_step = False
        svc._step_ahead()  # at DEFER_NS before the instant
        got.append(unpack_sample(svc.take_ahead()))
    assert got == lockstep_samples(300, command)


def test_a_second_write_in_a_period_acts_from_the_next_and_a_late_write_is_counted():
    svc = service("realtime")
    svc.handle(request("start", stream=True))
    got = []
    for k in range(120):
        svc.handle(request("write", tick=k, outputs={OUT: command(k)}, ack=False))
        if k == 50:  # a second write for the same sample: too late for this period
            svc.handle(request("write", tick=k, outputs={OUT: 9.0}, ack=False))
            assert svc.board.outputs()[OUT] == pytest.approx(9.0, abs=1e-3)  # its DAC code
        got.append(unpack_sample(svc.take_ahead()))
    # period 50 was integrated with the first write; the 9 V held until tick 51's write replaced
    # it, so it never acted over a period
    assert got == lockstep_samples(120, command)
    assert svc.late_writes == 0
    # a write answering a sample older than the latest one shown is late
    svc.handle(request("write", tick=118, outputs={OUT: 5.0}, ack=False))
    assert svc.late_writes == 1


def test_without_a_write_the_period_is_integrated_at_its_instant_with_the_outputs_held():
    svc = service("realtime")
    svc.handle(request("start", stream=True))
    svc.handle(request("write", tick=0, outputs={OUT: 7.0}, ack=False))
    first = unpack_sample(svc.take_ahead())
    assert svc.ahead is None
    svc.board.step()  # what the sample clock does at the instant when no write came
    second = svc.handle(request("read"))["sample"]
    assert [first, second] == lockstep_samples(2, lambda k: 7.0)


def test_reset_and_bye_drop_a_sample_held_back():
    svc = service("realtime")
    svc.handle(request("start", stream=True))
    svc.handle(request("write", tick=0, outputs={OUT: 7.0}, ack=False))
    assert svc.ahead is not None
    svc.handle(request("bye"))
    assert svc.ahead is None and not svc.running and svc.published_tick == svc.board.tick


class _Router:
    """The sample clock's view of the server, on a scripted clock: requests were all served,
    ``push_sample`` records what goes out and when; ``write_at`` is when the host's write for the
    latest sample comes (it is noted, as the sample clock's deferral notes it)."""

    def __init__(self, svc: BoardService, now: int, write: tuple[int, float] | None) -> None:
        self.service, self.now, self.write, self.pushed = svc, now, write, []

    def serve_until(self, deadline_ns: int, coarse: bool = False) -> None:
        if self.write is not None:
            tick, volts = self.write
            self.service.handle(request("write", tick=tick, outputs={OUT: volts}, ack=False))
            self.write = None
        if self.service.early and self.service.ahead is not None:
            self.push_sample(self.service.take_ahead())

    def push_sample(self, message: bytes | None = None) -> None:
        self.pushed.append((self.now, unpack_sample(message or self.service.sample_message())))


def test_a_held_up_emulator_pushes_the_samples_due_together_the_first_with_the_hosts_write():
    """Early streaming: the emulator's process wakes 3.5 ms after sample 10's instant (held up by
    the machine). The host's write for sample 10 came in time, so period 10 integrates with it;
    the host cannot answer sample 11 before instant 12, so periods 11-13 integrate with the
    outputs held, and samples 11-13 go out in one go: a host that finds 11 late finds the rest
    queued behind it (hil.runtime.clocks goes on to the newest). The bits are lockstep's."""
    from rigsim.server import _early_period

    period = 1_000_000
    svc = service("realtime")
    assert svc.handle(request("start", stream=True))["ok"]
    svc.early, svc.epoch_ns = True, 0
    for k in range(10):
        svc.handle(request("write", tick=k, outputs={OUT: command(k)}, ack=False))
        svc.take_ahead()
    assert svc.board.tick == 10
    wake = 13 * period + 500_000
    router = _Router(svc, wake, write=(10, 7.5))
    _early_period(router, period, lambda: wake)
    assert [s["tick"] for _, s in router.pushed] == [11, 12, 13]  # in one call: together
    assert svc.late_ticks == 1 and svc.board.tick == 13
    outputs = [command(k) for k in range(10)] + [7.5] * 4
    assert [s for _, s in router.pushed] == lockstep_samples(13, lambda k: outputs[k])[10:]  # samples 11-13
