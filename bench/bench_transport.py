"""Transport benchmark: how long a pushed sample takes from the emulator's process to the loop's.

A sender process sends a 120-byte message every 1 ms (sleep, then spin to the instant, as rigsim's
sample clock does) stamped with its monotonic send time; a receiver process blocks for each one and
records the time from the stamp to its own wake-up. Both run on this host, so the two clocks are the
same clock. Two transports:

- ``zeromq``: a ROUTER pushing to a DEALER over ``tcp://127.0.0.1`` (the real-time stream to a
  rigsim on another host), each side with its own ZeroMQ I/O thread, as in the emulator driver;
- ``datagram``: a Unix datagram socket pair (what a same-host rigsim streams over).

``--fifo`` runs the sender under SCHED_FIFO 81 and the receiver (and its ZeroMQ I/O thread) under
SCHED_FIFO 80, as ``loop.timing.sched_fifo_priority: 80`` does; refused without the permission.

Usage::

    python bench/bench_transport.py                 # 5000 messages per transport, default scheduler
    python bench/bench_transport.py --fifo --n 10000
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PERIOD_NS = 1_000_000
PAD = b"x" * 112


def _fifo(priority: int | None, tid: int = 0) -> None:
    if priority is not None:
        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))


def _paced(n: int, send) -> None:
    t0 = time.monotonic_ns() + 50_000_000  # the receiver is waiting by then
    for k in range(n):
        due = t0 + k * PERIOD_NS
        while time.monotonic_ns() < due - 200_000:
            time.sleep(0.0001)
        while time.monotonic_ns() < due:
            pass
        send(time.monotonic_ns().to_bytes(8, "little") + PAD)


def _zmq_sender(endpoint: str, n: int, priority: int | None) -> None:
    import zmq

    _fifo(priority)
    ctx = zmq.Context()
    sock = ctx.socket(zmq.ROUTER)
    sock.bind(endpoint)
    peer = sock.recv_multipart()[0]
    _paced(n, lambda data: sock.send_multipart([peer, b"", data]))
    sock.close(0)
    ctx.term()


def _zmq_receiver(endpoint: str, n: int, priority: int | None, out) -> None:
    import zmq

    from hil.network.threads import threads_started

    _fifo(priority)
    ctx = zmq.Context(io_threads=1)
    with threads_started() as io_threads:
        sock = ctx.socket(zmq.DEALER)
    for tid in io_threads:
        _fifo(priority, tid)
    sock.connect(endpoint)
    sock.send_multipart([b"", b"hello"])
    lat = []
    for _ in range(n):
        data = sock.recv_multipart()[-1]
        lat.append(time.monotonic_ns() - int.from_bytes(data[:8], "little"))
    out.put(lat)
    sock.close(0)
    ctx.term()


def _dgram_sender(sock: socket.socket, n: int, priority: int | None) -> None:
    _fifo(priority)
    _paced(n, sock.send)


def _dgram_receiver(sock: socket.socket, n: int, priority: int | None, out) -> None:
    _fifo(priority)
    lat = []
    for _ in range(n):
        data = sock.recv(256)
        lat.append(time.monotonic_ns() - int.from_bytes(data[:8], "little"))
    out.put(lat)


def measure(transport: str, n: int, fifo: bool) -> np.ndarray:
    """One-way latencies (µs) of ``n`` paced messages over ``transport``."""
    send_prio, recv_prio = (81, 80) if fifo else (None, None)
    out = mp.Queue()
    if transport == "zeromq":
        with socket.socket() as s:  # a free loopback port
            s.bind(("127.0.0.1", 0))
            endpoint = f"tcp://127.0.0.1:{s.getsockname()[1]}"
        sender = mp.Process(target=_zmq_sender, args=(endpoint, n, send_prio))
        receiver = mp.Process(target=_zmq_receiver, args=(endpoint, n, recv_prio, out))
    else:
        a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        sender = mp.Process(target=_dgram_sender, args=(a, n, send_prio))
        receiver = mp.Process(target=_dgram_receiver, args=(b, n, recv_prio, out))
    sender.start()
    receiver.start()
    lat = np.array(out.get(timeout=60 + n * 0.002)) / 1e3
    sender.join()
    receiver.join()
    return lat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5000, help="messages per transport (default 5000)")
    ap.add_argument("--fifo", action="store_true", help="sender SCHED_FIFO 81, receiver (and its I/O thread) 80")
    args = ap.parse_args()
    print(f"# one-way latency, µs, {args.n} messages at 1 kHz, {os.cpu_count()} CPUs, "
          f"{'SCHED_FIFO' if args.fifo else 'default scheduler'}")
    print("| transport | p50 | p99 | p99.9 | max |")
    print("| --- | ---: | ---: | ---: | ---: |")
    for transport in ("zeromq", "datagram"):
        lat = measure(transport, args.n, args.fifo)
        p50, p99, p999 = np.percentile(lat, [50, 99, 99.9])
        print(f"| {transport} | {p50:.1f} | {p99:.1f} | {p999:.1f} | {lat.max():.1f} |")


if __name__ == "__main__":
    main()
