"""Foxglove live: a plain WebSocket client speaking the Foxglove protocol connects to a real run.

The run is a PID experiment on a rigsim process (lockstep over its socket, ended by a remote
stop). The client subscribes to ``/signals``, decodes the CDR messages with the log's schema and
finds the logged values bit for bit; it reads and sets a gain through the parameter messages
Foxglove's Parameters panel sends, and sees the change arrive on ``/events`` as the log has it.
"""

from __future__ import annotations

import json
import struct
import time

import numpy as np
import pytest
from websockets.sync.client import connect

from hil.errors import ConfigError
from hil.log import read_log
from hil.log.layout import RowLayout
from hil.network.endpoints import parse_websocket
from hil.runtime.assembly import load_experiment
from tests.conftest import ROOT
from tests.test_control_fakes import free_port, run_operated

PID_CFG = ROOT / "configs" / "cylinder-pid-sine.yaml"


def _connect(url: str, deadline_s: float = 60.0):
    end = time.monotonic() + deadline_s
    while True:
        try:
            return connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], open_timeout=2)
        except (OSError, TimeoutError):
            if time.monotonic() > end:
                raise
            time.sleep(0.1)


def _recv_json(ws, op: str, timeout: float = 10.0, request_id: str | None = None, on_binary=None) -> dict:
    """The next JSON message ``op`` (with ``request_id``); binary messages meanwhile go to
    ``on_binary`` (or are dropped)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = ws.recv(timeout=max(0.01, end - time.monotonic()))
        if isinstance(msg, str):
            body = json.loads(msg)
            if body.get("op") == op and (request_id is None or body.get("id") == request_id):
                return body
        elif on_binary is not None:
            on_binary(msg)
    raise AssertionError(f"no {op!r} message within {timeout} s")


def test_a_foxglove_client_receives_the_logged_signals_and_sets_a_gain(tmp_path):
    port, control = free_port(), f"tcp://127.0.0.1:{free_port()}"
    cfg = load_experiment(PID_CFG, overrides={"loop.duration_s": 60.0, "monitor.foxglove": str(port),
                                              "monitor.control": control, "monitor.rate_hz": 100})
    got: dict = {"messages": []}

    def client():
        with _connect(f"ws://127.0.0.1:{port}") as ws:
            got["info"] = _recv_json(ws, "serverInfo")
            channels = {c["topic"]: c for c in _recv_json(ws, "advertise")["channels"]}
            got["channels"] = channels
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 7, "channelId": channels["/signals"]["id"]}, {"id": 8, "channelId": channels["/events"]["id"]}]}))
            got["events"] = []

            def take(msg):
                if isinstance(msg, bytes) and msg[0] == 0x01:
                    sub_id, stamp = struct.unpack_from("<IQ", msg, 1)
                    if sub_id == 7 and len(got["messages"]) < 30:  # the first 30 of /signals
                        got["messages"].append(msg)
                    elif sub_id == 8:
                        got["events"].append((stamp, json.loads(msg[13:])))

            while len(got["messages"]) < 30:
                take(ws.recv(timeout=10))
            ws.send(json.dumps({"op": "getParameters", "parameterNames": [], "id": "get"}))
            got["params"] = _recv_json(ws, "parameterValues", request_id="get", on_binary=take)
            ws.send(json.dumps({"op": "setParameters", "id": "bad", "parameters": [
                {"name": "controller.gains.kp", "value": -1.0, "type": "float64"}]}))
            got["refusal"] = _recv_json(ws, "status", on_binary=take)
            ws.send(json.dumps({"op": "setParameters", "id": "set", "parameters": [
                {"name": "controller.gains.kp", "value": 70.0, "type": "float64"}]}))
            got["set"] = _recv_json(ws, "parameterValues", request_id="set", on_binary=take)
            end = time.monotonic() + 10  # the change, as the log has it, on /events
            while not any(e["name"] == "set" for _, e in got["events"]) and time.monotonic() < end:
                take(ws.recv(timeout=10))

    result = run_operated(cfg, tmp_path / "run", client, control)
    assert result.exit_code == 0 and result.summary["exit_reason"] == "stopped remotely"
    log = read_log(tmp_path / "run")
    layout = RowLayout.build(list(log.columns), "Signals")
    sig = got["channels"]["/signals"]
    # the log's schema, name and encodings
    assert (sig["encoding"], sig["schemaName"], sig["schemaEncoding"]) == ("cdr", "pneuhil/msg/Signals", "ros2msg")
    assert sig["schema"] == layout.schema_text
    assert got["channels"]["/timing"]["schemaName"] == "pneuhil/msg/Timing"
    # every message decodes to the logged row of its tick, bit for bit
    fmt = struct.Struct(f"<4sq{len(layout.payload_columns)}d")
    ticks = []
    for msg in got["messages"]:
        sub_id, stamp = struct.unpack_from("<IQ", msg, 1)
        header, tick, *values = fmt.unpack(msg[13:])
        assert sub_id == 7 and header == b"\x00\x01\x00\x00" and stamp > 1.6e18  # wall-clock ns
        row = {c: v for c, v in zip(layout.payload_columns, values)}
        for c in ("t", "x", "p1", "u_sat", "out/valve1/command_v", "ctrl/p"):
            assert np.array_equal(row[c], log.columns[c][tick], equal_nan=True), (c, tick)
        ticks.append(tick)
    assert all(b - a == 10 for a, b in zip(ticks, ticks[1:]))  # 100 Hz of a 1 kHz loop, none lost
    # the parameter panel: the live values, a refusal with its reason, a change applied and logged
    params = {p["name"]: p["value"] for p in got["params"]["parameters"]}
    assert params["controller.gains.kp"] == 75.0 and params["reference.frequency_hz"] == 0.1
    assert got["refusal"]["level"] == 2 and "controller.gains.kp" in got["refusal"]["message"]
    assert {p["name"]: p["value"] for p in got["set"]["parameters"]}["controller.gains.kp"] == 70.0
    (event,) = [e for e in log.events if e.kind == "set"]
    assert event.fields == {"key": "controller.gains.kp", "old": 75.0, "new": 70.0} and "Foxglove" in event.text
    fox = result.summary["foxglove"]
    assert fox["parameter_sets"] == 1 and fox["parameter_refusals"] == 1 and fox["sent"] >= 30
    assert result.summary["parameters"]["changes"][0]["tick"] == event.tick
    # /events: the log's foxglove.Log messages, live, stamped with their tick's wall-clock time
    ev = got["channels"]["/events"]
    assert (ev["encoding"], ev["schemaName"], ev["schemaEncoding"]) == ("json", "foxglove.Log", "jsonschema")
    ((stamp, live),) = [(t, e) for t, e in got["events"] if e["name"] == "set"]
    assert live["tick"] == event.tick and live["fields"] == event.fields and live["message"] == event.text
    assert live["level"] == 2 and stamp > 1.6e18
    assert live["timestamp"] == {"sec": stamp // 1_000_000_000, "nsec": stamp % 1_000_000_000}
    assert fox["events_sent"] >= 2  # the start (published before the client came) and the change


@pytest.mark.parametrize("text, ok", [("8765", ("127.0.0.1", 8765)), ("ws://localhost:9000", ("127.0.0.1", 9000)),
                                      ("127.0.0.1:0", ("127.0.0.1", 0)), ("0.0.0.0:8765", None),
                                      ("ws://rigpc:8765", None), ("tcp://127.0.0.1:8765", None)])
def test_foxglove_is_served_on_loopback_only(text, ok):
    if ok is not None:
        assert parse_websocket(text) == ok
    else:
        with pytest.raises(ConfigError) as err:
            parse_websocket(text)
        assert err.value.path == "monitor.foxglove"


def test_a_config_asking_for_foxglove_off_loopback_is_refused_at_load():
    with pytest.raises(ConfigError) as err:
        load_experiment(PID_CFG, overrides={"monitor.foxglove": "0.0.0.0:8765"})
    assert err.value.path == "monitor.foxglove" and "SSH tunnel" in err.value.message
