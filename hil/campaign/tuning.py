"""Gain tuning with Optuna on the campaign engine (``hil tune``).

A study varies the keys of a space file (:mod:`hil.campaign.tuning_space`) over a starting
experiment config. Trials are asked from Optuna here, in the client, and told back here; each
trial's runs (the space's conditions x seeds) are Dask tasks on the same engine as a campaign
(:func:`hil.campaign.dispatch.run_all`: retries of runs whose worker died, Ctrl-C, a lost
scheduler), in waves of as many trials as keep the workers busy (one trial at a time on one
worker, so a seed and a trial count give the same study there).

- A trial whose config does not load (the controller's stability condition, a bad value) is
  recorded as failed with the reason and never run.
- A trial whose runs fail (a safety stop, an exception) is failed with the first run's reason.
- Otherwise its value is the mean of the space's metric over its runs, and the mean
  ``saturated_fraction`` minus the limit is its Optuna constraint (feasible at <= 0).

The study lives in ``OUT/study.db`` (SQLite), so ``--resume`` continues it; a resumed sampler is
seeded with the space's seed plus the trials already there, so that it does not draw the
start-up trials again. At the end: ``best.yaml`` (the starting config with the best feasible
trial's values, complete, for ``hil run``), ``trials.csv``, Optuna's optimisation-history and
parameter-importance figures, and a validation campaign (the starting config against
``best.yaml`` on the space's held-out conditions and seeds) with its table in ``validation.md``.
"""

from __future__ import annotations

import csv
import math
import shutil
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from hil.campaign.cluster import DEFAULT_RETRIES, open_engine
from hil.campaign.dispatch import ending, run_all
from hil.campaign.execution import RunRecord, RunTask, input_files
from hil.campaign.runner import CampaignResult, run_campaign, write_run_files
from hil.campaign.spec import load_campaign
from hil.campaign.tuning_space import Space, configure, distribution, load_space
from hil.config.experiment_config import dump_yaml
from hil.config.validation import load_yaml
from hil.errors import EXIT_OK, ConfigError
from hil.runtime.assembly import check_config, load_experiment

__all__ = ["TuneResult", "tune", "STUDY_FILE", "EXIT_NO_FEASIBLE", "distribution", "best_trial",
           "write_trials_csv", "write_figures", "write_best", "validation_markdown"]

#: the study's storage under --out
STUDY_FILE = "study.db"

#: files of a trial's runs kept under OUT/trials (the logs are the validation campaign's)
TRIAL_FILES = ("summary.json", "config.yaml", "error.txt")

#: exit code when the study ran but no trial met the objective's constraint
EXIT_NO_FEASIBLE = 1


@dataclass
class TuneResult:
    """What :func:`tune` did."""

    out_dir: Path
    n_trials: int
    best: dict | None                 # number, value, saturated_fraction, params, feasible
    paths: dict[str, Path] = field(default_factory=dict)
    validation: CampaignResult | None = None
    interrupted: bool = False
    lost: str | None = None

    @property
    def exit_code(self) -> int:
        return ending(self.lost, self.interrupted, EXIT_OK if self.best and self.best["feasible"] else EXIT_NO_FEASIBLE)


def _open_study(space: Space, out: Path, resume: bool):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = f"sqlite:///{(out / STUDY_FILE).resolve()}"
    existing = 0
    if resume:
        old = optuna.load_study(study_name=space.name, storage=storage)
        if old.user_attrs.get("space") != space.source.read_text():
            raise ConfigError(f"the study in {out / STUDY_FILE} was made with another space file "
                              f"(see {out / 'space.yaml'}); use another --out", path="--space")
        existing = len(old.trials)
    sampler = optuna.samplers.TPESampler(seed=space.spec.sampler.seed + existing,
                                         n_startup_trials=space.spec.sampler.startup_trials)
    study = optuna.create_study(study_name=space.name, storage=storage, sampler=sampler, direction="minimize",
                                load_if_exists=resume)
    if not resume:
        study.set_user_attr("space", space.source.read_text())
    for t in study.trials:  # trials of an interrupted invocation were told; any other is stale
        if t.state == optuna.trial.TrialState.RUNNING:
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    return study


@dataclass
class _Trial:
    trial: Any                        # optuna.Trial
    tasks: list[RunTask]
    refused: str | None = None


