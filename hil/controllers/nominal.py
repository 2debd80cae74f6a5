"""The model-based laws' view of the plant: the terms of spec/control.md §6–7 from hil.models.

Everything here is evaluated with the controller's *nominal* parameters (``ctx.model``: the rig's
parameters with ``controller.model.*`` overrides), never the emulator's. The physics is the one
of :mod:`hil.models`; this module only assembles what the control laws need from it:

- actuation F_a = P_1·A_1 − P_2·A_2 (N) or T_a (N·m), the atmospheric offset P_atm·A_r, the
  external load F_L / T_L and its rate dF_L/dt = F_L'(x)·ẋ (all entering M·ẍ = F_a − P_atm·A_r
  − F_f − F_L);
- the force-balance acceleration ẍ = (F_a − P_atm·A_r − F̂_f − F_L)/M from measured pressures
  and a friction estimate F̂_f (:meth:`NominalModel.acceleration`);
- C_1, C_2, K with dF_a/dt = A_v·(C_1·ψ_1 + C_2·ψ_2) − K·ẋ for a 5/3 opening A_v (m², signed);
- ψ_1, ψ_2: Ψ of the flow paths that the sign of A_v opens (:meth:`NominalModel.flow_paths`);
- the sign-consistent flow gain: since C_1·ψ_1 + C_2·ψ_2 > 0 for either sign, A_v has the sign
  of the numerator of the law, so the numerator picks the paths (:meth:`NominalModel.flow_gain`);
- the friction contacts: the cylinder has one contact sliding at ẋ with unit arm; each muscle i
  slides at v_i = a_i·θ̇ with arm a_i = r_s·cos(φ_s ∓ θ) and contributes a_i·F_fi to the torque;
- u = A_v/(w·k_v) (V): the spool lag is neglected, x_v = k_v·u (thesis 5.17–5.19).

Units: x in m (cylinder) or rad (muscles), "force" N or N·m, "mass" M in kg or I in kg·m².
The PWM circuits use the same flow paths (the 3/2 and 2/2 distributions open supply → 1 and
2 → exhaust for u ≥ 0, and the reverse for u < 0), with their own w and k_v.
"""

from __future__ import annotations

import math

from hil.models import actuator as _act
from hil.models import muscles as _mus
from hil.models.friction import lugre_g, lugre_g_dv, sm, sm_dv
from hil.models.orifice import psi
from hil.models.params import I_PSI_K, PlantParams

__all__ = ["NominalModel", "FLOW_GAIN_FLOOR"]

#: lower bound of C_1·ψ_1 + C_2·ψ_2 as a fraction of (C_1 + C_2)·Ψ_choked(P_s): where no air can
#: flow on the chosen paths (a chamber at the supply pressure, the other at the exhaust) the law
#: asks for a large opening of the right sign instead of dividing by zero
FLOW_GAIN_FLOOR = 1e-3


