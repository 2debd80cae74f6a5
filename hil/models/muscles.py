"""Two antagonistic muscles on a pulley shaft (spec/plant.md §3–4, errata 3 and 4).

Shaft angle θ (rad) is 0 in the middle; muscle 1 contracts as θ grows, so pressurising muscle 1
turns the shaft positive. Chou–Hannaford geometry with thread length b and n turns:

    L_1 = L_0 − r_s·θ·cos(φ_s − θ)           L_2 = L_0 + r_s·θ·cos(φ_s + θ)
    dL_1/dt = −r_s·θ̇·(cos(φ_s − θ) + θ·sin(φ_s − θ))
    dL_2/dt =  r_s·θ̇·(cos(φ_s + θ) − θ·sin(φ_s + θ))
    V_i = L_i·(b² − L_i²)/(4πn²)             dV_i/dt = (b² − 3L_i²)/(4πn²)·dL_i/dt
    F_i = (3L_i² − b²)/(4πn²)·(P_i − P_atm)  (contraction force; ≥ 0 while 3L_i² > b²)
    T_a = F_1·r_s·cos(φ_s − θ) − F_2·r_s·cos(φ_s + θ)
    I·θ̈ = T_a − T_f − T_L,   I = I_0 + m_L·(r_a + r_b)²
    T_f = F_f1·r_s·cos(φ_s − θ) + F_f2·r_s·cos(φ_s + θ)
    T_L(θ) = −sgn(θ)·m_L·g·|sin θ|·(r_a + r_b)

T_L enters with a minus sign: it assists motion away from the middle and resists motion back.

Torque arms (``muscles.torque_arms``): ``thesis`` (default) are the spec's r_s·cos(φ_s ∓ θ) (thesis
eq. 3.32). They are not −dL_1/dθ and dL_2/dθ, so that model does not conserve energy: the work the
muscles' forces do on the shaft differs from the work the air does on the muscles. ``energy``
takes the arms r_1 = −dL_1/dθ = r_s·(cos(φ_s − θ) + θ·sin(φ_s − θ)) and r_2 = dL_2/dθ =
r_s·(cos(φ_s + θ) − θ·sin(φ_s + θ)), for which T_a·θ̇ = F_1·(−dL_1/dt) − F_2·(−dL_2/dt): the power of
the two contractions. The friction contacts slide
at r_i·θ̇ with the same arms. docs/plant.md compares the two (arms, the stiffness they give).

``muscles.tension_only`` (default true): a braided muscle cannot push; below atmospheric pressure
its contraction force is 0, not negative (F_i = max(F_i, 0)).
"""

from __future__ import annotations

import math

from hil.models._jit import njit
from hil.models.params import (
    I_ARMS,
    I_B,
    I_FOURPIN2,
    I_L_0,
    I_LOAD_K,
    I_MASS,
    I_N,
    I_NRT,
    I_P_ATM,
    I_PHI_S,
    I_R_S,
    I_TENSION,
)

__all__ = [
    "lengths",
    "length_rates",
    "length_slopes",
    "volumes",
    "volume_rates",
    "forces",
    "lever_arms",
    "lever_arm_slopes",
    "force_factors",
    "torque",
    "contact_velocities",
    "friction_torque",
    "load_torque",
    "load_torque_dtheta",
    "inertia",
    "model_terms",
]


@njit
def lengths(theta: float, prm):
    """Muscle lengths (L_1, L_2) (m) at shaft angle ``theta`` (rad)."""
    rs = prm[I_R_S]
    phi = prm[I_PHI_S]
    return prm[I_L_0] - rs * theta * math.cos(phi - theta), prm[I_L_0] + rs * theta * math.cos(phi + theta)


@njit
def length_slopes(theta: float, prm):
    """(dL_1/dθ, dL_2/dθ) (m/rad)."""
    rs = prm[I_R_S]
    phi = prm[I_PHI_S]
    return (
        -rs * (math.cos(phi - theta) + theta * math.sin(phi - theta)),
        rs * (math.cos(phi + theta) - theta * math.sin(phi + theta)),
    )


