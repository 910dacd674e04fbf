"""Summaries of tuning runs (:mod:`cpbo_lite.analysis`): cumulative sums, improvements,
slopes, where theta2 acts in a learned mapping, the numbers the notebooks record, on
hand-made per-day frames."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import analysis, occupants
from cpbo_lite.config import DAY_S, STEP_S
from cpbo_lite.schedule import cheapest_daytime_price


def _days(method, losses_by_seed, col):
    rows = []
    for seed, losses in losses_by_seed.items():
        for i, v in enumerate(losses):
            rows.append({"method": method, "seed": seed, "day": 42 + i, col: v})
    return pd.DataFrame(rows)


def test_cumulative_running_average_and_improvement_hand_computed():
    d = _days("pbo", {0: [3.0, 1.0, 2.0], 1: [1.0, 1.0, 1.0]}, "cost_eur")
    cum = analysis.cumulative_loss(d, "energy")
    np.testing.assert_allclose(cum[0], [3, 4, 6])
    np.testing.assert_allclose(analysis.running_average_loss(d, "energy")[0], [3, 2, 2])
    tot = analysis.total_loss(d, "energy")
    np.testing.assert_allclose(tot.to_numpy(), [6.0, 3.0])
    imp = analysis.relative_improvement_pct(8.0, tot)
    np.testing.assert_allclose(imp, [25.0, 62.5])  # 100 (8 - 6) / 8, 100 (8 - 3) / 8
    summ = analysis.summarize_improvement(imp)
    assert summ["median"] == pytest.approx(43.75) and summ["min"] == 25.0
    with pytest.raises(ValueError, match="baseline_total"):
        analysis.relative_improvement_pct(0.0, tot)
    with pytest.raises(ValueError, match="occupant"):
        analysis.cumulative_loss(d, "money")
    ragged = d.iloc[:-1]
    with pytest.raises(ValueError, match="different days"):
        analysis.loss_matrix(ragged, "energy")


def test_fitted_slope():
    z = np.linspace(-5, 8, 14)
    assert analysis.fitted_slope(z, 20.0 + 0.5 * z) == pytest.approx(0.5)
    m = pd.DataFrame({"z": np.r_[z, z], "theta1": 0.1019,
                      "theta2": np.r_[21 + 0 * z, 23 + 0 * z]})  # fmt: skip
    assert analysis.active_slope(m) == (pytest.approx(0.0, abs=1e-12), "")
    with pytest.raises(ValueError, match="spread"):
        analysis.fitted_slope(np.ones(3), np.arange(3.0))


def test_improvement_table_against_the_single_baseline():
    base = _days("baseline", {-1: [10.0, 10.0]}, "discomfort").assign(occupant="both")
    pbo = _days("pbo", {0: [12.0, 10.0], 1: [5.0, 5.0]}, "discomfort").assign(occupant="comfort")
    cpbo = _days("cpbo", {0: [8.0, 8.0]}, "discomfort").assign(occupant="comfort")
    energy = _days("cpbo", {0: [1.0, 1.0]}, "discomfort").assign(occupant="energy")
    tab = analysis.improvement_table(pd.concat([base, pbo, cpbo, energy]), "comfort")
    assert list(tab["method"]) == ["pbo", "pbo", "cpbo"]
    # -R_T^sum: baseline 20; pbo 22 and 10 -> -10 % and +50 %; cpbo 16 -> +20 %
    np.testing.assert_allclose(tab["improvement_pct"], [-10.0, 50.0, 20.0])
    with pytest.raises(ValueError, match="no runs"):
        analysis.improvement_table(pd.concat([pbo, cpbo]), "comfort")


def test_context_theta2_recipes_hand_computed():
    # two seeds of contextual PBO over 4 days; theta2 vs the target clip(z + 20, [20, 26])
    days = pd.DataFrame({
        "method": ["cpbo"] * 8, "occupant": ["comfort"] * 8, "seed": [0] * 4 + [1] * 4,
        "day": [42, 43, 44, 45] * 2, "z_c": [-1.0, 2.0, 3.0, 7.5] * 2,
        "theta2": [22.0, 21.0, 24.0, 26.0, 20.0, 23.0, 22.0, 27.0],
    })  # fmt: skip
    assert analysis.contexts_seen(days) == (-1.0, 7.5)
    np.testing.assert_array_equal(occupants.theta2_target_c(days["z_c"]), [20, 22, 23, 26] * 2)
    # second half = days 44, 45: |24 - 23|, |26 - 26|, |22 - 23|, |27 - 26| -> mean 0.75
    assert analysis.theta2_tracking_error(days).to_dict() == {"cpbo": 0.75}
    z = np.linspace(-10, 10, 5)
    m = pd.DataFrame({"z": np.r_[z, z], "theta1": 0.1019,
                      "theta2": np.r_[21 + 0.5 * z, 22 + 0.5 * z]})  # fmt: skip
    m.loc[m["z"] == 10.0, "theta2"] = 0.0  # outside the range seen: must not count
    assert analysis.active_slope(m, (-5.0, 5.0))[0] == pytest.approx(0.5)
    imp = pd.DataFrame({"method": ["pbo", "pbo", "cpbo"], "improvement_pct": [-1.0, 2.0, 0.0]})
    assert analysis.seeds_worse_than_baseline(imp) == {"pbo": 1, "cpbo": 0}
    with pytest.raises(ValueError, match="no runs"):
        analysis.contexts_seen(days, "pbo")


def test_spread_over_seeds():
    tab = pd.DataFrame([[1.0, 2.0, 3.0, 4.0, 5.0]], columns=range(5))
    s = analysis.spread(tab).iloc[0]
    assert (s["mean"], s["min"], s["max"], s["q25"], s["q75"]) == (3.0, 1.0, 5.0, 2.0, 4.0)
    assert s["median"] == 3.0 and analysis.SPREAD_CENTRE == "median"
    assert analysis.SPREAD_BAND == ("q25", "q75")


def test_slopes_and_shares_use_the_active_points_only():
    p = cheapest_daytime_price()
    z = np.linspace(-10, 10, 5)
    # seed 0 acts everywhere with theta2* = 21 + 0.5 z; seed 1 never acts (theta1* too low)
    # and its inert theta2* falls steeply with z: it must change neither slope nor bound
    m = pd.DataFrame({"z": np.r_[z, z], "seed": [0] * 5 + [1] * 5,
                      "theta1": [0.1019] * 5 + [0.09] * 5,
                      "theta2": np.r_[21 + 0.5 * z, 26 - 0.3 * (z + 10)]})  # fmt: skip
    slope, why = analysis.active_slope(m)
    assert slope == pytest.approx(0.5) and why == ""
    assert analysis.active_share(m) == 0.5
    assert analysis.active_share(m, (-5.0, 5.0)) == 0.5
    cur = analysis.mapping_curves(m, p)
    np.testing.assert_allclose(cur["active_share"], 0.5)
    np.testing.assert_allclose(cur["max"], np.maximum(21 + 0.5 * z, 20.0))  # seed 0's bound
    np.testing.assert_allclose(cur["min"], np.minimum(21 + 0.5 * z, 20.0))  # seed 1 at 20 C
    # fewer than two active points: NaN with the reason, not a slope through noise
    one = m[(m["seed"] == 1) | (m["z"] == 0.0)]
    slope, why = analysis.active_slope(one)
    assert np.isnan(slope) and why.startswith("1 of 6 mapping points")
    assert np.isnan(analysis.active_slope(m[m["z"] == 0.0])[0])  # two points, one context


def _energy_days(costs_by_method):
    """Per-day rows of runs with the given daily costs, days 42 (a Monday) on."""
    rows = []
    for (method, seed), costs in costs_by_method.items():
        for i, c in enumerate(costs):
            rows.append({"method": method, "occupant": "both" if method == "baseline" else
                         "energy", "seed": seed, "protocol": "occupied", "day": 42 + i,
                         "cost_eur": c, "occupied": (i % 7) < 5, "theta1": 0.09, "theta2": 21.0,
                         "mpc_solve_ms_median": 1.0, "mpc_fallbacks": 0})  # fmt: skip
    return pd.DataFrame(rows)


def test_energy_numbers_split_weekdays_and_weekends_and_the_running_average():
    # a week: weekdays 10 EUR under the baseline, weekends 5; the tuned run 8 on weekdays
    # and 10 on weekends; every day counts in the total
    base = [10.0] * 5 + [5.0] * 2
    tuned = [8.0] * 5 + [10.0] * 2
    d = _energy_days({("baseline", -1): base, ("pbo", 0): tuned, ("cpbo", 0): tuned})
    n = analysis.energy_numbers(d)
    assert n["cost_reduction_pbo_pct"] == pytest.approx(100 * (60 - 60) / 60)
    assert n["cost_reduction_weekdays_cpbo_pct"] == pytest.approx(20.0)
    assert n["cost_reduction_weekends_cpbo_pct"] == pytest.approx(-100.0)
    assert n["protocol"] == "occupied" and n["n_days"] == 7 and n["n_seeds"] == 1
    # over this week the baseline's running average falls (its cheap days come last), the
    # tuned runs' rises
    assert n["running_average_decreases_baseline"] == 1
    assert n["running_average_decreases_pbo"] == 0 and n["running_average_slope_pbo_eur_per_day"] > 0
    falling = _energy_days({("baseline", -1): list(np.linspace(20, 5, 20)),
                            ("pbo", 0): [9.0] * 20, ("cpbo", 0): list(np.linspace(12, 2, 20))})
    n = analysis.energy_numbers(falling)
    assert n["running_average_decreases_baseline"] == 1 and n["running_average_decreases_cpbo"] == 1
    assert n["running_average_decreases_pbo"] == 0  # flat: slope 0 is not a decrease
    with pytest.raises(ValueError, match="mix protocols"):
        analysis.energy_numbers(pd.concat([d, d.assign(protocol="everyday")]))


def test_online_week_numbers_hand_made():
    run = pd.DataFrame({"method": "cpbo", "seed": 0, "day": [43, 44, 45, 46, 47],
                        "theta1": [0.1, 0.1019, 0.09, 0.1, np.nan],
                        "theta2": [21.0, 25.0, 24.0, 22.0, np.nan],
                        "cost_eur": [10.0, 12.0, 11.0, 9.0, 3.0], "q": [0.0, 0.0, 1.0, 1.0, np.nan],
                        "occupied": [True, True, True, True, False], "z_c": 0.0})  # fmt: skip
    week = analysis.online_week(run, 44, 7)
    assert list(week.index) == [44, 45, 46, 47]
    n = analysis.online_week_numbers(week, seed=0, start_day=44, protocol="occupied")
    assert n["q_d45"] == 1 and n["q_d47"] is None and n["occupied_d47"] == 0
    assert n["effective_lower_d44_c"] == 25.0 and n["effective_lower_d45_c"] == 20.0
    assert np.isnan(n["effective_lower_d47_c"]) and np.isnan(n["theta1_d47"])
    with pytest.raises(ValueError, match="no day"):
        analysis.online_week(run, 60, 7)


def test_week_threshold_bites_in_the_occupied_hours_only():
    t = 43 * DAY_S + STEP_S * np.arange(5 * 96)  # Tuesday .. Saturday
    steps = pd.DataFrame({"time_s": t, "price": 0.1})
    th, above = analysis.week_threshold(steps, pd.Series({43: 0.09, 44: 0.1019, 45: 0.09,
                                                          46: 0.09, 47: 0.09}))  # fmt: skip
    day = (t // DAY_S).astype(int)
    hour = (t % DAY_S) / 3600
    assert np.isnan(th[day == 47]).all()  # Saturday: theta has no effect
    assert not above[day == 44].any()  # price 0.1 <= theta1 0.1019
    np.testing.assert_array_equal(above[day == 43], (hour[day == 43] >= 7) & (hour[day == 43] < 19))
    th, above = analysis.week_threshold(steps, 0.09, "everyday")
    assert above[day == 47].sum() == 48  # every day's 12 occupied hours


def test_the_day45_mechanism_is_found_on_the_day_compared_with():
    """q_t = 1 after a previous occupied day with a higher effective bound and a higher cost;
    a Monday compares with Friday (the weekend has no answer)."""
    hi, lo = 0.1019, 0.09  # theta1: theta2 acts at hi (above the cheapest daytime price)
    run = pd.DataFrame({"method": "cpbo", "seed": 3, "day": [44, 45, 46, 47, 48, 49],
                        "occupied": [True, True, True, False, False, True],
                        "theta1": [hi, lo, hi, np.nan, np.nan, lo],
                        "theta2": [25.0, 25.0, 24.0, np.nan, np.nan, 21.0],
                        "cost_eur": [200.0, 150.0, 180.0, 50.0, 50.0, 170.0],
                        "q": [np.nan, 1.0, 0.0, np.nan, np.nan, 1.0]})  # fmt: skip
    other = run.assign(seed=4, q=[np.nan, 0.0, 0.0, np.nan, np.nan, 0.0])
    a = analysis.exploration_answers(pd.concat([run, other]))
    mine = a[a["seed"] == 3].set_index("day")
    assert list(mine.index) == [45, 46, 49] and mine.loc[49, "previous_day"] == 46
    assert mine.loc[45, "previous_lower_c"] == 25.0 and mine.loc[45, "lower_c"] == 20.0
    assert list(mine["mechanism"]) == [True, False, True]  # 49: 24 C, 180 EUR on day 46
    assert not a.loc[a["seed"] == 4, "mechanism"].any()  # q = 0 everywhere
    n = analysis.exploration_numbers(a)
    assert n == {"n_seeds": 2, "answered_days": 6, "prefer_today_days": 2, "mechanism_days": 2,
                 "seeds_with_mechanism": [3], "example_day": 45, "example_day_answered": 2,
                 "example_day_prefer_today": 1, "example_day_seeds": [3]}  # fmt: skip
    # a higher bound that did not cost more is not the mechanism
    cheap = run.assign(cost_eur=[100.0, 150.0, 180.0, 50.0, 50.0, 170.0])
    assert analysis.exploration_numbers(analysis.exploration_answers(cheap))["example_day_seeds"] == []
    with pytest.raises(ValueError, match="one method"):
        analysis.exploration_numbers(pd.concat([a, a.assign(method="pbo")]))
