"""The mechanism behind the scores (cpbo_lite.mechanism) on synthetic day tables whose answers
are known: learning shares, references, weekday and setback scores, the Monday effect and the
masking by theta1."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import config, mechanism, schedule
from cpbo_lite.schedule import cheapest_daytime_price

DAYS = list(range(42, 70))  # four weeks from a Monday (day 42)
HI1 = config.THETA1_BOUNDS_EUR_PER_KWH[1]
# Exact synthetic data: the least-squares fits recover their coefficients up to round-off of
# a few 1e-15 on numbers of order 10-100; 1e-9 is far above that and far below any effect.
TOL = 1e-9


def run_rows(method, *, loss=1.0, weekend_loss=None, seed=-1, occupant="both", theta2=math.nan,
             protocol="occupied", policy=None, days=DAYS):  # fmt: skip
    """One run's day rows: cost and discomfort ``loss`` per day (``weekend_loss`` on
    Saturdays and Sundays), occupied on the protocol's days."""
    rows = []
    for d in days:
        weekend = schedule.day_of_week(d) >= 5
        occupied = protocol == "everyday" or not weekend
        v = weekend_loss if (weekend and weekend_loss is not None) else loss
        rows.append({"method": method, "policy": policy or method, "occupant": occupant,
                     "seed": seed, "protocol": protocol, "day": d, "occupied": occupied,
                     "cost_eur": v, "discomfort": v if occupied else math.nan,
                     "theta1": HI1 if method != "baseline" and occupied else math.nan,
                     "theta2": (theta2 if method == "fixed" else 22.0)
                     if method != "baseline" and occupied else math.nan,
                     "z_c": 0.0, "t_ave_c": 21.0})  # fmt: skip
    return pd.DataFrame(rows)


def fixed(t2, loss, **kw):
    return run_rows("fixed", loss=loss, theta2=t2, policy=f"fixed-{HI1:g}-{t2:g}", **kw)


def tuner(method, seed, loss, occupant="comfort", **kw):
    return run_rows(method, loss=loss, seed=seed, occupant=occupant, **kw)


def comfort_sweep(occupant="comfort"):
    """baseline 10/day; fixed theta2 20/23/26 at 8/5/7; the rule 2; cpbo seeds 5 and 3.5,
    pbo seeds 6 and 9 (per day, both losses; the tuners are ``occupant``'s)."""
    tuners = [tuner(m, s, v, occupant) for m, s, v in
              (("cpbo", 0, 5.0), ("cpbo", 1, 3.5), ("pbo", 0, 6.0), ("pbo", 1, 9.0))]  # fmt: skip
    days = pd.concat([run_rows("baseline", loss=10.0), *tuners])
    refs = pd.concat([fixed(20.0, 8.0), fixed(23.0, 5.0), fixed(26.0, 7.0),
                      run_rows("rule", loss=2.0)])  # fmt: skip
    return days, refs


# --- learning share ------------------------------------------------------------------------
def test_learning_share_is_zero_at_the_constant_and_one_at_the_reference():
    share = mechanism.learning_share([5.0, 2.0, 3.5, 6.5], constant_loss=5.0, reference_loss=2.0)
    assert share == pytest.approx([0.0, 1.0, 0.5, -0.5])


def test_learning_share_refuses_a_reference_equal_to_the_constant():
    with pytest.raises(ValueError, match="reference_loss equals constant_loss.*undefined"):
        mechanism.learning_share(4.0, constant_loss=3.0, reference_loss=3.0)
    with pytest.raises(ValueError, match="finite"):
        mechanism.learning_share(4.0, constant_loss=math.nan, reference_loss=3.0)


# --- the references ------------------------------------------------------------------------
def test_reference_numbers_pick_the_best_constant_and_score_the_tuners_against_the_rule():
    days, refs = comfort_sweep()
    r = mechanism.reference_numbers(days, refs, "comfort")
    assert r["reference_improvement_pct"] == pytest.approx({"20": 20.0, "23": 50.0, "26": 30.0})
    assert r["reference_loss"]["23"] == pytest.approx(5.0 * 20)  # 20 occupied days
    assert r["best_constant_theta2_c"] == 23.0
    assert r["best_constant_improvement_pct"] == pytest.approx(50.0)
    assert r["rule_improvement_pct"] == pytest.approx(80.0)
    # cpbo 5 -> 0, 3.5 -> 0.5; pbo 6 -> -1/3, 9 -> -4/3
    assert (r["learning_share_cpbo_median"], r["learning_share_cpbo_min"],
            r["learning_share_cpbo_max"]) == pytest.approx((0.25, 0.0, 0.5))  # fmt: skip
    assert r["learning_share_pbo_max"] == pytest.approx(-1 / 3)
    assert "learning_share_note" not in r


