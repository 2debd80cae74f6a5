"""One run of a campaign, as a Dask worker executes it, and the record of its outcome.

:func:`execute` is the task: it runs a :class:`RunTask` (a config resolved by the client, a
seed, where its files belong) with :func:`hil.runtime.experiment.run_experiment` into a local
temporary directory, reads the run's files (``config.yaml``, ``log.mcap``, ``summary.json``,
``error.txt``, ``plot.png``) and hands them back in a :class:`RunOutput`; the client writes them
under ``--out``. No filesystem is shared with the client. With ``shared_dir`` the worker
writes the run directory there in place and hands back only the record.

A run that fails (a safety stop, a link failure, an exception in a law) is a record with its
exit code and reason, never an exception: Dask retries only runs whose worker process died.

Before running, the worker checks what it was sent: the client's pneuhil version must be its
own, and the run's board an emulator (``inproc://`` or ``spawn://``): a campaign never drives
hardware, whichever machine its runs land on.

Stopping: a task given a stop event (a ``distributed.Event`` the client sets on Ctrl-C) watches
it from a thread and asks the run's loop to stop at its next tick boundary (the run's own stop
path: outputs safe, log closed, ``summary.json`` with exit code 130).
"""

from __future__ import annotations

import json
import shutil
import tempfile
import threading
import time
import traceback
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import hil
from hil.config.experiment_config import PATH_KEYS, ExperimentConfig
from hil.errors import EXIT_INTERRUPTED, ConfigError, HilError
from hil.runtime.experiment import run_experiment

__all__ = ["RunRecord", "RunTask", "RunOutput", "execute", "record_from_summary", "read_summary", "failure",
           "input_files", "EXIT_ERROR", "NOT_RUN", "START_TOPIC", "EMULATOR_ENDPOINTS"]

#: exit reason of a run the campaign never started (it was stopped first)
NOT_RUN = "not run: the campaign was stopped first"

#: exit code of a run that raised an unexpected exception, or whose worker process died every time
EXIT_ERROR = 1

#: the Dask event topic on which a worker announces each run it starts
START_TOPIC = "pneuhil-run-start"

#: the only boards a campaign run may use: the emulator, in the worker's process or as its child
EMULATOR_ENDPOINTS = ("inproc://", "spawn://")


@dataclass
class RunRecord:
    """The outcome of one (condition, seed) run.

    ``metrics`` is the run's ``summary.json`` ``metrics`` (SI: m or rad, V); ``wall_s`` the
    run's wall time; ``reused`` marks a run taken from an earlier, interrupted campaign
    (``--resume``); ``worker`` the address of the Dask worker that ran it, ``attempts`` every
    worker it was started on, in order, with what happened there (``worker died`` or the exit
    reason). ``ok`` is ``exit_code == 0``: only those runs enter the statistics.
    """

    index: int
    condition: str
    seed: int
    run_dir: str
    exit_code: int
    exit_reason: str
    ticks: int = 0
    wall_s: float | None = None
    realtime_factor: float | None = None
    metrics: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    reused: bool = False
    worker: str | None = None
    attempts: list[dict] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.exit_code == 0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ok"] = self.ok
        return d


@dataclass(frozen=True)
class RunTask:
    """One (condition, seed) run as the client sends it to a worker.

    ``config`` is the run's resolved experiment config (seed and name included), so a worker
    needs no campaign or config file; ``run_dir`` is where its files go under ``--out`` on the
    client. ``shared_dir``: the run directory as the worker sees it when workers share the
    client's filesystem (files written in place, nothing handed back); None: a local temporary
    directory. ``keep``: the file names handed back (None: all). ``token`` tells this
    campaign's start announcements from other clients' on a shared cluster. ``inputs``: the data
    files the config names (``rig.file``, ``reference.path``: path → contents, read by the
    client, :func:`input_files`); a worker that does not hold the same contents at the same path
    runs on copies of them.
    """

    index: int
    condition: str
    seed: int
    config: ExperimentConfig
    run_dir: str
    plot: bool = False
    shared_dir: str | None = None
    keep: tuple[str, ...] | None = None
    stop_event: str | None = None
    token: str = ""
    version: str = hil.__version__
    inputs: dict[str, bytes] = field(default_factory=dict)


