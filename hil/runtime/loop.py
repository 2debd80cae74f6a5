"""The 1 kHz loop: one fixed order per tick, a clock that decides when ticks start.

Tick k runs at t_k = k·T_s: read → convert → estimate → reference → control → actuate → safety
→ write → record. Whatever goes wrong inside a tick (a safety limit, the link, a signal), the
loop stops at once, and :meth:`Loop.run` puts the outputs in their safe state before anything
else. The loop does no blocking I/O of its own: records go to the log's writer thread and
telemetry is fire-and-forget.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

from hil.controllers.interface import Controller
from hil.signals.values import Reference
from hil.errors import EXIT_INTERRUPTED, EXIT_LINK, EXIT_OK, EXIT_SAFETY, HilError, LinkError, SafetyError
from hil.runtime.timing_stats import StageTimes

__all__ = ["Loop", "Outcome"]


@dataclass
class Outcome:
    """How a loop run ended: ticks run, the reason and exit code, whether the outputs went safe."""

    ticks: int
    exit_reason: str
    exit_code: int
    error: BaseException | None = None
    safe_ok: bool = True
    notes: list[str] = field(default_factory=list)


class Loop:
    """Runs the parts of an experiment (built by :mod:`hil.runtime.assembly`) for ``n_ticks`` ticks.

    The clock (:func:`hil.runtime.clocks.make_clock`) decides when each tick starts and holds
    the one stop flag: :meth:`request_stop` sets it, the clock's tick iterator ends on it.
    """

    def __init__(self, *, driver, clock, chain, reference, controller: Controller, actuation, limits,
                 recorder, n_ticks: int, dt: float, u_max: float, hooks: list[Callable] | None = None,
                 read: Callable | None = None):
        self.driver = driver
        #: how the tick gets its sample: ``driver.read`` (lockstep, board pacing) or
        #: ``driver.poll_latest`` (real time paced by the runtime's clock)
        self.read = read or driver.read
        self.clock = clock
        #: the time of each stage of each tick (:data:`hil.runtime.timing_stats.STAGES`)
        self.stage_times = StageTimes()
        clock.also_fold = self.stage_times.fold
        clock.on_skipped = self.pass_over
        self.chain = chain
        self.reference = reference
        self.controller = controller
        self.actuation = actuation
        self.limits = limits
        self.recorder = recorder
        self.n_ticks = n_ticks
        self.dt = dt
        self.u_max = u_max
        self.hooks = hooks or []  # called after each tick with (k, recorder): telemetry, control
        self.ticks_done = 0
        self._ref_offset = 0.0  # reference time = t − offset (grows while paused)
        self._paused_at: float | None = None  # reference time at which it was paused

    @property
    def reference_paused(self) -> bool:
        return self._paused_at is not None

    def pause_reference(self) -> None:
        """Hold the reference where it is (the controller keeps regulating to it)."""
        if self._paused_at is None:
            self._paused_at = self.ticks_done * self.dt - self._ref_offset

    def resume_reference(self) -> None:
        """Continue the reference from where it was paused (no jump)."""
        if self._paused_at is not None:
            self._ref_offset = self.ticks_done * self.dt - self._paused_at
            self._paused_at = None

    def reference_time(self, k: int) -> float:
        """The time (s) at which tick ``k`` samples the reference: k·T_s less the time spent paused."""
        return k * self.dt - self._ref_offset if self._paused_at is None else self._paused_at

    def request_stop(self, reason: str, exit_code: int = EXIT_INTERRUPTED) -> None:
        """Ask the loop to stop at the next tick boundary (safe from signal handlers/threads)."""
        self.clock.request_stop(reason, exit_code)

    @property
    def stop_reason(self) -> tuple[str, int] | None:
        """(reason, exit code) of the stop asked for, or None."""
        c = self.clock
        return (c.stop_reason, c.stop_exit_code) if c.stop_requested else None

    def tick(self, k: int) -> None:
        now = time.monotonic_ns
        c0 = now()
        t = k * self.dt
        sample = self.read()
        c1 = now()
        meas = self.chain.measure(sample, t)
        c2 = now()
        ref = self._reference(k)
        c3 = now()
        u, u_sat = self._control(meas, ref)
        c4 = now()
        outputs = self.actuation.outputs(k, u_sat)
        c5 = now()
        self.limits.check(k, meas.x, meas.p1, meas.p2, u)
        self.limits.check_outputs(k, outputs)
        c6 = now()
        self.driver.write(outputs)
        c7 = now()
        self.recorder.record(k, t, sample, meas, ref, u, u_sat, outputs, self.controller.internals())
        c8 = now()
        for hook in self.hooks:
            hook(k, self.recorder)
        c9 = now()
        self.stage_times.add((self.clock.arrival_ns or c0, c0, c1, c2, c3, c4, c5, c6, c7, c8, c9))

    def _reference(self, k: int) -> Reference:
        ref = self.reference.at(self.reference_time(k))
        if self._paused_at is not None:  # a held reference does not move: its derivatives are zero
            ref = Reference(ref.x, 0.0, 0.0, 0.0)
        return ref

    def _control(self, meas, ref: Reference) -> tuple[float, float]:
        """The law's output (V) and the same saturated at ±u_max, which the law is told of."""
        u = self.controller.update(meas, ref)
        u_sat = u if not (u > self.u_max or u < -self.u_max) else math.copysign(self.u_max, u)
        self.controller.saturated(u_sat)
        return u, u_sat

    def pass_over(self, k: int, sample) -> None:
        """Sample ``k``, which the clock passes over (policies 'skip' and 'stop', after a
        stall): it goes through the signal chain, the safety limits and the controller, so the
        regressions, the integrals and the observers keep one step per board sample, but nothing
        is actuated, written or logged for it, and it is not counted as a tick run."""
        meas = self.chain.measure(sample, k * self.dt)
        u, _ = self._control(meas, self._reference(k))
        self.limits.check(k, meas.x, meas.p1, meas.p2, u)

    def warm_up(self, sample, rounds: int = 3) -> None:
        """Run every stage of a tick on ``sample`` (nothing written to the board, nothing logged),
        then reset what holds state: the compiled kernels are compiled or loaded from their cache
        and every first-call cost is paid now, before tick 0, not inside it."""
        for _ in range(rounds):
            meas = self.chain.measure(sample, 0.0)
            ref = self.reference.at(0.0)
            u, u_sat = self._control(meas, ref)
            self.actuation.outputs(0, u_sat)
            try:
                self.limits.check(0, meas.x, meas.p1, meas.p2, u)
            except SafetyError:
                pass  # a first sample outside the limits stops tick 0, not the rehearsal
            self.recorder.rehearse(0.0, sample, meas, ref, u, u_sat, self.actuation.outputs(0, u_sat),
                                   self.controller.internals())
        self.controller.reset()
        self.chain.reset()

    def run(self) -> Outcome:
        """Run the ticks; whatever ends them, put the outputs in their safe state first."""
        try:
            for k in self.clock.ticks(self.n_ticks):
                self.tick(k)
                self.ticks_done = k + 1
            stop = self.stop_reason
            outcome = Outcome(self.ticks_done, *stop) if stop else Outcome(self.ticks_done, "completed", EXIT_OK)
        except SafetyError as exc:
            outcome = Outcome(self.ticks_done, f"safety stop: {exc}", EXIT_SAFETY, exc)
        except LinkError as exc:
            outcome = Outcome(self.ticks_done, f"link failure: {exc}", EXIT_LINK, exc)
        except KeyboardInterrupt:
            outcome = Outcome(self.ticks_done, "interrupted (SIGINT)", EXIT_INTERRUPTED)
        except HilError as exc:
            outcome = Outcome(self.ticks_done, f"{type(exc).__name__}: {exc}", exc.exit_code, exc)
        except Exception as exc:  # a bug in a controller or estimator: still stop safely
            outcome = Outcome(self.ticks_done, f"internal error: {type(exc).__name__}: {exc}", EXIT_SAFETY, exc)
        finally:
            safe_ok = self._safe()
        outcome.safe_ok = safe_ok
        if not safe_ok:
            outcome.notes.append("could not confirm the safe state with the board (link down); "
                                 "the board's watchdog takes the outputs safe")
        return outcome

    def _safe(self) -> bool:
        try:
            self.driver.safe()
            return True
        except Exception:
            return False
