"""The run figure and the internals figure: panels, data in display units, labels, title, files.

The synthetic runs (tests/test_plot_synthetic.py) have signals of known amplitude, so each
panel's data range in mm, degrees, kPa, N or V is known independently of the plotting code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgb
from matplotlib.patches import Rectangle
from PIL import Image

from hil.results.plots import PANELS, internals_figure, load_run, plot_run, render_run, run_figure, save_figure
from hil.results.plots.style import COLORS
from tests.test_plot_synthetic import AMP, BRISTLE_M, ERR_AMP, FRICTION, LOAD_AMP, P1, P2, U_AMP, make_run

G = 9.81


def axes_by(fig, key):
    return [ax for ax in fig.axes if ax.get_label() == key]


def one(fig, key):
    found = axes_by(fig, key)
    assert len(found) == 1, f"expected one {key!r} panel, found {len(found)}"
    return found[0]


def line(ax, label):
    for ln in ax.get_lines():
        if ln.get_label() == label:
            return ln
    raise AssertionError(f"no line {label!r} in panel {ax.get_label()!r}: "
                         f"{[ln.get_label() for ln in ax.get_lines()]}")


def yrange(ln):
    y = np.asarray(ln.get_ydata(), dtype=float)
    return float(np.nanmin(y)), float(np.nanmax(y))


def texts(fig):
    return [t.get_text() for t in fig.texts]


@pytest.fixture(scope="module")
def cyl(tmp_path_factory):
    # 10 s at 1 kHz: long enough that every line is min/max-decimated for drawing
    return load_run(make_run(tmp_path_factory.mktemp("cyl"), "cyl-run", controller="dabsmc",
                             load_mass=16.0, model_load_mass=9.0, n=10_000,
                             ctrl=("e1", "Ff_hat", "z0", "z1", "sigma0")))


@pytest.fixture(scope="module")
def cyl_fig(cyl):
    return run_figure(cyl)


def test_all_nine_panels_are_there_in_the_thesis_order(cyl_fig):
    labels = [ax.get_label() for ax in cyl_fig.axes]
    assert labels == list(PANELS)
    titles = {ax.get_label(): ax.get_title(loc="left") for ax in cyl_fig.axes}
    assert titles["position"] == "Position vs reference"
    assert titles["pressure"] == "Chamber pressures"
    assert titles["friction"] == "Friction vs velocity"
    assert titles["valves"] == "Valve command"


def test_axis_labels_carry_display_units(cyl_fig):
    y = {ax.get_label(): ax.get_ylabel() for ax in cyl_fig.axes}
    assert y["position"] == "position (mm)"
    assert y["velocity"] == "velocity (mm/s)"
    assert y["error"].endswith("(mm)")
    assert y["pressure"] == "pressure, absolute (kPa)"
    assert y["load"] == "load force (N)"
    assert y["friction"].endswith("(N)")
    assert y["reference"].endswith("(mm)")
    assert y["control"].endswith("(V)")
    assert y["valves"].endswith("(V)")
    assert one(cyl_fig, "friction").get_xlabel() == "velocity (mm/s)"
    # time is labelled under each column's last time panel; the panels above share that axis
    labelled = {ax.get_label() for ax in cyl_fig.axes if ax.get_xlabel() == "time (s)"}
    assert labelled == {"error", "reference", "control", "valves"}
    pos = one(cyl_fig, "position")
    assert pos.get_shared_x_axes().joined(pos, one(cyl_fig, "reference"))
    assert not any(lbl.get_visible() for lbl in pos.get_xticklabels())


def test_position_and_error_are_in_millimetres(cyl_fig):
    pos = one(cyl_fig, "position")
    lo, hi = yrange(line(pos, "reference $x_d$"))
    # x_d = 0.08 m·sin(πt) over 2 s: ±80 mm
    assert (lo, hi) == (pytest.approx(-1e3 * AMP["cylinder"], rel=1e-3), pytest.approx(1e3 * AMP["cylinder"], rel=1e-3))
    lo, hi = yrange(line(one(cyl_fig, "error"), "measured"))
    assert hi == pytest.approx(1e3 * ERR_AMP, rel=1e-3) and lo == pytest.approx(-1e3 * ERR_AMP, rel=1e-3)


def test_pressures_are_in_kilopascal(cyl_fig):
    ax = one(cyl_fig, "pressure")
    assert yrange(line(ax, "$P_1$")) == (pytest.approx((P1[0] - P1[1]) / 1e3, rel=1e-3),
                                         pytest.approx((P1[0] + P1[1]) / 1e3, rel=1e-3))
    assert yrange(line(ax, "$P_2$")) == (pytest.approx((P2[0] + P2[1]) / 1e3, rel=1e-3),
                                         pytest.approx((P2[0] - P2[1]) / 1e3, rel=1e-3))
    assert yrange(line(ax, "supply $P_s$")) == (pytest.approx(600.0), pytest.approx(600.0))


def test_control_shows_law_output_applied_command_and_limits(cyl_fig):
    ax = one(cyl_fig, "control")
    assert yrange(line(ax, "law output $u$")) == (pytest.approx(-U_AMP, rel=1e-3), pytest.approx(U_AMP, rel=1e-3))
    assert yrange(line(ax, "applied")) == (pytest.approx(-5.0), pytest.approx(5.0))
    flat = [ln for ln in ax.get_lines() if len(ln.get_ydata()) == 2 and np.ptp(ln.get_ydata()) == 0]
    limits = sorted(float(ln.get_ydata()[0]) for ln in flat)
    assert limits == [-5.0, 5.0]


def test_valve_panel_shows_the_channel_volts(cyl_fig):
    ax = one(cyl_fig, "valves")
    lo, hi = yrange(line(ax, "valve1/command_v"))
    # 5/3 valve: 5 V centre + saturated command -> 0 .. 10 V
    assert (lo, hi) == (pytest.approx(0.0), pytest.approx(10.0))


def test_external_load_from_the_truth(cyl_fig):
    ln = line(one(cyl_fig, "load"), "$F_L$, emulator truth")
    assert yrange(ln) == (pytest.approx(-LOAD_AMP, rel=1e-3), pytest.approx(LOAD_AMP, rel=1e-3))


def test_friction_panel_has_truth_estimate_and_the_model_curve(cyl, cyl_fig):
    ax = one(cyl_fig, "friction")
    truth = line(ax, "emulator truth")
    est = line(ax, "estimate Ff_hat")
    model = line(ax, "model, steady sliding")
    v = cyl.col("true/v")
    assert np.nanmax(truth.get_xdata()) == pytest.approx(1e3 * v.max())
    f_true = FRICTION[0] * np.tanh(v / 0.01) + FRICTION[1] * v
    assert np.nanmax(truth.get_ydata()) == pytest.approx(f_true.max())
    assert np.nanmax(est.get_ydata()) == pytest.approx(0.9 * f_true.max())
    # the nominal LuGre curve: odd in v, opposing the motion, and above F_c at the largest |v|
    mv, mf = np.asarray(model.get_xdata()), np.asarray(model.get_ydata())
    assert mv.min() == pytest.approx(1e3 * v.min()) and mv.max() == pytest.approx(1e3 * v.max())
    assert np.all(mf[mv > 1.0] > 0) and np.all(mf[mv < -1.0] < 0)


def test_title_area_names_run_law_valves_load_and_metrics(cyl_fig):
    t = texts(cyl_fig)
    assert t[0] == "cyl-run"
    assert "DAB-SMC" in t[1] and "5/3-way proportional valve" in t[1]
    assert "16 kg (model 9 kg)" in t[1] and "sine 80 mm, 0.5 Hz" in t[1]
    assert "RMSE 1.94 mm" in t[2] and "max |e| 5.10 mm" in t[2]
    assert "SSE" not in t[2]  # a sine run has none


def test_multistep_run_shades_five_hold_windows_and_shows_sse(tmp_path):
    run = load_run(make_run(tmp_path, "steps", reference="multistep", n=20000,
                            metrics={"rmse": 0.00111, "max_abs_error": 0.01, "sse": 0.00053}))
    fig = run_figure(run)
    spans = [p for p in one(fig, "error").patches if isinstance(p, (Rectangle,))] + \
        [c for c in one(fig, "error").collections if isinstance(c, PolyCollection)]
    assert len(spans) == 5
    assert "SSE 0.530 mm" in texts(fig)[2]
    assert "multistep 80 mm" in texts(fig)[1]


def test_muscles_are_in_degrees_and_newton_metres(tmp_path):
    fig = run_figure(load_run(make_run(tmp_path, "pam", actuator="muscles", load_mass=2.2,
                                       metrics={"rmse": math.radians(0.09), "max_abs_error": 0.01})))
    pos = one(fig, "position")
    assert pos.get_ylabel() == "position (deg)"
    lo, hi = yrange(line(pos, "reference $x_d$"))
    assert hi == pytest.approx(math.degrees(AMP["muscles"]), rel=1e-3)
    assert one(fig, "velocity").get_ylabel() == "velocity (deg/s)"
    assert one(fig, "load").get_ylabel() == "load torque (N·m)"
    assert one(fig, "pressure").get_title(loc="left") == "Muscle pressures"
    assert "RMSE 0.0900 deg" in texts(fig)[2]


def test_hardware_run_takes_the_load_from_the_nominal_model(tmp_path):
    run = load_run(make_run(tmp_path, "hw", truth=False, ctrl=()))
    fig = run_figure(run)
    ln = line(one(fig, "load"), "$F_L$, nominal model at measured $x$")
    x = np.asarray(ln.get_xdata())
    f = np.asarray(ln.get_ydata())
    pos = np.interp(x, run.t, run.col("x"))
    # the beam's load pulls back towards x = 0 and never exceeds the mass's weight
    assert np.all(f * pos <= 1e-9)
    assert 0.0 < np.abs(f).max() <= 9.0 * G
    assert [ln.get_label() for ln in one(fig, "velocity").get_lines()] == ["reference", "estimate"]
    # no truth and no estimate: the friction panel still has the model's curve
    assert [ln.get_label() for ln in one(fig, "friction").get_lines()][0] == "model, steady sliding"


def test_every_valve_of_a_pwm_circuit_gets_an_axes(tmp_path):
    fig = run_figure(load_run(make_run(tmp_path, "pwm", valves="2/2")))
    valves = axes_by(fig, "valves")
    assert [ln.get_label() for ax in valves for ln in ax.get_lines()] == [f"valve{i}/command_v" for i in range(1, 5)]
    for ax in valves:
        assert yrange(ax.get_lines()[0]) == (pytest.approx(0.0), pytest.approx(10.0))
    assert valves[0].get_title(loc="left") == "Valve commands"


def test_a_stopped_run_says_so_in_the_title(tmp_path):
    fig = run_figure(load_run(make_run(tmp_path, "stopped", exit_reason="safety stop: position outside")))
    assert "ended: safety stop: position outside" in texts(fig)[2]


def test_time_window(cyl):
    fig = run_figure(cyl, window=(0.5, 1.25))
    pos = one(fig, "position")
    assert pos.get_xlim() == pytest.approx((0.5, 1.25), abs=1e-3)
    x = line(pos, "measured $x$").get_xdata()
    assert x.min() >= 0.5 and x.max() <= 1.25
    with pytest.raises(ValueError, match="holds no samples"):
        run_figure(cyl, window=(50.0, 60.0))


def test_a_run_without_ticks_is_refused_by_name(tmp_path):
    run = load_run(make_run(tmp_path, "empty", n=0, summary=False))
    with pytest.raises(ValueError, match="'empty'.*logged no ticks"):
        run_figure(run)
    assert internals_figure(run) is None


def test_internals_figure_has_a_panel_per_internal_or_group_and_overlays_the_truth(cyl):
    fig = internals_figure(cyl)
    assert [ax.get_label() for ax in fig.axes] == ["ctrl/e1", "ctrl/Ff_hat", "ctrl/z0+z1", "ctrl/sigma0"]
    assert one(fig, "ctrl/e1").get_ylabel() == "e1 (mm)"
    assert yrange(one(fig, "ctrl/e1").get_lines()[0]) == (pytest.approx(-1e3), pytest.approx(1e3))  # cos, m -> mm
    ff = one(fig, "ctrl/Ff_hat")
    assert ff.get_ylabel() == "Ff_hat (N)" and ff.get_title(loc="left") == "Ff_hat: friction estimate"
    assert [ln.get_label() for ln in ff.get_lines()] == ["controller", "emulator truth"]
    est, truth = (yrange(ln) for ln in ff.get_lines())
    assert est[1] == pytest.approx(0.9 * truth[1])
    z = one(fig, "ctrl/z0+z1")
    # both observer states of the one contact against the plant's one bristle state, in mm
    assert [ln.get_label() for ln in z.get_lines()] == ["z0", "z1", "emulator truth"]
    assert z.get_ylabel() == "z0, z1 (mm)"
    assert yrange(z.get_lines()[2])[1] == pytest.approx(1e3 * BRISTLE_M, rel=1e-2)
    assert yrange(z.get_lines()[1])[1] == pytest.approx(1.1e3 * BRISTLE_M, rel=1e-2)
    assert one(fig, "ctrl/sigma0").get_ylabel() == "sigma0 (N/m)"
    assert "DAB-SMC (thesis estimators) internals" in texts(fig)[0]  # the synthetic run has the default regressions


def test_pid_internals_group_the_terms_and_draw_the_flag(tmp_path):
    fig = internals_figure(load_run(make_run(tmp_path, "pid", ctrl=("p", "i", "d", "windup_hold"))))
    assert [ax.get_label() for ax in fig.axes] == ["ctrl/p+i+d", "ctrl/windup_hold"]
    assert one(fig, "ctrl/p+i+d").get_ylabel() == "p, i, d (V)"
    flag = one(fig, "ctrl/windup_hold")
    assert flag.get_ylabel() == "flag (0/1)" and flag.get_ylim() == pytest.approx((-0.1, 1.1))
    # the flag is set where |u| = 6·|sin| exceeds 5 V
    assert yrange(flag.get_lines()[0]) == (0.0, 1.0)


def test_undeclared_internal_says_its_unit_is_unknown(tmp_path):
    fig = internals_figure(load_run(make_run(tmp_path, "odd", ctrl=("mystery",))))
    assert one(fig, "ctrl/mystery").get_ylabel() == "mystery (unit not declared)"


def test_no_internals_figure_without_internals(tmp_path):
    assert internals_figure(load_run(make_run(tmp_path, "bare", ctrl=()))) is None


def test_png_has_the_size_and_the_colours_of_the_series(cyl_fig, tmp_path):
    out = save_figure(cyl_fig, tmp_path / "fig.png")
    with Image.open(out) as img:
        assert img.size == (15 * 110, 10 * 110)
        rgb = np.asarray(img.convert("RGB")).reshape(-1, 3).astype(int)
    for name in ("measured", "true", "chamber2", "command", "reference"):
        target = np.array([round(255 * c) for c in to_rgb(COLORS[name])])
        close = np.abs(rgb - target).sum(axis=1) <= 24
        assert close.sum() > 50, f"the {name} colour {COLORS[name]} is missing from the PNG"


def test_svg_keeps_titles_and_labels_as_text(cyl_fig, tmp_path):
    text = save_figure(cyl_fig, tmp_path / "fig.svg").read_text()
    for s in ("Position vs reference", "position (mm)", "pressure, absolute (kPa)", "cyl-run", "Friction vs velocity"):
        assert s in text


def test_pdf_and_bad_suffix(cyl_fig, tmp_path):
    assert save_figure(cyl_fig, tmp_path / "fig.pdf").read_bytes()[:5] == b"%PDF-"
    with pytest.raises(ValueError, match="suffix"):
        save_figure(cyl_fig, tmp_path / "fig.jpg")


def test_plot_run_writes_both_figures_into_the_run_directory(tmp_path):
    d = make_run(tmp_path, "files")
    assert plot_run(d) == d / "plot.png"
    assert (d / "plot-internals.png").is_file()
    written = render_run(d, tmp_path / "out" / "f.svg", internals=False)
    assert written == [tmp_path / "out" / "f.svg"]
    assert not (tmp_path / "out" / "f-internals.svg").exists()
