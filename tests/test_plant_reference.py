"""The fixed-step plant against a tight-tolerance reference: scipy Radau, rtol 1e-9.

Six cases (cylinder, muscles × 5/3, 3/2, 2/2), 2 s each, with piecewise-constant commands that
drive the actuator into a hard stop, fill a chamber towards the supply and empty the other to the
exhaust while held there, reverse into the other stop, then creep, then reverse at full command.

The reference integrates the same right-hand side (:func:`hil.models.dynamics.rhs`, spools included)
and treats the hard stops as events: a terminal event where x reaches ±stop (then held: x fixed,
v = 0, pressures and friction state still integrated) and a terminal event where the force
balance at rest changes sign (then free again), restarted at every event and at every command step.

One honest difference: at P_d/P_u = 1 the flow law dΔP/dt ∝ −√ΔP is not Lipschitz; once a chamber
reaches its source Radau's Newton iteration stalls there. The reference therefore caps each orifice
flow with a horizon of 1e-7 s (the same cap as the plant's, with a step a thousand times shorter),
which changes Ψ only within (k·1e-7 s)² ≈ 1e-4 Pa of equalisation.

Tolerances (an independent choice, not the code's output): 1 µm or 1 µrad in position, far below an
encoder count (2.15 mm, 5.2 mrad), and 50 Pa in pressure, a quarter of the transducer noise
(0.002 V ≈ 200 Pa). ``python -m tests.test_plant_reference`` prints the errors reached.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hil.models.params import plant_params
from hil.models.dynamics import N_STATE, dynamics, initial_state, rhs
from hil.models.valves import spool_rate
from rigsim.true_plant import Plant

DT = 1e-3
HORIZON_REF = 1e-7
RTOL = 1e-9
ATOL = np.array([1e-11, 1e-10, 1e-4, 1e-4, 1e-13, 1e-13, 1e-13, 1e-13, 1e-13, 1e-13])
TOL_X = 1e-6  # m or rad
TOL_P = 50.0  # Pa
P0 = 0.35e6

SEGMENTS = {  # (duration s, commands V)
    "5/3": [(0.6, (2.0,)), (0.6, (-1.5,)), (0.4, (0.3,)), (0.4, (-5.0,))],
    "3/2": [(0.6, (3.0, -3.0)), (0.6, (-3.0, 3.0)), (0.4, (0.5, -0.5)), (0.4, (5.0, -5.0))],
    "2/2": [(0.6, (5.0, 0.0, 0.0, 5.0)), (0.6, (0.0, 5.0, 5.0, 0.0)), (0.4, (0.0, 0.0, 0.0, 0.0)),
            (0.4, (5.0, 0.0, 0.0, 5.0))],
}
CASES = [(a, v) for a in ("cylinder", "muscles") for v in ("5/3", "3/2", "2/2")]


def seen_by_spools(params, segments):
    """The segments as the spools see them with the valve's command timing: each valve's change
    written at t reaches its spool at t + dead_time + open_delay (to a non-zero command) or
    + close_delay (to 0 V), on the substep grid (the reference segments are too long for
    min_on_time to act)."""
    v = params.valve
    nv = params.n_valves
    events = []  # (effect time, valve, value)
    t, last = 0.0, [0.0] * nv
    for duration, commands in segments:
        for j in range(nv):
            if commands[j] != last[j]:
                delay = v.dead_time + (v.close_delay if commands[j] == 0.0 else v.open_delay)
                events.append((round((t + delay) / 1e-4) * 1e-4, j, commands[j]))
                last[j] = commands[j]
        t += duration
    end = t
    cuts = sorted({0.0, end, *(e[0] for e in events if e[0] < end)})
    out, seen = [], [0.0] * nv
    for a, b in zip(cuts[:-1], cuts[1:]):
        for when, j, value in events:
            if abs(when - a) < 1e-12:
                seen[j] = value
        out.append((b - a, tuple(seen)))
    return out


def reference(params, segments):
    """States at every DT from Radau with stop events (module docstring)."""
    prm = params.vec
    release_bristles = params.friction.stop_release and params.friction.model == "lugre"
    stop = params.stop
    nv = params.n_valves
    y = initial_state(P0)
    held = 0
    t = 0.0
    out = [y.copy()]
    for duration, commands in segments:
        u = np.zeros(4)
        u[:nv] = commands
        t_end = t + duration
        grid = DT * np.arange(int(round(t / DT)) + 1, int(round(t_end / DT)) + 1)

        def free(tt, yy):
            d = np.empty(N_STATE)
            rhs(tt, yy, u, prm, HORIZON_REF, d)
            return d

        def on_stop(tt, yy, side):
            d = np.empty(N_STATE)
            dynamics(tt, yy, yy[6:], prm, HORIZON_REF, side, d)
            for j in range(4):
                d[6 + j] = spool_rate(yy[6 + j], u[j], prm) if j < nv else 0.0
            return d

        def rest_accel(tt, yy):
            return dynamics(tt, yy, yy[6:], prm, HORIZON_REF, 1, np.empty(N_STATE))[0]

        while t < t_end - 1e-12:
            on_grid = grid[grid > t + 1e-12]
            # the piece's end too, where the next one starts (a command change between two samples)
            t_eval = on_grid if on_grid.size and abs(on_grid[-1] - t_end) < 1e-12 else np.append(on_grid, t_end)
            if held == 0:
                hit_top = lambda tt, yy: yy[0] - stop
                hit_bottom = lambda tt, yy: yy[0] + stop
                hit_top.terminal = hit_bottom.terminal = True
                hit_top.direction, hit_bottom.direction = 1, -1
                sol = solve_ivp(free, (t, t_end), y, method="Radau", rtol=RTOL, atol=ATOL, t_eval=t_eval,
                                events=[hit_top, hit_bottom])
            else:
                side = held
                release = lambda tt, yy: rest_accel(tt, yy) * side
                release.terminal, release.direction = True, -1
                sol = solve_ivp(lambda tt, yy: on_stop(tt, yy, side), (t, t_end), y, method="Radau", rtol=RTOL,
                                atol=ATOL, t_eval=t_eval, events=[release])
            assert sol.status >= 0, sol.message
            if len(sol.t):
                ys = np.asarray(sol.y).T
                keep = [i for i, tt in enumerate(sol.t) if np.min(np.abs(on_grid - tt), initial=1.0) < 1e-12]
                out.extend(ys[keep].copy())
            if sol.status == 1:  # an event ended the piece
                if held == 0:
                    side = 1 if sol.t_events[0].size else -1
                    t_hit = float(sol.t_events[0 if side == 1 else 1][0])
                    # a hit where the last piece began: the force balance at rest points off the
                    # stop only for an instant and then into it (a pressure changing fast), so the
                    # free piece made no progress; it is held from here
                    stuck = t_hit - t < 1e-12
                    t = t_hit
                    y = sol.y_events[0 if side == 1 else 1][0].copy()
                    y[0], y[1] = side * stop, 0.0
                    if release_bristles:  # friction.stop_release: the arrested bristles relax
                        y[4] = y[5] = 0.0
                    held = side if stuck or rest_accel(t, y) * side >= 0.0 else 0
                else:
                    t = float(sol.t_events[0][0])
                    y = sol.y_events[0][0].copy()
                    held = 0
            else:
                t, y = t_end, sol.y[:, -1].copy()
    return np.array(out)


def plant_run(params, segments, substep=None):
    plant = Plant(params, p0=P0, substep=substep)
    out = [plant.state]
    for duration, commands in segments:
        for _ in range(int(round(duration / DT))):
            plant.advance(commands, DT)
            out.append(plant.state)
    return np.array(out)


def errors(actuator, valves, substep=None, overrides=None):
    params = plant_params(actuator, valves, 9.0 if actuator == "cylinder" else 2.2, overrides)
    ref = reference(params, seen_by_spools(params, SEGMENTS[valves]))
    got = plant_run(params, SEGMENTS[valves], substep)
    assert ref.shape == got.shape
    return ref, float(np.max(np.abs(got[:, 0] - ref[:, 0]))), float(np.max(np.abs(got[:, 2:4] - ref[:, 2:4])))


#: the options beyond the thesis's model, each case with some of them on. The supply line's drop
#: (gas.line_resistance) is not among them: Radau at rtol 1e-9 makes no progress on its quasi-static
#: fixed point (the run does not end); tests/test_plant_options.py checks it against the closed
#: form of a choked drop and against a finer substep instead.
OPTION_CASES = {
    "cylinder 5/3, dead time 2.3 ms, load of the total mass": (
        "cylinder", "5/3", {"valve": {"dead_time": 2.3e-3}, "beam": {"load_mass_basis": "total"}}),
    "cylinder 2/2, opening 4 ms / closing 2.5 ms delays, minimum on-time 3 ms, frozen bristles": (
        "cylinder", "2/2", {"valve": {"open_delay": 4e-3, "close_delay": 2.5e-3, "min_on_time": 3e-3},
                            "friction": {"stop_release": False}}),
    "muscles 5/3, energy-consistent arms": ("muscles", "5/3", {"muscles": {"torque_arms": "energy"}}),
    "muscles 3/2, dead time 1 ms, opening 6 ms, pushing allowed": (
        "muscles", "3/2", {"valve": {"dead_time": 1e-3, "open_delay": 6e-3}, "muscles": {"tension_only": False}}),
}


@pytest.mark.parametrize("case", list(OPTION_CASES))
def test_plant_with_options_matches_radau(case):
    actuator, valves, overrides = OPTION_CASES[case]
    ref, err_x, err_p = errors(actuator, valves, overrides=overrides)
    stop = 0.1515 if actuator == "cylinder" else 0.2
    assert np.abs(ref[:, 0]).max() == pytest.approx(stop)  # a stop reached (the energy arms reach only one)
    assert err_x < TOL_X, err_x
    assert err_p < TOL_P, err_p


@pytest.mark.parametrize("actuator, valves", CASES)
def test_plant_matches_radau(actuator, valves):
    ref, err_x, err_p = errors(actuator, valves)
    stop = 0.1515 if actuator == "cylinder" else 0.2
    # the case does exercise the stiff spots: both stops reached, a chamber filled close to supply
    assert ref[:, 0].max() == pytest.approx(stop) and ref[:, 0].min() == pytest.approx(-stop)
    assert ref[:, 2:4].max() > 0.59e6 and ref[:, 2:4].min() < 0.115e6
    assert err_x < TOL_X, err_x
    assert err_p < TOL_P, err_p


if __name__ == "__main__":  # the table in docs/plant.md
    print("| case | max position error | max pressure error |")
    print("| --- | --- | --- |")
    for actuator, valves in CASES:
        _, ex, ep = errors(actuator, valves)
        unit = "m" if actuator == "cylinder" else "rad"
        print(f"| {actuator} {valves} | {ex:.2g} {unit} | {ep:.2g} Pa |")
    for case, (actuator, valves, overrides) in OPTION_CASES.items():
        _, ex, ep = errors(actuator, valves, overrides=overrides)
        unit = "m" if actuator == "cylinder" else "rad"
        print(f"| {case} | {ex:.2g} {unit} | {ep:.2g} Pa |")
