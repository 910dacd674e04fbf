"""Notebooks 03-05 run headless in quick mode and report what the cached runs contain.

Uses the session's quick pipeline (``conftest.run_quick_notebooks``: notebooks 01 -> 05 once
per session, figures and numbers to ``figures/quick/``). Needs the FMU and the weather file.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import run_quick_notebooks

from cpbo_lite import analysis, config, tuning
from cpbo_lite.config import figures_dir
from cpbo_lite.pbo import PBOSettings

pytestmark = pytest.mark.slow  # the quick pipeline: about a minute for 03-05 on 2 cores

SIZE = config.run_sizes(quick=True)  # what the notebooks' QUICK runs use


@pytest.fixture(scope="module")
def numbers(weather_file):
    return run_quick_notebooks("05")


def quick_runs(occupants):
    cfgs = tuning.sweep_configs(
        seeds=range(SIZE.n_seeds),
        occupants=occupants,
        n_days=SIZE.n_days,
        arx_path=SIZE.arx_model,
        pbo=PBOSettings(grid_size=SIZE.grid_size),
    )
    assert not tuning.pending(cfgs), "the notebooks should have cached every quick run"
    return tuning.run_sweep(cfgs, n_workers=1, progress=False)


def quick_results(occupants):
    return tuning.days_table(quick_runs(occupants))


def test_figures_written(numbers):
    for stem in ("fig4_energy_occupant", "fig5_comfort_boxplot", "fig6_context_theta2"):
        for ext in ("pdf", "png"):
            p = figures_dir(quick=True) / f"{stem}.{ext}"
            assert p.is_file() and p.stat().st_size > 1000, p


def test_energy_numbers_are_those_of_the_cached_runs(numbers):
    e = numbers["energy_occupant"]
    imp = analysis.improvement_table(quick_results(("energy",)), "energy")
    for m in ("pbo", "cpbo"):
        v = imp.loc[imp["method"] == m, "improvement_pct"]
        assert e[f"cost_reduction_{m}_pct"] == pytest.approx(v.mean())
        assert e[f"cost_reduction_{m}_max_pct"] == pytest.approx(v.max())
    assert e["n_seeds"] == SIZE.n_seeds and e["n_days"] == SIZE.n_days
    assert e["baseline_cost_eur"] > 0 and e["mpc_fallbacks"] >= 0


def test_comfort_numbers_are_those_of_the_cached_runs(numbers):
    c = numbers["comfort_occupant"]
    days = quick_results(("comfort",))
    imp = analysis.improvement_table(days, "comfort")
    for m in ("pbo", "cpbo"):
        v = imp.loc[imp["method"] == m, "improvement_pct"].to_numpy()
        assert c[f"improvement_{m}_median_pct"] == pytest.approx(np.median(v))
        assert c[f"improvement_{m}_min_pct"] == pytest.approx(v.min())
        assert c[f"improvement_{m}_max_pct"] == pytest.approx(v.max())
    assert c["n_seeds"] == SIZE.n_seeds
    assert c["seeds_worse_than_baseline"] == analysis.seeds_worse_than_baseline(imp)
    track = analysis.theta2_tracking_error(days, "comfort")
    assert c["theta2_target_error_c"] == pytest.approx(track.to_dict())


def test_mapping_numbers_and_nothing_recomputed(numbers):
    m = numbers["context_mapping"]
    runs = quick_runs(("energy", "comfort"))
    days = tuning.days_table(runs)
    maps = tuning.mapping_table(runs)
    seen = analysis.contexts_seen(days, "cpbo")
    assert m["z_seen_c"] == pytest.approx(list(seen))
    for occ in ("comfort", "energy"):
        g = maps[(maps["method"] == "cpbo") & (maps["occupant"] == occ)]
        assert g["theta2"].between(*config.THETA2_BOUNDS_C).all()
        assert m[f"theta2_slope_{occ}"] == pytest.approx(analysis.slope_over_contexts(g, seen))
        assert math.isfinite(m[f"theta2_slope_{occ}"])
    assert m["runs_computed"] == 0  # 05 only reads the runs of 03 and 04 from the cache
