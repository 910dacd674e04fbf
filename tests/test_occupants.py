"""Occupant models: the day's cost, the PPD-based discomfort, and the pairwise answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpbo_lite.occupants import (
    Occupant,
    PMVSettings,
    discomfort,
    energy_cost_eur,
    ppd_percent,
    utility,
)


def _fanger_pmv(ta: float, *, vr: float, rh: float, met: float, clo: float) -> float:
    """ISO 7730 PMV written out from the standard's equations, solved by bisection.

    An independent check of pythermalcomfort: same physics, a different solution method for
    the clothing surface temperature (bisection instead of fixed-point iteration).
    """
    tr = ta
    m = met * 58.15  # W/m2
    icl = 0.155 * clo  # m2K/W
    fcl = 1.0 + 1.29 * icl if icl <= 0.078 else 1.05 + 0.645 * icl
    pa = rh / 100.0 * 1000.0 * math.exp(16.6536 - 4030.183 / (ta + 235.0))  # Pa
    hcf = 12.1 * math.sqrt(vr)

    def residual(tcl: float) -> float:
        hc = max(2.38 * abs(tcl - ta) ** 0.25, hcf)
        rhs = 35.7 - 0.028 * m - icl * (
            3.96e-8 * fcl * ((tcl + 273.0) ** 4 - (tr + 273.0) ** 4) + fcl * hc * (tcl - ta)
        )
        return tcl - rhs

    lo, hi = ta - 20.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if residual(lo) * residual(mid) <= 0:
            hi = mid
        else:
            lo = mid
    tcl = 0.5 * (lo + hi)
    hc = max(2.38 * abs(tcl - ta) ** 0.25, hcf)
    load = (
        m
        - 3.05e-3 * (5733.0 - 6.99 * m - pa)
        - 0.42 * (m - 58.15)
        - 1.7e-5 * m * (5867.0 - pa)
        - 0.0014 * m * (34.0 - ta)
        - 3.96e-8 * fcl * ((tcl + 273.0) ** 4 - (tr + 273.0) ** 4)
        - fcl * hc * (tcl - ta)
    )
    return (0.303 * math.exp(-0.036 * m) + 0.028) * load


def _ppd_from_pmv(pmv: float) -> float:
    return 100.0 - 95.0 * math.exp(-0.03353 * pmv**4 - 0.2179 * pmv**2)


def test_ppd_matches_an_independent_iso7730_implementation():
    s = PMVSettings()
    temps = np.array([16.0, 19.0, 21.0, 22.5, 24.0, 26.0])
    ours = ppd_percent(temps, s)
    ref = [
        _ppd_from_pmv(_fanger_pmv(t, vr=s.air_speed_m_s, rh=s.rel_humidity_pct, met=s.met,
                                  clo=s.clo))
        for t in temps
    ]
    # 0.15 %-points: ISO 7730's iteration stops when the clothing temperature moves by less
    # than 0.015 K, which shifts PMV by up to ~0.004 and PPD (slope <= 40 %/PMV here) by
    # up to ~0.15; the bisection here is solved to 1e-12 K
    np.testing.assert_allclose(ours, ref, atol=0.15)


def test_ppd_minimum_is_5_percent_near_neutral_and_grows_away_from_it():
    t = np.linspace(15.0, 28.0, 1301)
    ppd = ppd_percent(t)
    i = int(np.argmin(ppd))
    # PPD's floor is 5 % at PMV = 0; at 1.2 met / 1.0 clo / 0.1 m/s / 50 % that is ~21.5 C
    assert ppd[i] == pytest.approx(5.0, abs=0.01)
    assert 21.0 <= t[i] <= 22.0
    assert np.all(np.diff(ppd[: i + 1]) <= 1e-12)  # falls towards neutral
    assert np.all(np.diff(ppd[i:]) >= -1e-12)  # and rises after it
    # no NaN outside ISO's applicability limits: a cold zone is very dissatisfying
    assert ppd_percent(8.0) > 80.0
    assert ppd_percent(np.array([[20.0, 21.0]])).shape == (1, 2)


def test_ppd_rejects_bad_inputs():
    with pytest.raises(ValueError, match="t_air_c"):
        ppd_percent(np.array([20.0, np.nan]))
    with pytest.raises(ValueError, match="clo"):
        PMVSettings(clo=3.0)
    with pytest.raises(ValueError, match="met"):
        PMVSettings(met=0.5)


def test_energy_cost_hand_computed():
    # 100 kW for 24 h at 0.1 EUR/kWh = 2400 kWh * 0.1 = 240 EUR
    assert energy_cost_eur(np.full(96, 100e3), np.full(96, 0.1)) == pytest.approx(240.0)
    # one 900 s step at 40 kW and 0.09 EUR/kWh: 10 kWh * 0.09 = 0.9 EUR
    q = np.zeros(96)
    q[10] = 40e3
    assert energy_cost_eur(q, np.full(96, 0.09)) == pytest.approx(0.9)
    with pytest.raises(ValueError, match="same length"):
        energy_cost_eur(np.ones(3), np.ones(4))
    with pytest.raises(ValueError, match="dt_s"):
        energy_cost_eur(np.ones(3), np.ones(3), dt_s=0)


def test_discomfort_hand_computed():
    y = np.full(96, 20.0)
    day = np.zeros(96, bool)
    day[28:76] = True  # 07:00-19:00
    y[day] = 23.0
    t_out = np.full(96, 1.0)  # T_env = 1 C -> preferred 21 C
    d = discomfort(y, t_out, day)
    assert d.t_ave_c == pytest.approx(23.0)
    assert d.t_env_c == pytest.approx(1.0)
    assert d.adaptive == pytest.approx(100.0 * (23.0 - 21.0) ** 2)  # 400
    assert d.ppd_mean_pct == pytest.approx(float(ppd_percent(23.0)))  # only daytime counts
    assert d.total == pytest.approx(d.ppd_mean_pct + 400.0)
    with pytest.raises(ValueError, match="daytime"):
        discomfort(y, t_out, np.zeros(96, bool))


def test_discomfort_is_smallest_at_the_adaptive_target():
    day = np.ones(48, bool)
    t_out = np.full(96, 2.0)  # target 22 C
    totals = {t: discomfort(np.full(48, t), t_out, day).total for t in (20.0, 21.0, 22.0, 23.0)}
    assert min(totals, key=totals.get) == 22.0
    # the quadratic term dominates: 1 K off costs ~100 points, PPD only a few
    assert totals[21.0] - totals[22.0] == pytest.approx(100.0, abs=5.0)
    # a colder environment moves the optimum down (the paper's adaptive assumption)
    cold = {t: discomfort(np.full(48, t), np.full(96, 0.0), day).total for t in (19.0, 20.0, 21.0)}
    assert min(cold, key=cold.get) == 20.0


def test_utility_and_deterministic_feedback():
    assert utility("energy", cost_eur=12.5, discomfort_total=3.0) == -12.5
    assert utility("comfort", cost_eur=12.5, discomfort_total=3.0) == -3.0
    with pytest.raises(ValueError, match="kind"):
        utility("money", cost_eur=1.0, discomfort_total=1.0)
    occ = Occupant(kind="energy")
    assert occ.feedback(-10.0, -11.0, day=1) == 1  # cheaper today: prefer today
    assert occ.feedback(-11.0, -10.0, day=1) == 0
    assert occ.feedback(-10.0, -10.0, day=1) == 1  # ties count as "today" (J_t >= J_t-1)
    with pytest.raises(ValueError, match="kind"):
        Occupant(kind="money")
    with pytest.raises(ValueError, match="noise_scale"):
        Occupant(kind="energy", noise_scale=-1.0)


def test_noisy_feedback_is_seeded_and_follows_bradley_terry():
    occ = Occupant(kind="comfort", noise_scale=2.0, seed=7)
    assert occ.preference_probability(1.0, -1.0) == pytest.approx(1 / (1 + math.exp(-1.0)))
    days = range(4000)
    a = [occ.feedback(1.0, -1.0, day=d) for d in days]
    b = [occ.feedback(1.0, -1.0, day=d) for d in days]
    assert a == b  # same seed, same answers
    c = [Occupant(kind="comfort", noise_scale=2.0, seed=8).feedback(1.0, -1.0, day=d) for d in days]
    assert a != c
    # empirical frequency within 4 standard errors of sigma(1) = 0.731 (sd = 0.007)
    assert np.mean(a) == pytest.approx(1 / (1 + math.exp(-1.0)), abs=0.03)
    # huge differences saturate without overflow
    assert occ.preference_probability(1e6, 0.0) == 1.0
    assert occ.preference_probability(-1e6, 0.0) == 0.0
