"""hil plot from the command line, and the run figure of a real (short) emulator run."""

from __future__ import annotations

import argparse

import pytest

from hil.cli import main as hil_main
from hil.cli import plot as cli
from hil.results.plots import PANELS, load_run, run_figure
from tests.test_plot_synthetic import make_run
from tests.test_report import ROWS, write_campaign


def test_plot_one_run_to_its_directory(tmp_path, capsys):
    d = make_run(tmp_path, "one")
    assert hil_main(["plot", str(d)]) == 0
    assert capsys.readouterr().out.split() == [str(d / "plot.png"), str(d / "plot-internals.png")]


def test_output_file_sets_the_format_and_window_and_no_internals(tmp_path, capsys):
    d = make_run(tmp_path, "one")
    out = tmp_path / "figs" / "run.svg"
    assert hil_main(["plot", str(d), "-o", str(out), "--window", "0.5:1", "--no-internals"]) == 0
    assert capsys.readouterr().out.split() == [str(out)]
    assert out.read_text().lstrip().startswith("<?xml")


def test_default_format_and_several_runs(tmp_path, capsys):
    a, b = make_run(tmp_path, "a", ctrl=()), make_run(tmp_path, "b", ctrl=())
    assert hil_main(["plot", str(a), str(b), "--format", "pdf"]) == 0
    assert capsys.readouterr().out.split() == [str(a / "plot.pdf"), str(b / "plot.pdf")]


def test_compare(tmp_path, capsys, monkeypatch):
    a, b = make_run(tmp_path, "a"), make_run(tmp_path, "b", controller="smc")
    monkeypatch.chdir(tmp_path)
    assert hil_main(["plot", "--compare", str(a), str(b), "--label", "A", "--label", "B"]) == 0
    assert capsys.readouterr().out.split() == ["compare.png"]
    assert (tmp_path / "compare.png").is_file()


def test_campaign_directory(tmp_path, capsys):
    d = write_campaign(tmp_path, ROWS)
    assert hil_main(["plot", str(d)]) == 0
    assert capsys.readouterr().out.split() == [str(d / "campaign.png")]


@pytest.mark.parametrize("argv, message", [
    (["--compare", "{a}"], "at least two runs"),
    (["{a}", "{b}", "-o", "x.png"], "-o names one file"),
    (["{a}", "--label", "x"], "--label applies to --compare"),
    (["--compare", "{a}", "{b}", "--label", "x"], "1 --label for 2 runs"),
    (["{a}", "--window", "50:60"], "holds no samples"),
    (["{missing}"], "not a run directory"),
])
def test_usage_errors_exit_2_with_a_message(tmp_path, capsys, argv, message):
    paths = {"a": make_run(tmp_path, "a"), "b": make_run(tmp_path, "b"), "missing": tmp_path / "nope"}
    assert hil_main(["plot", *(arg.format(**paths) for arg in argv)]) == 2
    assert message in capsys.readouterr().err


def test_window_parsing():
    assert cli.parse_window("2:5.5") == (2.0, 5.5)
    assert cli.parse_window("3:") == (3.0, float("inf"))
    for bad in ("5", "a:b", "5:2"):
        with pytest.raises(argparse.ArgumentTypeError):
            cli.parse_window(bad)


def test_a_real_emulator_run(tmp_path):
    """One short in-process run of the shipped PID config: the figure reads every column the
    runtime logs (not only the synthetic runs' names)."""
    from hil.runtime.assembly import load_experiment as load_config
    from hil.runtime.experiment import run_experiment

    cfg = load_config("configs/cylinder-pid-sine.yaml", overrides={"driver.endpoint": "inproc://",
                                                                   "loop.duration_s": 0.5})
    result = run_experiment(cfg, tmp_path / "run")
    assert result.exit_code == 0
    run = load_run(tmp_path / "run")
    fig = run_figure(run)
    assert [ax.get_label() for ax in fig.axes] == list(PANELS)
    labels = {ax.get_label(): [ln.get_label() for ln in ax.get_lines()] for ax in fig.axes}
    assert "emulator truth" in labels["velocity"] and "$F_L$, emulator truth" in labels["load"]
    assert "emulator truth" in labels["friction"]
    texts = [t.get_text() for t in fig.texts]
    assert texts[0] == "cylinder-pid-sine" and texts[1].startswith("PID (thesis estimators) · 5/3-way proportional valve · 9 kg")
    # the run's own RMSE, as the summary has it, in mm
    assert f"RMSE {1e3 * result.summary['metrics']['rmse']:#.3g} mm" in texts[2]
