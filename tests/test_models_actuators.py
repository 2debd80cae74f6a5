"""Cylinder and muscle geometry, forces, external loads and the controllers' model terms."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from hil.models import actuator, chambers, cylinder, muscles, orifice
from hil.models.params import plant_params

CYL = plant_params("cylinder", "5/3", 9.0).vec
MUS = plant_params("muscles", "5/3", 2.2).vec


def numdiff(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


def test_cylinder_volumes():
    v1, v2 = cylinder.volumes(-0.1515, CYL)
    assert v1 == pytest.approx(2.52e-5) and v2 == pytest.approx(2.12e-5 + 10.6e-4 * 0.303)
    v1, v2 = cylinder.volumes(0.1515, CYL)
    assert v1 == pytest.approx(2.52e-5 + 12.6e-4 * 0.303) and v2 == pytest.approx(2.12e-5)
    for x in (-0.1, 0.0, 0.07):
        d1, d2 = cylinder.volume_rates(0.3, CYL)
        assert d1 == pytest.approx(0.3 * numdiff(lambda s: cylinder.volumes(s, CYL)[0], x), rel=1e-8)
        assert d2 == pytest.approx(0.3 * numdiff(lambda s: cylinder.volumes(s, CYL)[1], x), rel=1e-8)


def test_cylinder_forces():
    assert cylinder.actuator_force(0.5e6, 0.2e6, CYL) == pytest.approx(0.5e6 * 12.6e-4 - 0.2e6 * 10.6e-4)
    # at atmospheric pressure on both sides nothing pushes the piston
    assert cylinder.applied_force(0.0, 0.1e6, 0.1e6, CYL) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("prm, load, dload, xs", [
    (CYL, cylinder.load_force, cylinder.load_force_dx, (-0.15, -0.05, 0.02, 0.15)),
    (MUS, muscles.load_torque, muscles.load_torque_dtheta, (-0.2, -0.05, 0.03, 0.2)),
])
def test_load_assists_away_from_middle_and_resists_back(prm, load, dload, xs):
    for x in xs:
        for v in (0.1, -0.1):
            power = -load(x, prm) * v  # the load enters as M·a = … − F_L
            away = (x > 0) == (v > 0)
            assert (power > 0) if away else (power < 0), (x, v)
        assert dload(x, prm) == pytest.approx(numdiff(lambda s: load(s, prm), x), rel=1e-6)
    assert load(0.0, prm) == 0.0
    assert dload(0.0, prm) == pytest.approx((load(1e-7, prm) - load(-1e-7, prm)) / 2e-7, rel=1e-6)


def test_cylinder_load_value():
    x = 0.1
    expected = 9.0 * 9.81 * 0.41 / 0.77 * abs(math.sin(x / 0.41) * math.cos(0.2618 + x / 0.41))
    assert cylinder.load_force(x, CYL) == pytest.approx(-expected) and cylinder.load_force(-x, CYL) > 0


def test_cylinder_model_terms_reproduce_the_force_rate():
    """dF_a/dt = A_v·(C_1·ψ_1 + C_2·ψ_2) − K·v for a 5/3 opening, from the chamber equations."""
    for x, v, p1, p2, av in ((0.05, 0.2, 0.45e6, 0.25e6, 1e-5), (-0.12, -0.4, 0.2e6, 0.5e6, -2e-5)):
        v1, v2 = cylinder.volumes(x, CYL)
        dv1, dv2 = cylinder.volume_rates(v, CYL)
        if av >= 0:
            psi1, psi2 = orifice.psi(0.6e6, p1, CYL), orifice.psi(p2, 0.1e6, CYL)
        else:
            psi1, psi2 = orifice.psi(p1, 0.1e6, CYL), orifice.psi(0.6e6, p2, CYL)
        dp1 = chambers.pressure_rate(p1, v1, dv1, av * psi1, CYL)
        dp2 = chambers.pressure_rate(p2, v2, dv2, -av * psi2, CYL)
        c1, c2, k = cylinder.model_terms(x, p1, p2, CYL)
        assert 12.6e-4 * dp1 - 10.6e-4 * dp2 == pytest.approx(av * (c1 * psi1 + c2 * psi2) - k * v, rel=1e-12)
        assert c1 == pytest.approx(1.4 * 287 * 300 * 12.6e-4 / v1)


def test_muscle_geometry_rates_are_derivatives():
    for th in (-0.18, 0.0, 0.11):
        l1, l2 = muscles.length_rates(th, 1.0, MUS)
        assert l1 == pytest.approx(numdiff(lambda s: muscles.lengths(s, MUS)[0], th), rel=1e-7)
        assert l2 == pytest.approx(numdiff(lambda s: muscles.lengths(s, MUS)[1], th), rel=1e-7)
        d1, d2 = muscles.volume_rates(th, -0.7, MUS)
        assert d1 == pytest.approx(-0.7 * numdiff(lambda s: muscles.volumes(s, MUS)[0], th), rel=1e-7)
        assert d2 == pytest.approx(-0.7 * numdiff(lambda s: muscles.volumes(s, MUS)[1], th), rel=1e-7)
    # at θ = 0 both muscles have their rest length and the Chou–Hannaford volume
    v1, v2 = muscles.volumes(0.0, MUS)
    assert v1 == v2 == pytest.approx(0.238 * (0.387**2 - 0.238**2) / (4 * math.pi * 4))


def test_muscle_force_is_virtual_work_and_zero_at_3L2_eq_b2():
    b = 0.387
    th0 = brentq(lambda th: muscles.lengths(th, MUS)[0] - b / math.sqrt(3), 0.0, 0.6)
    assert muscles.forces(th0, 0.5e6, 0.5e6, MUS)[0] == pytest.approx(0.0, abs=1e-9)
    for th in (-0.15, 0.0, 0.1):
        f1, f2 = muscles.forces(th, 0.45e6, 0.3e6, MUS)
        for f, i, p in ((f1, 0, 0.45e6), (f2, 1, 0.3e6)):
            length = muscles.lengths(th, MUS)[i]
            dv_dl = numdiff(lambda ll: ll * (b * b - ll * ll) / (16 * math.pi), length)
            assert f == pytest.approx(-(p - 0.1e6) * dv_dl, rel=1e-7)  # F = −(P − P_atm)·dV/dL
            assert f > 0


def test_muscle_torque_signs():
    assert muscles.torque(0.0, 0.4e6, 0.3e6, MUS) > 0  # muscle 1 pulls the shaft positive
    assert muscles.torque(0.0, 0.3e6, 0.4e6, MUS) < 0
    assert muscles.torque(0.0, 0.35e6, 0.35e6, MUS) == 0.0
    r1, r2 = muscles.lever_arms(0.1, MUS)
    f1, f2 = muscles.forces(0.1, 0.4e6, 0.3e6, MUS)
    assert muscles.torque(0.1, 0.4e6, 0.3e6, MUS) == pytest.approx(f1 * r1 - f2 * r2)
    assert muscles.friction_torque(0.1, 2.0, 3.0, MUS) == pytest.approx(2.0 * r1 + 3.0 * r2)
    assert muscles.contact_velocities(0.1, 2.0, MUS) == pytest.approx((2.0 * r1, 2.0 * r2))


@pytest.mark.parametrize("th, om, p1, p2, av", [(0.05, 0.3, 0.45e6, 0.25e6, 1e-5), (-0.17, -0.6, 0.2e6, 0.5e6, -2e-5),
                                               (0.0, 0.0, 0.35e6, 0.35e6, 5e-6)])
def test_muscle_model_terms_reproduce_the_torque_rate(th, om, p1, p2, av):
    """dT_a/dt = A_v·(C_1·ψ_1 + C_2·ψ_2) − K·θ̇, checked against a numerical derivative of T_a."""
    v1, v2 = muscles.volumes(th, MUS)
    dv1, dv2 = muscles.volume_rates(th, om, MUS)
    if av >= 0:
        psi1, psi2 = orifice.psi(0.6e6, p1, MUS), orifice.psi(p2, 0.1e6, MUS)
    else:
        psi1, psi2 = orifice.psi(p1, 0.1e6, MUS), orifice.psi(0.6e6, p2, MUS)
    dp1 = chambers.pressure_rate(p1, v1, dv1, av * psi1, MUS)
    dp2 = chambers.pressure_rate(p2, v2, dv2, -av * psi2, MUS)
    dt = 1e-7
    rate = (muscles.torque(th + om * dt, p1 + dp1 * dt, p2 + dp2 * dt, MUS)
            - muscles.torque(th - om * dt, p1 - dp1 * dt, p2 - dp2 * dt, MUS)) / (2 * dt)
    c1, c2, k = muscles.model_terms(th, p1, p2, MUS)
    assert av * (c1 * psi1 + c2 * psi2) - k * om == pytest.approx(rate, rel=1e-6, abs=1e-6)
    # C_i as control.md §6 writes it
    l1, l2 = muscles.lengths(th, MUS)
    grt = 1.4 * 287 * 300
    assert c1 == pytest.approx(grt * (3 * l1**2 - 0.387**2) * 0.0762 * math.cos(0.8727 - th) / (l1 * (0.387**2 - l1**2)))
    assert c2 == pytest.approx(grt * (3 * l2**2 - 0.387**2) * 0.0762 * math.cos(0.8727 + th) / (l2 * (0.387**2 - l2**2)))


def test_actuator_dispatch_matches_modules():
    assert actuator.actuation(0.02, 0.4e6, 0.3e6, CYL) == cylinder.actuator_force(0.4e6, 0.3e6, CYL)
    assert actuator.actuation(0.02, 0.4e6, 0.3e6, MUS) == muscles.torque(0.02, 0.4e6, 0.3e6, MUS)
    assert actuator.atm_offset(CYL) == pytest.approx(0.1e6 * 2e-4) and actuator.atm_offset(MUS) == 0.0
    assert actuator.external_load(0.1, MUS) == muscles.load_torque(0.1, MUS)
    assert actuator.external_load_dx(0.1, CYL) == cylinder.load_force_dx(0.1, CYL)
    # the same function through the dispatch; compiled inline there, it may round differently in the last bit
    assert actuator.model_terms(0.1, 0.4e6, 0.3e6, MUS) == pytest.approx(muscles.model_terms(0.1, 0.4e6, 0.3e6, MUS), rel=1e-14)
    assert actuator.volumes(0.1, CYL) == cylinder.volumes(0.1, CYL)
    assert actuator.volume_rates(0.1, 0.2, MUS) == muscles.volume_rates(0.1, 0.2, MUS)
    assert actuator.inertia(MUS) == pytest.approx(1.3 + 2.2 * 0.77**2)
    assert np.isfinite(actuator.inertia(CYL))
