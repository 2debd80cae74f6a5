"""Experiment configs: the shipped ones validate; bad ones fail naming key, expectation and value."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.cli import main as hil_main
from hil.config.experiment_config import json_schema, resolve_config
from hil.runtime.assembly import check_config, load_experiment as load_config
from hil.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = sorted(p for p in (ROOT / "configs").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_shipped_configs_validate(path):
    cfg = load_config(path)
    assert cfg.name == path.stem


def base() -> dict:
    return {"name": "t", "rig": {"actuator": "cylinder"}, "controller": {"kind": "pid"}}


def err(data: dict, *sets: str) -> str:
    """The error of the schema or of the assembly's checks, as ``hil validate`` reports it."""
    with pytest.raises(ConfigError) as exc:
        check_config(resolve_config(data, sets=sets))
    return str(exc.value)


def test_required_keys_exist_with_their_defaults():
    cfg = resolve_config(base())
    assert cfg.seed == 0 and cfg.loop.rate_hz == 1000 and cfg.loop.duration_s == 20
    assert cfg.driver.kind == "spawn" and cfg.driver.mode == "lockstep"
    assert cfg.reference.kind == "sine" and cfg.reference.amplitude == 0.1 and cfg.reference.frequency_hz == 0.1
    assert cfg.rig.valves is None and cfg.controller.model.load_mass is None
    # the rig's load is what the controller believes unless told otherwise
    assert cfg.load_rig().load_mass == 9.0


def test_unknown_key_names_path_and_allowed_keys():
    msg = err({**base(), "loop": {"rate_hz": 1000, "duraton_s": 3}})
    assert "loop.duraton_s: unknown key" in msg and "duration_s" in msg


def test_bad_literal_names_allowed_values_and_value():
    msg = err(base(), "driver.mode=fast")
    assert "driver.mode" in msg and "'lockstep' or 'realtime'" in msg and "'fast'" in msg


def test_bad_number_names_constraint_and_value():
    msg = err(base(), "loop.duration_s=-3")
    assert "loop.duration_s: input should be greater than 0, got -3" in msg


def test_gain_errors_name_controller_gains_key():
    msg = err(base(), "controller.gains.kp=fast")
    assert "controller.gains.kp" in msg and "'fast'" in msg
    msg = err(base(), "controller.gains.kq=1")
    assert "controller.gains.kq: unknown gain" in msg and "kp" in msg


def test_unknown_controller_lists_allowed_kinds():
    msg = err(base(), "controller.kind=lqr")
    assert "controller.kind" in msg and "pid" in msg and "package.module:Class" in msg


def test_rate_must_match_the_board():
    msg = err(base(), "loop.rate_hz=500")
    assert "loop.rate_hz" in msg and "1000" in msg


def test_plant_override_errors_name_the_path():
    msg = err(base(), "rig.plant.cylinder.M_pp=3")
    assert "rig.plant.cylinder.M_pp" in msg


def test_the_old_driver_keys_point_to_the_endpoint():
    for old in ("driver.kind=serial", "driver.transport=inproc"):
        msg = err(base(), old)
        assert "driver.endpoint" in msg and "spawn://" in msg and "tcp://HOST:PORT" in msg


@pytest.mark.parametrize("endpoint", ["foo", "tcp://host", "http://x:1", "spawn://elsewhere", "", "COM"])
def test_a_bad_endpoint_names_the_key_and_the_allowed_forms(endpoint):
    msg = err(base(), f"driver.endpoint='{endpoint}'")
    assert "driver.endpoint" in msg and "inproc://" in msg and "pyserial URL" in msg and repr(endpoint) in msg




@pytest.mark.parametrize("endpoint, kind, driver", [
    ("spawn://", "spawn", "EmulatorDriver"), ("inproc://", "inproc", "EmulatorDriver"),
    ("tcp://127.0.0.1:5555", "rigsim", "EmulatorDriver"), ("ipc:///tmp/rigsim.sock", "rigsim", "EmulatorDriver"),
    ("/dev/ttyACM0", "serial", "SerialDAQDriver"), ("COM3", "serial", "SerialDAQDriver"),
    ("socket://board:7000", "serial", "SerialDAQDriver"), ("loop://", "serial", "SerialDAQDriver"),
])
def test_the_endpoint_picks_the_driver(endpoint, kind, driver):
    cfg = resolve_config(base(), sets=[f"driver.endpoint={endpoint}"])
    assert cfg.driver.kind == kind
    drv = check_config(cfg).make_driver()  # made, not opened
    assert type(drv).__name__ == driver and drv.endpoint == endpoint


def test_set_creates_nested_keys_and_parses_yaml_values():
    cfg = resolve_config(base(), sets=["rig.load_mass=16", "controller.model.load_mass=9", "reference.kind=multistep"])
    assert cfg.rig.load_mass == 16.0 and cfg.controller.model.load_mass == 9.0
    assert cfg.reference.kind == "multistep"
    assert "expects key.path=value" in err(base(), "seed")


def test_yaml_syntax_error_names_line(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: x\nrig: {actuator: cylinder\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert "bad.yaml" in str(exc.value) and "line" in str(exc.value)


def test_json_schema_is_complete_and_shipped_copy_is_current():
    schema = json_schema()
    props = schema["properties"]
    for key in ("name", "seed", "rig", "controller", "reference", "loop", "driver", "monitor"):
        assert key in props
    shipped = ROOT / "configs" / "experiment.schema.json"
    assert json.loads(shipped.read_text()) == json.loads(json.dumps(schema)), \
        "regenerate with: hil schema -o configs/experiment.schema.json"


def test_validate_command_exit_codes(tmp_path, capsys):
    good = ROOT / "configs" / "cylinder-pid-sine.yaml"
    assert hil_main(["validate", str(good)]) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\ncontroller: {kind: pid, gains: {kp: -1, kd: 3, ki: 0.1}}\nloop: {rate_hz: 1000, duration_s: 0}\n")
    assert hil_main(["validate", str(bad)]) == 2
    out = capsys.readouterr().err
    assert "loop.duration_s" in out and "bad.yaml" in out


def test_controller_options_are_checked_at_load():
    msg = err({**base(), "controller": {"kind": "pid", "options": {"observer": True}}})
    assert "controller.options" in msg and "no options" in msg
    msg = err({**base(), "controller": {"kind": "dabsmc", "options": {"observr": True}}})
    assert "controller.options.observr" in msg
