"""Waiting for an instant on the monotonic clock: sleep, then spin.

``time.sleep`` wakes ~0.1–0.2 ms late at its p99 on an ordinary kernel, so a wait that must end
on an instant sleeps until ``spin_ns`` before it and spins the rest. Used by the runtime's clock
(its deadlines), the in-process board (its sample instants) and the emulator driver (holding a
sample that came early until its instant).
"""

from __future__ import annotations

import time
from typing import Callable


def sleep_then_spin(due_ns: int, spin_ns: int, now: int, *, now_ns: Callable[[], int] = time.monotonic_ns,
                    sleep: Callable[[float], None] = time.sleep) -> int:
    """Return at ``due_ns`` (monotonic ns), or at once if it has passed: asleep until ``spin_ns``
    before it, then spinning. ``now`` is the caller's latest reading of ``now_ns`` (the clock is
    not read again when it is already past); returns the reading at the end (≥ ``due_ns``, or
    ``now`` if that was). ``now_ns`` and ``sleep`` (seconds) are injected by tests."""
    if due_ns - now > spin_ns:
        sleep((due_ns - spin_ns - now) / 1e9)
        now = now_ns()
    while now < due_ns:
        now = now_ns()
    return now
