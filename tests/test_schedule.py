"""The schedule: the occupied hours and days, the lower-bound rule with its next-step price,
where theta2 acts. Hand values at the edges (07:00 in, 19:00 out; Friday night to Monday
morning) under both protocols; the MPC's own use of the rule is tested in test_mpc.py."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import config, schedule
from cpbo_lite.config import DAY_S, STEP_S
from cpbo_lite.inputs import heating_price

TUESDAY, FRIDAY, SATURDAY, SUNDAY, MONDAY = 43, 46, 47, 48, 49  # day 0 is a Monday
THETA = (0.095, 23.0)


def ahead(t0: float, price, protocol: str = config.DEFAULT_PROTOCOL, theta=THETA, n=None):
    """The bounds L_k on y(k+1) of a horizon of ``n`` steps from ``t0`` (default: one
    bound per price after the first)."""
    n = len(price) - 1 if n is None else n
    occ = schedule.occupied_mask(t0 + STEP_S * np.arange(1, n + 1), protocol)
    return schedule.bounds_ahead(occ, np.asarray(price, float), *theta)


def test_occupied_hours_edges_weekends_and_protocols() -> None:
    h = np.array([0.0, 6.99, 7.0, 12.0, 18.99, 19.0, 23.99]) * 3600.0
    inside = [False, False, True, True, True, False, False]  # 07:00 in, 19:00 out
    np.testing.assert_array_equal(schedule.daytime_mask(h), inside)
    for day in range(14):  # two weeks from Monday day 0
        weekday = day % 7 < 5
        assert schedule.weekday_mask(day * DAY_S + 12 * 3600.0) == weekday
        got = schedule.occupied_mask(day * DAY_S + h)
        np.testing.assert_array_equal(got, np.array(inside) & weekday)  # BOPTEST's schedule
        np.testing.assert_array_equal(schedule.occupied_mask(day * DAY_S + h, "everyday"),
                                      inside)  # fmt: skip
        assert schedule.occupied_day(day) == weekday and schedule.occupied_day(day, "everyday")
    np.testing.assert_array_equal(schedule.occupied_day(np.arange(42, 49)),
                                  [True] * 5 + [False] * 2)  # fmt: skip
    # Friday 19:00 to Monday 07:00 is one unoccupied stretch
    t = np.arange(FRIDAY * DAY_S + 19 * 3600, MONDAY * DAY_S + 7 * 3600, 900.0)
    assert not schedule.occupied_mask(t).any() and schedule.occupied_mask(t, "everyday").any()
    assert schedule.occupied_mask(MONDAY * DAY_S + 7 * 3600.0)
    # the day's sample times are the ends of its 96 steps: Sunday's last is Monday 00:00
    ts = schedule.day_sample_times_s(TUESDAY)
    assert ts[0] == TUESDAY * DAY_S + 900 and ts[-1] == (TUESDAY + 1) * DAY_S and ts.size == 96
    assert schedule.day_sample_times_s(np.array([SUNDAY, MONDAY])).shape == (2, 96)
    with pytest.raises(ValueError, match="protocol"):
        schedule.occupied_mask(0.0, "sometimes")


def test_the_rule_and_its_next_step_price() -> None:
    """theta2 in the occupied hours when the next step's price p_{k+1} <= theta1, 20 C there
    when it is above, 15 C at all other times."""
    # t0 = 06:15 on a Tuesday: the bounds on y at 06:30, 06:45, 07:00, 07:15
    t0 = TUESDAY * DAY_S + 6.25 * 3600
    price = np.array([0.09, 0.09, 0.09, 0.10, 0.09])  # p_0..p_4
    # 06:30, 06:45 night -> 15; 07:00 day, p_3 = 0.10 > theta1 -> 20; 07:15 day, p_4 <= -> 23
    np.testing.assert_array_equal(ahead(t0, price), [15.0, 15.0, 20.0, 23.0])
    # p_0 never decides a bound: a high first price changes nothing
    np.testing.assert_array_equal(ahead(t0, np.r_[0.2, price[1:]]), [15.0, 15.0, 20.0, 23.0])
    # with only N prices the last bound holds p_{N-1}
    np.testing.assert_array_equal(ahead(t0, price[:4], n=4), [15.0, 15.0, 20.0, 20.0])
    # a price equal to theta1 admits theta2; 19:00 is night again
    np.testing.assert_array_equal(ahead(TUESDAY * DAY_S + 18.5 * 3600, np.full(5, 0.095)),
                                  [23.0, 15.0, 15.0, 15.0])  # fmt: skip
    # the rule at given times with given deciding prices, and its own bound values
    t = TUESDAY * DAY_S + np.array([3.0, 8.0, 8.0, 19.0]) * 3600
    p = np.array([0.2, 0.09, 0.101, 0.09])
    np.testing.assert_array_equal(schedule.lower_bound_c(t, p, (0.1, 23.0)), [15, 23, 20, 15])
    np.testing.assert_array_equal(
        schedule.lower_bound_c(t, p, (0.1, 23.0), high_c=21.0, night_c=16.0), [16, 23, 21, 16])
    np.testing.assert_array_equal(schedule.high_price_mask(t, p, 0.1), [False, False, True, False])
    assert not schedule.high_price_mask(t, p, np.nan).any()  # no theta1: no threshold
    with pytest.raises(ValueError, match="theta must be two numbers"):
        schedule.lower_bound_c(t, p, (0.1,))
    with pytest.raises(ValueError, match="theta must be finite"):
        schedule.lower_bound_c(t, p, (0.1, np.nan))


def test_the_rule_follows_the_protocol_on_weekends() -> None:
    price = np.array([0.09, 0.09, 0.09, 0.10, 0.09])
    for day in (SATURDAY, SUNDAY):  # unoccupied under the default protocol whatever theta
        t0 = day * DAY_S + 6.25 * 3600
        np.testing.assert_array_equal(ahead(t0, price), [15.0] * 4)
        np.testing.assert_array_equal(ahead(t0, price, "everyday"), [15.0, 15.0, 20.0, 23.0])
    # a horizon from Sunday 23:00 into Monday 07:00: the Monday's occupied hours get theta2
    lo = ahead(SUNDAY * DAY_S + 23 * 3600, np.full(34, 0.09))
    assert np.all(lo[:31] == 15.0) and np.all(lo[31:] == 23.0)  # 07:00 = step 32 of 33
    # a week from Saturday: the every-day protocol is the rule on the daytime mask alone, the
    # default one that rule on weekdays and 15 C on weekends
    t = 40 * DAY_S + STEP_S * np.arange(1, 7 * 96 + 1)
    p = heating_price(t)
    theta = (0.0995, 23.0)
    everyday = np.where(schedule.daytime_mask(t), np.where(p <= theta[0], theta[1], 20.0), 15.0)
    np.testing.assert_array_equal(schedule.lower_bound_c(t, p, theta, "everyday"), everyday)
    weekday = schedule.weekday_mask(t)
    np.testing.assert_array_equal(schedule.lower_bound_c(t, p, theta),
                                  np.where(weekday, everyday, 15.0))  # fmt: skip
    assert weekday.sum() == 5 * 96 and not weekday[: 2 * 96 - 1].any()


def test_theta2_acts_from_the_cheapest_daytime_price_on() -> None:
    p_min = schedule.cheapest_daytime_price()
    # the DK1 profile's cheapest daytime hour (13 h) mapped onto Theta_1
    assert p_min == pytest.approx(0.0982, abs=1e-4)
    # below it no bound of a day is theta2; at it, some are
    t0 = TUESDAY * DAY_S
    price = heating_price(t0 + STEP_S * np.arange(97))  # p_0 .. p_96
    below = ahead(t0, price, theta=(p_min - 1e-6, 24.0))
    assert not np.any(below == 24.0) and np.any(ahead(t0, price, theta=(p_min, 24.0)) == 24.0)
    t1 = np.array([0.0889, p_min - 1e-9, p_min, 0.1019, np.nan])
    np.testing.assert_array_equal(schedule.theta2_acts(t1), [False, False, True, True, False])
    eff = schedule.effective_daytime_lower_c(t1, np.array([24.0, 25.0, 23.0, 21.0, 22.0]))
    np.testing.assert_array_equal(eff[:4], [20.0, 20.0, 23.0, 21.0])
    assert np.isnan(eff[4])  # no theta, no bound
    assert np.isnan(schedule.effective_daytime_lower_c(0.1, np.nan))
    # a given cheapest price is used as is (a Series works)
    np.testing.assert_array_equal(schedule.theta2_acts(pd.Series([0.09, 0.095]), 0.092),
                                  [False, True])  # fmt: skip
