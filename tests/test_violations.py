"""The MPC's bound violations per day: the one definition of K h, the capacity split (valve at
its limit over the lead steps) against the MPC's own, and the summary over run-days; on
hand-made step tables whose answers are computed by hand."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import violations as V
from cpbo_lite.config import DAY_S, STEP_S
from cpbo_lite.engine import violation_kh
from cpbo_lite.mpc import MPCSettings


def _day(day: int, y, lower, valve, success=True) -> pd.DataFrame:
    n = len(y)
    return pd.DataFrame({"time_s": day * DAY_S + STEP_S * np.arange(n), "y_next_c": y,
                         "lower_c": lower, "valve": valve, "success": success})  # fmt: skip


def test_capacity_needs_the_valve_full_over_the_lead_steps():
    # 6 steps, bound 22 from step 3 on; the temperature misses it by 1 K on steps 3-5
    y = [21.0, 21.0, 21.0, 21.0, 21.0, 21.0]
    lower = [15.0, 15.0, 15.0, 22.0, 22.0, 22.0]
    full = _day(50, y, lower, [1.0] * 6)
    d = V.day_violations(full, lead_steps=2)
    assert d.loc[50, "violation_kh"] == pytest.approx(0.75)  # 3 steps x 1 K x 0.25 h
    assert d.loc[50, "lower_kh"] == pytest.approx(0.75) and d.loc[50, "upper_kh"] == 0.0
    assert d.loc[50, "capacity_kh"] == pytest.approx(0.75) and d.loc[50, "own_kh"] == 0.0
    assert d.loc[50, "max_lower_c"] == 22.0
    # the valve opened fully only on step 2: step 3 lacks the lead, steps 4 and 5 have it
    late = _day(50, y, lower, [0.0, 0.0, 1.0, 1.0, 1.0, 1.0])
    d = V.day_violations(late, lead_steps=2)
    assert d.loc[50, "capacity_kh"] == pytest.approx(0.5)  # steps 4 and 5
    assert d.loc[50, "own_kh"] == pytest.approx(0.25)  # step 3
    # a valve short of full (0.9) while the bound is missed is the MPC's own violation, and
    # breaks the lead of the step after it
    d = V.day_violations(_day(50, y, lower, [1.0, 1.0, 1.0, 1.0, 0.9, 1.0]), lead_steps=2)
    assert d.loc[50, "capacity_kh"] == pytest.approx(0.25)  # step 3 only
    assert d.loc[50, "own_kh"] == pytest.approx(0.5)
    # within the valve tolerance counts as full
    d = V.day_violations(_day(50, y, lower, [1.0 - 1e-4] * 6), lead_steps=2)
    assert d.loc[50, "own_kh"] == 0.0


def test_upper_violations_are_capacity_with_the_valve_closed_and_days_split():
    y = [27.0, 27.0, 20.0, 26.5]
    steps = pd.concat([_day(60, y, 15.0, [0.0, 0.0, 0.0, 0.2]),
                       _day(61, [20.0, 19.0, 20.0, 20.0], 20.0, [1.0, 1.0, 1.0, 1.0],
                            success=[True, False, True, True])])  # fmt: skip
    d = V.day_violations(steps, upper_c=26.0, lead_steps=1)
    assert list(d.index) == [60, 61]
    # day 60: 1 K over on steps 0-1 (step 0 lacks a lead step), 0.5 K on step 3 (valve open)
    assert d.loc[60, "upper_kh"] == pytest.approx(0.25 * 2.5) and d.loc[60, "lower_kh"] == 0
    assert d.loc[60, "capacity_kh"] == pytest.approx(0.25)
    assert d.loc[60, "own_kh"] == pytest.approx(0.25 * 1.5)
    # day 61 follows a gap in time (day 60's four steps end at 01:00): its step 0 has no lead
    # step; 1 K under on step 1 with its lead full
    assert d.loc[61, "capacity_kh"] == pytest.approx(0.25) and d.loc[61, "own_kh"] == 0.0
    assert d.loc[61, "failed_solves"] == 1
    # the one definition: the day's total is engine.violation_kh of its steps
    s60 = steps[steps["time_s"] < 61 * DAY_S]
    assert d.loc[60, "violation_kh"] == violation_kh(s60["y_next_c"], s60["lower_c"],
                                                     np.full(len(s60), 26.0))  # fmt: skip


def test_the_lead_runs_across_midnight():
    n = 96  # two whole days, the bound missed by 1 K on the first step of the second
    y = np.full(2 * n, 21.0)
    y[n] = 19.0
    valve = np.zeros(2 * n)
    valve[n - 2 : n + 1] = 1.0  # fully open from 23:30 on the first day
    steps = _day(50, y, 20.0, valve)
    assert V.day_violations(steps, lead_steps=2).loc[51, "capacity_kh"] == pytest.approx(0.25)
    assert V.day_violations(steps, lead_steps=3).loc[51, "own_kh"] == pytest.approx(0.25)


def test_bad_step_tables_are_refused():
    good = _day(50, [20.0, 20.0], 20.0, [1.0, 1.0])
    with pytest.raises(ValueError, match="lower_c"):
        V.day_violations(good.drop(columns="lower_c"))
    with pytest.raises(ValueError, match="baseline has no MPC bounds"):
        V.day_violations(good.assign(lower_c=np.nan))
    with pytest.raises(ValueError, match="increase"):
        V.day_violations(good.iloc[::-1])


def _run(method, seed, steps, learns=True):
    cfg = SimpleNamespace(method=method, occupant="energy", seed=seed, protocol="occupied",
                          learns=learns, mpc=MPCSettings())  # fmt: skip
    return SimpleNamespace(config=cfg, steps=steps)


def test_summary_over_run_days():
    y, lower = [21.0] * 8, [15.0] * 4 + [22.0] * 4
    big = _day(50, [17.0] * 8, lower, [1.0] * 8)  # 4 steps x 5 K: 5 K h, all capacity
    small = _day(50, y, lower, [0.0] * 8)  # 4 steps x 1 K: 1 K h, the MPC's own
    none = _day(51, [23.0] * 8, lower, [0.0] * 8)
    runs = [_run("cpbo", 0, pd.concat([big, none])), _run("pbo", 1, pd.concat([small, none])),
            _run("baseline", 0, small.assign(lower_c=np.nan), learns=False)]  # fmt: skip
    table = V.run_violations(runs, lead_steps=2)
    assert len(table) == 4 and set(table["method"]) == {"cpbo", "pbo"}
    n = V.violation_numbers(table, above_kh=0.5)
    assert n["n_runs"] == 2 and n["n_days"] == 4 and n["percentile"] == 95.0
    assert n["all"]["max_kh"] == pytest.approx(5.0) and n["all"]["median_kh"] == pytest.approx(0.5)
    assert n["all"]["high_kh"] == pytest.approx(np.percentile([5.0, 1.0, 0.0, 0.0], 95))
    assert n["own"]["max_kh"] == pytest.approx(1.0)
    assert n["all"]["share_above_kh"] == 0.5 and n["own"]["share_above_kh"] == 0.25
    assert n["capacity_share"] == pytest.approx(5.0 / 6.0)
    assert n["days_above"] == 2 and n["days_above_own"] == 1 and n["failed_solves"] == 0
    assert n["worst"] == {"method": "cpbo", "seed": 0, "day": 50, "violation_kh": 5.0,
                          "capacity_kh": 5.0, "max_lower_c": 22.0}  # fmt: skip
    with pytest.raises(ValueError, match="no tuned run"):
        V.run_violations(runs[2:])