def test_no_learning_share_when_the_rule_is_no_better_than_the_best_constant():
    days, refs = comfort_sweep()
    refs = pd.concat([refs[refs["method"] == "fixed"], run_rows("rule", loss=9.0)])
    r = mechanism.reference_numbers(days, refs, "comfort")
    assert r["learning_share_cpbo_median"] is None and "no better" in r["learning_share_note"]


def test_references_on_other_days_or_missing_are_refused():
    days, refs = comfort_sweep()
    with pytest.raises(ValueError, match="covers other days"):
        mechanism.reference_numbers(days, refs[refs["day"] != 43], "comfort")
    with pytest.raises(ValueError, match="references=True"):
        mechanism.reference_numbers(days, refs.iloc[0:0], "comfort")


def test_the_energy_occupant_scores_every_calendar_day():
    days, refs = comfort_sweep("energy")
    r = mechanism.reference_numbers(days, refs, "energy")  # 28 days of cost, same ratios
    assert r["reference_loss"]["20"] == pytest.approx(8.0 * 28)
    assert r["best_constant_improvement_pct"] == pytest.approx(50.0)


# --- weekdays, weekends and the setback baseline -------------------------------------------
def everyday_sweep():
    """Every-day protocol: the fair baseline 10/day every day; the setback baseline 10 on
    weekdays and 40 on weekends; cpbo 6 on weekdays and 3 on weekends (seed 0), 8 and 3
    (seed 1); the rule 4 on weekdays, 1 on weekends; fixed 20: 7 every day, 23: 5 and 20."""
    ev = {"protocol": "everyday"}
    days = pd.concat([run_rows("baseline", loss=10.0, **ev),
                      tuner("cpbo", 0, 6.0, weekend_loss=3.0, **ev),
                      tuner("cpbo", 1, 8.0, weekend_loss=3.0, **ev)])  # fmt: skip
    refs = pd.concat([fixed(20.0, 7.0, weekend_loss=7.0, **ev),
                      fixed(23.0, 5.0, weekend_loss=20.0, **ev),
                      run_rows("rule", loss=4.0, weekend_loss=1.0, **ev)])  # fmt: skip
    setback = run_rows("baseline", loss=10.0, weekend_loss=40.0, policy="baseline-setback", **ev)
    return days, refs, setback


def test_weekday_scores_leave_the_weekends_out():
    days, refs, _ = everyday_sweep()
    w = mechanism.weekday_numbers(days, refs, "comfort", methods=("cpbo",))
    assert (w["weekday_improvement_cpbo_median_pct"], w["weekday_improvement_cpbo_min_pct"],
            w["weekday_improvement_cpbo_max_pct"]) == pytest.approx((30.0, 20.0, 40.0))  # fmt: skip
    assert w["weekday_best_constant_theta2_c"] == 23.0  # 5 on weekdays (20 °C wins overall)
    assert w["weekday_improvement_best_constant_pct"] == pytest.approx(50.0)
    assert w["weekday_improvement_rule_pct"] == pytest.approx(60.0)
    r = mechanism.reference_numbers(days, refs, "comfort", methods=("cpbo",))
    assert r["best_constant_theta2_c"] == 20.0


def test_setback_scores_and_the_weekend_share_of_the_discomfort():
    days, _, setback = everyday_sweep()
    s = mechanism.setback_numbers(days, setback, "comfort", methods=("cpbo",))
    base = 20 * 10 + 8 * 40  # 20 weekdays, 8 weekend days
    seed0, seed1 = 20 * 6 + 8 * 3, 20 * 8 + 8 * 3
    assert s["setback_improvement_cpbo_max_pct"] == pytest.approx(100 * (base - seed0) / base)
    assert s["setback_improvement_cpbo_min_pct"] == pytest.approx(100 * (base - seed1) / base)
    assert s["setback_weekend_share"] == pytest.approx(8 * 40 / base)
    assert s["baseline_weekend_share"] == pytest.approx(8 / 28)
    with pytest.raises(ValueError, match="every-day"):
        mechanism.setback_numbers(days, setback.iloc[0:0], "comfort")


