"""Calibrating the emulator to a rig (``hil calibrate``): its uncertain plant parameters fitted with
Optuna, to the thesis's tables or to the logs of one's own rig.

A calibration file (docs/calibration.md) names the nominal rig file, the parameters to fit (each
a ``group.name`` of :mod:`hil.models.params` with a declared range or a list of choices) and
what to fit them to:

- **thesis rows** (``campaign:``): a campaign whose conditions name thesis rows; the ``train``
  conditions are run for every trial, on the campaign engine (:func:`hil.campaign.runner.run_campaign`,
  the same as ``hil campaign``), and the trial's loss is the mean over the training rows and
  ``metrics`` of log(emulated/thesis)². The ``held_out`` conditions are never seen by the fit;
  at the end both sets run with the nominal rig and with the fitted one, and the report gives
  them apart, with the geometric mean of emulated/thesis over the held-out rows (ideal 1.0).
- **logs** (``logs:``): run directories of one's own rig (``config.yaml`` and ``log.mcap``). Each
  trial replays every log's recorded valve commands, tick by tick, through the emulated board
  with the candidate parameters, and the loss is the mean squared difference between the replayed
  plant and what the log measured: position in encoder counts, pressures in 10 kPa.

The fitted values go into a rig file's ``identified:`` section (:class:`hil.config.rig.Rig`):
the emulator's plant takes them, the controllers' nominal model does not, so the laws keep
the model they were designed with (the thesis's Table 4.1) while the emulated rig is the
identified one. Fitting measured data and reporting held-out rows apart is identification;
choosing a plant that flatters a controller is not, which is why the DAB-SMC rows are held out
of the thesis fit.
"""

from __future__ import annotations

import csv
import fnmatch
import json
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np
import yaml
from pydantic import Field, model_validator

from hil.campaign.cluster import DEFAULT_RETRIES
from hil.campaign.runner import run_campaign
from hil.campaign.spec import load_campaign
from hil.campaign.tuning_space import ParameterSpec, SamplerSpec, distribution
from hil.config.rig import Rig, load_rig
from hil.config.validation import Strict, load_yaml, validate
from hil.errors import ConfigError, LinkError
from hil.log import read_log
from hil.models.params import GROUPS, plant_params
from rigsim.board import VirtualBoard

__all__ = ["CalibrationFile", "Calibration", "CalibrationResult", "load_calibration",
           "calibrate", "row_ratios", "geometric_mean", "replay_loss", "calibrated_rig_text", "LOG_SCALES"]

#: the scales of the log-replay loss: one encoder count of position, 10 kPa of pressure
LOG_SCALES = {"pressure_pa": 1.0e4}


