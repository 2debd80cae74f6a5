"""The true plant of the emulator: owns the state and integrates :mod:`hil.models.dynamics`.

Integration scheme (one substep of length h; default h = 0.1 ms, ten per 1 ms tick):

1. **Spools, exactly.** With the command held over the substep, each spool follows the first-order
   lag in closed form, x_v(t0 + c·h) = k_v·u + (x_v0 − k_v·u)·exp(−c·h/τ), clamped at ±k_v·u_max
   (the motion is monotone, so clamping the closed form is the exact saturated solution).
2. **Everything else by classical RK4**, with the spool positions of step 1 at the stage times
   (c = 0, ½, ½, 1). Away from the two stiff spots below, the stiffest mode is the pneumatic spring
   against the moving mass (ω ≲ 60 rad/s at the end of stroke, ω·h ≈ 0.006) and the LuGre
   bristles (|v|·σ_0/F_c ≲ 10² s⁻¹), so RK4 at this step is accurate to far below sensor resolution.
3. **Stiff spot 1: Ψ at P_d/P_u → 1.** Ψ has an infinite slope there, and with V → V_0 at the end of
   stroke the chamber gain nRT/V reaches 5·10⁹ Pa/kg: any explicit step overshoots the source and
   rings around it. Each orifice flow is therefore capped at the mass that would equalise chamber and
   source at constant volume within one substep (:func:`hil.models.orifice.inflow_from` with
   ``horizon = h``). Every RK4 stage rate of a chamber fed by one source then moves it at most
   |P_src − P|/h towards that source, and since RK4's weights sum to one the step cannot cross the
   source pressure: flow alone never drives a chamber above the supply or below the exhaust. Only
   compression of the chamber can raise it above the supply, which is physical. The cap is active
   only within (k·h)² of the source (k the √-law coefficient: ≈ 80 Pa at the end of stroke with the
   5/3 fully open, below 2 Pa mid-stroke), which bounds the error it adds.
4. **Stiff spot 2: the hard stops** (±L/2, ±θ_max) are inelastic. A substep that ends beyond a stop
   is split where it reaches the stop (the crossing located on the cubic Hermite through the step's
   end points), stepped exactly to it, clamped there with v = 0, and the plant is *held*: x and v
   frozen, a = 0, pressures and friction states still integrated. While held, the force balance at
   rest is checked at both ends of every substep; where it turns away from the stop the substep is
   split again at the sign change (located linearly) and the rest of it is free motion. A substep is
   split at most four times. Without this event location the error at each impact is first order
   in h (the small end-of-stroke volume makes a late clamp cost kPa); with it the scheme keeps its
   accuracy through impacts and releases (see the reference comparison).
5. **Karnopp stick.** With the Karnopp model, a substep that ends inside the zero-velocity band with
   |F_0| < F_s sets v = 0 (sticking means no relative motion; otherwise the stuck mass would creep at
   up to v_eps). The band must be wider than one substep's velocity change under the largest force
   that can still stick, v_eps ≥ (F_s + F_c)·h/M, which the constructor checks.

Fixed steps (split only at stop events, deterministically), no randomness: the same inputs give the same bits on every run (numba
compiles without fast-math). The scheme is compared against scipy's Radau at rtol = 1e-9 in
tests/test_plant_reference.py; the errors reached are listed in docs/plant.md.
"""

from __future__ import annotations

import math

import numpy as np

from hil.errors import ConfigError
from hil.models import cylinder as _cyl
from hil.models import muscles as _mus
from hil.models._jit import njit, uncached
from hil.models.friction import friction_kernel
from hil.models.params import (
    FR_KARNOPP,
    FR_LUGRE,
    I_ACTUATOR,
    I_COORD,
    I_F_S,
    I_FR_MODEL,
    I_N_VALVES,
    I_STOP,
    I_STOP_RELEASE,
    I_TAU,
    I_V_EPS,
    PlantParams,
)
from hil.models.dynamics import N_DYN, N_STATE, Y_X, dynamics, friction_term, initial_state
from hil.models.valve_timing import CommandTiming
from hil.models.valves import spool_relax, supply_pressure, valve_supply_pressure

__all__ = ["Plant", "DEFAULT_SUBSTEP", "TRUTH_KEYS"]

DEFAULT_SUBSTEP = 1.0e-4

#: keys of :meth:`Plant.truth`
TRUTH_KEYS = ("t", "x", "v", "a", "p1", "p2", "z1", "z2", "friction", "load", "applied", "actuation",
              "p_supply", "held", "xv1", "xv2", "xv3", "xv4")