# --- the Monday effect ---------------------------------------------------------------------
def monday_runs(n_runs=6, seed=0):
    """MPC runs over four weeks (occupied protocol) with random theta: Tuesday-Friday
    t_ave = 5 + 0.7 b + 0.2 z, Monday t_ave = 4 + 0.57 b + 0.13 b_previous + 0.2 z, with b the
    bound that acts (20 degC when theta1 is below the cheapest daytime price)."""
    rng = np.random.default_rng(seed)
    p = cheapest_daytime_price()
    lo1 = config.THETA1_BOUNDS_EUR_PER_KWH[0]
    frames, expected_residuals = [], []
    for r in range(n_runs):
        rows, b_prev = [], math.nan
        for d in DAYS:
            dow = schedule.day_of_week(d)
            if dow >= 5:
                rows.append({"day": d, "occupied": False, "theta1": math.nan,
                             "theta2": math.nan, "z_c": 0.0, "t_ave_c": math.nan})  # fmt: skip
                continue
            t1 = float(rng.choice([lo1, HI1]))
            t2 = float(rng.uniform(20, 26))
            b = t2 if t1 >= p else 20.0
            z = float(rng.uniform(-5, 8))
            if dow == 0:
                t = 4 + 0.57 * b + 0.13 * (b_prev if math.isfinite(b_prev) else 0.0) + 0.2 * z
                if math.isfinite(b_prev):
                    expected_residuals.append(t - (5 + 0.7 * b + 0.2 * z))
            else:
                t = 5 + 0.7 * b + 0.2 * z
            rows.append({"day": d, "occupied": True, "theta1": t1, "theta2": t2, "z_c": z,
                         "t_ave_c": t})  # fmt: skip
            b_prev = b
        f = pd.DataFrame(rows).assign(method="cpbo", policy="cpbo", occupant="comfort", seed=r)
        frames.append(f)
    base = frames[0].assign(method="baseline", policy="baseline", occupant="both", seed=-1,
                            t_ave_c=99.0)  # must be left out
    return pd.concat([*frames, base], ignore_index=True), expected_residuals


def test_monday_effect_recovers_the_offset_and_both_bounds_coefficients():
    days, _ = monday_runs()
    first_mondays = days[(days["day"] == 42) & (days["method"] != "baseline")]
    days = days.drop(first_mondays.index)  # every Monday left has its Friday
    _, residuals = monday_runs()
    m = mechanism.monday_effect(days)
    assert m["n_mondays"] == m["n_mondays_with_previous"] == 6 * 3
    assert m["offset_k"] == pytest.approx(np.mean(residuals), abs=TOL)
    assert m["own_k_per_k"] == pytest.approx(0.57, abs=TOL)
    assert m["previous_k_per_k"] == pytest.approx(0.13, abs=TOL)


def test_monday_effect_uses_the_bound_that_acts_and_keeps_first_mondays_in_the_offset():
    days, _ = monday_runs()
    m = mechanism.monday_effect(days)
    assert m["n_mondays"] == 6 * 4 and m["n_mondays_with_previous"] == 6 * 3
    assert m["own_k_per_k"] == pytest.approx(0.57, abs=TOL)
    res = mechanism.weekday_trend_residuals(days)
    assert np.abs(res.loc[res["weekday"].between(1, 4), "residual"]).max() < TOL
    # with theta2 in place of the bound that acts, the Tuesday-Friday plane no longer fits
    wrong = days.assign(theta1=np.where(days["occupied"], HI1, np.nan))
    res = mechanism.weekday_trend_residuals(wrong)
    assert np.abs(res.loc[res["weekday"].between(1, 4), "residual"]).max() > 0.1


def test_monday_effect_without_enough_rows_is_nan_not_an_error():
    days, _ = monday_runs(n_runs=1)
    one_week = days[days["day"] < 49]
    m = mechanism.monday_effect(one_week)  # one Monday, no Friday before it
    assert m["n_mondays"] == 1 and m["n_mondays_with_previous"] == 0
    assert math.isfinite(m["offset_k"]) and math.isnan(m["own_k_per_k"])
    with pytest.raises(ValueError, match="lacks columns"):
        mechanism.monday_effect(days.drop(columns="t_ave_c"))


