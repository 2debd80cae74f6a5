"""Command timing of the valves: what each spool sees of the commands written to it, and when.

The spool lag of :mod:`hil.models.valves` starts moving the instant a command changes. Real valves
add (``valve`` group, seconds, all 0 by default):

- ``dead_time``: every change reaches the spool this much later (the proportional valve's
  electronics and the spool's breakaway; the transport delay of the command);
- ``open_delay`` / ``close_delay``: a further delay of a change to an open command (any non-zero
  volts) and of a change to closed (0 V) — a switching valve's coil must build up, or release,
  the force that moves its armature, and the two take different times;
- ``min_on_time``: an open command held for less than this never reaches the spool (the coil is
  de-energised before the armature moved). It must not exceed ``dead_time + open_delay``: only
  then is a pulse known to be short before it would have acted.

A change whose effect would come before that of an earlier change still pending (a close that
overtakes a short opening) cancels the earlier one. Event times are on the integrator's substep
grid (0.1 ms by default): the plant splits a tick at them. The controllers' nominal model does
not know any of this (thesis 5.17–5.19 neglect the valve dynamics).
"""

from __future__ import annotations

from typing import Sequence

from hil.models.params import ValveParams

__all__ = ["CommandTiming"]


class CommandTiming:
    """Per-valve timeline of the commands the spools see (module docstring).

    ``valve``: the circuit's :class:`~hil.models.params.ValveParams`; ``n_valves``: 1, 2 or 4.
    Per tick: :meth:`command` with the written commands at the tick's start, then :meth:`pieces`
    to split the tick where the spools' commands change.
    """

    def __init__(self, valve: ValveParams, n_valves: int) -> None:
        self.dead_time = float(valve.dead_time)
        self.open_delay = float(valve.open_delay)
        self.close_delay = float(valve.close_delay)
        self.min_on_time = float(valve.min_on_time)
        self.n = int(n_valves)
        #: False when every delay is 0: the commands reach the spools as written
        self.active = any(x > 0.0 for x in (self.dead_time, self.open_delay, self.close_delay, self.min_on_time))
        self.reset()

    def reset(self) -> None:
        """All valves closed (0 V) since t = 0, nothing pending."""
        self.seen = [0.0] * self.n            # the command each spool acts on now (V)
        self._written = [0.0] * self.n        # the last command written
        self._written_at = [0.0] * self.n     # when it was written (s)
        self._pending: list[list[tuple[float, float]]] = [[] for _ in range(self.n)]  # (effect time, V)
        self.dropped = 0                      # open pulses that never reached a spool

    def command(self, t: float, u: Sequence[float]) -> None:
        """The commands (V, one per valve) written at time ``t`` (s)."""
        for j in range(self.n):
            value = float(u[j])
            prev = self._written[j]
            if value == prev:
                continue
            pending = self._pending[j]
            if prev != 0.0 and t - self._written_at[j] < self.min_on_time and pending and pending[-1][1] == prev:
                pending.pop()  # too short: the armature never moved
                self.dropped += 1
            delay = self.dead_time + (self.close_delay if value == 0.0 else self.open_delay)
            when = t + delay
            while pending and pending[-1][0] >= when:  # overtaken: it never acts
                pending.pop()
                self.dropped += 1
            pending.append((when, value))
            self._written[j] = value
            self._written_at[j] = t

    def pieces(self, t: float, n_sub: int, h: float) -> list[tuple[int, tuple[float, ...]]]:
        """Split the tick [t, t + n_sub·h) into (substeps, spool commands) pieces at the pending
        changes that fall inside it (rounded to the substep grid); applies them."""
        changes: dict[int, list[tuple[int, float]]] = {}
        for j in range(self.n):
            pending = self._pending[j]
            while pending:
                k = int(round((pending[0][0] - t) / h))
                if k >= n_sub:
                    break
                changes.setdefault(max(k, 0), []).append((j, pending.pop(0)[1]))
        out: list[tuple[int, tuple[float, ...]]] = []
        start = 0
        for k in sorted(changes):
            if k > start:
                out.append((k - start, tuple(self.seen)))
                start = k
            for j, value in changes[k]:
                self.seen[j] = value
        out.append((n_sub - start, tuple(self.seen)))
        return out
