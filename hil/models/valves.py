"""Valves: spool dynamics and the three circuits (spec/plant.md §2).

Spool of each valve j (command u_j in volts, thesis ±5 V convention):

    dx_v/dt = (k_v·u − x_v)/τ,     |x_v| ≤ k_v·u_max   (the spool travel saturates)

Opening: ``A = w·x_v``; with a dead band (spool overlap, ``valve.deadband`` volts) the port opens
only past it, ``A = w·sgn(x_v)·max(|x_v| − k_v·deadband, 0)``.

Circuits (chamber/muscle 1 on port A, 2 on port B; positive opening extends the cylinder or
turns the shaft positive):

- ``5/3``: one spool. A ≥ 0: supply → 1 and 2 → exhaust through A; A < 0: 1 → exhaust and
  supply → 2 through |A|.
- ``3/2``: valve i on chamber i. A_i ≥ 0: supply → i; A_i < 0: i → exhaust.
- ``2/2``: v1 supply → 1, v2 1 → exhaust, v3 supply → 2, v4 2 → exhaust; each opens with
  A = w·max(x_v, 0) (a negative command just keeps it shut).

Every path passes a signed flow (:func:`hil.models.orifice.inflow_from`), so a chamber below
the exhaust pressure draws air in. ``valve.leak_area`` adds an always-open leak from the supply
into each chamber and from each chamber to the exhaust (a worn or underlapped spool).
``gas.line_resistance`` drops the supply the valves see by R·ṁ_s under the flow ṁ_s they draw
(:func:`circuit_flows`).

Command timing (dead time, opening and closing delays, minimum on-time) acts on the command
before the spool, in :mod:`hil.models.valve_timing`.
"""

from __future__ import annotations

import math

from hil.models._jit import njit
from hil.models.orifice import inflow_from
from hil.models.params import (
    I_A_LEAK,
    I_CIRCUIT,
    I_K_V,
    I_LINE_R,
    I_P_ATM,
    I_P_S,
    I_RIPPLE_A,
    I_RIPPLE_W,
    I_TAU,
    I_W,
    I_X_DB,
    I_XV_MAX,
)

__all__ = ["spool_rate", "spool_relax", "spool_step", "spool_limit", "opening", "supply_pressure", "circuit_flows",
           "valve_supply_pressure", "LINE_ITERATIONS"]


@njit
def spool_limit(prm) -> float:
    """Spool travel limit k_v·u_max (m)."""
    return prm[I_XV_MAX]


@njit
def spool_rate(x_v: float, u: float, prm) -> float:
    """dx_v/dt (m/s) for command ``u`` (V); zero while the spool sits at its limit pushed outwards."""
    rate = (prm[I_K_V] * u - x_v) / prm[I_TAU]
    lim = prm[I_XV_MAX]
    if (x_v >= lim and rate > 0.0) or (x_v <= -lim and rate < 0.0):
        return 0.0
    return rate


@njit
def spool_relax(x_v: float, u: float, decay: float, prm) -> float:
    """Spool position (m) after a time ``dt`` with ``u`` (V) held, given ``decay = exp(−dt/τ)``:
    the exact solution of the first-order lag with saturation (the unsaturated motion is monotone
    towards k_v·u, so clamping it is exact). The integrator passes precomputed decays."""
    target = prm[I_K_V] * u
    x = target + (x_v - target) * decay
    lim = prm[I_XV_MAX]
    if x > lim:
        return lim
    if x < -lim:
        return -lim
    return x


@njit
def spool_step(x_v: float, u: float, dt: float, prm) -> float:
    """Spool position (m) after ``dt`` (s) with ``u`` (V) held (:func:`spool_relax`)."""
    return spool_relax(x_v, u, math.exp(-dt / prm[I_TAU]), prm)


@njit
def opening(x_v: float, prm) -> float:
    """Signed orifice area (m²) of a spool at ``x_v`` (m), after the dead band."""
    a = abs(x_v) - prm[I_X_DB]
    if a <= 0.0:
        return 0.0
    return prm[I_W] * a if x_v > 0.0 else -prm[I_W] * a


@njit
def supply_pressure(t: float, prm) -> float:
    """Supply pressure (Pa, absolute) at time ``t`` (s): P_s, plus the ripple when one is configured."""
    amp = prm[I_RIPPLE_A]
    if amp == 0.0:
        return prm[I_P_S]
    return prm[I_P_S] + amp * math.sin(prm[I_RIPPLE_W] * t)


