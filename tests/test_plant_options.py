"""The options beyond the thesis's model (docs/plant.md, "Options"): each does what it says, and
each default is what docs/plant.md argues for."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hil.errors import ConfigError
from hil.models import cylinder, muscles
from hil.models.params import plant_params
from hil.models.valve_timing import CommandTiming
from hil.models.valves import valve_supply_pressure
from rigsim.true_plant import Plant

DT = 1e-3


def test_defaults():
    p = plant_params("cylinder", "5/3", 9.0)
    assert p.beam.load_mass_basis == "external" and p.friction.stop_release is True
    assert (p.valve.dead_time, p.valve.open_delay, p.valve.close_delay, p.valve.min_on_time) == (0, 0, 0, 0)
    assert p.gas.line_resistance == 0.0 and (p.sensors.pressure_delay, p.sensors.encoder_delay) == (0, 0)
    m = plant_params("muscles", "5/3", 2.2)
    assert m.muscles.torque_arms == "thesis" and m.muscles.tension_only is True


@pytest.mark.parametrize("overrides, message", [
    ({"beam": {"load_mass_basis": "half"}}, "plant.beam.load_mass_basis: must be one of external, total, got 'half'"),
    ({"friction": {"stop_release": "yes"}}, "plant.friction.stop_release: must be true or false, got 'yes'"),
    ({"valve": {"min_on_time": 0.004, "open_delay": 0.002}},
     "plant.valve.min_on_time: must be <= dead_time + open_delay (0.002 s)"),
    ({"valve": {"dead_time": -1e-3}}, "plant.valve.dead_time: must be >= 0"),
    ({"sensors": {"encoder_lag": 1e-3}}, "plant.sensors.encoder_lag: unknown parameter; allowed: encoder_delay, "
                                         "pressure_delay"),
])
def test_bad_options_name_the_key(overrides, message):
    with pytest.raises(ConfigError) as exc:
        plant_params("cylinder", "5/3", 9.0, overrides)
    assert str(exc.value).startswith(message)


def test_total_load_basis_is_for_the_cylinder_only():
    with pytest.raises(ConfigError, match="plant.beam.load_mass_basis: the muscles' load"):
        plant_params("muscles", "5/3", 2.2, {"beam": {"load_mass_basis": "total"}})


def test_load_of_the_total_mass():
    """Thesis eq. 3.47 with M = M_p + m_L: 15/9 of the spec's F_L at every position, and a load
    even with nothing on the beam."""
    ext = plant_params("cylinder", "5/3", 9.0).vec
    tot = plant_params("cylinder", "5/3", 9.0, {"beam": {"load_mass_basis": "total"}}).vec
    for x in (-0.1, -0.02, 0.05, 0.14):
        assert cylinder.load_force(x, tot) == pytest.approx(15.0 / 9.0 * cylinder.load_force(x, ext), rel=1e-12)
        assert cylinder.load_force_dx(x, tot) == pytest.approx(15.0 / 9.0 * cylinder.load_force_dx(x, ext), rel=1e-12)
    empty = plant_params("cylinder", "5/3", 0.0, {"beam": {"load_mass_basis": "total"}}).vec
    # 6 kg · g · r_b/(r_a + r_b) · |sin(x/r_b)·cos(phi_p + x/r_b)| at x = 0.1 m
    h = abs(math.sin(0.1 / 0.41) * math.cos(0.2618 + 0.1 / 0.41))
    assert cylinder.load_force(0.1, empty) == pytest.approx(-6.0 * 9.81 * 0.41 / 0.77 * h, rel=1e-12)


def test_energy_arms_are_the_length_slopes_and_the_thesis_arms_are_not():
    thesis = plant_params("muscles", "5/3", 2.2).vec
    energy = plant_params("muscles", "5/3", 2.2, {"muscles": {"torque_arms": "energy"}}).vec
    for th in (-0.2, -0.1, 0.0, 0.1, 0.2):
        e = 1e-7
        (l1a, l2a), (l1b, l2b) = muscles.lengths(th - e, energy), muscles.lengths(th + e, energy)
        r1, r2 = muscles.lever_arms(th, energy)
        assert r1 == pytest.approx(-(l1b - l1a) / (2 * e), rel=1e-6)
        assert r2 == pytest.approx((l2b - l2a) / (2 * e), rel=1e-6)
        d1, d2 = muscles.lever_arm_slopes(th, energy)
        (r1a, r2a), (r1b, r2b) = muscles.lever_arms(th - e, energy), muscles.lever_arms(th + e, energy)
        assert d1 == pytest.approx((r1b - r1a) / (2 * e), rel=1e-5, abs=1e-9)
        assert d2 == pytest.approx((r2b - r2a) / (2 * e), rel=1e-5, abs=1e-9)
    # docs/plant.md: the thesis's arms against the energy-consistent ones at 0.1 and 0.2 rad
    t1, t2 = muscles.lever_arms(0.2, thesis)
    e1, e2 = muscles.lever_arms(0.2, energy)
    assert (t1 / e1 - 1.0, t2 / e2 - 1.0) == pytest.approx((-0.137, 0.582), abs=1e-3)


def test_energy_arms_conserve_energy():
    """Valves shut, friction and load off: with the energy-consistent arms the shaft's kinetic energy
    plus the gas's internal energy and the atmosphere's work stay constant; with the thesis's
    arms they do not (the model's known defect, docs/plant.md)."""
    drift = {}
    for arms in ("energy", "thesis"):
        p = plant_params("muscles", "5/3", 0.0, {"muscles": {"torque_arms": arms}, "friction": {"model": "none"}})
        plant = Plant(p, p0=0.35e6)
        plant._y[2] = 0.45e6  # muscle 1 above muscle 2: the shaft swings
        n = p.n_poly
        energy = []
        for _ in range(400):
            plant.advance(0.0, DT)
            s = plant.truth()
            v1, v2 = muscles.volumes(s["x"], p.vec)
            gas = (s["p1"] * v1 + s["p2"] * v2) / (n - 1.0) + p.gas.P_atm * (v1 + v2)
            energy.append(0.5 * p.inertia * s["v"] ** 2 + gas)
        e = np.array(energy)
        drift[arms] = float(np.ptp(e)) / (0.5 * p.inertia * max(plant.truth()["v"] ** 2, 1e-6) + 1e-3)
    assert drift["energy"] < 1e-4
    assert drift["thesis"] > 1e3 * drift["energy"]


def test_a_muscle_cannot_push():
    p = plant_params("muscles", "5/3", 2.2).vec
    pushing = plant_params("muscles", "5/3", 2.2, {"muscles": {"tension_only": False}}).vec
    f1, f2 = muscles.forces(0.05, 0.08e6, 0.3e6, p)
    assert f1 == 0.0 and f2 > 0.0
    g1, g2 = muscles.forces(0.05, 0.08e6, 0.3e6, pushing)
    assert g1 < 0.0 and g2 == f2
    # and the model terms know it: no torque from muscle 1's flow while it is slack
    c1, c2, _ = muscles.model_terms(0.05, 0.08e6, 0.3e6, p)
    assert c1 == 0.0 and c2 > 0.0


def pressed_on_the_stop(stop_release: bool):
    """Drive the piston into the +L/2 stop, then vent chamber 1 slowly: the net force into the stop
    falls through the friction level towards 0. Returns (applied force F_0, x) per tick."""
    p = plant_params("cylinder", "5/3", 0.0, {"friction": {"stop_release": stop_release}})
    plant = Plant(p, p0=0.35e6)
    for _ in range(800):
        plant.advance(1.5, DT)
    assert plant.held == 1
    out = []
    for _ in range(1500):
        plant.advance(-0.12, DT)
        s = plant.truth()
        out.append((s["applied"], s["x"], s["z1"]))
    return np.array(out)


def test_a_piston_pressed_on_a_stop_stays_there():
    """While the pressures press it into the stop (F_0 > 0) it stays; the frozen bristle state of
    the old behaviour pulled it off while F_0 was still pressing (the bristle force exceeded F_0)."""
    new = pressed_on_the_stop(True)
    pressing = new[:, 0] > 0.0
    assert pressing.sum() > 100 and (~pressing).sum() > 10  # the force does fall through 0 in the run
    assert np.all(new[pressing, 1] == 0.1515)
    assert np.all(new[pressing, 2] == 0.0)  # relaxed bristles
    old = pressed_on_the_stop(False)
    left = (old[:, 0] > 0.0) & (old[:, 1] < 0.1515)
    assert left.any()  # the defect this option removes


def test_command_timing_delays_and_drops():
    class V:
        dead_time, open_delay, close_delay, min_on_time = 1e-3, 2e-3, 0.5e-3, 3e-3

    t = CommandTiming(V, 1)
    h = 1e-4
    seen = []
    commands = [0.0] * 5 + [5.0] * 2 + [0.0] * 10 + [5.0] * 6 + [0.0] * 10  # a 2 ms and a 6 ms pulse
    for k, u in enumerate(commands):
        t.command(k * DT, [u])
        for n, (value,) in t.pieces(k * DT, 10, h):
            seen += [value] * n
    seen = np.array(seen)
    assert t.dropped == 1  # the 2 ms pulse is shorter than the 3 ms minimum on-time
    on = np.flatnonzero(seen)
    # the 6 ms pulse, written at 17 ms and ended at 23 ms, acts from 17 + 1 + 2 ms to 23 + 1 + 0.5 ms
    assert on[0] * h == pytest.approx(0.020) and (on[-1] + 1) * h == pytest.approx(0.0245)
    assert len(on) == 45


def test_dead_time_shifts_the_response():
    """A command written 3 ms earlier to a valve with 3 ms dead time moves the plant exactly as the
    same command, undelayed, 3 ms later (the plant drifts from rest meanwhile: 50 N of unbalanced
    pressure force at equal pressures)."""
    base = Plant(plant_params("cylinder", "5/3", 9.0))
    late = Plant(plant_params("cylinder", "5/3", 9.0, {"valve": {"dead_time": 3e-3}}))
    for k in range(300):
        base.advance(2.0 if k >= 10 else 0.0, DT)
        late.advance(2.0 if k >= 7 else 0.0, DT)
        assert late.truth()["x"] == base.truth()["x"]
    assert base.truth()["x"] > 0.01


def test_supply_line_drop_grows_with_the_flow():
    p = plant_params("cylinder", "5/3", 9.0, {"gas": {"line_resistance": 7e6}})
    xv_full, xv_half = np.array([1.25e-3, 0, 0, 0]), np.array([0.6e-3, 0, 0, 0])
    v1, v2 = cylinder.volumes(0.0, p.vec)
    full = valve_supply_pressure(xv_full, 0.2e6, 0.4e6, v1, v2, 0.6e6, p.vec)
    half = valve_supply_pressure(xv_half, 0.2e6, 0.4e6, v1, v2, 0.6e6, p.vec)
    shut = valve_supply_pressure(np.zeros(4), 0.2e6, 0.4e6, v1, v2, 0.6e6, p.vec)
    assert shut == 0.6e6
    # choked into chamber 1: drop = R·A·C_d·Psi_k·P_v, so P_v = P_s/(1 + R·A·C_d·Psi_k)
    k = 22.6e-3 * 0.18 * math.sqrt(1.4 / 287.0 * (2.0 / 2.4) ** 6) / math.sqrt(300.0)
    for xv, got in ((1.25e-3, full), (0.6e-3, half)):
        assert got == pytest.approx(0.6e6 / (1.0 + 7e6 * xv * k), rel=1e-4)
    assert 0.6e6 - full > 0.6e6 - half > 0.0


def test_sensor_latency_on_the_board():
    """The transducers and the encoder report what the plant did that long ago."""
    from hil.config.rig import load_rig
    from rigsim.board import VirtualBoard

    rig = load_rig("configs/rigs/cylinder.yaml")
    fresh = VirtualBoard(rig, seed=1)
    late_rig = load_rig("configs/rigs/cylinder.yaml",
                        overrides={"plant": {"sensors": {"pressure_delay": 2.5e-3, "encoder_delay": 2e-3}}})
    late = VirtualBoard(late_rig, seed=1)
    pa, pb, ca, cb = [], [], [], []
    for k in range(400):
        for b in (fresh, late):
            b.set_outputs({"valve1/command_v": 5.0 + (2.0 if k >= 20 else 0.0)})
            b.step()
        pa.append(fresh.latest.analog["chamber1/pressure_v"])
        pb.append(late.latest.analog["chamber1/pressure_v"])
        ca.append(fresh.latest.encoders["encoder"].counts)
        cb.append(late.latest.encoders["encoder"].counts)
    pa, pb = np.array(pa), np.array(pb)
    # 2.5 ms late: halfway between the fresh board's samples 2 and 3 ticks earlier (noise apart)
    as_delayed = np.abs(pb[50:] - 0.5 * (pa[47:-3] + pa[48:-2])).mean()
    as_fresh = np.abs(pb[50:] - pa[50:]).mean()
    assert as_delayed < 0.25 * as_fresh
    # the count changes 2 ms later
    first = lambda c: int(np.flatnonzero(np.array(c) != c[0])[0])
    assert first(cb) - first(ca) == 2


def test_supply_line_integrates_like_the_finer_substep():
    """With the line drop on, the plant at its 0.1 ms substep against the same plant at 0.025 ms
    (the quasi-static line has no state of its own; the step's error is what remains). Measured:
    2.1 µm and 140 Pa (without the line 0.09 µm and 4.6 Pa): the line's error falls only about
    linearly with the step where a chamber sits at the dropping supply. Bounds: 1/200 of an
    encoder count (2.15 mm) and the transducer noise (200 Pa)."""
    p = plant_params("cylinder", "5/3", 9.0, {"gas": {"line_resistance": 7e6}})
    runs = []
    for h in (1e-4, 2.5e-5):
        plant = Plant(p, substep=h)
        xs = []
        for k in range(1200):
            plant.advance(3.0 if k < 600 else -2.0, DT)
            s = plant.truth()
            xs.append((s["x"], s["p1"], s["p2"]))
        runs.append(np.array(xs))
    assert np.abs(runs[0][:, 0] - runs[1][:, 0]).max() < 1e-5
    assert np.abs(runs[0][:, 1:] - runs[1][:, 1:]).max() < 200.0
    stiff = Plant(plant_params("cylinder", "5/3", 9.0))
    for k in range(1200):
        stiff.advance(3.0 if k < 600 else -2.0, DT)
    assert abs(stiff.truth()["x"] - runs[0][-1, 0]) > 1e-3  # and the drop does change the motion
