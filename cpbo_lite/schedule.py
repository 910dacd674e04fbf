"""When the occupant is present and the lower temperature bound that follows: the schedule.

The paper's daytime is 07:00-19:00 (Sec. 4.1.2); which days have it is the protocol's
(:data:`cpbo_lite.config.PROTOCOLS`): weekdays under ``"occupied"`` (BOPTEST's comfort bounds
of this test case; day 0 of the year is a Monday), every day under ``"everyday"``. The
*occupied hours* (:func:`occupied_mask`) are the one definition read by the MPC's bounds, the
comfort occupant's discomfort, the days the occupant answers and the tuner proposes for
(:func:`occupied_day`) and the figures.

The lower-bound rule (the paper's, Sec. 4.1.2): the bound on the zone temperature at a time
is theta2 [degC] in the occupied hours when the price that decides it is at or below theta1
[EUR/kWh], the high-price bound (20 degC) in them when it is above, and the night bound
(15 degC) at all other times (:func:`lower_bound_rule`, :func:`lower_bound_c`). The bound on
y(k+1), at t_{k+1}, is decided by the price p_{k+1} of the step that starts there: the
*next-step price* (:func:`bounds_ahead` applies both). Where theta2
acts at all is decided by the cheapest daytime price (:func:`cheapest_daytime_price`,
:func:`theta2_acts`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import config
from .inputs import heating_price

# --------------------------------------------------------------------------------------
# the occupied hours and days
# --------------------------------------------------------------------------------------


def daytime_mask(times_s: np.ndarray | float) -> np.ndarray:
    """True during daytime, ``DAYTIME_START_H <= hour < DAYTIME_END_H`` every day (the
    paper's 07:00-19:00; :data:`cpbo_lite.config.DAYTIME_START_H`): the hours of a day in
    which the occupant can be present; :func:`occupied_mask` adds the protocol's days."""
    h = np.mod(np.asarray(times_s, dtype=float), config.DAY_S) / 3600.0
    return (h >= config.DAYTIME_START_H) & (h < config.DAYTIME_END_H)


def _weekday_index(times_s: np.ndarray | float) -> np.ndarray:
    """0 = Monday ... 6 = Sunday at ``times_s`` [s of the year] (day 0 is a Monday)."""
    return np.mod(np.asarray(times_s, dtype=float), config.WEEK_S) // config.DAY_S


def day_of_week(day: np.ndarray | float) -> np.ndarray:
    """0 = Monday ... 6 = Sunday for day(s) of the year (day 0 of the year is a Monday)."""
    return _weekday_index(np.asarray(day, dtype=float) * config.DAY_S).astype(int)


def weekday_mask(times_s: np.ndarray | float) -> np.ndarray:
    """True on Monday to Friday (day 0 of the year is a Monday in this test case)."""
    return _weekday_index(times_s) < 5


def occupied_mask(
    times_s: np.ndarray | float, protocol: str = config.DEFAULT_PROTOCOL
) -> np.ndarray:
    """True when the occupant is present at ``times_s`` [s of the year]: the one definition
    of the occupied hours.

    Under the ``"occupied"`` protocol (default; BOPTEST's comfort bounds: occupied on
    weekdays 07:00-19:00) weekdays in daytime; under ``"everyday"`` daytime on every day.
    A ValueError names an unknown protocol.
    """
    config.check_protocol(protocol)
    day = daytime_mask(times_s)
    return day if protocol == "everyday" else day & weekday_mask(times_s)


def day_sample_times_s(day: int | np.ndarray) -> np.ndarray:
    """The sample times t_{k+1} [s] of day ``day``'s 96 steps, k = 0..95 (the end of each
    step, as the occupant's metrics sample the zone temperature); shape ``day.shape + (96,)``."""
    d = np.asarray(day, dtype=float)[..., None]
    return d * config.DAY_S + config.STEP_S * np.arange(1, config.STEPS_PER_DAY + 1)


def occupied_day(
    day: int | np.ndarray, protocol: str = config.DEFAULT_PROTOCOL
) -> bool | np.ndarray:
    """Whether day ``day`` of the year (or each of an array of days) has occupied hours
    (:func:`occupied_mask` at its sample times): the days the occupant answers and the
    tuner proposes for."""
    occ = occupied_mask(day_sample_times_s(day), protocol).any(axis=-1)
    return bool(occ) if np.ndim(day) == 0 else occ


def baseline_setpoint_c(times_s: np.ndarray | float, protocol: str) -> np.ndarray:
    """The zone setpoint [degC] the baseline controller is given at ``times_s`` [s of the
    year], NaN where it keeps BOPTEST's own schedule (no override).

    Under ``"occupied"`` NaN everywhere: BOPTEST's schedule already heats the occupied
    weekdays. Under ``"everyday"`` the occupant is present on Saturdays and Sundays too, so
    those days get the Tuesday-Friday setpoint
    (:data:`cpbo_lite.config.BASELINE_OCCUPIED_SETPOINT_C` from
    :data:`~cpbo_lite.config.BASELINE_PREHEAT_START_H` to the end of the occupied hours,
    the setback setpoint otherwise); weekdays keep BOPTEST's schedule, so that the baseline's
    weekdays are the same under both protocols.
    """
    config.check_protocol(protocol)
    t = np.asarray(times_s, dtype=float)
    out = np.full(t.shape, np.nan)
    if protocol == "everyday":
        h = np.mod(t, config.DAY_S) / 3600.0
        heated = (h >= config.BASELINE_PREHEAT_START_H) & (h < config.DAYTIME_END_H)
        weekend = ~weekday_mask(t)
        out[weekend] = np.where(heated[weekend], config.BASELINE_OCCUPIED_SETPOINT_C,
                                config.BASELINE_SETBACK_SETPOINT_C)  # fmt: skip
    return out


# --------------------------------------------------------------------------------------
# the lower-bound rule
# --------------------------------------------------------------------------------------


def lower_bound_rule(
    occupied: np.ndarray,
    price: np.ndarray,
    theta1: float,
    theta2: float,
    high_c: float = config.HIGH_PRICE_LOWER_BOUND_C,
    night_c: float = config.NIGHT_LOWER_BOUND_C,
) -> np.ndarray:
    """The paper's lower bound [degC] on an occupied-hours mask: ``theta2`` where occupied
    and the deciding ``price`` [EUR/kWh] is at or below ``theta1``, ``high_c`` where occupied
    and it is above, ``night_c`` elsewhere. theta is taken as given (the MPC checks it
    against its Theta once, when it is set)."""
    return np.where(occupied, np.where(price <= theta1, theta2, high_c), night_c)


def bounds_ahead(
    occupied_next: np.ndarray,
    price: np.ndarray,
    theta1: float,
    theta2: float,
    high_c: float = config.HIGH_PRICE_LOWER_BOUND_C,
    night_c: float = config.NIGHT_LOWER_BOUND_C,
) -> np.ndarray:
    """The bounds L_k on y(k+1), k = 0..n-1 [degC]: :func:`lower_bound_rule` on
    ``occupied_next`` (the occupied hours at t_{k+1}, length n) with the next-step prices
    p_{k+1} [EUR/kWh] of ``price``, which holds p_0..p_n (length n + 1 or more) or
    p_0..p_{n-1} (length n: the last bound uses p_{n-1}, the price held). This is the one
    copy of the next-step price shift: the MPC's constraints, the bounds of a step table
    (:func:`cpbo_lite.engine.sample_bounds`) and the figures use it."""
    n = occupied_next.shape[0]
    if price.shape[0] >= n + 1:
        p_next = price[1 : n + 1]
    else:  # the last bound holds p_{n-1}
        p_next = np.append(price[1:n], price[n - 1 : n])
    return lower_bound_rule(occupied_next, p_next, theta1, theta2, high_c, night_c)


def lower_bound_c(
    times_s: Any,
    price: Any,
    theta: Sequence[float],
    protocol: str = config.DEFAULT_PROTOCOL,
    *,
    high_c: float = config.HIGH_PRICE_LOWER_BOUND_C,
    night_c: float = config.NIGHT_LOWER_BOUND_C,
) -> np.ndarray:
    """The lower temperature bound [degC] that applies at ``times_s`` [s of the year]:
    :func:`lower_bound_rule` on the occupied hours of ``protocol`` there.

    ``price`` [EUR/kWh] is the price that decides each bound (same shape as ``times_s``):
    for the bound on y(k+1) at t_{k+1}, the price p_{k+1} of the step that starts there.
    """
    t1, t2 = config.check_theta(theta, None)  # the rule holds for any finite theta
    occ = occupied_mask(times_s, protocol)
    return lower_bound_rule(occ, np.asarray(price, float), t1, t2, high_c, night_c)


def high_price_mask(
    times_s: Any, price: Any, theta1: Any, protocol: str = config.DEFAULT_PROTOCOL
) -> np.ndarray:
    """Where the rule gives the high-price bound instead of theta2: the occupied hours whose
    deciding price is above theta1 (theta1 NaN: nowhere). ``theta1`` is one threshold or one
    per time."""
    above = np.asarray(price, float) > np.asarray(theta1, float)
    return above & occupied_mask(times_s, protocol)


# --------------------------------------------------------------------------------------
# where theta2 acts
# --------------------------------------------------------------------------------------


def daytime_prices(step_s: float = config.STEP_S) -> np.ndarray:
    """The prices p_{k+1} [EUR/kWh] that decide a day's daytime bounds: the project's daily
    price profile (:func:`cpbo_lite.inputs.heating_price`) at the day's sample times in
    daytime."""
    t = np.arange(0.0, config.DAY_S, step_s)
    return heating_price(t)[daytime_mask(t)]


def cheapest_daytime_price(step_s: float = config.STEP_S) -> float:
    """The lowest price p_{k+1} [EUR/kWh] that decides a daytime bound L_k in a day
    (:func:`daytime_prices`).

    Below it theta1 never admits theta2: every daytime bound is the high-price 20 degC, so
    theta2 has no effect on the controller.
    """
    return float(daytime_prices(step_s).min())


def theta2_acts(theta1: Any, cheapest_eur_per_kwh: float | None = None) -> np.ndarray:
    """Whether theta2 enters any daytime bound at price threshold(s) ``theta1`` [EUR/kWh]:
    theta1 at least the cheapest daytime price (:func:`cheapest_daytime_price`; below it
    every daytime bound is the high-price 20 degC and theta2 is unidentified). NaN (no
    theta) is False."""
    p = cheapest_daytime_price() if cheapest_eur_per_kwh is None else float(cheapest_eur_per_kwh)
    t1 = np.asarray(theta1, dtype=float)
    return np.isfinite(t1) & (t1 >= p)


def effective_daytime_lower_c(
    theta1: Any, theta2: Any, cheapest_eur_per_kwh: float | None = None
) -> np.ndarray:
    """The daytime lower bound theta acts with [degC]: the rule's bound in the cheapest
    daytime hour, theta2 where it acts (:func:`theta2_acts`), else the high-price 20 degC;
    NaN where theta is NaN (a day without a proposal). Where theta2 acts it holds in the
    daytime hours whose price is at or below theta1, 20 degC in the others."""
    t1, t2 = np.asarray(theta1, dtype=float), np.asarray(theta2, dtype=float)
    p = cheapest_daytime_price() if cheapest_eur_per_kwh is None else float(cheapest_eur_per_kwh)
    out = lower_bound_rule(np.True_, p, t1, t2)  # theta2 where p <= theta1: theta2_acts
    return np.where(np.isfinite(t1) & np.isfinite(t2), out, np.nan)