@njit
def _rk4(y, held, t, h, u, nv, e_half, e_full, prm, w, fric):
    """One RK4 step of length ``h`` in place on y[0:6] with the hold flag fixed; spools exactly.

    ``e_half``/``e_full`` are exp(−h/(2τ)) and exp(−h/τ); ``w`` is a (9, N_STATE) work array.
    Returns the free acceleration at the start of the step (the first stage's force balance).
    """
    k1, k2, k3, k4, ys, xv0, xvm, xv1 = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]
    for j in range(nv):
        x0 = y[6 + j]
        xv0[j] = x0
        xvm[j] = spool_relax(x0, u[j], e_half, prm)
        xv1[j] = spool_relax(x0, u[j], e_full, prm)
    acc = dynamics(t, y, xv0, prm, h, held, k1, fric)[0]
    for i in range(N_DYN):
        ys[i] = y[i] + 0.5 * h * k1[i]
    dynamics(t + 0.5 * h, ys, xvm, prm, h, held, k2, fric)
    for i in range(N_DYN):
        ys[i] = y[i] + 0.5 * h * k2[i]
    dynamics(t + 0.5 * h, ys, xvm, prm, h, held, k3, fric)
    for i in range(N_DYN):
        ys[i] = y[i] + h * k3[i]
    dynamics(t + h, ys, xv1, prm, h, held, k4, fric)
    for i in range(N_DYN):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for j in range(nv):
        y[6 + j] = xv1[j]
    return acc


@njit
def _rk4_part(y, held, t, h, u, nv, prm, w, fric):
    """:func:`_rk4` over a fraction of a substep (event splitting), exponentials computed here."""
    tau = prm[I_TAU]
    return _rk4(y, held, t, h, u, nv, math.exp(-0.5 * h / tau), math.exp(-h / tau), prm, w, fric)


@njit
def _hit_fraction(x0, v0, x1, v1, h, target):
    """Fraction s in (0, 1] of a step at which the cubic Hermite through (x0, v0), (x1, v1) reaches ``target``."""
    lo = 0.0
    hi = 1.0
    up = x1 > x0
    for _ in range(40):
        s = 0.5 * (lo + hi)
        s2 = s * s
        s3 = s2 * s
        x = (2 * s3 - 3 * s2 + 1) * x0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * x1 + (s3 - s2) * h * v1
        if (x >= target) == up:
            hi = s
        else:
            lo = s
    return hi


@njit
def _free_accel(t, y, held, prm, h, scratch, fric):
    """Acceleration the force balance gives now, with the motion treated as at rest if ``held``."""
    return dynamics(t, y, y[6:], prm, h, held, scratch, fric)[0]


@njit
def _substep(y, held, t, h, u, nv, e_half, e_full, prm, w, y0, scratch, fric):
    """Advance one substep in place, splitting it at stop impacts and releases. Returns the hold flag.

    A step is split at most a few times (impact, release, impact ...); each piece is one RK4 step.
    """
    stop = prm[I_STOP]
    remaining = h
    for _piece in range(4):
        full = remaining == h
        y0[:] = y
        if held != 0:
            # the step's first stage is the force balance at rest at its start
            if full:
                acc0 = _rk4(y, held, t, remaining, u, nv, e_half, e_full, prm, w, fric)
            else:
                acc0 = _rk4_part(y, held, t, remaining, u, nv, prm, w, fric)
            if acc0 * held < 0.0:  # it pulls off the stop: undo, and move freely instead
                y[:] = y0
                held = 0
                continue
            acc1 = _free_accel(t + remaining, y, held, prm, h, scratch, fric)
            if acc1 * held >= 0.0:
                return held
            # released within the piece: the sign change of the force balance, located linearly
            frac = acc0 * held / (acc0 * held - acc1 * held)
            y[:] = y0
            _rk4_part(y, held, t, frac * remaining, u, nv, prm, w, fric)
            held = 0
        else:
            if full:
                _rk4(y, 0, t, remaining, u, nv, e_half, e_full, prm, w, fric)
            else:
                _rk4_part(y, 0, t, remaining, u, nv, prm, w, fric)
            side = 1 if y[0] >= stop else (-1 if y[0] <= -stop else 0)
            if side == 0:
                if int(prm[I_FR_MODEL]) == FR_KARNOPP and abs(y[1]) <= prm[I_V_EPS]:
                    if abs(_cyl.applied_force(y[0], y[2], y[3], prm)) < prm[I_F_S]:
                        y[1] = 0.0  # Karnopp stick: no relative motion
                return 0
            # hit the stop within the piece: find when (cubic Hermite), step exactly to it, then hold
            frac = _hit_fraction(y0[0], y0[1], y[0], y[1], remaining, side * stop)
            y[:] = y0
            _rk4_part(y, 0, t, frac * remaining, u, nv, prm, w, fric)
            y[0] = side * stop
            y[1] = 0.0
            if prm[I_STOP_RELEASE] != 0.0 and int(prm[I_FR_MODEL]) == FR_LUGRE:
                y[4] = 0.0  # the stop arrests the rod: the bristles relax (friction.stop_release)
                y[5] = 0.0
            held = side
        t += frac * remaining
        remaining -= frac * remaining
        if remaining <= 1e-12 * h:
            return held
    return held