# --- masking by theta1 ---------------------------------------------------------------------
def test_masking_shares():
    p = cheapest_daytime_price()
    lo, hi = config.THETA1_BOUNDS_EUR_PER_KWH
    days = pd.DataFrame({"method": ["cpbo"] * 4 + ["pbo"] * 2 + ["cpbo"],
                         "occupied": [True] * 6 + [False],
                         "theta1": [lo, p - 1e-4, p, hi, lo, lo, lo]})  # fmt: skip
    m = mechanism.masking_numbers(days)
    assert m["theta1_masked_range_share"] == pytest.approx((p - lo) / (hi - lo))
    assert 0.5 < m["theta1_masked_range_share"] < 0.9  # the price profile's: about 71 %
    assert m["theta1_masked_days_share_cpbo"] == pytest.approx(0.5)  # p itself admits theta2
    assert m["theta1_masked_days_share_pbo"] == 1.0
    with pytest.raises(ValueError, match="theta1_bounds"):
        mechanism.masking_numbers(days, theta1_bounds=(0.1, 0.1))


# --- what the notebooks record -------------------------------------------------------------
def test_mechanism_numbers_gather_every_part_for_one_occupant():
    days, refs, setback = everyday_sweep()
    energy = tuner("cpbo", 0, 1.0, occupant="energy", protocol="everyday")  # another occupant's
    both = pd.concat([days, energy])
    n = mechanism.mechanism_numbers(both, refs, setback, "comfort", methods=("cpbo",))
    assert n["weekday_improvement_cpbo_median_pct"] == pytest.approx(30.0)  # energy run left out
    assert n["setback_weekend_share"] == pytest.approx(8 * 40 / (20 * 10 + 8 * 40))
    assert n["best_constant_theta2_c"] == 20.0 and n["theta1_masked_days_share_cpbo"] == 0.0
    # the Mondays of the comfort tuners (2 seeds) and the references (2 fixed, the rule)
    assert n["monday_n_mondays"] == 5 * 4 and math.isnan(n["monday_offset_k"])  # b, z constant
    n = mechanism.mechanism_numbers(days, refs, setback.iloc[0:0], "comfort", methods=("cpbo",))
    assert "setback_weekend_share" not in n


def test_reference_runs_are_the_best_constant_and_the_rule():
    _, refs, _ = everyday_sweep()
    r = mechanism.reference_runs(refs, 23.0)
    assert set(r["best_constant"]["policy"]) == {f"fixed-{HI1:g}-23"}
    assert set(r["rule"]["method"]) == {"rule"}
    with pytest.raises(ValueError, match="no fixed theta2 = 21"):
        mechanism.reference_runs(refs, 21.0)
    # every day of the chosen run, also the weekends without a proposal (occupied protocol)
    _, refs = comfort_sweep()
    assert sorted(mechanism.reference_runs(refs, 23.0)["best_constant"]["day"]) == DAYS


def test_the_texts_are_built_from_the_numbers_and_name_what_is_missing():
    days, refs, setback = everyday_sweep()
    n = mechanism.mechanism_numbers(days, refs, setback, "comfort", methods=("cpbo",))
    # the texts name both tuners: give static PBO the same numbers as contextual PBO
    n.update({k.replace("cpbo", "pbo"): v for k, v in n.items() if "cpbo" in k})
    n.update(n_seeds=2, n_occupied_days=28, improvement_cpbo_median_pct=12.34,
             improvement_pbo_median_pct=-5.0)  # fmt: skip
    text = mechanism.comfort_markdown({"everyday": n})
    assert "θ2 = 20 °C at max Θ1" in text and "contextual PBO's median 12.3 %" in text
    assert f"{n['setback_improvement_cpbo_median_pct']:.1f} %" in text
    assert f"the lower {100 * n['theta1_masked_range_share']:.0f} % of Θ1" in text
    assert "Mondays after a weekend heated like any day" in text
    n["learning_share_cpbo_median"], n["learning_share_note"] = None, "the rule is no better"
    n["monday_offset_k"] = None
    text = mechanism.comfort_markdown({"everyday": n})
    assert "no learning share: the rule is no better" in text and "not recorded" in text
