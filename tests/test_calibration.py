"""hil calibrate: recovering hidden plant parameters from recorded runs, the thesis mode on the campaign
engine in CI size, the calibrated rig file, and the controllers' model left at its nominal values."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import hil.api as hil
from hil.campaign.calibration import calibrate, geometric_mean, load_calibration
from hil.campaign.runner import run_campaign
from hil.campaign.spec import load_campaign
from hil.config.rig import load_rig
from hil.errors import ConfigError
from hil.runtime.assembly import assemble

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "configs" / "rigs" / "cylinder.yaml"
HIDDEN = {"friction.F_c": 45.0, "valve.dead_time": 0.003}


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two 2 s PID runs on an emulated rig whose friction and valve dead time the fit does not know."""
    root = tmp_path_factory.mktemp("rig")
    rig = yaml.safe_load(RIG.read_text())
    rig["identified"] = {"friction": {"F_c": HIDDEN["friction.F_c"]}, "valve": {"dead_time": HIDDEN["valve.dead_time"]}}
    hidden_rig = write_yaml(root / "hidden-rig.yaml", rig)
    runs = []
    for i, (ref, freq) in enumerate((("sine", 0.5), ("multistep", None))):
        sets = {"rig.file": str(hidden_rig), "loop.duration_s": 2.0, "driver.endpoint": "inproc://",
                "reference.kind": ref, "seed": i + 1}
        if freq:
            sets["reference.frequency_hz"] = freq
        res = hil.run(hil.load_config(ROOT / "configs" / "cylinder-pid-sine.yaml", set=sets), root / f"run{i}")
        assert res.exit_code == 0
        runs.append(res.run_dir)
    return runs


def test_recovers_hidden_parameters_from_logs(recorded, tmp_path):
    cal_file = write_yaml(tmp_path / "cal.yaml", {
        "name": "hidden", "rig": str(RIG), "logs": [str(r) for r in recorded],
        "parameters": {"friction.F_c": {"low": 20.0, "high": 70.0}, "valve.dead_time": {"low": 0.0, "high": 0.008}},
        "sampler": {"seed": 3, "startup_trials": 10}})
    result = calibrate(load_calibration(cal_file), tmp_path / "out", trials=50)
    best = result.best
    assert best["friction.F_c"] == pytest.approx(HIDDEN["friction.F_c"], rel=0.1)
    assert best["valve.dead_time"] == pytest.approx(HIDDEN["valve.dead_time"], abs=0.0007)
    assert result.best_loss < 0.1 * result.nominal_loss
    rig = load_rig(result.paths["rig"])
    assert rig.identified == {"friction": {"F_c": best["friction.F_c"]}, "valve": {"dead_time": best["valve.dead_time"]}}
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["mode"] == "logs" and report["parameters"]["friction.F_c"]["nominal"] == 32.9
    assert (tmp_path / "out" / "trials.csv").read_text().count("\n") == 51


def test_identified_values_reach_the_plant_and_not_the_controllers_model(tmp_path):
    rig = yaml.safe_load(RIG.read_text())
    rig["identified"] = {"friction": {"F_c": 50.0}}
    path = write_yaml(tmp_path / "rig.yaml", rig)
    cfg = hil.load_config(ROOT / "configs" / "cylinder-dabsmc-sine.yaml",
                          set={"rig.file": str(path), "driver.endpoint": "inproc://"})
    parts = assemble(cfg)
    assert parts.truth.friction.F_c == 50.0
    assert parts.controller.model.params.friction.F_c == 32.9
    # an experiment's rig.plant still wins over the identified value
    cfg = hil.load_config(ROOT / "configs" / "cylinder-dabsmc-sine.yaml",
                          set={"rig.file": str(path), "rig.plant.friction.F_c": 40.0, "driver.endpoint": "inproc://"})
    assert assemble(cfg).truth.friction.F_c == 40.0