class CalibrationFile(Strict):
    """The top level of a calibration file."""

    name: str = Field(..., pattern=r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
    description: str = ""
    rig: str = Field(..., description="the nominal rig file (relative to this file)")
    campaign: str | None = Field(None, description="thesis mode: a campaign whose conditions name thesis rows")
    train: list[str] = Field(default_factory=list, description="conditions fitted to (fnmatch patterns)")
    held_out: list[str] = Field(default_factory=list, description="conditions reported apart, never fitted")
    logs: list[str] = Field(default_factory=list, description="logs mode: run directories of one's own rig")
    metrics: list[Literal["rmse", "sse"]] = Field(default_factory=lambda: ["rmse", "sse"])
    seeds: int = Field(1, ge=1, description="noise seeds per condition and trial")
    duration_s: float | None = Field(None, gt=0, description="run length (s); default: each config's")
    parameters: dict[str, ParameterSpec] = Field(..., min_length=1)
    sampler: SamplerSpec = Field(default_factory=SamplerSpec)

    @model_validator(mode="after")
    def _mode(self) -> "CalibrationFile":
        if (self.campaign is None) == (not self.logs):
            raise ValueError("give either campaign (thesis rows) or logs (run directories), not both")
        if self.campaign is not None and not self.train:
            raise ValueError("a thesis calibration needs train conditions")
        return self


@dataclass
class Calibration:
    """A loaded calibration: the file, its paths resolved, the nominal rig and its values."""

    spec: CalibrationFile
    source: Path
    rig_path: Path
    rig: Rig
    nominal: dict[str, Any]          # parameter key -> the nominal rig's value
    campaign_path: Path | None = None
    train: list[str] = field(default_factory=list)
    held_out: list[str] = field(default_factory=list)
    logs: list[Path] = field(default_factory=list)

    @property
    def keys(self) -> list[str]:
        return list(self.spec.parameters)


def _resolve(raw: str, where: Path) -> Path:
    p = Path(raw).expanduser()
    return p if p.is_absolute() else (where / p).resolve()


def _nominal_values(rig: Rig, keys: Sequence[str]) -> dict[str, Any]:
    params = plant_params(rig.actuator, rig.valves, rig.load_mass, rig.true_plant(), prefix="rig.plant")
    groups = params.groups()
    out = {}
    for key in keys:
        group, _, name = key.partition(".")
        if group not in GROUPS or not name:
            raise ConfigError(f"a parameter is 'group.name' with group one of {', '.join(GROUPS)}",
                              path=f"parameters.{key}")
        if group not in groups:
            raise ConfigError(f"group {group!r} does not apply to the {rig.actuator}", path=f"parameters.{key}")
        if not hasattr(groups[group], name):
            raise ConfigError(f"unknown parameter of group {group!r}", path=f"parameters.{key}")
        out[key] = getattr(groups[group], name)
    return out


def identified(values: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"friction.F_c": 40}`` as the nested ``{"friction": {"F_c": 40}}`` of a rig file."""
    out: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        group, _, name = key.partition(".")
        out.setdefault(group, {})[name] = value
    return out


def load_calibration(path: str | Path) -> Calibration:
    """Read and check a calibration file: ranges, the nominal rig, every parameter at both ends of
    its range (ConfigError naming the key), the conditions or the logs."""
    source = Path(path)
    spec = validate(CalibrationFile, load_yaml(source), source=str(source))
    where = source.parent
    rig_path = _resolve(spec.rig, where)
    rig = load_rig(rig_path)
    try:
        nominal = _nominal_values(rig, list(spec.parameters))
        for key, rng in spec.parameters.items():
            for value in rng.ends():
                try:
                    plant_params(rig.actuator, rig.valves, rig.load_mass, _merged(rig, {key: value}),
                                 prefix="rig.plant")
                except ConfigError as exc:
                    raise ConfigError(f"{value!r} is not a valid value: {exc}", path=f"parameters.{key}") from None
    except ConfigError as exc:
        raise ConfigError(str(exc).partition(": ")[2] or str(exc), path=exc.path, source=str(source)) from None
    cal = Calibration(spec, source, rig_path, rig, nominal)
    if spec.campaign is not None:
        cal.campaign_path = _resolve(spec.campaign, where)
        names = [c["name"] for c in load_yaml(cal.campaign_path).get("conditions", [])]
        for label, patterns in (("train", spec.train), ("held_out", spec.held_out)):
            chosen = [n for n in names if any(fnmatch.fnmatchcase(n, p) for p in patterns)]
            if patterns and not chosen:
                raise ConfigError(f"{', '.join(patterns)} matched no condition of {cal.campaign_path.name}",
                                  path=label, source=str(source))
            setattr(cal, label, chosen)
        both = set(cal.train) & set(cal.held_out)
        if both:
            raise ConfigError(f"conditions both fitted and held out: {', '.join(sorted(both))}", path="held_out",
                              source=str(source))
    else:
        cal.logs = [_resolve(p, where) for p in spec.logs]
        for i, p in enumerate(cal.logs):
            if not (p / "log.mcap").is_file() or not (p / "config.yaml").is_file():
                raise ConfigError(f"{p} is not a run directory (config.yaml and log.mcap)", path=f"logs.{i}",
                                  source=str(source))
    return cal


def _merged(rig: Rig, values: dict[str, Any]) -> dict[str, Any]:
    base = {g: dict(v) for g, v in rig.true_plant().items()}
    for group, entries in identified(values).items():
        base.setdefault(group, {}).update(entries)
    return base


def calibrated_rig_text(cal: Calibration, values: dict[str, Any], header: Sequence[str] = ()) -> str:
    """The nominal rig file with ``identified:`` set to ``values`` (YAML text, header comments first)."""
    data = load_yaml(cal.rig_path)
    data["name"] = f"{data.get('name', 'rig')}-calibrated"
    merged = dict(data.get("identified") or {})
    for group, entries in identified(values).items():
        merged[group] = {**merged.get(group, {}), **entries}
    data["identified"] = merged
    validate(Rig, data, source="calibrated rig")
    lines = [f"# {h}" if h else "#" for h in header]
    return "\n".join(lines) + ("\n" if lines else "") + yaml.safe_dump(data, sort_keys=False)


# -- thesis rows -----------------------------------------------------------------------------

def row_ratios(results: dict, metrics: Sequence[str]) -> list[dict[str, Any]]:
    """Per condition with a thesis row and per metric the thesis has: emulated, thesis, ratio."""
    out = []
    for row in results["conditions"]:
        if not row.get("thesis_row"):
            continue
        for m in metrics:
            emu, ref = row.get(f"{m}_mean"), row.get(f"thesis_{m}")
            if ref is None:
                continue
            ok = isinstance(emu, (int, float)) and math.isfinite(emu) and emu > 0
            out.append({"condition": row["condition"], "label": row.get("label") or row["controller"],
                        "metric": m, "emulated": emu if ok else None, "thesis": ref,
                        "ratio": emu / ref if ok else None, "runs_ok": row.get("n_ok") == row.get("n_runs"),
                        "saturated": row.get("saturated_fraction_mean")})
    return out


def geometric_mean(ratios: Sequence[float | None]) -> float | None:
    """exp(mean log r) over the ratios that have a value; None if none has."""
    have = [r for r in ratios if r is not None]
    return math.exp(statistics.fmean(math.log(r) for r in have)) if have else None


def _campaign_file(cal: Calibration, conditions: Sequence[str], rig_file: Path, path: Path) -> Path:
    """A campaign of ``conditions`` of the calibration's campaign against ``rig_file``."""
    data = load_yaml(cal.campaign_path)
    where = cal.campaign_path.parent
    data["name"] = f"{cal.spec.name}-{path.stem}"
    data["conditions"] = [dict(c) for c in data["conditions"] if c["name"] in conditions]
    for c in data["conditions"]:
        if c.get("base"):
            c["base"] = str(_resolve(c["base"], where))
    if data.get("base"):
        data["base"] = str(_resolve(data["base"], where))
    if data.get("thesis_values"):
        data["thesis_values"] = str(_resolve(data["thesis_values"], where))
    data["set"] = {**(data.get("set") or {}), "rig.file": str(rig_file)}
    data["seeds"] = cal.spec.seeds
    if cal.spec.duration_s is not None:
        data["duration_s"] = cal.spec.duration_s
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _run_rows(cal: Calibration, values: dict[str, Any], conditions: Sequence[str], out: Path, engine,
              retries: int) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    rig_file = out / "rig.yaml"
    rig_file.write_text(calibrated_rig_text(cal, values))
    camp = load_campaign(_campaign_file(cal, conditions, rig_file, out / "campaign.yaml"))
    done = run_campaign(camp, out / "campaign", engine=engine, retries=retries)
    if done.interrupted:  # Ctrl-C reached the campaign's runs: the calibration stops too
        raise KeyboardInterrupt
    if done.lost:  # the scheduler went away: nothing later can run either
        raise LinkError(f"calibration stopped: {done.lost}")
    return done.results


def _loss(rows: list[dict[str, Any]]) -> float | None:
    """Mean of log(emulated/thesis)² over the rows that have a value; None if a run failed (a
    metric without a value in runs that completed, an SSE of runs too short for a hold, is left out)."""
    if any(not r["runs_ok"] for r in rows):
        return None
    have = [r for r in rows if r["ratio"] is not None]
    return statistics.fmean(math.log(r["ratio"]) ** 2 for r in have) if have else None


# -- logs ------------------------------------------------------------------------------------

@dataclass
class _Recorded:
    seed: int
    commands: list[dict[str, float]]  # per tick: output channel -> volts written
    x: np.ndarray                     # measured position per tick (m or rad)
    p: np.ndarray                     # measured pressures per tick (Pa), shape (n, 2)


def _read_recorded(run: Path) -> _Recorded:
    cfg = load_yaml(run / "config.yaml")
    log = read_log(run / "log.mcap")
    cols = log.columns
    outs = [c for c in cols if c.startswith("out/")]
    n = len(cols["x"])
    commands = [{c[4:]: float(cols[c][k]) for c in outs} for k in range(n)]
    return _Recorded(int(cfg.get("seed") or 0), commands, np.asarray(cols["x"], float),
                     np.column_stack([cols["p1"], cols["p2"]]).astype(float))


def replay_loss(rig: Rig, recorded: Sequence[_Recorded]) -> float:
    """Mean over the logs of (RMS position difference in encoder counts)² + (RMS pressure
    difference in 10 kPa)²: every log's commands replayed through the emulated board of ``rig``.

    Sample k of a log is what the board read at tick k, before that tick's command was written,
    so the replay compares the board's plant at tick k with sample k, then writes command k."""
    board = VirtualBoard(rig, seed=0)
    per_count = rig.encoder_rad_per_count()
    if rig.actuator == "cylinder":
        per_count *= board.plant.params.beam.r_b  # an encoder count of piston travel (m)
    total = 0.0
    for rec in recorded:
        board.reset(seed=rec.seed)
        n = len(rec.x)
        xs = np.empty(n)
        ps = np.empty((n, 2))
        for k in range(n):
            s = board.plant.truth()
            xs[k], ps[k, 0], ps[k, 1] = s["x"], s["p1"], s["p2"]
            board.set_outputs(rec.commands[k])
            board.step()
        ex = math.sqrt(float(np.mean((xs - rec.x) ** 2))) / per_count
        ep = math.sqrt(float(np.mean((ps - rec.p) ** 2))) / LOG_SCALES["pressure_pa"]
        total += ex * ex + ep * ep
    return total / len(recorded)


# -- the study ---------------------------------------------------------------------------------

@dataclass
class CalibrationResult:
    out_dir: Path
    best: dict[str, Any]
    best_loss: float
    nominal_loss: float | None
    trials: list[dict[str, Any]]
    report: dict[str, Any] = field(default_factory=dict)
    paths: dict[str, Path] = field(default_factory=dict)


def calibrate(cal: Calibration, out_dir: str | Path, *, trials: int, jobs: int = 1, scheduler: str | None = None,
              retries: int = DEFAULT_RETRIES, progress=None) -> CalibrationResult:
    """Fit the parameters in ``trials`` Optuna trials (TPE, seeded) and write the report into
    ``out_dir``: ``trials.csv``, ``report.md``, ``report.json`` and the calibrated rig file.
    Thesis mode runs every trial's rows on one Dask engine for the whole fit (a LocalCluster of
    ``jobs`` workers, or the cluster at ``scheduler``; a run whose worker died is run again up to
    ``retries`` times); log mode replays in this process.
    ``progress(number, values, loss, best_loss)`` is called after each trial."""
    if cal.campaign_path is None:
        return _calibrate(cal, out_dir, trials=trials, engine=None, retries=retries, progress=progress)
    from hil.campaign.cluster import open_engine

    with open_engine(scheduler, jobs, retries=retries) as engine:
        return _calibrate(cal, out_dir, trials=trials, engine=engine, retries=retries, progress=progress)


def _calibrate(cal: Calibration, out_dir: str | Path, *, trials: int, engine, retries: int,
               progress) -> CalibrationResult:
    import optuna

    if trials < 1:
        raise ConfigError(f"must be >= 1, got {trials}", path="--trials")
    out = Path(out_dir)
    if (out / "report.json").exists():
        raise ConfigError(f"{out} already holds a calibration (report.json); use another --out", path="--out")
    out.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=cal.spec.sampler.seed, n_startup_trials=cal.spec.sampler.startup_trials)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    dists = {k: distribution(p) for k, p in cal.spec.parameters.items()}
    recorded = [_read_recorded(p) for p in cal.logs]

    def evaluate(values: dict[str, Any], where: Path) -> tuple[float | None, Any]:
        if cal.campaign_path is not None:
            results = _run_rows(cal, values, cal.train, where, engine, retries)
            rows = row_ratios(results, cal.spec.metrics)
            return _loss(rows), rows
        rig = cal.rig.model_copy(update={"identified": _merged_identified(cal.rig, values)})
        return replay_loss(rig, recorded), None

    # the nominal rig first (trial 0): the fit must beat it
    nominal_loss, _ = evaluate({}, out / "trials" / "nominal")
    history = []
    best_loss = math.inf
    for number in range(trials):
        trial = study.ask(dists)
        loss, _ = evaluate(dict(trial.params), out / "trials" / f"{number:04d}")
        if loss is None or not math.isfinite(loss):
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
        else:
            study.tell(trial, loss)
            best_loss = min(best_loss, loss)
        history.append({"number": number, **trial.params, "loss": loss})
        if progress is not None:
            progress(number, dict(trial.params), loss, best_loss)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not done:
        raise ConfigError("no trial completed (every candidate's runs failed)", path="parameters")
    best = dict(study.best_trial.params)
    result = CalibrationResult(out, best, float(study.best_value), nominal_loss, history)
    result.paths["trials"] = _write_trials(out / "trials.csv", cal.keys, history)
    if cal.campaign_path is not None:
        result.report = _thesis_report(cal, best, out, engine, retries)
    else:
        result.report = {"mode": "logs", "logs": [str(p) for p in cal.logs], "nominal_loss": nominal_loss,
                         "best_loss": result.best_loss}
    result.report.update(parameters={k: {"nominal": cal.nominal[k], "fitted": best[k],
                                         "range": _range_text(cal.spec.parameters[k])} for k in cal.keys},
                         trials=trials, best_loss=result.best_loss, nominal_loss=nominal_loss)
    (out / "report.json").write_text(json.dumps(result.report, indent=2, default=str))
    result.paths["report"] = out / "report.md"
    result.paths["report"].write_text(report_markdown(cal, result.report))
    rig_path = out / f"{cal.rig_path.stem}-calibrated.yaml"
    rig_path.write_text(calibrated_rig_text(cal, best, _rig_header(cal, result.report)))
    result.paths["rig"] = rig_path
    return result


