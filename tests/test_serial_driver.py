"""The serial DAQ driver against rigsim's board engine on a real pty (in this process, on a thread),
and against the same engine behind a TCP socket (``socket://``, a board behind ser2net).

Everything on the line is the real protocol; faults are injected into the bytes, never mocked.
"""

from __future__ import annotations

import contextlib
import gc
import math
import random
import re
import select
import socket
import struct
import threading
import time

import pytest

from drivers.serial_daq import SerialDAQDriver
from hil.wire.serial_frames import WIRE_VERSION, FrameReader, FrameType, encode_frame
from hil.errors import LinkError, ProtocolError
from hil.wire.rigsim_protocol import request, sample_from_wire
from hil.config.rig import load_rig
from rigsim.board import VirtualBoard
from rigsim.pty_board import BoardLink, LineFaults, PtyBoard
from rigsim.server import BoardService
from tests.conftest import RIGS

pytestmark = pytest.mark.timeout(60)

OUT = "valve1/command_v"
CYL = RIGS / "cylinder.yaml"


@contextlib.contextmanager
def pty_board(seed: int = 0, rig=CYL, overrides: dict | None = None, **link_kw):
    """A BoardLink around a fresh VirtualBoard on a new pty, served on a thread."""
    board = VirtualBoard(load_rig(rig, overrides=overrides), seed=seed)
    board.warm_up()  # compile the plant now, not inside the first exchange
    link = BoardLink(board, **link_kw)
    pty = PtyBoard(link)
    th = threading.Thread(target=pty.serve, kwargs={"poll_s": 0.01}, daemon=True)
    th.start()
    try:
        yield pty
    finally:
        pty.request_stop()
        th.join(5)
        pty.close()


def commands(n: int) -> list[dict]:
    """A command sequence that moves the piston both ways, with some ticks that write nothing
    (the outputs must then hold, as the driver contract says)."""
    out = []
    for k in range(n):
        if k % 50 == 49:
            out.append({})
        else:
            out.append({OUT: 5.0 + 3.0 * math.sin(2 * math.pi * k / 250)})
    return out


def bits(s) -> tuple:
    """Every channel value of a sample, as exact bit patterns (truth left out: not on the wire)."""
    enc = tuple((n, e.counts, e.since_edge_s.hex(), e.interval_s.hex(), e.direction)
                for n, e in sorted(s.encoders.items()))
    return (s.tick, s.board_time_s.hex(), tuple((n, v.hex()) for n, v in sorted(s.analog.items())), enc)


def run_driver(drv: SerialDAQDriver, cmds: list[dict]) -> list[tuple]:
    drv.open()
    got = [bits(drv.read())]
    for c in cmds:
        drv.write(c)
        got.append(bits(drv.read()))
    return got


def run_service(seed: int, cmds: list[dict], rig=CYL, overrides: dict | None = None) -> list[tuple]:
    svc = BoardService(rig, load_rig(rig), seed=seed, mode="lockstep")
    svc.handle(request("hello"))
    r = svc.handle(request("configure", seed=seed, rig=overrides or {}))
    got = [bits(sample_from_wire(r["sample"]))]
    for k, c in enumerate(cmds):
        r = svc.handle(request("step", tick=k, outputs=c))
        assert r["ok"], r
        got.append(bits(sample_from_wire(r["sample"])))
    return got


# -- handshake -------------------------------------------------------------------------------

def test_handshake_gives_the_boards_inventory():
    with pty_board(seed=4) as pty:
        with SerialDAQDriver(pty.path, mode="lockstep") as drv:
            inv = drv.inventory
            want = pty.link.board.inventory()
            assert inv.analog_in == want.analog_in
            assert inv.analog_out == want.analog_out
            assert inv.encoders == want.encoders
            assert (inv.board, inv.rate_hz, inv.watchdog_s, inv.mode) == (want.board, 1000.0, want.watchdog_s,
                                                                           "lockstep")
            assert inv.protocol_version == WIRE_VERSION
            assert inv.extra["rig"] == "festo-cylinder" and inv.extra["seed"] == "4"
            assert inv.extra["endpoint"] == pty.path
            s = drv.read()
            assert s.tick == 0 and s.board_time_s == 0.0 and s.truth is None


def test_a_board_of_another_protocol_version_is_refused_naming_both():
    with pty_board(version=2) as pty:
        drv = SerialDAQDriver(pty.path, timeout_s=1.0)
        with pytest.raises(ProtocolError) as e:
            drv.open()
        msg = str(e.value)
        assert "wire protocol version 2" in msg and "version 1" in msg
        assert msg.startswith(pty.path)
        assert drv._port is None  # closed on the way out


