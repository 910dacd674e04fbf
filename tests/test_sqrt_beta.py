"""Notebook 04's variant: beta(t) = beta0 sqrt(t + 1) beside the default's constant beta."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_quick_notebooks

from cpbo_lite import analysis, choices, config, tuning
from cpbo_lite.pbo import SQRT_BETA0, PBOSettings
from cpbo_lite.report import SQRT_BETA_SECTION

pytestmark = pytest.mark.slow  # the quick pipeline

SIZE = config.run_sizes(quick=True)


def test_sqrt_beta_variant_is_recorded_from_its_cached_runs(weather_file):
    numbers = run_quick_notebooks("04")
    var = numbers[SQRT_BETA_SECTION]
    default = PBOSettings(grid_size=SIZE.grid_size)
    settings = choices.sqrt_beta_variant(default)
    assert var["beta0"] == pytest.approx(SQRT_BETA0) and var["beta_default"] == default.beta0
    assert var["n_seeds"] == SIZE.n_seeds and var["n_days"] == SIZE.n_days
    cfgs = tuning.sweep_configs(seeds=range(SIZE.n_seeds), occupants=("comfort",),
                                n_days=SIZE.n_days, arx_path=SIZE.arx_model, pbo=settings)
    assert not tuning.pending(cfgs), "notebook 04 should have cached the variant's runs"
    runs = tuning.run_sweep(cfgs, n_workers=1, progress=False)
    assert all(r.config.pbo.beta_growth == "sqrt" for r in runs if not r.config.is_baseline)
    imp = analysis.improvement_table(tuning.days_table(runs), "comfort")
    for m in ("pbo", "cpbo"):
        v = imp.loc[imp["method"] == m, "improvement_pct"].to_numpy()
        assert var[f"improvement_{m}_median_pct"] == pytest.approx(np.median(v))
