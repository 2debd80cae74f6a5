"""Timing benchmark: real-time runs' period error next to cyclictest's, same machine, same run.

Closed-loop variants run a whole experiment in real time (the emulator spawned as a rigsim
process, or in the loop's process, its samples pacing the loop, the law controlling the valve) for the given duration
while ``cyclictest`` runs the same number of 1 ms periods beside it (``--sequential``: one
after the other), and print: period error p50/p99/max of the run against cyclictest's latency,
overruns per 10 000 ticks against cyclictest's wake-ups later than one period per 10 000, and
the run's tick budget (p50/p99/max of each stage of a tick, and of the host's whole work).

Clock variants run the runtime's own clock (:class:`hil.runtime.clocks.RealtimeClock`) with a
trivial body beside cyclictest, to show what the sleep-then-spin wait costs and buys.

Both figures are the same quantity: how late a periodic task starts after its absolute deadline
(cyclictest's "latency", the clock's "period error"), both taken on CLOCK_MONOTONIC in ns, and
both summarised by :class:`hil.runtime.clocks.DurationHistogram`. cyclictest only sleeps
(``clock_nanosleep`` to an absolute time); the clock sleeps, then spins, so the ``sleep-only``
variant (spin 0) is the like-for-like one and the others show what the spin buys, for the CPU
time printed beside it. cyclictest runs with ``--default-system`` so that it does not lower the
machine's wake-up latency (``/dev/cpu_dma_latency``) for itself and not for the loop.

Closed-loop variants:
  dabsmc      configs/cylinder-dabsmc-sine.yaml, default timing      vs cyclictest (SCHED_OTHER)
  pid         configs/cylinder-pid-sine.yaml, default timing         vs cyclictest (SCHED_OTHER)
  dabsmc-rt   DAB-SMC with SCHED_FIFO 80 (rigsim's clock 81)         vs cyclictest -p 80 -m
  dabsmc-inproc, pid-inproc  the same with the emulator in the loop's process (driver.endpoint
              inproc://): its sample clock is the host's, one wake-up per tick  vs cyclictest (SCHED_OTHER)
  dabsmc-inproc-rt  dabsmc-inproc with SCHED_FIFO 80                 vs cyclictest -p 80 -m
  dabsmc-pinned  DAB-SMC, loop pinned to the last CPU, rigsim to the others  vs cyclictest (not run unless named)
  dabsmc-shared-cpu  DAB-SMC, loop and rigsim both on the last CPU        vs cyclictest (not run unless named)
  dabsmc-count, dabsmc-inproc-count  dabsmc, dabsmc-inproc with overrun_policy 'count': after a
              stall the queued samples run back to back, late, where the default goes on to the
              newest (as cyclictest skips its missed periods)  (not run unless named)

Clock variants:
  sleep-only  spin 0, no process options           vs cyclictest (SCHED_OTHER)
  default     TimingConfig() defaults              vs cyclictest (SCHED_OTHER)
  no-gc-freeze  the defaults but the GC left running   vs cyclictest (SCHED_OTHER); with --body alloc
              it shows what gc_freeze buys (not run unless named)
  rt          defaults + SCHED_FIFO 80 + mlockall  vs cyclictest -p 80 -m (SCHED_FIFO 80, mlockall)
              (where not permitted, the notes say so and the loop runs without them)

cyclictest is in the package ``rt-tests`` (Debian/Ubuntu: ``sudo apt-get install rt-tests``;
Fedora: ``sudo dnf install realtime-tests``). Without it the script prints the loop's figures alone.

Usage::

    python bench/bench_timing.py                       # 10 s per variant: dabsmc, pid, dabsmc-rt,
                                                       # dabsmc-inproc, pid-inproc, dabsmc-inproc-rt
    python bench/bench_timing.py --duration 30 --variants default,rt --body alloc
    python bench/bench_timing.py --json timing.json
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import time
from collections import deque
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hil.runtime import os_realtime as realtime  # noqa: E402
from hil.config.experiment_config import TimingConfig  # noqa: E402
from hil.runtime.clocks import RealtimeClock  # noqa: E402
from hil.runtime.timing_stats import DurationHistogram  # noqa: E402

VARIANTS = {
    "sleep-only": (dict(spin_us=0.0, timer_slack_ns=None, gc_freeze=False), False),
    "default": ({}, False),
    "no-gc-freeze": (dict(gc_freeze=False), False),
    "rt": (dict(sched_fifo_priority=80, mlockall=True), True),
}
RT_PRIORITY = 80
INSTALL_HINT = ("cyclictest not found: install rt-tests (Debian/Ubuntu: sudo apt-get install rt-tests; "
                "Fedora: sudo dnf install realtime-tests) to compare against it")
_SAMPLE = re.compile(r"^\s*0:\s*\d+:\s*(\d+)\s*$")
ROOT = Path(__file__).resolve().parent.parent
CLOSED_LOOP = {
    "dabsmc": ("cylinder-dabsmc-sine", {}, False),
    "pid": ("cylinder-pid-sine", {}, False),
    "dabsmc-rt": ("cylinder-dabsmc-sine", {"loop.timing.sched_fifo_priority": RT_PRIORITY, "loop.timing.mlockall": True},
                  True),
    # the emulator in the loop's process, its sample clock on the host's clock: one wake-up per tick
    "dabsmc-inproc": ("cylinder-dabsmc-sine", {"driver.endpoint": "inproc://"}, False),
    "pid-inproc": ("cylinder-pid-sine", {"driver.endpoint": "inproc://"}, False),
    "dabsmc-inproc-rt": ("cylinder-dabsmc-sine", {"driver.endpoint": "inproc://",
                                                  "loop.timing.sched_fifo_priority": RT_PRIORITY,
                                                  "loop.timing.mlockall": True}, True),
    # policy 'count' (the default 'stop' without its bound ran so before it went on to the newest
    # sample): after a stall the queued samples run back to back, late (not run unless named)
    "dabsmc-count": ("cylinder-dabsmc-sine", {"loop.timing.overrun_policy": "count"}, False),
    "dabsmc-inproc-count": ("cylinder-dabsmc-sine", {"driver.endpoint": "inproc://",
                                                     "loop.timing.overrun_policy": "count"}, False),
    # the loop on the last CPU it may use, the spawned emulator on the others (not run unless named)
    "dabsmc-pinned": ("cylinder-dabsmc-sine", {"loop.timing.cpu_affinity": [max(os.sched_getaffinity(0))]}, False),
    # the loop and the spawned emulator both on the last CPU (a vCPU's stall holds both at once)
    "dabsmc-shared-cpu": ("cylinder-dabsmc-sine", {"loop.timing.cpu_affinity": [max(os.sched_getaffinity(0))],
                                                   "loop.timing.emulator_cpus": "loop"}, False),
}


def body_empty(k: int) -> None:
    return None


_RING: deque = deque(maxlen=4000)


def body_alloc(k: int) -> None:
    """Queues a per-tick record like a logging loop does (bounded ring): containers that survive
    long enough to reach the older GC generations, so full collections happen during the run."""
    record = {"k": k, "t": k * 1e-3, "u": [0.1 * k] * 6, "meas": (1.0, 2.0, 3.0), "flags": {"ok": True}}
    _RING.append(record)


BODIES = {"empty": body_empty, "alloc": body_alloc}


def cyclictest_command(loops: int, interval_us: int, rt: bool) -> list[str]:
    cmd = ["cyclictest", "-i", str(interval_us), "-l", str(loops), "-v", "-N", "--default-system"]
    if rt:
        cmd += ["-p", str(RT_PRIORITY), "-m"]
    return cmd


def start_cyclictest(loops: int, interval_us: int, rt: bool) -> subprocess.Popen | None:
    if shutil.which("cyclictest") is None:
        return None
    return subprocess.Popen(cyclictest_command(loops, interval_us, rt), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def finish_cyclictest(proc: subprocess.Popen) -> dict:
    """Wait for cyclictest; its per-cycle latencies (ns) summarised like the loop's, and its CPU."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out, err = proc.communicate()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    hist = DurationHistogram()
    for line in out.splitlines():
        m = _SAMPLE.match(line)
        if m:
            hist.add(int(m.group(1)))
    if proc.returncode != 0 or hist.n == 0:
        return {"error": f"cyclictest exited {proc.returncode}: {err.strip()[-300:]}"}
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"samples": hist.n, "latency_us": hist.summary_us(), "cpu_s": cpu, "hist": hist}


