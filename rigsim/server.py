"""Serve the virtual I/O board over ZeroMQ (msgpack maps): ``rigsim serve``.

Two modes:
  lockstep   one ``step`` request advances the board exactly one sample period: the outputs
             given hold over the tick, the reply carries the inputs sampled at the next tick.
             Same rig, same seed, same requests: same bits.
  realtime   the board behaves like a hardware-timed DAQ board: after ``start`` its sample
             clock takes sample k at t0 + k·T and pushes it to the client that started it
             (one message per sample, no request needed); the client's ``write`` messages set
             the outputs when they arrive, without a reply. Until ``start`` the plant is held
             at its initial state. The watchdog puts the outputs in their safe state when the
             host stops writing.

The socket is a ROUTER: REQ clients get one reply per request as from a REP socket, and a
DEALER client (the emulator driver) can also receive the pushed samples on the same socket.
In real time a client on the same host may take the samples and send its writes over a Unix
datagram socket instead (offered in the ``hello`` reply, attached with the token given there):
the same messages, without ZeroMQ's two I/O-thread hops, which cost a sample 0.1-0.5 ms on the
way (docs/rigsim-protocol.md, "Datagram stream").

The protocol is specified in docs/rigsim-protocol.md. Malformed or out-of-order requests get an
error reply and never stop the server; SIGTERM or SIGINT stop it cleanly (outputs safe, exit 0).

What a request cannot do (docs/security.md): choose code to import (a ``configure`` may name
only the friction models the server was started with: built-in, the rig file's own, or one given
by ``--friction-model``), put a non-finite value on an output (that channel goes safe, the
request is refused), or reach a server bound off loopback without an authorised CURVE key
(``--keys``; the server refuses to start off loopback without one).

examples:
  rigsim serve --rig configs/rigs/cylinder.yaml --bind tcp://127.0.0.1:5555
  rigsim serve --rig configs/rigs/muscles.yaml --valves 3/2 --mode realtime --bind tcp://0.0.0.0:5555 --keys ~/sim-keys
  rigsim serve --actuator cylinder --bind tcp://127.0.0.1:0     # any free port, printed at start
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import zmq

import hil
from hil.config.experiment_config import MAX_SEED
from hil.config.rig import RIG_OVERRIDE_KEYS, Rig
from hil.errors import ConfigError
from hil.models.params import FRICTION_CODES
from hil.network import curve
from hil.wire.rigsim_protocol import (
    ERR_BAD_ARGS,
    ERR_BAD_MESSAGE,
    ERR_BAD_VERSION,
    ERR_CONFIG,
    ERR_INTERNAL,
    ERR_OUT_OF_ORDER,
    ERR_UNKNOWN_CHANNEL,
    ERR_UNKNOWN_OP,
    ERR_WRONG_MODE,
    OPS,
    PROTOCOL_VERSION,
    boot_id,
    error_reply,
    pack,
    sample_push,
    sample_to_wire,
    stamp_sent,
    unpack,
)
from rigsim.board import NonFiniteOutput, UnknownChannel, VirtualBoard
from rigsim.collector import CollectorHold

__all__ = ["BoardService", "serve", "MODES", "MAX_REQUEST_BYTES", "MAX_MESSAGE_BYTES"]

MODES = ("lockstep", "realtime")
#: requests longer than this get a ``bad_message`` reply (the longest real request is < 2 KiB)
MAX_REQUEST_BYTES = 64 * 1024
#: messages longer than this are not even received: ZeroMQ drops the sender's connection
MAX_MESSAGE_BYTES = 1 << 20
#: operations allowed before a session's ``hello`` (a monitor may ask for the status any time)
_SESSIONLESS = ("hello", "status")


class _BadArgs(Exception):
    pass


def _seed_arg(msg: Mapping, default: int | None) -> int | None:
    seed = msg.get("seed")
    if seed is None:  # not given (or null): the default
        return default
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise _BadArgs(f"'seed' must be an integer, got {seed!r}"[:200])
    if not 0 <= seed <= MAX_SEED:
        raise _BadArgs(f"'seed' must be in 0 .. 2^64 - 1, got {seed}")
    return seed


def _outputs_arg(msg: Mapping) -> dict[str, float]:
    outputs = msg.get("outputs", {})
    if not isinstance(outputs, Mapping):
        raise _BadArgs(f"'outputs' must be a map of channel name to volts, got {type(outputs).__name__}")
    clean = {}
    for name, volts in outputs.items():
        if not isinstance(name, str):
            raise _BadArgs(f"output channel names must be strings, got {name!r}")
        if isinstance(volts, bool) or not isinstance(volts, (int, float)):
            raise _BadArgs(f"output {name!r} must be a number of volts, got {volts!r}")
        clean[name] = float(volts)
    return clean


class BoardService:
    """The protocol, independent of any transport: one request map in, one reply map out.

    The ZeroMQ server below and the in-process transport of ``drivers.emulator`` both call
    :meth:`handle`, so both paths run the same code and give the same bits.
    """

    def __init__(self, rig_path: str | Path | None, rig: Rig, *, seed: int = 0, mode: str = "lockstep",
                 friction_models: tuple[str, ...] = ()):
        if mode not in MODES:
            raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        self.rig_path = rig_path
        self.base_rig = rig
        self.mode = mode
        #: friction models a ``configure`` may name: the built-in ones, the rig file's, and the
        #: user models this server was started with (never one a request brings)
        own = rig.plant.get("friction", {}).get("model") if isinstance(rig.plant.get("friction"), Mapping) else None
        self.friction_models = tuple(dict.fromkeys([*FRICTION_CODES, *([own] if own else []), *friction_models]))
        self.board = VirtualBoard(rig, seed=seed, mode=mode)
        self.truth = False
        self.requests = 0
        self.errors = 0
        self.session = 0
        self.session_open = False
        self.late_ticks = 0  # real time: samples the server took late because it fell behind
        self.late_writes = 0  # real time: writes for tick k that arrived after sample k+1 was taken
        self.period_ns = round(1e9 / self.board.rate_hz)
        self.running = mode == "lockstep"  # real time: the sample clock runs from `start` on
        self.epoch_ns = time.monotonic_ns()
        self.streaming = False  # real time: samples are pushed to the client that sent `start`
        #: streaming, until pushed: (instant in monotonic ns, message) of the sample the clock starts at
        self.first_sample: tuple[int, bytes] | None = None
        self.ahead: bytes | None = None  # streaming: the next sample, integrated early, until its instant
        self._shown = None  # while a sample is ahead: the latest one whose instant has passed
        # streaming, set by the sample clock early in each period: the write answering the latest
        # sample is noted (``written``) and integrated at DEFER_NS before the next instant,
        # while the host waits for its next sample, instead of at once, while its tick still runs
        self.defer_step = False
        self.written = False
        # real time, same host: the Unix datagram socket the router offers ("@name"), the token the
        # latest hello handed out, the address that attached with it, and the one streamed to
        self.datagram_address: str | None = None
        self.datagram_token: str | None = None
        self.datagram_peer = None
        self.stream_datagram = None
        #: real time: the serve loop's hold on the garbage collector, off while the sample clock runs
        self.collector: CollectorHold | None = None
        #: streaming by datagram, asked for at `start`: each sample is pushed once integrated,
        #: before its instant, and the client holds it until then
        self.early = False

    def hold_clock(self) -> None:
        """Real time: stop the sample clock (after a reset or configure: the plant waits for `start`)."""
        if self.mode == "realtime":
            self.running = False
            self.streaming = False
            self.first_sample = None
            self.stream_datagram = None
            self.ahead = self._shown = None
            self.early = False

    @property
    def published_tick(self) -> int:
        """The latest sample whose instant has passed (the board's tick, less one while the next
        sample is held back until its instant)."""
        return self.board.tick - (self.ahead is not None)

    def _step_ahead(self) -> None:
        """Streaming: the write answering the latest sample has come, so this period's outputs are
        known: integrate the period now and hold its sample until its instant. A hardware board's
        sample is ready at its instant; the emulator's integration then does not delay it."""
        self._shown = self.board.latest
        self.board.step()
        self.ahead = self.sample_message()

    def take_ahead(self) -> bytes:
        """The sample held back, now that its instant has come (the watchdog looks at it too)."""
        message, self.ahead, self._shown = self.ahead, None, None
        self.board.check_watchdog()
        return message

    # -- dispatch --------------------------------------------------------------------------
    def handle_bytes(self, frames: list[bytes]) -> bytes | None:
        """One request's frames (after the ROUTER envelope) → the packed reply, or None when the
        request asks for none (a real-time ``write`` with ``ack: false``)."""
        if len(frames) != 1:
            return pack(self._error(ERR_BAD_MESSAGE, f"expected one frame, got {len(frames)}"))
        if len(frames[0]) > MAX_REQUEST_BYTES:
            return pack(self._error(ERR_BAD_MESSAGE, f"a request is at most {MAX_REQUEST_BYTES} bytes, "
                                                     f"got {len(frames[0])}"))
        try:
            msg = unpack(frames[0])
        except ValueError as exc:
            return pack(self._error(ERR_BAD_MESSAGE, str(exc)))
        reply = self.handle(msg)
        if reply is None:
            return None
        try:
            return pack(reply)
        except Exception as exc:  # a reply msgpack cannot carry is the server's bug: say so, keep serving
            return pack(self._error(ERR_INTERNAL, f"reply not encodable: {type(exc).__name__}: {exc}"))

    def sample_message(self) -> bytes:
        """The pushed message carrying the latest sample (real time), stamped with the server's
        monotonic instant of its sample time (``mono_ns``); :meth:`_Router.push_sample` stamps
        when it is sent (``sent_ns``)."""
        wire = sample_to_wire(self.board.latest, truth=self.truth)
        wire["mono_ns"] = self.epoch_ns + self.board.tick * self.period_ns
        return sample_push(wire)

    def handle(self, msg: Mapping[str, Any]) -> dict | None:
        self.requests += 1
        v = msg.get("v")
        if type(v) is not int or v != PROTOCOL_VERSION:  # 1.0 and True are not the integer 1
            return self._error(
                ERR_BAD_VERSION,
                f"protocol version {v!r} not supported; this server speaks {PROTOCOL_VERSION}"[:300],
                server_version=PROTOCOL_VERSION,
            )
        op = msg.get("op")
        if not isinstance(op, str) or op not in OPS:
            return self._error(ERR_UNKNOWN_OP, f"unknown op {op!r}"[:100] + f"; known: {', '.join(OPS)}")
        if op not in _SESSIONLESS and not self.session_open:
            return self._error(ERR_OUT_OF_ORDER, f"'{op}' before 'hello': a session starts with hello")
        try:
            reply = getattr(self, f"_op_{op}")(msg)
            if reply is None:
                return None
        except _BadArgs as exc:
            return self._error(ERR_BAD_ARGS, str(exc))
        except UnknownChannel as exc:
            names = ", ".join(self.board.outputs())
            return self._error(ERR_UNKNOWN_CHANNEL, f"no output channel {str(exc.args[0])[:100]!r}; outputs: {names}")
        except NonFiniteOutput as exc:
            return self._error(ERR_BAD_ARGS, str(exc))
        except ConfigError as exc:
            return self._error(ERR_CONFIG, str(exc))
        except Exception as exc:  # keep serving whatever a request did
            return self._error(ERR_INTERNAL, f"{type(exc).__name__}: {exc}"[:500])
        reply.setdefault("v", PROTOCOL_VERSION)
        reply.setdefault("ok", True)
        reply.setdefault("op", op)
        return reply

    def _error(self, code: str, message: str, **extra) -> dict:
        self.errors += 1
        return error_reply(code, message, **extra)

    def _sample(self) -> dict:
        return sample_to_wire(self._shown if self.ahead is not None else self.board.latest, truth=self.truth)

    # -- operations ------------------------------------------------------------------------
    def _op_hello(self, msg: Mapping) -> dict:
        truth = msg.get("truth", False)
        if not isinstance(truth, bool):
            raise _BadArgs(f"'truth' must be true or false, got {truth!r}")
        self.truth = truth
        self.session += 1
        self.session_open = True
        reply = {
            "inventory": self.board.inventory().to_dict(),
            "tick": self.board.tick,
            "session": self.session,
            "server": f"rigsim {hil.__version__}",
            # whoever shares this boot shares this monotonic clock: sample stamps are comparable
            "boot_id": boot_id(),
        }
        if self.datagram_address is not None:  # one client at a time: the latest hello's token
            self.datagram_token = os.urandom(16).hex()
            self.datagram_peer = None
            reply["datagram"] = {"address": self.datagram_address, "token": self.datagram_token}
        return reply

    def _op_configure(self, msg: Mapping) -> dict:
        overrides = msg.get("rig", {})
        if not isinstance(overrides, Mapping):
            raise _BadArgs("'rig' must be a map of rig-file overrides")
        bad = sorted(set(overrides) - set(RIG_OVERRIDE_KEYS), key=str)
        if bad:
            raise _BadArgs(f"cannot override rig key(s) {bad}"[:200] + f"; allowed: {', '.join(RIG_OVERRIDE_KEYS)}")
        seed = _seed_arg(msg, self.board.seed)
        self._check_friction(overrides)
        # the one merge rule (Rig.with_overrides), as the runtime applies it to the same overrides
        rig = self.base_rig.with_overrides(overrides, source=f"configure request (rig {self.base_rig.name})") \
            if overrides else self.base_rig
        self.board.safe()
        self.board = VirtualBoard(rig, seed=seed, mode=self.mode)
        self.hold_clock()
        return {"inventory": self.board.inventory().to_dict(), "sample": self._sample()}

    def _check_friction(self, overrides: Mapping) -> None:
        """A request never chooses code: its friction model must be one this server already has."""
        plant = overrides.get("plant")
        friction = plant.get("friction") if isinstance(plant, Mapping) else None
        model = friction.get("model") if isinstance(friction, Mapping) else None
        if model is None:
            return
        if not isinstance(model, str) or model.strip() not in self.friction_models:
            raise ConfigError(f"friction model {str(model)[:100]!r} is not one this server was started with; "
                              f"allowed: {', '.join(self.friction_models)} (a user model is given to the server, "
                              f"by its rig file or 'rigsim serve --friction-model MODULE:FUNCTION', never by a "
                              f"request)", path="rig.plant.friction.model")

    def _op_reset(self, msg: Mapping) -> dict:
        seed = _seed_arg(msg, None)
        self.board.reset(seed)
        self.hold_clock()
        return {"sample": self._sample()}

    def _op_start(self, msg: Mapping) -> dict:
        """Real time: start the sample clock now, at the board's current tick. With ``stream:
        true`` (a DEALER client) its samples are pushed to this client from the current one on
        (the transport registers the peer); a REQ client polls ``read`` instead."""
        if self.mode != "realtime":
            return self._error(ERR_WRONG_MODE, "start is a real-time operation; this server runs in lockstep")
        stream = msg.get("stream", False)
        if not isinstance(stream, bool):
            raise _BadArgs(f"'stream' must be true or false, got {stream!r}")
        datagram = msg.get("datagram")
        if datagram is not None:
            if not (stream and isinstance(datagram, str) and datagram == self.datagram_token
                    and self.datagram_peer is not None):
                raise _BadArgs("'datagram' must be the token of the latest hello, attached on the datagram "
                               "socket, with stream: true")
        early = msg.get("early", False)
        if not isinstance(early, bool) or (early and datagram is None):
            raise _BadArgs(f"'early' must be true or false, and true only with 'datagram' (a client on this "
                           f"host, whose clock is the server's), got {early!r}"[:300])
        lead = START_LEAD_PERIODS if stream else 0  # a REQ client reads the current sample at once
        self.epoch_ns = time.monotonic_ns() + (lead - self.board.tick) * self.period_ns
        self.board.last_write_tick = self.board.tick  # the watchdog counts from the start
        self.running = True
        # the sample the clock starts at, pushed at its instant (a write that comes before it may
        # integrate the period after it already: its message and instant are kept here)
        self.first_sample = (self.epoch_ns + self.board.tick * self.period_ns, self.sample_message()) \
            if stream else None
        self.streaming = stream
        self.stream_datagram = self.datagram_peer if datagram is not None else None
        self.early = early
        return {"tick": self.board.tick, "t0_ns": self.epoch_ns, "period_ns": self.period_ns}

    def _op_read(self, msg: Mapping) -> dict:
        return {"sample": self._sample()}

    def _op_step(self, msg: Mapping) -> dict:
        if self.mode != "lockstep":
            return self._error(ERR_WRONG_MODE, "step is a lockstep operation; this server runs in real time")
        tick = msg.get("tick")
        if isinstance(tick, bool) or not isinstance(tick, int):
            raise _BadArgs(f"'tick' must be an integer, got {tick!r}")
        if tick != self.board.tick:
            return self._error(
                ERR_OUT_OF_ORDER,
                f"step for tick {tick}, but the board is at tick {self.board.tick}",
                expected=self.board.tick,
            )
        self.board.set_outputs(_outputs_arg(msg))
        self.board.step()
        return {"sample": self._sample()}

    def _op_write(self, msg: Mapping) -> dict | None:
        """Set the outputs now. ``tick`` (optional) is the sample the outputs answer: arriving after
        the board took sample tick+1, they are late (counted). ``ack: false``: no reply. Streaming,
        the first write answering the latest sample integrates the period at once (its sample is
        pushed at its instant); a later write in the same period acts from the next one."""
        outputs = _outputs_arg(msg)
        tick = msg.get("tick")
        if tick is not None and (isinstance(tick, bool) or not isinstance(tick, int)):
            raise _BadArgs(f"'tick' must be an integer, got {tick!r}")
        ack = msg.get("ack", True)
        if not isinstance(ack, bool):
            raise _BadArgs(f"'ack' must be true or false, got {ack!r}")
        published = self.published_tick
        self.board.set_outputs(outputs)
        if tick is not None and tick < published:
            self.late_writes += 1
        if self.streaming and self.running and self.ahead is None and tick == self.board.tick:
            if self.defer_step:
                self.written = True  # the sample clock integrates it later in the period (see _sample_clock)
            else:
                self._step_ahead()
        return {"tick": published} if ack else None

    def _op_safe(self, msg: Mapping) -> dict:
        self.board.safe()
        return {"tick": self.published_tick}

    def _op_status(self, msg: Mapping) -> dict:
        b = self.board
        tick = self.published_tick
        return {
            "tick": tick,
            "t": tick / b.rate_hz,
            "mode": self.mode,
            "outputs": b.outputs(),
            "watchdog_tripped": b.watchdog_tripped,
            "watchdog_trips": b.watchdog_trips,
            "writes": b.writes,
            "requests": self.requests,
            "errors": self.errors,
            "session": self.session,
            "late_ticks": self.late_ticks,
            "late_writes": self.late_writes,
            "running": self.running,
            "nonfinite_writes": b.nonfinite_writes,
            "collector_held": self.collector is not None and self.collector.held,
            # the truth's parameter vector (hil.models.params layout): what the plant integrates
            "plant_vec": [float(v) for v in b.plant.params.vec],
        }

    def _op_bye(self, msg: Mapping) -> dict:
        self.board.safe()
        self.hold_clock()
        self.session_open = False
        return {"tick": self.board.tick}


