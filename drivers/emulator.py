"""The emulator driver: the board is rigsim, over ZeroMQ (or in-process for campaigns).

The ``endpoint`` says where the board is:

- ``spawn://`` (the default): the driver starts its own ``rigsim serve`` process on a free
  loopback port and stops it when closed, so a user has nothing to start by hand;
- ``tcp://host:port`` or ``ipc:///path``: a rigsim already running, on this machine or another;
- ``inproc://``: the same :class:`rigsim.server.BoardService` inside this process: no socket.
  In lockstep the same code and the same bits, several times faster, for campaigns; in real
  time its sample clock runs on this process's clock (:mod:`rigsim.inprocess`), so a tick has
  one wake-up, the host's, as with a hardware-timed board.

Whichever it is, the driver then configures the emulated rig (valve circuit, load, plant
overrides) and the noise seed, so that a lockstep run is reproducible bit for bit. This module
is the one place of the runtime's import graph that reaches into rigsim.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import re
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping

import zmq

from drivers.base import BoardClock, Driver
from hil.config.rig import load_rig
from hil.deadline import sleep_then_spin
from hil.errors import ConfigError, LinkError, ProtocolError
from hil.network import curve
from hil.network.threads import threads_started
from hil.wire.channels import InputSample, Inventory
from hil.wire.msgpack_maps import packer
from hil.wire.rigsim_protocol import (
    ERR_CONFIG,
    PROTOCOL_VERSION,
    SAMPLE_OP,
    boot_id,
    describe,
    pack,
    request,
    sample_from_wire,
    unpack,
)

__all__ = ["EmulatorDriver", "spawn_rigsim", "RigsimProcess"]

_READY = re.compile(r" on (\S+) in (lockstep|realtime) mode")


class RigsimProcess:
    """A ``rigsim serve`` child process on a free loopback port.

    Started at construction; :meth:`ready` waits for its "serving" line and returns the endpoint
    (construction waits too, unless ``wait`` is False: then the caller does other work first).
    The child dies with this process (``rigsim serve --parent``, :mod:`rigsim.lifeline`): a
    ``hil run`` killed outright leaves no emulator behind. ``friction_models`` are the user
    friction models its clients may name (the run's own config's).
    """

    def __init__(self, rig: str | Path, mode: str, seed: int, startup_timeout_s: float = 120.0,
                 priority: int | None = None, wait: bool = True, friction_models: tuple[str, ...] = (),
                 cpus: tuple[int, ...] | None = None):
        self._stderr = tempfile.TemporaryFile(mode="w+b")
        cmd = [sys.executable, "-m", "rigsim", "serve", "--rig", str(rig), "--mode", mode,
               "--seed", str(seed), "--bind", "tcp://127.0.0.1:0", "--parent", str(os.getpid())]
        for spec in friction_models:
            cmd += ["--friction-model", spec]
        if priority is not None:
            cmd += ["--realtime-priority", str(priority)]
        if cpus:
            cmd += ["--cpus", ",".join(map(str, cpus))]
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self._stderr, env=env,
                                     start_new_session=True)  # Ctrl-C goes to us; we stop it in order
        self._timeout_s = startup_timeout_s
        self.endpoint: str | None = None
        if wait:
            self.ready()

    def ready(self) -> str:
        """Wait until the process serves (once); its endpoint. LinkError if it dies or stalls."""
        if self.endpoint is None:
            self.endpoint = self._wait_ready(self._timeout_s)
        return self.endpoint

    def _wait_ready(self, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        buf = b""
        while time.monotonic() < deadline:
            r, _, _ = select.select([self.proc.stdout], [], [], 0.1)
            if r:
                chunk = os.read(self.proc.stdout.fileno(), 4096)
                if not chunk:
                    break
                buf += chunk
                m = _READY.search(buf.decode(errors="replace"))
                if m:
                    return m.group(1)
            elif self.proc.poll() is not None:
                break
        try:
            code = self.proc.wait(2.0)  # stdout closed: the process is on its way out
        except subprocess.TimeoutExpired:
            code = None
        self.stop()
        what = f"exited with code {code}" if code is not None else f"did not start within {timeout_s:g} s"
        raise LinkError(f"rigsim process {what}: {self.stderr_tail() or buf.decode(errors='replace')}",
                        endpoint="rigsim (spawned)")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_tail(self, n: int = 400) -> str:
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode(errors="replace").strip()
        except (OSError, ValueError):
            return ""
        return text[-n:]

    def stop(self, timeout_s: float = 5.0) -> int | None:
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(signal.SIGTERM)
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            except ProcessLookupError:
                pass
        if self.proc.stdout:
            self.proc.stdout.close()
        return self.proc.returncode


def spawn_rigsim(rig: str | Path, mode: str = "lockstep", seed: int = 0, priority: int | None = None,
                 wait: bool = True, friction_models: tuple[str, ...] = (),
                 cpus: tuple[int, ...] | None = None) -> RigsimProcess:
    return RigsimProcess(rig, mode, seed, priority=priority, wait=wait, friction_models=friction_models, cpus=cpus)


def _user_friction(overrides: Mapping[str, Any]) -> tuple[str, ...]:
    """The user friction model the run's own rig overrides name (what its emulator may load)."""
    plant = overrides.get("plant")
    friction = plant.get("friction") if isinstance(plant, Mapping) else None
    model = friction.get("model") if isinstance(friction, Mapping) else None
    return (model.strip(),) if isinstance(model, str) and ":" in model else ()