@njit
def _advance_with(y, held, t0, u, nsub, h, prm, coord, fric):
    """Integrate ``nsub`` substeps of length ``h`` in place; write the encoder coordinate after each.

    Returns the hold flag at the end, or 99 without touching the state if a command is not finite.
    ``fric``: None for the built-in friction models, else a user contact function.
    """
    nv = int(prm[I_N_VALVES])
    for j in range(nv):
        if not math.isfinite(u[j]):
            return 99
    w = np.zeros((8, N_STATE))
    y0 = np.empty(N_STATE)
    scratch = np.empty(N_STATE)
    tau = prm[I_TAU]
    e_half = math.exp(-0.5 * h / tau)
    e_full = math.exp(-h / tau)
    for k in range(nsub):
        held = _substep(y, held, t0 + k * h, h, u, nv, e_half, e_full, prm, w, y0, scratch, fric)
        coord[k] = y[0] * prm[I_COORD]
    return held


@njit
def _advance_builtin(y, held, t0, u, nsub, h, prm, coord):
    """:func:`_advance_with` with the built-in friction models (compiled once, cached on disk)."""
    return _advance_with(y, held, t0, u, nsub, h, prm, coord, None)


def _user_friction_kernels(fric):
    """The integrator and the force balance for a user friction function: uncached copies of the
    kernels that take it (:func:`hil.models._jit.uncached`), the function built into the
    integrator so that a call from Python passes only arrays and numbers (passing the function
    itself costs microseconds per call)."""
    copies = uncached(_advance_with, _substep, _rk4, _rk4_part, _free_accel, dynamics, friction_term)
    advance_with, dyn = copies[0], copies[5]

    @njit(cache=False)
    def advance(y, held, t0, u, nsub, h, prm, coord):
        return advance_with(y, held, t0, u, nsub, h, prm, coord, fric)

    return advance, dyn


