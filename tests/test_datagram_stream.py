"""The real-time emulator's datagram stream, on a real ``rigsim serve`` process: a client on the
same host takes the samples and sends its writes over a Unix datagram socket (the hello reply
offers it, an attach with the hello's token opens it); anything else on that socket is dropped
without an answer and the ZeroMQ side keeps serving."""

from __future__ import annotations

import math
import socket
import time

import pytest
import zmq
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.emulator import EmulatorDriver, spawn_rigsim
from hil.wire.rigsim_protocol import PROTOCOL_VERSION, pack, request, sample_push, stamp_sent, unpack
from tests.conftest import RIGS

CYL = RIGS / "cylinder.yaml"
OUT = "valve1/command_v"


@pytest.fixture
def rigsim_rt():
    proc = spawn_rigsim(CYL, "realtime", seed=3)
    yield proc
    proc.stop()


def dealer(endpoint: str):
    ctx = zmq.Context()
    sock = ctx.socket(zmq.DEALER)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(endpoint)
    return ctx, sock


def call(sock, op: str, **fields) -> dict:
    sock.send_multipart([b"", pack(request(op, **fields))])
    assert sock.poll(5000), f"no reply to {op}"
    while True:
        reply = unpack(sock.recv_multipart()[-1])
        if reply.get("op") != "sample":
            return reply


def datagram_client(address: str) -> socket.socket:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(b"")
    sock.connect(b"\0" + address[1:].encode())
    sock.settimeout(2.0)
    return sock


def test_the_driver_streams_over_the_datagram_socket_and_controls_the_plant(rigsim_rt):
    driver = EmulatorDriver(CYL, endpoint=rigsim_rt.ready(), mode="realtime", seed=3)
    driver.open()
    try:
        driver.start()
        x0 = driver.next_sample(2.0)
        ticks = [x0.tick]
        sends = [(x0.sampled_ns, x0.sent_ns, time.monotonic_ns())]
        for _ in range(400):  # 0.4 s with the valve open towards extension (+2 V on the 5 V neutral)
            driver.write({OUT: 7.0})
            s = driver.next_sample(2.0)
            ticks.append(s.tick)
            sends.append((s.sampled_ns, s.sent_ns, time.monotonic_ns()))
        moved = driver.read().truth["x"] - x0.truth["x"]
        driver.safe()
        stats = driver.stats()
    finally:
        driver.close()
    assert stats["stream"] == "datagram" and "stream_note" not in stats
    assert ticks == list(range(ticks[0], ticks[0] + 401))  # every sample, in order
    assert stats["dropped"] == 0 and stats["errors"] == 0
    assert moved > 0.005  # the writes reached the valve: the piston extended by more than 5 mm
    # each sample says when the board sent it, before it was taken here, so a tick's lateness
    # splits into the board's and the rest; same host, the board sends a sample once it is
    # integrated, before its instant, and the driver holds it until then: never handed over early
    assert all(type(sent) is int and sent <= got and sampled <= got for sampled, sent, got in sends)
    assert sum(sent < sampled for sampled, sent, _ in sends) > len(sends) // 2


def test_an_early_sample_is_held_until_its_instant_and_not_counted_as_pending(rigsim_rt):
    """``pending`` (the skip policy's question: is a sample due already?) reads the next sample
    ahead but says yes only once its instant has come; ``next_sample`` then hands it over."""
    driver = EmulatorDriver(CYL, endpoint=rigsim_rt.ready(), mode="realtime", seed=3)
    driver.open()
    try:
        driver.start()
        future_seen = 0
        for _ in range(200):
            s = driver.next_sample(2.0)
            assert time.monotonic_ns() >= s.sampled_ns
            driver.write({OUT: 5.5})
            give_up = time.monotonic() + 2.0
            while True:
                assert time.monotonic() < give_up, "no sample became due within 2 s"
                due = driver.pending()
                held = driver._held
                if held is not None and held[0]["sample"]["mono_ns"] > time.monotonic_ns():
                    assert not due  # its instant was still ahead when pending() answered
                    future_seen += 1
                if due:
                    break
        assert future_seen > 0  # samples did come ahead of their instants
        assert driver.next_sample(0.0).tick == s.tick + 1  # the one pending() read ahead
    finally:
        driver.close()


def test_early_samples_need_the_datagram_stream(rigsim_rt):
    ctx, sock = dealer(rigsim_rt.ready())
    try:
        call(sock, "hello", client="test")
        refused = call(sock, "start", stream=True, early=True)
        assert not refused["ok"] and refused["error"]["code"] == "bad_args" and "datagram" in refused["error"]["message"]
        assert not call(sock, "start", stream=True, early="yes")["ok"]
    finally:
        sock.close()
        ctx.term()


def test_strangers_on_the_datagram_socket_get_nothing_and_change_nothing(rigsim_rt):
    ctx, sock = dealer(rigsim_rt.ready())
    try:
        hello = call(sock, "hello", client="test")
        offer = hello["datagram"]
        assert offer["address"].startswith("@") and len(offer["token"]) == 32
        stranger = datagram_client(offer["address"])
        stranger.settimeout(0.3)
        for junk in (b"", b"\xc1\xff garbage", pack({"v": PROTOCOL_VERSION, "op": "attach", "token": "0" * 32}),
                     pack(request("write", outputs={OUT: 9.0}, ack=True)), pack(request("reset"))):
            stranger.send(junk)
            with pytest.raises(TimeoutError):
                stranger.recv(65536)  # no answer: not attached (a wrong token, or none)
        status = call(sock, "status")
        assert status["ok"] and status["outputs"][OUT] == pytest.approx(5.0)  # the write never acted
        refused = call(sock, "start", stream=True, datagram="f" * 32)
        assert not refused["ok"] and refused["error"]["code"] == "bad_args"
        # the token of the latest hello attaches; a second hello takes it back
        friend = datagram_client(offer["address"])
        friend.send(pack({"v": PROTOCOL_VERSION, "op": "attach", "token": offer["token"]}))
        assert unpack(friend.recv(65536))["op"] == "attached"
        call(sock, "hello", client="test")
        assert not call(sock, "start", stream=True, datagram=offer["token"])["ok"]
    finally:
        sock.close(0)
        ctx.term()


