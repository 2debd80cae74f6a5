"""Live view of a run in Foxglove: a Foxglove WebSocket server (``foxglove-sdk``) as a loop hook.

Set ``monitor.foxglove`` (``hil run --foxglove PORT``) and open Foxglove → *Open connection* →
*Foxglove WebSocket* → ``ws://localhost:PORT``. The server publishes what the run log holds
(:mod:`hil.log.layout`), with the log's own schemas, so a layout made on a recorded
``log.mcap`` works live and the other way round:

- ``/signals``: the recorder's columns (SI units, :data:`hil.runtime.recorder.COLUMN_UNITS`) as
  the log's ROS 2 CDR message (``pneuhil/msg/Signals``: ``int64 tick`` and one ``float64`` per
  column, ``valve1/command_v`` as the nested field ``valve1.command_v``), every
  ``monitor.rate_hz``-th of a second;
- ``/timing``: ``period_error_us`` and ``compute_us`` of the same ticks (``pneuhil/msg/Timing``).

- ``/events``: the log's events as they are logged (start, marks, pause and resume, live
  parameter changes, faults, the stop reason), the log's JSON ``foxglove.Log`` messages, so
  Foxglove's *Log* panel lists them live.

Message times are wall-clock: the time of the first published tick plus k·T_s, so the plots
scroll with the run and carry no network jitter (the log file's times count from the start of
the run instead); an event's time (and its ``timestamp`` field) is that of its tick.

**Parameters.** Foxglove's *Parameters* panel shows the run's live parameters (:mod:`hil.remote.live_parameters`: gains, reference amplitude and
frequency, limits) and edits them like ``hil ctl set``: checked as at load, applied between two
ticks, logged. A refused edit shows as an error status in Foxglove and changes nothing.

**Security.** The Foxglove WebSocket protocol has no client authentication, so the server binds
only to loopback; a configuration that asks for another address is refused. From another
machine, tunnel it: ``ssh -N -L 8765:127.0.0.1:8765 rigpc``, then connect to
``ws://localhost:8765`` (docs/monitoring.md).

**The loop is never made to wait.** On a published tick the hook packs one message with
``struct`` and hands it to the SDK, whose sends run on its own threads with a bounded queue per
client (the oldest message is dropped for a slow client); the other ticks cost one modulo.
"""

from __future__ import annotations

import struct
import time
from typing import Any, Sequence

from hil.errors import ConfigError
from hil.network.threads import call_in_ordinary_thread
from hil.log.layout import (
    EVENT_SCHEMA,
    EVENT_SCHEMA_NAME,
    EVENTS_TOPIC,
    SIGNALS_TOPIC,
    TIMING_TOPIC,
    RowLayout,
    event_payload,
    to_json,
)
from hil.remote.live_parameters import LiveParameters, NotApplied

__all__ = ["FoxgloveServer", "TIMING_COLUMNS"]

#: the columns of ``/timing``, as in the log
TIMING_COLUMNS = ("period_error_us", "compute_us")
_CDR_LE = b"\x00\x01\x00\x00"


def _foxglove():
    try:
        import foxglove
    except ImportError:
        raise ConfigError("needs the foxglove-sdk package: pip install 'pneuhil[foxglove]'",
                          path="monitor.foxglove") from None
    return foxglove


