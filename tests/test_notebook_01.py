"""Notebook 01 runs headless in quick mode on the FMU and writes Fig. 2, numbers and a model."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import run_quick_notebooks

from cpbo_lite.plotting import figures_dir

ROOT = Path(__file__).parents[1]


def test_notebook_01_quick(weather_file):
    """The quick pipeline (``conftest.run_quick_notebooks``, once per session) runs the
    notebook headless with papermill and writes its figure and numbers to figures/quick/."""
    run_quick_notebooks("01")
    quick = figures_dir(quick=True)
    for ext in ("pdf", "png"):
        f = quick / f"fig2_system_id.{ext}"
        assert f.is_file() and f.stat().st_size > 5_000
    nums = json.loads((quick / "numbers.json").read_text())["system_identification"]
    # quick mode: the same excitation week, a 3-day test span. Sanity bands only (the targets
    # 0.30 / 0.45 C belong to the full run, checked below): a broken fit or misaligned data
    # gives errors of a kelvin or more
    assert 0.0 < nums["mae_train_c"] < 0.4
    assert 0.0 < nums["mae_test_c"] < 0.8
    assert nums["settings"]["quick"] is True and nums["n_train"] == 7 * 96
    model = json.loads((ROOT / nums["model_path"]).read_text())
    assert model["n"] == 10 and model["input_names"] == ["oveValRad_u", "TDryBul", "HGloHor"]
    assert model["span"]["start_s"] == 35 * 86400


def test_full_run_numbers_meet_targets():
    """The committed full-run numbers meet issue 4's targets (skips before the first full run)."""
    p = ROOT / "figures" / "numbers.json"
    if not p.is_file():
        pytest.skip("no full-run figures/numbers.json yet (run notebook 01)")
    nums = json.loads(p.read_text()).get("system_identification")
    if nums is None:
        pytest.skip("figures/numbers.json has no system_identification section yet")
    assert nums["settings"]["quick"] is False
    assert nums["mae_train_c"] <= 0.30
    assert nums["mae_test_c"] <= 0.45