def test_a_non_finite_write_by_datagram_puts_the_channel_safe_and_is_answered(rigsim_rt):
    ctx, sock = dealer(rigsim_rt.ready())
    try:
        offer = call(sock, "hello", client="test")["datagram"]
        call(sock, "configure", seed=3)
        dg = datagram_client(offer["address"])
        dg.send(pack({"v": PROTOCOL_VERSION, "op": "attach", "token": offer["token"]}))
        assert unpack(dg.recv(65536))["op"] == "attached"
        assert call(sock, "start", stream=True, datagram=offer["token"])["ok"]
        first = unpack(dg.recv(65536))
        assert first["op"] == "sample" and first["sample"]["tick"] == 0  # samples come by datagram
        dg.send(pack(request("write", tick=0, outputs={OUT: 8.0}, ack=False)))
        dg.send(pack(request("write", tick=0, outputs={OUT: math.nan}, ack=False)))
        while True:  # samples, then the refusal of the NaN
            reply = unpack(dg.recv(65536))
            if reply.get("op") != "sample":
                break
        assert reply["ok"] is False and "nan is not a voltage" in reply["error"]["message"]
        assert call(sock, "status")["outputs"][OUT] == pytest.approx(5.0)  # the safe value, not 0 V
    finally:
        sock.close(0)
        ctx.term()


def test_the_first_sample_comes_two_periods_after_start_at_the_instant_the_reply_names(rigsim_rt):
    """As a hardware-timed board after its start trigger: the reply names the first sample's
    instant, the sample is taken then (not with the reply), and the driver hands the instant to
    the runtime, which readies tick 0 for it."""
    import time

    driver = EmulatorDriver(CYL, endpoint=rigsim_rt.ready(), mode="realtime", seed=3)
    driver.open()
    try:
        tick = driver.read().tick
        before = time.monotonic_ns()
        driver.start()
        first = driver.first_sample_ns
        s = driver.next_sample(2.0)
        got = time.monotonic_ns()
    finally:
        driver.close()
    assert s.tick == tick and s.sampled_ns == first  # the current sample, stamped with its instant
    assert first >= before + 2 * 1_000_000  # two periods after the request left
    assert got >= first  # not pushed before its instant


def test_an_offer_that_cannot_be_reached_leaves_the_stream_on_zeromq(rigsim_rt):
    driver = EmulatorDriver(CYL, endpoint=rigsim_rt.ready(), mode="realtime", seed=3)
    driver.open()
    try:
        assert driver._t.dgram is not None
        driver._t.dgram.close()
        driver._t.dgram = driver._t.dgram_token = None
        assert not driver._t.attach_datagram({"address": "@no-such-socket", "token": "0" * 32})
        driver.start()
        ticks = []
        for _ in range(50):
            driver.write({OUT: 5.0})
            ticks.append(driver.next_sample(2.0).tick)
        stats = driver.stats()
    finally:
        driver.close()
    assert stats["stream"] == "zeromq" and "no-such-socket" in stats["stream_note"]
    assert ticks == list(range(ticks[0], ticks[0] + 50))


@settings(max_examples=50, deadline=None)
@given(sent=st.integers(0, 2**64 - 1), tick=st.integers(0, 2**40), truth=st.booleans())
def test_the_send_stamp_is_written_in_place_and_reads_back(sent, tick, truth):
    """The pushed sample's ``sent_ns`` is its last field, a uint64 the server overwrites when it
    sends the message: the stamped message decodes to the same sample with that stamp."""
    wire = {"tick": tick, "t": tick * 1e-3, "analog": {"p1": 1.25}, "enc": {"enc": [3, 1e-4, 2e-3, 1]},
            "mono_ns": 5 + tick}
    if truth:
        wire["truth"] = {"x": 0.1}
    data = sample_push(wire)
    msg = unpack(stamp_sent(data, sent))
    assert msg["sent_ns"] == sent and msg["sample"] == wire and msg["op"] == "sample"
    assert len(stamp_sent(data, sent)) == len(data)


def test_the_server_holds_its_collector_only_while_its_sample_clock_runs(rigsim_rt):
    """A full collection in the emulator's process holds its samples for tens of ms, so the
    collector is off while the clock runs; a server lives for days, so it works between sessions."""
    ctx, sock = dealer(rigsim_rt.ready())
    try:
        assert call(sock, "status")["collector_held"] is False
        call(sock, "hello", client="test")
        assert call(sock, "start", stream=True)["ok"]
        time.sleep(0.05)
        running = call(sock, "status")
        assert running["running"] and running["collector_held"] is True
        call(sock, "bye")
        deadline = time.monotonic() + 2.0
        while call(sock, "status")["collector_held"] and time.monotonic() < deadline:
            time.sleep(0.01)
        after = call(sock, "status")
        assert not after["running"] and after["collector_held"] is False
    finally:
        sock.close()
        ctx.term()