class _ZmqTransport:
    def __init__(self, endpoint: str, timeout_s: float, keys=None):
        self.endpoint = endpoint
        self.keys = keys  # hil.network.curve.ClientKeys: a CURVE client of a server off loopback
        self.timeout_ms = max(1, int(timeout_s * 1000))
        self.ctx = zmq.Context.instance()
        self.sock = None
        self.broken = False
        self._connect()

    def _connect(self) -> None:
        if self.sock is not None:
            self.sock.close(0)
        self.sock = self.ctx.socket(zmq.REQ)
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.RCVTIMEO, self.timeout_ms)
        self.sock.setsockopt(zmq.SNDTIMEO, self.timeout_ms)
        if self.keys is not None:
            curve.curve_client(self.sock, self.keys)
        self.sock.connect(self.endpoint)
        self.broken = False

    def request(self, msg: Mapping, stats) -> dict | None:
        """Send one request; return the reply, or None on timeout (the socket is then rebuilt)."""
        if self.broken:
            self._connect()
        data = pack(msg)
        t0 = time.perf_counter_ns()
        try:
            self.sock.send(data)
            reply = self.sock.recv()
        except zmq.Again:
            self.broken = True
            return None
        stats.bytes_out += len(data)
        stats.bytes_in += len(reply)
        stats.note_rtt((time.perf_counter_ns() - t0) / 1000.0)
        try:
            return unpack(reply)
        except ValueError as exc:
            raise ProtocolError(f"undecodable reply: {exc}", endpoint=self.endpoint) from None

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close(0)
            self.sock = None


