"""Parameter defaults (spec/plant.md Table 4.1, corrected), overrides and their error messages."""

import math

import pytest

from hil.errors import ConfigError
from hil.models import params as P
from hil.models.params import parameter_table, plant_params


def test_defaults_are_table_4_1():
    p = plant_params("cylinder", "5/3", 9.0)
    c, g, v, b, f = p.cylinder, p.gas, p.valve, p.beam, p.friction
    assert (c.M_p, c.A_1, c.A_2, c.V_01, c.V_02, c.L, c.phi_p) == (6.0, 12.6e-4, 10.6e-4, 2.52e-5, 2.12e-5, 0.303, 0.2618)
    assert (b.r_a, b.r_b, b.g) == (0.36, 0.41, 9.81)
    assert (g.P_s, g.P_atm, g.R, g.T, g.gamma, g.P_cr) == (0.6e6, 0.1e6, 287.0, 300.0, 1.4, 0.528)
    assert (v.w, v.k_v, v.C_d, v.tau, v.u_max) == (22.6e-3, 0.25e-3, 0.18, 0.0042, 5.0)
    assert (f.model, f.sigma_0, f.sigma_1, f.sigma_2, f.v_s, f.F_s, f.F_c) == ("lugre", 3000.0, 93.13, 40.0, 0.02, 38.5, 32.9)
    m = plant_params("muscles", "3/2", 2.2)
    mu, v, f = m.muscles, m.valve, m.friction
    assert (mu.I_0, mu.L_0, mu.b, mu.n, mu.r_s, mu.phi_s, mu.theta_max) == (1.3, 0.238, 0.387, 2.0, 0.0762, 0.8727, 0.2)
    assert (v.w, v.k_v, v.C_d, v.tau) == (22.6e-3, 0.32e-3, 0.2, 0.0189)
    assert (f.sigma_0, f.sigma_1, f.sigma_2, f.F_s, f.F_c) == (10000.0, 93.13, 15.0, 10.0, 20.0)
    assert plant_params("cylinder", "2/2", 9.0).valve.k_v == 0.32e-3


def test_non_idealities_are_off_by_default():
    p = plant_params("cylinder", "5/3", 9.0)
    assert p.valve.deadband == 0.0 and p.valve.leak_area == 0.0
    assert p.gas.ripple_amp == 0.0 and p.gas.n_poly is None and p.n_poly == 1.4


def test_derived_values():
    p = plant_params("cylinder", "5/3", 9.0)
    assert p.inertia == 15.0 and p.stop == 0.1515 and p.coordinate_scale == pytest.approx(1 / 0.41)
    assert p.n_valves == 1 and plant_params("cylinder", "2/2", 9.0).n_valves == 4
    m = plant_params("muscles", "5/3", 2.2)
    assert m.inertia == pytest.approx(1.3 + 2.2 * 0.77**2) and m.stop == 0.2 and m.coordinate_scale == 1.0
    assert p.vec[P.I_P_S] == 0.6e6 and p.vec[P.I_A_R] == pytest.approx(2.0e-4)
    assert p.vec[P.I_LOAD_K] == pytest.approx(9.0 * 9.81 * 0.41 / 0.77)