def test_thesis_mode_in_ci_size(tmp_path):
    """Two trials of 1 s runs: the nominal row is what the campaign engine gives for it, the summary is
    the geometric mean of the held-out rows, and the rows are reported apart."""
    cal_file = write_yaml(tmp_path / "cal.yaml", {
        "name": "ci", "rig": str(RIG),
        "campaign": str(ROOT / "configs" / "campaigns" / "thesis-cylinder-thesis-estimators.yaml"),
        "train": ["smc-sine"], "held_out": ["dabsmc-sine", "dabsmc-nofc-sine"], "metrics": ["rmse"],
        "seeds": 1, "duration_s": 1.0,
        "parameters": {"friction.sigma_2": {"low": 20.0, "high": 80.0}, "beam.load_mass_basis": {"choices": ["external", "total"]}},
        "sampler": {"seed": 1, "startup_trials": 2}})
    cal = load_calibration(cal_file)
    result = calibrate(cal, tmp_path / "out", trials=2, jobs=2, retries=0)  # no worker dies: none needed
    rep = result.report
    assert rep["train"] == ["smc-sine"] and rep["held_out"] == ["dabsmc-sine", "dabsmc-nofc-sine"]
    direct = run_campaign(load_campaign(cal.campaign_path, duration_s=1.0, seeds=1, only=["dabsmc-sine"]),
                          tmp_path / "direct", jobs=1).results["conditions"][0]
    nominal = {r["condition"]: r for r in rep["nominal"]["rows"]}
    assert nominal["dabsmc-sine"]["emulated"] == direct["rmse_mean"]
    assert nominal["dabsmc-sine"]["thesis"] == pytest.approx(1.94e-3)
    held = [r["ratio"] for r in rep["calibrated"]["rows"] if r["condition"] in rep["held_out"]]
    assert rep["calibrated"]["held_out_geomean"] == pytest.approx(math.exp(sum(map(math.log, held)) / len(held)))
    assert geometric_mean(held) == rep["calibrated"]["held_out_geomean"]
    text = (tmp_path / "out" / "report.md").read_text()
    assert "## Training rows (fitted)" in text and "## Held-out rows (never fitted)" in text
    assert text.index("| smc-sine |") < text.index("## Held-out") < text.index("| dabsmc-sine |")
    # the best trial's loss is its training rows' mean squared log ratio
    train = [r for r in rep["calibrated"]["rows"] if r["condition"] == "smc-sine"]
    assert rep["calibrated"]["train_loss"] == pytest.approx(math.log(train[0]["ratio"]) ** 2)


@pytest.mark.parametrize("change, message", [
    ({"parameters": {"friction.F_cc": {"low": 1.0, "high": 2.0}}}, "parameters.friction.F_cc: unknown parameter"),
    ({"parameters": {"muscles.b": {"low": 0.3, "high": 0.4}}}, "parameters.muscles.b: group 'muscles' does not apply"),
    ({"parameters": {"friction.F_c": {"low": -5.0, "high": 2.0}}}, "parameters.friction.F_c: -5.0 is not a valid value"),
    ({"parameters": {"friction.F_c": {"low": 5.0, "high": 2.0}}}, "parameters.friction.F_c"),
    ({"train": ["nothing-*"]}, "train: nothing-* matched no condition"),
    ({"logs": ["/nonexistent"]}, "give either campaign"),
])
def test_bad_calibration_files_name_the_key(tmp_path, change, message):
    data = {"name": "bad", "rig": str(RIG),
            "campaign": str(ROOT / "configs" / "campaigns" / "thesis-cylinder-thesis-estimators.yaml"),
            "train": ["smc-*"], "parameters": {"friction.F_c": {"low": 20.0, "high": 60.0}}, **change}
    with pytest.raises(ConfigError) as exc:
        load_calibration(write_yaml(tmp_path / "cal.yaml", data))
    assert message in str(exc.value)


def test_cli_refuses_a_bad_file_with_exit_2(tmp_path):
    bad = write_yaml(tmp_path / "cal.yaml", {"name": "x", "rig": str(RIG), "logs": [str(tmp_path)],
                                              "parameters": {"friction.F_c": {"low": 20.0, "high": 60.0}}})
    p = subprocess.run([sys.executable, "-m", "hil", "calibrate", str(bad), "--trials", "1", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "logs.0" in p.stderr and "is not a run directory" in p.stderr


def test_cli_refuses_negative_retries_naming_the_option(tmp_path):
    p = subprocess.run([sys.executable, "-m", "hil", "calibrate", str(tmp_path / "any.yaml"), "--retries", "-1",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2
    assert "--retries" in p.stderr and "must be >= 0, got -1" in p.stderr


@pytest.mark.parametrize("actuator", ["cylinder", "muscles"])
def test_shipped_calibrated_rigs(actuator):
    """configs/rigs/<actuator>-calibrated.yaml: the nominal rig with identified values, each inside
    the range its calibration file declares, and runnable."""
    rig = load_rig(ROOT / "configs" / "rigs" / f"{actuator}-calibrated.yaml")
    nominal = load_rig(ROOT / "configs" / "rigs" / f"{actuator}.yaml")
    assert rig.plant == nominal.plant and rig.board == nominal.board and rig.identified
    spec = yaml.safe_load((ROOT / "configs" / "calibration" / f"{actuator}-thesis.yaml").read_text())
    fitted = {f"{g}.{k}": v for g, values in rig.identified.items() for k, v in values.items()}
    assert set(fitted) == set(spec["parameters"])
    for key, value in fitted.items():
        rng = spec["parameters"][key]
        if "choices" in rng:
            assert value in rng["choices"], key
        else:
            assert rng["low"] <= value <= rng["high"], key
    cfg = hil.load_config(ROOT / "configs" / f"{actuator}-dabsmc-sine.yaml",
                          set={"rig.file": str(ROOT / "configs" / "rigs" / f"{actuator}-calibrated.yaml"),
                               "driver.endpoint": "inproc://"})
    parts = assemble(cfg)
    group, _, name = next(iter(fitted)).partition(".")
    assert getattr(parts.truth.groups()[group], name) == fitted[f"{group}.{name}"]