def test_a_mode_the_board_does_not_offer_is_refused():
    with pty_board(modes=("realtime",)) as pty:
        with pytest.raises(ProtocolError, match=r"does not offer lockstep mode \(it offers: realtime"):
            SerialDAQDriver(pty.path, mode="lockstep", timeout_s=1.0).open()


def test_an_unopenable_port_is_a_link_error_naming_it():
    with pytest.raises(LinkError, match="/dev/does-not-exist: cannot open the serial port"):
        SerialDAQDriver("/dev/does-not-exist").open()


def test_settings_are_validated_and_shown():
    with pytest.raises(ValueError, match="mode"):
        SerialDAQDriver("/dev/x", mode="fast")
    with pytest.raises(ValueError, match="timeout_s"):
        SerialDAQDriver("/dev/x", timeout_s=0)
    with pytest.raises(ValueError, match="error_budget"):
        SerialDAQDriver("/dev/x", error_budget=-1)
    assert repr(SerialDAQDriver("loop://", baud=115200)) == (
        "SerialDAQDriver('loop://', baud=115200, mode='lockstep', timeout_s=2, error_budget=50, retry_s=0.02, "
        "max_backlog=50)")


def test_loop_url_hears_only_its_own_hello_and_gives_up_cleanly():
    """loop:// echoes the host's frames back: a HELLO is not a board's answer."""
    drv = SerialDAQDriver("loop://", timeout_s=0.3)
    t0 = time.monotonic()
    with pytest.raises(ProtocolError, match="unexpected frame type 0x01") as e:
        drv.open()
    assert time.monotonic() - t0 < 1.0
    assert "loop://" in str(e.value)


# -- lockstep: same bits as the board service ------------------------------------------------

def test_lockstep_gives_the_board_services_bits_exactly():
    cmds = commands(600)
    with pty_board(seed=11) as pty:
        drv = SerialDAQDriver(pty.path)
        got = run_driver(drv, cmds)
        link = pty.link
    want = run_service(11, cmds)
    assert got == want
    assert [g[0] for g in got] == list(range(601))
    # the plant did move: encoder edges were seen, with their timing
    assert any(g[3][0][1] != 0 for g in got) and any(g[3][0][3] != float("inf").hex() for g in got)
    # a clean line: nothing damaged, every OUTPUT applied once; a repeat the board saw can only
    # be the host's own retry after a reply took longer than retry_s (a loaded machine)
    assert link.writes == 600 and link.rx_bad == 0
    assert link.rx_duplicates <= drv.link.timeouts
    assert drv.stats()["errors_charged"] == 0  # and such a silence is not charged


def test_four_outputs_and_partial_writes_on_the_muscles():
    """Four 2/2 valves, each tick writing a different subset: unnamed outputs hold, as on the
    emulator (the OUTPUT frame's channel mask)."""
    rig, over = RIGS / "muscles.yaml", {"valves": "2/2"}
    rnd = random.Random(3)
    names = [f"valve{i}/command_v" for i in (1, 2, 3, 4)]
    v1, v2, v3, v4 = names
    cmds = []
    for k in range(600):  # fill muscle 1 and vent muscle 2, then the other way round
        if k in (0, 300):
            on, off = ((v1, v4), (v2, v3)) if k == 0 else ((v2, v3), (v1, v4))
            cmds.append({**{n: 10.0 for n in on}, **{n: 0.0 for n in off}})
        else:  # mostly nothing written (all hold), sometimes one valve restated
            c = {}
            if rnd.random() < 0.2:
                n = rnd.choice(names)
                c[n] = 10.0 if n in on else 0.0
            cmds.append(c)
    with pty_board(seed=7, rig=rig, overrides=over) as pty:
        drv = SerialDAQDriver(pty.path)
        got = run_driver(drv, cmds)
        assert drv.inventory.analog_out_names() == tuple(names)
        drv.close()
    assert got == run_service(7, cmds, rig=rig, overrides=over)
    assert len({g[3] for g in got}) > 10  # the shaft did turn


def test_two_sessions_on_one_board_start_from_the_same_state():
    cmds = commands(120)
    with pty_board(seed=2) as pty:
        a = run_driver(SerialDAQDriver(pty.path), cmds)
        b = run_driver(SerialDAQDriver(pty.path), cmds)
    assert a == b


