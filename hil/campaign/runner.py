"""Running a campaign: every (condition, seed) run in parallel, results next to the thesis's.

A campaign file names a base experiment config, a list of named conditions (overrides of the
base, or another base file) and the noise seeds; every (condition, seed) is one ``hil run``,
executed as a task on a Dask cluster (:mod:`hil.campaign.cluster`: an embedded local one by
default), each into its own run directory ``OUT/runs/<condition>/seed-<n>``. The client
resolves every run's config and writes the files each worker hands back; the workers need no
access to ``OUT`` (unless ``shared_dir`` says they have it).
The campaign then writes ``OUT/results.json``, ``OUT/results.csv`` and ``OUT/results.md``: one
row per condition with the mean and the largest deviation over the seeds of RMSE, SSE, max |e|,
saturated fraction and u_rms, and the thesis's measured value for that row where it has one.

A failed run (safety stop, exception) is recorded with its exit reason and the campaign
carries on; a run whose worker process died is run again on another worker, a bounded number of
times. A scheduler that goes away ends the campaign with exit code 3, the results of what
finished written. Ctrl-C stops the running runs cleanly (their logs and summaries are
complete), writes the results of what finished, and ``--resume`` later runs only what is missing.
The file format and the results schema are in docs/campaigns.md.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path

from hil.campaign.aggregate import build_results, write_results
from hil.campaign.cluster import DEFAULT_RETRIES, Engine, open_engine
from hil.campaign.dispatch import ending, run_all
from hil.campaign.execution import RunOutput, RunRecord, RunTask, input_files, read_summary, record_from_summary
from hil.campaign.spec import Campaign, RunSpec, resolve_run_config
from hil.errors import EXIT_OK, ConfigError
from hil.config.experiment_config import dump_yaml

__all__ = ["EXIT_FAILED_RUNS", "CampaignResult", "run_campaign", "default_out_dir", "default_jobs",
           "write_run_files", "tasks_for"]


#: exit code when the campaign finished but some of its runs did not complete
EXIT_FAILED_RUNS = 1


@dataclass
class CampaignResult:
    """What :func:`run_campaign` did: the results dict (as in results.json) and the files."""

    out_dir: Path
    results: dict
    records: list[RunRecord]
    paths: dict[str, Path]
    interrupted: bool
    lost: str | None = None   # why the campaign could not finish: its scheduler went away

    @property
    def exit_code(self) -> int:
        return ending(self.lost, self.interrupted, EXIT_OK if all(r.ok for r in self.records) else EXIT_FAILED_RUNS)


def default_jobs() -> int:
    """The CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def default_out_dir(name: str) -> Path:
    return Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _reusable(spec: RunSpec) -> RunRecord | None:
    """The record of an earlier run of exactly this spec that completed, else None."""
    summary = read_summary(spec.run_dir)
    if not summary or summary.get("exit_code") != 0:
        return None
    try:
        stored = (Path(spec.run_dir) / "config.yaml").read_text()
    except OSError:
        return None
    if stored != dump_yaml(resolve_run_config(spec.base, spec.overrides)):
        return None
    return record_from_summary(spec, summary, reused=True)


def _check_out_dir(out: Path, resume: bool) -> None:
    used = [p.name for p in (out / "results.json", out / "runs") if p.exists()]
    if used and not resume:
        raise ConfigError(f"{out} already holds a campaign ({', '.join(used)}); use --resume to complete it, "
                          f"or another --out", path="--out")


