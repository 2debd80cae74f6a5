"""``hil campaign FILE.yaml``: an experiment campaign, run in parallel, results next to the thesis's
(:mod:`hil.campaign`)."""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path

from hil.errors import EXIT_OK, ConfigError, HilError

HELP = "run an experiment campaign (conditions x seeds) in parallel and tabulate it next to the thesis"
EXAMPLE = """examples:
  hil campaign configs/campaigns/thesis-cylinder.yaml                  # every row, 5 seeds, 20 s runs
  hil campaign configs/campaigns/thesis-cylinder.yaml --duration 2 --seeds 1 --out runs/quick
  hil campaign configs/campaigns/thesis-cylinder.yaml --only 'pid-*' --only 'smc-*' --list
  hil campaign configs/campaigns/thesis-muscles.yaml --jobs 4 --socket --plot
  hil campaign configs/campaigns/thesis-cylinder.yaml --out runs/full --resume   # finish an interrupted one
  hil campaign configs/campaigns/thesis-cylinder.yaml --scheduler tcp://simhost:8786   # on an existing Dask cluster

The runs go to an embedded local Dask cluster (--jobs workers) unless a scheduler is named
(--scheduler, the campaign file's `scheduler:`, or DASK_SCHEDULER_ADDRESS): a cluster started
with `dask scheduler` and `dask worker tcp://HOST:8786 --nthreads 1` (see docs/campaigns.md).

outputs: OUT/results.csv, OUT/results.json (SI units), OUT/results.md (mm or degrees), OUT/runs/<condition>/seed-<n>/
exit codes: 0 every run completed, 1 some runs failed (results are still written), 2 bad campaign file
or usage, 3 the Dask scheduler is unreachable or went away (results of the finished runs are
written; finish with --resume), 130 interrupted (results of the finished runs are written)
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``hil campaign`` options."""
    from hil.campaign.runner import default_jobs

    parser.add_argument("campaign", metavar="FILE.yaml", help="campaign file (see docs/campaigns.md)")
    parser.add_argument("--jobs", "-j", type=int, metavar="N", help=f"worker processes of the local cluster "
                        f"(default: the CPUs, here {default_jobs()})")
    add_engine_arguments(parser)
    parser.add_argument("--out", metavar="DIR", help="output directory (default runs/<campaign>-<timestamp>)")
    parser.add_argument("--duration", type=float, metavar="S", help="run length of every run (s), e.g. short runs for CI")
    parser.add_argument("--seeds", type=int, metavar="N", help="repeats per condition: the first N of the file's seeds")
    parser.add_argument("--socket", action="store_true", help="run the emulator as rigsim processes over its socket "
                        "(default: the campaign's transport, normally in-process)")
    parser.add_argument("--only", action="append", default=[], metavar="PATTERN",
                        help="run only the conditions matching this glob (repeatable)")
    parser.add_argument("--list", action="store_true", help="show the expanded conditions and exit")
    parser.add_argument("--resume", action="store_true", help="in an existing --out, reuse the runs that completed "
                        "with the same config and run the rest")
    parser.add_argument("--plot", action="store_true", help="render each run's figure into its run directory, "
                        "and the campaign's figure into OUT")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress, only the final line")


def jobs_from(args: argparse.Namespace) -> int:
    """``--jobs``, or the CPUs when it is not given; 0 or less is refused (not taken for "not given")."""
    from hil.campaign.runner import default_jobs

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"must be >= 1, got {args.jobs}", path="--jobs")
    return args.jobs or default_jobs()


def retries_from(args: argparse.Namespace) -> int:
    """``--retries``, refused below 0."""
    if args.retries < 0:
        raise ConfigError(f"must be >= 0, got {args.retries}", path="--retries")
    return args.retries


def add_engine_arguments(parser: argparse.ArgumentParser, *, campaign: bool = True) -> None:
    """The options that say where runs execute (shared with ``hil tune``, which has no campaign
    file to name a scheduler and no run directories to share)."""
    from hil.campaign.cluster import DEFAULT_RETRIES

    default = "the file's `scheduler:`, DASK_SCHEDULER_ADDRESS" if campaign else "DASK_SCHEDULER_ADDRESS"
    parser.add_argument("--scheduler", metavar="ADDR", help="run on the Dask cluster of this scheduler "
                        f"(tcp://HOST:8786); default: {default}, or a local cluster")
    if campaign:
        parser.add_argument("--shared-dir", nargs="?", const="", metavar="PATH",
                            help="the workers share this machine's filesystem and write the run directories in place "
                            "(OUT as they see it: PATH, default the same path) instead of handing the files back")
    parser.add_argument("--retries", type=int, default=DEFAULT_RETRIES, metavar="N",
                        help=f"times a run whose worker process died is run again (default {DEFAULT_RETRIES})")


