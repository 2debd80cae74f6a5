"""The live status line of `hil run`: on a terminal one line that is rewritten in place, with the
tick, elapsed time, real-time factor, RMSE so far and overruns; nothing when stderr is not a
terminal, nothing with --quiet."""

from __future__ import annotations

import io
import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

from hil.cli.run import StatusLine
from tests.test_control_fakes import make_run

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "cylinder-pid-sine.yaml"


def test_the_line_says_where_the_run_is():
    run = make_run(n_ticks=400, mode="lockstep")
    run.loop.run()
    out = io.StringIO()
    status = StatusLine(run.handle, stream=out, interval_s=0.01)
    time.sleep(0.05)
    status.close()
    line = status.line()
    assert line.startswith("hil: tick 400/400, ") and "x real time" in line and "RMSE " in line
    assert "\r" in out.getvalue() and out.getvalue().endswith("\r\033[K")  # the line is cleared at the end


def _run_on_a_terminal(out: Path, *args: str) -> str:
    master, slave = pty.openpty()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "hil", "run", str(CONFIG), "--duration", "10", "--endpoint",
                          "inproc://", "--out", str(out),
                          *args], stdin=slave, stdout=slave, stderr=slave, env=env, close_fds=True)
    os.close(slave)
    chunks = []
    while True:
        r, _, _ = select.select([master], [], [], 60)
        if not r:
            break
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    p.wait(60)
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


def test_on_a_terminal_a_live_line_and_with_quiet_none(tmp_path):
    shown = _run_on_a_terminal(tmp_path / "a")
    quiet = _run_on_a_terminal(tmp_path / "b", "--quiet")
    assert "\rhil: tick " in shown and "RMSE " in shown and "completed after 10000 ticks" in shown
    assert "\rhil: tick " not in quiet and "completed after 10000 ticks" in quiet


def test_not_on_a_terminal_no_live_line(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-m", "hil", "run", str(CONFIG), "--duration", "1", "--endpoint", "inproc://",
                        "--out", str(tmp_path / "run")], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0 and "\r" not in r.stderr and "hil: tick" not in r.stderr


def test_the_closing_line_says_how_many_ticks_were_skipped_and_lost():
    from hil.cli.run import format_summary

    timing = {"period_error_us": {"p99": 150.2, "max": 1166.0}, "overruns": 11, "realtime_factor": 1.0}
    base = {"name": "rt", "exit_reason": "completed", "ticks": 10_000, "metrics": {}}
    line = format_summary({**base, "timing": {**timing, "skipped": 26, "lost_samples": 2}})
    assert "overruns 11; 26 ticks skipped (2 lost); 1.0x real time" in line
    assert "skipped" not in format_summary({**base, "timing": {**timing, "skipped": 0}})