def test_overrides_apply_and_are_recorded():
    p = plant_params("cylinder", "5/3", 9.0, {"cylinder": {"M_p": 6.5}, "friction": {"model": "karnopp"},
                                               "gas": {"P_s": "5.5e5", "n_poly": 1.2}})
    assert p.cylinder.M_p == 6.5 and p.inertia == 15.5
    assert p.gas.P_s == 5.5e5 and p.vec[P.I_P_S] == 5.5e5  # numeric text (YAML 1.1 reads 5.5e5 as text)
    assert p.friction.model == "karnopp" and p.vec[P.I_FR_MODEL] == P.FR_KARNOPP
    assert p.n_poly == 1.2 and p.vec[P.I_NRT] == pytest.approx(1.2 * 287 * 300)
    d = p.as_dict()
    assert d["cylinder"]["M_p"] == 6.5 and "muscles" not in d
    q = p.with_overrides({"gas": {"P_s": 0.7e6}}, load_mass=16.0)
    assert q.gas.P_s == 0.7e6 and q.cylinder.M_p == 6.5 and q.load_mass == 16.0 and p.gas.P_s == 5.5e5


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"cylinder": {"M_pp": 6.5}}, "plant.cylinder.M_pp: unknown parameter; allowed: A_1, A_2, L, M_p, V_01, V_02, phi_p"),
        ({"gas": {"T": -3}}, "plant.gas.T: must be > 0, got -3"),
        ({"gas": {"P_cr": 1.0}}, "plant.gas.P_cr: must be < 1, got 1.0"),
        ({"gas": {"T": True}}, "plant.gas.T: must be a number, got True"),
        ({"gas": {"T": "hot"}}, "plant.gas.T: must be a number, got 'hot'"),
        ({"gas": {"T": float("nan")}}, "plant.gas.T: must be finite"),
        ({"gas": 3}, "plant.gas: must be a mapping of parameters, got 3"),
        ({"gass": {}}, "plant.gass: unknown parameter group; allowed: beam, cylinder, friction, gas, sensors, valve"),
        ({"muscles": {"I_0": 2.0}}, "plant.muscles: group applies to the muscles, this plant is the cylinder"),
        ({"gas": {"P_s": 0.9e5}}, "plant.gas.P_s: must be > P_atm (100000 Pa), got 90000.0"),
        ({"gas": {"n_poly": 1.5}}, "plant.gas.n_poly: must be <= gamma (1.4), got 1.5"),
        ({"friction": {"model": "coulomb"}}, "plant.friction.model: unknown friction model 'coulomb'"),
        ({"friction": {"model": "no_such_pkg.mod:fn"}}, "plant.friction.model: cannot import 'no_such_pkg.mod'"),
        ({"valve": {"C_d": 1.5}}, "plant.valve.C_d: must be <= 1, got 1.5"),
    ],
)
def test_bad_overrides_name_the_key(overrides, message):
    with pytest.raises(ConfigError) as exc:
        plant_params("cylinder", "5/3", 9.0, overrides)
    assert str(exc.value).startswith(message)


def test_prefix_and_top_level_errors():
    with pytest.raises(ConfigError, match=r"^controller\.model\.gas\.R: must be > 0, got 0$"):
        plant_params("cylinder", "5/3", 9.0, {"gas": {"R": 0}}, prefix="controller.model")
    with pytest.raises(ConfigError, match="^actuator: unknown actuator 'piston'"):
        plant_params("piston", "5/3", 9.0)
    with pytest.raises(ConfigError, match="^valves: unknown valve circuit '4/2'"):
        plant_params("cylinder", "4/2", 9.0)
    with pytest.raises(ConfigError, match="^load_mass: must be >= 0, got -1"):
        plant_params("cylinder", "5/3", -1)
    with pytest.raises(ConfigError, match="^plant: must be a mapping"):
        plant_params("cylinder", "5/3", 9.0, [1, 2])


def test_muscle_stop_must_keep_both_muscles_pulling():
    with pytest.raises(ConfigError, match=r"^plant\.muscles\.theta_max: at theta = \+0\.3 rad muscle 1"):
        plant_params("muscles", "5/3", 2.2, {"muscles": {"theta_max": 0.3}})
    assert plant_params("muscles", "5/3", 2.2, {"muscles": {"theta_max": 0.15}}).stop == 0.15


def test_karnopp_is_cylinder_only():
    with pytest.raises(ConfigError, match=r"^plant\.friction\.model: the Karnopp model is defined for the cylinder only"):
        plant_params("muscles", "5/3", 2.2, {"friction": {"model": "karnopp"}})


def test_parameter_table_documents_every_field():
    rows = parameter_table("muscles", "2/2")
    names = {(r["group"], r["name"]) for r in rows}
    assert ("muscles", "theta_max") in names and ("cylinder", "M_p") not in names
    assert all(r["unit"] and r["doc"] for r in rows)
    by = {(r["group"], r["name"]): r for r in rows}
    assert by[("valve", "tau")]["default"] == 0.0189 and by[("friction", "sigma_0")]["default"] == 10000.0
    assert by[("gas", "T")]["unit"] == "K" and by[("gas", "T")]["bounds"] == "> 0"
    assert math.isclose(by[("muscles", "phi_s")]["default"], 0.8727)