@njit
def length_rates(theta: float, omega: float, prm):
    """(dL_1/dt, dL_2/dt) (m/s) at angle ``theta`` (rad) and rate ``omega`` (rad/s)."""
    s1, s2 = length_slopes(theta, prm)
    return s1 * omega, s2 * omega


@njit
def volumes(theta: float, prm):
    """Muscle volumes (V_1, V_2) (m³)."""
    l1, l2 = lengths(theta, prm)
    b2 = prm[I_B] ** 2
    k = prm[I_FOURPIN2]
    return l1 * (b2 - l1 * l1) / k, l2 * (b2 - l2 * l2) / k


@njit
def volume_rates(theta: float, omega: float, prm):
    """Volume rates (dV_1/dt, dV_2/dt) (m³/s)."""
    l1, l2 = lengths(theta, prm)
    d1, d2 = length_rates(theta, omega, prm)
    b2 = prm[I_B] ** 2
    k = prm[I_FOURPIN2]
    return (b2 - 3.0 * l1 * l1) / k * d1, (b2 - 3.0 * l2 * l2) / k * d2


@njit
def force_factors(theta: float, p1: float, p2: float, prm):
    """(f_1, f_2) (m²): dF_i/dP_i, the area (3L_i² − b²)/(4πn²), or 0 where the muscle would push
    and ``tension_only`` clamps its force (then F_i does not change with P_i)."""
    l1, l2 = lengths(theta, prm)
    b2 = prm[I_B] ** 2
    k = prm[I_FOURPIN2]
    p_atm = prm[I_P_ATM]
    f1 = (3.0 * l1 * l1 - b2) / k
    f2 = (3.0 * l2 * l2 - b2) / k
    if prm[I_TENSION] != 0.0:
        if f1 * (p1 - p_atm) < 0.0:
            f1 = 0.0
        if f2 * (p2 - p_atm) < 0.0:
            f2 = 0.0
    return f1, f2


@njit
def forces(theta: float, p1: float, p2: float, prm):
    """Contraction forces (F_1, F_2) (N) from absolute muscle pressures (Pa); never negative when
    ``muscles.tension_only`` is on (a muscle below atmospheric pressure is slack)."""
    f1, f2 = force_factors(theta, p1, p2, prm)
    p_atm = prm[I_P_ATM]
    return f1 * (p1 - p_atm), f2 * (p2 - p_atm)


@njit
def lever_arms(theta: float, prm):
    """Torque arms (r_1, r_2) (m) of muscles 1 and 2: r_s·cos(φ_s ∓ θ) (thesis), or with
    ``torque_arms: energy`` −dL_1/dθ and dL_2/dθ."""
    rs = prm[I_R_S]
    phi = prm[I_PHI_S]
    if prm[I_ARMS] != 0.0:
        s1, s2 = length_slopes(theta, prm)
        return -s1, s2
    return rs * math.cos(phi - theta), rs * math.cos(phi + theta)


@njit
def lever_arm_slopes(theta: float, prm):
    """(dr_1/dθ, dr_2/dθ) (m/rad) of :func:`lever_arms`."""
    rs = prm[I_R_S]
    phi = prm[I_PHI_S]
    if prm[I_ARMS] != 0.0:
        return (rs * (2.0 * math.sin(phi - theta) - theta * math.cos(phi - theta)),
                -rs * (2.0 * math.sin(phi + theta) + theta * math.cos(phi + theta)))
    return rs * math.sin(phi - theta), -rs * math.sin(phi + theta)


@njit
def torque(theta: float, p1: float, p2: float, prm) -> float:
    """Actuating torque T_a (N·m)."""
    f1, f2 = forces(theta, p1, p2, prm)
    r1, r2 = lever_arms(theta, prm)
    return f1 * r1 - f2 * r2


@njit
def contact_velocities(theta: float, omega: float, prm):
    """Friction sliding velocities (v_1, v_2) = (r_1·θ̇, r_2·θ̇) (m/s), arms of :func:`lever_arms`."""
    r1, r2 = lever_arms(theta, prm)
    return r1 * omega, r2 * omega


