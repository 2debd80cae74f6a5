"""hil.runtime.os_realtime: options applied where permitted, a clear note where not, and undone after.

Refusals are simulated by monkeypatching the OS calls, so the tests pass (and check the same
thing) whether or not this machine would grant SCHED_FIFO or mlockall.
"""

from __future__ import annotations

import errno
import gc
import os
import resource
import sys
import time

import pytest

from hil.config.experiment_config import TimingConfig
from hil.runtime import os_realtime as realtime
from tests.conftest import RIGS

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux scheduling API")

NONE = dict(timer_slack_ns=None, gc_freeze=False, gil_switch_interval_us=None)  # every option off


def eperm(*_args):
    raise PermissionError(errno.EPERM, os.strerror(errno.EPERM))


def test_nothing_requested_nothing_noted():
    with realtime.apply(TimingConfig(**NONE)) as rt:
        assert rt.notes == [] and rt.granted == {}


@linux_only
def test_sched_fifo_not_permitted_gives_a_note(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", eperm)
    before = os.sched_getscheduler(0)
    rt = realtime.apply(TimingConfig(**NONE, sched_fifo_priority=80))
    assert rt.granted == {"sched_fifo": False}
    (note,) = rt.notes
    assert "SCHED_FIFO priority 80 not permitted" in note
    assert "CAP_SYS_NICE" in note and "RLIMIT_RTPRIO" in note and "running SCHED_OTHER" in note
    assert os.sched_getscheduler(0) == before
    rt.restore()


def test_sched_fifo_missing_api_gives_a_note(monkeypatch):
    monkeypatch.delattr(os, "sched_setscheduler", raising=False)
    rt = realtime.apply(TimingConfig(**NONE, sched_fifo_priority=10))
    assert rt.granted == {"sched_fifo": False}
    assert "not available on this platform" in rt.notes[0]


@linux_only
def test_sched_fifo_granted_is_restored(monkeypatch):
    calls = []
    monkeypatch.setattr(os, "sched_getscheduler", lambda pid: os.SCHED_OTHER)
    monkeypatch.setattr(os, "sched_getparam", lambda pid: os.sched_param(0))
    monkeypatch.setattr(os, "sched_setscheduler", lambda pid, pol, par: calls.append((pid, pol, par.sched_priority)))
    with realtime.apply(TimingConfig(**NONE, sched_fifo_priority=70)) as rt:
        assert rt.granted == {"sched_fifo": True}
        assert calls == [(0, os.SCHED_FIFO, 70)]
    assert calls[-1] == (0, os.SCHED_OTHER, 0)
    rt.restore()  # a second restore does nothing
    assert len(calls) == 2


@linux_only
def test_affinity_refused_gives_a_note(monkeypatch):
    def einval(_pid, _cpus):
        raise OSError(errno.EINVAL, os.strerror(errno.EINVAL))

    monkeypatch.setattr(os, "sched_setaffinity", einval)
    rt = realtime.apply(TimingConfig(**NONE, cpu_affinity=[63]))
    assert rt.granted == {"cpu_affinity": False}
    assert "CPU affinity [63] refused" in rt.notes[0]


@linux_only
def test_affinity_applied_and_restored():
    before = os.sched_getaffinity(0)
    cpu = min(before)
    with realtime.apply(TimingConfig(**NONE, cpu_affinity=[cpu])) as rt:
        assert rt.granted == {"cpu_affinity": True}
        assert os.sched_getaffinity(0) == {cpu}
    assert os.sched_getaffinity(0) == before


def test_mlockall_eperm_gives_a_note(monkeypatch):
    monkeypatch.setattr(resource, "getrlimit", lambda _r: (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
    monkeypatch.setattr(realtime, "_libc_call", lambda name, *a: (-1, errno.EPERM))
    rt = realtime.apply(TimingConfig(**NONE, mlockall=True))
    assert rt.granted == {"mlockall": False}
    assert "mlockall not permitted (needs CAP_IPC_LOCK)" in rt.notes[0]


def test_mlockall_not_tried_under_a_finite_limit_without_the_capability(monkeypatch):
    called = []
    monkeypatch.setattr(resource, "getrlimit", lambda _r: (8 << 20, 8 << 20))
    monkeypatch.setattr(realtime, "_has_capability", lambda bit: False)
    monkeypatch.setattr(realtime, "_libc_call", lambda name, *a: called.append(name) or (0, 0))
    rt = realtime.apply(TimingConfig(**NONE, mlockall=True))
    assert called == []
    assert rt.granted == {"mlockall": False}
    assert "RLIMIT_MEMLOCK is 8388608 bytes" in rt.notes[0] and "CAP_IPC_LOCK" in rt.notes[0]


def test_mlockall_granted_is_undone_with_munlockall(monkeypatch):
    called = []
    monkeypatch.setattr(resource, "getrlimit", lambda _r: (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
    monkeypatch.setattr(realtime, "_libc_call", lambda name, *a: called.append((name, a)) or (0, 0))
    with realtime.apply(TimingConfig(**NONE, mlockall=True)) as rt:
        assert rt.granted == {"mlockall": True}
    assert called == [("mlockall", (realtime.MCL_CURRENT | realtime.MCL_FUTURE,)), ("munlockall", ())]


def test_gc_freeze_and_restore():
    assert gc.isenabled()
    with realtime.apply(TimingConfig(**{**NONE, "gc_freeze": True})) as rt:
        assert rt.granted == {"gc_freeze": True}
        assert not gc.isenabled()
        assert gc.get_freeze_count() > 0
    assert gc.isenabled()
    assert gc.get_freeze_count() == 0


@linux_only
def test_timer_slack_applied_and_restored():
    before, _ = realtime._libc_call("prctl", realtime.PR_GET_TIMERSLACK, 0, 0, 0)
    with realtime.apply(TimingConfig(**{**NONE, "timer_slack_ns": 2000})) as rt:
        assert rt.granted == {"timer_slack": True}
        now, _ = realtime._libc_call("prctl", realtime.PR_GET_TIMERSLACK, 0, 0, 0)
        assert now == 2000
    after, _ = realtime._libc_call("prctl", realtime.PR_GET_TIMERSLACK, 0, 0, 0)
    assert after == before


def test_one_refusal_does_not_stop_the_others(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", eperm, raising=False)
    monkeypatch.setattr(realtime, "_has_capability", lambda bit: False)
    monkeypatch.setattr(resource, "getrlimit", lambda _r: (65536, 65536))
    cfg = TimingConfig(timer_slack_ns=None, sched_fifo_priority=50, mlockall=True, gc_freeze=True,
                       gil_switch_interval_us=None)
    with realtime.apply(cfg) as rt:
        assert rt.granted["gc_freeze"] is True
        assert rt.granted["mlockall"] is False
        assert rt.granted.get("sched_fifo", False) is False
        assert len(rt.notes) == 3
    assert gc.isenabled()


def test_switch_interval_applied_and_restored():
    before = sys.getswitchinterval()
    with realtime.apply(TimingConfig(**{**NONE, "gil_switch_interval_us": 100.0})) as rt:
        assert rt.granted["gil_switch_interval"] and sys.getswitchinterval() == pytest.approx(1e-4)
    assert sys.getswitchinterval() == before


def test_helper_threads_get_a_real_time_priority_below_the_loop(monkeypatch):
    """With SCHED_FIFO for the loop, the helpers named (the log writer) run at FIFO 10 below it."""
    import threading

    calls = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda tid, policy, param: calls.append((tid, policy, param.sched_priority)))
    monkeypatch.setattr(os, "sched_getscheduler", lambda tid: os.SCHED_OTHER)
    monkeypatch.setattr(os, "sched_getparam", lambda tid: os.sched_param(0))
    helper = threading.get_native_id()
    with realtime.apply(TimingConfig(**{**NONE, "sched_fifo_priority": 50}), helpers=[helper]) as rt:
        assert rt.granted["sched_fifo"] and rt.granted["helpers_fifo"]
    assert (0, os.SCHED_FIFO, 50) in calls and (helper, os.SCHED_FIFO, 40) in calls
    assert calls[-1][1] == os.SCHED_OTHER  # restored


def _thread_name(tid: int) -> str:
    try:
        with open(f"/proc/self/task/{tid}/comm") as f:
            return f.read().strip()
    except OSError:
        return ""


@linux_only
def test_a_drivers_io_threads_get_the_loops_priority_and_lose_it_after():
    """The I/O thread that carries every sample to the loop was started with the driver's
    socket, before the loop had SCHED_FIFO: apply() lifts it to the loop's priority, restore()
    undoes it; threads of other contexts are left alone."""
    import zmq

    from hil.network.threads import threads_started

    other = zmq.Context()
    with threads_started() as others:
        other_sock = other.socket(zmq.DEALER)
    ctx = zmq.Context()
    with threads_started() as started:
        sock = ctx.socket(zmq.DEALER)
    try:
        assert started and not set(started) & set(others)
        # libzmq's new threads set their own scheduling (to what they read of it) and then their
        # name, once they run: under load that can come after apply() below and undo restore().
        # Wait for both names (the context's reaper and its one I/O thread) before going on
        deadline = time.monotonic() + 10
        while (sum(_thread_name(tid).startswith("ZMQbg") for tid in started) < 2
               and time.monotonic() < deadline):
            time.sleep(0.005)
        # what each had before (a thread another part of this process started meanwhile is in
        # `started` too, with whatever policy it inherited): restore() puts back exactly that
        before = {tid: os.sched_getscheduler(tid) for tid in started}
        with realtime.apply(TimingConfig(**{**NONE, "sched_fifo_priority": 30}), io_threads=started) as rt:
            if not rt.granted["sched_fifo"]:
                pytest.skip("SCHED_FIFO not permitted here")
            assert rt.granted["io_threads_fifo"]
            for tid in started:
                assert os.sched_getscheduler(tid) == os.SCHED_FIFO and os.sched_getparam(tid).sched_priority == 30
            assert all(os.sched_getscheduler(tid) == os.SCHED_OTHER for tid in others)
        after = {tid: os.sched_getscheduler(tid) for tid in started}
        # named by the time they are read here (libzmq names its threads once they run)
        assert after == before, {tid: (_thread_name(tid), before[tid], after[tid]) for tid in started}
    finally:
        sock.close(0)
        other_sock.close(0)
        ctx.term()
        other.term()


def test_a_spawned_emulator_runs_on_the_cpus_the_loop_is_not_pinned_to():
    import argparse

    from drivers.emulator import spawn_rigsim
    from drivers.urls import _other_cpus
    from rigsim.command_line import _cpus

    assert _cpus("0,2-3") == (0, 2, 3)
    with pytest.raises(argparse.ArgumentTypeError):
        _cpus("-1")
    mine = sorted(os.sched_getaffinity(0))
    assert _other_cpus(None) is None and _other_cpus(mine) is None  # nothing asked, or nothing left over
    if len(mine) < 2:
        pytest.skip("one CPU: nothing to pin apart")
    assert _other_cpus([mine[-1]]) == tuple(mine[:-1])
    proc = spawn_rigsim(RIGS / "cylinder.yaml", "realtime", cpus=(mine[0],))
    try:
        assert os.sched_getaffinity(proc.proc.pid) == {mine[0]}
    finally:
        proc.stop()


def test_a_spawned_emulator_may_share_the_loops_cpus():
    """``loop.timing.emulator_cpus: loop`` puts a spawned emulator on the loop's own CPUs (the
    default ``others`` on the rest); with no pinning asked, neither is pinned."""
    from drivers.urls import driver_for
    from hil.config.experiment_config import read_config

    mine = sorted(os.sched_getaffinity(0))
    if len(mine) < 2:
        pytest.skip("one CPU: nothing to pin apart")
    config = "configs/cylinder-dabsmc-sine.yaml"
    pin = f"loop.timing.cpu_affinity=[{mine[-1]}]"
    assert driver_for(read_config(config, sets=[pin])).cpus == tuple(mine[:-1])
    assert driver_for(read_config(config, sets=[pin, "loop.timing.emulator_cpus=loop"])).cpus == (mine[-1],)
    assert driver_for(read_config(config, sets=["loop.timing.emulator_cpus=loop"])).cpus is None
    with pytest.raises(Exception, match="loop.timing.emulator_cpus"):
        read_config(config, sets=["loop.timing.emulator_cpus=same"])