def test_safe_and_stats_after_a_clean_run():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path)
        run_driver(drv, [{OUT: 8.0}] * 100)
        assert pty.link.board.outputs()[OUT] == pytest.approx(8.0, abs=2e-4)
        drv.safe()
        assert pty.link.board.outputs()[OUT] == 5.0
        st = drv.stats()
        drv.close()
        drv.close()  # idempotent
    assert st["crc_errors"] == st["dropped"] == st["timeouts"] == st["errors_charged"] == 0
    assert st["board"]["writes"] == 100 and st["board"]["outputs_v"] == [5.0]
    assert st["bytes_in"] > 100 * 35 and st["replies"] >= 101


def test_a_board_behind_a_tcp_socket_url():
    """socket://host:port, the way a board behind ser2net is reached: same bits as on the pty."""
    cmds = commands(150)
    link = BoardLink(VirtualBoard(load_rig(CYL), seed=9))
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    stop = threading.Event()

    def serve():
        conn, _ = srv.accept()
        with conn:
            while not stop.is_set():
                if link.tx:
                    conn.sendall(bytes(link.tx))
                    link.tx.clear()
                r, _, _ = select.select([conn], [], [], 0.01)
                if r:
                    data = conn.recv(65536)
                    if not data:
                        return
                    link.receive(data)

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        got = run_driver(SerialDAQDriver(f"socket://127.0.0.1:{port}"), cmds)
    finally:
        stop.set()
        th.join(5)
        srv.close()
    assert got == run_service(9, cmds)


# -- faults on the line ----------------------------------------------------------------------

@pytest.mark.parametrize("fault", [dict(flip_rate=1e-3), dict(drop_rate=1e-3), dict(garbage_rate=0.01)],
                         ids=["bit-flips", "dropped-bytes", "garbage"])
def test_lockstep_over_a_damaged_line_keeps_every_bit(fault):
    """One byte in a thousand damaged both ways: frames are repeated, never applied twice, and
    the run gives the bits of a clean line; the damage is counted."""
    cmds = commands(1500)
    with pty_board(seed=5, tx_damage=LineFaults(**fault, seed=1), rx_damage=LineFaults(**fault, seed=2)) as pty:
        drv = SerialDAQDriver(pty.path, error_budget=100_000, timeout_s=2.0)
        got = run_driver(drv, cmds)
        st = drv.stats()
        drv.close()
        link = pty.link
    assert got == run_service(5, cmds)
    assert st["crc_errors"] > 0 and st["board_rx_errors"] > 0 and st["retries"] > 0
    assert st["resyncs"] > 0
    assert st["errors_charged"] == st["crc_errors"] + st["dropped"] + st["board_rx_errors"]
    assert link.rx_bad > 0 and link.writes == 1500  # every step applied exactly once


def test_an_exhausted_error_budget_stops_cleanly_with_the_counts():
    with pty_board(tx_damage=LineFaults(flip_rate=1e-2, seed=3)) as pty:
        drv = SerialDAQDriver(pty.path, error_budget=20, timeout_s=1.0)
        t0 = time.monotonic()
        with pytest.raises(LinkError) as e:
            run_driver(drv, commands(5000))
        elapsed = time.monotonic() - t0
        msg = str(e.value)
        st = drv.stats()  # as they were when it gave up (safe() below counts on, never raises)
        drv.safe()
        drv.close()
        assert pty.link.board.outputs()[OUT] == 5.0
    assert elapsed < 5.0
    # one event may charge several errors (a gap of frames), so the count is at least 21
    used = int(re.search(r"gave up: (\d+) link errors exceed the error budget of 20 ", msg).group(1))
    assert used > 20 and used == st["errors_charged"]
    assert msg.startswith(pty.path) and "last received: INPUT tick" in msg
    assert st["crc_errors"] > 0


def _inject(link, data: bytes) -> None:
    """Append to the board's outgoing bytes from this thread. The pty's thread may be inside
    ``os.write`` on them (the buffer is exported and cannot grow then): try again after it."""
    while True:
        try:
            link.tx += data
            return
        except BufferError:
            time.sleep(0)


def test_a_burst_of_garbage_each_way_mid_run():
    cmds = commands(400)
    rnd = random.Random(7)
    burst = bytes(rnd.randrange(1, 256) for _ in range(3000)) + bytes(rnd.randrange(256) for _ in range(500))
    with pty_board(seed=6) as pty:
        drv = SerialDAQDriver(pty.path, error_budget=1000)
        drv.open()
        got = [bits(drv.read())]
        for k, c in enumerate(cmds):
            if k == 150:
                _inject(pty.link, burst)  # towards the host
            if k == 250:
                drv._port.write(burst)  # towards the board
            drv.write(c)
            got.append(bits(drv.read()))
        st = drv.stats()
        drv.close()
        link = pty.link
    assert got == run_service(6, cmds)
    assert st["crc_errors"] >= 1 and st["garbage_bytes"] >= 3000 and st["resyncs"] >= 1
    assert link.rx_bad >= 1 and link.reader.garbage_bytes >= 3000


