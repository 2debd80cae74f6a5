"""Helper threads stay ordinary when the loop thread is real time: the control server thread,
ZeroMQ's I/O threads, the CURVE authenticator and the Foxglove server's threads run SCHED_OTHER,
off the loop's pinned CPU."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from hil.network import curve as keys
from hil.remote.control_server import ControlServer
from hil.network.sockets import RemoteContext
from hil.network.threads import call_in_ordinary_thread
from tests.test_control_fakes import make_run

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="Linux scheduling API")


def task_ids() -> set[int]:
    return {int(t) for t in os.listdir("/proc/self/task")}


def comm(tid: int) -> str:
    return Path(f"/proc/self/task/{tid}/comm").read_text().strip()


def in_loop_thread(fn):
    """Run ``fn`` in a thread made SCHED_FIFO and pinned to CPU 0, as realtime.apply would; return
    its value and the thread's native id (joined, the thread may linger in /proc a moment)."""
    box = {}

    def body():
        box["tid"] = threading.get_native_id()
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        except PermissionError:
            box["skip"] = True
            return
        os.sched_setaffinity(0, {0})
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc
        finally:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))

    t = threading.Thread(target=body)
    t.start()
    t.join()
    if box.get("skip"):
        pytest.skip("SCHED_FIFO not permitted here")
    if "error" in box:
        raise box["error"]
    return box["value"], box["tid"]


def test_helper_threads_started_from_a_realtime_loop_thread_are_ordinary(tmp_path):
    if (os.cpu_count() or 1) < 2 or len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs")
    keys.create_keys(tmp_path)
    before = task_ids()
    run = make_run(n_ticks=10)

    def start():
        remote = RemoteContext.open(keys.load_server_keys(tmp_path))
        server = ControlServer("tcp://127.0.0.1:*", handle=run.handle, remote=remote, secure=True).start()
        return remote, server

    (remote, server), loop_tid = in_loop_thread(start)
    try:
        helpers = task_ids() - before - {loop_tid}
        names = {tid: comm(tid) for tid in helpers}
        assert any(n.startswith("ZMQbg") for n in names.values()), names  # libzmq's I/O and reaper threads
        assert server._thread.native_id in helpers and remote.authenticator.thread.native_id in helpers
        assert len(helpers) == 4, names  # I/O, reaper, authenticator, control server
        for tid, name in names.items():
            assert os.sched_getscheduler(tid) == os.SCHED_OTHER, name
            assert 0 not in os.sched_getaffinity(tid), name  # moved off the loop's CPU
    finally:
        server.close()
        remote.close()


def test_an_ordinary_caller_is_left_as_it_is():
    seen = call_in_ordinary_thread(lambda: (os.sched_getscheduler(0), os.sched_getaffinity(0)))
    assert seen == (os.SCHED_OTHER, os.sched_getaffinity(0))


def test_the_foxglove_servers_threads_started_from_a_realtime_loop_thread_are_ordinary():
    """A run builds its hooks in the loop's thread, already SCHED_FIFO and pinned: the Foxglove
    server's threads (its websocket runtime) must not inherit either."""
    pytest.importorskip("foxglove")
    from hil.remote.foxglove_server import FoxgloveServer

    if (os.cpu_count() or 1) < 2 or len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs two CPUs")
    before = task_ids()
    server, loop_tid = in_loop_thread(lambda: FoxgloveServer("127.0.0.1", 0, columns=["x", "u"], dt=0.001))
    try:
        helpers = task_ids() - before - {loop_tid}
        names = {tid: comm(tid) for tid in helpers}
        assert helpers, "the server started no thread"
        for tid, name in names.items():
            assert os.sched_getscheduler(tid) == os.SCHED_OTHER, name
            assert 0 not in os.sched_getaffinity(tid), name  # off the loop's CPU
    finally:
        server.close()
