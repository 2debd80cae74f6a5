"""The benchmark scripts run: a short pass of each script's cheapest variant (the figures themselves
are the benches' business, not the tests')."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_timing_bench_clock_variants_print_and_write_their_figures(tmp_path, capsys):
    bench = _load("bench_timing")
    out = tmp_path / "timing.json"
    assert bench.main(["--variants", "default,sleep-only", "--duration", "0.05", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.count("loop period error") == 2
    results = json.loads(out.read_text())
    assert [r["variant"] for r in results] == ["default", "sleep-only"]
    for r in results:
        summary = r["loop"]["summary"]
        assert summary["ticks"] + summary["skipped"] == 50  # a late tick goes on to the next deadline
        assert summary["period_error_us"]["p50"] >= 0.0
