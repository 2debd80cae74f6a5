"""Every way a run can go wrong ends with safe outputs, a one-line reason, the right exit code
and an intact log. Runs the real `hil` command against real rigsim processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hil.log import LOG_FILENAME, read_log
from tests.conftest import ROOT, Client, rigsim

OUT = "valve1/command_v"


def write_cfg(tmp_path: Path, **over) -> Path:
    cfg = {
        "name": "fault",
        "seed": 0,
        "rig": {"actuator": "cylinder", "valves": "5/3", "load_mass": 9.0},
        "controller": {"kind": "pid"},
        "reference": {"kind": "sine", "amplitude": 0.1, "frequency_hz": 0.1},
        "loop": {"rate_hz": 1000, "duration_s": 2.0},
        "driver": {"mode": "lockstep", "timeout_s": 1.0},
    }
    for key, value in over.items():
        cur = cfg
        parts = key.split("__")
        for p in parts[:-1]:
            cur = cur.setdefault(p, {})
        cur[parts[-1]] = value
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def hil(*args, **kw) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "hil", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=kw.pop("timeout", 180), **kw)


def spawn_hil(*args) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "hil", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)


def summary(run: Path) -> dict:
    return json.loads((run / "summary.json").read_text())


def assert_log_intact(run: Path, s: dict) -> None:
    log = read_log(run / LOG_FILENAME)
    assert len(log.columns["t"]) == s["ticks"]
    assert log.metadata["seed"] == str(s["seed"]) or log.metadata["seed"] == s["seed"]


def assert_board_safe(endpoint: str) -> None:
    c = Client(endpoint)
    try:
        st = c.call("status")
    finally:
        c.close()
    assert st["outputs"][OUT] == 5.0


def test_position_limit_stops_with_exit_4_and_safe_outputs(tmp_path):
    with rigsim("lockstep") as server:
        cfg = write_cfg(tmp_path, controller={"kind": "constant", "gains": {"u": 2.0}}, loop__duration_s=10.0)
        run = tmp_path / "run"
        r = hil("run", cfg, "--endpoint", server.endpoint, "--out", run)
        assert r.returncode == 4, r.stderr
        s = summary(run)
        assert s["exit_reason"].startswith("safety stop: position")
        assert "outside the limits" in r.stdout
        assert 100 < s["ticks"] < 10_000
        assert_log_intact(run, s)
        assert_board_safe(server.endpoint)


def test_pressure_limit(tmp_path):
    rig = yaml.safe_load((ROOT / "configs/rigs/cylinder.yaml").read_text())
    rig["limits"]["pressure_max_pa"] = 0.42e6
    rig_path = tmp_path / "rig.yaml"
    rig_path.write_text(yaml.safe_dump(rig))
    cfg = write_cfg(tmp_path, rig__file=str(rig_path), controller={"kind": "constant", "gains": {"u": 1.5}})
    run = tmp_path / "run"
    r = hil("run", cfg, "--out", run)
    assert r.returncode == 4, r.stderr
    assert summary(run)["exit_reason"].startswith("safety stop: pressure p")  # p2 is compressed first
    assert_log_intact(run, summary(run))


def test_nan_from_controller(tmp_path):
    with rigsim("lockstep") as server:
        cfg = write_cfg(tmp_path, controller={"kind": "tests.ctrl_fixtures:NanAfter"})
        run = tmp_path / "run"
        r = hil("run", cfg, "--endpoint", server.endpoint, "--out", run)
        assert r.returncode == 4
        s = summary(run)
        assert "controller output is nan at tick 100" in s["exit_reason"]
        assert s["ticks"] == 100
        assert_log_intact(run, s)
        assert_board_safe(server.endpoint)


def test_exception_in_controller_is_a_safe_stop(tmp_path):
    cfg = write_cfg(tmp_path, controller={"kind": "tests.ctrl_fixtures:Raises"})
    run = tmp_path / "run"
    r = hil("run", cfg, "--out", run)
    assert r.returncode == 4
    assert "ZeroDivisionError: bug in the law" in summary(run)["exit_reason"]
    assert summary(run)["ticks"] == 50


def test_lost_link_frozen_emulator(tmp_path):
    with rigsim("lockstep") as server:
        cfg = write_cfg(tmp_path, loop__duration_s=60.0, driver__timeout_s=0.5)
        run = tmp_path / "run"
        p = spawn_hil("run", cfg, "--endpoint", server.endpoint, "--out", run)
        deadline = time.time() + 60  # the log opens after the handshake: then steps are going
        while not (run / LOG_FILENAME).exists() and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        server.proc.send_signal(signal.SIGSTOP)
        try:
            out, err = p.communicate(timeout=60)
        finally:
            server.proc.send_signal(signal.SIGCONT)
        assert p.returncode == 3, err
        s = summary(run)
        assert "no reply to 'step' within 0.5 s" in s["exit_reason"]
        assert server.endpoint in s["exit_reason"] and "last received: step reply with sample tick" in s["exit_reason"]
        assert_log_intact(run, s)
        assert s["link"]["timeouts"] >= 1


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        kids += [int(x) for x in text]
    return kids


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])  # real time: the samples come by datagram
def test_emulator_death_is_a_link_failure(tmp_path, mode):
    # late ticks are counted, not a stop: on a loaded machine an overrun stop could end the run
    # (and its emulator) before the kill this test is about
    cfg = write_cfg(tmp_path, loop__duration_s=60.0, driver__mode=mode, loop__timing__overrun_policy="count")
    run = tmp_path / "run"
    p = spawn_hil("run", cfg, "--out", run)
    deadline = time.time() + 60
    while not (run / LOG_FILENAME).exists() and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    kids = _children(p.pid)
    assert len(kids) == 1, p.poll()
    os.kill(kids[0], signal.SIGKILL)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 3, err
    s = summary(run)
    assert "emulator process died (exit code -9)" in s["exit_reason"]
    if mode == "realtime":
        assert s["link"]["stream"] == "datagram"
    assert_log_intact(run, s)


@pytest.mark.parametrize("sig,name", [(signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")])
def test_interrupt_and_terminate(tmp_path, sig, name):
    with rigsim("lockstep") as server:
        cfg = write_cfg(tmp_path, loop__duration_s=60.0)
        run = tmp_path / "run"
        p = spawn_hil("run", cfg, "--endpoint", server.endpoint, "--out", run)
        deadline = time.time() + 60
        while not (run / LOG_FILENAME).exists() and time.time() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)
        p.send_signal(sig)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 130, err
        s = summary(run)
        assert s["exit_reason"] == f"interrupted ({name})"
        assert 0 < s["ticks"] < 60_000
        assert_log_intact(run, s)
        assert_board_safe(server.endpoint)


def test_interrupting_a_real_time_run_with_the_emulator_in_process(tmp_path):
    """SIGTERM mid-run: the loop ends at a tick boundary with exit 130, the in-process board is
    made safe and gives its account (the summary's link section), the log holds every tick run."""
    cfg = write_cfg(tmp_path, loop__duration_s=60.0, driver__mode="realtime", driver__endpoint="inproc://",
                    loop__timing__overrun_policy="count")
    run = tmp_path / "run"
    p = spawn_hil("run", cfg, "--out", run, "-q")
    deadline = time.time() + 60
    while not (run / LOG_FILENAME).exists() and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    s = summary(run)
    assert s["exit_reason"] == "interrupted (SIGTERM)" and s["timing"]["clock"] == "board"
    assert 0 < s["ticks"] < 60_000 and s["link"]["stream"] == "in-process"
    assert s["link"]["board_late_writes"] is not None  # the board answered after the stop
    assert_log_intact(run, s)


def test_bad_config_exit_2_names_the_key(tmp_path):
    cfg = write_cfg(tmp_path, controller={"kind": "pid", "gains": {"kp": "high"}})
    r = hil("run", cfg, "--out", tmp_path / "run")
    assert r.returncode == 2
    assert "controller.gains.kp" in r.stderr and "high" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_unreachable_emulator_endpoint(tmp_path):
    cfg = write_cfg(tmp_path, driver__timeout_s=0.3)
    run = tmp_path / "run"
    r = hil("run", cfg, "--endpoint", "tcp://127.0.0.1:9", "--out", run)
    assert r.returncode == 3
    s = summary(run)
    assert "tcp://127.0.0.1:9" in s["exit_reason"] and "no reply to 'hello'" in s["exit_reason"]
