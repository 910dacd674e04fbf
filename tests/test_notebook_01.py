"""Notebook 01 runs headless in quick mode on the FMU and writes Fig. 2, numbers and a model."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import full_run_section, quick_notebook_section

ROOT = Path(__file__).parents[1]


def test_notebook_01_quick(weather_file):
    """The quick pipeline (``conftest.run_quick_notebooks``, once per session) runs the
    notebook headless with papermill and writes its figure and numbers to figures/quick/."""
    nums = quick_notebook_section("01", "fig2_system_id", "system_identification")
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
    """The committed full-run numbers meet issue 4's targets."""
    nums = full_run_section("system_identification")
    assert nums["settings"]["quick"] is False
    assert nums["mae_train_c"] <= 0.30
    assert nums["mae_test_c"] <= 0.45
