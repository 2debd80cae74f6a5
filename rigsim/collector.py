"""The garbage collector held off while a board's sample clock runs.

A full collection of an emulator process's heap (numba's and NumPy's objects) takes tens of ms:
long enough that a real-time board would miss dozens of sample instants and
the host's loop would stop for overruns. While a stream runs, what exists is frozen (moved out of
the collector's reach, :func:`gc.freeze`) and automatic collection is off; the per-sample
temporaries are acyclic and freed by reference counting. When the stream ends the collector is
given back, and a cycle made during the stream is freed then.
"""

from __future__ import annotations

import gc

__all__ = ["CollectorHold"]


class CollectorHold:
    """Freeze and disable the collector between :meth:`hold` and :meth:`release` (both idempotent,
    so a serve loop may call them on every pass); also a context manager."""

    def __init__(self) -> None:
        self.held = False
        self._was_enabled = True

    def hold(self) -> None:
        if self.held:
            return
        self._was_enabled = gc.isenabled()
        gc.freeze()
        gc.disable()
        self.held = True

    def release(self) -> None:
        if not self.held:
            return
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()
        self.held = False

    def __enter__(self) -> CollectorHold:
        self.hold()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
