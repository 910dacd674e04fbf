"""The clairvoyant tuner: the grouping of the grid into distinct controllers, the search from
a saved state, its cache, and the clear refusal of a building that cannot save its state.

The grouping is tested on hand-made prices; the search on our FMU (a coarse grid, one or two
days), where two theta of one group must give identical trajectories and two groups must
differ, and the day the clairvoyant applies must be the very day its search simulated.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from standin_building import standin_arx

from cpbo_lite import clairvoyant as cv
from cpbo_lite import config, runstore, tuning
from cpbo_lite.arx import save_model
from cpbo_lite.mpc import MPCSettings
from cpbo_lite.pbo import PBOSettings
from cpbo_lite.schedule import occupied_day

SETTINGS = MPCSettings()


def test_theta1_below_the_cheapest_daytime_price_is_one_controller():
    times = 42 * config.DAY_S + config.STEP_S * np.arange(1, 96 + SETTINGS.horizon)
    hour = np.floor(np.mod(times, config.DAY_S) / 3600)
    price = np.where(hour < 12, 0.095, 0.100)  # two daytime levels: 07-12 and 12-19
    t1 = [0.0889, 0.090, 0.094, 0.095, 0.097, 0.100, 0.1019]
    t2 = [20.0, 22.0, 24.0]
    thetas = np.array([(a, b) for a in t1 for b in t2])
    groups = cv.distinct_controllers(thetas, times, price, "occupied", SETTINGS)
    sets = [{tuple(thetas[i]) for i in g} for g in groups]
    # below 0.095 (the cheapest daytime price) theta2 never applies; theta2 = 20 C equals the
    # high-price bound: all of these are the one controller of 20 C all day
    low = {(a, b) for a in t1 for b in t2 if a < 0.095 or b == 20.0}
    assert low in sets
    # theta1 in [0.095, 0.100) admits theta2 in the morning only; >= 0.100 all day
    assert {(0.095, 22.0), (0.097, 22.0)} in sets
    assert {(0.100, 24.0), (0.1019, 24.0)} in sets
    assert len(groups) == 1 + 2 * 2
    assert sum(len(g) for g in groups) == len(thetas)
    assert all(np.all(np.diff(g) > 0) for g in groups)  # grid order within a group


def test_grouping_sees_the_horizon_beyond_the_day():
    # a price level that occurs only in the next morning (inside the horizon) splits theta1
    times = 42 * config.DAY_S + config.STEP_S * np.arange(1, 96 + SETTINGS.horizon)
    price = np.where(times >= 43 * config.DAY_S, 0.092, 0.100)
    thetas = np.array([(0.093, 24.0), (0.095, 24.0), (0.0889, 24.0)])
    groups = cv.distinct_controllers(thetas, times, price, "occupied", SETTINGS)
    assert [list(g) for g in groups] == [[0, 1], [2]]
    short = times[times < 43 * config.DAY_S]
    short_groups = cv.distinct_controllers(thetas, short, price[: len(short)], "occupied", SETTINGS)
    assert len(short_groups) == 1


def test_scored_steps_end_with_the_last_occupied_sample():
    run = tuning.RunConfig(method="cpbo")
    assert cv.scored_steps("energy", 42, run) == config.STEPS_PER_DAY
    n = cv.scored_steps("comfort", 42, run)
    t_last = 42 * config.DAY_S + n * config.STEP_S  # the end sample of step n - 1
    assert (t_last % config.DAY_S) / 3600 < config.DAYTIME_END_H
    assert ((t_last + config.STEP_S) % config.DAY_S) / 3600 >= config.DAYTIME_END_H


def test_config_key_and_checks():
    run = tuning.RunConfig(method="cpbo", occupant="comfort", seed=3)
    c = cv.ClairvoyantConfig(run=run, occupant="comfort")
    other_seed = cv.ClairvoyantConfig(run=dataclasses.replace(run, seed=4), occupant="comfort")
    assert runstore.run_key(c) == runstore.run_key(other_seed)  # the tuner's seed is not used
    grid = cv.ClairvoyantConfig(run=dataclasses.replace(run, pbo=PBOSettings(grid_size=5)),
                                occupant="comfort")  # fmt: skip
    assert runstore.run_key(c) != runstore.run_key(grid)
    replay = cv.ClairvoyantConfig(run=run, occupant="comfort", replay=True)
    assert runstore.run_key(replay) != runstore.run_key(c)
    assert replay.label() == "regret-cpbo-comfort-s3" and c.label() == "clairvoyant-comfort"
    with pytest.raises(ValueError, match="occupant"):
        cv.ClairvoyantConfig(run=run, occupant="energy", replay=True)
    with pytest.raises(ValueError, match="tuned run"):
        cv.ClairvoyantConfig(run=tuning.RunConfig(method="baseline"), occupant="energy")


# --------------------------------------------------------------------------------------
# on our FMU
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmu_run(emulator_arx):
    return tuning.RunConfig(method="cpbo", occupant="comfort", seed=0, n_days=2,
                            arx_path=str(emulator_arx), pbo=PBOSettings(grid_size=4))  # fmt: skip


def test_one_group_one_trajectory_two_groups_two(fmu_run, tmp_path):
    chain = cv._Chain(cv.ClairvoyantConfig(run=fmu_run, occupant="comfort"), tmp_path)
    try:
        start = chain.start(fmu_run.start_day)
        thetas, groups = chain.candidates(start)
        assert 1 < len(groups) < len(thetas)
        big = next(g for g in groups if len(g) >= 2)
        n = 40  # steps: the morning's bounds already differ between groups
        a, _ = cv.simulate_day(chain.building, chain.model, start, thetas[big[0]], n)
        b, _ = cv.simulate_day(chain.building, chain.model, start, thetas[big[-1]], n)
        pd.testing.assert_frame_equal(a.drop(columns="solve_ms"), b.drop(columns="solve_ms"))
        others = [g for g in groups if g[0] != big[0]]
        c, _ = cv.simulate_day(chain.building, chain.model, start, thetas[others[-1][0]], n)
        assert not np.array_equal(a["y_next_c"].to_numpy(), c["y_next_c"].to_numpy())
        assert not np.array_equal(a["lower_c"].to_numpy(), c["lower_c"].to_numpy())
        # a day from the saved state is the same in a fresh process's building (the workers)
        w = cv.candidate_day((start, tuple(thetas[big[0]]), n))
        assert cv.candidate_scores(w, start)["J_comfort"] == cv.day_scores(a, fmu_run, start.z_c)[
            "J_comfort"
        ]
    finally:
        chain.close()


def test_clairvoyant_applies_the_best_it_searched_and_is_cached(fmu_run, tmp_path):
    cfg = cv.ClairvoyantConfig(run=fmu_run, occupant="comfort")
    (res,) = cv.run_clairvoyant([cfg], cache_dir=tmp_path, n_workers=1, progress=False)
    d = res.days
    assert list(d["day"]) == [fmu_run.start_day, fmu_run.start_day + 1]
    assert (d["J"] == d["J_search"]).all() and (d["J"] == d["J_best"]).all()
    assert (d["regret"] == 0).all()
    search = res.mapping
    assert set(search.columns) >= {"day", "theta1", "theta2", "n_members", "J_comfort", "applied"}
    assert (search.groupby("day")["applied"].sum() == 1).all()
    assert search.groupby("day")["n_members"].sum().eq(16).all()  # the 4 x 4 grid, each once
    best = search.loc[search.groupby("day")["J_comfort"].idxmax()]
    assert np.allclose(best[["theta1", "theta2"]].to_numpy(), d[["theta1", "theta2"]].to_numpy())
    # cached: loaded, not recomputed (a second call finds it in the store)
    assert runstore.is_cached(cfg, tmp_path)
    (again,) = cv.run_clairvoyant([cfg], cache_dir=tmp_path, progress=False)
    pd.testing.assert_frame_equal(again.days, runstore.load_run(cfg, tmp_path).days)


def test_a_building_that_cannot_save_its_state_is_refused_by_name(tmp_path):
    arx = tmp_path / "arx_standin.json"
    save_model(standin_arx(), arx)
    run = tuning.RunConfig(method="cpbo", building="standin_building:StandInBuilding",
                           arx_path=str(arx))  # fmt: skip
    with pytest.raises(cv.ClairvoyantUnavailable, match="cannot save and restore its state"):
        cv.run_clairvoyant([cv.ClairvoyantConfig(run=run, occupant="energy")], cache_dir=tmp_path)


def test_unoccupied_days_keep_the_last_theta_and_are_not_searched(fmu_run, tmp_path):
    run = dataclasses.replace(fmu_run, start_day=46, n_days=3)  # Friday, Saturday, Sunday
    assert [occupied_day(d, run.protocol) for d in (46, 47, 48)] == [True, False, False]
    cfg = cv.ClairvoyantConfig(run=run, occupant="energy")
    (res,) = cv.run_clairvoyant([cfg], cache_dir=tmp_path, n_workers=1, progress=False)
    d = res.days.set_index("day")
    assert d.loc[46, "n_candidates"] > 1 and np.isfinite(d.loc[46, "J"])
    assert (d.loc[[47, 48], "n_candidates"] == 0).all() and d.loc[[47, 48], "J"].isna().all()
    assert d.loc[[47, 48], "theta1"].isna().all() and set(res.mapping["day"]) == {46}
    assert (d["cost_eur"] > 0).all()  # the building runs, and is paid for, every day
