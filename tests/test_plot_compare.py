"""Overlaid runs: panels, labels from what differs, the shared reference, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from hil.results.plots import compare_figure, load_run, plot_compare
from hil.results.plots.compare_figure import run_labels
from tests.test_plot_synthetic import AMP, make_run


def labels_of(ax):
    return [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def panel(fig, key):
    (ax,) = [a for a in fig.axes if a.get_label() == key]
    return ax


@pytest.fixture(scope="module")
def three(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmp")
    return [load_run(make_run(root, "a", controller="dabsmc")),
            load_run(make_run(root, "b", controller="smc", ctrl=())),
            load_run(make_run(root, "c", controller="pid", ctrl=("windup_hold",),
                              metrics={"rmse": 0.0102, "max_abs_error": 0.02}))]


def test_labels_say_what_differs_and_the_title_what_is_shared(three):
    labels, common = run_labels(three)
    assert labels == ["DAB-SMC (thesis estimators)", "SMC (thesis estimators)", "PID (thesis estimators)"]
    assert common == ["5/3-way proportional valve", "9 kg", "sine 80 mm, 0.5 Hz"]


def test_labels_fall_back_to_other_config_keys_then_names(tmp_path):
    a = load_run(make_run(tmp_path, "kp75", gains={"kp": 75.0}))
    b = load_run(make_run(tmp_path, "kp30", gains={"kp": 30.0}))
    assert run_labels([a, b])[0] == ["gains.kp=75", "gains.kp=30"]
    c = load_run(make_run(tmp_path, "same", dirname="rep1"))
    d = load_run(make_run(tmp_path, "same", dirname="rep2"))
    assert run_labels([c, d])[0] == ["rep1", "rep2"]
    # different laws: their gains are not compared (each law has its own)
    g = load_run(make_run(tmp_path, "pid", controller="pid", gains={"kp": 75.0}))
    h = load_run(make_run(tmp_path, "smc", controller="smc", gains={"lambda": 10.0}))
    assert run_labels([g, h])[0] == ["PID (thesis estimators)", "SMC (thesis estimators)"]
    many = [load_run(make_run(tmp_path, f"m{i}", gains={k: float(i) for k in "abcde"})) for i in (1, 2)]
    assert run_labels(many)[0] == ["gains.a=1, gains.b=1, gains.c=1, +2 more", "gains.a=2, gains.b=2, gains.c=2, +2 more"]
    e = load_run(make_run(tmp_path, "seeded", seed=1, dirname="s1"))
    f = load_run(make_run(tmp_path, "seeded", seed=2, dirname="s2"))
    assert run_labels([e, f])[0] == ["seed=1", "seed=2"]


def test_a_stopped_run_is_marked(tmp_path):
    a = load_run(make_run(tmp_path, "ok", valves="5/3"))
    b = load_run(make_run(tmp_path, "bad", valves="3/2", n=800, exit_reason="safety stop: position"))
    labels, _ = run_labels([a, b])
    assert labels[1] == "two 3/2-way PWM valves [stopped at 0.80 s]"


def test_panels_lines_and_friction_estimates(three):
    fig = compare_figure(three)
    assert [ax.get_label() for ax in fig.axes] == ["position", "error", "control", "friction"]
    pos = panel(fig, "position")
    # one reference for all (they share it), one line per run with its RMSE
    t = " (thesis estimators)"
    assert labels_of(pos) == [f"DAB-SMC{t} (RMSE 1.94 mm)", f"SMC{t} (RMSE 1.94 mm)", f"PID{t} (RMSE 10.2 mm)",
                              "reference $x_d$"]
    ref = [ln for ln in pos.get_lines() if ln.get_label() == "reference $x_d$"][0]
    assert np.max(ref.get_ydata()) == pytest.approx(1e3 * AMP["cylinder"], rel=1e-3)
    assert labels_of(panel(fig, "error")) == [f"DAB-SMC{t}", f"SMC{t}", f"PID{t}"]
    # only the DAB-SMC run logged a friction estimate
    assert labels_of(panel(fig, "friction")) == [f"DAB-SMC{t}"]
    assert panel(fig, "friction").get_ylabel() == "friction estimate $\\hat F_f$ (N)"
    assert panel(fig, "control").get_xlabel() == "" and panel(fig, "friction").get_xlabel() == "time (s)"
    assert [t.get_text() for t in fig.texts][:2] == ["Comparison of 3 runs",
                                                    "5/3-way proportional valve · 9 kg · sine 80 mm, 0.5 Hz"]


def test_no_friction_panel_without_estimates(three):
    fig = compare_figure(three[1:])
    assert [ax.get_label() for ax in fig.axes] == ["position", "error", "control"]


def test_different_references_are_drawn_per_run(tmp_path):
    a = load_run(make_run(tmp_path, "sine"))
    b = load_run(make_run(tmp_path, "steps", reference="multistep", n=4000))
    fig = compare_figure([a, b])
    pos = panel(fig, "position")
    assert "reference $x_d$" not in labels_of(pos)
    dashed = [ln for ln in pos.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 2


def test_explicit_labels_and_refusals(three, tmp_path):
    fig = compare_figure(three[:2], labels=["with observer", "without"])
    assert labels_of(panel(fig, "error")) == ["with observer", "without"]
    with pytest.raises(ValueError, match="2 labels for 3 runs"):
        compare_figure(three, labels=["x", "y"])
    with pytest.raises(ValueError, match="at least two"):
        compare_figure(three[:1])
    pam = load_run(make_run(tmp_path, "pam", actuator="muscles"))
    with pytest.raises(ValueError, match="different actuators"):
        compare_figure([three[0], pam])


def test_plot_compare_writes_the_file(three, tmp_path):
    out = plot_compare([r.path for r in three[:2]], tmp_path / "c.svg", window=(0.5, 1.5))
    text = out.read_text()
    assert "Comparison of 2 runs" in text
    assert "DAB-SMC (thesis estimators) (RMSE 1.94 mm)" in text
