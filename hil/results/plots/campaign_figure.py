"""A campaign's figure: per condition, the emulator's RMSE (and SSE) next to the thesis's.

Horizontal grouped bars, one group per condition in the campaign's order, so long condition
names stay readable; the SSE panel sits under the RMSE panel with the same bar thickness: the emulator's mean over the seeds (error bar: largest deviation from it)
and the thesis's mean over its five rig tests (error bar: its largest deviation). The SSE panel
appears when any condition has an SSE (the multistep reference). The value axes are
logarithmic, every bar starting at a decade below the smallest value, so that sub-millimetre
bars stay readable next to PID's tens of millimetres. Axes labels: ``"rmse"`` and
``"sse"`` (:data:`CAMPAIGN_PANELS`); the bar containers are labelled ``"emulator"`` and
``"thesis"``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from hil.results.plots.panels import legend, panel, set_title
from hil.results.plots.style import COLORS, figure, style
from hil.results.tables import campaign_table

if TYPE_CHECKING:
    from hil.results.tables import CampaignResults

__all__ = ["CAMPAIGN_PANELS", "CAMPAIGN_FIGURE", "campaign_figure"]

CAMPAIGN_PANELS = ("rmse", "sse")
#: file name of the campaign figure inside the campaign directory
CAMPAIGN_FIGURE = "campaign.png"

_BAR = 0.38


def _floor(values) -> float:
    """The log axis' left edge: a decade boundary below the smallest positive value."""
    pos = values[np.isfinite(values) & (values > 0)]
    return 10.0 ** (math.floor(math.log10(pos.min())) if pos.size else -1)


def _bars(ax, names, emu, emu_dev, thesis, thesis_dev, unit: str, what: str) -> None:
    y = np.arange(len(names), dtype=float)
    nan = float("nan")

    def arr(values):
        return np.array([nan if v is None else v for v in values], dtype=float)

    e, ed, t, td = arr(emu), arr(emu_dev), arr(thesis), arr(thesis_dev)
    # log scale: a PID at 20-28 mm beside sub-millimetre bars would flatten them on a linear axis.
    # Every bar starts at the axis' left edge; its right end is the value.
    lo = _floor(np.concatenate([e, t]))
    err_kw = {"elinewidth": 0.8, "capsize": 2.0, "ecolor": "#333333"}

    def draw(offset, values, devs, color, label):
        ok = np.isfinite(values) & (values > lo)
        width = np.where(ok, values - lo, 0.0)
        dev = np.where(np.isfinite(devs) & ok, devs, 0.0)
        lower = np.minimum(dev, np.where(ok, values - lo, 0.0) * 0.999)  # never below the axis
        ax.barh(y + offset, width, _BAR, left=lo, xerr=np.vstack([lower, dev]), color=color, label=label,
                error_kw=err_kw)
        return dev

    ed0 = draw(-_BAR / 2, e, ed, COLORS["emulator"], "emulator")
    td0 = draw(_BAR / 2, t, td, COLORS["thesis"], "thesis (rig)")
    ends = np.concatenate([e + ed0, t + td0])
    span = np.nanmax(np.where(np.isfinite(ends), ends, lo))
    # value labels just right of the bar ends (after the error bar); "no run" where a condition has none
    for yi, v, dv in zip(y, e, ed0):
        text = "no run" if np.isnan(v) else f"{v:.2f}"
        ax.text((lo if np.isnan(v) else v + dv) * 1.06, yi - _BAR / 2, text, va="center",
                fontsize=7, color=COLORS["emulator"])
    for yi, v, dv in zip(y, t, td0):
        text = "—" if np.isnan(v) else f"{v:.2f}"
        ax.text((lo if np.isnan(v) else v + dv) * 1.06, yi + _BAR / 2, text, va="center",
                fontsize=7, color="#555555")
    ax.set_yticks(y, names)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.xaxis.set_minor_formatter(NullFormatter())  # decade labels only (a short axis labels its minors)
    ax.set_xlim(lo, span * 3.0)  # room for the value labels
    ax.set_xlabel(f"{what} ({unit}, log scale)")
    ax.grid(axis="y", visible=False)
    legend(ax)


def _name(row) -> str:
    """A bar group's label: the condition and what runs in it (the law and its estimators)."""
    return f"{row['condition']} · {row['controller']}" if row.get("controller") else row["condition"]


def campaign_figure(campaign: CampaignResults, *, width_in: float = 9.0) -> Figure:
    """Grouped bars of the campaign's conditions, emulator vs thesis (display units)."""
    table = campaign_table(campaign)
    rows = table.rows
    if not rows:
        raise ValueError(f"campaign {campaign.name!r} has no conditions to plot")
    sse_rows = [r for r in rows if r["sse"] is not None or r["thesis_sse"] is not None]
    counts = [len(rows)] + ([len(sse_rows)] if sse_rows else [])
    # stacked panels with heights in proportion to their bar groups: every group equally thick
    height = 0.3 * sum(counts) + 1.1 * len(counts) + 0.9
    with style():
        fig = figure(width_in, height)
        gs = fig.add_gridspec(len(counts), 1, height_ratios=[c + 2.0 for c in counts])
        ax = panel(fig.add_subplot(gs[0, 0]), "rmse", "RMSE per condition")
        _bars(ax, [_name(r) for r in rows], [r["rmse"] for r in rows], [r["rmse_maxdev"] for r in rows],
              [r["thesis_rmse"] for r in rows], [r["thesis_rmse_maxdev"] for r in rows], campaign.unit, "RMSE")
        if sse_rows:
            ax2 = panel(fig.add_subplot(gs[1, 0]), "sse", "SSE per condition (multistep input)")
            _bars(ax2, [_name(r) for r in sse_rows], [r["sse"] for r in sse_rows],
                  [r["sse_maxdev"] for r in sse_rows], [r["thesis_sse"] for r in sse_rows],
                  [None] * len(sse_rows), campaign.unit, "SSE")
        d = campaign.data
        seeds = campaign.seeds
        detail = [campaign.actuator,
                  f"emulator: mean ± largest deviation over {len(seeds)} seed{'s' if len(seeds) != 1 else ''}"
                  + (f", {d['duration_s']:g} s runs" if d.get("duration_s") else ""),
                  "thesis: mean ± largest deviation over five rig tests"]
        set_title(fig, [f"Campaign {campaign.name}", " · ".join(detail)])
    return fig
