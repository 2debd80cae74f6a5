"""First-tick benchmark: what tick 0 costs against the median tick, run after run.

Runs ``--runs`` short real-time runs of a config (the emulator spawned, or in process with
``--endpoint inproc://``; board pacing, overrun policy ``count``) and prints, per run, the host's work in tick 0 (``timing.stages_us.
first_tick_work``), the median tick's, their ratio, tick 0's slowest stage, and how late tick 0
and the median tick started after their samples' instants (the log's ``period_error_us``). With
``--without-rehearsal`` the rehearsal the runtime does right after the start exchange is skipped
(the warm-up before it still runs), to show what that rehearsal buys. The last column and line
give the base rate: how often the later ticks of the same runs cost more than 2x their run's
median, against how often tick 0 does.

Usage::

    python bench/bench_first_tick.py                                  # 12 runs of 1 s, DAB-SMC
    python bench/bench_first_tick.py --runs 8 --without-rehearsal
    python bench/bench_first_tick.py --config configs/cylinder-pid-sine.yaml
    python bench/bench_first_tick.py --endpoint inproc://       # the emulator in process
    python bench/bench_first_tick.py --set loop.timing.sched_fifo_priority=50
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "cylinder-dabsmc-sine.yaml"))
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--duration", type=float, default=1.0, help="seconds per run (default 1)")
    ap.add_argument("--endpoint", default=None,
                    help="driver.endpoint (default: the config's, spawn://); inproc:// for the emulator in process")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="more config overrides, as hil run --set (e.g. loop.timing.sched_fifo_priority=50)")
    ap.add_argument("--without-rehearsal", action="store_true",
                    help="skip the rehearsal right after the start exchange")
    args = ap.parse_args()

    from hil import api
    from hil.log import read_log
    from hil.runtime import timing_stats
    from hil.runtime.loop import Loop

    first_stamps: list = []
    works: list[int] = []  # every tick's work (ns), for how often a later tick is as slow as tick 0 may be
    add = timing_stats.StageTimes.add

    def keep_first(self, stamps):
        if not first_stamps:
            first_stamps.append(stamps)
        works.append(stamps[-1] - stamps[0])
        add(self, stamps)

    timing_stats.StageTimes.add = keep_first
    if args.without_rehearsal:
        warm_up = Loop.warm_up

        def before_start_only(self, sample, rounds=3):
            if rounds != 1:  # the runtime's post-start rehearsal is the one-round call
                warm_up(self, sample, rounds)

        Loop.warm_up = before_start_only

    stages = timing_stats.STAGES
    ratios = []
    print(f"# {Path(args.config).name}, {args.runs} runs of {args.duration:g} s"
          f"{', endpoint ' + args.endpoint if args.endpoint else ''}{''.join(', ' + s for s in args.set)}, "
          f"{'without' if args.without_rehearsal else 'with'} the rehearsal after start; µs")
    print("| run | tick 0 | median tick | ratio | tick 0's slowest stage | tick 0 late | median late "
          "| later ticks over 2x the median |")
    print("| ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |")
    later_over = later_n = 0
    for i in range(args.runs):
        first_stamps.clear()
        works.clear()
        with tempfile.TemporaryDirectory() as tmp:
            r = api.run(args.config, Path(tmp) / "run", mode="realtime", duration_s=args.duration,
                        set=["loop.timing.overrun_policy=count", *args.set],
                        **({"endpoint": args.endpoint} if args.endpoint else {}))
            late0 = read_log(Path(tmp) / "run").timing["period_error_us"][0]
        st = r.summary["timing"]["stages_us"]
        ratio = st["first_tick_work"] / st["work"]["p50"]
        ratios.append(ratio)
        s = first_stamps[0]
        per_stage = {stages[j]: (s[j + 1] - s[j]) / 1e3 for j in range(len(stages))}
        worst = max(per_stage, key=per_stage.get)
        over = sum(w > 2e3 * st["work"]["p50"] for w in works[1:])
        later_over += over
        later_n += len(works) - 1
        print(f"| {i + 1} | {st['first_tick_work']:.0f} | {st['work']['p50']:.0f} | {ratio:.1f} | "
              f"{worst} {per_stage[worst]:.0f} | {late0:.0f} | {r.summary['timing']['period_error_us']['p50']:.0f} "
              f"| {100 * over / max(len(works) - 1, 1):.1f} % |")
    within = sum(r <= 2.0 for r in ratios)
    print(f"\nratio: median {statistics.median(ratios):.2f}, min {min(ratios):.2f}, max {max(ratios):.2f}; "
          f"{within} of {len(ratios)} runs within 2x")
    # the base rate: how often any later tick of the same runs costs more than 2x its run's median
    print(f"tick 0 over 2x the median in {100 * (len(ratios) - within) / len(ratios):.1f} % of runs; "
          f"the later ticks of the same runs in {100 * later_over / max(later_n, 1):.1f} % of {later_n} ticks")


if __name__ == "__main__":
    main()