class FoxgloveServer:
    """A loop hook (``hook(k, recorder)``) publishing every ``decimation``-th tick to Foxglove.

    ``host``/``port`` are where to listen (loopback; port 0 picks a free one, see :attr:`port`),
    ``columns`` the recorder's columns, ``dt`` the loop period (s), ``clock`` the run's clock
    (its last period error and compute time go to ``/timing``), ``live`` the run's
    :class:`LiveParameters` (None: no parameter panel). :meth:`close` after the run.
    """

    summary_section = "foxglove"

    def __init__(self, host: str, port: int, *, columns: Sequence[str], dt: float, decimation: int = 10,
                 clock=None, live: LiveParameters | None = None, name: str = "pneuhil",
                 ack_timeout_s: float = 1.0) -> None:
        fg = _foxglove()
        from foxglove.websocket import Capability

        self.decimation = max(1, int(decimation))
        self.dt = float(dt)
        self.clock = clock
        self.live = live
        self.ack_timeout_s = ack_timeout_s
        self._dt_ns = round(self.dt * 1e9)
        self._t0_ns: int | None = None
        self._context = fg.Context()
        self._signals, self._sig_index = self._channel(fg, RowLayout.build(list(columns), "Signals"), SIGNALS_TOPIC)
        self._timing, _ = self._channel(fg, RowLayout.build(list(TIMING_COLUMNS), "Timing"), TIMING_TOPIC)
        self._events = fg.Channel(EVENTS_TOPIC, message_encoding="json", context=self._context,
                                  schema=fg.Schema(name=EVENT_SCHEMA_NAME, encoding="jsonschema",
                                                   data=to_json(EVENT_SCHEMA).encode()))
        self.events_sent = 0
        self._sig_format = struct.Struct(f"<4sq{len(columns)}d")
        self._tim_format = struct.Struct("<4sq2d")
        self.sent = 0
        self.errors = 0
        self.last_error: str | None = None
        self.parameter_sets = 0
        self.parameter_refusals = 0
        capabilities = [Capability.Parameters] if live is not None else []
        try:
            # the server's threads inherit the policy and CPUs of the thread that starts them, and
            # a run builds its hooks in the loop's thread, already SCHED_FIFO and pinned: started
            # from an ordinary thread they cannot compete with the loop (hil.network.threads)
            self._server = call_in_ordinary_thread(lambda: fg.start_server(
                name=name, host=host, port=port, capabilities=capabilities,
                server_listener=_listener(self), context=self._context))
        except Exception as exc:  # a busy port, an address this machine does not have
            raise ConfigError(f"cannot serve Foxglove on {host}:{port}: {exc}", path="monitor.foxglove") from None
        self.host = host
        self.port = self._server.port
        self.url = f"ws://{host}:{self.port}"

    def _channel(self, fg, layout: RowLayout, topic: str):
        schema = fg.Schema(name=layout.schema_name, encoding="ros2msg", data=layout.schema_text.encode())
        channel = fg.Channel(topic, schema=schema, message_encoding="cdr", context=self._context,
                             metadata=layout.channel_metadata())
        return channel, tuple(int(i) for i in layout.perm)

    # -- the hook (loop thread) ------------------------------------------------------------
    def __call__(self, k: int, recorder) -> None:
        if k % self.decimation:
            return
        stamp = self._stamp(k)
        row = recorder.row
        try:
            self._signals.log(self._sig_format.pack(_CDR_LE, k, *[row[i] for i in self._sig_index]), log_time=stamp)
            clock = self.clock
            if clock is not None:
                pe, cu = clock.last_period_error_us, clock.last_compute_us
                self._timing.log(self._tim_format.pack(_CDR_LE, k, _num(pe), _num(cu)), log_time=stamp)
            self.sent += 1
        except Exception as exc:  # never let a viewer end the run
            self.errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"

    def _stamp(self, k: int) -> int:
        """Wall-clock ns of tick ``k``: the first stamped tick's time plus k·T_s."""
        if self._t0_ns is None:
            self._t0_ns = time.time_ns() - k * self._dt_ns
        return self._t0_ns + k * self._dt_ns

    def event(self, tick: int, kind: str, text: str, level: str, fields) -> None:
        """Publish one logged event on ``/events`` (a :meth:`hil.log.RunLog.add_event_listener`;
        any thread that logs one)."""
        stamp = self._stamp(max(tick, 0))
        try:
            self._events.log(event_payload(tick, kind, text, level, fields, stamp), log_time=stamp)
            self.events_sent += 1
        except Exception as exc:  # never let a viewer end the run
            self.errors += 1
            self.last_error = f"{type(exc).__name__}: {exc}"

    def close(self) -> None:
        """Stop the server (connected clients see it close)."""
        server, self._server = getattr(self, "_server", None), None
        if server is not None:
            server.stop()

    def stats(self) -> dict:
        return {"endpoint": self.url, "decimation": self.decimation, "rate_hz": 1.0 / (self.dt * self.decimation),
                "sent": self.sent, "events_sent": self.events_sent, "errors": self.errors,
                "last_error": self.last_error,
                "parameter_sets": self.parameter_sets, "parameter_refusals": self.parameter_refusals}

    # -- parameters (the SDK's threads) ----------------------------------------------------
    def parameters(self, names: Sequence[str] = ()) -> list:
        """The live parameters as Foxglove parameters (all, or those in ``names``)."""
        from foxglove import Parameter, ParameterType

        values = self.live.values() if self.live is not None else {}
        out = []
        for key, value in values.items():
            if names and key not in names:
                continue
            if isinstance(value, float):
                out.append(Parameter(key, value=value, type=ParameterType.Float64))
            elif isinstance(value, list):
                out.append(Parameter(key, value=[float(v) for v in value], type=ParameterType.Float64Array))
            else:
                out.append(Parameter(key, value=value))
        return out

    def set_parameters(self, changes: dict[str, Any], who: str) -> None:
        """Apply ``changes`` as ``hil ctl set`` does; report a refusal as a Foxglove status."""
        from foxglove.websocket import StatusLevel

        try:
            self.live.submit(changes, who, self.ack_timeout_s)
            self.parameter_sets += 1
        except (ConfigError, NotApplied) as exc:
            self.parameter_refusals += 1
            server = self._server
            if server is not None:
                server.publish_status(f"not changed: {exc}", StatusLevel.Error)


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def _listener(owner: FoxgloveServer):
    """The SDK's server listener: parameter requests go to the run's live parameters."""
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_get_parameters(self, client, param_names, request_id=None):
            return owner.parameters(param_names)

        def on_set_parameters(self, client, parameters, request_id=None):
            if owner.live is not None and parameters:
                changes = {p.name: p.get_value() for p in parameters}
                owner.set_parameters(changes, f" (from Foxglove client {getattr(client, 'id', '?')})")
            return owner.parameters()

    return Listener()