class NominalModel:
    """The nominal plant of one controller (built once from ``ctx.model``)."""

    def __init__(self, params: PlantParams) -> None:
        if params is None:
            raise ValueError("a model-based law needs the controller's nominal PlantParams (ctx.model)")
        self.params = params
        self.prm = params.vec
        self.actuator = params.actuator
        self.is_cylinder = params.actuator == "cylinder"
        self.mass = params.inertia  # M (kg) or I (kg·m²)
        self.p_s = params.gas.P_s
        self.p_atm = params.gas.P_atm
        self.atm = float(_act.atm_offset(self.prm))  # P_atm·A_r (N) or 0
        self.w = params.valve.w
        self.k_v = params.valve.k_v
        self.volts_per_area = 1.0 / (self.w * self.k_v)  # V/m²
        self.n_contacts = 1 if self.is_cylinder else 2
        f = params.friction
        self.sigma_0, self.sigma_1, self.sigma_2 = f.sigma_0, f.sigma_1, f.sigma_2
        self.F_s, self.F_c, self.v_s = f.F_s, f.F_c, f.v_s
        self._psi_choked_supply = params.valve.C_d * self.p_s * float(self.prm[I_PSI_K])
        # the floor's scale where both C_i vanish (two slack muscles below P_atm, tension only)
        c1, c2, _ = _act.model_terms(0.0, self.p_s, self.p_s, self.prm)
        self._c_slack = abs(float(c1)) + abs(float(c2))

    # -- mechanics ------------------------------------------------------------------------
    def actuation(self, x: float, p1: float, p2: float) -> float:
        """F_a = P_1·A_1 − P_2·A_2 (N), or T_a (N·m)."""
        return float(_act.actuation(x, p1, p2, self.prm))

    def load(self, x: float) -> float:
        """F_L (N) or T_L (N·m), entering the motion with a minus sign."""
        return float(_act.external_load(x, self.prm))

    def load_rate(self, x: float, v: float) -> float:
        """dF_L/dt = F_L'(x)·ẋ (N/s or N·m/s)."""
        return float(_act.external_load_dx(x, self.prm)) * v

    def acceleration(self, x: float, p1: float, p2: float, friction: float) -> float:
        """Force balance ẍ = (F_a − P_atm·A_r − F̂_f − F_L)/M (m/s² or rad/s²) with measured
        pressures and the friction estimate ``friction`` (N or N·m)."""
        return (self.actuation(x, p1, p2) - self.atm - friction - self.load(x)) / self.mass

    # -- pneumatics -----------------------------------------------------------------------
    def terms(self, x: float, p1: float, p2: float) -> tuple[float, float, float]:
        """(C_1, C_2, K): dF_a/dt = A_v·(C_1·ψ_1 + C_2·ψ_2) − K·ẋ (spec control.md §6)."""
        c1, c2, k = _act.model_terms(x, p1, p2, self.prm)
        return float(c1), float(c2), float(k)

    def flow_paths(self, positive: bool, p1: float, p2: float) -> tuple[float, float]:
        """(ψ_1, ψ_2) (kg/(s·m²)) of the paths an opening of that sign uses.

        A_v ≥ 0: supply → 1 and 2 → exhaust, ψ_1 = Ψ(P_s, P_1), ψ_2 = Ψ(P_2, P_atm);
        A_v < 0: 1 → exhaust and supply → 2, ψ_1 = Ψ(P_1, P_atm), ψ_2 = Ψ(P_s, P_2).
        Both are ≥ 0; with ṁ_1 = A_v·ψ_1 and ṁ_2 = −A_v·ψ_2 either sign of A_v is covered.
        """
        prm = self.prm
        if positive:
            return float(psi(self.p_s, p1, prm)), float(psi(p2, self.p_atm, prm))
        return float(psi(p1, self.p_atm, prm)), float(psi(self.p_s, p2, prm))

    def flow_gain(self, numerator: float, x: float, p1: float, p2: float,
                  c1: float | None = None, c2: float | None = None) -> tuple[float, float, float]:
        """(C_1·ψ_1 + C_2·ψ_2, ψ_1, ψ_2) with the paths chosen by the sign of ``numerator``.

        The gain is floored at :data:`FLOW_GAIN_FLOOR`·(C_1 + C_2)·Ψ_choked(P_s) (> 0; where both
        C_i are 0, two slack muscles, the C_i at mid-position with both at P_s stand in), so
        ``numerator / gain`` always has the numerator's sign. Pass C_1, C_2 if already computed.
        """
        if c1 is None or c2 is None:
            c1, c2, _ = self.terms(x, p1, p2)
        psi1, psi2 = self.flow_paths(numerator >= 0.0, p1, p2)
        gain = c1 * psi1 + c2 * psi2
        scale = abs(c1) + abs(c2)
        floor = FLOW_GAIN_FLOOR * (scale if scale > 0.0 else self._c_slack) * self._psi_choked_supply
        return (gain if gain > floor else floor), psi1, psi2

    def command(self, area: float) -> float:
        """Valve command u = A_v/(w·k_v) (V) for a signed opening A_v (m²)."""
        return area * self.volts_per_area

    # -- friction contacts ------------------------------------------------------------------
    def contact_arms(self, x: float, v: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """((a_i), (da_i/dt)): contact i slides at v_i = a_i·ẋ and adds a_i·F_fi to the friction.

        Cylinder: one contact, a = 1. Muscles: the model's torque arms (:func:`hil.models.muscles.lever_arms`;
        thesis: a_1 = r_s·cos(φ_s − θ), a_2 = r_s·cos(φ_s + θ) (m), da_1/dt = r_s·sin(φ_s − θ)·θ̇,
        da_2/dt = −r_s·sin(φ_s + θ)·θ̇ (m/s)).
        """
        if self.is_cylinder:
            return (1.0,), (0.0,)
        a1, a2 = _mus.lever_arms(x, self.prm)
        d1, d2 = _mus.lever_arm_slopes(x, self.prm)
        return (float(a1), float(a2)), (float(d1) * v, float(d2) * v)

    def lugre_g(self, v: float) -> float:
        """LuGre g(v) (m) of the nominal friction parameters."""
        return float(lugre_g(v, self.prm))

    def rho(self, v: float, k_sm: float) -> tuple[float, float]:
        """(ρ, dρ/dv): ρ = sm(v)/g(v) (1/s), the |v|/g(v) of LuGre with |v| smoothed; dρ/dv in 1/m."""
        g = float(lugre_g(v, self.prm))
        s = float(sm(v, k_sm))
        return s / g, (float(sm_dv(v, k_sm)) * g - s * float(lugre_g_dv(v, self.prm))) / (g * g)

    def static_friction(self, v: float, k_sm: float) -> tuple[float, float]:
        """(F̂_f, dF̂_f/dv) of one contact sliding at ``v`` (m/s): the steady-sliding LuGre force
        of the nominal parameters with the sign smoothed,
        (F_c + (F_s − F_c)·exp(−(v/v_s)²))·(2/π)·atan(k_sm·v) + σ_2·v (N)."""
        q = v / self.v_s
        e = math.exp(-q * q)
        level = self.F_c + (self.F_s - self.F_c) * e
        dlevel = -2.0 * v / (self.v_s * self.v_s) * (self.F_s - self.F_c) * e
        kv = k_sm * v
        sgn = 2.0 / math.pi * math.atan(kv)
        dsgn = 2.0 / math.pi * k_sm / (1.0 + kv * kv)
        return level * sgn + self.sigma_2 * v, dlevel * sgn + level * dsgn + self.sigma_2

    def static_friction_total(self, x: float, v: float, a: float, k_sm: float) -> tuple[float, float]:
        """(F̂_f, dF̂_f/dt) of :meth:`static_friction` over all contacts, in the actuator's force
        unit; ``a`` is the acceleration used for the time derivative."""
        arms, darms = self.contact_arms(x, v)
        total = 0.0
        rate = 0.0
        for ai, dai in zip(arms, darms):
            vi = ai * v
            f, df = self.static_friction(vi, k_sm)
            total += ai * f
            rate += dai * f + ai * df * (dai * v + ai * a)
        return total, rate