class _StreamTransport:
    """Real time: one DEALER socket for requests, outputs (no reply) and the pushed samples.

    Requests wait for their reply, keeping any sample that arrives meanwhile; ``send`` hands a
    message over without waiting; ``receive_sample`` waits for the next pushed sample and notes
    when it arrived (host monotonic ns).
    """

    def __init__(self, endpoint: str, timeout_s: float, keys=None):
        self.endpoint = endpoint
        self.timeout_s = timeout_s
        # a context of its own: its I/O thread carries every sample to the loop, and is the one
        # the run raises to the loop's priority (threads_started tells it from other contexts')
        self.ctx = zmq.Context(io_threads=1)
        with threads_started() as started:
            self.sock = self.ctx.socket(zmq.DEALER)
        self.io_threads = started
        self.sock.setsockopt(zmq.LINGER, 0)
        self.sock.setsockopt(zmq.RCVHWM, 1000)
        if keys is not None:  # hil.network.curve.ClientKeys: a CURVE client of a server off loopback
            curve.curve_client(self.sock, keys)
        self.sock.connect(endpoint)
        self.poller = zmq.Poller()
        self.poller.register(self.sock, zmq.POLLIN)
        self.queued: collections.deque[tuple[bytes, int]] = collections.deque()  # (message, arrival ns)
        self._pack = packer().pack  # the loop thread's per-tick writes
        self.dgram: socket.socket | None = None  # the server's datagram stream, once attached
        self.dgram_token: str | None = None
        self.dgram_note: str | None = None  # why the stream stays on ZeroMQ, when it was offered

    def attach_datagram(self, offer: Any, timeout_s: float = 0.5) -> bool:
        """Take the samples and send the writes over the server's Unix datagram socket (``offer``:
        the hello reply's ``datagram`` map). False, with ``dgram_note`` saying why, when it cannot
        be reached (a server on another host offers an address that does not exist here)."""
        if not (isinstance(offer, Mapping) and isinstance(offer.get("address"), str)
                and offer["address"].startswith("@") and isinstance(offer.get("token"), str)):
            self.dgram_note = f"malformed datagram offer {offer!r}"
            return False
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        try:
            sock.bind(b"")  # an abstract address of the kernel's choosing: the server answers to it
            sock.connect(b"\0" + offer["address"][1:].encode())
            sock.settimeout(timeout_s)
            sock.send(pack({"v": PROTOCOL_VERSION, "op": "attach", "token": offer["token"]}))
            reply = unpack(sock.recv(65536))
            if not (isinstance(reply, dict) and reply.get("op") == "attached" and reply.get("ok")):
                raise OSError(f"unexpected answer {describe(reply)}")
        except (OSError, ValueError) as exc:
            sock.close()
            self.dgram_note = f"datagram socket {offer['address']} not reachable ({exc})"
            return False
        sock.setblocking(False)
        self.dgram, self.dgram_token = sock, offer["token"]
        return True

    def _recv(self, timeout_s: float) -> tuple[bytes, int] | None:
        """The next message on the ZeroMQ socket (replies; the samples too, unless they come by datagram)."""
        if not self.poller.poll(max(0, int(timeout_s * 1000))):
            return None
        frames = self.sock.recv_multipart()
        return frames[-1], time.monotonic_ns()

    def request(self, msg: Mapping, stats) -> dict | None:
        data = pack(msg)
        t0 = time.perf_counter_ns()
        self.sock.send_multipart([b"", data])
        stats.bytes_out += len(data)
        deadline = time.monotonic() + self.timeout_s
        while True:
            got = self._recv(deadline - time.monotonic())
            if got is None:
                return None
            stats.bytes_in += len(got[0])
            reply = _decode(got[0], self.endpoint)
            if reply.get("op") == SAMPLE_OP:
                self.queued.append(got)
                continue
            stats.note_rtt((time.perf_counter_ns() - t0) / 1000.0)
            return reply

    def send(self, msg: Mapping, stats) -> None:
        data = self._pack(msg)
        try:
            if self.dgram is not None:
                self.dgram.send(data)
            else:
                self.sock.send_multipart([b"", data], zmq.NOBLOCK)
        except (zmq.Again, BlockingIOError):  # the server is not reading: its watchdog will take the outputs safe
            stats.errors += 1
            return
        except OSError:  # the server's datagram socket is gone: the next sample wait says so
            stats.errors += 1
            return
        stats.bytes_out += len(data)

    def _recv_datagram(self, timeout_s: float) -> tuple[bytes, int] | None:
        try:
            return self.dgram.recv(65536), time.monotonic_ns()
        except BlockingIOError:
            pass
        if timeout_s <= 0 or not select.select([self.dgram], [], [], timeout_s)[0]:
            return None
        try:
            return self.dgram.recv(65536), time.monotonic_ns()
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:  # the server's socket is gone: no more samples, as on a silent link
            return None

    def receive_sample(self, timeout_s: float, stats) -> tuple[dict, int] | None:
        """The next pushed sample message (decoded map) and its arrival, or None on timeout."""
        while True:
            if self.queued:
                got = self.queued.popleft()
            elif self.dgram is not None:
                got = self._recv_datagram(timeout_s)
            else:
                got = self._recv(timeout_s)
            if got is None:
                return None
            stats.bytes_in += len(got[0])
            msg = _decode(got[0], self.endpoint)
            if msg.get("op") == SAMPLE_OP:
                return msg, got[1]
            # a reply nobody waits for (a request that timed out earlier): drop it

    def pending(self) -> bool:
        if self.queued:
            return True
        if self.dgram is not None:
            return bool(select.select([self.dgram], [], [], 0)[0])
        return bool(self.poller.poll(0))

    def close(self) -> None:
        if self.dgram is not None:
            self.dgram.close()
        self.sock.close(0)
        self.ctx.term()


