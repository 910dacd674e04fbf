"""Notebook 01 runs headless in quick mode on the FMU and writes Fig. 2, numbers and a model."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import full_run_section, quick_notebook_section
from standin_building import StandInBuilding

from cpbo_lite import config, report
from cpbo_lite.arx import ARXSettings
from cpbo_lite.engine import arx_data
from cpbo_lite.excitation import ExcitationSettings
from cpbo_lite.experiments import (
    SysIdSettings,
    arx_error_sources,
    arx_error_text,
    run_identification,
)

ROOT = Path(__file__).parents[1]
SIZE = config.run_sizes(quick=True)
SHORT = SysIdSettings(warmup_start_day=33, excitation_start_day=35, excitation_end_day=42,
                      test_end_day=44, excitation=ExcitationSettings(seed=4), arx=ARXSettings())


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


def test_error_sources_split_the_one_step_error_by_the_valve():
    """On the stand-in: the bang-bang training data are all closed or open, the PI's test
    data mostly not; the saturated and partial one-step errors average to the whole."""
    res = run_identification(StandInBuilding(), SHORT)
    src = arx_error_sources(res)
    assert src["valve_saturated_share_train"] == 1.0
    assert src["valve_saturated_share_test"] < 0.9
    assert 0.0 < src["valve_partial_median_test"] < 1.0
    _, U, _ = arx_data(res.test)
    sat = (U[:, 0] <= 0.02) | (U[:, 0] >= 0.98)
    prev = sat[res.model.n - 1 : -1]
    whole = (src["mae_one_step_test_saturated_c"] * prev.sum()
             + src["mae_one_step_test_partial_c"] * (~prev).sum()) / prev.size  # fmt: skip
    assert whole == pytest.approx(src["mae_one_step_test_c"])
    assert 0.0 < src["mae_one_step_test_c"] < res.mae_test_c  # one step errs less than a week


def test_error_text_follows_the_numbers():
    sysid = {"mae_test_c": 0.39, "valve_saturated_share_train": 1.0,
             "valve_saturated_share_test": 0.67, "valve_partial_median_test": 0.15,
             "mae_one_step_test_partial_c": 0.076, "mae_one_step_test_saturated_c": 0.035}
    text = arx_error_text(sysid, 0.30)
    assert "0.09 °C above" in text and "errs more after a partly open valve" in text
    assert "0 % of the steps" in text
    sysid["mae_one_step_test_partial_c"] = 0.02
    assert "does not explain the gap" in arx_error_text(sysid, 0.30)
    assert "at or below the paper's" in arx_error_text(sysid, 0.40)