@njit
def _flows(xv, p1: float, p2: float, vol1: float, vol2: float, p_s: float, prm, horizon: float):
    """(ṁ_1, ṁ_2, ṁ_s): net inflows of the chambers and the mass flow drawn from the supply (kg/s)
    with the valves' supply port at ``p_s`` (see :func:`circuit_flows`)."""
    p_atm = prm[I_P_ATM]
    code = int(prm[I_CIRCUIT])
    s1 = 0.0  # supply -> chamber 1
    s2 = 0.0  # supply -> chamber 2
    e1 = 0.0  # exhaust -> chamber 1 (negative: venting)
    e2 = 0.0
    if code == 0:  # 5/3
        a = opening(xv[0], prm)
        if a >= 0.0:
            s1 = inflow_from(a, p_s, p1, vol1, prm, horizon)
            e2 = inflow_from(a, p_atm, p2, vol2, prm, horizon)
        else:
            e1 = inflow_from(-a, p_atm, p1, vol1, prm, horizon)
            s2 = inflow_from(-a, p_s, p2, vol2, prm, horizon)
    elif code == 1:  # two 3/2
        a = opening(xv[0], prm)
        if a >= 0.0:
            s1 = inflow_from(a, p_s, p1, vol1, prm, horizon)
        else:
            e1 = inflow_from(-a, p_atm, p1, vol1, prm, horizon)
        a = opening(xv[1], prm)
        if a >= 0.0:
            s2 = inflow_from(a, p_s, p2, vol2, prm, horizon)
        else:
            e2 = inflow_from(-a, p_atm, p2, vol2, prm, horizon)
    else:  # four 2/2
        s1 = inflow_from(max(opening(xv[0], prm), 0.0), p_s, p1, vol1, prm, horizon)
        e1 = inflow_from(max(opening(xv[1], prm), 0.0), p_atm, p1, vol1, prm, horizon)
        s2 = inflow_from(max(opening(xv[2], prm), 0.0), p_s, p2, vol2, prm, horizon)
        e2 = inflow_from(max(opening(xv[3], prm), 0.0), p_atm, p2, vol2, prm, horizon)
    leak = prm[I_A_LEAK]
    if leak > 0.0:
        s1 += inflow_from(leak, p_s, p1, vol1, prm, horizon)
        s2 += inflow_from(leak, p_s, p2, vol2, prm, horizon)
        e1 += inflow_from(leak, p_atm, p1, vol1, prm, horizon)
        e2 += inflow_from(leak, p_atm, p2, vol2, prm, horizon)
    return s1 + e1, s2 + e2, s1 + s2


#: fixed-point iterations of the supply line's pressure drop (each contracts the error by
#: line_resistance·dṁ_s/dP, ≈ 0.1 for a 50 kPa drop at the 5/3 valve's full flow)
LINE_ITERATIONS = 4


@njit
def circuit_flows(xv, p1: float, p2: float, vol1: float, vol2: float, p_s: float, prm, horizon: float):
    """Net mass flows (ṁ_1, ṁ_2) (kg/s) into chambers 1 and 2.

    xv: spool positions (m), one per valve of the circuit (extra entries are ignored)
    p1, p2: chamber pressures (Pa); vol1, vol2: volumes (m³, used only by the ``horizon`` cap)
    p_s: supply pressure now (Pa); horizon: see :func:`hil.models.orifice.inflow_from` (0: exact)

    With ``gas.line_resistance`` R > 0 the valves' supply port is at P_v = p_s − R·ṁ_s, ṁ_s the
    flow the valves draw at P_v (a quasi-static supply line: no volume of its own), solved by
    :data:`LINE_ITERATIONS` fixed-point steps from P_v = p_s.
    """
    m1, m2, ms = _flows(xv, p1, p2, vol1, vol2, p_s, prm, horizon)
    r = prm[I_LINE_R]
    if r > 0.0 and ms != 0.0:
        for _ in range(LINE_ITERATIONS):
            m1, m2, ms = _flows(xv, p1, p2, vol1, vol2, p_s - r * ms, prm, horizon)
    return m1, m2


@njit
def valve_supply_pressure(xv, p1: float, p2: float, vol1: float, vol2: float, p_s: float, prm) -> float:
    """The pressure at the valves' supply port (Pa): p_s less the supply line's drop (see
    :func:`circuit_flows`), the same iteration on the exact flows."""
    r = prm[I_LINE_R]
    if r == 0.0:
        return p_s
    pv = p_s
    ms = _flows(xv, p1, p2, vol1, vol2, pv, prm, 0.0)[2]
    for _ in range(LINE_ITERATIONS):
        pv = p_s - r * ms
        ms = _flows(xv, p1, p2, vol1, vol2, pv, prm, 0.0)[2]
    return pv