def run_loop(period_s: float, n: int, cfg: TimingConfig, body) -> dict:
    clock = RealtimeClock(period_s, cfg)
    with realtime.apply(cfg) as rt:
        cpu0 = time.thread_time()
        for k in clock.ticks(n):
            body(k)
        cpu = time.thread_time() - cpu0
    summary = clock.summary()
    return {"summary": summary, "notes": rt.notes, "granted": rt.granted, "cpu_s": cpu,
            "cpu_fraction": cpu / summary["elapsed_s"] if summary["elapsed_s"] else math.nan}


def run_closed_loop(name: str, duration_s: float, sequential: bool) -> dict:
    """One closed-loop real-time run beside cyclictest (same number of periods)."""
    import tempfile

    from hil import api

    config, sets, rt = CLOSED_LOOP[name]
    n = round(duration_s * 1000)
    result: dict = {"variant": name, "config": config, "ticks": n, "mode": "sequential" if sequential else "concurrent"}
    proc = start_cyclictest(n, 1000, rt)
    if proc is None:
        result["cyclictest"] = {"error": INSTALL_HINT}
    elif sequential:
        result["cyclictest"] = finish_cyclictest(proc)
    age_s = realtime.process_age_s()  # the run's own set-up: this process ran other variants before
    with tempfile.TemporaryDirectory() as tmp:
        run = api.run(ROOT / "configs" / f"{config}.yaml", Path(tmp) / "run", mode="realtime", duration_s=duration_s,
                      set=sets)
    startup = run.summary.get("startup_s")
    if proc is not None and not sequential:
        result["cyclictest"] = finish_cyclictest(proc)
    result["run"] = {"exit_reason": run.summary["exit_reason"], "timing": run.summary["timing"],
                     "metrics": run.summary.get("metrics"), "notes": run.notes,
                     "setup_s": None if startup is None or age_s is None else startup - age_s}
    return result