def test_the_board_disappearing_is_a_link_error_naming_what_came_last():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, timeout_s=1.0)
        drv.open()
        for c in commands(20):
            drv.write(c)
        pty.request_stop()
        time.sleep(0.05)
        pty.close()
        t0 = time.monotonic()
        with pytest.raises(LinkError) as e:
            for c in commands(20):
                drv.write(c)
        assert time.monotonic() - t0 < 1.5
        msg = str(e.value)
        assert msg.startswith(pty.path)
        assert "last received: INPUT tick 20" in msg
        drv.safe()  # the link is gone: must not raise
        drv.close()


def test_a_silent_board_times_out_instead_of_hanging():
    """The board stops answering (but the pty stays open): every wait has a deadline."""
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, timeout_s=0.3, error_budget=1000)
        drv.open()
        drv.write({OUT: 6.0})
        pty.link.receive = lambda data: None  # the board's receiver dies
        t0 = time.monotonic()
        with pytest.raises(LinkError, match=r"no INPUT for tick 2 within 0.3 s"):
            drv.write({OUT: 6.0})
        assert time.monotonic() - t0 < 0.8
        # repeated after 20, 40, 80 ms... of silence: not charged, and the link ends at timeout_s
        assert drv.stats()["timeouts"] >= 3 and drv.stats()["retries"] >= 3
        assert drv.stats()["errors_charged"] == 0
        t0 = time.monotonic()
        drv.safe()  # a board that stopped answering is not waited for again
        drv.close()
        assert time.monotonic() - t0 < 0.1


# -- real time -------------------------------------------------------------------------------

def test_realtime_host_silence_trips_the_watchdog_and_outputs_go_safe():
    with pty_board() as pty:
        board = pty.link.board
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0)
        drv.open()
        for _ in range(20):
            drv.next_sample(1.0)
            drv.write({OUT: 8.0})
        assert board.outputs()[OUT] == pytest.approx(8.0, abs=2e-4) and board.watchdog_trips == 0
        time.sleep(0.25)  # the host falls silent for 2.5 watchdog periods
        assert board.watchdog_tripped and board.watchdog_trips == 1
        assert board.outputs()[OUT] == 5.0
        st = drv.status()
        assert st["watchdog_tripped"] and st["watchdog_trips"] == 1 and st["outputs_v"] == [5.0]
        drv.next_sample(1.0)
        drv.write({OUT: 7.0})  # the host is back: the watchdog clears
        time.sleep(0.01)
        assert not board.watchdog_tripped and board.outputs()[OUT] == pytest.approx(7.0, abs=2e-4)
        drv.close()
        assert board.outputs()[OUT] == 5.0  # BYE: outputs safe


def test_realtime_reading_without_writing_keeps_the_watchdog_fed():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0)
        drv.open()
        t_end = time.monotonic() + 0.3
        n = 0
        while time.monotonic() < t_end:
            drv.next_sample(1.0)  # heartbeats go out when nothing else does
            n += 1
        assert pty.link.board.watchdog_trips == 0
        assert n > 10  # board-paced reads; how many depends on the machine, not on the driver
        drv.close()


def test_realtime_stream_is_paced_by_the_board_and_outputs_apply():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0)
        drv.open()
        first = drv.read()
        assert first.tick == 0 and drv.board_paced  # the handshake's sample; the board is not sampling yet
        t0 = time.monotonic()
        drv.start()
        ticks = []
        for _ in range(300):
            s = drv.next_sample(1.0)
            ticks.append(s.tick)
            drv.write({OUT: 6.5})
            # the stream's first sample (the board's number 1, taken at START) is the run's tick 0
            assert s.board_time_s == (s.tick + 1) * (1.0 / 1000.0)
            assert s.sampled_ns is not None and s.sampled_ns <= time.monotonic_ns()
        elapsed = time.monotonic() - t0
        board = drv.status()
        st = drv.stats()
        drv.close()
    assert ticks[0] == 0 and all(b > a for a, b in zip(ticks, ticks[1:]))
    # the board's clock paces: 300 new samples cannot come much faster than 300 sample periods
    # (a few ms of slack for the latency of the first read)
    assert elapsed >= (ticks[-1] - ticks[0] - 5) * 1e-3
    assert st["skipped"] == ticks[-1] + 1 - 300  # every tick of the stream not returned
    assert st["crc_errors"] == st["dropped"] == 0
    assert board["writes"] == 300 and board["outputs_v"] == [pytest.approx(6.5, abs=2e-4)]


