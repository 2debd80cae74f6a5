"""The campaign figure: emulator and thesis bars per condition, in display units."""

from __future__ import annotations

import math

import pytest
from matplotlib.container import BarContainer

from hil.results.plots import campaign_figure, plot_campaign
from hil.results.tables import load_campaign
from tests.test_report import ROWS, campaign_row, write_campaign


def bars(ax, label):
    (c,) = [c for c in ax.containers if isinstance(c, BarContainer) and c.get_label() == label]
    return c


def widths(container):
    """Where each bar ends (the value it shows; on the log axis every bar starts at its left edge);
    0 for a condition without a bar."""
    return [p.get_x() + p.get_width() if p.get_width() > 0 else 0.0 for p in container.patches]


def panel(fig, key):
    (ax,) = [a for a in fig.axes if a.get_label() == key]
    return ax


@pytest.fixture(scope="module")
def fig(tmp_path_factory):
    return campaign_figure(load_campaign(write_campaign(tmp_path_factory.mktemp("camp"), ROWS)))


def test_rmse_bars_per_condition(fig):
    ax = panel(fig, "rmse")
    # each group names its condition and what runs in it
    ticks = [t.get_text() for t in ax.get_yticklabels()]
    assert [t.split(" · ")[0] for t in ticks] == [r["condition"] for r in ROWS]
    assert all(" · " in t for t in ticks)
    # the made-up emulator means and the thesis's Table 6.5 values, in mm; no run -> no bar
    assert widths(bars(ax, "emulator")) == pytest.approx([2.50, 1.30, 20.0, 0.0])
    assert widths(bars(ax, "thesis (rig)")) == pytest.approx([1.94, 1.11, 10.2, 4.31])
    assert ax.get_xlabel() == "RMSE (mm, log scale)"
    assert ax.get_xscale() == "log" and ax.get_xlim()[0] == pytest.approx(1.0)  # a decade below 1.11 mm
    assert "no run" in [t.get_text() for t in ax.texts]
    # conditions read top to bottom in the campaign's order
    ys = [p.get_y() for p in bars(ax, "emulator").patches]
    assert ys == sorted(ys)
    assert ax.yaxis_inverted()


def test_error_bars_are_the_largest_deviations(fig):
    err = bars(panel(fig, "rmse"), "emulator").errorbar
    segments = err.lines[2][0].get_segments()
    half = [abs(s[1][0] - s[0][0]) / 2 for s in segments]
    assert half == pytest.approx([0.10, 0.05, 0.4, 0.0])


def test_sse_panel_only_has_the_multistep_conditions(fig):
    ax = panel(fig, "sse")
    assert [t.get_text().split(" · ")[0] for t in ax.get_yticklabels()] == ["dabsmc-multistep", "pid-multistep"]
    assert widths(bars(ax, "emulator")) == pytest.approx([0.60, 0.0])
    assert widths(bars(ax, "thesis (rig)")) == pytest.approx([0.53, 2.29])
    assert ax.get_xlabel() == "SSE (mm, log scale)"


def test_title_says_how_the_numbers_were_made(fig):
    texts = [t.get_text() for t in fig.texts]
    assert texts[0] == "Campaign fixture"
    assert "cylinder" in texts[1] and "5 seeds" in texts[1] and "20 s runs" in texts[1]


def test_a_sine_only_campaign_has_no_sse_panel(tmp_path):
    f = campaign_figure(load_campaign(write_campaign(tmp_path, [ROWS[0], ROWS[2]])))
    assert [a.get_label() for a in f.axes] == ["rmse"]


def test_muscle_campaign_in_degrees(tmp_path):
    deg = math.pi / 180
    row = campaign_row("pam-sine", "dabsmc", "sine", None, None, None, None)
    row.update(rmse_mean=0.12 * deg, rmse_maxdev=0.01 * deg, thesis_rmse=0.09 * deg, thesis_rmse_maxdev=0.002 * deg)
    f = campaign_figure(load_campaign(write_campaign(tmp_path, [row], actuator="muscles")))
    ax = panel(f, "rmse")
    assert ax.get_xlabel() == "RMSE (deg, log scale)"
    assert widths(bars(ax, "emulator")) == pytest.approx([0.12])


def test_plot_campaign_writes_into_the_campaign_directory(tmp_path):
    d = write_campaign(tmp_path, ROWS)
    out = plot_campaign(d)
    assert out == d / "campaign.png" and out.stat().st_size > 10_000