def _prepare(study, space: Space, start: dict, start_source: str, out: Path, first_index: int) -> _Trial:
    dists = {k: distribution(p) for k, p in space.spec.parameters.items()}
    trial = study.ask(dists)
    tasks = []
    read: dict[str, bytes] = {}  # the data files the configs name, each read once
    for cond in space.spec.conditions:
        for seed in space.seeds:
            try:
                cfg = configure(start, trial.params, space.run_overrides(cond, seed), source=start_source)
                check_config(cfg)
                inputs = input_files(cfg, read)
            except ConfigError as exc:
                return _Trial(trial, [], f"refused at config load ({cond.name}, seed {seed}): {exc}")
            run_dir = out / "trials" / f"{trial.number:04d}" / cond.name / f"seed-{seed}"
            tasks.append(RunTask(index=first_index + len(tasks), condition=cond.name, seed=seed, config=cfg,
                                 run_dir=str(run_dir), keep=TRIAL_FILES, inputs=inputs))
    return _Trial(trial, tasks)


def _score(records: list[RunRecord], metric: str) -> tuple[float, float] | str:
    """(mean metric, mean saturated fraction) over a trial's runs, or why there is none."""
    for r in records:
        if not r.ok:
            return f"run {r.condition} seed {r.seed}: {r.exit_reason}"
        for key in (metric, "saturated_fraction"):
            v = r.metrics.get(key)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                return f"run {r.condition} seed {r.seed} has no finite {key}"
    return (statistics.fmean(r.metrics[metric] for r in records),
            statistics.fmean(r.metrics["saturated_fraction"] for r in records))


def _tell(study, t: _Trial, records: list[RunRecord], space: Space, interrupted: bool) -> dict:
    """Tell Optuna a trial's outcome; return what the progress and trials.csv show of it."""
    from optuna.trial import TrialState

    trial = t.trial
    if t.refused:
        trial.set_user_attr("reason", t.refused)
        study.tell(trial, state=TrialState.FAIL)
        return {"number": trial.number, "state": "refused", "reason": t.refused}
    if interrupted and not all(r.ok for r in records):
        trial.set_user_attr("reason", "interrupted")
        study.tell(trial, state=TrialState.FAIL)
        return {"number": trial.number, "state": "interrupted", "reason": "interrupted"}
    score = _score(records, space.spec.objective.metric)
    if isinstance(score, str):
        trial.set_user_attr("reason", score)
        study.tell(trial, state=TrialState.FAIL)
        return {"number": trial.number, "state": "failed", "reason": score}
    value, sat = score
    trial.set_user_attr("saturated_fraction", sat)
    trial.set_constraint("saturated_fraction", sat - space.spec.objective.saturated_fraction_max)
    study.tell(trial, value)
    return {"number": trial.number, "state": "complete", "value": value, "saturated_fraction": sat,
            "feasible": sat <= space.spec.objective.saturated_fraction_max}


def best_trial(study, limit: float) -> dict | None:
    """The complete trial of least value among those within the saturation limit (else among all,
    marked infeasible), as a plain dict."""
    from optuna.trial import TrialState

    done = [t for t in study.trials if t.state == TrialState.COMPLETE]
    if not done:
        return None
    feasible = [t for t in done if t.user_attrs.get("saturated_fraction", math.inf) <= limit]
    t = min(feasible or done, key=lambda t: t.value)
    return {"number": t.number, "value": t.value, "saturated_fraction": t.user_attrs.get("saturated_fraction"),
            "params": dict(t.params), "feasible": bool(feasible)}


def write_trials_csv(study, path: Path, keys: list[str]) -> Path:
    """One row per trial: number, state, value, saturated fraction, each parameter, the reason."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["number", "state", "value", "saturated_fraction", *keys, "reason", "duration_s"])
        for t in study.trials:
            dur = (t.datetime_complete - t.datetime_start).total_seconds() \
                if t.datetime_complete and t.datetime_start else None
            w.writerow([t.number, t.state.name.lower(), "" if t.value is None else repr(t.value),
                        repr(t.user_attrs["saturated_fraction"]) if "saturated_fraction" in t.user_attrs else "",
                        *[repr(t.params[k]) if k in t.params else "" for k in keys],
                        t.user_attrs.get("reason", ""), "" if dur is None else f"{dur:.1f}"])
    return path


def write_figures(study, out: Path, objective: str = "objective") -> tuple[dict[str, Path], list[str]]:
    """Optuna's optimisation history and parameter importances (matplotlib), as PNGs; the
    history's value axis is labelled ``objective``."""
    import matplotlib

    matplotlib.use("Agg")
    import warnings

    from optuna.visualization import matplotlib as ovm

    paths, notes = {}, []
    for name, plot in (("history", ovm.plot_optimization_history), ("importance", ovm.plot_param_importances)):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Optuna marks its matplotlib plots experimental
                ax = plot(study)
            fig = ax.figure
            if name == "history":
                ax.set_ylabel(objective)
            fig.set_size_inches(8, 5)
            fig.tight_layout()
            paths[name] = out / f"{name}.png"
            fig.savefig(paths[name], dpi=110)
            matplotlib.pyplot.close(fig)
        except Exception as exc:  # e.g. importances need two complete trials that differ
            notes.append(f"no {name} figure: {type(exc).__name__}: {exc}")
    return paths, notes