class Plant:
    """The emulated rig's physics: state, time, and a fixed-step integrator (module docstring).

    ``params``: the true plant's :class:`~hil.models.params.PlantParams`; ``p0``: initial pressure of
    both chambers (Pa, absolute); ``x0``: initial position (m or rad), at rest; ``substep``: the
    integration step (s), default 1e-4.

    Coordinates: the encoder coordinate is the beam angle x_p/r_b (rad) for the cylinder and the
    shaft angle θ (rad) for the muscles.
    """

    def __init__(self, params: PlantParams, *, p0: float = 0.35e6, x0: float = 0.0, substep: float | None = None):
        self.params = params
        self.substep = float(DEFAULT_SUBSTEP if substep is None else substep)
        if not (self.substep > 0.0 and math.isfinite(self.substep)):
            raise ValueError(f"substep must be > 0 s, got {substep!r}")
        self.n_valves = params.n_valves
        self._prm = params.vec
        self._fric, self.compiled = friction_kernel(params)
        builtin = self._fric is None
        self._kernel, self._dynamics = (_advance_builtin, dynamics) if builtin else _user_friction_kernels(self._fric)
        self._fric_arg = () if builtin else (self._fric,)  # omitted: cached, cheap to call
        if int(self._prm[I_FR_MODEL]) == FR_KARNOPP:
            need = (params.friction.F_s + params.friction.F_c) * self.substep / params.inertia
            if params.friction.v_eps < need:
                raise ConfigError(
                    f"must be >= (F_s + F_c)*h/M = {need:.3g} m/s for the substep h = {self.substep:g} s, "
                    f"got {params.friction.v_eps!r}", path=f"{params.prefix}.friction.v_eps")
        self._u = np.zeros(4)
        self.timing = CommandTiming(params.valve, self.n_valves)  # dead time, delays, minimum on-time
        self._dy = np.zeros(N_STATE)
        self._p0 = 0.35e6
        self.reset(p0=p0, x0=x0)

    def reset(self, *, p0: float | None = None, x0: float = 0.0) -> None:
        """Back to rest at ``x0`` with both chambers at ``p0`` (default: the last one), t = 0, spools
        centred, friction states 0. ``x0`` may be on a hard stop (±stop); it is then held there until
        the force balance pulls it off."""
        if p0 is not None:
            if not (p0 > 0.0 and math.isfinite(p0)):
                raise ValueError(f"p0 must be a positive pressure (Pa), got {p0!r}")
            self._p0 = float(p0)
        stop = self.params.stop
        if not abs(x0) <= stop:
            raise ValueError(f"x0 = {x0!r} is outside the hard stops +-{stop:g}")
        self._y = initial_state(self._p0, float(x0))
        # starting on a stop: held there until the force balance pulls it off (checked every substep)
        self._held = 0 if abs(x0) < stop else (1 if x0 > 0 else -1)
        self._u[:] = 0.0
        self.timing.reset()
        self.t = 0.0

    def substeps_for(self, dt: float) -> tuple[int, float]:
        """(n, h): how :meth:`advance` splits ``dt``: n = round(dt/substep) (≥ 1) steps of h = dt/n."""
        n = max(1, int(round(dt / self.substep)))
        return n, dt / n

    def advance(self, u, dt: float) -> np.ndarray:
        """Hold valve commands ``u`` (V, one per valve, a sequence; a bare number for the 5/3 valve)
        for ``dt`` (s) and integrate.

        Returns the encoder coordinate (rad) at the end of each of the n substeps
        (times t0 + (k+1)·dt/n, see :meth:`substeps_for`).
        """
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0 s, got {dt!r}")
        if isinstance(u, (int, float)):  # a bare number for the single 5/3 valve
            u = (u,)
        if len(u) != self.n_valves:
            raise ValueError(f"expected {self.n_valves} valve command(s), got {len(u)}")
        n = max(1, int(round(dt / self.substep)))
        coord = np.empty(n)
        if not self.timing.active:
            self._u[: self.n_valves] = u
            held = self._kernel(self._y, self._held, self.t, self._u, n, dt / n, self._prm, coord)
        else:  # the spools see the commands late (hil.models.valve_timing): the tick in pieces
            if not all(math.isfinite(x) for x in u):
                held = 99
            else:
                self.timing.command(self.t, u)
                held, k0, h = self._held, 0, dt / n
                for n_piece, seen in self.timing.pieces(self.t, n, h):
                    self._u[: self.n_valves] = seen
                    held = self._kernel(self._y, held, self.t + k0 * h, self._u, n_piece, h, self._prm,
                                        coord[k0:k0 + n_piece])
                    k0 += n_piece
        if held == 99:
            raise ValueError(f"valve commands must be finite, got {list(u)}")
        self._held = held
        self.t += dt
        return coord

    def coordinate(self) -> float:
        """The encoder coordinate now (rad)."""
        return float(self._y[Y_X] * self._prm[I_COORD])

    @property
    def state(self) -> np.ndarray:
        """A copy of the state vector (layout of :mod:`hil.models.dynamics`)."""
        return self._y.copy()

    @property
    def held(self) -> int:
        """0 in free motion, +1/−1 while held at the positive/negative hard stop."""
        return self._held

    def truth(self) -> dict[str, float]:
        """The true state and forces now, SI. Keys (:data:`TRUTH_KEYS`):

        t (s); x, v, a: position, rate and acceleration (m, m/s, m/s² or rad, rad/s, rad/s²; a = 0
        while held at a stop); p1, p2 (Pa, absolute); z1, z2: friction states (m; z2 = 0 for the
        cylinder); friction: F_f (N) or T_f (N·m); load: F_L or T_L; applied: F_0 = F_a − P_atm·A_r −
        F_L or T_0 = T_a − T_L; actuation: F_a = P_1·A_1 − P_2·A_2 (N) or T_a (N·m); p_supply: the
        pressure at the valves' supply port (Pa; less than P_s under flow with a supply line resistance);
        held: 0, +1, −1; xv1..xv4: spool positions (m), 0 for valves the circuit does not have.
        """
        y = self._y
        prm = self._prm
        acc, f_f, f_l, f_0 = self._dynamics(self.t, y, y[6:], prm, 0.0, self._held, self._dy, *self._fric_arg)
        x, v, p1, p2, z1, z2, xv1, xv2, xv3, xv4 = y.tolist()
        if prm[I_ACTUATOR] == 0.0:
            act = _cyl.actuator_force(p1, p2, prm)
        else:
            act = _mus.torque(x, p1, p2, prm)
        out = {
            "t": self.t, "x": x, "v": v, "a": 0.0 if self._held != 0 else acc, "p1": p1, "p2": p2,
            "z1": z1, "z2": z2, "friction": f_f, "load": f_l, "applied": f_0, "actuation": act,
            "p_supply": valve_supply_pressure(y[6:], p1, p2, *self._volumes(x), supply_pressure(self.t, prm), prm),
            "held": float(self._held),
            "xv1": xv1, "xv2": xv2, "xv3": xv3, "xv4": xv4,
        }
        return out

    def _volumes(self, x: float) -> tuple[float, float]:
        if self._prm[I_ACTUATOR] == 0.0:
            return _cyl.volumes(x, self._prm)
        return _mus.volumes(x, self._prm)

    def __repr__(self) -> str:
        p = self.params
        return (f"Plant({p.actuator}, {p.valves}, m_L={p.load_mass:g} kg, substep={self.substep:g} s, "
                f"t={self.t:.6g} s)")