class _StopFlag:
    def __init__(self) -> None:
        self.reason: str | None = None

    def __call__(self, signum, frame) -> None:
        self.reason = signal.Signals(signum).name


def _bind(sock: zmq.Socket, endpoint: str) -> str:
    ep = endpoint
    if ep.startswith("tcp://") and ep.endswith(":0"):
        ep = ep[:-2] + ":*"
    try:
        sock.bind(ep)
    except zmq.ZMQError as exc:
        raise ConfigError(f"cannot bind {endpoint}: {exc}", path="--bind") from None
    return sock.getsockopt_string(zmq.LAST_ENDPOINT)


def serve(service: BoardService, endpoint: str, *, announce=print, poll_ms: int = 50,
          server_keys: "curve.ServerKeys | None" = None) -> str:
    """Serve until SIGTERM/SIGINT; return the signal name that stopped it.

    With ``server_keys`` the socket is a CURVE server that admits only their authorised clients."""
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.ROUTER)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.SNDHWM, STREAM_HWM)
    sock.setsockopt(zmq.MAXMSGSIZE, MAX_MESSAGE_BYTES)
    auth = None
    if server_keys is not None:
        auth = curve.start_authenticator(ctx, server_keys)
        curve.curve_server(sock, server_keys)
    stop = _StopFlag()
    old = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)}
    server = None
    try:
        bound = _bind(sock, endpoint)
        service.board.warm_up()
        rig = service.board.rig
        announce(
            f"rigsim: serving {rig.name} ({rig.actuator}, {rig.valves} valves, {rig.load_mass:g} kg) "
            f"on {bound} in {service.mode} mode, seed {service.board.seed}",
            flush=True,
        )
        server = _Router(service, sock)
        if service.mode == "lockstep":
            while stop.reason is None:
                server.serve_pending(poll_ms)
        else:
            _serve_realtime(server, stop, poll_ms)
    finally:
        service.board.safe()
        for s, h in old.items():
            signal.signal(s, h)
        if server is not None:
            server.close()
        sock.close(0)
        if auth is not None:
            auth.stop()
    return stop.reason or "stopped"