def write_run_files(run_dir: str | Path, files: dict[str, bytes]) -> None:
    """Write a run's files as a worker handed them back: into ``run_dir.partial``, then renamed,
    so that a run directory under ``--out`` is always complete."""
    final = Path(run_dir)
    partial = final.with_name(final.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    partial.mkdir(parents=True)
    for name, data in files.items():
        (partial / Path(name).name).write_bytes(data)
    if final.exists():
        shutil.rmtree(final)
    partial.replace(final)


def tasks_for(specs: list[RunSpec], *, shared_dir: str | None = None,
              keep: tuple[str, ...] | None = None) -> list[RunTask]:
    """The tasks of ``specs``: each run's config resolved here, in the client, so that a worker
    needs no campaign or config file. ``shared_dir``: where the workers see the client's
    ``--out`` ("" for the same path; None when they do not share it)."""
    tasks = []
    read: dict[str, bytes] = {}  # the data files the configs name, each read once
    for spec in specs:
        where = None
        if shared_dir is not None:
            where = str(Path(spec.run_dir).resolve()) if shared_dir == "" else spec.run_dir
        config = resolve_run_config(spec.base, spec.overrides)
        tasks.append(RunTask(index=spec.index, condition=spec.condition, seed=spec.seed, config=config,
                             run_dir=spec.run_dir, plot=spec.plot, shared_dir=where, keep=keep,
                             inputs=input_files(config, read)))
    return tasks


def run_campaign(campaign: Campaign, out_dir: str | Path, *, jobs: int | None = None, plot: bool = False,
                 resume: bool = False, progress=None, scheduler: str | None = None,
                 shared_dir: str | None = None, retries: int = DEFAULT_RETRIES,
                 engine: Engine | None = None) -> CampaignResult:
    """Run every (condition, seed) of ``campaign`` into ``out_dir`` and write the results files.

    The runs execute on ``engine`` if given, else on the cluster at ``scheduler``, else on an
    embedded LocalCluster of ``jobs`` workers. ``shared_dir``: see :func:`tasks_for` (relative
    ``OUT`` paths are taken as the workers' paths when it is a path, i.e. ``OUT`` is mounted
    there). ``progress`` gets ``start(total, reused)``, ``engine(engine)``,
    ``run_started(task, worker)``, ``run_done(record)`` and ``close()`` (see
    :class:`~hil.campaign.progress.PlainProgress`); None reports nothing."""
    out = Path(out_dir)
    _check_out_dir(out, resume)
    jobs = jobs or default_jobs()
    specs = campaign.runs(out, plot=plot)
    done: dict[int, RunRecord] = {}
    if resume:
        for spec in specs:
            record = _reusable(spec)
            if record is not None:
                done[spec.index] = record
    todo = [s for s in specs if s.index not in done]
    for spec in todo:  # a partial run directory from an interrupted campaign must not mix with the new run
        if Path(spec.run_dir).exists():
            shutil.rmtree(spec.run_dir)
    if shared_dir:
        todo = [_mounted(s, out, Path(shared_dir)) for s in todo]
    tasks = tasks_for(todo, shared_dir=None if shared_dir is None else "")
    out.mkdir(parents=True, exist_ok=True)
    try:
        shutil.copyfile(campaign.source, out / "campaign.yaml")
    except shutil.SameFileError:
        pass
    started, t0 = _now(), time.perf_counter()
    if progress is not None:
        progress.start(len(specs), len(done))
    records, interrupted, lost, workers = [], False, None, jobs
    try:
        if tasks:
            with _engine(engine, scheduler, jobs, retries) as eng:
                workers = eng.n_workers()
                if progress is not None:
                    progress.engine(eng)
                outcome = run_all(eng, tasks, retries=retries,
                                  on_start=progress.run_started if progress else None,
                                  on_output=_deliver,
                                  on_done=progress.run_done if progress else None)
            records, interrupted, lost = outcome.records, outcome.interrupted, outcome.lost
    finally:
        if progress is not None:
            progress.close()
    for r in records:
        r.run_dir = str(out / "runs" / r.condition / f"seed-{r.seed}")
        done[r.index] = r
    all_records = [done[s.index] for s in specs]
    results = build_results(campaign, all_records, out_dir=out, started=started, finished=_now(),
                            wall_s=time.perf_counter() - t0, interrupted=interrupted, jobs=workers)
    results["scheduler"] = "local" if scheduler is None and (engine is None or engine.local) else \
        (engine.address if engine else scheduler)
    results["lost"] = lost
    paths = write_results(out, results)
    return CampaignResult(out, results, all_records, paths, interrupted, lost)


def _engine(engine: Engine | None, scheduler: str | None, jobs: int, retries: int):
    if engine is not None:
        return contextlib.nullcontext(engine)
    return open_engine(scheduler, jobs, retries=retries)


def _mounted(spec: RunSpec, out: Path, mount: Path) -> RunSpec:
    """``spec`` with its run directory as the workers see it: ``OUT`` mounted at ``mount``."""
    return replace(spec, run_dir=str(mount / Path(spec.run_dir).relative_to(out)))


def _deliver(task: RunTask, output: RunOutput) -> None:
    """Write the files a worker handed back under ``--out`` (nothing to do when it wrote them in place)."""
    if output.files:
        write_run_files(task.run_dir, output.files)
