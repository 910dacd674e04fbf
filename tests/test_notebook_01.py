"""Notebook 01 runs headless in quick mode on the FMU and writes Fig. 2, numbers and a model."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import full_run_section, quick_notebook_section

from cpbo_lite import config, report

ROOT = Path(__file__).parents[1]
SIZE = config.run_sizes(quick=True)


def test_notebook_01_quick(weather_file):
    """The quick pipeline (``conftest.run_quick_notebooks``, once per session) runs the
    notebook headless with papermill and writes its figure and numbers to figures/quick/."""
    nums = quick_notebook_section("01", "fig2_system_id", "system_identification")
    # quick mode: the same excitation week, a 3-day test span. Sanity bands only (the targets
    # belong to the full run, checked below): a broken fit or misaligned data gives errors of
    # a kelvin or more
    assert 0.0 < nums["mae_train_c"] < 0.4
    assert 0.0 < nums["mae_test_c"] < 0.8
    week = (SIZE.excitation_end_day - SIZE.excitation_start_day) * config.STEPS_PER_DAY
    assert nums["settings"]["quick"] is True and nums["n_train"] == week
    model = json.loads((ROOT / nums["model_path"]).read_text())
    assert model["n"] == 10 and model["input_names"] == ["oveValRad_u", "TDryBul", "HGloHor"]
    assert model["span"]["start_s"] == SIZE.excitation_start_day * config.DAY_S
    # where the model errs, recorded for the notebook's generated comparison
    assert nums["valve_saturated_share_train"] == 1.0  # bang-bang: closed or open
    assert 0.0 < nums["mae_one_step_test_c"] < nums["mae_test_c"]


def test_full_run_numbers_meet_targets():
    """The committed full-run numbers meet their targets (the bands of the table of targets)
    and record the paper's values from that table."""
    nums = full_run_section("system_identification")
    assert nums["settings"]["quick"] is False
    for key in ("mae_train_c", "mae_test_c"):
        lo, hi = report.band("system_identification", key).full
        assert lo <= nums[key] <= hi
        assert nums[f"paper_{key}"] == report.paper_value("system_identification", key)


def test_notebook_01_prints_the_lambda_it_chooses(weather_file):
    """The settings it prints say that lambda is chosen from the grid, and the lambda printed
    as chosen is the model's: the ARX settings' fixed ``ridge`` (unused with a grid) is not
    shown as if it were the fit's."""
    nums = quick_notebook_section("01", "fig2_system_id", "system_identification")
    executed = json.loads((config.executed_dir(True) / "01_system_identification.ipynb")
                          .read_text(encoding="utf-8"))  # fmt: skip
    text = "".join("".join(o.get("text", "")) for c in executed["cells"] if c["cell_type"] == "code"
                   for o in c.get("outputs", []))  # fmt: skip
    assert "lambda chosen from" in text and "ridge=" not in text
    assert f"chosen lambda = {nums['ridge']:g}\n" in text
