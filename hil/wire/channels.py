"""What crosses the board boundary: channel specs, the inventory, and one sample's inputs.

A board (a real DAQ board, or rigsim's virtual one) and the runtime agree on these types and
nothing else: channels, volts, counts and timestamps, never pressures or metres. Both wire
codecs (:mod:`hil.wire.rigsim_protocol` over ZeroMQ, :mod:`hil.wire.serial_frames` over a
serial line) carry them; the driver contract (:mod:`drivers.base`) returns them.

Channel names say what and which: ``chamber1/pressure_v``, ``valve1/command_v``, ``encoder``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

__all__ = [
    "AnalogInSpec",
    "AnalogOutSpec",
    "EncoderSpec",
    "Inventory",
    "EncoderSample",
    "InputSample",
]


@dataclass(frozen=True)
class AnalogInSpec:
    """An analog input channel: ``range_v`` (V, low, high) and ADC resolution in bits."""

    name: str
    range_v: tuple[float, float]
    bits: int


@dataclass(frozen=True)
class AnalogOutSpec:
    """An analog output channel: range (V), DAC bits and the safe value (V) the board falls back to."""

    name: str
    range_v: tuple[float, float]
    bits: int
    safe_v: float


@dataclass(frozen=True)
class EncoderSpec:
    """A quadrature encoder input: counts per revolution and the edge-timer frequency (Hz)."""

    name: str
    counts_per_rev: int
    timer_hz: float


@dataclass(frozen=True)
class Inventory:
    """The channel inventory a board reports in its handshake."""

    board: str
    protocol_version: int
    rate_hz: float
    mode: str  # "lockstep" or "realtime"
    analog_in: tuple[AnalogInSpec, ...]
    analog_out: tuple[AnalogOutSpec, ...]
    encoders: tuple[EncoderSpec, ...]
    watchdog_s: float
    extra: Mapping[str, object] = field(default_factory=dict)

    def analog_in_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.analog_in)

    def analog_out_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.analog_out)

    def safe_outputs(self) -> dict[str, float]:
        return {c.name: c.safe_v for c in self.analog_out}

    def to_dict(self) -> dict:
        return {
            "board": self.board,
            "protocol_version": self.protocol_version,
            "rate_hz": self.rate_hz,
            "mode": self.mode,
            "analog_in": [
                {"name": c.name, "range_v": list(c.range_v), "bits": c.bits} for c in self.analog_in
            ],
            "analog_out": [
                {"name": c.name, "range_v": list(c.range_v), "bits": c.bits, "safe_v": c.safe_v}
                for c in self.analog_out
            ],
            "encoders": [
                {"name": e.name, "counts_per_rev": e.counts_per_rev, "timer_hz": e.timer_hz}
                for e in self.encoders
            ],
            "watchdog_s": self.watchdog_s,
            "extra": dict(self.extra),
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> "Inventory":
        return cls(
            board=str(d["board"]),
            protocol_version=int(d["protocol_version"]),
            rate_hz=float(d["rate_hz"]),
            mode=str(d["mode"]),
            analog_in=tuple(
                AnalogInSpec(str(c["name"]), (float(c["range_v"][0]), float(c["range_v"][1])), int(c["bits"]))
                for c in d["analog_in"]
            ),
            analog_out=tuple(
                AnalogOutSpec(
                    str(c["name"]),
                    (float(c["range_v"][0]), float(c["range_v"][1])),
                    int(c["bits"]),
                    float(c["safe_v"]),
                )
                for c in d["analog_out"]
            ),
            encoders=tuple(
                EncoderSpec(str(e["name"]), int(e["counts_per_rev"]), float(e["timer_hz"]))
                for e in d["encoders"]
            ),
            watchdog_s=float(d["watchdog_s"]),
            extra=dict(d.get("extra", {})),
        )


@dataclass(frozen=True)
class EncoderSample:
    """One encoder reading as the board latches it at a sample instant.

    counts:      accumulated quadrature count (signed integer).
    since_edge_s: time from the last count edge to the sample instant (s), measured by the board's
                  edge timer; ``inf`` if no edge has been seen yet.
    interval_s:  duration between the last two count edges (s); ``inf`` if fewer than two edges.
    direction:   +1 or -1, the direction of the last edge; 0 if none yet.
    """

    counts: int
    since_edge_s: float = math.inf
    interval_s: float = math.inf
    direction: int = 0


@dataclass(frozen=True)
class InputSample:
    """Everything a board reports at one sample instant.

    tick:         board sample number (lockstep: equals the loop's tick).
    board_time_s: the board's sample timestamp (s) on its own clock.
    analog:       analog input volts by channel name.
    encoders:     encoder readings by channel name.
    truth:        emulator only, when asked for: the plant's true state (SI), for diagnostics and
                  for measuring estimation errors. A real board reports ``None``.
    sampled_ns:   real time: the instant the board took the sample on the *host's* monotonic clock
                  (ns), when the driver knows it (an emulator on the same machine, or a board whose
                  clock the driver maps onto the host's); None otherwise. Lateness is measured
                  from it.
    sent_ns:      real time: when the board sent the sample, on the host's monotonic clock, when
                  the driver knows it (rigsim on the same machine stamps each pushed sample);
                  ``sent_ns − sampled_ns`` is the board's own lateness, the rest of the tick's
                  the transport's and the host's. None otherwise (a hardware board sends on its
                  instant).
    """

    tick: int
    board_time_s: float
    analog: Mapping[str, float]
    encoders: Mapping[str, EncoderSample]
    truth: Mapping[str, float] | None = None
    sampled_ns: int | None = None
    sent_ns: int | None = None
