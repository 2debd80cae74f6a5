"""The virtual I/O board: channels around the plant.

At its boundary the board has channels, not physics, exactly like the HIL board of the thesis rig:

- **analog inputs**: pressure-transducer volts (calibration from the rig file), white noise from a
  seeded generator, clipping to the input range and ADC quantisation;
- **analog outputs**: valve command volts, clipped to the output range and quantised by the DAC;
  the valve sees ``u = volts − neutral_v`` (thesis ±5 V convention; the MPYE's 5 V is neutral).
  A value that is not a finite number is no voltage at all: that channel goes to its safe
  (neutral) value and the write is reported (:class:`NonFiniteOutput`), never turned into a rail;
- **the encoder**: counts plus, per sample, the time since the last count edge, the last count
  interval and the direction (:mod:`rigsim.encoder_edges`), timed at the plant's sub-step resolution;
- **a watchdog**: when the host has not written for ``watchdog_s`` of board time, the outputs
  go to their safe (neutral) values and stay there until the host writes again.

The board's clock is its sample counter: sample k is taken at ``t_k = k / rate_hz``. Outputs set
before :meth:`VirtualBoard.step` hold over [t_k, t_k+1) (zero-order hold, like a DAC); the step
ends with the inputs sampled at t_k+1.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from hil.wire.channels import InputSample, Inventory
from hil.wire.rigsim_protocol import PROTOCOL_VERSION
from hil.models.params import plant_params
from hil.config.rig import Rig
from rigsim.encoder_edges import EncoderModel
from rigsim.true_plant import Plant

__all__ = ["VirtualBoard", "quantise", "UnknownChannel", "NonFiniteOutput", "build_plant"]


class UnknownChannel(KeyError):
    """An output channel name the board does not have."""


class NonFiniteOutput(ValueError):
    """Outputs were given values that are not finite numbers; those channels are now at their
    safe values. ``channels`` maps each name to the value refused."""

    def __init__(self, channels: Mapping[str, float], safe: Mapping[str, float]):
        self.channels = dict(channels)
        what = ", ".join(f"{n} = {v!r}" for n, v in self.channels.items())
        to = ", ".join(f"{n} {safe[n]:g} V" for n in self.channels)
        super().__init__(f"output {what} is not a voltage: put at the safe value ({to})")


def quantise(volts: float, lo: float, hi: float, bits: int) -> float:
    """Clip ``volts`` to [lo, hi] and round it to the nearest of the 2**bits converter levels.

    For the ADC model a NaN reads as the low rail; output volts that are not finite never get
    here (:meth:`VirtualBoard.set_outputs` puts their channel at its safe value)."""
    if not volts >= lo:  # also catches NaN
        volts = lo
    elif volts > hi:
        volts = hi
    levels = (1 << bits) - 1
    code = round((volts - lo) / (hi - lo) * levels)
    return lo + code * (hi - lo) / levels


def build_plant(rig: Rig) -> Plant:
    """The true plant of a rig file: its actuator, circuit, load and ``plant:`` overrides."""
    params = plant_params(rig.actuator, rig.valves, rig.load_mass, rig.true_plant(), prefix="plant")
    return Plant(params, p0=rig.p0)


class VirtualBoard:
    """The I/O board of one rig, with the plant behind it.

    ``seed`` seeds the noise generator (numpy PCG64): the same seed gives the same bits.
    """

    def __init__(self, rig: Rig, *, seed: int = 0, mode: str = "lockstep", plant: Plant | None = None):
        self.rig = rig
        self.mode = mode
        self.seed = int(seed)
        self.plant = plant if plant is not None else build_plant(rig)
        board = rig.board
        self.rate_hz = float(board.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self._inputs = list(board.analog_in)
        self._outputs = list(rig.outputs())
        self._out_index = {c.name: i for i, c in enumerate(self._outputs)}
        self._neutral = np.array([c.neutral_v for c in self._outputs], dtype=float)
        self._signal_index = {"p1": 0, "p2": 1}
        self.encoder = EncoderModel(board.encoder.counts_per_rev, board.encoder.timer_hz)
        self.watchdog_s = float(board.watchdog_s)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        sensors = self.plant.params.sensors
        n_sub, h = self.plant.substeps_for(self.dt)
        #: encoder latency in plant substeps; transducer latency in sample periods (fractional)
        self._enc_lag = int(round(sensors.encoder_delay / h))
        self._p_lag = sensors.pressure_delay / self.dt
        self.reset()

    # -- lifecycle -------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Back to sample 0: plant at rest at x = 0 with both chambers at p0, outputs safe."""
        if seed is not None:
            self.seed = int(seed)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self.plant.reset(p0=self.rig.p0, x0=0.0)
        self.encoder.reset(self.plant.coordinate())
        self._coord_lag = np.full(self._enc_lag, self.plant.coordinate())  # the encoder's view, late
        self._p_history: list[tuple[float, float]] = []
        self.tick = 0
        self.out_volts = self._neutral.copy()
        self.last_write_tick = 0
        self.watchdog_trips = 0
        self.watchdog_tripped = False
        self.writes = 0
        self.nonfinite_writes = 0  # writes that named a non-finite value (those channels went safe)
        self.latest = self._take_sample()

    def warm_up(self) -> None:
        """Run the plant's compiled kernels once (JIT compile or cache load), then reset, so that
        the first real sample period is not delayed by seconds of compilation."""
        self.step()
        self.reset()

    @property
    def t(self) -> float:
        return self.tick * self.dt

    def inventory(self) -> Inventory:
        return self.rig.inventory(self.mode, PROTOCOL_VERSION, extra={
            "rig": self.rig.name, "actuator": self.rig.actuator, "valves": self.rig.valves,
            "load_mass": self.rig.load_mass, "seed": self.seed})

    # -- outputs ---------------------------------------------------------------------------
    def set_outputs(self, outputs: Mapping[str, float]) -> None:
        """Set analog outputs (V) by name; others keep their value. Clears a tripped watchdog.

        An unknown name raises :class:`UnknownChannel` and nothing is applied. A value that is
        not a finite number puts its channel at the safe value (the others are applied) and
        raises :class:`NonFiniteOutput` afterwards."""
        for name in outputs:
            if name not in self._out_index:
                raise UnknownChannel(name)
        refused = {}
        for name, volts in outputs.items():
            i = self._out_index[name]
            c = self._outputs[i]
            volts = float(volts)
            if math.isfinite(volts):
                self.out_volts[i] = quantise(volts, c.range_v[0], c.range_v[1], c.bits)
            else:
                self.out_volts[i] = self._neutral[i]
                refused[name] = volts
        self.last_write_tick = self.tick
        self.watchdog_tripped = False
        self.writes += 1
        if refused:
            self.nonfinite_writes += 1
            raise NonFiniteOutput(refused, {n: float(self._neutral[self._out_index[n]]) for n in refused})

    def safe(self) -> None:
        """Every output to its neutral (safe) value."""
        self.out_volts[:] = self._neutral

    def outputs(self) -> dict[str, float]:
        return {c.name: float(self.out_volts[i]) for i, c in enumerate(self._outputs)}

    def check_watchdog(self) -> bool:
        """Trip the watchdog if the host has been silent for ``watchdog_s``; True when it trips now."""
        if not self.watchdog_tripped and (self.tick - self.last_write_tick) * self.dt >= self.watchdog_s:
            self.safe()
            self.watchdog_tripped = True
            self.watchdog_trips += 1
            return True
        return False

    # -- time ------------------------------------------------------------------------------
    def step(self) -> None:
        """Advance one sample period with the current outputs held (zero-order hold)."""
        u = self.out_volts - self._neutral
        t0 = self.plant.t
        coords = self.plant.advance(u, self.dt)
        if self._enc_lag:  # sensors.encoder_delay: the encoder sees the angle of enc_lag substeps ago
            stream = np.concatenate([self._coord_lag, coords])
            coords, self._coord_lag = stream[:len(coords)], stream[len(coords):]
        self.encoder.feed(t0, self.dt / len(coords), coords)
        self.tick += 1
        self.latest = self._take_sample()

    # -- inputs ----------------------------------------------------------------------------
    def _delayed_pressures(self, state: Mapping[str, float]) -> dict[str, float]:
        """p1, p2 as the transducers report them: the true values ``sensors.pressure_delay`` ago,
        linearly interpolated between sample instants (the first sample's before the run)."""
        hist = self._p_history
        hist.append((state["p1"], state["p2"]))
        keep = int(self._p_lag) + 2
        if len(hist) > keep:
            del hist[0]
        m = int(self._p_lag)
        frac = self._p_lag - m
        newer = hist[max(len(hist) - 1 - m, 0)]
        older = hist[max(len(hist) - 2 - m, 0)]
        return {"p1": (1.0 - frac) * newer[0] + frac * older[0], "p2": (1.0 - frac) * newer[1] + frac * older[1]}

    def _take_sample(self) -> InputSample:
        """Sample the inputs at the current instant t_k (noise drawn from the board's generator).

        Called once per sample period; ``latest`` holds the result, so reading it twice gives the
        same values, as on a hardware-timed board."""
        state = self.plant.truth()
        noise = self._rng.standard_normal(len(self._inputs))
        seen = {**state, **self._delayed_pressures(state)} if self._p_lag > 0.0 else state
        analog = {}
        for i, c in enumerate(self._inputs):
            v = c.pa_to_volts(seen[c.signal]) + c.noise_v * noise[i]
            analog[c.name] = quantise(v, c.range_v[0], c.range_v[1], c.bits)
        enc = self.encoder.sample(self.t)
        return InputSample(
            tick=self.tick,
            board_time_s=self.t,
            analog=analog,
            encoders={self.rig.board.encoder.name: enc},
            truth=dict(state),
        )
