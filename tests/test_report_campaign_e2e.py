"""A real (CI-sized) campaign through ``hil campaign --plot``, then ``hil report`` on its output:
the numbers in the report and the bars of the figure are the runs' own, and the thesis's."""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import pytest
import yaml
from matplotlib.container import BarContainer

from hil.results import tables as rep
from hil.campaign.runner import run_campaign
from hil.campaign.spec import load_campaign as load_campaign_file
from hil.results.plots import campaign_figure

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("e2e")
    spec = {
        "name": "e2e", "base": str(ROOT / "configs" / "cylinder-pid-sine.yaml"), "seeds": [1, 2],
        "duration_s": 0.4, "endpoint": "inproc://",
        "thesis_values": str(ROOT / "configs" / "campaigns" / "thesis-values.yaml"),
        "conditions": [{"name": "pid-sine", "thesis": "pid-sine"},
                       {"name": "pid-soft", "set": {"controller.gains.kp": 30.0}}],
    }
    path = root / "e2e.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    result = run_campaign(load_campaign_file(path), root / "out", jobs=1, plot=True)
    assert result.results["n_ok"] == 4
    return root / "out"


def rmse_mm(run_dirs) -> list[float]:
    return [1e3 * json.loads((d / "summary.json").read_text())["metrics"]["rmse"] for d in run_dirs]


def test_every_run_got_its_figure(campaign_dir):
    for cond in ("pid-sine", "pid-soft"):
        for seed in (1, 2):
            assert (campaign_dir / "runs" / cond / f"seed-{seed}" / "plot.png").stat().st_size > 10_000


def test_report_has_the_runs_means_and_the_thesis_value(campaign_dir):
    camp = rep.load_campaign(campaign_dir)
    doc = json.loads(rep.report([campaign_dir], "json"))
    rows = {r["condition"]: r for r in doc["rows"]}
    for cond in ("pid-sine", "pid-soft"):
        values = rmse_mm(camp.run_dirs(cond))
        mean = statistics.fmean(values)
        assert rows[cond]["rmse"] == pytest.approx(mean, rel=1e-9)
        assert rows[cond]["rmse_maxdev"] == pytest.approx(max(abs(v - mean) for v in values), rel=1e-6, abs=1e-9)
    # thesis Table 6.5, PID, 5/3-way, sine: 10.2 mm mean, 0.19 mm deviation
    assert rows["pid-sine"]["thesis_rmse"] == pytest.approx(10.2)
    assert rows["pid-sine"]["thesis_rmse_maxdev"] == pytest.approx(0.19)
    assert rows["pid-sine"]["rmse_ratio"] == pytest.approx(rows["pid-sine"]["rmse"] / 10.2)
    assert rows["pid-soft"]["thesis_rmse"] is None and rows["pid-soft"]["runs_ok"] == "2/2"
    assert rows["pid-sine"]["controller"] == "PID (thesis estimators)"  # names its estimators


def test_figure_bars_are_the_report_numbers(campaign_dir):
    camp = rep.load_campaign(campaign_dir)
    fig = campaign_figure(camp)
    (ax,) = [a for a in fig.axes if a.get_label() == "rmse"]
    emu = [c for c in ax.containers if isinstance(c, BarContainer) and c.get_label() == "emulator"][0]
    means = [statistics.fmean(rmse_mm(camp.run_dirs(c))) for c in ("pid-sine", "pid-soft")]
    assert [p.get_x() + p.get_width() for p in emu.patches] == pytest.approx(means)  # log axis: bars end at the value
    assert [a.get_label() for a in fig.axes] == ["rmse"]  # sine only: no SSE panel
