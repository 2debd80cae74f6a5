"""Message types of the rigsim board protocol, shared by ``rigsim`` and ``drivers.emulator``.

The protocol itself (operations, fields, semantics, errors) is specified in
``docs/rigsim-protocol.md``; this module holds its constants and the codecs, so both sides use
one definition. Messages are msgpack maps (:mod:`hil.wire.msgpack_maps`) with string keys.
"""

from __future__ import annotations

from typing import Any, Mapping

from hil.wire import msgpack_maps
from hil.wire.channels import EncoderSample, InputSample
from hil.wire.msgpack_maps import pack, unpack

__all__ = [
    "PROTOCOL_VERSION",
    "OPS",
    "SAMPLE_OP",
    "ERR_BAD_MESSAGE",
    "ERR_BAD_VERSION",
    "ERR_UNKNOWN_OP",
    "ERR_BAD_ARGS",
    "ERR_OUT_OF_ORDER",
    "ERR_WRONG_MODE",
    "ERR_UNKNOWN_CHANNEL",
    "ERR_CONFIG",
    "ERR_INTERNAL",
    "pack",
    "unpack",
    "request",
    "error_reply",
    "sample_to_wire",
    "sample_from_wire",
    "sample_push",
    "stamp_sent",
    "boot_id",
    "describe",
]

PROTOCOL_VERSION = 2

#: every operation a client may send
OPS = ("hello", "configure", "reset", "start", "read", "step", "write", "safe", "status", "bye")

#: ``op`` of the messages a real-time server pushes to the client that started its stream
SAMPLE_OP = "sample"

ERR_BAD_MESSAGE = "bad_message"  # not msgpack, not a map, more than one frame
ERR_BAD_VERSION = "bad_version"  # "v" missing or not the server's version
ERR_UNKNOWN_OP = "unknown_op"
ERR_BAD_ARGS = "bad_args"  # a field is missing or has the wrong type/value
ERR_OUT_OF_ORDER = "out_of_order"  # a lockstep step for a tick that is not the board's current tick
ERR_WRONG_MODE = "wrong_mode"  # e.g. step in real-time mode, start in lockstep
ERR_UNKNOWN_CHANNEL = "unknown_channel"
ERR_CONFIG = "config"  # configure with an invalid rig override
ERR_INTERNAL = "internal"  # the server caught an unexpected exception; it keeps serving


#: a pushed sample's ``sent_ns`` until it is sent: the largest uint64, so that msgpack packs the
#: field (the message's last) in 9 bytes, 0xcf and 8 of value, and the sender can stamp the
#: instant it sends the message in place, without packing the message again
SENT_PLACEHOLDER = 2**64 - 1


def sample_push(wire: Mapping[str, Any]) -> bytes:
    """The pushed message of one sample (``wire``: :func:`sample_to_wire`'s map), its ``sent_ns``
    still to be stamped (:func:`stamp_sent`)."""
    data = pack({"v": PROTOCOL_VERSION, "op": SAMPLE_OP, "sample": wire, "sent_ns": SENT_PLACEHOLDER})
    assert data[-9] == 0xCF, "sent_ns must be the last field, a uint64"
    return data


def stamp_sent(message: bytes, sent_ns: int) -> bytes:
    """A :func:`sample_push` message with ``sent_ns`` (monotonic ns, the sender's clock) set."""
    return message[:-8] + sent_ns.to_bytes(8, "big")


def request(op: str, **fields: Any) -> dict:
    msg = {"v": PROTOCOL_VERSION, "op": op}
    msg.update(fields)
    return msg


def error_reply(code: str, message: str, **extra: Any) -> dict:
    return msgpack_maps.error_reply(PROTOCOL_VERSION, code, message, **extra)


def sample_to_wire(s: InputSample, truth: bool = False) -> dict:
    """An InputSample as the plain map the protocol carries."""
    d = {
        "tick": s.tick,
        "t": s.board_time_s,
        "analog": dict(s.analog),
        "enc": {n: [e.counts, e.since_edge_s, e.interval_s, e.direction] for n, e in s.encoders.items()},
    }
    if truth and s.truth is not None:
        d["truth"] = dict(s.truth)
    return d


def sample_from_wire(d: Mapping, sampled_ns: int | None = None, sent_ns: int | None = None) -> InputSample:
    """Inverse of :func:`sample_to_wire` (``sampled_ns``, ``sent_ns``: the sample instant and when
    the board sent it, on the host's clock, when the caller knows them); raises KeyError,
    TypeError or ValueError on a bad map."""
    enc = {}
    for name, e in d["enc"].items():
        counts, since, interval, direction = e
        enc[str(name)] = EncoderSample(int(counts), float(since), float(interval), int(direction))
    truth = d.get("truth")
    return InputSample(
        tick=int(d["tick"]),
        board_time_s=float(d["t"]),
        analog={str(k): float(v) for k, v in d["analog"].items()},
        encoders=enc,
        truth={str(k): float(v) for k, v in truth.items()} if truth is not None else None,
        sampled_ns=sampled_ns,
        sent_ns=sent_ns,
    )


def boot_id() -> str:
    """This machine's boot identifier (Linux; empty elsewhere), sent in the ``hello`` reply:
    processes that report the same one share the monotonic clock, so the server's sample
    stamps (``mono_ns``) are host times for the client."""
    try:
        with open("/proc/sys/kernel/random/boot_id") as f:
            return f.read().strip()
    except OSError:
        return ""


def describe(msg: Mapping | None) -> str:
    """A short human description of a received message, for 'last received' in link errors."""
    if msg is None:
        return "nothing"
    if not msg.get("ok", True):
        err = msg.get("error", {})
        return f"error reply {err.get('code')!r}: {err.get('message')}"
    if "sample" in msg and isinstance(msg["sample"], Mapping):
        s = msg["sample"]
        return f"{msg.get('op', 'reply')} reply with sample tick {s.get('tick')} (t={s.get('t')!r} s)"
    return f"{msg.get('op', 'reply')} reply"
