"""The run log: exact round trip, metadata, events, determinism, overflow and error paths."""

from __future__ import annotations

import datetime as dt
import threading
import time

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

import hil
from hil.log import LogError, LogOverflowError, RunLog, read_log
from hil.log.layout import ros_field_name

COLUMNS = ["t", "x_ref", "x", "v_est", "p1", "p2", "u", "valve1/command_v", "valve2/command_v", "ctrl/z0", "ctrl/obs/s"]
TIMING = ["compute_s", "period_error_s"]


def awkward_values(n_rows: int, n_cols: int, seed: int = 0) -> np.ndarray:
    """Doubles that text or float32 round trips would damage: NaN with a payload, ±inf,
    -0.0, subnormals, extremes, and random bit patterns that are finite."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 2**63, size=(n_rows, n_cols), dtype=np.uint64)
    values = bits.view(np.float64).copy()
    values[~np.isfinite(values)] = 1.0
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308, 1e-310])
    payload_nan = np.frombuffer(bytes.fromhex("0100000000f8ff7f"), dtype="<f8")[0]
    special = np.append(special, payload_nan)
    for i, s in enumerate(special):
        values[(7 * i + 3) % n_rows, i % n_cols] = s
    return values


def write_log(path, values, *, ticks=None, timing=None, events=(), **kw):
    ticks = range(len(values)) if ticks is None else ticks
    kw.setdefault("metadata", {"config": "rig: cylinder\n", "seed": 42})
    with RunLog(path, columns=COLUMNS, timing_columns=TIMING if timing is not None else (), **kw) as log:
        for i, k in enumerate(ticks):
            log.record(k, tuple(values[i].tolist()))
            if timing is not None:
                log.record_timing(k, tuple(timing[i].tolist()))
        for e in events:
            log.event(*e)
    return path


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def test_round_trip_is_bit_exact(tmp_path):
    values = awkward_values(2500, len(COLUMNS))
    timing = awkward_values(2500, len(TIMING), seed=1)
    path = write_log(tmp_path / "log.mcap", values, timing=timing)
    data = read_log(path)
    assert not data.truncated
    assert list(data.columns) == COLUMNS
    np.testing.assert_array_equal(data.tick, np.arange(2500))
    np.testing.assert_array_equal(data.timing_tick, np.arange(2500))
    for j, name in enumerate(COLUMNS):
        np.testing.assert_array_equal(bits(data.columns[name]), bits(values[:, j]), err_msg=name)
    for j, name in enumerate(TIMING):
        np.testing.assert_array_equal(bits(data.timing[name]), bits(timing[:, j]), err_msg=name)


@pytest.mark.parametrize("kind", ["list", "ndarray", "generator"])
def test_values_other_than_tuples_are_copied(tmp_path, kind):
    row = np.zeros(len(COLUMNS))
    with RunLog(tmp_path / "log.mcap", columns=COLUMNS, metadata={}) as log:
        for k in range(250):
            row[:] = k + np.arange(len(COLUMNS)) / 16
            arg = {"list": row.tolist(), "ndarray": row, "generator": (v for v in row)}[kind]
            log.record(k, arg)
            row[:] = -1.0  # the caller reuses its buffer: the log must hold the value at call time
    data = read_log(tmp_path / "log.mcap")
    assert data.columns["x_ref"].tolist() == [k + 1 / 16 for k in range(250)]


def test_metadata_config_version_seed(tmp_path):
    config = {"experiment": "cylinder-pid-sine", "controller": {"gains": {"kp": 120.0}}, "duration_s": 20}
    before = dt.datetime.now(dt.timezone.utc)
    with RunLog(
        tmp_path / "log.mcap",
        columns=COLUMNS,
        metadata={"config": config, "seed": 1234, "mode": "lockstep", "rig": {"actuator": "cylinder"}},
        period_s=0.002,
    ) as log:
        log.record(0, (0.0,) * len(COLUMNS))
    data = read_log(tmp_path)  # a run directory works too
    assert data.config == config
    assert yaml.safe_load(data.config_text) == config
    assert data.version == hil.__version__
    assert data.seed == 1234
    assert data.period_s == 0.002
    assert data.metadata["mode"] == "lockstep" and data.metadata["rig"] == {"actuator": "cylinder"}
    assert data.metadata["columns"] == COLUMNS
    started = dt.datetime.fromisoformat(data.metadata["start_wall_time"])
    assert before - dt.timedelta(seconds=1) <= started <= dt.datetime.now(dt.timezone.utc)
    assert data.metadata["start_wall_time_ns"] == pytest.approx(started.timestamp() * 1e9, abs=2e3)


def test_config_text_is_kept_verbatim(tmp_path):
    text = "# resolved\nrig: cylinder\ncontroller: {kind: pid, gains: {kp: 1.5e2}}\n"
    with RunLog(tmp_path / "log.mcap", columns=["x"], metadata={"config": text, "seed": None}):
        pass
    data = read_log(tmp_path / "log.mcap")
    assert data.config_text == text and data.seed is None and len(data) == 0


def test_summary_and_writer_stats(tmp_path):
    log = RunLog(tmp_path / "log.mcap", columns=["x"], metadata={})
    log.start()
    for k in range(1234):
        log.record(k, (float(k),))
    log.close(summary={"stop_reason": "duration reached", "rmse_m": 1.25e-4, "overruns": 0})
    log.close()  # idempotent
    data = read_log(tmp_path / "log.mcap")
    assert data.summary == {"stop_reason": "duration reached", "rmse_m": 1.25e-4, "overruns": 0}
    stats = data.log_stats
    assert (stats["ticks"], stats["first_tick"], stats["last_tick"], stats["dropped"]) == (1234, 0, 1233, 0)
    assert data.dropped == 0


def test_events(tmp_path):
    log = RunLog(tmp_path / "log.mcap", columns=["x"], metadata={})
    log.start()
    log.event(0, "start", "run started", mode="lockstep", seed=3)
    for k in range(300):
        log.record(k, (0.0,))
    other = threading.Thread(target=log.event, args=(120, "remote", "stop requested"), kwargs={"by": "ctl"})
    other.start()
    other.join()
    log.event(299, "fault", "controller output is NaN", u=float("nan"), limit=np.float64(5.0))
    log.event(250, "stop", "Ctrl-C", level="warning")
    log.close()
    events = read_log(tmp_path / "log.mcap").events
    assert [(e.tick, e.kind, e.level) for e in events] == [
        (0, "start", "info"),
        (120, "remote", "info"),
        (250, "stop", "warning"),
        (299, "fault", "error"),
    ]
    assert events[0].fields == {"mode": "lockstep", "seed": 3}
    assert events[3].text == "controller output is NaN"
    assert events[3].fields == {"u": "nan", "limit": 5.0}
    assert events[3].t == pytest.approx(0.299)
    with pytest.raises(ValueError):
        RunLog(tmp_path / "b.mcap", columns=["x"], metadata={}).event(0, "x", "y", level="loud")


def test_identical_records_give_identical_signal_data(tmp_path):
    values = awkward_values(1500, len(COLUMNS), seed=5)
    rng = np.random.default_rng()
    a = write_log(tmp_path / "a.mcap", values, timing=rng.random((1500, 2)))
    time.sleep(0.01)
    b = write_log(tmp_path / "b.mcap", values, timing=rng.random((1500, 2)), flush_interval_s=0.011)
    da, db = read_log(a), read_log(b)
    assert da.metadata["start_wall_time_ns"] != db.metadata["start_wall_time_ns"]
    assert not np.array_equal(da.timing["compute_s"], db.timing["compute_s"])
    for name in COLUMNS:
        np.testing.assert_array_equal(bits(da.columns[name]), bits(db.columns[name]))

    def signal_messages(path):
        with open(path, "rb") as f:
            return [(m.log_time, m.publish_time, m.sequence, m.data)
                    for _, _, m in make_reader(f).iter_messages(topics=["/signals"])]

    # the messages themselves, not only their decoding, are the same bytes
    assert signal_messages(a) == signal_messages(b)


def test_file_is_valid_indexed_mcap(tmp_path):
    values = awkward_values(3000, len(COLUMNS), seed=2)
    path = write_log(tmp_path / "log.mcap", values, timing=np.ones((3000, 2)), flush_interval_s=0.005,
                     events=[(0, "start", "go")])
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.channel_message_counts == {1: 3000, 2: 3000, 3: 1}
    assert summary.statistics.message_start_time == 0
    assert summary.statistics.message_end_time == 2999 * 1_000_000
    assert {c.topic: c.message_encoding for c in summary.channels.values()} == {
        "/signals": "cdr", "/timing": "cdr", "/events": "json"}
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count >= 1
    with open(path, "rb") as f:  # data-section, chunk and summary CRCs all check out
        records = list(StreamReader(f, validate_crcs=True).records)
    assert sum(type(r).__name__ == "Message" for r in records) == 6001


def test_ros2_decoder_sees_the_same_values(tmp_path):
    """The official ROS 2 decoder (strict ROS 2 naming rules) reads our schemas and payloads."""
    decoder = pytest.importorskip("mcap_ros2.decoder")
    cols = ["t", "valve1/command_v", "ctrl/z0", "F_ext", "ctrl/obs/2nd"]
    with RunLog(tmp_path / "log.mcap", columns=cols, metadata={}) as log:
        for k in range(5):
            log.record(k, (k * 1e-3, -k / 3, k * 7.0, float("nan") if k == 2 else k / 9, 1e-300 * k))
    with open(tmp_path / "log.mcap", "rb") as f:
        msgs = [m for _, _, _, m in make_reader(f, decoder_factories=[decoder.DecoderFactory()])
                .iter_decoded_messages(topics=["/signals"])]
    assert [m.tick for m in msgs] == [0, 1, 2, 3, 4]
    assert [m.valve1.command_v for m in msgs] == [-k / 3 for k in range(5)]
    assert [m.ctrl.obs.f_2nd for m in msgs] == [1e-300 * k for k in range(5)]
    assert np.isnan(msgs[2].f_ext) and msgs[3].f_ext == 3 / 9


def test_ros_field_names():
    assert ros_field_name("command_v") == "command_v"
    assert ros_field_name("F_ext") == "f_ext"
    assert ros_field_name("2nd") == "f_2nd"
    assert ros_field_name("p[1] (Pa)") == "p_1_pa"
    assert ros_field_name("__") == "f"


@pytest.mark.parametrize(
    "columns, culprit",
    [
        (["ctrl", "ctrl/z0"], "ctrl"),
        (["ctrl/z0", "ctrl"], "ctrl"),
        (["F", "f"], "'f'"),
        (["x", "x"], "'x'"),
        (["tick"], "tick"),
        (["a//b"], "empty path segment"),
        ([], "at least one column"),
    ],
)
def test_column_names_that_cannot_coexist(tmp_path, columns, culprit):
    with pytest.raises(ValueError) as exc:
        RunLog(tmp_path / "log.mcap", columns=columns, metadata={})
    assert culprit in str(exc.value)


def test_misuse_is_reported(tmp_path):
    log = RunLog(tmp_path / "log.mcap", columns=["x", "y"], metadata={})
    with pytest.raises(ValueError, match="expected 2 values, got 3"):
        log.record(0, (1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="without timing_columns"):
        log.record_timing(0, ())
    with pytest.raises(ValueError, match="reserved"):
        RunLog(tmp_path / "b.mcap", columns=["x"], metadata={"period_s": 1})
    log.close()
    with pytest.raises(LogError, match="after close"):
        log.record(1, (1.0, 2.0))
    with pytest.raises(LogError, match="after close"):
        log.event(1, "x", "y")


def test_drop_policy_counts_and_reports(tmp_path):
    # The writer is not started yet, so the one-batch queue is full after the first batch.
    log = RunLog(tmp_path / "log.mcap", columns=["x"], metadata={}, batch_ticks=100,
                 queue_ticks=100, overflow="drop")
    for k in range(1000):
        log.record(k, (float(k),))
    assert log.dropped == 900
    log.start()
    deadline = time.monotonic() + 5
    while not log._queue.empty() and time.monotonic() < deadline:
        time.sleep(0.005)
    for k in range(1000, 1100):
        log.record(k, (float(k),))
    log.close()
    data = read_log(tmp_path / "log.mcap")
    np.testing.assert_array_equal(data.tick, np.r_[0:100, 1000:1100])
    assert data.columns["x"].tolist() == [float(k) for k in data.tick]
    assert data.dropped == 900 and data.log_stats["dropped"] == 900
    (overflow,) = [e for e in data.events if e.kind == "log_overflow"]
    assert overflow.level == "warning" and overflow.tick == 100
    assert overflow.fields == {"stream": "signals", "dropped": 900, "first_tick": 100, "last_tick": 999}


def test_a_writer_idle_before_the_first_tick_does_not_make_it_hand_over(tmp_path):
    """The writer starts before the warm-up; its flush requests while the loop holds no rows must
    not make tick 0 hand over a batch of one (a queue put and a thread wake-up inside tick 0)."""
    log = RunLog(tmp_path / "log.mcap", columns=["x"], metadata={}, batch_ticks=100, flush_interval_s=0.01)
    log.start()
    time.sleep(0.1)  # several flush intervals with nothing recorded
    log.record(0, (0.0,))
    handed_over = not log._queue.empty() or not log._sig_ticks
    deadline = time.monotonic() + 5  # once the loop holds rows, partial batches are asked for again
    while not log._want_sig and time.monotonic() < deadline:
        time.sleep(0.002)
    log.record(1, (1.0,))
    later = not log._sig_ticks
    log.close()
    assert not handed_over
    assert later  # tick 1 came after a request: both rows handed over in one batch
    assert read_log(tmp_path / "log.mcap").tick.tolist() == [0, 1]


def test_block_policy_raises_after_the_bound(tmp_path):
    log = RunLog(tmp_path / "log.mcap", columns=["x"], metadata={}, batch_ticks=10,
                 queue_ticks=10, overflow="block", block_timeout_s=0.05)
    for k in range(10):
        log.record(k, (1.0,))
    t0 = time.monotonic()
    with pytest.raises(LogOverflowError, match="fell behind"):
        for k in range(10, 20):
            log.record(k, (1.0,))
    assert 0.05 <= time.monotonic() - t0 < 1.0
    log.close()
    data = read_log(tmp_path / "log.mcap")
    assert len(data) == 10 and data.dropped == 10
    assert [e.kind for e in data.events] == ["log_overflow"]


def test_writer_failure_reaches_the_loop(tmp_path):
    log = RunLog(tmp_path / "log.mcap", columns=["x"], metadata={}, batch_ticks=10)
    log.start()
    log.record(0, ("not a number",))
    with pytest.raises(LogError, match="must be numbers"):
        deadline = time.monotonic() + 5
        k = 1
        while time.monotonic() < deadline:
            log.record(k, (1.0,))
            k += 1
            time.sleep(0.0005)
    with pytest.raises(LogError, match="writer failed"):
        log.close()


def test_bad_arguments(tmp_path):
    for kw in ({"period_s": 0}, {"flush_interval_s": 0}, {"batch_ticks": 0}, {"overflow": "wait"},
               {"compression": "gzip"}, {"batch_ticks": 100, "queue_ticks": 10}):
        with pytest.raises(ValueError):
            RunLog(tmp_path / "log.mcap", columns=["x"], metadata={}, **kw)
    with pytest.raises(LogError, match="cannot create the log: No such file or directory"):
        RunLog(tmp_path / "missing" / "log.mcap", columns=["x"], metadata={})


@pytest.mark.parametrize("compression", ["none", "zstd", "lz4"])
def test_compressions(tmp_path, compression):
    values = awkward_values(400, len(COLUMNS))
    path = write_log(tmp_path / "log.mcap", values, compression=compression)
    data = read_log(path)
    np.testing.assert_array_equal(bits(data.columns["ctrl/obs/s"]), bits(values[:, -1]))


def test_the_flush_follows_the_loops_hand_over_not_the_timer(tmp_path):
    """Asked for its partial batches, the loop hands them over at its next record; the writer
    flushes then (in the loop's idle time), without waiting for the flush to fall due. The
    schedule's clock is frozen just inside the request window, so only the hand-over can flush."""
    now = [0.0]
    log = RunLog(tmp_path / "log.mcap", columns=["x"], timing_columns=["pe"], metadata={},
                 batch_ticks=100, flush_interval_s=0.05, monotonic=lambda: now[0])
    log.start()
    log.record(0, (0.0,))
    log.record_timing(0, (1.0,))
    now[0] = 0.05 - 0.001  # due in 1 ms, and the clock stays here: the timer never flushes
    deadline = time.monotonic() + 5
    while not (log._want_sig and log._want_tim) and time.monotonic() < deadline:
        time.sleep(0.001)
    assert log._want_sig and log._want_tim
    log.record(1, (1.0,))  # the signals' partial batch: not all that was asked for, no flush yet
    time.sleep(0.05)
    chunks_after_one = log._stats["chunks"]
    log.record_timing(1, (2.0,))  # the last one asked for: the writer flushes now
    while log._stats["chunks"] == 0 and time.monotonic() < deadline:
        time.sleep(0.001)
    chunks_after_both = log._stats["chunks"]
    log.close()
    assert chunks_after_one == 0
    assert chunks_after_both == 1
    data = read_log(tmp_path / "log.mcap")
    assert data.tick.tolist() == [0, 1]
