"""The study's ablations on hand-made inputs: the variants change one thing each, the
counterfactual Theta1 is the daytime prices, the Monday effect recovers known coefficients,
and the table's rows and findings follow from their numbers (each check can fail: inputs
where a finding holds and where it does not)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import ablations, choices, config, report, schedule, study
from cpbo_lite.inputs import heating_price
from cpbo_lite.pbo import PBOSettings

SIZES = dataclasses.replace(study.QUICK, n_boot=4000)


def test_daytime_theta1_makes_theta2_act_everywhere():
    lo, hi = ablations.daytime_price_range()
    assert lo == schedule.cheapest_daytime_price()
    t = np.arange(0.0, config.DAY_S, config.STEP_S)
    day_prices = heating_price(t)[schedule.daytime_mask(t)]
    assert day_prices.min() == lo and day_prices.max() == hi and lo < hi
    (lo1, hi1), theta2 = ablations.daytime_theta_bounds(config.THETA_BOUNDS)
    assert theta2 == config.THETA_BOUNDS[1] and (lo1, hi1) == (lo, min(hi, config.THETA_BOUNDS[0][1]))
    # theta2 acts at every theta1 of the counterfactual Theta1, not at every one of the paper's
    assert schedule.theta2_acts(np.linspace(lo1, hi1, 11)).all()
    assert not schedule.theta2_acts(np.linspace(*config.THETA_BOUNDS[0], 11)).all()
    with pytest.raises(ValueError, match="does not overlap"):
        ablations.daytime_theta_bounds(((0.01, 0.02), (20.0, 26.0)))


def test_each_variant_changes_one_thing():
    base = PBOSettings(grid_size=8, beta_growth="constant", beta0=1.0)
    vs = {v.ablation: v for v in ablations.variants(base)}
    assert list(vs) == ["default", "a", "b", "c"]
    d = vs["default"]
    assert d.pbo == base and d.theta_timing == "morning"
    assert set(d.protocols) == set(config.PROTOCOLS)
    assert vs["a"].pbo == choices.sqrt_beta_variant(base) and vs["a"].theta_timing == "morning"
    assert vs["b"].pbo == base and vs["b"].theta_timing == "evening"
    assert vs["b"].protocols == (config.DEFAULT_PROTOCOL,)  # no weekend under every-day
    assert vs["c"].pbo == dataclasses.replace(
        base, theta_bounds=ablations.daytime_theta_bounds(base.theta_bounds))
    assert "counterfactual" in vs["c"].what
    cfgs = vs["b"].configs("occupied", range(3), n_days=7)
    assert [(c.method, c.occupant, c.seed) for c in cfgs] == [
        (ablations.TUNER, o, s) for o in ablations.OCCUPANTS for s in range(3)]
    assert {c.theta_timing for c in cfgs} == {"evening"}


# --------------------------------------------------------------------------------------
# the Monday effect
# --------------------------------------------------------------------------------------
def _monday_days(prev_k_per_k: float, *, seeds=range(4), offset_k=-0.9, own=0.6, noise=0.0,
                 n_days=56, rng_seed=0) -> pd.DataFrame:
    """Runs under the occupied protocol whose daytime mean is 18 + own * bound + 0.2 z, on
    Mondays plus ``offset_k`` and ``prev_k_per_k`` * (Friday's bound - 23) (Fridays' bounds
    drawn symmetric around 23 C, so the Mondays' mean offset is ``offset_k``)."""
    rng = np.random.default_rng(rng_seed)
    rows = []
    for s in seeds:
        prev = math.nan
        for day in range(config.TUNING_START_DAY, config.TUNING_START_DAY + n_days):
            occ = bool(schedule.occupied_day(day, "occupied"))
            z = float(rng.uniform(-5, 8))
            if not occ:
                rows.append({"method": "cpbo", "policy": "cpbo", "occupant": "comfort",
                             "seed": s, "day": day, "occupied": False, "theta1": math.nan, "theta2": math.nan,
                             "z_c": z, "t_ave_c": math.nan})  # fmt: skip
                continue
            weekday = day % 7
            b = float(rng.uniform(20, 26))
            if weekday == 4:  # Friday: a pair around 23 C, so the Monday effect's mean is known
                b = 23.0 + (1.5 if (day // 7 + s) % 2 else -1.5)
            t = 18.0 + own * b + 0.2 * z
            if weekday == 0 and math.isfinite(prev):
                t += offset_k + prev_k_per_k * (prev - 23.0)
            t += float(rng.normal(0, noise)) if noise else 0.0
            rows.append({"method": "cpbo", "policy": "cpbo", "occupant": "comfort",
                         "seed": s, "day": day, "occupied": True, "theta1": config.THETA_BOUNDS[0][1], "theta2": b,
                         "z_c": z, "t_ave_c": t})  # fmt: skip
            prev = b
    return pd.DataFrame(rows)


def test_monday_difference_and_its_finding():
    before = _monday_days(0.3, noise=0.05, seeds=range(6))
    after = _monday_days(0.0, noise=0.05, seeds=range(6), rng_seed=1)
    # the fixture's Monday effect, as the study measures it
    e = ablations.monday_effect(before)
    assert e["n_mondays_with_previous"] == 6 * 7 and e["own_k_per_k"] == pytest.approx(0.6, abs=0.05)
    m = ablations.monday_difference(before, after, n_boot=100, seed=3)
    assert m["mean"] == pytest.approx(0.3, abs=0.1) and 0 < m["ci_lo"] < m["mean"] < m["ci_hi"]
    assert m["n_seeds"] == 6 and m["n_boot_used"] == 100
    a, b = (ablations.monday_difference(before, after, n_boot=10, seed=s) for s in (3, 3))
    assert a == b  # seeded
    v = {f["key"]: f["holds"] for f in ablations.findings({"monday_difference": m})}
    assert v["evening_removes_carry_over"] is True
    worse = ablations.monday_difference(after, before, n_boot=100, seed=3)
    assert worse["ci_hi"] < 0
    v = {f["key"]: f["holds"] for f in ablations.findings({"monday_difference": worse})}
    assert v["evening_removes_carry_over"] is False
    # recorded numbers turn NaN into None: a fit that was undefined is not judged
    undefined = {**m, "ci_lo": None, "ci_hi": None}
    v = {f["key"]: f["holds"] for f in ablations.findings({"monday_difference": undefined})}
    assert v["evening_removes_carry_over"] is None


# --------------------------------------------------------------------------------------
# the rows and the findings
# --------------------------------------------------------------------------------------
def _runs(occupant_losses: dict[tuple[str, int], float], n_days=2) -> pd.DataFrame:
    """Day rows with a loss per day of total/n_days for both columns of every run."""
    rows = []
    for (method, seed), total in occupant_losses.items():
        for d in range(n_days):
            rows.append({"method": method, "policy": method, "occupant": "comfort",
                         "seed": seed, "day": 42 + d, "occupied": True,
                         "cost_eur": total / n_days, "discomfort": total / n_days})  # fmt: skip
    return pd.DataFrame(rows)


def _refs(losses: dict[str, float], n_days=2) -> pd.DataFrame:
    d = _runs({(p, -1): v for p, v in losses.items()}, n_days)
    d["policy"] = [p for p in losses for _ in range(n_days)]
    d["method"] = d["policy"].str.split("-").str[0]
    d["theta2"] = [float(p.split("-")[2]) if p.startswith("fixed") else 22.0
                   for p in losses for _ in range(n_days)]  # fmt: skip
    return d.assign(occupant="both")


def test_ablation_row_improvement_and_learning_share():
    v = ablations.variants(PBOSettings(grid_size=8))[0]
    days = _runs({("baseline", -1): 100.0, ("cpbo", 0): 80.0, ("cpbo", 1): 60.0,
                  ("cpbo", 2): 110.0})  # fmt: skip
    days.loc[days["method"] == "baseline", "occupant"] = "both"
    refs = _refs({"fixed-0.1019-20": 90.0, "fixed-0.1019-23": 70.0, "rule": 50.0})
    r = ablations.ablation_row(days, refs, "comfort", v, "occupied")
    assert r["n_seeds"] == 3 and r["seeds"] == [0, 1, 2]
    assert r["improvement_pct"] == pytest.approx([20.0, 40.0, -10.0])
    assert r["improvement_median"] == pytest.approx(20.0)
    assert (r["improvement_min"], r["improvement_max"]) == pytest.approx((-10.0, 40.0))
    assert r["improvement_q25"] == pytest.approx(5.0) and r["worse_than_baseline"] == 1
    assert r["best_constant_theta2_c"] == 23.0 and r["best_constant_pct"] == pytest.approx(30.0)
    assert r["rule_pct"] == pytest.approx(50.0)
    # share = (L_tuner - 70) / (50 - 70): 80 -> -0.5, 60 -> 0.5, 110 -> -2
    assert r["share_median"] == pytest.approx(-0.5)
    assert (r["share_q25"], r["share_q75"]) == pytest.approx((-1.25, 0.0))
    assert all(math.isnan(r[k]) for k in ablations.MONDAY_COLUMNS)
    # a rule no better than the best constant: nothing to learn towards, no share
    r = ablations.ablation_row(days, _refs({"fixed-0.1019-20": 70.0, "rule": 75.0}),
                               "comfort", v, "occupied")  # fmt: skip
    assert math.isnan(r["share_median"]) and r["best_constant_pct"] == pytest.approx(30.0)
    with pytest.raises(ValueError, match="fixed thetas and one rule"):
        ablations.ablation_row(days, _refs({"rule": 50.0}), "comfort", v, "occupied")
    frame = ablations.table_frame([r])
    assert frame.loc[0, "share median [IQR]"] == "" and frame.loc[0, "seeds"] == 3
    assert ablations.legend_lines([r, r]) == [f"- **default**: {v.what}"]


def _row(ablation, imps, protocol="occupied", occupant="comfort"):
    return {"ablation": ablation, "occupant": occupant, "protocol": protocol,
            "seeds": list(range(len(imps))), "improvement_pct": list(imps)}  # fmt: skip


def test_paired_difference_pairs_by_seed():
    rows = [_row("default", [10.0, 20.0, 30.0, 40.0]), _row("a", [5.0, 15.0, 25.0, 35.0, 99.0]),
            _row("a", [0.0] * 4, protocol="everyday")]  # fmt: skip
    d = ablations.paired_difference(rows, "a", SIZES)
    # seed 4 has no default run; the spread of the seeds cancels in the pairs
    assert d["n"] == 4 and d["mean"] == pytest.approx(5.0)
    assert (d["ci_lo"], d["ci_hi"]) == pytest.approx((5.0, 5.0))
    assert ablations.paired_difference(rows, "c", SIZES) is None


@pytest.mark.parametrize(("variant", "beta", "holds"), [
    ([0.0, 5.0, 10.0, 5.0, 8.0, 2.0], "constant", True),  # the default beats the variant
    ([12.0, 18.0, 25.0, 20.0, 30.0, 25.0], "constant", False),  # the pairs straddle zero
    ([0.0, 5.0, 10.0, 5.0, 8.0, 2.0], "sqrt", None),  # no constant beta to judge
])  # fmt: skip
def test_constant_beta_finding(variant, beta, holds):
    default = [10.0, 20.0, 25.0, 20.0, 25.0, 20.0]
    rows = [_row("default", default), _row("a", variant)]
    n = {"paired": {"a": ablations.paired_difference(rows, "a", SIZES)}, "default_beta": beta}
    v = {f["key"]: f for f in ablations.findings(n)}
    assert v["constant_beta_beats_sqrt"]["holds"] is holds
    assert [f["key"] for f in ablations.findings(n)] == list(report.ABLATION_FINDINGS)


def test_findings_without_numbers_are_not_evaluated():
    verdicts = ablations.findings({})
    assert {v["holds"] for v in verdicts} == {None}
    assert all(v["evidence"] == "not recorded" for v in verdicts)