def write_best(start: dict, start_source: str, best: dict, space: Space, out: Path) -> Path:
    """best.yaml: the complete starting config with the best trial's values (what ``hil run`` takes)."""
    name = str(start.get("name", "experiment"))
    cfg = configure(start, best["params"], [("name", f"{name}-tuned")], source=start_source)
    check_config(cfg)
    head = [f"# {name} tuned by `hil tune` with the space {space.name}: trial {best['number']},",
            f"# {space.spec.objective.metric} {best['value']:.6g} (SI) over {len(space.spec.conditions)} condition(s) "
            f"x {len(space.seeds)} seed(s),",
            f"# saturated {100 * best['saturated_fraction']:.2f} % of ticks"
            + ("" if best["feasible"] else " -- ABOVE the space's limit: no trial met it") + ".",
            "# Tuned keys: " + ", ".join(f"{k} = {v:.6g}" if isinstance(v, float) else f"{k} = {v}"
                                         for k, v in best["params"].items())]
    path = out / "best.yaml"
    path.write_text("\n".join(head) + "\n" + dump_yaml(cfg))
    return path


def _validation_campaign(space: Space, out: Path) -> Path:
    conds = []
    for c in space.spec.validation.conditions:
        for which, base in (("start", "start.yaml"), ("tuned", "best.yaml")):
            conds.append({"name": f"{c.name}-{which}", "description": c.description, "base": base, "set": dict(c.set)})
    body = {"name": f"{space.name}-validation",
            "description": f"The starting config against the tuned one (best.yaml) on the held-out conditions of "
                           f"the space {space.name}.",
            "seeds": list(space.validation_seeds), "endpoint": "inproc://", "conditions": conds}
    if space.spec.duration_s is not None:
        body["duration_s"] = space.spec.duration_s
    path = out / "validation.yaml"
    path.write_text("# written by hil tune; rerun with: hil campaign validation.yaml --out validation --resume\n"
                    + yaml.safe_dump(body, sort_keys=False))
    return path


def _row(results: dict, name: str) -> dict:
    return next(c for c in results["conditions"] if c["condition"] == name)


