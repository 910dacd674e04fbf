"""The closed-loop engine and the experiments of notebooks 01/02, on the tests' stand-in
building."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from standin_building import StandInBuilding

from cpbo_lite import engine
from cpbo_lite.arx import ARXSettings
from cpbo_lite.config import DAY_S, STEP_S
from cpbo_lite.engine import (
    arx_data,
    arx_history,
    daily_cost_eur,
    run_steps,
    sample_bounds,
    total_cost_eur,
    violation_kh,
)
from cpbo_lite.excitation import ExcitationSettings
from cpbo_lite.experiments import (
    SysIdSettings,
    arx_error_sources,
    arx_error_text,
    run_closed_loop,
    run_identification,
)
from cpbo_lite.mpc import MPCSettings

SHORT = SysIdSettings(
    warmup_start_day=33,
    excitation_start_day=35,
    excitation_end_day=42,
    test_end_day=44,
    excitation=ExcitationSettings(seed=4),
    arx=ARXSettings(),
)


@pytest.fixture(scope="module")
def sysid():
    return run_identification(StandInBuilding(), SHORT)


def test_identification_tables_and_alignment(sysid):
    r = sysid
    assert len(r.warmup) == 2 * 96 and len(r.train) == 7 * 96 and len(r.test) == 2 * 96
    for df in (r.warmup, r.train, r.test):
        # the step table is a chain: each step starts where the previous ended
        np.testing.assert_array_equal(df["y_c"].to_numpy()[1:], df["y_next_c"].to_numpy()[:-1])
        np.testing.assert_allclose(np.diff(df["time_s"]), STEP_S)
    assert r.train["time_s"].iloc[0] == 35 * DAY_S and r.test["time_s"].iloc[0] == 42 * DAY_S
    assert r.train["y_c"].iloc[0] == r.warmup["y_next_c"].iloc[-1]
    assert set(np.unique(r.train["valve"])) == {0.0, 1.0}  # bang-bang
    assert r.test["valve"].between(0, 1).all() and r.test["valve"].nunique() > 10  # PI
    assert r.model.span["start_s"] == 35 * DAY_S and r.model.span["n_samples"] == 7 * 96
    y, U, t = arx_data(r.train)
    assert U.shape == (7 * 96, 3) and np.isfinite(U).all()


def test_identification_quality_and_determinism(sysid):
    # the stand-in has unmodelled internal gains, so the ARX cannot be exact; these bands are
    # a sanity check (measured 0.12 / 0.28 C; other seeds 0.12-0.15 / 0.07-0.28), far from a broken fit (> 1 C)
    assert 0.0 < sysid.mae_train_c < 0.3
    assert 0.0 < sysid.mae_test_c < 0.6
    again = run_identification(StandInBuilding(), SHORT)
    assert again.mae_train_c == sysid.mae_train_c
    np.testing.assert_array_equal(again.model.a, sysid.model.a)


def test_closed_loop_same_start_state_and_cheaper(sysid):
    res = run_closed_loop(
        StandInBuilding(), sysid.model, (0.1, 20.0), start_day=43, days=1, warmup_start_day=41
    )
    m, b = res.mpc, res.baseline
    assert len(m) == len(b) == 96
    assert m["y_c"].iloc[0] == b["y_c"].iloc[0]  # the same state
    np.testing.assert_array_equal(m["time_s"], b["time_s"])
    # the baseline rerun from the saved state equals a fresh baseline run from day 41
    fresh = StandInBuilding()
    fresh.reset(41 * DAY_S)
    run_steps(fresh, 41 * DAY_S, 2 * 96)
    again = run_steps(fresh, 43 * DAY_S, 96)
    np.testing.assert_allclose(again["reaQHea_y"], b["reaQHea_y"], rtol=1e-12)
    s = res.summary()
    assert s["fallbacks"] == 0 and s["solves"] == 96
    assert s["mpc_cost_eur"] < s["baseline_cost_eur"]  # economic MPC at the 20 C floor
    assert s["mpc_violation_kh"] < 1.0  # model error only; measured ~0.1 K h on this day
    assert (m["status"] == "optimal").all() and m["solve_ms"].gt(0).all()
    # daily costs add up to the total
    assert daily_cost_eur(m).sum() == pytest.approx(s["mpc_cost_eur"], rel=1e-12)
    # the bounds Fig. 3 draws are the ones the MPC imposed on each step's outcome (the last
    # step's differs only in the price, which the table does not have beyond its end)
    _, lo, _ = sample_bounds(m, res.theta)
    np.testing.assert_array_equal(lo[:-1], m["lower_c"].to_numpy()[:-1])
    # at theta2 = 20 C theta1 cannot act; at 22 C it chooses between 22 and 20 C on this
    # weekday (day 43, a Tuesday), whose prices lie inside Theta_1
    assert res.theta1_has_no_effect()
    assert not dataclasses.replace(res, theta=(0.1, 22.0)).theta1_has_no_effect()


def test_cost_and_violation_integrals():
    steps = pd.DataFrame(
        {
            "time_s": [0.0, 900.0],
            "q_mean_w": [100e3, 200e3],  # W
            "price": [0.1, 0.05],  # EUR/kWh
        }
    )
    # 100 kW * 0.25 h * 0.1 + 200 kW * 0.25 h * 0.05 = 2.5 + 2.5 EUR
    assert total_cost_eur(steps) == pytest.approx(5.0)
    # 1 K below for one step (0.25 h) and 2 K above for one step: 0.75 K h
    assert violation_kh([19.0, 28.0, 22.0], [20.0, 15.0, 15.0], [26.0] * 3) == pytest.approx(0.75)
    with pytest.raises(ValueError, match="shapes"):
        violation_kh([1.0], [1.0, 2.0], [3.0])


def test_sample_bounds_of_a_step_table():
    """The bounds on each step's outcome y_next_c, at its end t_{k+1} with the next step's
    price (the last step holds its own), under the protocol and with the settings' bounds
    (the rule itself: test_schedule.py)."""
    cases = ((40, "everyday", True), (42, "everyday", True), (42, "occupied", True),
             (40, "occupied", False))
    for day_no, protocol, occupied in cases:
        day = day_no * DAY_S  # day 40 is a Saturday, 42 a Monday
        steps = pd.DataFrame({"time_s": [day + 6.75 * 3600, day + 7 * 3600, day + 7.25 * 3600],
                              "price": [0.2, 0.09, 0.101]})  # fmt: skip
        t_end, lo, up = sample_bounds(steps, (0.1, 23.0), protocol)
        np.testing.assert_array_equal(t_end, day + np.array([7.0, 7.25, 7.5]) * 3600)
        np.testing.assert_array_equal(lo, [23.0, 20.0, 20.0] if occupied else [15.0] * 3)
        np.testing.assert_array_equal(up, [26.0] * 3)
    s = MPCSettings(high_price_lower_c=21.0, night_lower_c=16.0, upper_c=25.0)
    _, lo, up = sample_bounds(steps, (0.1, 23.0), "occupied", s)
    np.testing.assert_array_equal(lo, [16.0] * 3)
    _, lo, up = sample_bounds(steps, (0.1, 23.0), "everyday", s)
    np.testing.assert_array_equal(lo, [23.0, 21.0, 21.0])
    np.testing.assert_array_equal(up, [25.0] * 3)
    assert sample_bounds(steps.iloc[:0], (0.1, 23.0))[1].size == 0


def test_history_and_settings_errors(sysid):
    ys, us = arx_history(sysid.train, 10)
    assert ys.shape == (11,) and us.shape == (10, 3)
    assert ys[-1] == sysid.train["y_next_c"].iloc[-1]
    with pytest.raises(ValueError, match="at least 11"):
        arx_history(sysid.train.iloc[:5], 10)
    with pytest.raises(ValueError, match="warmup_start_day"):
        SysIdSettings(excitation_start_day=50, excitation_end_day=45)
    with pytest.raises(ValueError, match="theta1"):
        run_closed_loop(StandInBuilding(), sysid.model, (0.5, 20.0))


def test_energy_meter_gives_the_mean_power_of_each_step():
    """With the building's cumulative heat energy [J] (the FMU's meter reaEHea_y) the step's
    mean power is its increment over 900 s, not the end-of-step sample of reaQHea_y; a
    building without one gives that sample."""

    class Metered:
        heat_energy_j = 1.0e9

    b = Metered()
    m = engine.EnergyMeter(b)
    b.heat_energy_j += 9.0e7
    assert m.mean_power_w({"reaQHea_y": 5.0}) == 1.0e5
    b.heat_energy_j += 4.5e7
    assert m.mean_power_w({"reaQHea_y": 5.0}) == 5.0e4
    assert engine.EnergyMeter(object()).mean_power_w({"reaQHea_y": 5.0}) == 5.0


def test_error_sources_split_the_one_step_error_by_the_valve(sysid):
    """On the stand-in: the bang-bang training data are all closed or open, the PI's test
    data mostly not; the saturated and partial one-step errors average to the whole."""
    res = sysid
    src = arx_error_sources(res)
    assert src["valve_saturated_share_train"] == 1.0
    assert src["valve_saturated_share_test"] < 0.9
    assert 0.0 < src["valve_partial_median_test"] < 1.0
    _, U, _ = arx_data(res.test)
    sat = (U[:, 0] <= 0.02) | (U[:, 0] >= 0.98)
    prev = sat[res.model.n - 1 : -1]
    whole = (src["mae_one_step_test_saturated_c"] * prev.sum()
             + src["mae_one_step_test_partial_c"] * (~prev).sum()) / prev.size  # fmt: skip
    assert whole == pytest.approx(src["mae_one_step_test_c"])
    assert 0.0 < src["mae_one_step_test_c"] < res.mae_test_c  # one step errs less than a week


def test_error_text_follows_the_numbers():
    sysid = {"mae_test_c": 0.39, "valve_saturated_share_train": 1.0,
             "valve_saturated_share_test": 0.67, "valve_partial_median_test": 0.15,
             "mae_one_step_test_partial_c": 0.076, "mae_one_step_test_saturated_c": 0.035}
    text = arx_error_text(sysid, 0.30)
    assert "0.09 °C above" in text and "errs more after a partly open valve" in text
    assert "0 % of the steps" in text
    sysid["mae_one_step_test_partial_c"] = 0.02
    assert "does not explain the gap" in arx_error_text(sysid, 0.30)
    assert "at or below the paper's" in arx_error_text(sysid, 0.40)
