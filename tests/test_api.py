"""The Python API (hil.api): what the command line does, from a script or a notebook.

The example notebook (examples/api-tour.ipynb) is executed here with nbclient, so it cannot rot.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

import hil.api as hil
from hil.errors import ConfigError
from tests.conftest import ROOT
from tests.test_control_fakes import free_port

PID = ROOT / "configs" / "cylinder-pid-sine.yaml"


def test_load_config_overrides_like_the_command_line():
    cfg = hil.load_config(PID, set={"controller.gains.kp": 60}, endpoint="inproc://", duration_s=2)
    assert cfg.controller.gains["kp"] == 60 and cfg.driver.endpoint == "inproc://" and cfg.loop.duration_s == 2
    cfg = hil.load_config(PID, set=["controller.gains.kp=61", "rig.load_mass=16"])
    assert cfg.controller.gains["kp"] == 61 and cfg.rig.load_mass == 16
    with pytest.raises(ConfigError) as err:
        hil.load_config(PID, set={"controller.gains.kp": -1})
    assert err.value.path == "controller.gains.kp"
    with pytest.raises(TypeError, match="allowed: mode"):
        hil.load_config(PID, duration=3)


def test_run_read_log_and_dataframe(tmp_path):
    from hil.runtime.os_realtime import process_age_s

    control = f"tcp://127.0.0.1:{free_port()}"
    age_before = process_age_s()
    result = hil.run(PID, tmp_path / "run", endpoint="inproc://", duration_s=0.5, control=control)
    age_after = process_age_s()
    assert result.exit_code == 0 and result.summary["ticks"] == 500
    # the process's age at tick 0: after the call began, before it returned (10 ms resolution)
    assert age_before - 0.011 <= result.summary["startup_s"] <= age_after + 0.011
    assert result.summary["control"]["endpoint"] == control  # the monitor section is served
    log = hil.read_log(result)
    assert len(log.columns["x"]) == 500 and log.columns["t"][-1] == pytest.approx(0.499)
    rmse = float(np.sqrt(np.mean(log.columns["e"] ** 2)))
    assert rmse == pytest.approx(result.summary["metrics"]["rmse"], rel=1e-12)
    df = hil.to_dataframe(result, timing=True)
    assert df.index.name == "t" and len(df) == 500 and "timing/compute_us" in df
    assert np.array_equal(df["x"].to_numpy(), log.columns["x"])
    assert df.attrs["units"]["x"] == "m" and df.attrs["units"]["p1"] == "Pa"


def test_to_dataframe_without_pandas_says_what_to_do(tmp_path, monkeypatch):
    result = hil.run(PID, tmp_path / "run", endpoint="inproc://", duration_s=0.05)
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match="pip install pandas; read_log"):
        hil.to_dataframe(result)


def test_a_config_from_a_mapping_and_a_campaign(tmp_path):
    cfg = hil.config_from_dict({"name": "inline", "controller": {"kind": "constant", "gains": {"u": 0.5}},
                                "loop": {"duration_s": 0.1}, "driver": {"endpoint": "inproc://"}})
    result = hil.run(cfg, tmp_path / "inline", seed=4)
    assert result.exit_code == 0 and result.summary["seed"] == 4
    assert np.all(hil.read_log(result).columns["u"] == 0.5)
    campaign = hil.run_campaign(ROOT / "configs" / "campaigns" / "thesis-cylinder.yaml", tmp_path / "c",
                                duration_s=0.2, seeds=1, only=["pid-sine"], jobs=1)
    assert campaign.exit_code == 0 and campaign.results["n_ok"] == campaign.results["n_runs"] == 1
    assert campaign.paths["md"].exists()


@pytest.mark.timeout(240)
def test_the_example_notebook_runs(tmp_path):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "examples" / "api-tour.ipynb", as_version=4)
    NotebookClient(nb, timeout=180, kernel_name="python3",
                   resources={"metadata": {"path": str(ROOT / "examples")}}).execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "PID" in text and "DAB-SMC" in text and "RMSE" in text
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) == 2
