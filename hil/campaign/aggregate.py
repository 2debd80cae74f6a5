"""A campaign's results: per-condition statistics over the seeds, and the three files.

:func:`build_results` turns the run records into one plain dict (what ``results.json`` holds;
its schema is in docs/campaigns.md); :func:`write_results` writes ``results.json``,
``results.csv`` (one row per condition, :data:`COLUMNS`, SI units) and ``results.md`` (a
Markdown table in mm for the cylinder or degrees for the muscles, labelled).

Statistics are over the runs that completed (exit code 0): for each metric the mean and the
largest deviation from it (:func:`hil.runtime.metrics.repeat_stats`, as the thesis reports its five
repeats). A metric is left empty when a completed run lacks it or has a non-finite value; the
failed runs are listed with their exit reasons.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Sequence

import hil
from hil.campaign.execution import NOT_RUN, RunRecord
from hil.campaign.spec import Campaign, Condition
from hil.campaign.thesis_values import display_unit
from hil.runtime.metrics import repeat_stats

__all__ = [
    "COLUMNS",
    "STAT_METRICS",
    "RESULTS_FORMAT",
    "condition_row",
    "build_results",
    "write_results",
    "results_csv",
    "results_markdown",
]

RESULTS_FORMAT = "pneuhil-campaign-results/1"

#: summary.json metrics summarised per condition (mean and max deviation over the seeds)
STAT_METRICS = ("rmse", "sse", "max_abs_error", "saturated_fraction", "u_rms", "rmse_true")

#: results.csv columns, in order (SI: m or rad, kg, Hz, V; fractions 0..1)
COLUMNS = (
    "condition", "actuator", "controller", "label", "valves", "reference", "load_mass", "model_load_mass", "frequency_hz",
    "n_runs", "n_ok",
    "rmse_mean", "rmse_maxdev", "sse_mean", "sse_maxdev", "max_abs_error_mean", "max_abs_error_maxdev",
    "saturated_fraction_mean", "saturated_fraction_max", "u_rms_mean", "u_rms_maxdev",
    "rmse_true_mean", "rmse_true_maxdev",
    "thesis_row", "thesis_tables", "thesis_rmse", "thesis_rmse_maxdev", "thesis_sse", "rmse_ratio", "sse_ratio",
    "duration_s", "base", "failures",
)


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def condition_row(cond: Condition, records: Sequence[RunRecord]) -> dict:
    """One condition's row: its description, run counts, statistics, thesis values, failures."""
    ok = [r for r in records if r.ok]
    row: dict[str, Any] = cond.describe()
    row.update(n_runs=len(records), n_ok=len(ok))
    for metric in STAT_METRICS:
        values = [r.metrics.get(metric) for r in ok]
        if values and all(_finite(v) for v in values):
            mean, dev = repeat_stats(values)
            row[f"{metric}_mean"], row[f"{metric}_maxdev"] = mean, dev
            if metric == "saturated_fraction":
                row["saturated_fraction_max"] = float(max(values))
        else:
            row[f"{metric}_mean"] = row[f"{metric}_maxdev"] = None
            if metric == "saturated_fraction":
                row["saturated_fraction_max"] = None
    row.pop("saturated_fraction_maxdev", None)
    t = cond.thesis
    row.update(thesis_row=t.row if t else None, thesis_tables=" ".join(t.tables) if t else None,
               thesis_rmse=t.rmse if t else None, thesis_rmse_maxdev=t.rmse_maxdev if t else None,
               thesis_sse=t.sse if t else None)
    row["rmse_ratio"] = (row["rmse_mean"] / t.rmse) if (t and row["rmse_mean"] is not None and t.rmse) else None
    row["sse_ratio"] = (row["sse_mean"] / t.sse) if (t and t.sse and row["sse_mean"] is not None) else None
    row["duration_s"] = cond.duration_s
    row["base"] = str(cond.base)
    row["failures"] = [{"seed": r.seed, "exit_code": r.exit_code, "exit_reason": r.exit_reason} for r in records
                       if not r.ok]
    return row


def _relative(path: str, out_dir: Path) -> str:
    try:
        return Path(path).resolve().relative_to(out_dir.resolve()).as_posix()
    except ValueError:
        return str(path)