def _merged_identified(rig: Rig, values: dict[str, Any]) -> dict[str, Any]:
    merged = {g: dict(v) for g, v in rig.identified.items()}
    for group, entries in identified(values).items():
        merged.setdefault(group, {}).update(entries)
    return merged


def _range_text(p: ParameterSpec) -> str:
    if p.choices is not None:
        return ", ".join(map(str, p.choices))
    return f"{p.low:g} .. {p.high:g}" + (" (log)" if p.log else "")


def _write_trials(path: Path, keys: Sequence[str], history: Sequence[dict]) -> Path:
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["number", *keys, "loss"])
        for h in history:
            w.writerow([h["number"], *[h.get(k) for k in keys], "" if h["loss"] is None else repr(h["loss"])])
    return path


def _thesis_report(cal: Calibration, best: dict[str, Any], out: Path, engine, retries: int) -> dict[str, Any]:
    every = cal.train + cal.held_out
    report: dict[str, Any] = {"mode": "thesis", "campaign": str(cal.campaign_path), "train": cal.train,
                              "held_out": cal.held_out, "seeds": cal.spec.seeds, "metrics": cal.spec.metrics}
    for which, values in (("nominal", {}), ("calibrated", best)):
        results = _run_rows(cal, values, every, out / f"final-{which}", engine, retries)
        rows = row_ratios(results, cal.spec.metrics)
        report[which] = {
            "rows": rows, "unit": results["display"]["unit"], "scale": results["display"]["scale"],
            "train_geomean": geometric_mean([r["ratio"] for r in rows if r["condition"] in cal.train]),
            "held_out_geomean": geometric_mean([r["ratio"] for r in rows if r["condition"] in cal.held_out]),
            "train_loss": _loss([r for r in rows if r["condition"] in cal.train]),
            "held_out_loss": _loss([r for r in rows if r["condition"] in cal.held_out]),
        }
    return report


