"""The runs beside the tuners: the reference policies (a fixed theta, the rule that knows the
comfort utility), the baseline's weekend setpoints under the every-day protocol and the
evening timing of theta, on our emulator FMU (a few days around a weekend)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from cpbo_lite import config, engine, runstore, schedule, tuning
from cpbo_lite.building import Building
from cpbo_lite.pbo import PBOSettings

#: Thursday (day 45) to Tuesday (day 50) of the tuning period: a weekend in the middle.
SPAN = dict(start_day=45, n_days=6, warmup_start_day=38)
HI1 = config.THETA1_BOUNDS_EUR_PER_KWH[1]


@pytest.fixture(scope="module")
def common(emulator_fmu, emulator_arx):
    return dict(**SPAN, arx_path=str(emulator_arx), pbo=PBOSettings(grid_size=5))


@pytest.fixture(scope="module")
def runs(common):
    cfgs = {
        "fixed": tuning.RunConfig(method="fixed", theta=(HI1, 23.0), **common),
        "rule": tuning.RunConfig(method="rule", **common),
        "rule-evening": tuning.RunConfig(method="rule", theta_timing="evening", **common),
        "cpbo-energy-evening": tuning.RunConfig(method="cpbo", occupant="energy", seed=2,
                                                theta_timing="evening", **common),
        "baseline": tuning.RunConfig(method="baseline", **common),
        "baseline-everyday": tuning.RunConfig(method="baseline", protocol="everyday", **common),
        "setback-everyday": tuning.RunConfig(method="baseline", protocol="everyday",
                                             baseline_schedule="boptest", **common),
    }  # fmt: skip
    return {k: tuning.simulate(c) for k, c in cfgs.items()}


def occupied_rows(days: pd.DataFrame) -> pd.DataFrame:
    return days[schedule.occupied_day(days["day"].to_numpy(), "occupied")]


def test_a_fixed_policy_holds_its_theta_on_every_occupied_day(runs):
    d = runs["fixed"].days
    occ = occupied_rows(d)
    assert (occ["theta1"] == HI1).all() and (occ["theta2"] == 23.0).all()
    assert d.loc[~d.index.isin(occ.index), "theta1"].isna().all()  # weekend: no proposal
    assert set(d["policy"]) == {"fixed-0.1019-23"} and set(d["occupant"]) == {"both"}
    assert runs["fixed"].mapping.empty  # nothing learned


def test_the_rule_follows_the_adaptive_target_of_each_day(runs):
    occ = occupied_rows(runs["rule"].days)
    lo2, hi2 = config.THETA2_BOUNDS_C
    np.testing.assert_array_equal(occ["theta2"], np.clip(occ["z_c"] + 20.0, lo2, hi2))
    assert (occ["theta1"] == HI1).all()
    # theta2 acts at theta1 = max Theta1: the daytime mean follows the bound to within the
    # MPC's model error (a few tenths of a kelvin on this building)
    assert np.abs(occ["t_ave_c"] - occ["theta2"]).max() < 0.5


def test_reference_runs_do_not_depend_on_the_occupant_or_the_seed(common):
    a = tuning.RunConfig(method="rule", occupant="energy", seed=0, **common)
    b = tuning.RunConfig(method="rule", occupant="comfort", seed=5, **common)
    assert runstore.run_key(a) == runstore.run_key(b)
    f1 = tuning.RunConfig(method="fixed", theta=(HI1, 21.0), **common)
    f2 = tuning.RunConfig(method="fixed", theta=(HI1, 22.0), **common)
    assert runstore.run_key(f1) != runstore.run_key(f2)


def test_the_every_day_baseline_heats_the_weekends_and_keeps_the_weekdays(runs):
    fair, setback = runs["baseline-everyday"].days, runs["setback-everyday"].days
    weekend = ~schedule.weekday_mask(fair["day"].to_numpy() * config.DAY_S)
    # BOPTEST's 22 C on Saturday and Sunday daytime, its 19 C setback without the override
    assert (fair.loc[weekend, "t_ave_c"] > 21.5).all()
    assert (setback.loc[weekend, "t_ave_c"] < 20.5).all()
    # before the first weekend the three baselines are one run, to the last bit
    occ = runs["baseline"].steps
    first = int(fair.loc[weekend, "day"].min())
    for other in (runs["baseline-everyday"].steps, runs["setback-everyday"].steps):
        a, b = occ[occ["day"] < first], other[other["day"] < first]
        np.testing.assert_array_equal(a["y_next_c"], b["y_next_c"])
    assert set(setback["policy"]) == {"baseline-setback"} and set(fair["policy"]) == {"baseline"}


def test_the_setback_and_the_fair_baseline_are_distinct_runs(common):
    fair = tuning.RunConfig(method="baseline", protocol="everyday", **common)
    setback = tuning.RunConfig(method="baseline", protocol="everyday",
                               baseline_schedule="boptest", **common)  # fmt: skip
    assert runstore.run_key(fair) != runstore.run_key(setback)
    # under the occupied protocol BOPTEST's schedule is the protocol's: the same baseline
    occ = tuning.RunConfig(method="baseline", **common)
    occ_boptest = tuning.RunConfig(method="baseline", baseline_schedule="boptest", **common)
    assert runstore.run_key(occ) == runstore.run_key(occ_boptest)


def test_the_baseline_setpoint_rule():
    sat, mon = 5 * config.DAY_S, 7 * config.DAY_S
    hours = np.array([4.75, 5.0, 12.0, 18.75, 19.0]) * 3600.0
    np.testing.assert_array_equal(schedule.baseline_setpoint_c(sat + hours, "everyday"),
                                  [19.0, 22.0, 22.0, 22.0, 19.0])  # fmt: skip
    assert np.isnan(schedule.baseline_setpoint_c(mon + hours, "everyday")).all()
    assert np.isnan(schedule.baseline_setpoint_c(sat + hours, "occupied")).all()


def test_evening_timing_changes_nothing_before_the_first_evening(runs):
    """The first occupied day's theta is the same; the next one is given to the MPC at the
    end of the first day's occupied hours, so the two runs part there and not before."""
    a, b = runs["rule"].steps, runs["rule-evening"].steps
    switch = SPAN["start_day"] * config.DAY_S + config.DAYTIME_END_H * 3600.0
    before = a["time_s"] < switch
    np.testing.assert_array_equal(a.loc[before, "valve"], b.loc[before, "valve"])
    assert not np.array_equal(a.loc[~before, "valve"], b.loc[~before, "valve"])
    # theta itself is the same rule of the same day's context
    pd.testing.assert_frame_equal(runs["rule"].days[["day", "theta1", "theta2"]],
                                  runs["rule-evening"].days[["day", "theta1", "theta2"]])  # fmt: skip