def build_results(campaign: Campaign, records: Sequence[RunRecord], *, out_dir: str | Path, started: str,
                  finished: str, wall_s: float, interrupted: bool, jobs: int) -> dict:
    """Everything ``results.json`` holds, as a plain dict (SI units; see docs/campaigns.md)."""
    out_dir = Path(out_dir)
    by_condition: dict[str, list[RunRecord]] = {c.name: [] for c in campaign.conditions}
    for r in records:
        by_condition[r.condition].append(r)
    unit, scale = display_unit(campaign.actuator)
    conditions = []
    for cond in campaign.conditions:
        recs = sorted(by_condition[cond.name], key=lambda r: r.seed)
        row = condition_row(cond, recs)
        row["description"] = cond.description
        row["overrides"] = [{"key": o.key, "value": o.value, "origin": o.origin} for o in cond.overrides]
        row["thesis"] = cond.thesis.to_dict() if cond.thesis else None
        runs = []
        for r in recs:
            d = r.to_dict()
            d.pop("index", None)
            d.pop("condition", None)
            d["run_dir"] = _relative(r.run_dir, out_dir)
            runs.append(d)
        row["runs"] = runs
        conditions.append(row)
    n_ok = sum(1 for r in records if r.ok)
    return {
        "format": RESULTS_FORMAT,
        "version": hil.__version__,
        "campaign": campaign.name,
        "description": campaign.description,
        "source": str(campaign.source),
        "actuator": campaign.actuator,
        "units": {"position": "m" if campaign.actuator == "cylinder" else "rad", "mass": "kg",
                  "frequency": "Hz", "command": "V", "saturated_fraction": "1"},
        "display": {"unit": unit, "scale": scale},
        "seeds": list(campaign.seeds),
        "duration_s": campaign.duration_s,
        "endpoint": campaign.endpoint,
        "jobs": jobs,
        "thesis_values": str(campaign.thesis_values) if campaign.thesis_values else None,
        "started": started,
        "finished": finished,
        "wall_s": wall_s,
        "interrupted": interrupted,
        "complete": not interrupted and all(r.exit_reason != NOT_RUN for r in records),
        "n_runs": len(records),
        "n_ok": n_ok,
        "columns": list(COLUMNS),
        "conditions": conditions,
    }


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def results_csv(results: dict) -> str:
    """results.csv text: a header of :data:`COLUMNS`, then one row per condition (SI units)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for row in results["conditions"]:
        cells = []
        for col in COLUMNS:
            v = row.get(col)
            if col == "failures":
                v = "; ".join(f"seed {f['seed']}: {f['exit_reason']}" for f in v) if v else ""
            cells.append(_csv_value(v))
        w.writerow(cells)
    return buf.getvalue()


def _fmt(v: float | None, scale: float, digits: int) -> str:
    return "—" if v is None else f"{v * scale:.{digits}f}"


def _pm(mean: float | None, dev: float | None, scale: float, digits: int) -> str:
    if mean is None:
        return "—"
    return _fmt(mean, scale, digits) + ("" if dev is None else f" ± {_fmt(dev, scale, digits)}")


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def results_markdown(results: dict) -> str:
    """results.md text: a heading, one line on the campaign, and the table in mm or degrees."""
    unit, scale = results["display"]["unit"], results["display"]["scale"]
    digits = 2 if unit == "mm" else 3
    seeds = results["seeds"]
    dur = f"{results['duration_s']:g} s runs" if results["duration_s"] else "each config's duration"
    transport = "in-process emulator" if results.get("endpoint") == "inproc://" else "emulator over its socket"
    status = "interrupted; " if results["interrupted"] else ""
    lines = [
        f"# Campaign {results['campaign']}",
        "",
    ]
    if results["description"]:
        lines += [results["description"].strip(), ""]
    lines += [
        f"{results['actuator']}; {len(seeds)} seed{'s' if len(seeds) != 1 else ''} "
        f"({', '.join(map(str, seeds))}); {dur}; {transport}; {status}"
        f"{results['n_ok']}/{results['n_runs']} runs completed.",
        "",
        f"Errors in {unit} as mean ± largest deviation from the mean over the completed runs "
        f"(the thesis: over its five rig tests). results.csv and results.json hold the same in SI "
        f"({results['units']['position']}).",
        "",
    ]
    header = ["condition", "controller", "valves", "reference", "load (kg)", "model load (kg)", "f (Hz)",
              f"RMSE ({unit})", f"thesis RMSE ({unit})", f"SSE ({unit})", f"thesis SSE ({unit})",
              f"max \\|e\\| ({unit})", "saturated (%)", "u_rms (V)", "runs ok"]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join(["---"] * 4 + ["---:"] * (len(header) - 4)) + "|")
    for row in results["conditions"]:
        sat = row["saturated_fraction_mean"]
        cells = [
            row["condition"], row.get("label") or row["controller"], row["valves"], row["reference"],
            f"{row['load_mass']:g}", f"{row['model_load_mass']:g}",
            "—" if row["frequency_hz"] is None else f"{row['frequency_hz']:g}",
            _pm(row["rmse_mean"], row["rmse_maxdev"], scale, digits),
            _pm(row["thesis_rmse"], row["thesis_rmse_maxdev"], scale, digits),
            _pm(row["sse_mean"], row["sse_maxdev"], scale, digits),
            _fmt(row["thesis_sse"], scale, digits),
            _fmt(row["max_abs_error_mean"], scale, digits),
            "—" if sat is None else f"{100 * sat:.1f}",
            _fmt(row["u_rms_mean"], 1.0, 2),
            f"{row['n_ok']}/{row['n_runs']}",
        ]
        lines.append("| " + " | ".join(_md_cell(str(c)) for c in cells) + " |")
    failed = [(row["condition"], f) for row in results["conditions"] for f in row["failures"]]
    if failed:
        lines += ["", "## Runs that did not complete", ""]
        for name, f in failed:
            lines.append(f"- {name}, seed {f['seed']} (exit code {f['exit_code']}): {_md_cell(f['exit_reason'])}")
    thesis_rows = [row for row in results["conditions"] if row["thesis"]]
    if thesis_rows:
        lines += ["", "Thesis values: " + ", ".join(
            f"{row['condition']} = Table {' / '.join(row['thesis']['tables'])}" for row in thesis_rows) + "."]
    return "\n".join(lines) + "\n"


def _json_safe(o: Any) -> Any:
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {str(k): _json_safe(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_json_safe(v) for v in o]
    if hasattr(o, "item") and callable(o.item):  # NumPy scalars
        return _json_safe(o.item())
    return o


def write_results(out_dir: str | Path, results: dict) -> dict[str, Path]:
    """Write results.json, results.csv and results.md into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "results.json", "csv": out / "results.csv", "md": out / "results.md"}
    tmp = {k: p.with_suffix(p.suffix + ".tmp") for k, p in paths.items()}
    tmp["json"].write_text(json.dumps(_json_safe(results), indent=2, allow_nan=False) + "\n")
    tmp["csv"].write_text(results_csv(results))
    tmp["md"].write_text(results_markdown(results))
    for k, p in paths.items():
        tmp[k].replace(p)
    return paths
