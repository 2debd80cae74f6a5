"""``hil campaign``: campaign files, expansion, statistics, result files, failures, Ctrl-C.

The end-to-end tests run a CI-sized campaign (PID and constant laws, 1 s runs, 2 seeds, two
worker processes) through the command itself and check its results against the runs' own
summary.json files, recomputed here.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from hil.cli import main as hil_main
from hil.campaign.runner import EXIT_FAILED_RUNS
from hil.campaign.execution import RunRecord, RunTask, execute
from hil.campaign.aggregate import COLUMNS, condition_row, results_markdown
from hil.campaign.spec import load_campaign, resolve_run_config, select_seeds
from hil.controllers.interface import Controller
from hil.errors import ConfigError
from hil.log.reader import read_log
from tests.dask_processes import interrupt, read_until, start_campaign

ROOT = Path(__file__).resolve().parent.parent
PID = ROOT / "configs" / "cylinder-pid-sine.yaml"


class DiesAtTick50(Controller):
    """A law whose process dies mid-run (stands for a crash in native code)."""

    kind = "dies-at-tick-50"
    needs = frozenset({"x"})

    def reset(self) -> None:
        self.k = 0

    def update(self, meas, ref) -> float:
        self.k += 1
        if self.k == 50:
            os._exit(3)
        return 0.0


class RaisesWhenBuilt(Controller):
    """A law with a bug in its constructor: loading the campaign finds it (a config error)."""

    kind = "raises-when-built"
    needs = frozenset({"x"})

    def __init__(self, gains, ctx) -> None:
        raise RuntimeError("boom in the constructor")

    def reset(self) -> None:
        pass

    def update(self, meas, ref) -> float:
        return 0.0


class RaisesWhenStarted(Controller):
    """A law with a bug only a run reaches: ``internals()`` raises when the run sets up its log."""

    kind = "raises-when-started"
    needs = frozenset({"x"})

    def reset(self) -> None:
        pass

    def update(self, meas, ref) -> float:
        return 0.0

    def internals(self):
        raise RuntimeError("boom when the run starts")


def write_campaign(tmp_path: Path, body: dict, name: str = "c.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


def base_campaign(**extra) -> dict:
    body = {"name": "ci", "base": str(PID), "seeds": 2, "duration_s": 1.0, "conditions": [{"name": "pid"}]}
    body.update(extra)
    return body


# ---------------------------------------------------------------------------------------------
# campaign files: rejection with key paths


def rejected(tmp_path: Path, body: dict, **kw) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_campaign(write_campaign(tmp_path, body), **kw)
    return info.value


def test_unknown_top_level_key_is_named(tmp_path):
    err = rejected(tmp_path, base_campaign(sedes=3))
    assert err.path == "sedes" and "unknown key" in str(err) and "seeds" in str(err)


def test_unknown_condition_key_is_named(tmp_path):
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "a", "sett": {}}]))
    assert err.path == "conditions.0.sett"


def test_bad_override_value_names_the_campaign_key(tmp_path):
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "a"}, {"name": "b", "set": {"rig.load_mass": -1}}]))
    assert err.path == "conditions.1.set.rig.load_mass"
    assert "rig.load_mass" in str(err) and "greater than or equal to 0" in str(err) and "'b'" in str(err)


def test_override_of_an_unknown_config_key_is_named(tmp_path):
    err = rejected(tmp_path, base_campaign(set={"rig.lod_mass": 3.0}))
    assert err.path == "set.rig.lod_mass" and "unknown key" in str(err)


def test_product_level_override_is_named(tmp_path):
    err = rejected(tmp_path, base_campaign(conditions=[], products=[
        {"name": "p", "axes": {"load": {"light": {"rig.load_mass": 4.4}, "bad": {"reference.frequency_hz": 0}}}}]))
    assert err.path == "products.0.axes.load.bad.reference.frequency_hz"


def test_missing_base_file(tmp_path):
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "a", "base": "nowhere.yaml"}]))
    assert err.path == "conditions.0.base" and "nowhere.yaml" in str(err)
    err = rejected(tmp_path, {"name": "x", "conditions": [{"name": "a"}]})
    assert err.path == "conditions.0.base"


def test_duplicate_names_seeds_and_owned_keys(tmp_path):
    assert rejected(tmp_path, base_campaign(conditions=[{"name": "a"}, {"name": "a"}])).path == "conditions.1.name"
    assert rejected(tmp_path, base_campaign(seeds=0)).path == "seeds"
    assert rejected(tmp_path, base_campaign(seeds=[1, 1])).path == "seeds"
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "a", "set": {"seed": 4}}]))
    assert err.path == "conditions.0.set" and "seeds" in str(err)
    assert rejected(tmp_path, base_campaign(conditions=[{"name": "a/b"}])).path == "conditions.0.name"
    assert rejected(tmp_path, base_campaign(conditions=[])).path == ""


def test_thesis_rows_are_checked_against_the_condition(tmp_path):
    values = ROOT / "configs" / "campaigns" / "thesis-values.yaml"
    err = rejected(tmp_path, base_campaign(thesis_values=str(values), conditions=[
        {"name": "a", "set": {"rig.load_mass": 16.0}, "thesis": "pid-sine"}]))
    assert err.path == "conditions.0.thesis" and "load_mass is 9 kg in the thesis row, 16 kg" in str(err)
    err = rejected(tmp_path, base_campaign(thesis_values=str(values),
                                           conditions=[{"name": "a", "thesis": "pid-sinus"}]))
    assert err.path == "conditions.0.thesis" and "pid-sine" in str(err)
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "a", "thesis": "pid-sine"}]))
    assert err.path == "conditions.0.thesis" and "thesis_values" in str(err)
    ok = load_campaign(write_campaign(tmp_path, base_campaign(thesis_values=str(values), conditions=[
        {"name": "a", "thesis": "pid-sine"}])))
    assert ok.conditions[0].thesis.rmse == pytest.approx(10.2e-3)  # Table 6.5, PID, sine: 10.2 mm


def test_one_actuator_per_campaign(tmp_path):
    muscles = {"rig.actuator": "muscles", "rig.valves": None, "rig.load_mass": None,
               "controller.kind": "constant", "controller.gains": {"u": 0.0}}
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "a"}, {"name": "b", "set": muscles}]))
    assert err.path == "conditions.1" and "one actuator" in str(err)


def test_only_filters_and_reports_no_match(tmp_path):
    p = write_campaign(tmp_path, base_campaign(conditions=[{"name": "pid-a"}, {"name": "pid-b"}, {"name": "x"}]))
    assert [c.name for c in load_campaign(p, only=["pid-*"]).conditions] == ["pid-a", "pid-b"]
    with pytest.raises(ConfigError) as info:
        load_campaign(p, only=["nothing*"])
    assert info.value.path == "--only" and "pid-a" in str(info.value)


# ---------------------------------------------------------------------------------------------
# expansion


def test_products_and_override_precedence(tmp_path):
    body = base_campaign(
        set={"rig.load_mass": 4.4, "loop.duration_s": 3.0},
        conditions=[{"name": "own", "set": {"rig.load_mass": 16.0}}],
        products=[{"name": "p", "set": {"controller.gains.kp": 60.0},
                   "axes": {"f": {"slow": {"reference.frequency_hz": 0.05}, "fast": {"reference.frequency_hz": 0.2}},
                            "v": {"53": {}, "32": {"rig.valves": "3/2"}}},
                   "thesis": {}}],
    )
    body.pop("duration_s")
    camp = load_campaign(write_campaign(tmp_path, body))
    names = [c.name for c in camp.conditions]
    assert names == ["own", "p-slow-53", "p-slow-32", "p-fast-53", "p-fast-32"]
    own, p_fast_32 = camp.conditions[0], camp.conditions[4]
    assert own.load_mass == 16.0 and own.duration_s == 3.0               # condition set beats campaign set
    assert p_fast_32.load_mass == 4.4 and p_fast_32.valves == "3/2" and p_fast_32.frequency_hz == 0.2
    # the CLI duration beats every set; seeds come from the campaign
    camp = load_campaign(write_campaign(tmp_path, body), duration_s=0.5, seeds=3)
    assert {c.duration_s for c in camp.conditions} == {0.5}
    specs = camp.runs(tmp_path / "out")
    assert len(specs) == 15 and [s.seed for s in specs[:3]] == [1, 2, 3]
    assert dict(specs[0].overrides)["name"] == "own"
    assert specs[0].run_dir == str(tmp_path / "out" / "runs" / "own" / "seed-1")


def test_a_controller_that_cannot_be_built_is_refused_at_load_naming_the_condition(tmp_path):
    body = base_campaign(conditions=[{"name": "pid"}, {"name": "bug", "set": {
        "controller.kind": "tests.test_campaign:RaisesWhenBuilt", "controller.gains": {}}}])
    with pytest.raises(ConfigError) as exc:
        load_campaign(write_campaign(tmp_path, body))
    msg = str(exc.value)
    assert "condition 'bug'" in msg and "RuntimeError: boom in the constructor" in msg


def test_endpoint_default_and_socket(tmp_path):
    p = write_campaign(tmp_path, base_campaign(set={"driver.endpoint": "spawn://"}))
    overrides = dict((o.key, o.value) for o in load_campaign(p).conditions[0].overrides)
    assert overrides["driver.endpoint"] == "spawn://"   # the campaign's set beats its endpoint default
    p = write_campaign(tmp_path, base_campaign(set={"driver.endpoint": "inproc://"}))
    camp = load_campaign(p, endpoint="spawn://")     # --socket beats everything
    assert camp.endpoint == "spawn://"
    assert [o.value for o in camp.conditions[0].overrides if o.key == "driver.endpoint"][-1] == "spawn://"


def test_a_campaign_runs_only_on_the_emulator(tmp_path):
    err = rejected(tmp_path, base_campaign(conditions=[{"name": "rig", "set": {"driver.endpoint": "/dev/ttyACM0"}}]))
    assert err.path == "conditions.0.set.driver.endpoint" and "emulator only" in str(err)
    # and a worker refuses what a client sends it, whatever the client checked
    cfg = resolve_run_config(PID, [("driver.endpoint", "tcp://127.0.0.1:5555"), ("loop.duration_s", 0.1)])
    task = RunTask(index=0, condition="c", seed=1, config=cfg, run_dir=str(tmp_path / "r"))
    out = execute(task)
    assert out.record.exit_code == 1 and out.record.exit_reason.startswith("refused: driver.endpoint is 'tcp://")
    assert out.files == {} and not (tmp_path / "r").exists()
    cfg = resolve_run_config(PID, [("driver.endpoint", "inproc://"), ("loop.duration_s", 0.1)])
    out = execute(RunTask(index=0, condition="c", seed=1, config=cfg, run_dir="r", version="0.0.1"))
    assert out.record.exit_reason.startswith("refused: the client runs pneuhil 0.0.1, this worker")
    out = execute(RunTask(index=0, condition="c", seed=1, config=cfg, run_dir="r"))   # the files come back
    assert out.record.ok and out.record.ticks == 100 and sorted(out.files) == ["config.yaml", "log.mcap", "summary.json"]
    assert json.loads(out.files["summary.json"])["ticks"] == 100


def test_select_seeds():
    assert select_seeds(5) == (1, 2, 3, 4, 5)
    assert select_seeds([7, 3, 9], 2) == (7, 3)
    assert select_seeds([7, 3, 9], 5) == (7, 3, 9, 10, 11)
    with pytest.raises(ConfigError):
        select_seeds(5, 0)


# ---------------------------------------------------------------------------------------------
# statistics and tables


def _record(seed, rmse, sse=None, code=0, reason="completed"):
    metrics = {"rmse": rmse, "max_abs_error": 2 * rmse, "saturated_fraction": 0.01 * seed, "u_rms": 1.0 + seed}
    if sse is not None:
        metrics["sse"] = sse
    return RunRecord(index=seed, condition="c", seed=seed, run_dir=f"runs/c/seed-{seed}", exit_code=code,
                     exit_reason=reason, ticks=1000, metrics=metrics)


def test_condition_row_statistics_over_completed_runs(tmp_path):
    camp = load_campaign(write_campaign(tmp_path, base_campaign()))
    cond = camp.conditions[0]
    records = [_record(1, 1e-3, 0.5e-3), _record(2, 2e-3, 0.25e-3), _record(3, 4e-3, 0.75e-3),
               _record(4, 99.0, 99.0, code=4, reason="safety stop: position")]
    row = condition_row(cond, records)
    assert row["n_runs"] == 4 and row["n_ok"] == 3
    # by hand: mean of 1, 2, 4 mm is 7/3 mm; the farthest value, 4 mm, is 5/3 mm from it
    assert row["rmse_mean"] == pytest.approx(7e-3 / 3, rel=1e-12)
    assert row["rmse_maxdev"] == pytest.approx(5e-3 / 3, rel=1e-12)
    assert row["sse_mean"] == pytest.approx(0.5e-3, rel=1e-12) and row["sse_maxdev"] == pytest.approx(0.25e-3)
    assert row["saturated_fraction_max"] == pytest.approx(0.03) and row["u_rms_mean"] == pytest.approx(3.0)
    assert row["failures"] == [{"seed": 4, "exit_code": 4, "exit_reason": "safety stop: position"}]
    # a completed run without a metric leaves that metric empty rather than averaging fewer runs
    row = condition_row(cond, [_record(1, 1e-3, 0.5e-3), _record(2, 2e-3)])
    assert row["sse_mean"] is None and row["rmse_mean"] == pytest.approx(1.5e-3)
    row = condition_row(cond, [_record(1, 1e-3, code=4, reason="x")])
    assert row["n_ok"] == 0 and row["rmse_mean"] is None and row["rmse_maxdev"] is None


def test_markdown_units_are_labelled_and_scaled():
    row = {c: None for c in COLUMNS}
    row.update(condition="c", controller="pid", valves="5/3", reference="sine", load_mass=9.0, model_load_mass=9.0,
               frequency_hz=0.1, n_runs=2, n_ok=2, rmse_mean=0.0102, rmse_maxdev=0.00019, thesis=None, failures=[])
    results = {"campaign": "x", "description": "", "actuator": "cylinder", "seeds": [1, 2], "duration_s": 1.0,
               "endpoint": "inproc://", "interrupted": False, "n_ok": 2, "n_runs": 2, "units": {"position": "m"},
               "display": {"unit": "mm", "scale": 1e3}, "conditions": [row]}
    md = results_markdown(results)
    assert "RMSE (mm)" in md and "| 10.20 ± 0.19 |" in md
    results.update(actuator="muscles", units={"position": "rad"}, display={"unit": "deg", "scale": 180 / math.pi})
    row.update(rmse_mean=math.radians(0.63), rmse_maxdev=math.radians(0.02))
    md = results_markdown(results)
    assert "RMSE (deg)" in md and "| 0.630 ± 0.020 |" in md


# ---------------------------------------------------------------------------------------------
# end to end through the command


@pytest.fixture(scope="module")
def ci_campaign(tmp_path_factory):
    """A CI-sized campaign: PID nominal and 16 kg, a multistep PID (20 s, for the SSE), a constant
    5 V command that hits the end stop, and a law that kills its worker."""
    tmp = tmp_path_factory.mktemp("campaign")
    body = {
        "name": "ci",
        "base": str(PID),
        "seeds": 2,
        "set": {"loop.duration_s": 1.0},
        "conditions": [
            {"name": "pid"},
            {"name": "pid-16kg", "set": {"rig.load_mass": 16.0}},
            {"name": "pid-multistep", "set": {"reference.kind": "multistep", "loop.duration_s": 20.0}},
            {"name": "slam", "set": {"controller.kind": "constant", "controller.gains": {"u": 5.0}}},
            {"name": "crash", "set": {"controller.kind": "tests.test_campaign:DiesAtTick50", "controller.gains": {}}},
            {"name": "bug", "set": {"controller.kind": "tests.test_campaign:RaisesWhenStarted", "controller.gains": {}}},
        ],
    }
    path = write_campaign(tmp, body)
    out = tmp / "out"
    code = hil_main(["campaign", str(path), "--jobs", "2", "--out", str(out), "--quiet"])
    results = json.loads((out / "results.json").read_text())
    return path, out, code, results


def _summaries(out: Path, cond: dict) -> list[dict]:
    return [json.loads((out / run["run_dir"] / "summary.json").read_text()) for run in cond["runs"]]


def test_results_files_agree_with_the_runs(ci_campaign):
    _, out, code, results = ci_campaign
    assert code == EXIT_FAILED_RUNS          # two conditions failed; the others ran
    assert results["campaign"] == "ci" and results["actuator"] == "cylinder" and results["seeds"] == [1, 2]
    assert results["n_runs"] == 12 and results["n_ok"] == 6 and results["complete"] and not results["interrupted"]
    with open(out / "results.csv") as f:
        rows = {r["condition"]: r for r in csv.DictReader(f)}
    assert list(rows) == ["pid", "pid-16kg", "pid-multistep", "slam", "crash", "bug"]
    md = (out / "results.md").read_text()
    for name in ("pid", "pid-16kg", "pid-multistep"):
        cond = next(c for c in results["conditions"] if c["condition"] == name)
        sums = _summaries(out, cond)
        assert [s["seed"] for s in sums] == [1, 2] and all(s["exit_code"] == 0 for s in sums)
        metrics = ("rmse", "sse") if name == "pid-multistep" else ("rmse",)
        for m in metrics + ("max_abs_error", "u_rms"):
            v = np.array([s["metrics"][m] for s in sums])
            mean, maxdev = v.mean(), np.abs(v - v.mean()).max()
            assert float(rows[name][f"{m}_mean"]) == pytest.approx(mean, rel=1e-12, abs=1e-15)
            assert cond[f"{m}_mean"] == pytest.approx(mean, rel=1e-12, abs=1e-15)
            if f"{m}_maxdev" in rows[name]:
                assert float(rows[name][f"{m}_maxdev"]) == pytest.approx(maxdev, rel=1e-9, abs=1e-15)
        assert rows[name]["n_ok"] == "2" and rows[name]["failures"] == ""
        assert f"| {cond['rmse_mean'] * 1e3:.2f} ± {cond['rmse_maxdev'] * 1e3:.2f} |" in md
        assert [r["metrics"] for r in cond["runs"]] == [s["metrics"] for s in sums]
    assert rows["pid"]["sse_mean"] == "" and rows["pid-multistep"]["sse_mean"] != ""
    assert rows["pid-16kg"]["load_mass"] == "16.0" and rows["pid-16kg"]["model_load_mass"] == "16.0"
    assert rows["pid-multistep"]["reference"] == "multistep" and rows["pid-multistep"]["frequency_hz"] == ""
    assert "RMSE (mm)" in md


def test_a_failing_condition_is_recorded_and_the_campaign_carries_on(ci_campaign):
    _, out, _, results = ci_campaign
    by = {c["condition"]: c for c in results["conditions"]}
    slam = by["slam"]
    assert slam["n_ok"] == 0 and slam["rmse_mean"] is None
    assert [f["exit_code"] for f in slam["failures"]] == [4, 4]
    assert all(f["exit_reason"].startswith("safety stop: position") for f in slam["failures"])
    assert all(s["exit_code"] == 4 for s in _summaries(out, slam))
    crash = by["crash"]   # a law that kills its process: run again twice (the default bound), then recorded
    for run in crash["runs"]:
        assert run["exit_code"] == 1 and run["exit_reason"].startswith("worker process died 3 times under this run")
        assert [a["outcome"] for a in run["attempts"]] == ["worker died"] * 3
        assert all(a["worker"].startswith("tcp://127.0.0.1:") and a["worker"] in run["exit_reason"]
                   for a in run["attempts"])
    bug = by["bug"]
    assert [f["exit_reason"] for f in bug["failures"]] == ["error: RuntimeError: boom when the run starts"] * 2
    assert "boom when the run starts" in (out / bug["runs"][0]["run_dir"] / "error.txt").read_text()
    # the dead workers were replaced: every other run still ran to completion, once
    assert by["pid-multistep"]["n_ok"] == 2
    assert all(len(r["attempts"]) == 1 and r["attempts"][0]["worker"] == r["worker"] for r in by["pid"]["runs"])
    assert "Runs that did not complete" in (out / "results.md").read_text()


def test_seeds_change_the_noise_not_the_reference(ci_campaign):
    _, out, _, results = ci_campaign
    cond = next(c for c in results["conditions"] if c["condition"] == "pid")
    a, b = (read_log(out / run["run_dir"]) for run in cond["runs"])
    assert (a.seed, b.seed) == (1, 2)
    assert np.array_equal(a.columns["x_ref"], b.columns["x_ref"]) and len(a) == 1000
    assert not np.array_equal(a.columns["p1"], b.columns["p1"])                 # pressure transducer noise
    assert np.array_equal(a.columns["true/p_supply"], b.columns["true/p_supply"])
    cfg = yaml.safe_load((out / cond["runs"][0]["run_dir"] / "config.yaml").read_text())
    assert cfg["name"] == "pid" and cfg["driver"]["endpoint"] == "inproc://" and cfg["loop"]["duration_s"] == 1.0


def test_resume_reuses_completed_runs_and_reruns_the_rest(ci_campaign, tmp_path):
    path, out, _, first = ci_campaign
    stamp = (out / "runs" / "pid" / "seed-1" / "summary.json").stat().st_mtime_ns
    # without --resume an existing campaign directory is refused
    assert hil_main(["campaign", str(path), "--out", str(out), "--quiet"]) == 2
    code = hil_main(["campaign", str(path), "--jobs", "2", "--out", str(out), "--quiet", "--resume",
                              "--only", "pid*", "--only", "slam"])
    assert code == EXIT_FAILED_RUNS
    assert (out / "runs" / "pid" / "seed-1" / "summary.json").stat().st_mtime_ns == stamp
    again = json.loads((out / "results.json").read_text())
    by = {c["condition"]: c for c in again["conditions"]}
    assert [r["reused"] for r in by["pid"]["runs"]] == [True, True]
    assert [r["reused"] for r in by["slam"]["runs"]] == [False, False]
    old = next(c for c in first["conditions"] if c["condition"] == "pid")
    assert by["pid"]["rmse_mean"] == old["rmse_mean"]


def test_shared_dir_workers_write_the_runs_in_place(tmp_path):
    path = write_campaign(tmp_path, base_campaign(duration_s=0.5))
    out = tmp_path / "out"
    assert hil_main(["campaign", str(path), "--jobs", "2", "--out", str(out), "--quiet", "--shared-dir"]) == 0
    results = json.loads((out / "results.json").read_text())
    for run in results["conditions"][0]["runs"]:
        run_dir = out / run["run_dir"]
        assert run["ok"] and len(read_log(run_dir)) == 500 and (run_dir / "config.yaml").is_file()
        assert not run_dir.with_name(run_dir.name + ".partial").exists()


def test_plot_hook(tmp_path):
    path = write_campaign(tmp_path, base_campaign(seeds=1, duration_s=0.5))
    assert hil_main(["campaign", str(path), "--jobs", "1", "--out", str(tmp_path / "out"), "--quiet", "--plot"]) == 0
    run = json.loads((tmp_path / "out" / "results.json").read_text())["conditions"][0]["runs"][0]
    plot_notes = [n for n in run["notes"] if n.startswith("plot")]
    assert len(plot_notes) == 1
    assert plot_notes[0].startswith("plot: ") and plot_notes[0].endswith("plot.png")


def _live_processes_in_group(pgid: int) -> list[str]:
    """Command lines of the processes of group ``pgid`` that are not zombies (from /proc)."""
    live = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
            cmd = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) ": state ppid pgrp ...
        if int(fields[2]) == pgid and fields[0] != "Z":
            live.append(cmd)
    return live


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table from /proc")
def test_ctrl_c_stops_the_workers_cleanly(tmp_path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C does) while two 60 s runs are
    going on the local Dask cluster: both stop at a tick boundary with complete logs and
    summaries, the runs not started are recorded, results are written, and no worker is left
    behind."""
    path = write_campaign(tmp_path, base_campaign(seeds=3, duration_s=60.0))
    out = tmp_path / "out"
    proc = start_campaign(path, out, "--jobs", "2")
    read_until(proc, "started on tcp://", 2)
    err = interrupt(proc, after_s=1.0)
    assert proc.returncode == 130, err
    deadline = time.monotonic() + 10     # the cluster's processes leave on their own, soon after
    while _live_processes_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _live_processes_in_group(proc.pid) == []
    results = json.loads((out / "results.json").read_text())
    assert results["interrupted"] and not results["complete"]
    runs = {r["seed"]: r for r in results["conditions"][0]["runs"]}
    for seed in (1, 2):
        assert runs[seed]["exit_code"] == 130 and runs[seed]["exit_reason"].startswith("interrupted")
        assert 0 < runs[seed]["ticks"] < 60_000
        log = read_log(out / "runs" / "pid" / f"seed-{seed}")
        assert not log.truncated and len(log) == runs[seed]["ticks"]
    assert runs[3]["exit_reason"] == "not run: the campaign was stopped first"
    assert "--resume" in err


