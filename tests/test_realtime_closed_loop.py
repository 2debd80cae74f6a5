"""Feedback laws controlling in real time, against rigsim over its socket, with the emulator in the
loop's process, and against the virtual board on a pty: each run completes and tracks as well as the same config in lockstep (RMSE within
1.5× + 0.3 mm). And with a CPU hog on one core a run ends cleanly either way: completed, or
stopped by the overrun policy with exit 4 and a complete log, never by a position limit.

The loop asks for SCHED_FIFO (and a spawned or started emulator runs one step above it), as a
lab rig's real-time host would, and stops for overruns only after 100 missed periods; where
this machine refuses SCHED_FIFO, a clean stop by the overrun policy is the accepted outcome, not a
pass of the tracking check.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hil.log import read_log

ROOT = Path(__file__).resolve().parent.parent
DURATION = "5"
FIFO = ["--set", "loop.timing.sched_fifo_priority=50",
        # one stall of the machine (a shared CI host, another VM) of D ms misses about D periods
        # (the late tick and the samples passed over after it): the default of 20 stops at a
        # 20 ms stall, which these tests of tracking are not about (bench/ measures lateness). A
        # run still stops, and fails here, if the host cannot keep up for 0.1 s.
        "--set", "loop.timing.max_consecutive_overruns=100"]


def hil_run(config: str, *args: str, timeout: float = 180) -> tuple[subprocess.CompletedProcess, dict]:
    out = Path(args[args.index("--out") + 1])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "hil", "run", str(ROOT / "configs" / f"{config}.yaml"), "-q",
                        "--duration", DURATION, *args], capture_output=True, text=True, env=env, timeout=timeout)
    return r, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def lockstep_rmse(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lockstep")
    got = {}
    for name in ("cylinder-pid-sine", "cylinder-dabsmc-sine"):
        r, s = hil_run(name, "--endpoint", "inproc://", "--out", str(tmp / name))
        assert r.returncode == 0, r.stderr
        got[name] = s["metrics"]["rmse"]
    return got


def fifo_refused(summary: dict) -> bool:
    return any("SCHED_FIFO" in n and ("not permitted" in n or "refused" in n) for n in summary.get("notes", []))


def check_run(r: subprocess.CompletedProcess, s: dict, rmse_lockstep: float) -> None:
    if r.returncode == 4 and fifo_refused(s):  # no real-time priority here: a clean stop is the outcome
        assert "loop overrun" in s["exit_reason"] and "position" not in s["exit_reason"], s["exit_reason"]
        return
    assert r.returncode == 0, f"{s['exit_reason']}\n{r.stderr}"
    assert s["exit_reason"] == "completed" and s["ticks"] == int(float(DURATION) * 1000)
    m = s["metrics"]
    assert m["u_rms"] > 0.1  # the valve was driven: feedback, not a neutral valve
    assert m["rmse"] <= 1.5 * rmse_lockstep + 0.3e-3, (m["rmse"], rmse_lockstep)
    assert s["timing"]["clock"] == "board" and s["mode"] == "realtime"


@pytest.mark.parametrize("name", ["cylinder-pid-sine", "cylinder-dabsmc-sine"])
def test_real_time_over_the_socket_tracks_like_lockstep(name, lockstep_rmse, tmp_path):
    r, s = hil_run(name, "--mode", "realtime", *FIFO, "--out", str(tmp_path / "rt"))
    check_run(r, s, lockstep_rmse[name])
    assert s["link"]["timeouts"] == 0
    assert s["link"]["stream"] == "datagram"  # a spawned emulator streams by datagram (ZeroMQ for requests)


@pytest.mark.parametrize("name", ["cylinder-pid-sine", "cylinder-dabsmc-sine"])
def test_real_time_with_the_emulator_in_process_tracks_like_lockstep(name, lockstep_rmse, tmp_path):
    r, s = hil_run(name, "--mode", "realtime", "--endpoint", "inproc://", *FIFO, "--out", str(tmp_path / "rt"))
    check_run(r, s, lockstep_rmse[name])
    assert s["link"]["stream"] == "in-process" and s["link"]["dropped"] == 0
    # the board's clock is this process's: a sample for every instant, none lost (a late tick
    # passes over the samples queued behind it: run or passed over, each is accounted for)
    t = s["timing"]
    assert t["ticks"] + t["skipped"] == int(float(DURATION) * 1000) and t["lost_samples"] == 0


@pytest.mark.parametrize("name", ["cylinder-pid-sine", "cylinder-dabsmc-sine"])
def test_real_time_on_the_virtual_serial_board_tracks_like_lockstep(name, lockstep_rmse, tmp_path):
    link = tmp_path / "board.link"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    board = subprocess.Popen([sys.executable, "-m", "rigsim", "board", "--rig", str(ROOT / "configs/rigs/cylinder.yaml"),
                              "--pty", "--mode", "realtime", "--seed", "1", "--realtime-priority", "51",
                              "--link-file", str(link)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not link.exists():
            assert board.poll() is None and time.monotonic() < deadline, board.stderr.read().decode()
            time.sleep(0.05)
        r, s = hil_run(name, "--mode", "realtime", "--endpoint", link.read_text().strip(), *FIFO,
                       "--out", str(tmp_path / "rt"))
    finally:
        board.terminate()
        board.wait(10)
    check_run(r, s, lockstep_rmse[name])
    assert s["link"]["crc_errors"] == 0


def test_a_cpu_hog_on_one_core_ends_the_run_cleanly_either_way(tmp_path):
    """No real-time priority, a busy process on CPU 0: the run completes, or the overrun policy
    stops it (exit 4, outputs safe, log complete); lateness never becomes a position-limit stop."""
    hog = subprocess.Popen([sys.executable, "-c", "import os; os.sched_setaffinity(0, {0})\nwhile True: pass"])
    try:
        time.sleep(0.3)
        out = tmp_path / "hog"
        r, s = hil_run("cylinder-dabsmc-sine", "--mode", "realtime", "--out", str(out))
    finally:
        hog.kill()
        hog.wait()
    assert r.returncode in (0, 4), r.stderr
    if r.returncode == 4:
        assert s["exit_reason"].startswith("safety stop: loop overrun: ticks"), s["exit_reason"]
    assert "position" not in s["exit_reason"]
    log = read_log(out)
    # every tick run is in the log, in order; the samples passed over (and any lost) are counted
    assert len(log) + s["timing"]["skipped"] == s["ticks"] and not log.truncated
    t = log.columns["t"]
    # in order; the ticks passed over are gaps (tick 0 too, when the hog held the loop past it)
    assert (np.diff(t) > 0).all() and round(t[0] * 1000) <= s["timing"]["skipped"]
    assert round(t[-1] * 1000) + 1 - len(t) == s["timing"]["skipped"]
    assert [e.kind for e in log.events][-1] == "stop"
