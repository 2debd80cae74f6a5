"""``hil report RUN [RUN ...] | CAMPAIGN [--format md|csv|json]``: the metrics table.

- Runs: one row per run directory: what ran (law, valves, load and the model's load, reference)
  and how well (RMSE, max |e|, SSE for the multistep reference, the same against the emulator's
  true position where logged, saturated share, u_rms, ticks, how it ended).
- A campaign (a directory holding ``results.json``, written by ``hil campaign``): one row per
  condition with the emulator's mean and largest deviation over the seeds next to the thesis's
  rig values and their ratio, for RMSE and SSE; and a figure of the same
  (:func:`hil.results.plots.campaign_figure.campaign_figure`), saved as ``CAMPAIGN/campaign.png`` unless told
  otherwise.

Tables are in display units: positions in mm (cylinder) or degrees (muscles), each header naming
its unit; the SI values stay in ``summary.json`` and ``results.json``. ``md`` is a Markdown table
for a README or a paper draft (mean ± deviation in one cell); ``csv`` and ``json`` give every
number its own column, plus a ``unit`` column, for a spreadsheet or a script.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from hil.errors import HilError
from hil.results.units import display_units
from hil.results.labels import controller_name
from hil.results.rundata import load_run

__all__ = [
    "FORMATS",
    "RESULTS_FILENAME",
    "ReportError",
    "Column",
    "Table",
    "CampaignResults",
    "is_campaign",
    "load_campaign",
    "run_table",
    "timing_table",
    "campaign_table",
    "format_table",
    "report",
]

FORMATS = ("md", "csv", "json")
RESULTS_FILENAME = "results.json"


class ReportError(HilError, ValueError):
    """A path that is neither a run nor a campaign, or a results file that cannot be read."""

    exit_code = 2


# -- tables ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Column:
    """One column of a table.

    key:     the row field (and the csv/json column name)
    header:  the Markdown header; ``{u}`` is replaced by the table's position unit (mm, deg)
    digits:  decimals of a float (None: the value as text)
    pm:      key of the deviation shown as ``± dev`` in the same Markdown cell (its own column in
             csv/json)
    md:      False to leave the column out of the Markdown table (it is folded into another's cell)
    numeric: right-aligned in Markdown (implied by ``digits`` or ``pm``)
    """

    key: str
    header: str
    digits: int | None = None
    pm: str | None = None
    md: bool = True
    numeric: bool = False


@dataclass
class Table:
    """A report: rows of display-unit values under ``columns``.

    unit: the position unit of the rows ("mm" or "deg"), or "" when rows mix actuators (each row
          then carries its own ``unit``)
    """

    kind: str
    title: str
    columns: list[Column]
    rows: list[dict[str, Any]]
    unit: str
    notes: list[str] = field(default_factory=list)


def _scaled(value: Any, scale: float) -> float | None:
    """``value · scale``, to 12 significant digits (so that 1.3e-3 m shows as 1.3 mm, not
    1.3000000000000003); None for a missing or non-finite value."""
    if value is None or isinstance(value, bool):
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return float(f"{v * scale:.12g}") if math.isfinite(v) else None


def _ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or b == 0:
        return None
    return float(f"{a / b:.12g}")


def _cell(value: Any, digits: int | None) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        if digits is None:
            return f"{value:g}"
        return f"{value:.{digits}f}"
    return str(value)


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _markdown(table: Table) -> str:
    cols = [c for c in table.columns if c.md]
    mixed = not table.unit
    header = [c.header.format(u=table.unit) if not mixed else c.header.format(u="unit").replace(" (unit)", "")
              for c in cols]
    if mixed:
        header.append("unit")
    lines = [f"## {table.title}", "", "| " + " | ".join(_md_escape(h) for h in header) + " |"]
    aligns = []
    for c in cols:
        numeric = c.numeric or c.digits is not None or c.pm is not None
        aligns.append("---:" if numeric else "---")
    if mixed:
        aligns.append("---")
    lines.append("|" + "|".join(aligns) + "|")
    for row in table.rows:
        cells = []
        for c in cols:
            text = _cell(row.get(c.key), c.digits)
            if c.pm is not None and row.get(c.key) is not None and row.get(c.pm) is not None:
                text += f" ± {_cell(row[c.pm], c.digits)}"
            cells.append(_md_escape(text))
        if mixed:
            cells.append(row.get("unit", ""))
        lines.append("| " + " | ".join(cells) + " |")
    if table.notes:
        lines.append("")
        lines.extend(table.notes)
    return "\n".join(lines) + "\n"


def _csv_keys(table: Table) -> list[str]:
    keys = []
    for c in table.columns:
        keys.append(c.key)
        if c.pm is not None and c.pm not in keys:
            keys.append(c.pm)
    keys.append("unit")
    return list(dict.fromkeys(keys))


def _csv(table: Table) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    keys = _csv_keys(table)
    w.writerow(keys)
    for row in table.rows:
        out = []
        for k in keys:
            v = row.get(k, table.unit if k == "unit" else None)
            out.append("" if v is None else (repr(v) if isinstance(v, float) else str(v)))
        w.writerow(out)
    return buf.getvalue()


def _json(table: Table) -> str:
    keys = _csv_keys(table)
    headers = {c.key: c.header for c in table.columns}
    doc = {
        "kind": table.kind,
        "title": table.title,
        "unit": table.unit or None,
        "columns": [{"key": k, "header": headers.get(k, k).format(u=table.unit or "unit")} for k in keys],
        "rows": [{k: row.get(k, table.unit if k == "unit" else None) for k in keys} for row in table.rows],
        "notes": table.notes,
    }
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def format_table(table: Table, fmt: str) -> str:
    """The table as ``md``, ``csv`` or ``json`` text."""
    if fmt == "md":
        return _markdown(table)
    if fmt == "csv":
        return _csv(table)
    if fmt == "json":
        return _json(table)
    raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")


def _uniform_unit(units: Sequence[str]) -> str:
    return units[0] if units and len(set(units)) == 1 else ""


# -- runs ------------------------------------------------------------------------------------------
RUN_COLUMNS = [
    Column("run", "run"),
    Column("controller", "controller"),
    Column("valves", "valves"),
    Column("load_mass", "load (kg)", numeric=True),
    Column("model_load_mass", "model load (kg)", numeric=True),
    Column("reference", "reference"),
    Column("rmse", "RMSE ({u})", 3),
    Column("max_abs_error", "max |e| ({u})", 3),
    Column("sse", "SSE ({u})", 3),
    Column("rmse_true", "RMSE, true x ({u})", 3),
    Column("saturated_pct", "saturated (%)", 1),
    Column("u_rms", "u_rms (V)", 2),
    Column("duration_s", "duration (s)", None, numeric=True),
    Column("exit_reason", "ended"),
]


def run_row(run) -> dict[str, Any]:
    """One run's row (display units). ``run`` is a :class:`hil.results.plots.RunData`."""
    u = display_units(run.actuator).position
    m = run.metrics
    sat = _scaled(m.get("saturated_fraction"), 100.0)
    ticks = run.summary.get("ticks")
    period = run.log.period_s
    return {
        "run": run.name if run.path.name == run.name else f"{run.name} ({run.path.name})",
        "path": str(run.path),
        "controller": run.controller_text(),
        "valves": run.valves,
        "load_mass": run.load_mass,
        "model_load_mass": run.model_load_mass,
        "reference": run.reference_text(),
        "rmse": _scaled(m.get("rmse"), u.scale),
        "max_abs_error": _scaled(m.get("max_abs_error"), u.scale),
        "sse": _scaled(m.get("sse"), u.scale),
        "rmse_true": _scaled(m.get("rmse_true"), u.scale),
        "saturated_pct": sat,
        "u_rms": _scaled(m.get("u_rms"), 1.0),
        "duration_s": round(ticks * period, 6) if isinstance(ticks, int) and period else None,
        "exit_reason": run.exit_reason or ("no summary (killed?)" if not run.summary else None),
        "unit": u.name,
    }


def run_table(runs: Sequence) -> Table:
    """The metrics of ``runs`` (:class:`hil.results.plots.RunData`), one row each."""
    rows = [run_row(r) for r in runs]
    unit = _uniform_unit([r["unit"] for r in rows])
    cols = list(RUN_COLUMNS)
    if all(r["sse"] is None for r in rows):
        cols = [c for c in cols if c.key != "sse"]
    if all(r["rmse_true"] is None for r in rows):
        cols = [c for c in cols if c.key != "rmse_true"]
    title = f"Run {rows[0]['run']}" if len(rows) == 1 else f"{len(rows)} runs"
    return Table("runs", title, cols, rows, unit)


TIMING_COLUMNS = [
    Column("run", "run"),
    Column("stage", "stage"),
    Column("p50_us", "p50 (µs)", 1),
    Column("p99_us", "p99 (µs)", 1),
    Column("p999_us", "p99.9 (µs)", 1),
    Column("max_us", "max (µs)", 1),
]


def timing_table(runs: Sequence) -> Table | None:
    """Where the ticks of ``runs`` went: p50/p99/p99.9/max of each stage of a tick and of the whole
    work (from ``summary.json``'s ``timing.stages_us``), one row per run and stage; None if no run
    has stage times (older runs)."""
    rows = []
    notes = []
    for run in runs:
        timing = run.summary.get("timing") or {}
        stages = timing.get("stages_us") or {}
        name = run.name if run.path.name == run.name else f"{run.name} ({run.path.name})"
        for stage, q in stages.items():
            if isinstance(q, dict):
                rows.append({"run": name, "stage": stage, "p50_us": q.get("p50"), "p99_us": q.get("p99"),
                             "p999_us": q.get("p999"), "max_us": q.get("max"), "unit": "µs"})
        first = stages.get("first_tick_work")
        work = stages.get("work") or {}
        if first is not None and work.get("p50"):
            notes.append(f"{name}: first tick {first:.1f} µs of work, {first / work['p50']:.2f}× the median; "
                         f"{timing.get('clock', '?')} clock")
    if not rows:
        return None
    title = f"Tick budget of {rows[0]['run']}" if len(runs) == 1 else f"Tick budget of {len(runs)} runs"
    return Table("timing", title, list(TIMING_COLUMNS), rows, "µs", notes)


# -- campaigns -------------------------------------------------------------------------------------
@dataclass
class CampaignResults:
    """A campaign's ``results.json`` (written by ``hil campaign``), read for reports and figures.

    rows are the per-condition records as stored (SI: m or rad); ``unit``/``scale`` convert
    positions to the display unit (``value_shown = scale · value_si``).
    """

    path: Path
    name: str
    actuator: str
    unit: str
    scale: float
    rows: list[dict[str, Any]]
    data: dict[str, Any]

    @property
    def seeds(self) -> list[int]:
        return list(self.data.get("seeds") or [])

    def run_dirs(self, condition: str) -> list[Path]:
        """The run directories of one condition (absolute)."""
        for row in self.rows:
            if row.get("condition") == condition:
                return [self.path / r["run_dir"] for r in row.get("runs") or [] if r.get("run_dir")]
        raise KeyError(f"campaign {self.name!r} has no condition {condition!r}")


def is_campaign(path: str | Path) -> bool:
    """True if ``path`` is a campaign output directory (it holds results.json)."""
    return (Path(path) / RESULTS_FILENAME).is_file()


def load_campaign(path: str | Path) -> CampaignResults:
    """Read ``results.json`` of a campaign directory (or the file itself)."""
    path = Path(path)
    file = path if path.is_file() else path / RESULTS_FILENAME
    try:
        data = json.loads(file.read_text())
    except FileNotFoundError:
        raise ReportError(f"{path} is not a campaign directory: no {RESULTS_FILENAME} in it") from None
    except (OSError, ValueError) as exc:
        raise ReportError(f"cannot read {file}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("conditions"), list):
        raise ReportError(f"{file} is not a campaign results file (no 'conditions' list)")
    actuator = data.get("actuator") or "cylinder"
    try:
        pos = display_units(actuator).position
    except ValueError as exc:
        raise ReportError(f"{file}: {exc}") from None
    return CampaignResults(path=file.parent, name=str(data.get("campaign") or file.parent.name),
                           actuator=actuator, unit=pos.name, scale=pos.scale,
                           rows=[r for r in data["conditions"] if isinstance(r, dict)], data=data)


CAMPAIGN_COLUMNS = [
    Column("condition", "condition"),
    Column("controller", "controller"),
    Column("valves", "valves"),
    Column("reference", "reference"),
    Column("load_mass", "load (kg)", numeric=True),
    Column("model_load_mass", "model load (kg)", numeric=True),
    Column("frequency_hz", "f (Hz)", numeric=True),
    Column("rmse", "RMSE emulator ({u})", 2, pm="rmse_maxdev"),
    Column("rmse_maxdev", "RMSE max deviation ({u})", 2, md=False),
    Column("thesis_rmse", "RMSE thesis ({u})", 2, pm="thesis_rmse_maxdev"),
    Column("thesis_rmse_maxdev", "thesis RMSE max deviation ({u})", 2, md=False),
    Column("rmse_ratio", "RMSE ratio", 2),
    Column("sse", "SSE emulator ({u})", 2, pm="sse_maxdev"),
    Column("sse_maxdev", "SSE max deviation ({u})", 2, md=False),
    Column("thesis_sse", "SSE thesis ({u})", 2),
    Column("sse_ratio", "SSE ratio", 2),
    Column("runs_ok", "runs ok", numeric=True),
]


def campaign_row(row: Mapping[str, Any], scale: float) -> dict[str, Any]:
    """One condition's row of the campaign table (display units); ratios are emulator / thesis."""
    out: dict[str, Any] = {k: row.get(k) for k in ("condition", "controller", "valves", "reference",
                                                   "load_mass", "model_load_mass", "frequency_hz")}
    if isinstance(row.get("label"), str):
        out["controller"] = row["label"]  # the law and its estimators (hil.results.labels)
    elif isinstance(out["controller"], str):
        out["controller"] = controller_name(out["controller"])
    for key, src in (("rmse", "rmse_mean"), ("rmse_maxdev", "rmse_maxdev"), ("sse", "sse_mean"),
                     ("sse_maxdev", "sse_maxdev"), ("thesis_rmse", "thesis_rmse"),
                     ("thesis_rmse_maxdev", "thesis_rmse_maxdev"), ("thesis_sse", "thesis_sse")):
        out[key] = _scaled(row.get(src), scale)
    out["rmse_ratio"] = _ratio(out["rmse"], out["thesis_rmse"])
    out["sse_ratio"] = _ratio(out["sse"], out["thesis_sse"])
    n_ok, n_runs = row.get("n_ok"), row.get("n_runs")
    out["runs_ok"] = f"{n_ok}/{n_runs}" if n_ok is not None and n_runs is not None else None
    return out


def campaign_table(campaign: CampaignResults) -> Table:
    """The campaign's conditions, emulator next to thesis (display units)."""
    rows = [campaign_row(r, campaign.scale) for r in campaign.rows]
    for r in rows:
        r["unit"] = campaign.unit
    cols = list(CAMPAIGN_COLUMNS)
    if all(r["sse"] is None and r["thesis_sse"] is None for r in rows):
        cols = [c for c in cols if not c.key.startswith(("sse", "thesis_sse"))]
    d = campaign.data
    seeds = campaign.seeds
    notes = [f"{campaign.actuator}; emulator: mean ± largest deviation over {len(seeds)} seed"
             f"{'s' if len(seeds) != 1 else ''}"
             + (f" of {d['duration_s']:g} s runs" if d.get("duration_s") else "")
             + "; thesis: mean ± largest deviation over its five rig tests; ratio = emulator / thesis."]
    if d.get("interrupted") or d.get("complete") is False:
        notes.append("The campaign did not finish: conditions without runs are empty.")
    return Table("campaign", f"Campaign {campaign.name}", cols, rows, campaign.unit, notes)


# -- entry points ----------------------------------------------------------------------------------
def report(paths: Sequence[str | Path], fmt: str = "md", *, timing: bool = False) -> str:
    """The report of a campaign directory, or of one or more run directories, as text.

    Runs: the metrics table, and in Markdown also the tick budget (:func:`timing_table`);
    ``timing`` gives the tick budget alone, in any format."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise ReportError("nothing to report: give a run or campaign directory")
    campaigns = [p for p in paths if is_campaign(p)]
    if campaigns:
        if len(paths) > 1:
            raise ReportError("give one campaign directory, or run directories only")
        return format_table(campaign_table(load_campaign(paths[0])), fmt)
    runs = [load_run(p) for p in paths]
    budget = timing_table(runs)
    if timing:
        if budget is None:
            raise ReportError("no stage times in these runs (recorded by runs of this version on)")
        return format_table(budget, fmt)
    text = format_table(run_table(runs), fmt)
    if fmt == "md" and budget is not None:
        text += "\n" + format_table(budget, fmt)
    return text