def test_a_worker_without_the_clients_files_runs_on_shipped_copies(tmp_path):
    """The data files a config names (rig.file, reference.path) go with its runs: a worker that
    does not hold the same contents at the same path runs on copies and says so; the run's
    config.yaml names the client's files. A worker that holds them runs on them, without a copy."""
    from hil.campaign.execution import input_files
    from hil.config.experiment_config import read_config

    client = tmp_path / "client"
    client.mkdir()
    rig = client / "my-cylinder.yaml"
    rig.write_text((ROOT / "configs" / "rigs" / "cylinder.yaml").read_text())
    table = client / "ref.csv"
    table.write_text("t,x\n" + "".join(f"{0.05 * i},{0.01 * i}\n" for i in range(8)))
    cfg_file = client / "run.yaml"
    cfg_file.write_text(
        "name: shipped\nseed: 1\nrig: {actuator: cylinder, file: my-cylinder.yaml, load_mass: 9.0}\n"
        "controller: {kind: pid, gains: {kp: 75.0, ki: 0.1, kd: 3.0}}\n"
        "reference: {kind: table, path: ref.csv}\n"
        "loop: {rate_hz: 1000, duration_s: 0.3}\ndriver: {endpoint: 'inproc://', mode: lockstep}\n")
    cfg = read_config(cfg_file)
    inputs = input_files(cfg)
    assert set(inputs) == {str(rig), str(table)}

    def run(name: str):
        return execute(RunTask(index=0, condition="c", seed=1, config=cfg, run_dir=str(tmp_path / name),
                               inputs=inputs))

    in_place = run("in-place")
    assert in_place.record.ok, in_place.record.exit_reason
    assert not [n for n in in_place.record.notes if "shipped" in n]
    rig.write_text(rig.read_text().replace("name:", "# edited on this worker\nname:", 1))  # other contents
    table.unlink()  # not on this worker
    shipped = run("shipped")
    assert shipped.record.ok, shipped.record.exit_reason
    assert sorted(n.split(":")[0] for n in shipped.record.notes if "shipped" in n) == ["reference.path", "rig.file"]
    assert shipped.record.metrics["rmse"] == in_place.record.metrics["rmse"]  # the client's files, the same run
    recorded = yaml.safe_load(shipped.files["config.yaml"])
    assert recorded["rig"]["file"] == str(rig) and recorded["reference"]["path"] == str(table)
