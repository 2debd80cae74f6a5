"""Are the machine's late wake-ups per CPU or whole-machine? cyclictest on every CPU at once.

Runs ``cyclictest`` with one thread pinned to each CPU this process may use, all with the same
1 ms interval (``-d 0``), for ``--duration`` seconds, and prints per CPU: latency p50/p99/max
and the wake-ups later than one period; then how many of each CPU's late wake-ups had a late
wake-up on another CPU within ``--window`` periods. On a virtual machine whose host deschedules
each vCPU on its own, few coincide, and two processes on two CPUs meet about twice the late
wake-ups one process does (the loop and a spawned emulator: docs/timing.md).

Usage::

    python bench/bench_vcpu_stalls.py                 # 30 s, --default-system as bench_timing.py
    python bench/bench_vcpu_stalls.py --duration 60 --window 3
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys

import numpy as np

_LINE = re.compile(r"^\s*(\d+):\s*(\d+):\s*(\d+)\s*$")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="seconds (default 30)")
    ap.add_argument("--window", type=int, default=3, help="periods either side that count as together")
    args = ap.parse_args()
    if shutil.which("cyclictest") is None:
        print("cyclictest not found: install rt-tests (Debian/Ubuntu: sudo apt-get install rt-tests)")
        return 1
    cpus = sorted(os.sched_getaffinity(0))
    loops = round(args.duration * 1000)
    cmd = ["cyclictest", "-i", "1000", "-d", "0", "-l", str(loops), "-t", str(len(cpus)),
           "-a", ",".join(map(str, cpus)), "-v", "-N", "--default-system"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    lat: dict[int, dict[int, int]] = {t: {} for t in range(len(cpus))}
    for line in out.splitlines():
        m = _LINE.match(line)
        if m:
            thread, cycle, ns = map(int, m.groups())
            lat[thread][cycle] = ns
    late = {t: {c for c, ns in v.items() if ns > 1_000_000} for t, v in lat.items()}
    print(f"# {' '.join(cmd)}")
    print(f"| CPU | wake-ups | p50 µs | p99 µs | max µs | later than a period "
          f"| of which another CPU's too (±{args.window} periods) |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for t, cpu in enumerate(cpus):
        v = np.array(list(lat[t].values()), dtype=np.int64) / 1e3
        others = set().union(*(late[u] for u in late if u != t))
        together = sum(any(c + d in others for d in range(-args.window, args.window + 1)) for c in late[t])
        print(f"| {cpu} | {len(v)} | {np.median(v):.0f} | {np.percentile(v, 99):.0f} | {v.max():.0f} "
              f"| {len(late[t])} | {together} |")
    print(f"\nthe CPUs' late wake-ups: {sum(len(v) for v in late.values())} in all; a process on each CPU "
          f"meets its own CPU's, so two processes on two CPUs meet about the sum")
    return 0


if __name__ == "__main__":
    sys.exit(main())
