"""Notebook 00 (contextual PBO on a toy problem) runs headless, records its numbers, and
contextual PBO's regret there is below static PBO's, in the quick and the committed full run;
in the full run its last quarter's regret is below the best fixed theta's, as its text says."""

from __future__ import annotations

import pytest
from conftest import full_run_section, quick_notebook_section

from cpbo_lite import config, toy


def test_notebook_00_quick_numbers_are_the_toy_comparison():
    nums = quick_notebook_section("00", "toy_regret", "contextual_pbo_toy")
    for fig in ("fig1_problem_setting", "toy_mle", "toy_confidence", "toy_settings"):
        quick_notebook_section("00", fig, "contextual_pbo_toy")
    assert nums["cumulative_regret_cpbo"] < nums["cumulative_regret_pbo"]
    s = nums["settings"]
    settings = toy.ToySettings(B=s["B"], beta0=s["beta0"], lengthscales=tuple(s["lengthscales"]),
                               kernel=s["kernel"], grid_size=s["grid_size"])  # fmt: skip
    again = toy.compare(settings, seeds=range(nums["n_seeds"]), n_days=nums["n_days"])
    for key in ("cumulative_regret_cpbo", "cumulative_regret_pbo", "regret_ratio",
                "cumulative_regret_fixed", "late_regret_fixed", "fixed_theta_per_seed"):
        assert nums[key] == pytest.approx(again[key], rel=1e-9), key
    assert nums["mle_rkhs_norm_squared"] == pytest.approx(s["B"] ** 2, rel=1e-6)


def test_full_run_contextual_pbo_beats_static_pbo_on_the_toy():
    nums = full_run_section("contextual_pbo_toy")
    assert nums["n_seeds"] >= config.FULL.toy_n_seeds and nums["n_days"] >= config.FULL.toy_n_days
    assert nums["cumulative_regret_cpbo"] < nums["cumulative_regret_pbo"]
    assert nums["late_regret_cpbo"] < nums["late_regret_pbo"]
    # what the notebook's text says of the full run: contextual PBO ends below the best fixed
    # theta, static PBO does not
    assert nums["late_regret_cpbo"] < nums["late_regret_fixed"] <= nums["late_regret_pbo"]
