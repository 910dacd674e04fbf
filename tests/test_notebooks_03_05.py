"""Notebooks 03-05 run headless in quick mode and report what the cached runs contain.

Uses the session's quick pipeline (``conftest.run_quick_notebooks``: notebooks 01 -> 05 once
per session, figures and numbers to ``figures/quick/``). Needs the FMU and the weather file.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import run_quick_notebooks

from cpbo_lite import analysis, tuning
from cpbo_lite.config import figures_dir
from cpbo_lite.pbo import PBOSettings

pytestmark = pytest.mark.slow  # the quick pipeline: about a minute for 03-05 on 2 cores

QUICK_SEEDS, QUICK_DAYS, QUICK_GRID = 2, 5, 8  # the notebooks' QUICK defaults


@pytest.fixture(scope="module")
def numbers(weather_file):
    return run_quick_notebooks("05")


def quick_runs(occupants):
    cfgs = tuning.sweep_configs(
        seeds=range(QUICK_SEEDS),
        occupants=occupants,
        n_days=QUICK_DAYS,
        arx_path="data/arx_model_quick.json",
        pbo=PBOSettings(grid_size=QUICK_GRID),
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
    assert e["n_seeds"] == QUICK_SEEDS and e["n_days"] == QUICK_DAYS
    assert e["baseline_cost_eur"] > 0 and e["mpc_fallbacks"] >= 0


def test_comfort_numbers_are_those_of_the_cached_runs(numbers):
    c = numbers["comfort_occupant"]
    imp = analysis.improvement_table(quick_results(("comfort",)), "comfort")
    for m in ("pbo", "cpbo"):
        v = imp.loc[imp["method"] == m, "improvement_pct"].to_numpy()
        assert c[f"improvement_{m}_median_pct"] == pytest.approx(np.median(v))
        assert c[f"improvement_{m}_min_pct"] == pytest.approx(v.min())
        assert c[f"improvement_{m}_max_pct"] == pytest.approx(v.max())
    assert c["n_seeds"] == QUICK_SEEDS


def test_mapping_numbers_and_nothing_recomputed(numbers):
    m = numbers["context_mapping"]
    runs = quick_runs(("energy", "comfort"))
    days = tuning.days_table(runs)
    maps = tuning.mapping_table(runs)
    z = days.loc[days["method"] == "cpbo", "z_c"]
    assert m["z_seen_c"] == pytest.approx([z.min(), z.max()])
    for occ in ("comfort", "energy"):
        g = maps[(maps["method"] == "cpbo") & (maps["occupant"] == occ)]
        g = g[g["z"].between(z.min(), z.max())]
        assert g["theta2"].between(20.0, 26.0).all()
        assert m[f"theta2_slope_{occ}"] == pytest.approx(analysis.mapping_slope(g))
        assert math.isfinite(m[f"theta2_slope_{occ}"])
    assert m["runs_computed"] == 0  # 05 only reads the runs of 03 and 04 from the cache
