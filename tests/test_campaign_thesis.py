"""The thesis's values and its two campaign files.

The values file is checked against a second transcription, typed here from the summary table
of spec control.md §10; the campaign files must claim every thesis row exactly once. The last
tests run both thesis campaigns in CI-sized form (1 s runs, one seed); they need the model-based
controllers and are skipped only while ``hil.controllers.dabsmc`` does not exist.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest
import yaml

from hil.cli import main as hil_main
from hil.campaign.spec import load_campaign
from hil.campaign.thesis_values import load_thesis_values

ROOT = Path(__file__).resolve().parent.parent
CAMPAIGNS = ROOT / "configs" / "campaigns"
VALUES = CAMPAIGNS / "thesis-values.yaml"

# spec control.md §10, as printed there: row -> (RMSE, SSE or None), mm (cylinder) or deg (muscles)
SPEC_CYLINDER = {
    "dabsmc-sine": (1.94, None), "dabsmc-multistep": (1.11, 0.53),
    "dabsmc-sine-0.05hz": (1.77, None), "dabsmc-sine-0.2hz": (2.38, None),
    "dabsmc-sine-4.4kg": (1.81, None), "dabsmc-sine-16kg": (2.26, None),
    "dabsmc-multistep-4.4kg": (1.19, 0.79), "dabsmc-multistep-16kg": (1.14, 0.77),
    "dabsmc-sine-4.4kg-model9": (1.42, None), "dabsmc-multistep-4.4kg-model9": (0.96, 0.70),
    "dabsmc-sine-16kg-model9": (3.13, None), "dabsmc-multistep-16kg-model9": (1.67, 0.77),
    "dabsmc-pwm32-sine": (3.01, None), "dabsmc-pwm32-multistep": (2.06, 1.39),
    "dabsmc-pwm22-sine": (4.62, None), "dabsmc-pwm22-multistep": (2.66, 1.11),
    "dabsmc-nofc-sine": (2.23, None), "dabsmc-nofc-multistep": (2.49, 1.77),
    "pid-sine": (10.2, None), "pid-multistep": (4.31, 2.29),
    "smc-sine": (4.19, None), "smc-multistep": (3.46, 1.25),
}
SPEC_MUSCLES = {
    "dabsmc-sine": (0.09, None), "dabsmc-multistep": (0.07, 0.03),
    "dabsmc-sine-0.05hz": (0.09, None), "dabsmc-sine-0.2hz": (0.19, None),
    "dabsmc-sine-1.1kg": (0.09, None), "dabsmc-sine-3.3kg": (0.11, None),
    "dabsmc-multistep-1.1kg": (0.06, 0.03), "dabsmc-multistep-3.3kg": (0.08, 0.03),
    "dabsmc-sine-1.1kg-model2.2": (0.09, None), "dabsmc-sine-3.3kg-model2.2": (0.10, None),
    "dabsmc-multistep-1.1kg-model2.2": (0.07, 0.04), "dabsmc-multistep-3.3kg-model2.2": (0.07, 0.03),
    "dabsmc-pwm32-sine": (0.14, None), "dabsmc-pwm22-sine": (0.14, None),
    "dabsmc-pwm32-multistep": (0.10, 0.04), "dabsmc-pwm22-multistep": (0.10, 0.04),
    "dabsmc-nohc-sine": (0.63, None), "dabsmc-nohc-multistep": (0.45, 0.32),
    "smc-sine": (0.14, None), "smc-multistep": (0.10, 0.04),
}


@pytest.mark.parametrize("actuator, spec, to_si", [("cylinder", SPEC_CYLINDER, 1e-3),
                                                   ("muscles", SPEC_MUSCLES, math.pi / 180)])
def test_values_match_the_spec_table_in_si(actuator, spec, to_si):
    values = load_thesis_values(VALUES)
    assert set(values.rows(actuator)) == set(spec)
    for row, (rmse, sse) in spec.items():
        v = values.value(actuator, row)
        assert v.rmse == pytest.approx(rmse * to_si, rel=1e-12), row
        assert (v.sse is None) == (sse is None), row
        if sse is not None:
            assert v.sse == pytest.approx(sse * to_si, rel=1e-12), row


def test_row_descriptions():
    values = load_thesis_values(VALUES)
    r = values.row("cylinder", "dabsmc-sine-16kg-model9")
    assert (r.load_mass, r.model_load_mass, r.frequency_hz, r.valves) == (16.0, 9.0, 0.1, "5/3")
    assert values.row("cylinder", "dabsmc-nofc-sine").controller == "bsmc"
    assert values.row("muscles", "dabsmc-pwm22-multistep").valves == "2/2"
    assert values.row("cylinder", "dabsmc-multistep").tables == ["6.4", "6.5"]
    # max deviations as printed in the thesis tables (6.5: PID sine; 7.4: SMC sine)
    assert values.value("cylinder", "pid-sine").rmse_maxdev == pytest.approx(0.19e-3)
    assert values.value("muscles", "smc-sine").rmse_maxdev == pytest.approx(math.radians(0.06))


@pytest.mark.parametrize("name, actuator", [("thesis-cylinder", "cylinder"), ("thesis-muscles", "muscles"),
                                            ("thesis-cylinder-thesis-estimators", "cylinder"),
                                            ("thesis-muscles-thesis-estimators", "muscles")])
def test_campaign_claims_every_thesis_row(name, actuator):
    """One condition per row, named like it, none more."""
    body = yaml.safe_load((CAMPAIGNS / f"{name}.yaml").read_text())
    rows = set(load_thesis_values(VALUES).rows(actuator))
    own = [c for c in body["conditions"] if c["name"] in rows]
    assert sorted(c["thesis"] for c in own) == sorted(rows) and all(c["thesis"] == c["name"] for c in own)
    extra = {c["name"]: c["thesis"] for c in body["conditions"] if c["name"] not in rows}
    assert extra == {}
    assert body["seeds"] == 5 and body["endpoint"] == "inproc://"
    for c in body["conditions"]:
        assert Path(c["base"]).name.startswith(f"{actuator}-")


def test_conditions_with_an_existing_base_agree_with_their_rows():
    """Every condition whose base config exists already loads and matches its thesis row
    (PID on main; all of them once the model-based controllers' configs are there)."""
    body = yaml.safe_load((CAMPAIGNS / "thesis-cylinder.yaml").read_text())
    present = [c["name"] for c in body["conditions"] if (CAMPAIGNS / c["base"]).is_file()]
    assert "pid-sine" in present
    camp = load_campaign(CAMPAIGNS / "thesis-cylinder.yaml", only=present)
    for cond in camp.conditions:
        assert cond.thesis is not None and cond.thesis.row == cond.name


@pytest.mark.parametrize("actuator", ["cylinder", "muscles"])
def test_laws_compared_on_equal_terms(actuator):
    """One campaign runs every law on the thesis's estimators, the other every law on its best set;
    the labels say which (hil.results.labels)."""
    thesis = load_campaign(CAMPAIGNS / f"thesis-{actuator}-thesis-estimators.yaml")
    assert {c.label.split(" (")[0] for c in thesis.conditions} == (
        {"DAB-SMC", "B-SMC", "SMC", "PID"} if actuator == "cylinder" else {"DAB-SMC", "B-SMC", "SMC"})
    assert all(c.label.endswith("(thesis estimators)") for c in thesis.conditions)
    best = {c.name: c.label for c in load_campaign(CAMPAIGNS / f"thesis-{actuator}.yaml").conditions}
    assert all(best[n] == "DAB-SMC + ESO" for n in best if n.startswith("dabsmc-") and "no" not in n.split("-")[1])
    assert best[f"dabsmc-{'nofc' if actuator == 'cylinder' else 'nohc'}-sine"] == "B-SMC + ESO"
    if actuator == "cylinder":
        assert best["smc-sine"] == "SMC (thesis estimators)" and best["pid-sine"] == "PID (5-point velocity)"
    else:
        assert best["smc-sine"] == "SMC + ESO"


needs_controllers = pytest.mark.skipif(importlib.util.find_spec("hil.controllers.dabsmc") is None,
                                       reason="the model-based controllers (hil.controllers.dabsmc) are not here yet")


@needs_controllers
@pytest.mark.parametrize("name", ["thesis-cylinder", "thesis-muscles"])
def test_thesis_campaign_runs_ci_sized(name, tmp_path):
    out = tmp_path / "out"
    code = hil_main(["campaign", str(CAMPAIGNS / f"{name}.yaml"), "--duration", "1", "--seeds", "1",
                              "--jobs", "2", "--out", str(out), "--quiet"])
    results = json.loads((out / "results.json").read_text())
    failures = {c["condition"]: c["failures"] for c in results["conditions"] if c["failures"]}
    assert code == 0 and not failures, failures
    assert len(results["conditions"]) == len(yaml.safe_load((CAMPAIGNS / f"{name}.yaml").read_text())["conditions"])
    for c in results["conditions"]:
        assert c["n_ok"] == 1 and c["rmse_mean"] is not None and math.isfinite(c["rmse_mean"])
        assert c["thesis_rmse"] == pytest.approx(c["thesis"]["rmse"])
        assert c["thesis_row"] == c["condition"]
        assert c["duration_s"] == 1.0
