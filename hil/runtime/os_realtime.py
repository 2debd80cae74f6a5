"""Process-level real-time options for the loop, applied where permitted, noted where not.

:func:`apply` takes the options of a :class:`~hil.runtime.clocks.TimingConfig` and returns an
:class:`Applied` handle: ``notes`` says, one line per requested option, what was done or why not
(never an exception for a missing permission), and ``restore()`` undoes what was done::

    with realtime.apply(cfg.loop.timing) as rt:
        for note in rt.notes:
            log.info(note)
        run_loop()

Scope on Linux: SCHED_FIFO, CPU affinity and timer slack belong to the **calling thread** (call
``apply`` from the loop's thread); threads it starts afterwards inherit them, so start helper
threads (log writer, telemetry) first if they should stay ordinary. mlockall and the garbage
collector are process-wide.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import gc
import os
import resource
import sys
from dataclasses import dataclass, field
from typing import Callable, Sequence

from hil.config.experiment_config import TimingConfig

__all__ = ["Applied", "apply", "process_age_s"]

# Linux values (asm-generic; the same on x86, arm, arm64, riscv)
MCL_CURRENT = 1
MCL_FUTURE = 2
PR_SET_TIMERSLACK = 29
PR_GET_TIMERSLACK = 30
CAP_IPC_LOCK = 14


@dataclass
class Applied:
    """What :func:`apply` did: ``notes`` (one per requested option), ``granted`` (option → bool).

    ``restore()`` undoes every applied option in reverse order; calling it again does nothing.
    """

    notes: list[str] = field(default_factory=list)
    granted: dict[str, bool] = field(default_factory=dict)
    _undo: list[Callable[[], None]] = field(default_factory=list, repr=False)

    def restore(self) -> None:
        while self._undo:
            undo = self._undo.pop()
            try:
                undo()
            except OSError:
                pass  # restoring a looser setting cannot usefully fail the run's end

    def __enter__(self) -> Applied:
        return self

    def __exit__(self, *exc) -> None:
        self.restore()

    def _ok(self, key: str, note: str, undo: Callable[[], None] | None = None) -> None:
        self.granted[key] = True
        self.notes.append(note)
        if undo is not None:
            self._undo.append(undo)

    def _no(self, key: str, note: str) -> None:
        self.granted[key] = False
        self.notes.append(note)


def _libc_call(name: str, *args: int) -> tuple[int, int]:
    """Call libc ``name(*args)``; return (result, errno). Raises AttributeError if absent."""
    path = ctypes.util.find_library("c")
    libc = ctypes.CDLL(path, use_errno=True)
    fn = getattr(libc, name)
    ctypes.set_errno(0)
    res = fn(*[ctypes.c_ulong(a) for a in args])
    return res, ctypes.get_errno()


def _has_capability(bit: int) -> bool:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("CapEff:"):
                    return bool(int(line.split()[1], 16) >> bit & 1)
    except OSError:
        pass
    return False


def _limit_text(value: int) -> str:
    return "unlimited" if value == resource.RLIM_INFINITY else str(value)


def _sched_fifo(out: Applied, priority: int) -> None:
    key = "sched_fifo"
    if not hasattr(os, "sched_setscheduler") or not hasattr(os, "SCHED_FIFO"):
        out._no(key, f"SCHED_FIFO priority {priority} not available on this platform; running with the default scheduler")
        return
    old_policy = os.sched_getscheduler(0)
    old_param = os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
        out._no(key, f"SCHED_FIFO priority {priority} not permitted (needs CAP_SYS_NICE or an rtprio "
                     f"limit >= {priority}; RLIMIT_RTPRIO is {_limit_text(soft)}); running SCHED_OTHER")
        return
    except OSError as exc:
        out._no(key, f"SCHED_FIFO priority {priority} refused ({exc.strerror}); running SCHED_OTHER")
        return
    out._ok(key, f"SCHED_FIFO priority {priority} on the loop thread",
            lambda: os.sched_setscheduler(0, old_policy, old_param))


def _affinity(out: Applied, cpus: list[int]) -> None:
    key = "cpu_affinity"
    if not hasattr(os, "sched_setaffinity"):
        out._no(key, f"CPU affinity {cpus} not available on this platform; the loop may run on any CPU")
        return
    old = os.sched_getaffinity(0)
    try:
        os.sched_setaffinity(0, cpus)
    except PermissionError:
        out._no(key, f"CPU affinity {cpus} not permitted; the loop may run on any of CPUs {sorted(old)}")
        return
    except OSError as exc:
        out._no(key, f"CPU affinity {cpus} refused ({exc.strerror}); this process may use CPUs "
                     f"{sorted(old)}; the loop may run on any of them")
        return
    out._ok(key, f"loop thread pinned to CPU(s) {sorted(cpus)}", lambda: os.sched_setaffinity(0, old))


def _mlockall(out: Applied) -> None:
    key = "mlockall"
    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft != resource.RLIM_INFINITY and not _has_capability(CAP_IPC_LOCK):
        # With MCL_FUTURE and a finite limit, a later allocation past the limit fails mid-run.
        out._no(key, f"mlockall not applied: RLIMIT_MEMLOCK is {soft} bytes and the process lacks "
                     f"CAP_IPC_LOCK (raise 'memlock' to unlimited); memory may page")
        return
    try:
        res, err = _libc_call("mlockall", MCL_CURRENT | MCL_FUTURE)
    except (OSError, AttributeError):
        out._no(key, "mlockall not available on this platform; memory may page")
        return
    if res != 0:
        why = {errno.EPERM: "not permitted (needs CAP_IPC_LOCK)",
               errno.ENOMEM: f"over RLIMIT_MEMLOCK ({_limit_text(soft)} bytes)"}.get(err, os.strerror(err))
        out._no(key, f"mlockall {why}; memory may page")
        return
    out._ok(key, "all current and future memory locked (mlockall)", lambda: _libc_call("munlockall"))


def _gc_freeze(out: Applied) -> None:
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    frozen = gc.get_freeze_count()

    def undo() -> None:
        gc.unfreeze()
        if was_enabled:
            gc.enable()

    out._ok("gc_freeze", f"garbage collector frozen ({frozen} objects) and disabled for the run; "
                         f"reference cycles made during the run are freed only after it", undo)


def _timer_slack(out: Applied, slack_ns: int) -> None:
    key = "timer_slack"
    try:
        old, _ = _libc_call("prctl", PR_GET_TIMERSLACK, 0, 0, 0)
        res, err = _libc_call("prctl", PR_SET_TIMERSLACK, slack_ns, 0, 0)
    except (OSError, AttributeError):
        out._no(key, f"timer slack {slack_ns} ns not available on this platform")
        return
    if res != 0 or old < 0:
        out._no(key, f"timer slack {slack_ns} ns refused ({os.strerror(err)})")
        return
    out._ok(key, f"timer slack of the loop thread {slack_ns} ns (was {old} ns)",
            lambda: _libc_call("prctl", PR_SET_TIMERSLACK, old, 0, 0))


def _switch_interval(out: Applied, us: float) -> None:
    old = sys.getswitchinterval()
    sys.setswitchinterval(us / 1e6)
    out._ok("gil_switch_interval", f"interpreter switch interval {us:g} µs (was {old * 1e6:g} µs): another "
                                   f"Python thread yields the interpreter to the loop that fast",
            lambda: sys.setswitchinterval(old))


def _helpers_fifo(out: Applied, priority: int, threads: Sequence[int]) -> None:
    """The Python helper threads the loop waits on for the interpreter (the log writer) get a
    real-time priority below the loop's: the loop still preempts them, but ordinary load cannot
    stall one while it holds the interpreter (an inversion through the GIL)."""
    _threads_fifo(out, "helpers_fifo", max(1, priority - 10), threads, "helper thread(s) of the run (the log writer)")


def _io_threads_fifo(out: Applied, priority: int, threads: Sequence[int]) -> None:
    """The driver's I/O threads (a ZeroMQ context's) carry samples from the socket to the loop
    and writes back: at the loop's priority, so that ordinary load cannot hold a sample the loop
    is waiting for. They were started with the driver's socket, before the loop had its
    priority to inherit."""
    _threads_fifo(out, "io_threads_fifo", priority, threads,
                  "I/O thread(s) of the driver (they carry the board's samples to the loop)")


def _threads_fifo(out: Applied, key: str, priority: int, threads: Sequence[int], what: str) -> None:
    """SCHED_FIFO ``priority`` on each of ``threads`` (native ids) that allows it, undone at the end."""
    done = []
    for tid in threads:
        try:
            old = (os.sched_getscheduler(tid), os.sched_getparam(tid))
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            done.append((tid, old))
        except OSError:
            pass
    if done:
        def undo() -> None:
            for tid, (policy, param) in done:
                try:
                    os.sched_setscheduler(tid, policy, param)
                except OSError:
                    pass  # the thread has ended

        out._ok(key, f"SCHED_FIFO priority {priority} on {len(done)} {what}", undo)


def apply(config: TimingConfig, helpers: Sequence[int] = (), io_threads: Sequence[int] = ()) -> Applied:
    """Apply the real-time options of ``config`` that are requested and permitted.

    Never raises for a refused option: each requested option adds one note, and
    ``granted[option]`` tells whether it took effect. Options left at their "off" value
    (``None`` / ``False``) add nothing. ``helpers`` are native ids of the run's Python helper
    threads, lifted below the loop's priority when the loop gets SCHED_FIFO; ``io_threads``
    (the driver's :meth:`~drivers.base.Driver.service_threads`) then get the loop's own priority.
    """
    out = Applied()
    if config.timer_slack_ns is not None:
        _timer_slack(out, config.timer_slack_ns)
    if config.cpu_affinity is not None:
        _affinity(out, config.cpu_affinity)
    if config.sched_fifo_priority is not None:
        _sched_fifo(out, config.sched_fifo_priority)
        if out.granted.get("sched_fifo"):
            if helpers:
                _helpers_fifo(out, config.sched_fifo_priority, helpers)
            if io_threads:
                _io_threads_fifo(out, config.sched_fifo_priority, io_threads)
    if config.gil_switch_interval_us is not None:
        _switch_interval(out, config.gil_switch_interval_us)
    if config.mlockall:
        _mlockall(out)
    if config.gc_freeze:
        _gc_freeze(out)
    return out


def process_age_s() -> float | None:
    """Seconds since this process started (Linux, 10 ms resolution); None where unknown."""
    try:
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
        return uptime - int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None
