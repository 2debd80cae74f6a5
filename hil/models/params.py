"""Plant parameters: every value of spec/plant.md Table 4.1 (corrected) as a documented default.

Build them with :func:`plant_params`::

    prm = plant_params("cylinder", "5/3", load_mass=9.0,
                       overrides={"cylinder": {"M_p": 6.5}, "gas": {"P_s": 5.5e5}})
    prm.cylinder.M_p        # 6.5, read by name from Python
    prm.vec                 # the same values as a flat float64 array, for the kernels

Overrides are a nested mapping ``{group: {name: value}}`` (a rig file's ``plant:`` section, or a
controller's ``controller.model`` section). The groups, all in SI units:

===========  =========================================================================
``gas``      supply and air: ``P_s P_atm R T gamma P_cr n_poly ripple_amp ripple_freq line_resistance``
``valve``    the selected valve circuit: ``w k_v C_d tau u_max deadband leak_area dead_time
             open_delay close_delay min_on_time`` (defaults are that circuit's column of the valve table)
``cylinder`` ``M_p A_1 A_2 V_01 V_02 L phi_p`` (cylinder plants only)
``muscles``  ``I_0 L_0 b n r_s phi_s theta_max torque_arms tension_only`` (muscle plants only)
``beam``     the beam carrying the external mass: ``r_a r_b g load_mass_basis``
``friction`` ``model sigma_0 sigma_1 sigma_2 v_s F_s F_c v_eps stop_release`` (defaults per actuator)
``sensors``  ``pressure_delay encoder_delay``: latency of the transducers and of the encoder (s)
===========  =========================================================================

A bad key or value raises :class:`hil.errors.ConfigError` naming the key path
(``plant.cylinder.M_pp: unknown parameter; allowed: ...``, ``plant.gas.T: must be > 0, got -3``).
The full table with units, defaults and bounds is :func:`parameter_table`.

Kernels receive ``prm = params.vec`` and read it through the ``I_*`` index constants of this
module (``prm[I_P_S]``); numba folds those into constants. Derived quantities the kernels need
(total mass or inertia, stop position, orifice constant, ...) are precomputed into the vector.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Callable, Mapping

import numpy as np

from hil.errors import ConfigError

__all__ = [
    "GasParams",
    "ValveParams",
    "CylinderParams",
    "MuscleParams",
    "BeamParams",
    "FrictionParams",
    "SensorParams",
    "PlantParams",
    "plant_params",
    "parameter_table",
    "GROUPS",
    "ACTUATOR_CODES",
    "CIRCUIT_CODES",
    "FRICTION_CODES",
    "FR_NONE",
    "FR_LUGRE",
    "FR_KARNOPP",
    "FR_USER",
    "N_PARAMS",
]


def _p(default: Any, unit: str, doc: str, **bounds: Any) -> Any:
    """A parameter field: default, unit, one-line doc and bounds (gt, ge, lt, le), or for a text
    field its allowed values (``choices``); a field whose default is a bool takes true/false."""
    return field(default=default, metadata={"unit": unit, "doc": doc, **bounds})


@dataclass(frozen=True)
class GasParams:
    """Compressed air and its supply (group ``gas``); pressures absolute."""

    P_s: float = _p(0.6e6, "Pa", "supply pressure (absolute)", gt=0.0)
    P_atm: float = _p(0.1e6, "Pa", "atmospheric (exhaust) pressure (absolute)", gt=0.0)
    R: float = _p(287.0, "J/(kg K)", "specific gas constant of air", gt=0.0)
    T: float = _p(300.0, "K", "air temperature (supply and chambers)", gt=0.0)
    gamma: float = _p(1.4, "-", "ratio of specific heats", gt=1.0)
    P_cr: float = _p(0.528, "-", "critical pressure ratio of the orifices", gt=0.0, lt=1.0)
    n_poly: float | None = _p(
        None, "-", "polytropic exponent of the chambers, 1 <= n <= gamma; null: gamma (adiabatic)", ge=1.0
    )
    ripple_amp: float = _p(0.0, "Pa", "supply ripple amplitude: P_s(t) = P_s + amp sin(2 pi f t)", ge=0.0)
    ripple_freq: float = _p(0.0, "Hz", "supply ripple frequency", ge=0.0)
    line_resistance: float = _p(
        0.0, "Pa s/kg", "supply line: the valves see P_s - line_resistance * (mass flow drawn from the supply); "
        "0: a stiff supply", ge=0.0)


@dataclass(frozen=True)
class ValveParams:
    """The valves of the selected circuit (group ``valve``); every valve of a circuit is alike."""

    w: float = _p(22.6e-3, "m^2/m", "orifice area gradient, A_v = w x_v", gt=0.0)
    k_v: float = _p(0.25e-3, "m/V", "spool gain (5/3: 0.25e-3; 3/2 and 2/2: 0.32e-3)", gt=0.0)
    C_d: float = _p(0.18, "-", "discharge coefficient (5/3: 0.18; 3/2 and 2/2: 0.2)", gt=0.0, le=1.0)
    tau: float = _p(0.0042, "s", "spool time constant (5/3: 0.0042; 3/2 and 2/2: 0.0189)", gt=0.0)
    u_max: float = _p(5.0, "V", "command range +-u_max; the spool saturates at |x_v| <= k_v u_max", gt=0.0)
    deadband: float = _p(0.0, "V", "spool overlap as a command dead band: no opening while |x_v| < k_v deadband", ge=0.0)
    leak_area: float = _p(0.0, "m^2", "leak area of each chamber to supply and to exhaust, always open", ge=0.0)
    dead_time: float = _p(0.0, "s", "transport delay of every command change before the spool moves", ge=0.0, le=0.1)
    open_delay: float = _p(0.0, "s", "extra delay of a change to an open command (switching valves: coil and armature)",
                           ge=0.0, le=0.1)
    close_delay: float = _p(0.0, "s", "extra delay of a change to a closed (0 V) command", ge=0.0, le=0.1)
    min_on_time: float = _p(0.0, "s", "an open command held for less than this never reaches the spool "
                                      "(<= dead_time + open_delay)", ge=0.0, le=0.1)


@dataclass(frozen=True)
class CylinderParams:
    """FESTO DNC-40-303-PPV on the beam (group ``cylinder``); x_p = 0 at mid-stroke."""

    M_p: float = _p(6.0, "kg", "mass of beam, piston and rod", gt=0.0)
    A_1: float = _p(12.6e-4, "m^2", "piston area, cap side (chamber 1)", gt=0.0)
    A_2: float = _p(10.6e-4, "m^2", "piston area, rod side (chamber 2)", gt=0.0)
    V_01: float = _p(2.52e-5, "m^3", "dead volume of chamber 1 and its tube", gt=0.0)
    V_02: float = _p(2.12e-5, "m^3", "dead volume of chamber 2 and its tube", gt=0.0)
    L: float = _p(0.303, "m", "stroke; hard stops at x_p = +-L/2", gt=0.0)
    phi_p: float = _p(0.2618, "rad", "beam inclination at mid-stroke", ge=-math.pi / 2, le=math.pi / 2)


@dataclass(frozen=True)
class MuscleParams:
    """2 x FESTO DMSP-40-238N on a pulley shaft (group ``muscles``); theta = 0 in the middle."""

    I_0: float = _p(1.3, "kg m^2", "inertia of shaft and beam", gt=0.0)
    L_0: float = _p(0.238, "m", "muscle length at theta = 0", gt=0.0)
    b: float = _p(0.387, "m", "thread length of the braid", gt=0.0)
    n: float = _p(2.0, "-", "number of thread turns", gt=0.0)
    r_s: float = _p(0.0762, "m", "shaft radius", gt=0.0)
    phi_s: float = _p(0.8727, "rad", "muscle inclination at theta = 0", gt=0.0, lt=math.pi / 2)
    theta_max: float = _p(0.2, "rad", "hard stops at theta = +-theta_max (both muscles must still pull)", gt=0.0)
    torque_arms: str = _p("thesis", "-", "torque arms: thesis (r_s cos(phi_s -+ theta), eq. 3.32) or energy "
                                         "(-dL_1/dtheta, dL_2/dtheta: the arms that conserve energy)",
                          choices=("thesis", "energy"))
    tension_only: bool = _p(True, "-", "a muscle pulls only: its contraction force is clamped at 0 (below P_atm)")


@dataclass(frozen=True)
class BeamParams:
    """The beam that carries the external mass (group ``beam``), and gravity."""

    r_a: float = _p(0.36, "m", "beam length from the mass to the actuator", ge=0.0)
    r_b: float = _p(0.41, "m", "beam length from the actuator to the encoder axis", gt=0.0)
    g: float = _p(9.81, "m/s^2", "gravitational acceleration", ge=0.0)
    load_mass_basis: str = _p("external", "-", "mass in the cylinder's load F_L: external (m_L, spec) or total "
                                               "(M_p + m_L, thesis eq. 3.47); the muscles use m_L",
                              choices=("external", "total"))


@dataclass(frozen=True)
class FrictionParams:
    """Friction (group ``friction``). For the muscles each value applies to each muscle.

    ``model`` is ``lugre`` (default), ``karnopp`` (cylinder only), ``none``, or a user model
    ``"package.module:callable"`` (see :mod:`hil.models.friction`).
    """

    model: str = _p("lugre", "-", "lugre | karnopp | none | package.module:callable")
    sigma_0: float = _p(3000.0, "N/m", "LuGre bristle stiffness (cylinder 3000, muscles 10000)", gt=0.0)
    sigma_1: float = _p(93.13, "N s/m", "LuGre bristle damping", ge=0.0)
    sigma_2: float = _p(40.0, "N s/m", "viscous friction (cylinder 40, muscles 15)", ge=0.0)
    v_s: float = _p(0.02, "m/s", "Stribeck velocity", gt=0.0)
    F_s: float = _p(38.5, "N", "static friction (cylinder 38.5, muscles 10)", gt=0.0)
    F_c: float = _p(32.9, "N", "Coulomb friction (cylinder 32.9, muscles 20)", gt=0.0)
    v_eps: float = _p(1.0e-3, "m/s", "Karnopp zero-velocity band", gt=0.0)
    stop_release: bool = _p(True, "-", "LuGre: the bristles relax (z = 0) when a hard stop arrests the motion; "
                                       "false: z stays frozen at the stop")


@dataclass(frozen=True)
class SensorParams:
    """Latency of the sensors (group ``sensors``), applied by the emulated board."""

    pressure_delay: float = _p(0.0, "s", "the transducers report the pressure of this long ago (interpolated)",
                               ge=0.0, le=0.1)
    encoder_delay: float = _p(0.0, "s", "the encoder sees the angle of this long ago (in substeps of the plant)",
                              ge=0.0, le=0.1)


GROUPS: dict[str, type] = {
    "gas": GasParams,
    "valve": ValveParams,
    "cylinder": CylinderParams,
    "muscles": MuscleParams,
    "beam": BeamParams,
    "friction": FrictionParams,
    "sensors": SensorParams,
}

#: defaults that differ from the dataclass defaults, by actuator or by valve circuit
_VARIANT_DEFAULTS: dict[tuple[str, str], dict[str, float]] = {
    ("valve", "5/3"): {"k_v": 0.25e-3, "C_d": 0.18, "tau": 0.0042},
    ("valve", "3/2"): {"k_v": 0.32e-3, "C_d": 0.2, "tau": 0.0189},
    ("valve", "2/2"): {"k_v": 0.32e-3, "C_d": 0.2, "tau": 0.0189},
    ("friction", "cylinder"): {"sigma_0": 3000.0, "sigma_1": 93.13, "sigma_2": 40.0, "F_s": 38.5, "F_c": 32.9},
    ("friction", "muscles"): {"sigma_0": 10000.0, "sigma_1": 93.13, "sigma_2": 15.0, "F_s": 10.0, "F_c": 20.0},
}

ACTUATOR_CODES = {"cylinder": 0, "muscles": 1}
CIRCUIT_CODES = {"5/3": 0, "3/2": 1, "2/2": 2}
_N_VALVES = {"5/3": 1, "3/2": 2, "2/2": 4}
FR_NONE, FR_LUGRE, FR_KARNOPP, FR_USER = 0, 1, 2, 3
FRICTION_CODES = {"none": FR_NONE, "lugre": FR_LUGRE, "karnopp": FR_KARNOPP}

# ---- layout of PlantParams.vec (the kernels' view) ---------------------------------------
# plant
I_ACTUATOR = 0  # 0 cylinder, 1 muscles
I_CIRCUIT = 1  # 0 5/3, 1 3/2, 2 2/2
I_N_VALVES = 2
I_M_L = 3  # external mass (kg)
I_MASS = 4  # M = M_p + m_L (kg), or I = I_0 + m_L (r_a + r_b)^2 (kg m^2)
I_STOP = 5  # hard stop: L/2 (m) or theta_max (rad)
I_COORD = 6  # encoder angle per unit of position: 1/r_b (rad/m) or 1
# gas
I_P_S = 7
I_P_ATM = 8
I_R = 9
I_T = 10
I_GAMMA = 11
I_P_CR = 12
I_N = 13  # polytropic exponent actually used (gamma unless n_poly is set)
I_NRT = 14  # n R T (J/kg)
I_PSI_K = 15  # sqrt(gamma/R (2/(gamma+1))^((gamma+1)/(gamma-1))) / sqrt(T)  (s/m)
I_RIPPLE_A = 16
I_RIPPLE_W = 17  # ripple angular frequency 2 pi f (rad/s)
# valve
I_W = 18
I_K_V = 19
I_C_D = 20
I_TAU = 21
I_U_MAX = 22
I_XV_MAX = 23  # k_v u_max (m)
I_X_DB = 24  # k_v deadband (m)
I_A_LEAK = 25
# cylinder
I_M_P = 26
I_A_1 = 27
I_A_2 = 28
I_A_R = 29  # A_1 - A_2
I_V_01 = 30
I_V_02 = 31
I_L = 32
I_PHI_P = 33
# beam
I_R_A = 34
I_R_B = 35
I_G = 36
I_LOAD_K = 37  # m_L g r_b/(r_a + r_b) (N), or m_L g (r_a + r_b) (N m)
# muscles
I_I_0 = 38
I_L_0 = 39
I_B = 40
I_N_T = 41
I_R_S = 42
I_PHI_S = 43
I_THETA_MAX = 44
I_FOURPIN2 = 45  # 4 pi n^2
# friction
I_FR_MODEL = 46
I_SIGMA_0 = 47
I_SIGMA_1 = 48
I_SIGMA_2 = 49
I_V_S = 50
I_F_S = 51
I_F_C = 52
I_V_EPS = 53
# reciprocals, to keep divisions out of the hot kernels
I_INV_1MPCR = 54  # 1/(1 − P_cr)
I_INV_MASS = 55  # 1/M or 1/I
I_INV_V_S = 56  # 1/v_s
# options beyond the thesis's model (docs/plant.md, "Options")
I_LINE_R = 57  # supply line resistance (Pa s/kg)
I_ARMS = 58  # muscle torque arms: 0 thesis, 1 energy-consistent
I_TENSION = 59  # 1: muscle contraction force clamped at >= 0
I_STOP_RELEASE = 60  # 1: LuGre bristle state set to 0 when a hard stop arrests the motion
N_PARAMS = 61

__all__ += [name for name in dir() if name.startswith("I_")]


def _fmt(value: Any) -> str:
    return repr(value)


def _check_number(value: Any, path: str, meta: Mapping[str, Any], allow_none: bool) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise ConfigError(f"must be a number, got {_fmt(value)}", path=path)
    try:
        x = float(value)  # a numeric string such as '6e5' (YAML 1.1 reads that as text) is accepted
    except ValueError:
        raise ConfigError(f"must be a number, got {_fmt(value)}", path=path) from None
    if not math.isfinite(x):
        raise ConfigError(f"must be finite, got {_fmt(value)}", path=path)
    for key, op, ok in (
        ("gt", ">", lambda a, b: a > b),
        ("ge", ">=", lambda a, b: a >= b),
        ("lt", "<", lambda a, b: a < b),
        ("le", "<=", lambda a, b: a <= b),
    ):
        bound = meta.get(key)
        if bound is not None and not ok(x, bound):
            raise ConfigError(f"must be {op} {bound:g}, got {_fmt(value)}", path=path)
    return x


def _group_defaults(group: str, actuator: str, valves: str) -> dict[str, Any]:
    base = {f.name: f.default for f in fields(GROUPS[group])}
    base.update(_VARIANT_DEFAULTS.get((group, actuator), {}))
    base.update(_VARIANT_DEFAULTS.get((group, valves), {}))
    return base


def _build_group(group: str, actuator: str, valves: str, given: Any, prefix: str):
    cls = GROUPS[group]
    path = f"{prefix}.{group}"
    values = _group_defaults(group, actuator, valves)
    if given is None:
        given = {}
    if not isinstance(given, Mapping):
        raise ConfigError(f"must be a mapping of parameters, got {_fmt(given)}", path=path)
    by_name = {f.name: f for f in fields(cls)}
    for key, value in given.items():
        if key not in by_name:
            raise ConfigError(f"unknown parameter; allowed: {', '.join(sorted(by_name))}", path=f"{path}.{key}")
        f = by_name[key]
        if f.name == "model":
            if not isinstance(value, str) or not value.strip():
                raise ConfigError(f"must be a string, got {_fmt(value)}", path=f"{path}.{key}")
            values[key] = value.strip()
        elif "choices" in f.metadata:
            if value not in f.metadata["choices"]:
                raise ConfigError(f"must be one of {', '.join(f.metadata['choices'])}, got {_fmt(value)}",
                                  path=f"{path}.{key}")
            values[key] = value
        elif isinstance(f.default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"must be true or false, got {_fmt(value)}", path=f"{path}.{key}")
            values[key] = value
        else:
            values[key] = _check_number(value, f"{path}.{key}", f.metadata, allow_none=f.default is None)
    return cls(**values)


def _load_user_friction(spec: str, path: str) -> Callable:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ConfigError(
            f"unknown friction model {spec!r}; allowed: lugre, karnopp, none, or 'package.module:callable'", path=path
        )
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # any import failure is the config's fault
        raise ConfigError(f"cannot import {module_name!r}: {exc}", path=path) from None
    fn = module
    for part in attr.split("."):
        fn = getattr(fn, part, None)
        if fn is None:
            raise ConfigError(f"module {module_name!r} has no attribute {attr!r}", path=path)
    if not callable(fn):
        raise ConfigError(f"{spec!r} is not callable", path=path)
    try:  # one trial call: a wrong signature is the config's fault, found here and not mid-run
        out = fn(0.01, 0.0, 0.0)
        force, dz = float(out[0]), float(out[1])
    except Exception as exc:
        raise ConfigError(f"user friction {spec!r} must return (force, dz_dt): {type(exc).__name__}: {exc}",
                          path=path) from None
    if not (math.isfinite(force) and math.isfinite(dz)):
        raise ConfigError(f"user friction {spec!r} returned ({force!r}, {dz!r}) at v = 0.01 m/s: "
                          f"not two finite numbers", path=path)
    return fn


@dataclass(frozen=True, eq=False)
class PlantParams:
    """All parameters of one plant: actuator, circuit, external mass and the groups.

    Build with :func:`plant_params`. ``vec`` is the float64 vector the kernels take (treat it as
    read-only: it is kept writable only because numba compiles slower code for read-only arrays;
    to change a value, build new params with :meth:`with_overrides`). ``friction_fn`` is the user
    friction callable when ``friction.model`` names one.
    """

    actuator: str
    valves: str
    load_mass: float
    gas: GasParams
    valve: ValveParams
    cylinder: CylinderParams
    muscles: MuscleParams
    beam: BeamParams
    friction: FrictionParams
    sensors: SensorParams = field(default_factory=SensorParams)
    prefix: str = "plant"
    friction_fn: Callable | None = None
    vec: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]

    @property
    def n_valves(self) -> int:
        """Valves (and command channels) of the circuit: 1, 2 or 4."""
        return _N_VALVES[self.valves]

    @property
    def inertia(self) -> float:
        """Moving mass M = M_p + m_L (kg, cylinder) or inertia I = I_0 + m_L (r_a + r_b)^2 (kg m^2)."""
        return float(self.vec[I_MASS])

    @property
    def stop(self) -> float:
        """Hard-stop position: L/2 (m, cylinder) or theta_max (rad, muscles); stops at +-stop."""
        return float(self.vec[I_STOP])

    @property
    def coordinate_scale(self) -> float:
        """Encoder angle (rad) per unit of position: 1/r_b for the cylinder, 1 for the muscles."""
        return float(self.vec[I_COORD])

    @property
    def n_poly(self) -> float:
        """The chamber exponent in use: gas.n_poly, or gamma when that is null."""
        return float(self.vec[I_N])

    def groups(self) -> dict[str, Any]:
        """The parameter groups that apply to this actuator, by name."""
        out = {"gas": self.gas, "valve": self.valve, "beam": self.beam, "friction": self.friction,
               "sensors": self.sensors}
        out[self.actuator] = self.cylinder if self.actuator == "cylinder" else self.muscles
        return out

    def as_dict(self) -> dict[str, Any]:
        """The resolved parameters as plain data (what a run directory records)."""
        d: dict[str, Any] = {"actuator": self.actuator, "valves": self.valves, "load_mass": self.load_mass}
        for name, group in self.groups().items():
            d[name] = asdict(group)
        return d

    def with_overrides(self, overrides: Mapping[str, Any] | None = None, *, load_mass: float | None = None,
                       prefix: str | None = None) -> "PlantParams":
        """A new PlantParams: this one's values with more ``overrides`` (same group form) applied."""
        merged: dict[str, dict] = {k: dict(v) for k, v in self.as_dict().items() if isinstance(v, dict)}
        for group, values in (overrides or {}).items():
            if isinstance(values, Mapping) and group in merged:
                merged[group].update(values)
            else:
                merged[group] = values  # let plant_params report it
        return plant_params(self.actuator, self.valves, self.load_mass if load_mass is None else load_mass,
                            merged, prefix=prefix or self.prefix)