def test_evening_answers_are_on_what_is_known_at_the_end_of_the_occupied_hours(runs):
    r = runs["cpbo-energy-evening"]
    s = r.steps
    for _, row in occupied_rows(r.days).iterrows():
        day = s[(s["day"] == row["day"])]
        known = day[day["time_s"] < row["day"] * config.DAY_S + config.DAYTIME_END_H * 3600.0]
        # J = -(cost since midnight); to the stored steps' 6 significant digits
        assert row["J"] == pytest.approx(-engine.total_cost_eur(known), rel=1e-5)
    assert r.days["q"].notna().sum() == len(occupied_rows(r.days)) - 1


def test_a_later_days_context_read_ahead_is_the_same_number(emulator_fmu):
    with Building(emulator_fmu) as b:
        b.reset(45 * config.DAY_S + 19 * 3600.0)
        reader = engine.ForecastReader(b)
        ahead = reader.day_context_ahead_c(48, b.time)
        b.reset(48 * config.DAY_S)
        assert ahead == reader.day_context_c(48)  # the same 96 values, the same mean
        with pytest.raises(ValueError, match="before now"):
            reader.day_context_ahead_c(47, b.time)


@pytest.mark.parametrize(("kw", "match"), [
    (dict(method="fixed"), "theta is required by method 'fixed'"),
    (dict(method="cpbo", theta=(0.1, 22.0)), "theta is required by method 'fixed'"),
    (dict(method="fixed", theta=(0.2, 22.0)), "theta1 .* must be in Theta"),
    (dict(method="fixed", theta=(HI1, 27.0)), "theta2 .* must be in Theta"),
    (dict(method="baseline", baseline_schedule="weekends"), "baseline_schedule must be one of"),
    (dict(method="rule", theta_timing="noon"), "theta_timing must be one of"),
])  # fmt: skip
def test_bad_policy_settings_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        tuning.RunConfig(**kw)
