"""``hil tune``: a small study end to end on a LocalCluster, resume, refused trials, best.yaml.

The study is CI-sized: DAB-SMC on the cylinder, 1 s runs, one condition and one seed per trial,
four trials on two workers, one held-out condition. One of its two parameters is a choice of
k2 between the config's 10 and 1e-6, which with the condition's k3 = 0.1 fails the stability
condition Q > 0: those trials must be refused at config load and never run.
"""

from __future__ import annotations

import csv
import json
import re
import statistics
from pathlib import Path

import pytest
import yaml

from hil.campaign.tuning import STUDY_FILE
from hil.cli import main as hil_main
from hil.log.reader import read_log
from tests.dask_processes import interrupt, read_until, start_hil

ROOT = Path(__file__).resolve().parent.parent
START = ROOT / "configs" / "cylinder-dabsmc-sine.yaml"

pytestmark = pytest.mark.slow

SPACE = {
    "name": "ci-space",
    "parameters": {"controller.gains.k2": {"choices": [10.0, 1.0e-6]},
                   "controller.gains.G": {"low": 50.0, "high": 150.0, "log": True}},
    "conditions": [{"name": "sine", "set": {"controller.gains.k3": 0.1}}],
    "seeds": 1,
    "duration_s": 1.0,
    "sampler": {"seed": 6, "startup_trials": 2},
    "validation": {"seeds": [7], "conditions": [
        {"name": "fast", "set": {"reference.frequency_hz": 0.2, "controller.gains.k3": 0.1}}]},
}


def write_space(tmp: Path, body: dict, name: str = "space.yaml") -> Path:
    p = tmp / name
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


def trials_csv(out: Path) -> list[dict]:
    with open(out / "trials.csv") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tune")
    space = write_space(tmp, SPACE)
    out = tmp / "out"
    code = hil_main(["tune", str(START), "--space", str(space), "--trials", "4", "--jobs", "2", "--out", str(out),
                     "--quiet"])
    return space, out, code, trials_csv(out)


def test_a_small_study_end_to_end(study):
    _, out, code, rows = study
    assert code == 0
    for name in ("best.yaml", "trials.csv", "history.png", "importance.png", "validation.md", STUDY_FILE,
                 "validation/results.json", "start.yaml", "space.yaml"):
        assert (out / name).is_file(), name
    assert [r["number"] for r in rows] == ["0", "1", "2", "3"]
    complete = [r for r in rows if r["state"] == "complete"]
    assert len(complete) >= 2
    for r in complete:   # each value is the mean RMSE of the trial's runs, recomputed from their summaries
        sums = [json.loads(p.read_text()) for p in (out / "trials" / f"{int(r['number']):04d}").glob("*/seed-*/summary.json")]
        assert len(sums) == 1 and sums[0]["exit_code"] == 0
        assert float(r["value"]) == statistics.fmean(s["metrics"]["rmse"] for s in sums)
        assert float(r["saturated_fraction"]) == statistics.fmean(s["metrics"]["saturated_fraction"] for s in sums)
    best = min((r for r in complete if float(r["saturated_fraction"]) <= 0.05), key=lambda r: float(r["value"]))
    head = (out / "best.yaml").read_text()
    assert f"trial {best['number']}," in head
    tuned = yaml.safe_load(head)
    assert tuned["controller"]["gains"]["G"] == float(best["controller.gains.G"])
    assert tuned["controller"]["gains"]["k2"] == float(best["controller.gains.k2"])
    # the validation table is the validation campaign's numbers, the tuned config against the start
    results = json.loads((out / "validation" / "results.json").read_text())
    by = {c["condition"]: c for c in results["conditions"]}
    assert set(by) == {"fast-start", "fast-tuned"} and results["seeds"] == [7]
    md = (out / "validation.md").read_text()
    a, b = by["fast-start"]["rmse_mean"], by["fast-tuned"]["rmse_mean"]
    assert f"| fast | {a * 1e3:.2f} ± 0.00 | {b * 1e3:.2f} ± 0.00 | {b / a:.2f} |" in md
    start_cfg = yaml.safe_load((out / "validation" / by["fast-start"]["runs"][0]["run_dir"]).joinpath("config.yaml").read_text())
    tuned_cfg = yaml.safe_load((out / "validation" / by["fast-tuned"]["runs"][0]["run_dir"]).joinpath("config.yaml").read_text())
    assert start_cfg["controller"]["gains"]["G"] == 100.0 and start_cfg["reference"]["frequency_hz"] == 0.2
    assert tuned_cfg["controller"]["gains"]["G"] == float(best["controller.gains.G"])


def test_a_trial_that_fails_the_stability_check_is_recorded_and_never_run(study):
    _, out, _, rows = study
    refused = [r for r in rows if r["controller.gains.k2"] == "1e-06"]
    assert refused, "the seeded sampler drew no unstable trial"
    for r in refused:
        assert r["state"] == "fail" and r["value"] == ""
        assert r["reason"].startswith("refused at config load (sine, seed 1): controller.gains: the gains violate "
                                      "the stability condition Q > 0")
        assert not (out / "trials" / f"{int(r['number']):04d}").exists()      # nothing ran
    for r in rows:
        if r["controller.gains.k2"] == "10.0":
            assert r["state"] == "complete"