def _pack(p: PlantParams) -> np.ndarray:
    g, v, c, m, b, f = p.gas, p.valve, p.cylinder, p.muscles, p.beam, p.friction
    cyl = p.actuator == "cylinder"
    n = g.gamma if g.n_poly is None else g.n_poly
    k = np.zeros(N_PARAMS)
    k[I_ACTUATOR] = ACTUATOR_CODES[p.actuator]
    k[I_CIRCUIT] = CIRCUIT_CODES[p.valves]
    k[I_N_VALVES] = _N_VALVES[p.valves]
    k[I_M_L] = p.load_mass
    k[I_MASS] = c.M_p + p.load_mass if cyl else m.I_0 + p.load_mass * (b.r_a + b.r_b) ** 2
    k[I_STOP] = c.L / 2.0 if cyl else m.theta_max
    k[I_COORD] = 1.0 / b.r_b if cyl else 1.0
    k[I_P_S], k[I_P_ATM], k[I_R], k[I_T], k[I_GAMMA], k[I_P_CR] = g.P_s, g.P_atm, g.R, g.T, g.gamma, g.P_cr
    k[I_N] = n
    k[I_NRT] = n * g.R * g.T
    gm = g.gamma
    k[I_PSI_K] = math.sqrt(gm / g.R * (2.0 / (gm + 1.0)) ** ((gm + 1.0) / (gm - 1.0))) / math.sqrt(g.T)
    k[I_RIPPLE_A] = g.ripple_amp
    k[I_RIPPLE_W] = 2.0 * math.pi * g.ripple_freq
    k[I_W], k[I_K_V], k[I_C_D], k[I_TAU], k[I_U_MAX] = v.w, v.k_v, v.C_d, v.tau, v.u_max
    k[I_XV_MAX] = v.k_v * v.u_max
    k[I_X_DB] = v.k_v * v.deadband
    k[I_A_LEAK] = v.leak_area
    k[I_M_P], k[I_A_1], k[I_A_2], k[I_A_R] = c.M_p, c.A_1, c.A_2, c.A_1 - c.A_2
    k[I_V_01], k[I_V_02], k[I_L], k[I_PHI_P] = c.V_01, c.V_02, c.L, c.phi_p
    k[I_R_A], k[I_R_B], k[I_G] = b.r_a, b.r_b, b.g
    load = p.load_mass + (c.M_p if cyl and b.load_mass_basis == "total" else 0.0)
    k[I_LOAD_K] = (load * b.g * b.r_b / (b.r_a + b.r_b)) if cyl else p.load_mass * b.g * (b.r_a + b.r_b)
    k[I_I_0], k[I_L_0], k[I_B], k[I_N_T], k[I_R_S] = m.I_0, m.L_0, m.b, m.n, m.r_s
    k[I_PHI_S], k[I_THETA_MAX] = m.phi_s, m.theta_max
    k[I_FOURPIN2] = 4.0 * math.pi * m.n**2
    k[I_FR_MODEL] = FRICTION_CODES.get(f.model, FR_USER)
    k[I_SIGMA_0], k[I_SIGMA_1], k[I_SIGMA_2] = f.sigma_0, f.sigma_1, f.sigma_2
    k[I_V_S], k[I_F_S], k[I_F_C], k[I_V_EPS] = f.v_s, f.F_s, f.F_c, f.v_eps
    k[I_INV_1MPCR] = 1.0 / (1.0 - g.P_cr)
    k[I_INV_MASS] = 1.0 / k[I_MASS]
    k[I_INV_V_S] = 1.0 / f.v_s
    k[I_LINE_R] = g.line_resistance
    k[I_ARMS] = 1.0 if m.torque_arms == "energy" else 0.0
    k[I_TENSION] = 1.0 if m.tension_only else 0.0
    k[I_STOP_RELEASE] = 1.0 if f.stop_release else 0.0
    # deliberately left writable: numba compiles noticeably slower code for read-only arrays
    return k