def _datagram_socket() -> socket.socket:
    """A non-blocking Unix datagram socket on a fresh abstract address (Linux: no file, gone with
    the process, reachable only from this host)."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(f"\0rigsim-{os.getpid()}-{os.urandom(6).hex()}".encode())
    sock.setblocking(False)
    return sock


#: samples queued for a real-time client before the socket drops the newest (the client counts
#: the gap in the sample numbers)
STREAM_HWM = 100
#: the real-time sample clock sleeps until this long before a sample instant, then spins (ns)
SPIN_NS = 200_000
#: streaming: the write answering a sample is integrated this long before the next instant (ns);
#: the host's tick is over by then (its p99 is ~0.4 ms after the instant) and the plant's period
#: takes ~0.1 ms to integrate
DEFER_NS = 350_000
#: streaming early (the client holds each sample until its instant): the process wakes once a
#: period, this long before the next instant (0.3 ms after the latest, when the host's tick is
#: over: its work p99 is ~0.25 ms), integrates the period the host's write answered and pushes the
#: sample at once; the earlier it goes, the longer a hold-up of this process can be without
#: making the host's tick late, and with one wake-up a period the process leaves the CPUs alone
EARLY_DEFER_NS = 700_000
#: the longest sleep of the sample clock in its last millisecond before a sample instant (ns)
SLICE_NS = 100_000
#: real time, streaming: the sample the clock starts at is taken this many periods after `start`,
#: as a hardware-timed board takes its first sample on a clock edge after its start trigger; the
#: reply, which names that instant (`t0_ns`), reaches the host before the sample does, so the
#: host's tick 0 can start on the sample's arrival like every later tick (with the sample pushed
#: along with the reply, tick 0 began late, inside the emulator's next period: bench_first_tick.py)
START_LEAD_PERIODS = 2


class _Router:
    """The ROUTER socket's side of the service: requests in, replies (and pushed samples) out."""

    def __init__(self, service: BoardService, sock: zmq.Socket) -> None:
        self.service = service
        self.sock = sock
        self.poller = zmq.Poller()
        self.poller.register(sock, zmq.POLLIN)
        self.stream_peer: bytes | None = None
        self.samples_sent = 0
        self.samples_dropped = 0
        self.datagrams_refused = 0  # datagrams from an address that has not attached, or not decodable
        self.dgram: socket.socket | None = None
        if service.mode == "realtime" and hasattr(socket, "AF_UNIX") and sys.platform.startswith("linux"):
            self.dgram = _datagram_socket()
            service.datagram_address = "@" + self.dgram.getsockname()[1:].decode()
            self.poller.register(self.dgram.fileno(), zmq.POLLIN)

    def close(self) -> None:
        if self.dgram is not None:
            self.dgram.close()

    def serve_pending(self, timeout_ms: int) -> None:
        """Answer the requests that arrive within ``timeout_ms``."""
        self.serve_until(time.monotonic_ns() + timeout_ms * 1_000_000)

    def serve_until(self, deadline_ns: int, *, coarse: bool = False) -> None:
        """Answer requests as they arrive until ``deadline_ns`` (monotonic), sleeping in between.

        ZeroMQ's poll counts in whole milliseconds: it waits for requests until about a
        millisecond before the deadline, and short sleeps of at most ``SLICE_NS`` fill the
        rest, so that the sample clock wakes close to its instant without spinning for long.
        Returns early when a request starts or stops the sample clock, which then has deadlines
        of its own. A client streaming early gets the sample integrated ahead as soon as it is.
        ``coarse``: the last millisecond in one sleep (requests wait until the deadline).
        """
        running = self.service.running
        while True:
            if self.dgram is not None:
                self._serve_datagrams()
            while True:
                try:
                    frames = self.sock.recv_multipart(zmq.NOBLOCK)
                except zmq.Again:
                    break
                self._answer(frames)
            service = self.service
            if service.early and service.ahead is not None:
                self.push_sample(service.take_ahead())  # integrated: the client holds it until its instant
            if service.running != running:
                return
            left = deadline_ns - time.monotonic_ns()
            if left <= 0:
                return
            if left > 2_000_000:
                self.poller.poll((left - 1_000_000) // 1_000_000)
            else:
                time.sleep((left if coarse else min(left, SLICE_NS)) / 1e9)

    def _answer(self, frames: list[bytes]) -> None:
        if b"" in frames:
            cut = frames.index(b"")
            envelope, body = frames[:cut + 1], frames[cut + 1:]
        else:  # no delimiter: not a REQ/DEALER client; answer on what can be routed
            envelope, body = frames[:1], frames[1:]
        was_streaming = self.service.streaming
        reply = self.service.handle_bytes(body)
        if self.service.streaming and not was_streaming:
            self.stream_peer = envelope[0]  # this client started the stream
        elif not self.service.streaming:
            self.stream_peer = None
        if reply is not None:
            try:
                self.sock.send_multipart(envelope + [reply], zmq.NOBLOCK)
            except zmq.Again:
                pass  # the client is not reading: its loss

    def push_sample(self, message: bytes | None = None) -> None:
        """Push ``message`` (default: the latest sample's) to the client that started the stream."""
        if self.stream_peer is None:
            return
        peer = self.service.stream_datagram
        data = stamp_sent(message or self.service.sample_message(), time.monotonic_ns())
        try:
            if peer is not None:
                self.dgram.sendto(data, peer)
            else:
                self.sock.send_multipart([self.stream_peer, b"", data], zmq.NOBLOCK)
            self.samples_sent += 1
        except (zmq.Again, BlockingIOError):  # the client is not reading: it sees the gap in the numbers
            self.samples_dropped += 1
        except OSError:  # the client's datagram socket is gone (it died): the watchdog acts
            self.samples_dropped += 1

    def _serve_datagrams(self) -> None:
        """Datagrams that arrived: an ``attach`` with the latest hello's token registers its
        sender; from that sender, requests as on the ROUTER (the writes of a streaming client).
        Anything else is counted and dropped, unanswered."""
        service = self.service
        while True:
            try:
                data, addr = self.dgram.recvfrom(MAX_MESSAGE_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.datagrams_refused += 1
                return
            if addr and addr == service.datagram_peer:
                reply = service.handle_bytes([data])
                if reply is not None:
                    self._send_datagram(reply, addr)
                continue
            try:
                msg = unpack(data)
            except ValueError:
                msg = None
            token = service.datagram_token
            if (isinstance(msg, dict) and msg.get("op") == "attach" and token is not None and addr
                    and msg.get("token") == token):
                service.datagram_peer = addr
                self._send_datagram(pack({"v": PROTOCOL_VERSION, "op": "attached", "ok": True}), addr)
            else:
                self.datagrams_refused += 1

    def _send_datagram(self, data: bytes, addr) -> None:
        try:
            self.dgram.sendto(data, addr)
        except OSError:
            pass  # the client is not reading, or gone: its loss


def _serve_realtime(server: _Router, stop: _StopFlag, poll_ms: int) -> None:
    """The board's sample clock: sample k at t0 + k·T on the monotonic clock, requests served
    between samples.

    Until a client sends ``start`` the plant is held. Then the loop sleeps until ``SPIN_NS``
    before each sample instant (serving requests as they come), spins to it, and pushes the
    sample: integrated already when the streaming host's write for the period came in time
    (:meth:`BoardService._step_ahead`), else integrated now, with the outputs held. If the process falls
    behind (scheduling, a slow request), the missed samples are taken at once and counted in
    ``late_ticks``: the plant never drifts from the wall clock.
    """
    service = server.service
    period = service.period_ns
    now_ns = time.monotonic_ns
    service.collector = collector = CollectorHold()  # the board's clock must not wait for a collection
    try:
        _sample_clock(server, stop, poll_ms, period, now_ns, collector)
    finally:
        collector.release()


def _until_instant(server: _Router, due: int, now_ns) -> None:
    """Serve requests until ``due`` (monotonic ns): asleep until SPIN_NS before it, then spinning,
    so the instant does not depend on the kernel's wake-up (writes that land while spinning act on
    this period); early if the clock stops."""
    server.serve_until(due - SPIN_NS)
    while server.service.running and now_ns() < due:
        server.serve_until(0)


def _sample_clock(server: _Router, stop: _StopFlag, poll_ms: int, period: int, now_ns,
                  collector: CollectorHold) -> None:
    service = server.service
    while stop.reason is None:
        if not service.running:  # between sessions the collector works (a server lives for days)
            collector.release()
            server.serve_pending(poll_ms)
            continue
        collector.hold()  # idempotent
        if service.first_sample is not None:  # the sample the clock starts at, at its instant
            if not service.early:
                _until_instant(server, service.first_sample[0], now_ns)
            if service.running and service.first_sample is not None and stop.reason is None:
                server.push_sample(service.first_sample[1])
                service.first_sample = None
            continue
        if service.early:
            _early_period(server, period, now_ns)
            continue
        # the next sample's instant (integrated already if the host's write for this period came)
        due = service.epoch_ns + (service.board.tick + (service.ahead is None)) * period
        if service.ahead is None and service.streaming:
            # the host's tick for the latest sample is running now; its write is integrated
            # after it, at DEFER_NS before the instant, so the two do not share a CPU
            service.defer_step, service.written = True, False
            server.serve_until(due - DEFER_NS)
            service.defer_step = False
            if service.written and service.running and service.ahead is None:
                service._step_ahead()
        _until_instant(server, due, now_ns)
        if not service.running or stop.reason is not None:
            continue
        if service.ahead is not None:
            server.push_sample(service.take_ahead())
            continue
        _take_held(server, period, now_ns)


def _take_held(server: _Router, period: int, now_ns, first: bytes | None = None) -> None:
    """No write came for the latest sample by the next instant: integrate the period with the
    outputs held, and every later one already due (counted late), then push their samples
    (after ``first``, a sample not pushed yet) together: a host that finds the first of them late
    finds the rest queued behind it and can go on to the newest, where samples pushed one by one
    as each is integrated would each find it waiting, and each be late."""
    service = server.service
    behind = (now_ns() - service.epoch_ns) // period - service.board.tick
    if behind > 1:
        service.late_ticks += behind - 1
    messages = [] if first is None else [first]
    for _ in range(max(behind, 1)):
        service.board.step()
        service.board.check_watchdog()
        messages.append(service.sample_message())
    for message in messages:
        server.push_sample(message)


def _early_period(server: _Router, period: int, now_ns) -> None:
    """One period of a stream whose client holds each sample until its instant (``early``).

    The latest sample k has been pushed (its instant may be ahead). The process wakes once,
    ``period − EARLY_DEFER_NS`` after instant k: the host's write answering sample k has come by
    then, so the period is integrated and sample k+1 pushed at once. A write that has not come
    yet is waited for in short sleeps and integrated on arrival; none by instant k+1, and the
    period is integrated with the outputs held, as on the other path. Nothing here waits for an
    instant itself: the host does.
    """
    service = server.service
    k = service.board.tick
    service.defer_step, service.written = True, False
    server.serve_until(service.epoch_ns + k * period + (period - EARLY_DEFER_NS), coarse=True)
    service.defer_step = False
    if not service.running or service.board.tick != k:
        return
    if service.written:
        service._step_ahead()
        if now_ns() >= service.epoch_ns + (k + 2) * period:
            # this process was held past instant k+2: the host cannot answer sample k+1 before
            # it, so the periods due are taken with the outputs held and go out with k+1
            _take_held(server, period, now_ns, first=service.take_ahead())
            return
        server.serve_until(0)  # pushes it
        return
    server.serve_until(service.epoch_ns + (k + 1) * period)  # a write now integrates on arrival
    if not service.running or service.board.tick != k:
        return
    _take_held(server, period, now_ns)
