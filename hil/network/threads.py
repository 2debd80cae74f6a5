"""Helper threads that never compete with the loop thread.

The loop thread may run under ``SCHED_FIFO`` and be pinned to CPUs (``loop.timing``). Threads
inherit both from the thread that creates them, so every helper (ZeroMQ's I/O thread, the CURVE
authenticator, the control server, the Foxglove server's threads) is created in, or demotes
itself to, ordinary scheduling (``SCHED_OTHER``) and moves off the loop's CPUs when others exist.
"""

from __future__ import annotations

import contextlib
import os
import threading
from typing import Any, Callable, Iterator, TypeVar

__all__ = ["demote_current_thread", "call_in_ordinary_thread", "threads_started"]

T = TypeVar("T")


def demote_current_thread() -> None:
    """Make the calling helper thread ordinary: SCHED_OTHER if it inherited a real-time policy,
    and off the CPUs it inherited if the loop thread was pinned to some and others exist.

    Best effort: what the OS refuses is left as it is (lowering a policy needs no privilege).
    """
    if hasattr(os, "sched_getscheduler"):
        try:
            if os.sched_getscheduler(0) != os.SCHED_OTHER:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
    if hasattr(os, "sched_getaffinity"):
        try:
            inherited = os.sched_getaffinity(0)
            others = set(range(os.cpu_count() or 1)) - inherited
            if others:
                # the kernel keeps the CPUs of this set that the process may use; EINVAL if none,
                # i.e. the loop thread was not pinned and there is nothing to move away from
                os.sched_setaffinity(0, others)
        except OSError:
            pass


def call_in_ordinary_thread(fn: Callable[[], T]) -> T:
    """Run ``fn()`` in a fresh thread demoted to ordinary scheduling; return or raise its result.

    Threads inherit the scheduling policy of the thread that creates them, so helper threads
    created inside ``fn`` (ZeroMQ's I/O thread, the authenticator) are ordinary too.
    """
    box: dict[str, Any] = {}

    def body() -> None:
        demote_current_thread()
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed back to the caller
            box["error"] = exc

    t = threading.Thread(target=body, name="hil-remote-setup", daemon=True)
    t.start()
    t.join()
    if "error" in box:
        raise box["error"]
    return box["value"]


def _task_ids() -> set[int]:
    try:
        return {int(t) for t in os.listdir("/proc/self/task")}
    except OSError:  # not Linux: no thread ids to schedule anyway
        return set()


@contextlib.contextmanager
def threads_started() -> Iterator[list[int]]:
    """Yield a list that holds, after the block, the native ids of the threads of this process
    that started during it (Linux; empty elsewhere), e.g. the I/O threads of a ZeroMQ context
    started by its first socket."""
    started: list[int] = []
    before = _task_ids()
    yield started
    started.extend(sorted(_task_ids() - before))