@dataclass
class RunOutput:
    """What a worker hands back: the record, the run's files (name → bytes; empty when written
    in place), the worker's address and the task's wall time on the worker (s)."""

    record: RunRecord
    files: dict[str, bytes]
    worker: str
    task_s: float


def record_from_summary(spec, summary: dict, **extra) -> RunRecord:
    """A record from a run's ``summary.json`` contents (``spec``: a RunTask or RunSpec)."""
    return RunRecord(index=spec.index, condition=spec.condition, seed=spec.seed, run_dir=spec.run_dir,
                     exit_code=int(summary.get("exit_code", EXIT_ERROR)),
                     exit_reason=str(summary.get("exit_reason", "no exit reason in summary.json")),
                     ticks=int(summary.get("ticks", 0)), wall_s=summary.get("wall_s"),
                     realtime_factor=(summary.get("timing") or {}).get("realtime_factor"), metrics=dict(summary.get("metrics") or {}),
                     notes=list(summary.get("notes") or []), **extra)


def failure(spec, code: int, reason: str, wall_s: float | None = None, **extra) -> RunRecord:
    """A record of a run that has no summary of its own."""
    return RunRecord(index=spec.index, condition=spec.condition, seed=spec.seed, run_dir=spec.run_dir,
                     exit_code=code, exit_reason=reason, wall_s=wall_s, **extra)


def read_summary(run_dir: str | Path) -> dict | None:
    """A run directory's ``summary.json``, or None if it has none (or it does not parse)."""
    p = Path(run_dir) / "summary.json"
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None


class _StopWatch:
    """Asks a run's loop to stop when the campaign's stop event is set.

    Given to :func:`run_experiment` as its ``hooks_factory``: it adds no per-tick hook, it only
    learns the run's handle and starts a thread that asks the scheduler whether the Dask event
    is set, once a second (a blocking wait would still be pending on the scheduler when the run
    ends)."""

    def __init__(self, event) -> None:
        self.event = event
        self.done = threading.Event()
        self.thread: threading.Thread | None = None

    def __call__(self, handle) -> list:
        self.thread = threading.Thread(target=self._watch, args=(handle.loop,), name="hil-campaign-stop",
                                       daemon=True)
        self.thread.start()
        return []

    def _watch(self, loop) -> None:
        while not self.done.wait(1.0):
            try:
                if self.event.is_set():
                    loop.request_stop("interrupted (the campaign was stopped)", EXIT_INTERRUPTED)
                    return
            except Exception:  # the scheduler went away: the client is gone too; let the run finish
                return

    def close(self) -> None:
        self.done.set()
        if self.thread is not None:
            self.thread.join(5.0)


def _worker():
    """The Dask worker running this task, or None outside one."""
    try:
        from distributed import get_worker
        return get_worker()
    except (ImportError, ValueError):
        return None


def _refusal(task: RunTask) -> str | None:
    if task.version != hil.__version__:
        return (f"refused: the client runs pneuhil {task.version}, this worker {hil.__version__}; install the "
                f"same version on every worker")
    if task.config.driver.endpoint not in EMULATOR_ENDPOINTS:
        return (f"refused: driver.endpoint is {task.config.driver.endpoint!r}; a campaign run may only use the "
                f"emulator ({' or '.join(EMULATOR_ENDPOINTS)})")
    return None


def _named_files(config: ExperimentConfig):
    """(section, key, path) of each data file ``config`` names (:data:`PATH_KEYS`), in order."""
    for i, (section, key) in enumerate(PATH_KEYS):
        value = getattr(getattr(config, section), key, None)
        if value:
            yield i, section, key, value


def input_files(config: ExperimentConfig, read: dict[str, bytes] | None = None) -> dict[str, bytes]:
    """The data files ``config`` names (``rig.file``, ``reference.path``; absolute in a resolved
    config), read here, in the client, to go with its runs; ``read`` keeps what was read for the
    next config of the same campaign (each file read once). Code a config names
    (``package.module:Name`` or ``file.py:Name``) is not shipped: a worker runs only code
    installed or present on it."""
    read = {} if read is None else read
    out: dict[str, bytes] = {}
    for _, section, key, value in _named_files(config):
        if value not in read:
            try:
                read[value] = Path(value).read_bytes()
            except OSError as exc:
                raise ConfigError(f"cannot read {value}: {exc.strerror or exc}", path=f"{section}.{key}") from None
        out[value] = read[value]
    return out