def validation_markdown(space: Space, results: dict, best: dict, start: dict, command: str) -> str:
    """validation.md: the held-out table, starting config against tuned, and the tuned values."""
    unit, scale = results["display"]["unit"], results["display"]["scale"]
    digits = 2 if unit == "mm" else 3

    def pm(row, m):
        mean, dev = row.get(f"{m}_mean"), row.get(f"{m}_maxdev")
        return "—" if mean is None else f"{mean * scale:.{digits}f} ± {(dev or 0) * scale:.{digits}f}"

    def sat(row):
        v = row.get("saturated_fraction_mean")
        return "—" if v is None else f"{100 * v:.1f}"

    lines = [f"# Validation of the tuned config: {space.name}", "",
             f"`{command}`", "",
             f"Best trial {best['number']} of the study ({space.spec.objective.metric} {best['value'] * scale:.{digits}f} "
             f"{unit} on the tuned conditions, saturated {100 * best['saturated_fraction']:.1f} %"
             + ("" if best["feasible"] else f"; **no trial met the {100 * space.spec.objective.saturated_fraction_max:g} "
                                             f"% saturation limit**") + ").",
             "", f"Held-out conditions, seeds {', '.join(map(str, space.validation_seeds))}; RMSE as mean ± largest "
                 f"deviation over the seeds, from the interpolated encoder as on the rig.", "",
             f"| held-out condition | start RMSE ({unit}) | tuned RMSE ({unit}) | tuned / start | start saturated (%) "
             f"| tuned saturated (%) | runs ok (start, tuned) |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for c in space.spec.validation.conditions:
        a, b = _row(results, f"{c.name}-start"), _row(results, f"{c.name}-tuned")
        ratio = "—" if not (a["rmse_mean"] and b["rmse_mean"] is not None) else f"{b['rmse_mean'] / a['rmse_mean']:.2f}"
        lines.append(f"| {c.name} | {pm(a, 'rmse')} | {pm(b, 'rmse')} | {ratio} | {sat(a)} | {sat(b)} | "
                     f"{a['n_ok']}/{a['n_runs']}, {b['n_ok']}/{b['n_runs']} |")
    lines += ["", "| key | start | tuned |", "|---|---:|---:|"]
    for key, value in best["params"].items():
        was: Any = start
        for part in key.split("."):
            was = was.get(part) if isinstance(was, dict) else None
        fmt = (lambda v: f"{v:.6g}" if isinstance(v, float) else str(v))
        lines.append(f"| `{key}` | {'(default)' if was is None else fmt(was)} | {fmt(value)} |")
    failed = [f for row in results["conditions"] for f in row["failures"]]
    if failed:
        lines += ["", f"{len(failed)} validation run(s) did not complete; see validation/results.md."]
    return "\n".join(lines) + "\n"


def tune(config: str | Path, space_path: str | Path, out_dir: str | Path, *, trials: int, jobs: int,
         scheduler: str | None = None, resume: bool = False, retries: int = DEFAULT_RETRIES, progress=None,
         command: str = "hil tune") -> TuneResult:
    """Run (or continue) a study until it holds ``trials`` trials, then write its outputs and run
    the validation campaign. ``progress`` gets ``start(total, existing)``, ``engine(engine)``,
    ``trial_done(info, best)`` and ``close()``; None reports nothing."""
    if trials < 1:
        raise ConfigError(f"must be >= 1, got {trials}", path="--trials")
    start_actuator = load_experiment(config).rig.actuator   # the starting config must run as it is
    start = load_yaml(config)
    space = load_space(space_path, start, str(config))
    out = Path(out_dir)
    if (out / STUDY_FILE).exists() and not resume:
        raise ConfigError(f"{out} already holds a study ({STUDY_FILE}); use --resume to continue it, or another --out",
                          path="--out")
    if resume and not (out / STUDY_FILE).exists():
        raise ConfigError(f"{out} holds no study to resume ({STUDY_FILE} is missing)", path="--resume")
    out.mkdir(parents=True, exist_ok=True)
    study = _open_study(space, out, resume)
    shutil.copyfile(space.source, out / "space.yaml")
    (out / "start.yaml").write_text(f"# the starting config of the study ({config}), resolved\n"
                                    + dump_yaml(configure(start, {}, [], source=str(config))))
    limit = space.spec.objective.saturated_fraction_max
    result = TuneResult(out, len(study.trials), best_trial(study, limit))
    runs_per_trial = len(space.spec.conditions) * len(space.seeds)
    if progress is not None:
        progress.start(trials, len(study.trials))
    try:
        with open_engine(scheduler, jobs, retries=retries) as engine:
            if progress is not None:
                progress.engine(engine)
            workers = max(1, engine.n_workers())
            per_wave = 1 if workers == 1 else max(1, math.ceil(workers / runs_per_trial))
            index = 0
            while len(study.trials) < trials and not (result.interrupted or result.lost):
                wave = []
                for _ in range(min(per_wave, trials - len(study.trials))):
                    wave.append(_prepare(study, space, start, str(config), out, index))
                    index += len(wave[-1].tasks)
                tasks = [task for t in wave for task in t.tasks]
                outcome = run_all(engine, tasks, retries=retries,
                                  on_output=lambda task, output: write_run_files(task.run_dir, output.files)) \
                    if tasks else None
                by_index = {r.index: r for r in outcome.records} if outcome else {}
                for t in wave:
                    records = [by_index[task.index] for task in t.tasks]
                    info = _tell(study, t, records, space, bool(outcome and outcome.interrupted))
                    result.best = best_trial(study, limit)
                    if progress is not None:
                        progress.trial_done(info, result.best)
                if outcome is not None:
                    result.interrupted, result.lost = outcome.interrupted, outcome.lost
            result.n_trials = len(study.trials)
            result.paths["trials"] = write_trials_csv(study, out / "trials.csv", list(space.spec.parameters))
            unit = {"u_rms": "V"}.get(space.spec.objective.metric, "m" if start_actuator == "cylinder" else "rad")
            figures, notes = write_figures(study, out, f"mean {space.spec.objective.metric} ({unit})")
            result.paths.update(figures)
            if progress is not None:
                for note in notes:
                    progress.note(note)
            if result.best is None or result.interrupted or result.lost:
                return result
            result.paths["best"] = write_best(start, str(config), result.best, space, out)
            camp = load_campaign(_validation_campaign(space, out))
            result.validation = run_campaign(camp, out / "validation", jobs=jobs, engine=engine,
                                             resume=(out / "validation" / "results.json").exists())
            if result.validation.lost or result.validation.interrupted:
                result.interrupted, result.lost = result.validation.interrupted, result.validation.lost
                return result
            md = validation_markdown(space, result.validation.results, result.best, start, command)
            result.paths["validation"] = out / "validation.md"
            result.paths["validation"].write_text(md)
    finally:
        if progress is not None:
            progress.close()
    return result