@njit
def friction_torque(theta: float, ff1: float, ff2: float, prm) -> float:
    """T_f = F_f1·r_1 + F_f2·r_2 (N·m), arms of :func:`lever_arms`."""
    r1, r2 = lever_arms(theta, prm)
    return ff1 * r1 + ff2 * r2


@njit
def load_torque(theta: float, prm) -> float:
    """External load T_L(θ) (N·m), entering as I·θ̈ = … − T_L."""
    s = abs(math.sin(theta))
    if theta > 0.0:
        return -prm[I_LOAD_K] * s
    if theta < 0.0:
        return prm[I_LOAD_K] * s
    return 0.0


@njit
def load_torque_dtheta(theta: float, prm) -> float:
    """dT_L/dθ (N·m/rad); at θ = 0 the two-sided limit −m_L·g·(r_a + r_b)."""
    s = math.sin(theta)
    c = math.cos(theta)
    if theta == 0.0 or s == 0.0:
        return -prm[I_LOAD_K] * abs(c)
    st = 1.0 if theta > 0.0 else -1.0
    ss = 1.0 if s > 0.0 else -1.0
    return -st * ss * prm[I_LOAD_K] * c


@njit
def inertia(prm) -> float:
    """I = I_0 + m_L·(r_a + r_b)² (kg·m²)."""
    return prm[I_MASS]


@njit
def model_terms(theta: float, p1: float, p2: float, prm):
    """(C_1, C_2, K) of spec/control.md §6 for the muscles, derived from T_a, V_i and dV_i/dθ.

    With T_a = a_1(θ)·(P_1 − P_atm) − a_2(θ)·(P_2 − P_atm), a_i = f_i·r_i (f_i the force factor
    (3L_i² − b²)/(4πn²) of :func:`force_factors`, r_i the arm of :func:`lever_arms`), and
    dP_i/dt = nRT/V_i·ṁ_i − n·P_i/V_i·(dV_i/dθ)·θ̇, a 5/3 opening A_v (ṁ_1 = A_v·ψ_1,
    ṁ_2 = −A_v·ψ_2) gives

        dT_a/dt = A_v·(C_1·ψ_1 + C_2·ψ_2) − K·θ̇
        C_i = nRT·a_i/V_i        (thesis arms: nRT·(3L_i² − b²)·r_s·cos(φ_s ∓ θ)/(L_i·(b² − L_i²)))  (N·m/kg)
        K   = n·P_1·a_1·V_1'/V_1 − n·P_2·a_2·V_2'/V_2 − a_1'·(P_1 − P_atm) + a_2'·(P_2 − P_atm)  (N·m/rad)

    where ' is d/dθ. K·θ̇ is minus the part of dT_a/dt that does not depend on the mass flows. A
    muscle whose force is clamped at 0 (tension only) contributes nothing.
    """
    b2 = prm[I_B] ** 2
    k4 = prm[I_FOURPIN2]
    n = prm[I_N]
    nrt = prm[I_NRT]
    p_atm = prm[I_P_ATM]
    l1, l2 = lengths(theta, prm)
    s1, s2 = length_slopes(theta, prm)
    f1, f2 = force_factors(theta, p1, p2, prm)
    r1, r2 = lever_arms(theta, prm)
    dr1, dr2 = lever_arm_slopes(theta, prm)
    a1 = f1 * r1
    a2 = f2 * r2
    df1 = 6.0 * l1 * s1 / k4 if f1 != 0.0 else 0.0
    df2 = 6.0 * l2 * s2 / k4 if f2 != 0.0 else 0.0
    da1 = df1 * r1 + f1 * dr1
    da2 = df2 * r2 + f2 * dr2
    v1 = l1 * (b2 - l1 * l1) / k4
    v2 = l2 * (b2 - l2 * l2) / k4
    dv1 = (b2 - 3.0 * l1 * l1) / k4 * s1
    dv2 = (b2 - 3.0 * l2 * l2) / k4 * s2
    kk = n * p1 * a1 * dv1 / v1 - n * p2 * a2 * dv2 / v2 - da1 * (p1 - p_atm) + da2 * (p2 - p_atm)
    return nrt * a1 / v1, nrt * a2 / v2, kk