#: an early sample is held by sleeping until this long before its instant, then spinning (ns)
HOLD_SPIN_NS = 200_000


def _decode(data: bytes, endpoint: str) -> dict:
    try:
        return unpack(data)
    except ValueError as exc:
        raise ProtocolError(f"undecodable message: {exc}", endpoint=endpoint) from None


class _InprocTransport:
    """The board service in this process: same request/reply maps, no socket. In real time also
    its sample clock (``clock``), on this process's monotonic clock."""

    def __init__(self, rig_path: str | Path, seed: int, friction_models: tuple[str, ...] = (),
                 mode: str = "lockstep"):
        # imported here: the plant and its compiled kernels are the in-process emulator's alone, and
        # importing them costs a spawn:// run half a second of start-up before it can start rigsim
        from rigsim.board import NonFiniteOutput, UnknownChannel
        from rigsim.inprocess import InProcessSampleClock
        from rigsim.server import BoardService

        self.endpoint = f"inproc:// ({rig_path})"
        self.service = BoardService(rig_path, load_rig(rig_path), seed=seed, mode=mode,
                                    friction_models=friction_models)
        self.service.board.warm_up()  # the plant's kernels compiled or loaded now, not in tick 0
        self.clock = InProcessSampleClock(self.service) if mode == "realtime" else None
        self._nonfinite, self._unknown = NonFiniteOutput, UnknownChannel

    def write(self, tick: int, outputs: Mapping[str, float], stats) -> None:
        """Real time: the outputs answering sample ``tick``, to the board's sample clock."""
        try:
            self.clock.write(tick, outputs)
        except self._nonfinite:  # the board put those channels at their safe value, as over a socket
            stats.errors += 1
        except self._unknown as exc:
            stats.errors += 1
            raise ProtocolError(f"no output channel {str(exc.args[0])[:100]!r}; outputs: "
                                f"{', '.join(self.service.board.outputs())}", endpoint=self.endpoint) from None

    def request(self, msg: Mapping, stats) -> dict:
        return self.service.handle(msg)

    def close(self) -> None:
        if self.clock is not None:
            self.clock.stop()
        self.service.board.safe()