def _cross_check(p: PlantParams) -> None:
    pre = p.prefix
    g = p.gas
    if not g.P_s > g.P_atm:
        raise ConfigError(f"must be > P_atm ({g.P_atm:g} Pa), got {g.P_s!r}", path=f"{pre}.gas.P_s")
    if g.n_poly is not None and g.n_poly > g.gamma:
        raise ConfigError(f"must be <= gamma ({g.gamma:g}), got {g.n_poly!r}", path=f"{pre}.gas.n_poly")
    if p.actuator == "muscles":
        m = p.muscles
        for side, th in (("+", m.theta_max), ("-", -m.theta_max)):
            L1 = m.L_0 - m.r_s * th * math.cos(m.phi_s - th)
            L2 = m.L_0 + m.r_s * th * math.cos(m.phi_s + th)
            for i, Li in ((1, L1), (2, L2)):
                if not (3.0 * Li * Li > m.b * m.b and Li < m.b):
                    raise ConfigError(
                        f"at theta = {side}{m.theta_max:g} rad muscle {i} has length {Li:.4g} m, outside "
                        f"b/sqrt(3) < L < b ({m.b / math.sqrt(3):.4g} .. {m.b:.4g} m) where it can pull",
                        path=f"{pre}.muscles.theta_max",
                    )
    v = p.valve
    if v.min_on_time > v.dead_time + v.open_delay:
        raise ConfigError(f"must be <= dead_time + open_delay ({v.dead_time + v.open_delay:g} s): a pulse is only "
                          f"known to be short before it would reach the spool, got {v.min_on_time!r}",
                          path=f"{pre}.valve.min_on_time")
    if p.actuator != "cylinder" and p.beam.load_mass_basis != "external":
        raise ConfigError("the muscles' load T_L uses the external mass; 'total' is defined for the cylinder only "
                          "(thesis eq. 3.47)", path=f"{pre}.beam.load_mass_basis")
    f = p.friction
    if f.model == "karnopp" and p.actuator != "cylinder":
        raise ConfigError("the Karnopp model is defined for the cylinder only (spec/plant.md 5)",
                          path=f"{pre}.friction.model")


