"""What a run runs, in words (hil.results.labels): one label per law and estimator set."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.config.experiment_config import read_config
from hil.results.labels import controller_label

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def label(name: str) -> str:
    return controller_label(read_config(CONFIGS / name).model_dump())


@pytest.mark.parametrize("name, expected", [
    ("cylinder-dabsmc-sine.yaml", "DAB-SMC + ESO"),
    ("cylinder-dabsmc-thesis-sine.yaml", "DAB-SMC (thesis estimators)"),
    ("muscles-dabsmc-thesis-multistep.yaml", "DAB-SMC (thesis estimators)"),
    ("cylinder-bsmc-sine.yaml", "B-SMC + ESO"),
    ("cylinder-smc-multistep.yaml", "SMC + ESO"),
    ("cylinder-pid-sine.yaml", "PID (thesis estimators)"),
    ("muscles-dabsmc-pwm32-sine.yaml", "DAB-SMC + ESO"),
])
def test_the_shipped_configs_say_what_runs(name, expected):
    assert label(name) == expected


def base(kind="dabsmc", **est):
    return {"controller": {"kind": kind, "options": {}},
            "estimator": {"interpolate_encoder": True, "velocity": {"kind": "regression", "n": 20},
                          "acceleration": {"kind": "regression", "n": 20}, **est}}


def test_estimator_variants_are_named():
    cfg = base()
    assert controller_label(cfg) == "DAB-SMC (thesis estimators)"
    cfg["estimator"]["acceleration"]["kind"] = "model"
    assert controller_label(cfg) == "DAB-SMC (force-balance acceleration)"
    cfg["estimator"]["velocity"]["n"] = 5
    assert controller_label(cfg) == "DAB-SMC (force-balance acceleration, 5-point velocity)"
    cfg = base("smc")
    cfg["controller"]["options"] = {"motion_observer_hz": 4.0, "friction": "static"}
    assert controller_label(cfg) == "SMC + ESO (regression acceleration, static friction estimate)"
    cfg = base("pid")
    cfg["estimator"]["velocity"]["n"] = 5
    cfg["estimator"]["interpolate_encoder"] = False
    assert controller_label(cfg) == "PID (5-point velocity, raw encoder counts)"
    cfg = base("bsmc")
    cfg["estimator"]["velocity"]["n"] = 10
    assert controller_label(cfg) == "B-SMC (10/20-point regressions)"
    assert controller_label({"controller": {"kind": "./my_law.py:MyLaw"}}) == "MyLaw"
