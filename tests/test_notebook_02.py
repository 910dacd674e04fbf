"""Notebook 02 runs headless in quick mode on the FMU and writes Fig. 3 and its numbers."""

from __future__ import annotations

from conftest import full_run_section, quick_notebook_section

from cpbo_lite import config


def test_notebook_02_quick(weather_file):
    """The quick pipeline (``conftest.run_quick_notebooks``, once per session) runs the
    notebook headless with papermill and writes its figure and numbers to figures/quick/."""
    nums = quick_notebook_section("02", "fig3_closed_loop_week", "mpc_validation")
    # one day (96 solves); the MPC must solve every step
    days = config.run_sizes(quick=True).week_days
    assert nums["solves"] == days * config.STEPS_PER_DAY and nums["fallbacks"] == 0
    assert 0.0 < nums["solve_ms_median"] <= nums["solve_ms_p95"]
    # a February day heats: costs are positive and of the building's order (~100-300 EUR/day
    # under the baseline); the economic MPC at a 20 C floor must not cost more than 1.5x it
    assert 20.0 < nums["baseline_week_cost_eur"] < 600.0
    assert 0.0 < nums["week_cost_eur"] < 1.5 * nums["baseline_week_cost_eur"]
    # violations: model error only, small against a day's 24 h
    assert 0.0 <= nums["violation_kh"] < 3.0
    assert nums["settings"]["theta2_c"] == 20.0 and nums["settings"]["days"] == days


def test_full_run_numbers_are_sane():
    """The committed full-run week: every step solved, no fallbacks, cheaper than baseline."""
    nums = full_run_section("mpc_validation")
    assert nums["settings"]["quick"] is False
    assert nums["solves"] == config.FULL.week_days * config.STEPS_PER_DAY
    assert nums["fallbacks"] == 0
    assert nums["week_cost_eur"] < nums["baseline_week_cost_eur"]
    assert nums["violation_kh"] < 5.0  # K h over a week: ARX model error at the 20 C floor
