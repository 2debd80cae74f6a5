"""Synthetic run directories with known signals (shared by the plot and report tests), and the
tests of reading a run back for plotting (hil.results.rundata)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from hil.log import LOG_FILENAME, RunLog
from hil.results.plots import load_run
from hil.results.rundata import RunNotFound
from hil.runtime.recorder import BASE_COLUMNS

# The signals of make_run (SI). Amplitudes chosen so that each panel's expected range is known
# in display units without running any project code.
AMP = {"cylinder": 0.08, "muscles": 0.1}  # m or rad
FREQ_HZ = 0.5
ERR_AMP = 0.002  # m or rad: e = ERR_AMP·sin(2π·3·t)
P1 = (400e3, 150e3)  # Pa: mean, amplitude -> 250 .. 550 kPa
P2 = (400e3, -100e3)  # Pa -> 300 .. 500 kPa
U_AMP = 6.0  # V: law output, saturates at ±5 V
FRICTION = (40.0, 50.0)  # N: F_f = 40·tanh(v/0.01) + 50·v
LOAD_AMP = 20.0  # N: F_L = −20·sin(ωt)
BRISTLE_M = 2e-5  # m: LuGre bristle state z = 2e-5·tanh(v/0.01)
CHANNELS = {"5/3": ["valve1/command_v"], "3/2": ["valve1/command_v", "valve2/command_v"],
            "2/2": [f"valve{i}/command_v" for i in range(1, 5)]}


def signals(actuator: str = "cylinder", reference: str = "sine", n: int = 2000, rate_hz: float = 1000.0,
            truth: bool = True, ctrl: tuple[str, ...] = ("Ff_hat", "windup_hold"), valves: str = "5/3"):
    """The columns of a synthetic run as a name -> array dict (SI)."""
    t = np.arange(n) / rate_hz
    w = 2 * math.pi * FREQ_HZ
    amp = AMP[actuator]
    if reference == "sine":
        x_ref = amp * np.sin(w * t)
        dx_ref = amp * w * np.cos(w * t)
    else:  # multistep: levels of the thesis's input, held; smoothness does not matter here
        from hil.signals.reference import make_reference

        traj = make_reference("multistep", amplitude=amp)
        refs = [traj.at(float(tk)) for tk in t]
        x_ref = np.array([r.x for r in refs])
        dx_ref = np.array([r.dx for r in refs])
    e = ERR_AMP * np.sin(2 * math.pi * 3 * t)
    x = x_ref + e
    v = dx_ref + ERR_AMP * 2 * math.pi * 3 * np.cos(2 * math.pi * 3 * t)
    u = U_AMP * np.sin(w * t)
    u_sat = np.clip(u, -5.0, 5.0)
    cols = {
        "t": t, "x_ref": x_ref, "dx_ref": dx_ref, "ddx_ref": np.zeros(n), "dddx_ref": np.zeros(n),
        "x": x, "x_counts": x, "v": v, "a": np.zeros(n),
        "p1": P1[0] + P1[1] * np.sin(w * t), "p2": P2[0] + P2[1] * np.sin(w * t),
        "e": e, "u": u, "u_sat": u_sat,
    }
    for i, name in enumerate(CHANNELS[valves]):
        cols[f"out/{name}"] = 5.0 + u_sat if valves == "5/3" else np.where((u_sat > 0) == (i % 2 == 0), 10.0, 0.0)
    cols.update({"enc/counts": np.round(x / 0.002), "enc/since_edge_s": np.full(n, 1e-3),
                 "enc/interval_s": np.full(n, 1e-3), "enc/direction": np.sign(v)})
    friction = FRICTION[0] * np.tanh(v / 0.01) + FRICTION[1] * v
    bristle = BRISTLE_M * np.tanh(v / 0.01)
    if truth:
        cols.update({"true/x": x, "true/v": v, "true/p1": cols["p1"], "true/p2": cols["p2"],
                     "true/friction": friction, "true/load": -LOAD_AMP * np.sin(w * t),
                     "true/p_supply": np.full(n, 600e3), "true/z1": bristle})
    internals = {"Ff_hat": 0.9 * friction, "windup_hold": (np.abs(u) > 5.0).astype(float),
                 "z0": 0.9 * bristle, "z1": 1.1 * bristle}
    for key in ctrl:  # in the order given, as a law's internals() would list them
        cols[f"ctrl/{key}"] = internals.get(key, np.cos(w * t))
    return cols


def make_run(root: Path, name: str = "synthetic", *, actuator: str = "cylinder", valves: str = "5/3",
             controller: str = "pid", reference: str = "sine", truth: bool = True,
             ctrl: tuple[str, ...] = ("Ff_hat", "windup_hold"), load_mass: float = 9.0,
             model_load_mass: float | None = None, n: int = 2000, summary: bool = True,
             metrics: dict | None = None, exit_reason: str = "completed", gains: dict | None = None,
             seed: int = 1, dirname: str | None = None, events: tuple = ()) -> Path:
    """Write a run directory (config.yaml, log.mcap, summary.json) of the signals above;
    ``events`` are (tick, kind, text, fields) to log."""
    run_dir = Path(root) / (dirname or name)
    run_dir.mkdir(parents=True)
    cols = signals(actuator, reference, n, truth=truth, ctrl=ctrl, valves=valves)
    config = {
        "name": name, "seed": seed,
        "rig": {"file": None, "actuator": actuator, "valves": valves, "load_mass": load_mass},
        "controller": {"kind": controller, "gains": gains or {}, "model": {"load_mass": model_load_mass}},
        "reference": {"kind": reference, "amplitude": AMP[actuator], "frequency_hz": FREQ_HZ},
        "loop": {"rate_hz": 1000.0, "duration_s": n / 1000.0},
    }
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    names = list(cols)
    log = RunLog(run_dir / LOG_FILENAME, columns=names, metadata={"config": config, "seed": seed}, period_s=1e-3)
    log.start()
    rows = np.column_stack([cols[c] for c in names])
    for k, row in enumerate(rows):
        log.record(k, tuple(float(v) for v in row))
    for tick, kind, text, fields in events:
        log.event(tick, kind, text, **fields)
    if metrics is None:
        metrics = {"rmse": 0.00194, "max_abs_error": 0.0051, "saturated_fraction": 0.25, "u_rms": 2.0}
    record = {"name": name, "ticks": n, "exit_reason": exit_reason, "metrics": metrics}
    log.close(summary=record if summary else None)
    if summary:
        (run_dir / "summary.json").write_text(json.dumps(record))
    return run_dir


def test_the_recorder_columns_are_what_the_synthetic_runs_log():
    # the plots read these names; if the recorder renames one, the synthetic runs must follow
    assert set(BASE_COLUMNS) <= set(signals())


def test_load_run_describes_the_run(tmp_path):
    run = load_run(make_run(tmp_path, "desc", valves="3/2", load_mass=16.0, model_load_mass=9.0,
                            controller="dabsmc"))
    assert (run.name, run.actuator, run.valves, run.controller) == ("desc", "cylinder", "3/2", "dabsmc")
    assert run.load_mass == 16.0 and run.model_load_mass == 9.0
    assert run.load_text() == "16 kg (model 9 kg)"
    assert run.controller_text() == "DAB-SMC (thesis estimators)"  # the synthetic config: 20-point regressions
    assert run.valves_text() == "two 3/2-way PWM valves"
    assert run.output_channels == ("valve1/command_v", "valve2/command_v")
    assert run.ctrl_keys == ("Ff_hat", "windup_hold")
    assert run.has_truth
    assert run.reference_text() == "sine 80 mm, 0.5 Hz"
    assert run.metrics["rmse"] == pytest.approx(0.00194)
    assert run.u_max == 5.0  # the shipped cylinder rig's limits.command_v


def test_model_load_defaults_to_the_rig_load(tmp_path):
    run = load_run(make_run(tmp_path, "same", load_mass=4.4))
    assert run.model_load_mass == 4.4
    assert run.load_text() == "4.4 kg"


def test_a_log_file_path_reads_like_its_directory(tmp_path):
    d = make_run(tmp_path, "byfile")
    assert load_run(d / LOG_FILENAME).path == d


def test_a_killed_run_gets_its_metrics_from_the_logged_error(tmp_path):
    run = load_run(make_run(tmp_path, "killed", summary=False))
    assert run.summary == {}
    # e = ERR_AMP·sin(6πt) over 2 s (6 whole periods): RMSE = ERR_AMP/√2, max |e| ≈ ERR_AMP
    assert run.metrics["rmse"] == pytest.approx(ERR_AMP / math.sqrt(2), rel=1e-3)
    assert run.metrics["max_abs_error"] == pytest.approx(ERR_AMP, rel=1e-3)


def test_multistep_holds_are_the_thesis_five(tmp_path):
    run = load_run(make_run(tmp_path, "steps", reference="multistep", n=20000))
    holds = run.holds()
    assert len(holds) == 5
    # transition 2 s then hold 2 s, five times (thesis eq. 6.6)
    assert holds[0] == pytest.approx((2.0, 4.0)) and holds[-1] == pytest.approx((18.0, 20.0))


def test_a_directory_without_a_log_is_refused(tmp_path):
    with pytest.raises(RunNotFound, match="no log.mcap"):
        load_run(tmp_path)
