"""The rig file: what a physical rig (or its emulation) is made of.

One YAML file per rig (``configs/rigs/cylinder.yaml``, ``configs/rigs/muscles.yaml``) holds

- ``actuator``, the default valve circuit ``valves``, the external mass ``load_mass`` (kg),
  the initial chamber pressure ``p0`` (Pa, absolute);
- ``plant``: overrides of the physical parameters of :mod:`hil.models.params` (SI units);
- ``board``: the I/O board: sample rate, analog inputs with their transducer calibration and
  noise, analog outputs of each valve circuit (range, DAC bits, neutral/safe volts), the encoder,
  the watchdog;
- ``limits``: the safety limits the runtime enforces (position, pressure, command).

The runtime reads the calibration and limits; rigsim reads everything. Both use this module, so
the two sides can never disagree about a channel.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Literal, Mapping

from pydantic import Field, model_validator

from hil.config.validation import Strict, load_yaml, validate
from hil.errors import ConfigError
from hil.wire.channels import AnalogInSpec, AnalogOutSpec, EncoderSpec, Inventory

__all__ = [
    "Actuator",
    "Circuit",
    "ACTUATORS",
    "CIRCUITS",
    "VALVE_COUNT",
    "AnalogIn",
    "AnalogOut",
    "ValveCircuit",
    "Encoder",
    "Board",
    "Limits",
    "Rig",
    "RIG_OVERRIDE_KEYS",
    "MIN_RATE_HZ",
    "MAX_RATE_HZ",
    "MAX_LOAD_KG",
    "merge_plant",
    "load_rig",
    "default_rig_path",
    "RIGS_DIR",
]

Actuator = Literal["cylinder", "muscles"]
Circuit = Literal["5/3", "3/2", "2/2"]
ACTUATORS = ("cylinder", "muscles")
CIRCUITS = ("5/3", "3/2", "2/2")
#: number of valves (and valve command channels) of each circuit
VALVE_COUNT = {"5/3": 1, "3/2": 2, "2/2": 4}

RIGS_DIR = Path(__file__).resolve().parents[2] / "configs" / "rigs"

#: sample rates a board (and the loop, which runs at the board's rate) may have (Hz): a Python loop
#: cannot keep a shorter period than 50 µs, and the plant integrates in 0.1 ms substeps
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 20_000.0
#: heaviest external mass (kg): beyond it the numbers are a typo, not a load this beam could carry
MAX_LOAD_KG = 1000.0

#: top-level rig-file keys an experiment (and a rigsim ``configure`` request) may override
RIG_OVERRIDE_KEYS = ("valves", "load_mass", "p0", "plant")


def merge_plant(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``override`` merged into ``base`` key by key, nested maps merged the same way.

    The one merge rule for ``plant:`` parameter maps, used wherever two of them meet: the rig
    file and an experiment's ``rig.plant`` (the truth, on both sides of the emulator's socket),
    and the rig's plant and ``controller.model.plant`` (the controller's nominal model).
    """
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_plant(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


class AnalogIn(Strict):
    """A pressure-transducer input: ``volts = offset_v + gain_v_per_pa·(P − zero_pa)``.

    ``signal`` names the plant quantity behind the channel (``p1``/``p2``: chamber or muscle
    1/2 absolute pressure). ``noise_v`` is the RMS of white noise added before the ADC.
    """

    name: str
    signal: Literal["p1", "p2"]
    range_v: tuple[float, float] = (0.0, 10.0)
    bits: int = Field(16, ge=1, le=32)
    gain_v_per_pa: float = Field(1.0e-5, gt=0, description="V/Pa (ASHCROFT T2: 0-1 MPa gauge -> 0-10 V)")
    offset_v: float = Field(0.0, description="V at zero_pa")
    zero_pa: float = Field(1.0e5, gt=0, description="absolute pressure that reads offset_v (Pa)")
    noise_v: float = Field(0.002, ge=0, description="RMS noise (V)")

    def volts_to_pa(self, volts: float) -> float:
        """Absolute pressure (Pa) from transducer volts, by this channel's calibration."""
        return self.zero_pa + (volts - self.offset_v) / self.gain_v_per_pa

    def pa_to_volts(self, pa: float) -> float:
        """Ideal transducer output (V) for an absolute pressure (Pa), before noise and ADC."""
        return self.offset_v + self.gain_v_per_pa * (pa - self.zero_pa)


class AnalogOut(Strict):
    """A valve command output. The thesis command u (V, ±5 V convention) maps to
    ``volts = neutral_v + u``; ``neutral_v`` is also the safe state (valve closed / centred)."""

    name: str
    range_v: tuple[float, float] = (0.0, 10.0)
    bits: int = Field(16, ge=1, le=32)
    neutral_v: float = 5.0

    @model_validator(mode="after")
    def _neutral_in_range(self) -> "AnalogOut":
        lo, hi = self.range_v
        if not lo < hi:
            raise ValueError(f"range_v must be (low, high) with low < high, got {self.range_v}")
        if not lo <= self.neutral_v <= hi:
            raise ValueError(f"neutral_v {self.neutral_v} is outside range_v {self.range_v}")
        return self


class ValveCircuit(Strict):
    """The output channels of one valve circuit, one per valve, in valve order."""

    outputs: list[AnalogOut]


class Encoder(Strict):
    """The position encoder: counts per revolution of the measured shaft and its edge timer.

    The measured coordinate is the beam angle (rad) for the cylinder (x_p = r_b·angle) and the
    shaft angle θ (rad) for the muscles.
    """

    name: str = "encoder"
    counts_per_rev: int = Field(1200, gt=0)
    timer_hz: float = Field(1.0e6, gt=0, description="edge timer clock (Hz); times are quantised to it")


def _default_inputs() -> list[AnalogIn]:
    return [
        AnalogIn(name="chamber1/pressure_v", signal="p1"),
        AnalogIn(name="chamber2/pressure_v", signal="p2"),
    ]


def _default_circuits() -> dict[str, ValveCircuit]:
    return {
        "5/3": ValveCircuit(outputs=[AnalogOut(name="valve1/command_v", neutral_v=5.0)]),
        "3/2": ValveCircuit(outputs=[AnalogOut(name=f"valve{i}/command_v", neutral_v=5.0) for i in (1, 2)]),
        "2/2": ValveCircuit(
            outputs=[AnalogOut(name=f"valve{i}/command_v", neutral_v=0.0) for i in (1, 2, 3, 4)]
        ),
    }


class Board(Strict):
    """The I/O board: sample rate, channels and watchdog."""

    name: str = "rigsim-virtual-board"
    rate_hz: float = Field(1000.0, ge=MIN_RATE_HZ, le=MAX_RATE_HZ, description="sample rate (Hz)")
    watchdog_s: float = Field(0.1, gt=0, le=3600, description="outputs go safe after this long without a write (s)")
    analog_in: list[AnalogIn] = Field(default_factory=_default_inputs)
    circuits: dict[Circuit, ValveCircuit] = Field(default_factory=_default_circuits)
    encoder: Encoder = Field(default_factory=Encoder)

    @model_validator(mode="after")
    def _check_circuits(self) -> "Board":
        for circuit, spec in self.circuits.items():
            if len(spec.outputs) != VALVE_COUNT[circuit]:
                raise ValueError(
                    f"circuit {circuit} needs {VALVE_COUNT[circuit]} outputs, got {len(spec.outputs)}"
                )
        signals = sorted(c.signal for c in self.analog_in)
        if signals != ["p1", "p2"]:
            raise ValueError(f"analog_in must carry p1 and p2 once each, got {signals}")
        return self


class Limits(Strict):
    """Safety limits enforced by the runtime every tick (SI: m or rad, Pa, V)."""

    position: tuple[float, float] | None = Field(
        None, description="allowed measured position (m or rad); default: 97 % of the hard stops"
    )
    pressure_max_pa: float = Field(0.8e6, gt=0)
    pressure_min_pa: float = Field(0.0, ge=0)
    command_v: float = Field(5.0, gt=0, description="valve command saturation |u| (V, ±5 V convention)")


class Rig(Strict):
    """A whole rig file."""

    name: str = "rig"
    actuator: Actuator
    valves: Circuit = "5/3"
    load_mass: float = Field(..., ge=0, le=MAX_LOAD_KG, description="external mass on the beam (kg)")
    p0: float = Field(0.35e6, gt=0, description="initial pressure of both chambers (Pa, absolute)")
    plant: dict[str, Any] = Field(default_factory=dict, description="overrides of hil.models parameters")
    identified: dict[str, Any] = Field(
        default_factory=dict, description="parameters identified on this rig (hil calibrate): the emulator's plant "
        "takes them, under plant:; the controllers' nominal model does not")
    board: Board = Field(default_factory=Board)
    limits: Limits = Field(default_factory=Limits)

    def true_plant(self) -> dict[str, Any]:
        """The emulated plant's overrides: ``identified`` with ``plant`` merged over it (the
        controllers' nominal model starts from ``plant`` alone: identification is what the
        rig is, not what its controllers were designed for)."""
        return merge_plant(self.identified, self.plant)

    def outputs(self, circuit: str | None = None) -> list[AnalogOut]:
        """The analog output channels of the given (default: this rig's) valve circuit."""
        return self.board.circuits[circuit or self.valves].outputs

    def input_for(self, signal: str) -> AnalogIn:
        for c in self.board.analog_in:
            if c.signal == signal:
                return c
        raise KeyError(signal)

    def encoder_rad_per_count(self) -> float:
        return 2.0 * math.pi / self.board.encoder.counts_per_rev

    def with_overrides(self, overrides: Mapping[str, Any], *, source: str = "") -> "Rig":
        """This rig with top-level keys of :data:`RIG_OVERRIDE_KEYS` replaced and ``plant``
        merged by :func:`merge_plant`; ``None`` values are left out. Validated again."""
        bad = sorted(set(overrides) - set(RIG_OVERRIDE_KEYS))
        if bad:
            raise ConfigError(f"cannot override rig key(s) {bad}; allowed: {', '.join(RIG_OVERRIDE_KEYS)}",
                              source=source)
        data = self.model_dump()
        for key, value in overrides.items():
            if value is None:
                continue
            if key == "plant" and not isinstance(value, Mapping):
                raise ConfigError(f"must be a mapping of parameter groups, got {type(value).__name__}", path="plant",
                                  source=source)
            data[key] = merge_plant(data["plant"], value) if key == "plant" else value
        return validate(Rig, data, source=source or f"rig {self.name} with overrides")

    def inventory(self, mode: str, protocol_version: int, extra: Mapping[str, object] | None = None) -> Inventory:
        """The channel inventory a board built to this rig file reports in its handshake."""
        b = self.board
        return Inventory(
            board=b.name,
            protocol_version=protocol_version,
            rate_hz=float(b.rate_hz),
            mode=mode,
            analog_in=tuple(AnalogInSpec(c.name, tuple(c.range_v), c.bits) for c in b.analog_in),
            analog_out=tuple(AnalogOutSpec(c.name, tuple(c.range_v), c.bits, c.neutral_v) for c in self.outputs()),
            encoders=(EncoderSpec(b.encoder.name, b.encoder.counts_per_rev, b.encoder.timer_hz),),
            watchdog_s=float(b.watchdog_s),
            extra=dict(extra or {}),
        )


def default_rig_path(actuator: str) -> Path:
    """The shipped rig file of an actuator: ``configs/rigs/<actuator>.yaml`` of the source tree
    (editable install), else of the current directory."""
    shipped = RIGS_DIR / f"{actuator}.yaml"
    if shipped.exists():
        return shipped
    return Path("configs") / "rigs" / f"{actuator}.yaml"


def load_rig(path: str | Path | None = None, *, actuator: str | None = None,
             overrides: Mapping[str, Any] | None = None) -> Rig:
    """Load and validate a rig file (default: the shipped file of ``actuator``), then apply
    ``overrides`` by :meth:`Rig.with_overrides` (e.g. ``{"valves": "3/2", "load_mass": 16.0}``)."""
    if path is None:
        if actuator is None:
            raise ValueError("load_rig needs a path or an actuator")
        path = default_rig_path(actuator)
    rig = validate(Rig, load_yaml(path), source=str(path))
    if overrides and any(v is not None for v in overrides.values()):
        rig = rig.with_overrides(overrides, source=f"{path} with overrides")
    return rig