def _fmt(v: Any, scale: float = 1.0, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v * scale:.{digits}g}"
    return str(v)


def report_markdown(cal: Calibration, report: dict[str, Any]) -> str:
    """report.md: the fitted parameters, then (thesis mode) every row emulated against the thesis
    with the nominal and the calibrated rig, training and held-out rows apart."""
    lines = [f"# Calibration {cal.spec.name}", "", cal.spec.description.strip(), "",
             f"{report['trials']} Optuna trials (TPE, seed {cal.spec.sampler.seed}); loss: nominal rig "
             f"{_fmt(report['nominal_loss'])}, best {_fmt(report['best_loss'])}.", "",
             "| parameter | range | nominal | fitted |", "|---|---|---:|---:|"]
    for key, p in report["parameters"].items():
        lines.append(f"| `{key}` | {p['range']} | {_fmt(p['nominal'], digits=4)} | {_fmt(p['fitted'], digits=4)} |")
    if report["mode"] == "thesis":
        nom, calb = report["nominal"], report["calibrated"]
        unit, scale = nom["unit"], nom["scale"]
        lines += ["", f"Geometric mean of emulated/thesis (ideal 1.0): held-out rows **{_fmt(calb['held_out_geomean'])}** "
                      f"calibrated against {_fmt(nom['held_out_geomean'])} nominal; training rows "
                      f"{_fmt(calb['train_geomean'])} against {_fmt(nom['train_geomean'])}.", ""]
        by = {(r["condition"], r["metric"]): r for r in nom["rows"]}
        for title, names in (("Training rows (fitted)", cal.train), ("Held-out rows (never fitted)", cal.held_out)):
            lines += [f"## {title}", "", f"| condition | controller | metric | thesis ({unit}) | nominal ({unit}) | "
                                          f"calibrated ({unit}) | calibrated / thesis | saturated (%) |",
                      "|---|---|---|---:|---:|---:|---:|---:|"]
            for r in calb["rows"]:
                if r["condition"] not in names:
                    continue
                n = by.get((r["condition"], r["metric"]), {})
                sat = r["saturated"]
                lines.append(f"| {r['condition']} | {r['label']} | {r['metric']} | {_fmt(r['thesis'], scale)} | "
                             f"{_fmt(n.get('emulated'), scale)} | {_fmt(r['emulated'], scale)} | {_fmt(r['ratio'])} | "
                             f"{'—' if sat is None else f'{100 * sat:.1f}'} |")
            lines.append("")
    return "\n".join(lines) + "\n"


def _rig_header(cal: Calibration, report: dict[str, Any]) -> list[str]:
    head = [f"{cal.rig.name} calibrated by `hil calibrate {cal.source.name}` ({report['trials']} trials).",
            "The emulator's plant takes `identified:`; the controllers' nominal model keeps the nominal values."]
    if report["mode"] == "thesis":
        c, n = report["calibrated"], report["nominal"]
        head.append(f"Held-out rows, geometric mean of emulated/thesis: {_fmt(c['held_out_geomean'])} "
                    f"(nominal rig {_fmt(n['held_out_geomean'])}); training rows {_fmt(c['train_geomean'])} "
                    f"(nominal {_fmt(n['train_geomean'])}).")
    return head