def print_closed_loop(res: dict) -> None:
    run = res["run"]
    t = run["timing"]
    # per 10 000 of the board's periods: the ticks run and those skipped (policy 'skip', lost samples)
    ticks = (t["ticks"] + (t.get("skipped") or 0)) or 1
    ct = res["cyclictest"]
    print(f"\n== {res['variant']}: {res['config']}, real time, {res['ticks']} ticks, {res['mode']} with cyclictest ==")
    for note in run["notes"]:
        print(f"   note: {note}")
    print(f"   ended: {run['exit_reason']}; RMSE {1e3 * (run['metrics'] or {}).get('rmse', math.nan):.3f} mm; "
          f"{t['clock']} clock; api.run to tick 0 "
          + ("—" if run["setup_s"] is None else f"{run['setup_s']:.2f} s"))
    keys = ("p50", "p99", "max")
    pe = t["period_error_us"]
    # late/10k: the run's overruns (ticks that started more than a period late) and cyclictest's
    # wake-ups later than a period; runs/10k: the runs of consecutive overruns, each begun by one
    # late start (after a stall of D ms the loop runs the ~D queued ticks late, back to back,
    # where cyclictest's next wake-up is on time again)
    print(f"   {'µs':<28}" + "".join(f"{k:>10}" for k in keys) + f"{'late/10k':>10}{'runs/10k':>10}")
    print(f"   {'run period error':<28}" + "".join(f"{fmt(pe[k]):>10}" for k in keys)
          + f"{1e4 * t['overruns'] / ticks:10.1f}{1e4 * t['overrun_runs'] / ticks:10.1f}")
    send = t.get("board_send_us")
    if send:  # rigsim stamps when it sent each sample: the board's share of the lateness
        print(f"   {'  of which the board sent late':<28}" + "".join(f"{fmt(send[k]):>10}" for k in keys)
              + f"{'':>10}{1e4 * t['overrun_runs_board'] / ticks:10.1f}   (runs begun by the board)")
    if t.get("skipped"):
        print(f"   {'  samples passed over':<28}" + f"{'':>30}{1e4 * t['skipped'] / ticks:10.1f}"
              + f"   (not controlled: policy 'skip', or lost: {t.get('lost_samples', 0)})")
    if "error" in ct:
        print(f"   cyclictest: {ct['error']}")
    else:
        lat = ct["latency_us"]
        late = ct["hist"].count_above(1_000_000)
        print(f"   {'cyclictest latency':<28}" + "".join(f"{fmt(lat[k]):>10}" for k in keys)
              + f"{1e4 * late / ct['samples']:10.1f}{1e4 * late / ct['samples']:10.1f}")
        res["ratio"] = {k: pe[k] / lat[k] if lat[k] > 0 else math.nan for k in keys}
        res["ratio"]["late"] = (t["overruns"] / ticks) / (late / ct["samples"]) if late else math.nan
        res["ratio"]["runs"] = (t["overrun_runs"] / ticks) / (late / ct["samples"]) if late else math.nan
        print(f"   {'ratio run/cyclictest':<28}" + "".join(f"{res['ratio'][k]:10.3g}" for k in keys)
              + f"{res['ratio']['late']:10.3g}{res['ratio']['runs']:10.3g}")
    print("   tick budget (µs)        " + "".join(f"{k:>10}" for k in keys))
    for stage, q in t["stages_us"].items():
        if isinstance(q, dict):
            print(f"     {stage:<22}" + "".join(f"{fmt(q[k]):>10}" for k in keys))
    print(f"     first tick's work      {fmt(t['stages_us']['first_tick_work'])}")


