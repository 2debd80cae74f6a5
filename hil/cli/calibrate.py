"""``hil calibrate FILE.yaml``: fit the emulator's uncertain plant parameters to the thesis's rows or
to logs of one's own rig, with Optuna (:mod:`hil.campaign.calibration`)."""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

from hil.errors import EXIT_OK, ConfigError, HilError

HELP = "fit the emulator's plant parameters to the thesis's tables or to recorded runs (Optuna)"
EXAMPLE = """examples:
  hil calibrate configs/calibration/cylinder-thesis.yaml --trials 40 --jobs 2 --out runs/cal-cylinder
  hil calibrate configs/calibration/cylinder-thesis.yaml --trials 4 --duration 2 --out runs/cal-quick
  hil calibrate my-rig-logs.yaml --trials 30 --write-rig configs/rigs/my-rig-calibrated.yaml

outputs: OUT/report.md and OUT/report.json (fitted parameters; thesis mode: every row emulated against the
thesis with the nominal and the calibrated rig, training and held-out rows apart, and the geometric mean of
emulated/thesis over the held-out rows), OUT/trials.csv, OUT/<rig>-calibrated.yaml (the rig file with its
identified: section)
exit codes: 0 done, 2 bad calibration file or usage, 3 the Dask scheduler is unreachable or went away,
130 interrupted
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``hil calibrate`` options."""
    from hil.cli.campaign import add_engine_arguments

    parser.add_argument("calibration", metavar="FILE.yaml", help="calibration file (see docs/calibration.md)")
    parser.add_argument("--trials", type=int, default=30, metavar="N", help="Optuna trials (default 30)")
    parser.add_argument("--jobs", "-j", type=int, metavar="N", help="workers of the local Dask cluster that runs "
                        "every trial's campaign (default: the CPUs)")
    add_engine_arguments(parser, campaign=False)  # --scheduler, --retries
    parser.add_argument("--out", metavar="DIR", help="output directory (default runs/calibrate-<name>-<timestamp>)")
    parser.add_argument("--duration", type=float, metavar="S", help="run length of every run (s), overriding the file")
    parser.add_argument("--seeds", type=int, metavar="N", help="noise seeds per condition, overriding the file")
    parser.add_argument("--write-rig", metavar="PATH", help="also copy the calibrated rig file here")
    parser.add_argument("--quiet", "-q", action="store_true", help="no progress, only the final line")


def run(args: argparse.Namespace) -> int:
    """Run ``hil calibrate`` with parsed ``args``; return the exit code."""
    from hil.campaign.calibration import calibrate, load_calibration
    from hil.campaign.cluster import quiet_engine_logs, scheduler_address
    from hil.campaign.runner import default_out_dir
    from hil.cli.campaign import jobs_from, retries_from

    quiet_engine_logs()
    try:
        scheduler = scheduler_address(args.scheduler, None)
        jobs, retries = jobs_from(args), retries_from(args)
        if args.duration is not None and not (args.duration > 0 and math.isfinite(args.duration)):
            raise ConfigError(f"must be > 0 s, got {args.duration}", path="--duration")
        if args.seeds is not None and args.seeds < 1:
            raise ConfigError(f"must be >= 1, got {args.seeds}", path="--seeds")
        cal = load_calibration(args.calibration)
        updates = {k: v for k, v in (("duration_s", args.duration), ("seeds", args.seeds)) if v is not None}
        if updates:
            cal.spec = cal.spec.model_copy(update=updates)
        out = Path(args.out) if args.out else default_out_dir(f"calibrate-{cal.spec.name}")

        def progress(number, values, loss, best):
            if args.quiet:
                return
            shown = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())
            print(f"hil calibrate: trial {number + 1}/{args.trials}: loss "
                  f"{'failed' if loss is None else f'{loss:.4g}'} (best {best:.4g}) {shown}", file=sys.stderr)

        if not args.quiet:
            what = f"{len(cal.train)} training + {len(cal.held_out)} held-out conditions" if cal.campaign_path \
                else f"{len(cal.logs)} recorded run(s)"
            print(f"hil calibrate: {cal.spec.name}: {len(cal.keys)} parameters, {args.trials} trials on {what} "
                  f"-> {out}", file=sys.stderr)
        result = calibrate(cal, out, trials=args.trials, jobs=jobs, scheduler=scheduler, retries=retries,
                           progress=progress)
        if args.write_rig:
            shutil.copyfile(result.paths["rig"], args.write_rig)
    except KeyboardInterrupt:
        print("hil calibrate: interrupted", file=sys.stderr)
        return 130
    except HilError as exc:
        print(f"hil calibrate: error: {exc}", file=sys.stderr)
        return exc.exit_code
    rep = result.report
    g = lambda v: "—" if v is None else f"{v:.4g}"
    line = f"hil calibrate: loss {g(result.best_loss)} (nominal rig {g(result.nominal_loss)})"
    if rep.get("mode") == "thesis":
        line += (f"; held-out geometric mean emulated/thesis {g(rep['calibrated']['held_out_geomean'])} "
                 f"(nominal {g(rep['nominal']['held_out_geomean'])})")
    print(f"{line}; {result.paths['report']}", file=sys.stderr)
    if not args.quiet:
        print(result.paths["report"].read_text(), end="")
    return EXIT_OK
