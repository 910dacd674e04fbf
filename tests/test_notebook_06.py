"""The study notebook (06) runs headless in quick mode on a local Dask cluster
(``CPBO_DASK=local``), as ``make study-quick`` runs it, and records sane numbers.

Needs the FMU, the weather file and the quick run's ARX model (notebook 01, run first by the
session's quick pipeline).
"""

from __future__ import annotations

import math

import nbformat
import pytest
from conftest import run_quick_notebooks
from notebook_checks import problems

from cpbo_lite import ablations, config, pipeline, report, study
from cpbo_lite.numbers import read_numbers
from cpbo_lite.pbo import PBOSettings

pytestmark = pytest.mark.slow  # a few minutes on 2 cores


@pytest.fixture(scope="module")
def numbers(weather_file):
    run_quick_notebooks("01")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CPBO_DASK", "local")  # the kernel inherits it: every sweep on Dask
        pipeline.run_notebook(pipeline.STUDY_NOTEBOOK, quick=True)
    return read_numbers(quick=True)["study"]


def test_executed_notebook_is_clean(numbers):
    path = config.executed_dir(True) / f"{pipeline.STUDY_NOTEBOOK}.ipynb"
    assert problems(nbformat.read(path, as_version=4), pipeline.STUDY_NOTEBOOK) == []


def test_figures_written(numbers):
    for stem in ("fig7_clairvoyant", "fig8_robustness"):
        for ext in ("pdf", "png"):
            p = config.figures_dir(quick=True) / f"{stem}.{ext}"
            assert p.is_file() and p.stat().st_size > 5_000, p


def test_clairvoyant_numbers_are_sane(numbers):
    size, sizes = config.run_sizes(True), study.QUICK
    assert numbers["clairvoyant_skipped"] is None
    cost = numbers["search_cost"]
    assert 1 < cost["candidates_per_day_mean"] < size.grid_size**2
    assert cost["days_searched"] >= 1 and cost["candidate_day_core_s"] > 0
    for occ in ("energy", "comfort"):
        c = numbers["captured"][occ]
        assert c["clairvoyant_loss"] < c["baseline_loss"]
        for m in study.TUNERS:
            s = c[m]
            assert s["n"] == sizes.n_seeds and -5 < s["mean"] < 5
            assert s["ci_lo"] <= s["mean"] <= s["ci_hi"]
    # one replay per tuner and regret occupant, keyed by its run's label
    assert set(numbers["regret"]) == {f"{m}-{o}-s{sizes.regret_seed}" for m in study.TUNERS
                                      for o in sizes.regret_occupants}  # fmt: skip
    for label, r in numbers["regret"].items():
        assert r["mean"] >= 0, label  # the best of a search is never below the tuner's own
        # the replayed run is the stored run (same thetas, same days)
        assert r["max_abs_j_vs_stored"] < 1e-6 * abs(numbers["captured"]["comfort"]["baseline_loss"])


def test_robustness_numbers_are_sane(numbers):
    sizes = study.QUICK
    for key, n in (("seeds_paper", sizes.paper_seeds), ("seeds_all", sizes.n_seeds)):
        for occ in ("energy", "comfort"):
            h = numbers[key][occ]
            assert h["n_seeds"] == n
            for m in study.TUNERS:
                assert math.isfinite(h[m]["mean"]) and 0 <= h[m]["worse_than_baseline"] <= n
    assert len(numbers["noise"]) == 2 * (1 + len(sizes.noise_factors))
    assert sum(r["noise_scale"] > 0 for r in numbers["noise"]) == 2 * len(sizes.noise_factors)
    assert numbers["noise_spread_J"]["energy"] > 0 and numbers["noise_spread_J"]["comfort"] > 0
    assert len(numbers["settings"]) == 1 + len(study.VARIED_SETTINGS) * len(sizes.setting_factors)
    assert [v["key"] for v in numbers["findings"]] == list(report.FINDINGS)
    assert all(v["holds"] in (True, False) for v in numbers["findings"])
    assert numbers["wall_s"]["total"] > 0
    assert numbers["fmu"]["sha256"]


def test_ablation_numbers_are_sane(numbers):
    sizes, a = study.QUICK, numbers["ablations"]
    vs = ablations.variants(PBOSettings(grid_size=config.run_sizes(True).grid_size))
    expected = [(v.ablation, p, o) for v in vs for p in v.protocols for o in ablations.OCCUPANTS]
    assert [(r["ablation"], r["protocol"], r["occupant"]) for r in a["rows"]] == expected
    for r in a["rows"]:
        assert r["n_seeds"] == sizes.ablation_seeds == len(r["improvement_pct"])
        assert r["improvement_min"] <= r["improvement_median"] <= r["improvement_max"]
        assert 20.0 <= r["best_constant_theta2_c"] <= 26.0
        # a share where the rule beats the best constant, none where it does not
        assert (r["share_median"] is None) == (r["rule_pct"] <= r["best_constant_pct"])
    # the quick run's seven days hold no Monday after a Friday: no regression, no difference
    timing = [r for r in a["rows"] if r["ablation"] in ("default", "b") and r["protocol"] == "occupied"]
    assert len(timing) == 4 and all(r["n_mondays_with_previous"] == 0 for r in timing)
    assert "monday_difference" not in a
    assert [f["key"] for f in a["findings"]] == list(report.ABLATION_FINDINGS)
    assert a["runs"] >= a["runs_computed"] >= 0 and a["default_beta"] in ("constant", "sqrt")
    sv = {(r["protocol"], r["variant"], r["masking"]) for r in a["standin"]}
    assert {p for p, _, _ in sv} == set(config.PROTOCOLS) and len(sv) == len(a["standin"])
    assert all(r["n_seeds"] == sizes.ablation_seeds for r in a["standin"])