class EmulatorDriver(Driver):
    """Driver for the rigsim virtual board (see the module docstring).

    rig:        rig file the emulator loads (spawned process / in-process), e.g. configs/rigs/cylinder.yaml
    overrides:  rig-file keys to override on the emulator (valves, load_mass, p0, plant)
    endpoint:   spawn://, inproc://, or the tcp:// / ipc:// endpoint of a running rigsim
    mode:       "lockstep" or "realtime" (must match a running server's mode)
    timeout_s:  how long to wait for any reply before declaring the link lost
    truth:      ask the emulator to attach the plant's true state to every sample (diagnostics)
    priority:   spawn://, real time: SCHED_FIFO priority of the rigsim process's sample clock
                (the runtime passes its loop's priority + 1, so the board's clock preempts the loop,
                as a hardware board's would); None: the default scheduler
    keys:       CURVE key directory (``hil keys``) for a server off loopback; ``key_name`` its client pair
    cpus:       spawn://, real time: the CPUs the rigsim process may run on (the runtime gives it those
                its loop is not pinned to, so the board's clock and the loop do not share a core)
    """

    def __init__(
        self,
        rig: str | Path,
        *,
        overrides: Mapping[str, Any] | None = None,
        endpoint: str = "spawn://",
        mode: str = "lockstep",
        seed: int = 0,
        timeout_s: float = 2.0,
        truth: bool = True,
        priority: int | None = None,
        keys: str | Path | None = None,
        key_name: str = "client",
        cpus: tuple[int, ...] | None = None,
    ) -> None:
        super().__init__()
        self.priority = priority
        self.cpus = tuple(cpus) if cpus else None
        self.where = "inproc" if endpoint.startswith("inproc://") else (
            "spawn" if endpoint.startswith("spawn://") else "server")
        self.rig = Path(rig)
        self.overrides = {k: v for k, v in (overrides or {}).items() if v is not None}
        self.mode = mode
        self.seed = int(seed)
        self.timeout_s = float(timeout_s)
        self.want_truth = bool(truth)
        self.keys = keys
        self.key_name = key_name
        self.endpoint = endpoint
        self._proc: RigsimProcess | None = None
        self._t = None
        self._tick = 0
        self._sample: InputSample | None = None
        self._last_reply: dict | None = None
        self._last_op = ""
        self._clock: BoardClock | None = None
        self.board_paced = mode == "realtime"
        self.stale = 0  # real time, clock-paced: ticks that found no new sample
        self._board_late: tuple[int | None, int | None] = (None, None)  # the board's late samples, writes
        #: streaming early (same host): samples come before their instants and are held until then;
        #: ``_held`` is the next one, read ahead by ``pending``
        self._early = False
        self._held: tuple[dict, int] | None = None

    # -- plumbing --------------------------------------------------------------------------
    def _call(self, op: str, **fields) -> dict:
        msg = request(op, **fields)
        self.link.requests += 1
        self._last_op = op
        reply = self._t.request(msg, self.link)
        if reply is None:
            self.link.timeouts += 1
            raise self._lost(f"no reply to {op!r} within {self.timeout_s:g} s")
        self.link.replies += 1
        if not reply.get("ok", False):
            self.link.errors += 1
            err = reply.get("error", {})
            if err.get("code") == ERR_CONFIG:  # the emulator refused the run's rig: the config's fault
                raise ConfigError(f"the emulator at {self.endpoint} refused it: {err.get('message')}")
            raise ProtocolError(f"{op!r} refused: [{err.get('code')}] {err.get('message')}",
                                endpoint=self.endpoint, last_received=describe(self._last_reply))
        self._last_reply = reply
        return reply

    def _lost(self, what: str) -> LinkError:
        if self._proc is not None and not self._proc.alive():
            code = self._proc.proc.poll()
            tail = self._proc.stderr_tail()
            what = f"emulator process died (exit code {code}){': ' + tail if tail else ''}"
        return LinkError(what, endpoint=self.endpoint, last_received=describe(self._last_reply))

    # -- Driver contract -------------------------------------------------------------------
    def prepare(self) -> None:
        """spawn://: start the rigsim process now, without waiting for it (``open`` does)."""
        if self.where == "spawn" and self._proc is None:
            self._proc = spawn_rigsim(self.rig, self.mode, self.seed,
                                      priority=self.priority if self.mode == "realtime" else None, wait=False,
                                      friction_models=_user_friction(self.overrides),
                                      cpus=self.cpus if self.mode == "realtime" else None)

    def open(self) -> Inventory:
        if self.where == "inproc":
            self._t = _InprocTransport(self.rig, self.seed, _user_friction(self.overrides), self.mode)
            self.endpoint = self._t.endpoint
        else:
            if self.where == "spawn":
                self.prepare()
                try:
                    self.endpoint = self._proc.ready()
                except LinkError:
                    self._proc = None
                    raise
            keys = curve.load_client_keys(self.keys, self.key_name, path="driver.keys") if self.keys else None
            transport = _StreamTransport if self.mode == "realtime" else _ZmqTransport
            self._t = transport(self.endpoint, self.timeout_s, keys)
        try:
            hello = self._call("hello", client="hil emulator driver", truth=self.want_truth)
            mode = hello["inventory"]["mode"]
            if mode != self.mode:
                raise ProtocolError(f"the server runs in {mode} mode, but {self.mode} was asked for",
                                    endpoint=self.endpoint)
            theirs = hello.get("boot_id") or ""
            self._clock = BoardClock(same_clock=bool(theirs) and theirs == boot_id())
            if self.mode == "realtime" and "datagram" in hello and self._clock.same_clock:
                self._t.attach_datagram(hello["datagram"])  # same host: the samples skip ZeroMQ's I/O threads
            reply = self._call("configure", seed=self.seed, rig=self.overrides)
            self._inventory = Inventory.from_dict(reply["inventory"])
            self._sample = sample_from_wire(reply["sample"])
            self._tick = self._sample.tick
        except BaseException:
            self.close()
            raise
        return self._inventory

    def start(self) -> None:
        if self.mode == "realtime" and self.where == "inproc":
            self.first_sample_ns = self._t.clock.start()
        elif self.mode == "realtime":
            self.first_sample_ns = None
            token = getattr(self._t, "dgram_token", None)
            self._held = None
            # a datagram stream is same-host: the samples may come early, held here until their instants
            reply = self._call("start", stream=True, **({"datagram": token, "early": True} if token else {}))
            self._early = bool(token)
            t0, tick, period = reply.get("t0_ns"), reply.get("tick"), reply.get("period_ns")
            if token and all(type(v) is int for v in (t0, tick, period)):
                # a datagram stream is same-host: the server's monotonic clock is this one
                self.first_sample_ns = t0 + tick * period

    def next_sample(self, timeout_s: float, *, newest: bool = False) -> InputSample:
        if self.where == "inproc":
            return self._take_inproc(self._t.clock.next_sample())
        got = self._next_message(timeout_s)
        while newest and got is not None and self.pending():
            later = self._next_message(0.0)
            if later is None:
                break
            got = later
        if got is None:
            self.link.timeouts += 1
            raise self._lost(f"no sample within {timeout_s:g} s")
        self._take(*got)
        if self._early and self._sample.sampled_ns is not None:
            sleep_then_spin(self._sample.sampled_ns, HOLD_SPIN_NS, time.monotonic_ns())  # held until its instant
        return self._sample

    def _next_message(self, timeout_s: float) -> tuple[dict, int] | None:
        if self._held is not None:
            got, self._held = self._held, None
            return got
        return self._t.receive_sample(timeout_s, self.link)

    def _take(self, msg: dict, arrival_ns: int) -> None:
        try:
            wire = msg["sample"]
            sent = msg.get("sent_ns")  # on the same host, the board's send stamp is a host time
            sample = sample_from_wire(wire, sampled_ns=self._clock.host_ns(int(wire["mono_ns"]), arrival_ns),
                                      sent_ns=sent if type(sent) is int and self._clock.same_clock else None)
        except (KeyError, TypeError, ValueError) as exc:
            self.link.errors += 1
            raise ProtocolError(f"malformed sample: {exc}", endpoint=self.endpoint,
                                last_received=describe(self._last_reply)) from None
        self.link.replies += 1
        if sample.tick > self._tick + 1:
            self.link.dropped += sample.tick - self._tick - 1  # lost on the way, once each
        self._tick = sample.tick
        self._last_reply = msg
        self._sample = sample

    def _take_inproc(self, got: tuple[int, InputSample]) -> InputSample:
        """An in-process sample (instant, sample) as the host's: stamped, the truth if asked for."""
        instant, sample = got
        self.link.replies += 1
        if sample.tick > self._tick + 1:
            self.link.dropped += sample.tick - self._tick - 1
        self._tick = sample.tick
        self._sample = dataclasses.replace(sample, sampled_ns=instant,
                                           truth=sample.truth if self.want_truth else None)
        return self._sample

    def pending(self) -> bool:
        """Real time: a sample is queued whose instant has come (the loop would not wait for it)."""
        if self.mode != "realtime" or self._t is None:
            return False
        if self.where == "inproc":
            return self._t.clock.pending()
        if not self._early:
            return self._t.pending()
        if self._held is None:
            self._held = self._t.receive_sample(0.0, self.link)
        if self._held is None:
            return False
        wire = self._held[0].get("sample")
        instant = wire.get("mono_ns") if isinstance(wire, dict) else None
        return type(instant) is not int or instant <= time.monotonic_ns()  # a malformed one: _take says so

    def read(self) -> InputSample:
        if self._sample is None:
            raise LinkError("read() before open()", endpoint=self.endpoint)
        return self._sample

    def poll_latest(self) -> InputSample:
        """Real time, paced by the runtime's clock: the newest sample that has arrived (the
        previous one again, counted in ``stale``, if none has since the last call)."""
        if self.where == "inproc":
            got = self._t.clock.newest()
            if got is None:
                self.stale += 1
                return self._sample
            return self._take_inproc(got)
        if self._t.pending():
            self.next_sample(0.0, newest=True)
        else:
            self.stale += 1
        return self._sample

    def write(self, outputs: Mapping[str, float]) -> None:
        if self.mode == "lockstep":
            reply = self._call("step", tick=self._tick, outputs=dict(outputs))
            self._sample = sample_from_wire(reply["sample"])
            self._tick = self._sample.tick
        elif self.where == "inproc":
            self.link.requests += 1
            self._t.write(self._tick, outputs, self.link)
        else:
            self.link.requests += 1
            outputs = outputs if type(outputs) is dict else dict(outputs)
            self._t.send({"v": PROTOCOL_VERSION, "op": "write", "tick": self._tick, "outputs": outputs,
                          "ack": False}, self.link)

    def service_threads(self) -> list[int]:
        return list(getattr(self._t, "io_threads", ()))

    def stats(self) -> dict:
        """Link counters; in real time also the board's own account of its timing, asked when the
        outputs are made safe at the end of a run (None before, or if the board could not be
        asked): ``board_late_samples``, samples its clock took late because its process was held
        up, and ``board_late_writes``, writes that came after the sample following the one they
        answered. No I/O here: other threads (a monitor's status) call it during the run."""
        d = super().stats()
        if self.mode == "realtime":
            d["stale"] = self.stale
            d["stream"] = ("in-process" if self.where == "inproc" else
                           "datagram" if getattr(self._t, "dgram", None) is not None else "zeromq")
            note = getattr(self._t, "dgram_note", None)
            if note:
                d["stream_note"] = note
            d["board_late_samples"], d["board_late_writes"] = self._board_late
        return d

    def safe(self) -> None:
        if self._t is None:
            return
        if self._proc is not None and not self._proc.alive():
            return  # nothing left to command; the emulator's outputs died with it
        try:
            self._call("safe")
            if self.mode == "realtime":
                status = self._call("status")
                self._board_late = (status.get("late_ticks"), status.get("late_writes"))
        except LinkError:
            pass

    def close(self) -> None:
        if self._t is not None:
            if self._proc is None or self._proc.alive():
                try:
                    self._call("bye")
                except LinkError:
                    pass
            self._t.close()
            self._t = None
        if self._proc is not None:
            self._proc.stop()
            self._proc = None

    def status(self) -> dict:
        return self._call("status")