def _list(campaign) -> None:
    print(f"{campaign.name}: {len(campaign.conditions)} conditions x {len(campaign.seeds)} seeds "
          f"({', '.join(map(str, campaign.seeds))}) on the {campaign.actuator}")
    for c in campaign.conditions:
        f = "" if c.frequency_hz is None else f" {c.frequency_hz:g} Hz"
        thesis = f"  thesis {c.thesis.row} (Table {'/'.join(c.thesis.tables)})" if c.thesis else ""
        print(f"  {c.name}: {c.controller} {c.valves} {c.reference}{f}, load {c.load_mass:g} kg "
              f"(model {c.model_load_mass:g} kg), {c.duration_s:g} s, {c.base.name}{thesis}")


def _run(args: argparse.Namespace, campaign, engine):
    from hil.campaign.progress import PlainProgress, RichProgress
    from hil.campaign.runner import default_out_dir, run_campaign

    out = Path(args.out) if args.out else default_out_dir(campaign.name)
    n_runs = len(campaign.conditions) * len(campaign.seeds)
    progress = None
    if not args.quiet:
        where = f"{engine.planned} local workers" if engine.local else f"the cluster at {engine.address}"
        print(f"hil campaign: {campaign.name}: {len(campaign.conditions)} conditions x "
              f"{len(campaign.seeds)} seeds = {n_runs} runs on {where} "
              f"({'in-process' if campaign.endpoint == 'inproc://' else 'socket'} emulator) -> {out}",
              file=sys.stderr)
        progress = RichProgress(campaign.actuator, campaign.name) if sys.stderr.isatty() \
            else PlainProgress(campaign.actuator)
    return run_campaign(campaign, out, plot=args.plot, resume=args.resume, progress=progress, engine=engine,
                        shared_dir=args.shared_dir, retries=args.retries)


def _plot_campaign(out: Path) -> None:
    """The campaign figure (each run's figure is drawn by its worker)."""
    from hil.results.plots import plot_campaign

    try:
        print(f"hil campaign: figure {plot_campaign(out)}", file=sys.stderr)
    except Exception as exc:  # the results are written; a figure that fails must not hide them
        print(f"hil campaign: the campaign figure failed: {type(exc).__name__}: {exc}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Run ``hil campaign`` with parsed ``args``; return the exit code."""
    from hil.campaign.cluster import open_engine, quiet_engine_logs, scheduler_address
    from hil.campaign.spec import load_campaign
    from hil.config.validation import load_yaml

    quiet_engine_logs()
    try:
        jobs, retries = jobs_from(args), retries_from(args)
        with contextlib.ExitStack() as stack:
            engine = None
            if not args.list:   # the cluster starts while the campaign file is checked
                from_file = load_yaml(args.campaign).get("scheduler")
                scheduler = scheduler_address(args.scheduler, from_file if isinstance(from_file, str) else None)
                engine = stack.enter_context(open_engine(scheduler, jobs, retries=retries))
            campaign = load_campaign(args.campaign, duration_s=args.duration, seeds=args.seeds,
                                     endpoint="spawn://" if args.socket else None, only=args.only)
            if args.list:
                _list(campaign)
                return EXIT_OK
            result = _run(args, campaign, engine)
    except HilError as exc:
        print(f"hil campaign: error: {exc}", file=sys.stderr)
        return exc.exit_code
    if args.plot:
        _plot_campaign(result.out_dir)
    res = result.results
    if result.lost:
        print(f"hil campaign: error: {result.lost}; {res['n_ok']}/{res['n_runs']} runs completed, results in "
              f"{result.paths['md']}; finish it with --resume --out {result.out_dir}", file=sys.stderr)
        return result.exit_code
    line = f"hil campaign: {res['n_ok']}/{res['n_runs']} runs completed in {res['wall_s']:.1f} s; " \
           f"{result.paths['md']}"
    if result.interrupted:
        line += f"; interrupted: finish it with --resume --out {result.out_dir}"
    print(line, file=sys.stderr)
    if not args.quiet:
        print(result.paths["md"].read_text(), end="")
    return result.exit_code
