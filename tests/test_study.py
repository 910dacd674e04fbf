"""The study's statistics and its judgement of the paper's findings, on hand-made inputs
(each check can fail: inputs where a finding holds and where it does not)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import report, runstore, study, tuning
from cpbo_lite.pbo import PBOSettings
from cpbo_lite.runstore import RunResult

SIZES = dataclasses.replace(study.QUICK, n_boot=4000)


def test_bootstrap_is_seeded_and_covers_the_mean():
    rng = np.random.default_rng(1)
    v = rng.normal(5.0, 2.0, size=32)
    a = study.bootstrap_ci(v, n_boot=4000, seed=7)
    assert a == study.bootstrap_ci(v, n_boot=4000, seed=7)
    assert a != study.bootstrap_ci(v, n_boot=4000, seed=8)
    lo, hi = a
    assert lo < v.mean() < hi
    # the half-width is about 1.96 standard errors
    se = v.std(ddof=1) / np.sqrt(v.size)
    assert (hi - lo) / 2 == pytest.approx(1.96 * se, rel=0.15)
    # coverage over many samples of a known mean
    hits = sum(
        lo <= 0.0 <= hi
        for lo, hi in (study.bootstrap_ci(rng.normal(0, 1, 16), n_boot=1000, seed=s)
                       for s in range(200))
    )  # fmt: skip
    assert 0.85 <= hits / 200 <= 0.99
    assert study.bootstrap_ci([3.0], n_boot=100, seed=0) == (3.0, 3.0)
    with pytest.raises(ValueError, match="finite"):
        study.bootstrap_ci([1.0, np.nan], n_boot=10, seed=0)


def test_captured_share():
    share = study.captured_share(pd.Series([90.0, 100.0, 60.0, 110.0]), 100.0, 60.0)
    assert share.tolist() == [0.25, 0.0, 1.0, -0.25]
    with pytest.raises(ValueError, match="undefined"):
        study.captured_share([90.0], 100.0, 100.0)


def _days(losses: dict[tuple[str, int], list[float]], occupant: str) -> pd.DataFrame:
    col = "cost_eur" if occupant == "energy" else "discomfort"
    rows = []
    for (method, seed), loss in losses.items():
        for d, v in enumerate(loss):
            rows.append({"method": method, "occupant": "both" if method == "baseline" else occupant,
                         "seed": seed, "day": 42 + d, "cost_eur": v, "discomfort": v,
                         "J": -v})  # fmt: skip
            rows[-1][col] = v
    return pd.DataFrame(rows)


def test_captured_from_runs_and_cumulative_utility():
    losses = {("baseline", -1): [10.0, 10.0], ("clairvoyant", -1): [5.0, 5.0],
              ("pbo", 0): [10.0, 5.0], ("pbo", 1): [5.0, 5.0],
              ("cpbo", 0): [7.5, 7.5], ("cpbo", 1): [10.0, 10.0]}  # fmt: skip
    days = _days(losses, "comfort")
    c = study.captured(days, "comfort", SIZES)
    assert c["pbo"]["mean"] == pytest.approx(0.75) and c["pbo"]["min"] == pytest.approx(0.5)
    assert c["cpbo"]["mean"] == pytest.approx(0.25) and c["cpbo"]["max"] == pytest.approx(0.5)
    assert c["clairvoyant_improvement_pct"] == pytest.approx(50.0)
    cum = study.cumulative_utility(days, "comfort")
    assert cum["baseline"].tolist() == [-10.0, -20.0]
    assert cum["clairvoyant"].tolist() == [-5.0, -10.0]
    assert cum["pbo"].tolist() == [-7.5, -12.5]
    assert cum["pbo_min"].tolist() == [-10.0, -15.0]


def test_headline_pairs_the_tuners_by_seed():
    # contextual beats static by 10 points on every seed, whatever the seeds' spread
    losses = {("baseline", -1): [100.0]}
    for s in range(8):
        losses[("pbo", s)] = [100.0 - 5.0 * s]
        losses[("cpbo", s)] = [90.0 - 5.0 * s]
    h = study.headline(_days(losses, "comfort"), "comfort", range(8), SIZES)
    assert h["n_seeds"] == 8
    assert h["cpbo_minus_pbo"]["mean"] == pytest.approx(10.0)
    assert h["cpbo_minus_pbo"]["ci_lo"] == pytest.approx(10.0)
    assert h["pbo"]["worse_than_baseline"] == 0 and h["pbo"]["min"] == pytest.approx(0.0)
    h4 = study.headline(_days(losses, "comfort"), "comfort", range(4), SIZES)
    assert h4["n_seeds"] == 4 and h4["pbo"]["mean"] == pytest.approx(7.5)


def _numbers(energy_gain, energy_diff, comfort_gain, comfort_diff, pbo_worse, noise_lo, set_lo):
    def s(mean, half):
        return {"mean": mean, "ci_lo": mean - half, "ci_hi": mean + half}

    def occ(gain, diff, worse):
        return {"n_seeds": 32, "pbo": {**s(gain, 2.0), "worse_than_baseline": worse},
                "cpbo": {**s(gain + diff, 2.0), "worse_than_baseline": 0},
                "cpbo_minus_pbo": s(diff, 1.0)}  # fmt: skip

    return {
        "seeds_all": {"energy": occ(energy_gain, energy_diff, 0),
                      "comfort": occ(comfort_gain, comfort_diff, pbo_worse)},
        "noise": [{"occupant": "comfort", "noise_factor": f, "cpbo_minus_pbo_mean": lo + 1,
                   "cpbo_minus_pbo_ci_lo": lo} for f, lo in zip((0.25, 1.0), noise_lo, strict=True)],
        "settings": [{"occupant": "comfort", "setting": n, "cpbo_minus_pbo_mean": lo + 1,
                      "cpbo_minus_pbo_ci_lo": lo} for n, lo in zip(("B x2", "beta0 x2"), set_lo, strict=True)],
    }  # fmt: skip


def _verdicts(numbers):
    return {v["key"]: v["holds"] for v in study.findings(numbers)}


def test_findings_that_hold():
    v = _verdicts(_numbers(15.0, 0.2, 10.0, 5.0, 3, (1.0, 0.5), (2.0, 0.1)))
    assert v == dict.fromkeys(report.FINDINGS, True)


def test_findings_that_fail():
    v = _verdicts(_numbers(1.0, 3.5, 10.0, 0.5, 1, (1.0, -0.5), (2.0, -0.1)))
    assert v == {
        "energy_both_beat_baseline": False,  # interval [-1, 3] reaches below zero
        "energy_tuners_close": False,  # the difference's interval [2.5, 4.5] leaves +-2 pp
        "comfort_cpbo_beats_baseline": True,
        "comfort_pbo_sometimes_worse": False,  # one seed is not several
        "comfort_cpbo_beats_pbo": False,  # [-0.5, 1.5] contains zero
        "comfort_ranking_under_noise": False,  # fails at the larger scale
        "comfort_ranking_across_settings": False,
    }


def test_the_noiseless_reference_row_is_not_a_noise_variant():
    n = _numbers(15.0, 0.2, 10.0, 5.0, 3, (1.0, 0.5), (2.0, 0.1))
    n["noise"].insert(0, {"occupant": "comfort", "noise_factor": 0.0, "cpbo_minus_pbo_mean": -1,
                          "cpbo_minus_pbo_ci_lo": -2.0})  # fmt: skip
    assert _verdicts(n)["comfort_ranking_under_noise"] is True
    n["noise"][1]["cpbo_minus_pbo_ci_lo"] = -0.1
    assert _verdicts(n)["comfort_ranking_under_noise"] is False


def test_findings_without_numbers_are_not_evaluated():
    verdicts = study.findings({})
    assert {v["holds"] for v in verdicts} == {None}
    assert all(v["evidence"] == "not recorded" for v in verdicts)


def test_setting_variants_change_one_setting_each():
    base = PBOSettings()
    v = study.setting_variants(base, (0.5, 2.0))
    assert set(v) == {f"{n} x{f:g}" for n in study.VARIED_SETTINGS for f in (0.5, 2.0)}
    assert v["B x2"].B == 2 * base.B and v["B x2"].beta0 == base.beta0
    assert v["lengthscales x0.5"].lengthscales == tuple(0.5 * x for x in base.lengthscales)
    assert v["beta0 x0.5"].lengthscales == base.lengthscales


def test_utility_spread_and_sizes():
    days = _days({("baseline", -1): [1.0, 3.0, 5.0]}, "energy")
    assert study.utility_spread(days, "energy") == pytest.approx(2.0)
    with pytest.raises(ValueError, match="paper_seeds"):
        dataclasses.replace(study.FULL, paper_seeds=40)
    with pytest.raises(ValueError, match="noise_factors"):
        dataclasses.replace(study.FULL, noise_factors=(0.0,))
    assert study.study_sizes(True) is study.QUICK and study.study_sizes(False).n_seeds == 32
    # the ablation table has the paper's eight seeds per row in the full study
    assert study.FULL.ablation_seeds == 8 and study.QUICK.ablation_seeds < 8
    for name in ("ablation_seeds", "ablation_n_boot"):
        with pytest.raises(ValueError, match=name):
            dataclasses.replace(study.FULL, **{name: 0})


def _result(config, **days) -> RunResult:
    """A finished run of ``config`` whose days are ``days`` (columns)."""
    frame = pd.DataFrame(days)
    return RunResult(config, runstore.run_key(config), frame, pd.DataFrame(), pd.DataFrame(), {})


def test_clairvoyant_configs_and_what_their_runs_record():
    cfgs = tuning.sweep_configs(seeds=range(2), building="standin_building:StandInBuilding")
    sizes = dataclasses.replace(SIZES, regret_seed=1, regret_occupants=("comfort",))
    ccfgs = study.clairvoyant_configs(cfgs, sizes)
    assert [(c.occupant, c.replay, c.run.label()) for c in ccfgs] == [
        ("energy", False, "pbo-energy-s0"), ("comfort", False, "pbo-comfort-s0"),
        ("comfort", True, "pbo-comfort-s1"), ("comfort", True, "cpbo-comfort-s1")]  # fmt: skip
    assert len(study.clairvoyant_configs(cfgs, dataclasses.replace(sizes, regret_seed=None))) == 2
    # day 43 was not searched (unoccupied): left out of the regret and of the search cost
    r = _result(ccfgs[2], day=[42, 43, 44], n_candidates=[4, 0, 2], regret=[1.0, np.nan, 3.0],
                search_core_s=[2.0, 0.0, 1.0], search_wall_s=[5.0, 0.1, 7.0],
                J=[-1.0, -2.0, -3.0], J_stored=[-1.0, -2.5, -3.0])  # fmt: skip
    assert study.regret_numbers([r]) == {"pbo-comfort-s1": {"mean": 2.0, "sum": 4.0,
                                                            "max_abs_j_vs_stored": 0.5}}  # fmt: skip
    assert study.search_cost([r, r]) == {"candidates_per_day_mean": 3.0, "candidate_day_core_s": 0.5,
                                         "search_wall_s_per_day": 6.0, "days_searched": 2}  # fmt: skip
    assert study.search_cost([]) == {}


def test_variant_days_take_each_variants_runs_by_key():
    base = tuning.RunConfig(method="pbo", building="standin_building:StandInBuilding")
    a, b = (dataclasses.replace(base, noise_scale=s) for s in (0.0, 1.0))
    runs = [_result(c, day=[42], seed=[s]) for c, s in ((b, 1), (a, 0))]
    out = study.variant_days(pd.DataFrame({"day": [42], "seed": [-9]}), {"a": [a], "b": [b]}, runs)
    assert {k: d["seed"].tolist() for k, d in out.items()} == {"a": [-9, 0], "b": [-9, 1]}