def _local_inputs(task: RunTask, folder: Path) -> tuple[ExperimentConfig, list[str]]:
    """The task's config as this worker runs it: each shipped file that this machine does not hold
    with the same contents at the same path is written to ``folder`` and named there instead.
    Also a note per copy."""
    config, notes = task.config, []
    for i, section, key, value in _named_files(task.config):
        data = task.inputs.get(value)
        if data is None:
            continue
        here = Path(value)
        try:
            if here.is_file() and here.read_bytes() == data:
                continue
        except OSError:
            pass
        copy = folder / f"{i}-{here.name}"
        copy.write_bytes(data)
        sect = getattr(config, section).model_copy(update={key: str(copy)})
        config = config.model_copy(update={section: sect})
        notes.append(f"{section}.{key}: ran on the client's {value}, shipped (not on this worker)")
    return config, notes


def _run(task: RunTask, run_dir: Path, stop: _StopWatch | None) -> RunRecord:
    t0 = time.perf_counter()
    folder = Path(tempfile.mkdtemp(prefix="hil-inputs-")) if task.inputs else None
    try:
        config, notes = _local_inputs(task, folder) if folder is not None else (task.config, [])
        # the run's config.yaml and log name the client's files, the ones the run means
        result = run_experiment(config, run_dir, hooks_factory=stop, recorded=task.config)
        record = record_from_summary(task, result.summary)
        record.notes.extend(notes)
    except HilError as exc:
        return failure(task, exc.exit_code, f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    except Exception as exc:  # a bug in a controller or the runtime must not end the campaign
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "error.txt").write_text(traceback.format_exc())
        return failure(task, EXIT_ERROR, f"error: {type(exc).__name__}: {exc}", time.perf_counter() - t0)
    finally:
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
    if task.plot:
        record.notes.append(_plot(run_dir, Path(task.run_dir)))
    return record


def _plot(run_dir: Path, shown_as: Path) -> str:
    from hil.results.plots import plot_run  # matplotlib, only for a campaign run with --plot

    try:
        return f"plot: {shown_as / Path(plot_run(run_dir)).name}"
    except Exception as exc:  # a figure is a by-product; its failure is not the run's
        return f"plot failed: {type(exc).__name__}: {exc}"


def execute(task: RunTask) -> RunOutput:
    """Run ``task`` in this process (a Dask worker, or any) and hand back its record and files;
    never raises for a failed run."""
    t0 = time.perf_counter()
    worker = _worker()
    address = worker.address if worker is not None else "local"
    client = None
    if worker is not None:
        from distributed import Event, get_client

        client = get_client()
        # the client's log_event is a call to the scheduler, not a batched message: the
        # announcement is there even if this process dies a moment later
        client.log_event(START_TOPIC, {"token": task.token, "index": task.index, "worker": address})
    refused = _refusal(task)
    if refused:
        return RunOutput(failure(task, EXIT_ERROR, refused, worker=address), {}, address, time.perf_counter() - t0)
    stop = None
    if task.stop_event and client is not None:
        event = Event(task.stop_event, client=client)
        if event.is_set():
            return RunOutput(failure(task, EXIT_INTERRUPTED, NOT_RUN, worker=address), {}, address,
                             time.perf_counter() - t0)
        stop = _StopWatch(event)
    tmp = None
    if task.shared_dir:
        run_dir = Path(task.shared_dir)
        if run_dir.exists():  # what an earlier attempt on a worker that died left behind
            shutil.rmtree(run_dir)
    else:
        tmp = Path(tempfile.mkdtemp(prefix="hil-run-"))
        run_dir = tmp / "run"
    try:
        record = _run(task, run_dir, stop)
        files = {}
        if tmp is not None and run_dir.is_dir():
            files = {p.name: p.read_bytes() for p in sorted(run_dir.iterdir())
                     if p.is_file() and (task.keep is None or p.name in task.keep)}
    finally:
        if stop is not None:
            stop.close()
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return RunOutput(replace(record, worker=address), files, address, time.perf_counter() - t0)
