"""Where the log writer's work lands against the loop's ticks, in a real-time run.

Runs one closed-loop real-time run (DAB-SMC by default; the emulator spawned, or in process with
``--endpoint inproc://``), records when the writer thread converts a batch and flushes a chunk,
and when each tick's work ran, and prints: how many ticks overlapped the writer's work, and how
often a tick's work was slow (more than ``--slow-us`` over the run's median) with and without an
overlap. The writer shares the interpreter with the loop, so a flush inside a tick can hold the
loop up to the interpreter's switch interval; a flush in the loop's idle time costs it nothing.

Usage::

    python bench/bench_log_in_ticks.py                    # 10 s, DAB-SMC, rigsim spawned
    python bench/bench_log_in_ticks.py --duration 30 --endpoint inproc://
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "cylinder-dabsmc-sine.yaml"))
    ap.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    ap.add_argument("--endpoint", default=None, help="driver.endpoint (default: the config's, spawn://)")
    ap.add_argument("--slow-us", type=float, default=60.0, help="a tick is slow this far over the median (µs)")
    args = ap.parse_args()

    import numpy as np

    from hil import api
    from hil.log import writer
    from hil.runtime import timing_stats

    stamps: list = []
    windows: list[tuple[int, int]] = []
    add = timing_stats.StageTimes.add

    def keep(self, row):
        stamps.append(row)
        add(self, row)

    timing_stats.StageTimes.add = keep
    for name in ("_convert", "_flush"):  # the writer's work that holds the interpreter
        original = getattr(writer.RunLog, name)

        def timed(self, *a, _original=original):
            t0 = time.monotonic_ns()
            out = _original(self, *a)
            windows.append((t0, time.monotonic_ns()))
            return out

        setattr(writer.RunLog, name, timed)
    with tempfile.TemporaryDirectory() as tmp:
        r = api.run(args.config, Path(tmp) / "run", mode="realtime", duration_s=args.duration,
                    set=["loop.timing.overrun_policy=count"], **({"endpoint": args.endpoint} if args.endpoint else {}))
    ticks = np.array(stamps, dtype=np.int64)
    busy = np.array(windows, dtype=np.int64).reshape(-1, 2)
    work = (ticks[:, -1] - ticks[:, 0]) / 1e3
    slow = work > np.median(work) + args.slow_us
    start, end = ticks[:, :1], ticks[:, -1:]
    overlap = ((busy[:, 0] < end) & (busy[:, 1] > start)).any(axis=1)
    span = (busy[:, 1] - busy[:, 0]) / 1e3
    print(f"# {Path(args.config).name}, {args.duration:g} s real time, ended: {r.summary['exit_reason']}")
    print(f"writer work: {len(busy)} pieces, p50 {np.median(span):.0f} µs, max {span.max():.0f} µs")
    print(f"ticks: {len(ticks)}, work p50 {np.median(work):.0f} µs; slow (> median + {args.slow_us:g} µs): {slow.sum()}")
    print(f"ticks that overlapped the writer's work: {overlap.sum()}, of which slow {np.sum(slow & overlap)} "
          f"({100 * np.sum(slow & overlap) / max(overlap.sum(), 1):.0f} %); the other ticks slow "
          f"{100 * np.sum(slow & ~overlap) / max(np.sum(~overlap), 1):.1f} %")


if __name__ == "__main__":
    main()
