"""Hostile and careless config input: every refusal is exit 2 and one line naming the key.

Property-based (Hypothesis): mutated configs, random ``--set`` items and random file bytes through
the real ``hil validate`` command line; then the input classes one by one (non-finite and absurd
numbers, text encodings, nesting, sizes) and the values that are valid numbers but cannot work on
the rig (with the physical reason in the message).
"""

from __future__ import annotations

import copy
import json
import math
import re
import time

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from hil.cli import main as hil_main
from hil.config.experiment_config import read_config
from hil.config.validation import MAX_DEPTH, MAX_FILE_BYTES, MAX_NODES
from tests.conftest import ROOT

CONFIG = ROOT / "configs" / "cylinder-pid-sine.yaml"
PWM_CONFIG = ROOT / "configs" / "cylinder-dabsmc-pwm32-sine.yaml"
MUSCLES = ROOT / "configs" / "muscles-dabsmc-sine.yaml"
DABSMC = ROOT / "configs" / "cylinder-dabsmc-sine.yaml"
#: the resolved config (every default filled in) as plain data: the keys a mutation may hit
RESOLVED = json.loads(read_config(CONFIG).model_dump_json())
#: a key path as error messages print it (``loop.timing.spin_us:``)
KEY = re.compile(r"(?:^|: )([A-Za-z_][\w/]*(?:\.[\w/\-]+)*|--set|--out):")