def run_variant(name: str, duration_s: float, rate_hz: float, sequential: bool, body, spin_us) -> dict:
    overrides, rt = VARIANTS[name]
    overrides = dict(overrides)
    if spin_us is not None and name != "sleep-only":
        overrides["spin_us"] = spin_us
    cfg = TimingConfig(**overrides)
    period_s = 1.0 / rate_hz
    n = round(duration_s * rate_hz)
    interval_us = round(period_s * 1e6)
    result: dict = {"variant": name, "config": cfg.model_dump(), "ticks": n,
                    "mode": "sequential" if sequential else "concurrent"}
    proc = start_cyclictest(n, interval_us, rt)
    if proc is None:
        result["cyclictest"] = {"error": INSTALL_HINT}
    elif sequential:
        result["cyclictest"] = finish_cyclictest(proc)
    result["loop"] = run_loop(period_s, n, cfg, body)
    if proc is not None and not sequential:
        result["cyclictest"] = finish_cyclictest(proc)
    return result


def fmt(v: float) -> str:
    if v is None or math.isnan(v):
        return "—"
    return f"{v:9.2f}" if abs(v) < 100 else f"{v:9.0f}"


def print_variant(res: dict, period_s: float) -> None:
    loop = res["loop"]
    s = loop["summary"]
    pe = s["period_error_us"]
    ct = res["cyclictest"]
    print(f"\n== {res['variant']} ({res['ticks']} periods of {period_s * 1e6:.0f} µs, {res['mode']};"
          f" spin {s['spin_us']:.0f} µs) ==")
    for note in loop["notes"]:
        print(f"   note: {note}")
    keys = ("p50", "p99", "p999", "max")
    print(f"   {'µs':<24}" + "".join(f"{k:>10}" for k in keys) + f"{'CPU':>8}")
    dt = s["elapsed_s"]
    print(f"   {'loop period error':<24}" + "".join(f"{fmt(pe[k]):>10}" for k in keys)
          + f"{100 * loop['cpu_fraction']:7.1f}%")
    if "error" in ct:
        print(f"   cyclictest: {ct['error']}")
    else:
        lat = ct["latency_us"]
        print(f"   {'cyclictest latency':<24}" + "".join(f"{fmt(lat[k]):>10}" for k in keys)
              + f"{100 * ct['cpu_s'] / dt:7.1f}%")
        ratios = {k: pe[k] / lat[k] if lat[k] > 0 else math.nan for k in keys}
        res["ratio"] = ratios
        print(f"   {'ratio loop/cyclictest':<24}" + "".join(f"{ratios[k]:10.3g}" for k in keys))
    c = s["compute_us"]
    print(f"   loop compute (body + iterator) µs: p50 {c['p50']:.1f}, p99 {c['p99']:.1f},"
          f" max {c['max']:.1f}; overruns {s['overruns']} (worst start {s['worst_late_us']:.0f} µs late)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="example: python bench/bench_timing.py --duration 10")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds per variant (default 10)")
    ap.add_argument("--rate", type=float, default=1000.0, help="loop rate in Hz (default 1000)")
    ap.add_argument("--variants", default="dabsmc,pid,dabsmc-rt,dabsmc-inproc,pid-inproc,dabsmc-inproc-rt",
                    help=f"comma-separated, of {', '.join([*CLOSED_LOOP, *VARIANTS])}")
    ap.add_argument("--sequential", action="store_true",
                    help="run cyclictest first, then the loop (default: side by side)")
    ap.add_argument("--body", choices=sorted(BODIES), default="empty", help="tick body (default empty)")
    ap.add_argument("--spin-us", type=float, default=None, help="override spin_us (not for sleep-only)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS and v not in CLOSED_LOOP]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}; choose from {[*CLOSED_LOOP, *VARIANTS]}")
    period_s = 1.0 / args.rate
    print(f"timing bench on {platform.node()}: {platform.system()} {platform.release()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}, body '{args.body}'")
    if shutil.which("cyclictest") is None:
        print(INSTALL_HINT)
    results = []
    for name in names:
        if name in CLOSED_LOOP:
            res = run_closed_loop(name, args.duration, args.sequential)
            print_closed_loop(res)
        else:
            res = run_variant(name, args.duration, args.rate, args.sequential, BODIES[args.body], args.spin_us)
            print_variant(res, period_s)
        res.get("cyclictest", {}).pop("hist", None)
        results.append(res)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=str))
        print(f"\nresults written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
