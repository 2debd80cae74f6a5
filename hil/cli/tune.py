"""``hil tune CONFIG --space SPACE.yaml``: tune a config's gains with Optuna on the campaign engine,
then validate the result on held-out conditions (:mod:`hil.campaign.tuning`)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from hil.errors import ConfigError, HilError

HELP = "tune controller gains with Optuna (trials run as campaign runs), then validate on held-out conditions"
EXAMPLE = """examples:
  hil tune configs/cylinder-dabsmc-thesis-sine.yaml --space configs/tuning/cylinder-dabsmc-thesis.yaml \\
      --trials 40 --out runs/tune-cylinder
  hil tune configs/cylinder-dabsmc-thesis-sine.yaml --space configs/tuning/cylinder-dabsmc-thesis.yaml \\
      --trials 60 --out runs/tune-cylinder --resume          # 20 more trials in the same study
  hil run runs/tune-cylinder/best.yaml                        # the tuned config, as it is

outputs: OUT/best.yaml, OUT/trials.csv, OUT/history.png, OUT/importance.png, OUT/validation.md,
OUT/validation/ (the held-out campaign), OUT/study.db (the Optuna study), OUT/trials/<n>/ (each
trial's run summaries)
exit codes: 0 done, 1 no trial met the saturation limit (best.yaml is the least bad), 2 bad config,
space file or usage, 3 the Dask scheduler is unreachable or went away, 130 interrupted (finish with --resume)
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``hil tune`` options."""
    from hil.campaign.runner import default_jobs
    from hil.cli.campaign import add_engine_arguments

    parser.add_argument("config", metavar="CONFIG", help="the starting experiment config")
    parser.add_argument("--space", required=True, metavar="SPACE.yaml", help="tuning space (see docs/tuning.md)")
    parser.add_argument("--trials", type=int, required=True, metavar="N",
                        help="trials in the study (with --resume: until the study holds N)")
    parser.add_argument("--jobs", "-j", type=int, metavar="N", help=f"worker processes of the local cluster "
                        f"(default: the CPUs, here {default_jobs()})")
    add_engine_arguments(parser, campaign=False)
    parser.add_argument("--out", required=True, metavar="DIR", help="output directory (the study lives there)")
    parser.add_argument("--resume", action="store_true", help="continue the study in --out")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress, only the final line")


def run(args: argparse.Namespace) -> int:
    """Run ``hil tune`` with parsed ``args``; return the exit code."""
    from hil.campaign.cluster import quiet_engine_logs, scheduler_address
    from hil.campaign.progress import PlainTrialProgress, RichTrialProgress
    from hil.campaign.tuning import tune
    from hil.cli.campaign import jobs_from, retries_from
    from hil.config.experiment_config import read_config
    from hil.config.validation import load_yaml

    quiet_engine_logs()
    command = "hil tune " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["tune"] else \
        f"hil tune {args.config} --space {args.space} --trials {args.trials} --out {args.out}"
    try:
        jobs, retries = jobs_from(args), retries_from(args)
        scheduler = scheduler_address(args.scheduler, None)
        progress = None
        if not args.quiet:
            actuator = read_config(args.config).rig.actuator
            metric = (load_yaml(args.space).get("objective") or {}).get("metric", "rmse")
            name = Path(args.space).stem
            progress = RichTrialProgress(actuator, metric, name) if sys.stderr.isatty() \
                else PlainTrialProgress(actuator, metric)
        result = tune(args.config, args.space, args.out, trials=args.trials, jobs=jobs,
                      scheduler=scheduler, resume=args.resume, retries=retries, progress=progress,
                      command=command)
    except HilError as exc:
        print(f"hil tune: error: {exc}", file=sys.stderr)
        return exc.exit_code
    if result.lost:
        print(f"hil tune: error: {result.lost}; {result.n_trials} trials in {result.out_dir / 'study.db'}; "
              f"continue with --resume --out {result.out_dir}", file=sys.stderr)
        return result.exit_code
    if result.interrupted:
        print(f"hil tune: interrupted after {result.n_trials} trials; continue with --resume --out {result.out_dir}",
              file=sys.stderr)
        return result.exit_code
    best = result.best
    if best is None:
        print(f"hil tune: no trial completed ({result.n_trials} trials); see {result.paths['trials']}", file=sys.stderr)
        return result.exit_code
    print(f"hil tune: {result.n_trials} trials; best trial {best['number']}"
          f"{'' if best['feasible'] else ' (no trial met the saturation limit)'}; {result.paths['best']}; "
          f"{result.paths['validation']}", file=sys.stderr)
    if not args.quiet:
        print(result.paths["validation"].read_text(), end="")
    return result.exit_code
