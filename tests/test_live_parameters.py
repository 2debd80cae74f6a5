"""Live parameters: checked as at load, applied between two ticks, logged, refused with a reason.

The unit tests drive :class:`hil.remote.live_parameters.LiveParameters` against a real loop's
parts; the end-to-end test changes a gain of a real-time run on a rigsim process with
``hil ctl set`` from another process and reads the change back from the log.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drivers.fake import FakeDriver
from hil.errors import ConfigError
from hil.log import read_log
from hil.remote.live_parameters import LiveParameters, not_live_reason
from hil.runtime.assembly import assemble, load_experiment
from hil.runtime.clocks import make_clock
from hil.runtime.loop import Loop
from tests.conftest import ROOT
from tests.test_control_e2e import ctl, wait_until_serving
from tests.test_control_fakes import free_port, run_operated

PID_CFG = ROOT / "configs" / "cylinder-pid-sine.yaml"
DAB_CFG = ROOT / "configs" / "cylinder-dabsmc-sine.yaml"


def live_for(path, **overrides):
    cfg = load_experiment(path, overrides={"driver.endpoint": "inproc://", **overrides})
    parts = assemble(cfg)
    driver = FakeDriver.for_rig(parts.rig, lambda t: (0.0, 4e5, 4e5), metres_per_rad=1 / parts.truth.coordinate_scale)
    loop = Loop(driver=driver, clock=make_clock("lockstep", parts.dt), chain=parts.chain, reference=parts.reference, controller=parts.controller,
                actuation=parts.actuation, limits=parts.limits, recorder=None, n_ticks=parts.n_ticks, dt=parts.dt,
                u_max=parts.ctx.u_max)
    return LiveParameters(cfg, loop), loop


def test_a_gain_change_keeps_the_laws_state_and_applies_from_the_next_tick():
    live, loop = live_for(PID_CFG)
    loop.controller.integral = 0.25
    plan = live.plan({"controller.gains.kp": 70})
    assert loop.controller.kp == 75.0  # checking changes nothing
    first = live.apply(plan, 99)
    assert first == 100
    assert (loop.controller.kp, loop.controller.ki, loop.controller.kd) == (70.0, 0.1, 3.0)
    assert loop.controller.integral == 0.25
    assert live.applied == [{"tick": 100, "t": 0.1, "key": "controller.gains.kp", "old": 75.0, "new": 70.0}]
    assert live.get("controller.gains.kp") == (70.0, None)


def test_the_stability_condition_refuses_gains_as_at_load():
    live, loop = live_for(DAB_CFG)
    with pytest.raises(ConfigError) as err:
        live.plan({"controller.gains.k3": 1e-4, "controller.gains.Gamma2": 0.0})
    assert err.value.path == "controller.gains" and "stability condition" in err.value.message
    assert loop.controller.k3 == 100.0
    # a stable change goes through, and reaches the friction observer's adaptation gains
    live.apply(live.plan({"controller.gains.k1": 70, "controller.gains.gamma0": 1e-4}), 10)
    assert loop.controller.k1 == 70.0 and loop.controller.observer.gamma0 == 1e-4


@pytest.mark.parametrize("key, value, path, words", [
    ("controller.gains.kp", "fast", "controller.gains.kp", "number"),
    ("controller.gains.kp", -1, "controller.gains.kp", ">= 0"),
    ("controller.gains.kq", 1, "controller.gains.kq", "unknown gain"),
    ("controller.kind", "./evil.py:Law", "controller.kind", "chooses which code runs"),
    ("loop.rate_hz", 500, "loop.rate_hz", "fixed when the run starts"),
    ("reference.frequency_hz", 0, "reference.frequency_hz", "greater than 0"),
    ("rig.limits.position", [-0.5, 0.5], "rig.limits.position", "only tighten"),
    ("rig.limits.pressure_max_pa", 9e5, "rig.limits.pressure_max_pa", "only tighten"),
    ("rig.limits.command_v", 3, "rig.limits.command_v", "rig file"),
])
def test_refused_changes_name_the_key_and_the_reason(key, value, path, words):
    live, loop = live_for(PID_CFG)
    with pytest.raises(ConfigError) as err:
        live.plan({key: value})
    assert err.value.path == path and words in err.value.message, str(err.value)


@pytest.mark.parametrize("changes, path", [
    ({"reference.amplitude": 0.2}, "reference.amplitude"),  # ±0.2 m beyond the ±0.145 m limits
    ({"reference.offset": 0.1}, "reference.amplitude"),  # 0.1 + 0.1 m
    ({"reference.offset": 0.3}, "reference.offset"),
    ({"rig.limits.position": [-0.08, 0.08]}, "rig.limits.position"),  # tighter than the 0.1 m sine
])
def test_a_live_reference_must_stay_inside_the_limits_as_at_load(changes, path):
    live, loop = live_for(PID_CFG)
    with pytest.raises(ConfigError) as err:
        live.plan(changes)
    assert err.value.path == path and "outside the position limits" in err.value.message, str(err.value)
    assert live.version == 0


def test_a_set_is_all_or_nothing():
    live, loop = live_for(PID_CFG)
    with pytest.raises(ConfigError):
        live.plan({"controller.gains.kp": 60, "controller.kind": "smc"})
    assert loop.controller.kp == 75.0 and live.version == 0
    stale = live.plan({"controller.gains.kd": 2})
    live.apply(live.plan({"controller.gains.kp": 60}), 5)
    with pytest.raises(ConfigError, match="send it again"):
        live.apply(stale, 6)  # checked against values that are no longer live
    assert loop.controller.kd == 3.0


def test_limits_tighten_and_a_new_frequency_keeps_the_sine_continuous():
    live, loop = live_for(PID_CFG)
    lo, hi = loop.limits.x_lo, loop.limits.x_hi
    # the 0.1 m sine would leave limits of ±0.0725 m: it shrinks in the same set
    live.apply(live.plan({"rig.limits.position": [lo / 2, hi / 2], "rig.limits.pressure_max_pa": 6e5,
                          "reference.amplitude": 0.05}), 0)
    assert (loop.limits.x_lo, loop.limits.x_hi, loop.limits.p_max) == (lo / 2, hi / 2, 6e5)
    k = 2345
    before = loop.reference.at(loop.reference_time(k + 1))
    live.apply(live.plan({"reference.frequency_hz": 0.2}), k)
    after = loop.reference.at(loop.reference_time(k + 1))
    assert after.x == pytest.approx(before.x, abs=1e-12)
    assert after.dx == pytest.approx(2.0 * before.dx, rel=1e-9)  # same phase, twice the rate
    assert loop.reference.frequency_hz == 0.2
    later = loop.reference.at(loop.reference_time(k + 1) + 2.5)  # half a period of 0.2 Hz on
    assert later.x == pytest.approx(-before.x, abs=1e-12)


def test_keys_that_can_change_live():
    assert not_live_reason("controller.gains.k1") is None
    assert not_live_reason("reference.amplitude") is None
    assert "code" in not_live_reason("controller.kind")
    assert "structure" in not_live_reason("controller.options.observer")


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_hil_ctl_set_changes_the_logged_gain_of_a_real_run_from_the_next_tick(tmp_path, mode):
    """A PID run on a rigsim process (lockstep over its socket, or real time paced by its
    datagram stream; at most 60 s, ended by a remote stop); `hil ctl set` from another process
    while it goes. In real time late ticks are counted, not a stop: this test is about the change."""
    endpoint = f"tcp://127.0.0.1:{free_port()}"
    cfg = load_experiment(PID_CFG, overrides={"loop.duration_s": 60.0, "driver.mode": mode,
                                              "loop.timing.overrun_policy": "count",
                                              "monitor.control": endpoint})
    out: dict = {}

    def operator():
        wait_until_serving(endpoint)
        out["refused"] = ctl(endpoint, "set", "controller.gains.kp=70", "controller.kind=smc")
        out["set"] = ctl(endpoint, "set", "controller.gains.kp=70", "--json")
        out["get"] = ctl(endpoint, "get", "controller.gains.kp", "--json")

    result = run_operated(cfg, tmp_path / "run", operator, endpoint)
    assert out["refused"].returncode == 1 and "controller.kind" in out["refused"].stdout
    assert "chooses which code runs" in out["refused"].stdout
    assert out["set"].returncode == 0, out["set"].stdout + out["set"].stderr
    reply = json.loads(out["set"].stdout)
    first = reply["tick"]
    assert reply["changes"] == [{"key": "controller.gains.kp", "old": 75.0, "new": 70.0}]
    assert json.loads(out["get"].stdout)["value"] == 70.0
    assert result.exit_code == 0 and result.summary["exit_reason"] == "stopped remotely"
    assert result.summary["mode"] == mode
    assert result.summary["parameters"]["changes"] == [
        {"tick": first, "t": pytest.approx(first * 1e-3), "key": "controller.gains.kp", "old": 75.0, "new": 70.0}]
    log = read_log(tmp_path / "run")
    (event,) = [e for e in log.events if e.kind == "set"]
    assert event.tick == first and event.fields == {"key": "controller.gains.kp", "old": 75.0, "new": 70.0}
    # the law's P term over its error is K_p: 75 up to the tick before, 70 from that tick on
    tick = log.tick
    p, e = log.columns["ctrl/p"], log.columns["ctrl/e"]
    seen = np.abs(e) > 1e-9
    kp = np.divide(p, e, out=np.full_like(p, math.nan), where=seen)
    before, after = seen & (tick < first), seen & (tick >= first)
    assert before.sum() > 100 and after.sum() > 100
    np.testing.assert_allclose(kp[before], 75.0, rtol=1e-12)
    np.testing.assert_allclose(kp[after], 70.0, rtol=1e-12)
