"""A fake board: scripted samples in, every write recorded. The driver for unit tests.

Like ros2_control's mock hardware it is part of the product: a user who writes a controller
tests it against this driver without starting rigsim (or against the real plant in process,
``driver.endpoint: inproc://``), and the project's own unit tests use it. It keeps the driver
contract of :mod:`drivers.base` to the letter:

- ``open()`` returns the inventory it was given; ``read()`` the sample of the current tick;
  ``write(outputs)`` hands outputs over and moves to the next tick (lockstep semantics);
  ``safe()`` puts every output at its safe value; ``close()`` is idempotent.
- A **script** makes the samples: a sequence of :class:`~hil.wire.channels.InputSample` (one
  per tick), or a callable ``script(k, outputs) -> InputSample`` that sees the outputs the board
  holds, so a test can close a loop through a toy plant.
- **Failure switches**, as a board fails: ``link_lost_at=k`` makes the write of tick k raise
  :class:`~hil.errors.LinkError`; a write naming a channel the board lacks raises
  :class:`~hil.errors.ProtocolError`; a non-finite volt is refused the way a board refuses it
  (the channel goes to its safe value, the write is counted in ``refused``).
- **Board pacing** (``board_paced=True``): ``start`` starts the fake board's sample clock; then
  ``next_sample`` hands out the samples in order, waiting (``sleep``) until sample k is due at
  ``t0 + k·period`` and stamping it so (``now_ns`` and ``sleep`` are injectable, so a test can
  script a slow host); the ticks in ``lose`` never arrive (gaps in the stream). With
  ``send_late`` ({tick: ns}) the board stamps when it sends each sample (``sent_ns``, as rigsim
  does) and sends those ticks' samples that late: a board held up.

:meth:`FakeDriver.for_rig` builds the inventory and the samples from a rig file and a motion
``motion(t) -> (position, p1, p2)`` in SI, through the rig's transducer calibration and encoder.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, Mapping, Sequence

from drivers.base import Driver
from hil.config.rig import Rig
from hil.errors import LinkError, ProtocolError
from hil.wire.channels import EncoderSample, InputSample, Inventory

__all__ = ["FakeDriver", "Script"]

#: makes the sample of tick k from the outputs the board holds (V by channel name)
Script = Callable[[int, Mapping[str, float]], InputSample]


class FakeDriver(Driver):
    """A board that plays ``script`` and records what it is written (see the module docstring).

    After a run, ``writes`` holds ``(tick, outputs)`` for every write in order, ``outputs`` what
    the board holds now, ``safe_calls`` how often the outputs were made safe, ``refused`` how many
    non-finite volts were turned away.
    """

    def __init__(self, inventory: Inventory, script: Script | Sequence[InputSample], *,
                 link_lost_at: int | None = None, endpoint: str = "fake://", board_paced: bool = False,
                 lose: Sequence[int] = (), send_late: Mapping[int, int] | None = None,
                 now_ns: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.board_paced = board_paced
        self.lose = set(lose)
        self.send_late = dict(send_late) if send_late is not None else None
        self._now = now_ns
        self._sleep = sleep
        self._t0_ns: int | None = None
        self.started = False
        self._given = inventory
        self._script = script if callable(script) else _from_sequence(script)
        self.link_lost_at = link_lost_at
        self.safe_values = inventory.safe_outputs()
        self.outputs: dict[str, float] = dict(self.safe_values)
        self.writes: list[tuple[int, dict[str, float]]] = []
        self.safe_calls = 0
        self.refused = 0
        self.tick = 0  # the sample the next write answers
        self._stream = 0  # board pacing: the next sample the stream hands out
        self.closed = False
        self._sample: InputSample | None = None

    @classmethod
    def for_rig(cls, rig: Rig, motion: Callable[[float], tuple[float, float, float]], *,
                metres_per_rad: float = 1.0, mode: str = "lockstep", **kw) -> "FakeDriver":
        """A fake board built to ``rig``: ``motion(t)`` gives the position (m for the cylinder with
        ``metres_per_rad`` its r_b, rad for the muscles) and the two absolute pressures (Pa) at
        ``t = k / rate``; they reach the runtime as transducer volts and encoder counts (no edge
        timing: an interpolating chain reads mid-count)."""
        inv = rig.inventory(mode, protocol_version=0, extra={"rig": rig.name, "actuator": rig.actuator,
                                                             "valves": rig.valves, "load_mass": rig.load_mass})
        ch = (rig.input_for("p1"), rig.input_for("p2"))
        rad_per_count = rig.encoder_rad_per_count()
        dt = 1.0 / rig.board.rate_hz
        enc = rig.board.encoder.name

        def script(k: int, outputs: Mapping[str, float]) -> InputSample:
            x, p1, p2 = motion(k * dt)
            counts = math.floor(x / metres_per_rad / rad_per_count)
            return InputSample(k, k * dt, {ch[0].name: ch[0].pa_to_volts(p1), ch[1].name: ch[1].pa_to_volts(p2)},
                               {enc: EncoderSample(counts)})

        return cls(inv, script, **kw)

    # -- Driver contract -------------------------------------------------------------------
    def open(self) -> Inventory:
        self.closed = False
        self._inventory = self._given
        self._sample = None
        return self._given

    def read(self) -> InputSample:
        if self._inventory is None:
            raise LinkError("read() before open()", endpoint=self.endpoint)
        if self._sample is None:
            self._sample = self._script(self.tick, self.outputs)
            self.link.replies += 1
        return self._sample

    def start(self) -> None:
        self.started = True
        self._t0_ns = self._now()

    def pending(self) -> bool:
        """Board pacing: the next sample's scheduled instant has come (lost ones never do)."""
        if not self.board_paced or self._t0_ns is None:
            return False
        tick = self._stream
        while tick in self.lose:
            tick += 1
        due, sent = self._instants(tick)
        return (sent or due) <= self._now()

    def _instants(self, tick: int) -> tuple[int, int | None]:
        """Board pacing: when sample ``tick`` is taken, and when it is sent (None: not stamped)."""
        due = self._t0_ns + tick * round(1e9 / self._given.rate_hz)
        return due, (None if self.send_late is None else due + self.send_late.get(tick, 0))

    def next_sample(self, timeout_s: float, *, newest: bool = False) -> InputSample:
        """Board pacing: the next sample of the stream (tick ``self.tick``, or later past the lost
        ones), stamped with its scheduled instant. ``newest`` changes nothing: a fake stream has
        no queue."""
        if not self.board_paced:
            return super().next_sample(timeout_s, newest=newest)
        if self._t0_ns is None:
            self.start()
        while self._stream in self.lose:
            self._stream += 1
        due, sent = self._instants(self._stream)
        now = self._now()
        if (sent or due) > now:
            self._sleep(((sent or due) - now) / 1e9)
        self.tick = self._stream  # a sample the host passes over gets no write: the stream goes on
        self._stream += 1
        s = self._script(self.tick, self.outputs)
        self._sample = dataclasses.replace(s, sampled_ns=due, sent_ns=sent)
        self.link.replies += 1
        return self._sample

    def write(self, outputs: Mapping[str, float]) -> None:
        if self._inventory is None:
            raise LinkError("write() before open()", endpoint=self.endpoint)
        self.link.requests += 1
        if self.link_lost_at is not None and self.tick >= self.link_lost_at:
            self.link.timeouts += 1
            raise LinkError(f"no reply to the write of tick {self.tick} (link_lost_at={self.link_lost_at})",
                            endpoint=self.endpoint, last_received=f"sample of tick {self.tick}")
        unknown = sorted(set(outputs) - set(self.outputs))
        if unknown:
            self.link.errors += 1
            raise ProtocolError(f"no output channel {unknown[0]!r}; outputs: {', '.join(self.outputs)}",
                                endpoint=self.endpoint)
        for name, volts in outputs.items():
            if math.isfinite(volts):
                self.outputs[name] = float(volts)
            else:
                self.refused += 1
                self.outputs[name] = self.safe_values[name]
        self.writes.append((self.tick, dict(outputs)))
        self.tick += 1
        if not self.board_paced:
            self._sample = None

    def safe(self) -> None:
        self.outputs = dict(self.safe_values)
        self.safe_calls += 1

    def close(self) -> None:
        self.closed = True


def _from_sequence(samples: Sequence[InputSample]) -> Script:
    samples = list(samples)

    def script(k: int, outputs: Mapping[str, float]) -> InputSample:
        if k >= len(samples):
            raise LinkError(f"the script has {len(samples)} samples, tick {k} asked for one more",
                            endpoint="fake://")
        return samples[k]

    return script