def plant_params(
    actuator: str,
    valves: str,
    load_mass: float,
    overrides: Mapping[str, Any] | None = None,
    prefix: str = "plant",
) -> PlantParams:
    """Parameters of a plant, Table 4.1 defaults with ``overrides`` applied.

    actuator:  ``"cylinder"`` or ``"muscles"``
    valves:    ``"5/3"``, ``"3/2"`` or ``"2/2"``
    load_mass: external mass on the beam m_L (kg, >= 0)
    overrides: ``{group: {name: value}}`` in SI units (groups in the module docstring)
    prefix:    key path of ``overrides`` in the user's file, used in error messages
               (``"plant"`` for a rig file, ``"controller.model"`` for a controller's model)

    Raises :class:`~hil.errors.ConfigError` naming the offending key path.
    """
    if actuator not in ACTUATOR_CODES:
        raise ConfigError(f"unknown actuator {actuator!r}; allowed: cylinder, muscles", path="actuator")
    if valves not in CIRCUIT_CODES:
        raise ConfigError(f"unknown valve circuit {valves!r}; allowed: 5/3, 3/2, 2/2", path="valves")
    mass = _check_number(load_mass, "load_mass", {"ge": 0.0}, allow_none=False)
    if overrides is None:
        overrides = {}
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"must be a mapping of parameter groups, got {_fmt(overrides)}", path=prefix)
    other = "muscles" if actuator == "cylinder" else "cylinder"
    for key in overrides:
        if key not in GROUPS:
            raise ConfigError(f"unknown parameter group; allowed: {', '.join(sorted(g for g in GROUPS if g != other))}",
                              path=f"{prefix}.{key}")
        if key == other and overrides[key]:
            raise ConfigError(f"group applies to the {other}, this plant is the {actuator}", path=f"{prefix}.{key}")
    built = {name: _build_group(name, actuator, valves, overrides.get(name) if name != other else None, prefix)
             for name in GROUPS}
    model = built["friction"].model
    fn = None
    if model not in FRICTION_CODES:
        fn = _load_user_friction(model, f"{prefix}.friction.model")
    p = PlantParams(actuator=actuator, valves=valves, load_mass=float(mass), prefix=prefix, friction_fn=fn, **built)
    _cross_check(p)
    object.__setattr__(p, "vec", _pack(p))
    return p


def parameter_table(actuator: str = "cylinder", valves: str = "5/3") -> list[dict[str, Any]]:
    """Every parameter as ``{group, name, default, unit, doc, bounds}`` for this variant (docs, --help)."""
    rows = []
    other = "muscles" if actuator == "cylinder" else "cylinder"
    for group, cls in GROUPS.items():
        if group == other:
            continue
        defaults = _group_defaults(group, actuator, valves)
        for f in fields(cls):
            bounds = ", ".join(f"{op} {f.metadata[k]:g}" for k, op in
                               (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")) if f.metadata.get(k) is not None)
            if "choices" in f.metadata:
                bounds = " | ".join(f.metadata["choices"])
            rows.append({"group": group, "name": f.name, "default": defaults[f.name], "unit": f.metadata["unit"],
                         "doc": f.metadata["doc"], "bounds": bounds})
    return rows