def test_best_yaml_runs_with_hil_run(study, tmp_path):
    _, out, _, rows = study
    run = tmp_path / "best"
    # with the scoring condition's override (best.yaml holds the tuned values, not the conditions)
    assert hil_main(["run", str(out / "best.yaml"), "--endpoint", "inproc://", "--duration", "1",
                     "--set", "controller.gains.k3=0.1", "--out", str(run)]) == 0
    summary = json.loads((run / "summary.json").read_text())
    best_number = int(re.search(r"trial (\d+),", (out / "best.yaml").read_text()).group(1))
    trial_run = next((out / "trials" / f"{best_number:04d}").glob("*/seed-1"))
    # the trial's run used the same seed (1, the config's), so the same bits
    assert summary["metrics"]["rmse"] == json.loads((trial_run / "summary.json").read_text())["metrics"]["rmse"]
    assert len(read_log(run)) == 1000


def test_resume_adds_trials_to_the_same_study(study, tmp_path):
    space, out, _, rows = study
    assert hil_main(["tune", str(START), "--space", str(space), "--trials", "4", "--out", str(out), "--quiet"]) == 2
    code = hil_main(["tune", str(START), "--space", str(space), "--trials", "6", "--jobs", "2", "--out", str(out),
                     "--resume", "--quiet"])
    assert code == 0
    again = trials_csv(out)
    assert len(again) == 6 and again[:4] == rows
    import optuna

    loaded = optuna.load_study(study_name="ci-space", storage=f"sqlite:///{out / STUDY_FILE}")
    assert len(loaded.trials) == 6
    # another space file cannot continue this study
    other = write_space(tmp_path, {**SPACE, "duration_s": 0.5}, "other.yaml")
    assert hil_main(["tune", str(START), "--space", str(other), "--trials", "7", "--out", str(out), "--resume",
                     "--quiet"]) == 2


def test_same_seed_and_trials_give_the_same_study_on_one_worker(tmp_path):
    space = write_space(tmp_path, SPACE)
    studies = []
    for name in ("a", "b"):
        assert hil_main(["tune", str(START), "--space", str(space), "--trials", "3", "--jobs", "1", "--out",
                         str(tmp_path / name), "--quiet"]) == 0
        studies.append(trials_csv(tmp_path / name))
    a, b = ([{k: v for k, v in r.items() if k != "duration_s"} for r in rows] for rows in studies)
    assert a == b and len(a) == 3


def test_space_errors_name_the_key_path(tmp_path, capsys):
    bad = {**SPACE, "parameters": {"controller.gains.kk": {"low": 1.0, "high": 2.0}}}
    assert hil_main(["tune", str(START), "--space", str(write_space(tmp_path, bad)), "--trials", "1", "--out",
                     str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "parameters.controller.gains.kk" in err
    bad = {**SPACE, "parameters": {"controller.gains.G": {"low": 5.0, "high": 2.0}}}
    assert hil_main(["tune", str(START), "--space", str(write_space(tmp_path, bad)), "--trials", "1", "--out",
                     str(tmp_path / "o"), "--quiet"]) == 2
    assert "parameters.controller.gains.G" in capsys.readouterr().err


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="signals a process group")
def test_ctrl_c_fails_the_trials_in_flight_and_resume_continues_the_study(tmp_path):
    """Two trials of 90 s runs on two workers, Ctrl-C while they run: exit 130, both recorded as
    interrupted in the study, no validation; --resume then adds the third trial and validates.
    (90 s: an idle machine runs 30 s of lockstep in under the 4 s the test waits.)"""
    body = {**SPACE, "duration_s": 90.0, "parameters": {"controller.gains.G": {"low": 50.0, "high": 150.0}},
            "validation": {"seeds": [7], "conditions": [{"name": "fast", "set": {"reference.frequency_hz": 0.2}}]},
            "conditions": [{"name": "sine"}]}
    space = write_space(tmp_path, body)
    out = tmp_path / "out"
    proc = start_hil("tune", str(START), "--space", str(space), "--trials", "2", "--jobs", "2", "--out", str(out))
    read_until(proc, "runs on a local Dask cluster")
    err = interrupt(proc, after_s=4.0)                      # the trials' runs are under way (90 s each)
    assert proc.returncode == 130, err
    assert "--resume" in err
    rows = trials_csv(out)
    assert [(r["state"], r["reason"]) for r in rows] == [("fail", "interrupted")] * 2
    assert not (out / "validation.md").exists() and not (out / "best.yaml").exists()
    code = hil_main(["tune", str(START), "--space", str(space), "--trials", "3", "--jobs", "2", "--out", str(out),
                     "--resume", "--quiet"])
    assert code == 0
    rows = trials_csv(out)
    assert [r["state"] for r in rows] == ["fail", "fail", "complete"]
    assert (out / "validation.md").exists() and "trial 2," in (out / "best.yaml").read_text()