def test_the_collector_is_held_off_while_the_board_streams_and_given_back_after():
    """A full collection of an emulator's heap takes tens of ms (numba's objects): while the
    stream runs the board's process must not run one, or its clock misses dozens of samples."""
    assert gc.isenabled()
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0)
        drv.open()
        assert gc.isenabled()  # a session alone changes nothing
        drv.start()
        for _ in range(20):
            drv.next_sample(1.0)
        streaming = gc.isenabled(), gc.get_freeze_count()
        drv.close()  # STOP and BYE: the stream ends
        deadline = time.monotonic() + 2
        while not gc.isenabled() and time.monotonic() < deadline:
            time.sleep(0.01)
        after = gc.isenabled(), gc.get_freeze_count()
    assert streaming[0] is False and streaming[1] > 0
    assert after == (True, 0)


def test_realtime_hands_out_every_sample_in_order_and_catches_up_after_a_hiccup():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0, max_backlog=200)
        drv.open()
        a = drv.next_sample(1.0).tick
        time.sleep(0.04)  # a 40 ms hiccup: about 40 samples queue up
        board_tick = pty.link.board.tick
        ticks = [drv.next_sample(1.0).tick for _ in range(30)]
        assert board_tick >= a + 30  # every sample returned was already waiting: the loop catches up
        assert ticks == list(range(a + 1, a + 31)) and drv.stats()["skipped"] == 0
        drv.close()


def test_realtime_newest_skips_to_the_latest_queued_sample():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0, max_backlog=200)
        drv.open()
        a = drv.next_sample(1.0).tick
        time.sleep(0.03)
        b = drv.next_sample(1.0, newest=True).tick
        assert b - a > 15 and drv.stats()["skipped"] == b - a - 1
        c = drv.next_sample(1.0).tick
        assert c == b + 1  # nothing older left in the queue
        drv.close()


def test_realtime_beyond_the_backlog_the_oldest_samples_are_let_go():
    with pty_board() as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0, max_backlog=10)
        drv.open()
        a = drv.next_sample(1.0).tick
        time.sleep(0.06)
        b = drv.next_sample(1.0).tick
        later = [drv.next_sample(1.0).tick for _ in range(9)]
        # about 60 samples were taken during the sleep, at most 10 queued: more than 30 were let
        # go (at once, or in pieces if the board or the pty handed the backlog over late on a
        # loaded machine); the loop saw the rest in order, and every sample it did not see is counted
        ticks = [a, b, *later]
        assert ticks[-1] - a > 40
        assert all(t1 > t0 for t0, t1 in zip(ticks, ticks[1:]))
        assert drv.stats()["skipped"] == sum(t1 - t0 - 1 for t0, t1 in zip(ticks, ticks[1:]))
        drv.close()


def test_realtime_over_a_damaged_line_counts_and_carries_on():
    fault = dict(flip_rate=2e-3)
    with pty_board(tx_damage=LineFaults(**fault, seed=4), rx_damage=LineFaults(**fault, seed=5)) as pty:
        drv = SerialDAQDriver(pty.path, mode="realtime", timeout_s=1.0, error_budget=10_000)
        drv.open()
        for _ in range(400):
            drv.next_sample(1.0)
            drv.write({OUT: 6.0})
        st = drv.stats()
        drv.close()
        board_bad = pty.link.rx_bad
    assert st["crc_errors"] > 0 and st["skipped"] > 0  # damaged samples are not repeated in real time
    # the board flags the frames it could not read in its next INPUT (one flag for several; some flags lost)
    assert 0 < st["board_rx_errors"] <= board_bad


# -- a nonconforming peer --------------------------------------------------------------------

def test_a_hello_ack_of_another_version_is_refused():
    """A peer that answers HELLO with a v3 HELLO_ACK whatever the host asked."""
    srv = socket.create_server(("127.0.0.1", 0))
    port = srv.getsockname()[1]

    def serve():
        conn, _ = srv.accept()
        with conn:
            reader = FrameReader()
            while True:
                data = conn.recv(4096)
                if not data:
                    return
                for f in reader.feed(data):
                    if getattr(f, "type", None) == FrameType.HELLO:
                        conn.sendall(encode_frame(FrameType.HELLO_ACK, 0, struct.pack("<H", 3) + b"\x07" * 40))

    th = threading.Thread(target=serve, daemon=True)
    th.start()
    try:
        with pytest.raises(ProtocolError, match="speaks wire protocol version 3; this driver speaks version 1"):
            SerialDAQDriver(f"socket://127.0.0.1:{port}", timeout_s=1.0).open()
    finally:
        srv.close()