def leaf_paths(data, prefix=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from leaf_paths(v, prefix + (k,))
    yield prefix


PATHS = [p for p in leaf_paths(RESOLVED) if p]

HOSTILE = st.one_of(
    st.sampled_from([math.inf, -math.inf, math.nan, 1e308, -1e308, 1e-308, 0, -1, 0.0, 2**64, -(2**63), 10**30,
                     True, None, "", "nan", ".inf", "x" * 10_000, [], {}, [1] * 1000, {"a": {"b": {"c": 1}}},
                     "../../etc/passwd", "\x00\x01", "é" * 50, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=30),
    st.lists(st.floats(allow_nan=True), max_size=5),
)


def validate(capsys, *args) -> tuple[int, str]:
    """``hil validate ARGS`` in this process: (exit code, stderr). A traceback fails the test."""
    capsys.readouterr()
    code = hil_main(["validate", *map(str, args)])
    return code, capsys.readouterr().err


def assert_refused(code: int, err: str, key: str | None = None) -> str:
    """Exit 2, one line on stderr, starting 'hil: error:' and naming a key (``key`` if given)."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hil: error: "), err
    assert len(lines[0]) < 4000, f"{len(lines[0])} characters: an error must not echo its input"
    if key is not None:
        assert f"{key}:" in lines[0], lines[0]
    return lines[0]


def set_in(data: dict, path: tuple, value) -> None:
    for k in path[:-1]:
        data = data[k]
    data[path[-1]] = value


# -- properties ------------------------------------------------------------------------------

@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(PATHS), value=HOSTILE)
def test_a_mutated_config_is_accepted_or_refused_by_key_quickly(tmp_path, capsys, path, value):
    data = copy.deepcopy(RESOLVED)
    set_in(data, path, value)
    f = tmp_path / "mutated.yaml"
    f.write_text(yaml.safe_dump(data, allow_unicode=True))
    t0 = time.monotonic()
    code, err = validate(capsys, f)
    assert time.monotonic() - t0 < 10.0, "validation must not take long, whatever the input"
    assert code in (0, 2), err
    if code == 2:
        line = assert_refused(code, err)
        # the key named is the mutated one, a key inside it, or the section that holds it
        dotted = ".".join(map(str, path))
        named = KEY.findall(line)
        assert any(dotted.startswith(n) or n.startswith(dotted) for n in named), (dotted, line)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.text(alphabet="abcxyz._-0123456789", min_size=0, max_size=60), raw=st.text(max_size=200))
@example(key="0", raw="0b_")  # PyYAML's binary-int pattern that its own int() then refuses
@example(key="seed", raw="0b_")
def test_random_set_items_are_accepted_or_refused_in_one_line(capsys, key, raw):
    code, err = validate(capsys, CONFIG, f"--set={key}={raw}")
    assert code in (0, 2), err
    if code == 2:
        assert_refused(code, err)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=3000))
def test_random_bytes_as_a_config_file_are_refused_in_one_line(tmp_path, capsys, data):
    f = tmp_path / "bytes.yaml"
    f.write_bytes(data)
    code, err = validate(capsys, f)
    assert code == 2, err  # no random byte string is a valid experiment (it has no name)
    assert_refused(code, err)


def test_a_value_yaml_takes_for_a_number_and_cannot_convert_is_refused_by_file(tmp_path, capsys):
    f = tmp_path / "binary.yaml"
    f.write_text("name: binary\nseed: 0b_\n")
    code, err = validate(capsys, f)
    assert "looks like a number" in assert_refused(code, err)


def test_after_the_fuzzing_a_good_config_still_validates(capsys):
    code, err = validate(capsys, CONFIG)
    assert code == 0, err


# -- the classes of the issue, one by one ----------------------------------------------------

@pytest.mark.parametrize("key, value", [
    ("loop.duration_s", ".inf"), ("loop.duration_s", "1e308"), ("loop.rate_hz", ".inf"), ("loop.rate_hz", "1e308"),
    ("loop.rate_hz", "1e-300"), ("driver.timeout_s", "1e308"), ("driver.timeout_s", ".nan"),
    ("pwm.frequency_hz", "1e308"), ("pwm.frequency_hz", ".inf"), ("loop.timing.spin_us", "1e308"),
    ("loop.timing.timer_slack_ns", "99999999999999999999"), ("loop.timing.overrun_threshold_us", ".inf"),
    ("controller.gains.kp", ".inf"), ("controller.gains.kp", ".nan"), ("rig.p0", ".inf"), ("rig.p0", ".nan"),
    ("rig.load_mass", "1e308"), ("reference.frequency_hz", ".inf"), ("reference.amplitude", ".nan"),
    ("seed", "-1"), ("seed", "99999999999999999999999"), ("rig.plant.gas.P_s", ".inf"),
])
def test_non_finite_and_absurd_numbers_are_refused_by_key(capsys, key, value):
    assert_refused(*validate(capsys, CONFIG, "--set", f"{key}={value}"), key=key)


@pytest.mark.parametrize("make, what", [
    (lambda: bytes(range(256)) * 4, "not a UTF-8"),
    (lambda: "name: caf\xe9\n".encode("latin-1"), "not a UTF-8"),
    (lambda: b"name: x\x00\n", "not a UTF-8"),
    (lambda: b"\xff\xfe\x00", "not a UTF-8"),
], ids=["binary", "latin-1", "nul", "truncated-utf-16"])
def test_files_that_are_not_text_are_refused_in_one_line(tmp_path, capsys, make, what):
    f = tmp_path / "c.yaml"
    f.write_bytes(make())
    line = assert_refused(*validate(capsys, f))
    assert what in line and str(f) in line


@pytest.mark.parametrize("encoding", ["utf-16", "utf-8-sig"])
def test_a_config_with_a_byte_order_mark_is_read(tmp_path, capsys, encoding):
    f = tmp_path / "bom.yaml"
    f.write_bytes(CONFIG.read_text().encode(encoding))
    code, err = validate(capsys, f)
    assert code == 0, err


@pytest.mark.parametrize("text", [
    "name: x\nrig: " + "[" * 600 + "]" * 600 + "\n",
    "name: x\n" + "".join("  " * i + f"k{i}:\n" for i in range(600)),
    "name: x\nrig: " + "{a: " * 200 + "1" + "}" * 200 + "\n",
], ids=["flow-lists", "block-maps", "flow-maps"])
def test_deep_nesting_is_refused_quickly(tmp_path, capsys, text):
    f = tmp_path / "deep.yaml"
    f.write_text(text)
    t0 = time.monotonic()
    line = assert_refused(*validate(capsys, f))
    assert time.monotonic() - t0 < 5.0
    assert f"{MAX_DEPTH} levels" in line or "flow level" in line


def test_a_set_path_of_twenty_thousand_parts_is_refused(capsys):
    line = assert_refused(*validate(capsys, CONFIG, "--set", ".".join(["a"] * 20_000) + "=1"), key="--set")
    assert "at most 16 parts" in line


def test_a_hundred_thousand_unknown_keys_are_refused_quickly_without_echoing_them(tmp_path, capsys):
    f = tmp_path / "keys.yaml"
    f.write_text("name: x\n" + "".join(f"k{i}: 1\n" for i in range(100_000)))
    t0 = time.monotonic()
    line = assert_refused(*validate(capsys, f))
    assert time.monotonic() - t0 < 10.0
    assert f"more than {MAX_NODES} values" in line or f"larger than {MAX_FILE_BYTES >> 20} MiB" in line


def test_forty_thousand_unknown_keys_list_ten_and_count_the_rest(tmp_path, capsys):
    f = tmp_path / "keys.yaml"
    f.write_text("name: x\n" + "".join(f"k{i}: 1\n" for i in range(40_000)))
    t0 = time.monotonic()
    line = assert_refused(*validate(capsys, f), key="k0")
    assert time.monotonic() - t0 < 10.0
    assert "and 39990 more" in line and "k20:" not in line


def test_a_million_element_list_is_refused_quickly(tmp_path, capsys):
    f = tmp_path / "list.yaml"
    f.write_text("name: x\nreference: {kind: table, t: [" + ",".join(["1"] * 1_000_000) + "]}\n")
    t0 = time.monotonic()
    line = assert_refused(*validate(capsys, f))
    assert time.monotonic() - t0 < 5.0 and "larger than 1 MiB" in line


def test_an_alias_bomb_is_refused_before_it_expands(tmp_path, capsys):
    lines = ['name: x', 'a: &a ["x","x","x","x","x","x","x","x","x"]']
    for prev, cur in zip("abcdefg", "bcdefgh"):
        lines.append(f"{cur}: &{cur} [{', '.join(['*' + prev] * 9)}]")
    f = tmp_path / "bomb.yaml"
    f.write_text("\n".join(lines) + "\n")
    t0 = time.monotonic()
    line = assert_refused(*validate(capsys, f))
    assert time.monotonic() - t0 < 5.0 and f"more than {MAX_NODES} values" in line


def test_a_huge_run_name_is_refused_by_key(capsys):
    assert_refused(*validate(capsys, CONFIG, "--set", "name=" + "a" * 1_000_000), key="name")


# -- valid numbers that cannot work: refused at load, with the physical reason --------------

@pytest.mark.parametrize("config, sets, key, reason", [
    (CONFIG, ["reference.amplitude=0.2"], "reference.amplitude", "outside the position limits [-0.145, 0.145] m"),
    (CONFIG, ["reference.amplitude=0.1", "reference.offset=0.1"], "reference.amplitude", "reaches 0.2 m"),
    (CONFIG, ["reference.offset=0.2"], "reference.offset", "the stroke ends at ±0.1515 m"),
    (CONFIG, ["reference.kind=multistep", "reference.amplitude=-0.3"], "reference.amplitude", "reaches -0.3 m"),
    (MUSCLES, ["reference.amplitude=0.25"], "reference.amplitude", "rotation range ends at ±0.2 rad"),
    (CONFIG, ["reference.frequency_hz=600"], "reference.frequency_hz", "cannot represent a faster sine"),
    (CONFIG, ["rig.p0=1e9"], "rig.p0", "fill from the supply (600000 Pa)"),
    (CONFIG, ["rig.p0=5e4"], "rig.p0", "vent to the atmosphere (100000 Pa)"),
    (PWM_CONFIG, ["pwm.frequency_hz=100"], "pwm.frequency_hz", "tau = 18.9 ms needs at least tau"),
    (PWM_CONFIG, ["pwm.frequency_hz=300"], "pwm.frequency_hz", "whole number"),
    (PWM_CONFIG, ["pwm.on_v=7"], "pwm.on_v", "outside the channel's range [0, 10] V"),
    (CONFIG, ["loop.timing.cpu_affinity=[4095]"], "loop.timing.cpu_affinity", "not available on this machine"),
    (CONFIG, ["driver.endpoint=tcp://10.1.2.3:5555"], "driver.keys", "not on loopback"),
    (CONFIG, ["driver.keys=/nonexistent"], "driver.keys", "CURVE keys are for the tcp:// endpoint"),
    (CONFIG, ["driver.endpoint=tcp://127.0.0.1:5555", "driver.keys=/nonexistent"], "driver.keys", "not found"),
    (CONFIG, ["monitor.control=tcp://0.0.0.0:9873", "monitor.keys=/nonexistent"], "monitor.keys",
     "is not a directory"),
    (CONFIG, ["monitor.telemetry=tcp://0.0.0.0:9872"], "monitor.telemetry", "needs CURVE keys"),
    (DABSMC, ["controller.gains.Gamma1=1e308"], "controller.gains", "Q has entries beyond floating point"),
])
def test_values_that_cannot_work_are_refused_with_the_reason(capsys, config, sets, key, reason):
    args = [a for s in sets for a in ("--set", s)]
    line = assert_refused(*validate(capsys, config, *args), key=key)
    assert reason in line, line


def test_a_zero_load_is_a_rig_without_external_mass_and_stays_valid(capsys):
    # the beam, piston and rod (6 kg) still move: M = M_p + m_L > 0 (spec/plant.md); a run completes
    code, err = validate(capsys, CONFIG, "--set", "rig.load_mass=0")
    assert code == 0, err
    assert_refused(*validate(capsys, CONFIG, "--set", "rig.load_mass=-1"), key="rig.load_mass")


def test_a_friction_model_that_cannot_be_imported_or_called_is_a_config_error(capsys, tmp_path, monkeypatch):
    line = assert_refused(*validate(capsys, CONFIG, "--set", "rig.plant.friction.model=no_such_module:f"),
                          key="rig.plant.friction.model")
    assert "cannot import 'no_such_module'" in line
    (tmp_path / "badfric.py").write_text("def fric(v, z, f_applied, extra):\n    return 0.0, 0.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    line = assert_refused(*validate(capsys, CONFIG, "--set", "rig.plant.friction.model=badfric:fric"),
                          key="rig.plant.friction.model")
    assert "must return (force, dz_dt)" in line
