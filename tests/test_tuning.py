"""The daily tuning loop: caching, determinism, keys, bad inputs, analysis.

Most tests drive the loop on the small linear stand-in building of ``standin_building.py``
(fast, deterministic); the real FMU is exercised by the notebooks' quick runs.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
from standin_building import standin_arx

from cpbo_lite import analysis, config, files, inputs, mpc, runstore, tuning
from cpbo_lite.arx import save_model
from cpbo_lite.config import DAY_S, STEP_S
from cpbo_lite.mpc import MPCSettings, cheapest_daytime_price
from cpbo_lite.pbo import PBOSettings

STANDIN = "standin_building:StandInBuilding"
#: columns that hold wall-clock times, which legitimately differ between identical runs
TIMING = ["mpc_solve_ms_median", "mpc_solve_ms_p95", "mpc_solve_ms_max", "propose_s"]


@pytest.fixture(scope="module")
def arx_file(tmp_path_factory):
    """An ARX(10) fitted on a week of randomised bang-bang on the stand-in building."""
    path = tmp_path_factory.mktemp("arx") / "arx_standin.json"
    save_model(standin_arx(), path)
    return path


def cfg(arx_file, **kw):
    base = dict(
        method="cpbo",
        occupant="comfort",
        seed=1,
        n_days=2,
        warmup_start_day=40,
        arx_path=str(arx_file),
        building=STANDIN,
        pbo=PBOSettings(grid_size=6),
        mapping_points=5,
    )
    base.update(kw)
    return tuning.RunConfig(**base)


def test_loop_records_consistent_days_and_steps(arx_file):
    res = tuning.simulate(cfg(arx_file, n_days=3))
    d, s = res.days, res.steps
    assert list(d["day"]) == [42, 43, 44]
    assert len(s) == 3 * 96
    np.testing.assert_allclose(np.diff(s["time_s"]), STEP_S)  # contiguous 900 s steps
    assert s["time_s"].iloc[0] == 42 * DAY_S  # the start of the first step
    # one unit convention in stored tables: degC, no kelvin
    assert s["y_next_c"].between(5.0, 35.0).all() and s["t_out_next_c"].between(-30, 40).all()
    assert set(tuning.STORED_STEP_COLUMNS) < set(s.columns)
    # the day's cost is the integral of its steps' power x price (EUR)
    for day, g in s.groupby("day"):
        c = float((g["q_mean_w"] * g["price"]).sum() * STEP_S / 3.6e6)
        assert d.loc[d["day"] == day, "cost_eur"].item() == pytest.approx(c)
    # the stand-in has no energy meter: the step's power is its end-of-step sample
    np.testing.assert_array_equal(s["q_mean_w"], s["reaQHea_y"])
    # comfort occupant: J = -d_t; answers from the second day on, q = 1 iff J_t >= J_t-1
    np.testing.assert_allclose(d["J"], -d["discomfort"])
    assert np.isnan(d["q"].iloc[0])
    for t in (1, 2):
        assert d["q"].iloc[t] == float(d["J"].iloc[t] >= d["J"].iloc[t - 1])
    # theta in Theta, the MPC solved every step, the learned mapping is on the z grid
    assert d["theta1"].between(0.0889, 0.1019).all() and d["theta2"].between(20, 26).all()
    assert (d["mpc_solves"] == 96).all()
    assert list(res.mapping["z"]) == [-10.0, -5.0, 0.0, 5.0, 10.0]
    # the context z_t is the occupant's T_env (the paper defines them as one quantity: the
    # day's mean outdoor temperature, from the forecast) and agrees with the measured samples
    np.testing.assert_array_equal(d["z_c"], d["t_env_c"])
    measured = s.groupby("day")["t_out_next_c"].mean().to_numpy()  # degC, as every column
    assert np.all(np.abs(d["z_c"].to_numpy() - measured) < 0.5)


def test_occupied_protocol_skips_the_weekend_and_compares_monday_with_friday(arx_file):
    """Friday to Monday under the default protocol: the building runs and is paid for every
    day; the weekend has no proposal (theta NaN), no discomfort and no answer, its bounds are
    15 C throughout; Monday's answer compares Monday with Friday. The every-day protocol
    proposes, scores and answers on all four days."""
    res = tuning.simulate(cfg(arx_file, start_day=46, n_days=4, warmup_start_day=44))
    d, s = res.days.set_index("day"), res.steps
    assert list(d.index) == [46, 47, 48, 49] and (d["protocol"] == "occupied").all()
    assert list(d["occupied"]) == [True, False, False, True]
    weekend = d.loc[[47, 48]]
    assert weekend[["theta1", "theta2", "discomfort", "J", "q"]].isna().all().all()
    assert (d["cost_eur"] >= 0).all() and d.loc[[46, 48, 49], "cost_eur"].gt(0).all()
    assert (d["mpc_solves"] == 96).all()
    assert (s.loc[s["day"].isin([47, 48]), "lower_c"] == 15.0).all()
    assert np.isnan(d.loc[46, "q"])  # the run's first occupied day has nothing to compare
    assert d.loc[49, "q"] == float(d.loc[49, "J"] >= d.loc[46, "J"])  # Monday with Friday
    np.testing.assert_allclose(d.loc[[46, 49], "J"], -d.loc[[46, 49], "discomfort"])
    assert d.loc[[46, 49], "theta1"].between(0.0889, 0.1019).all()
    every = tuning.simulate(cfg(arx_file, start_day=46, n_days=4, warmup_start_day=44,
                                protocol="everyday")).days.set_index("day")  # fmt: skip
    assert every["occupied"].all() and every["theta1"].notna().all()
    assert every["discomfort"].notna().all() and every["q"].iloc[1:].notna().all()
    assert every.loc[47, "q"] == float(every.loc[47, "J"] >= every.loc[46, "J"])
    # the MPC's bound on Saturday follows theta there (some daytime bound above 15 C)
    sat = tuning.simulate(cfg(arx_file, start_day=46, n_days=2, warmup_start_day=44,
                              protocol="everyday")).steps  # fmt: skip
    assert (sat.loc[sat["day"] == 47, "lower_c"] > 15.0).any()
    # comfort losses sum the occupied days only; costs every day
    both = pd.concat([res.days, tuning.simulate(cfg(arx_file, method="baseline", start_day=46,
                      n_days=4, warmup_start_day=44)).days])  # fmt: skip
    assert list(analysis.loss_matrix(both[both["method"] == "cpbo"], "comfort").index) == [46, 49]
    assert len(analysis.loss_matrix(both[both["method"] == "cpbo"], "energy")) == 4


def test_the_every_day_protocol_is_the_former_rule_and_weekdays_agree(arx_file):
    """The every-day protocol is the former behaviour: theta's bounds in daytime on every
    day (the rule written out here with the daytime mask alone, weekends included). Monday
    to Wednesday, whose MPC horizons never reach a weekend, the two protocols give the same
    run: they differ on weekends only."""
    t = 40 * DAY_S + STEP_S * np.arange(1, 7 * 96 + 1)  # Saturday to Friday
    p = inputs.heating_price(t)
    theta = (0.0995, 23.0)
    former = np.where(inputs.daytime_mask(t), np.where(p <= theta[0], theta[1], 20.0), 15.0)
    np.testing.assert_array_equal(
        mpc.lower_bound_c(t, p, theta, MPCSettings(protocol="everyday")), former)
    weekday = inputs.weekday_mask(t)
    np.testing.assert_array_equal(mpc.lower_bound_c(t, p, theta), np.where(weekday, former, 15.0))
    # the samples are the steps' ends t_{k+1}: Sunday's last one is Monday 00:00
    assert weekday.sum() == 5 * 96 and not weekday[: 2 * 96 - 1].any()
    runs = {pr: tuning.simulate(cfg(arx_file, n_days=3, protocol=pr)) for pr in config.PROTOCOLS}
    a, b = runs["occupied"], runs["everyday"]
    drop = [*TIMING, "protocol"]
    pd.testing.assert_frame_equal(a.days.drop(columns=drop), b.days.drop(columns=drop))
    pd.testing.assert_frame_equal(a.steps.drop(columns=["solve_ms"]),
                                  b.steps.drop(columns=["solve_ms"]))  # fmt: skip
    pd.testing.assert_frame_equal(a.mapping, b.mapping)


def test_protocol_is_one_setting_of_the_run(arx_file):
    c = cfg(arx_file, protocol="everyday")
    assert c.mpc_settings().protocol == "everyday" and c.label().endswith("-everyday")
    assert cfg(arx_file).mpc_settings().protocol == "occupied"
    assert runstore.run_key(c) != runstore.run_key(cfg(arx_file))
    b = [cfg(arx_file, method="baseline", protocol=p) for p in ("occupied", "everyday")]
    assert runstore.run_key(b[0]) != runstore.run_key(b[1])  # scored on other hours
    with pytest.raises(ValueError, match="protocol"):
        cfg(arx_file, protocol="weekends")
    with pytest.raises(ValueError, match="protocol is set once"):
        cfg(arx_file, protocol="occupied", mpc=MPCSettings(protocol="everyday"))


def test_same_seed_same_results_and_seeds_differ(arx_file):
    a = tuning.simulate(cfg(arx_file, seed=3)).days.drop(columns=TIMING)
    b = tuning.simulate(cfg(arx_file, seed=3)).days.drop(columns=TIMING)
    pd.testing.assert_frame_equal(a, b)
    c = tuning.simulate(cfg(arx_file, seed=4)).days
    assert not np.allclose(a["theta2"], c["theta2"])  # a different random first theta


def test_run_caches_and_a_rerun_loads(arx_file, tmp_path, monkeypatch):
    c = cfg(arx_file)
    first = tuning.run(c, cache_dir=tmp_path)
    folder = runstore.run_path(c, tmp_path)
    assert (folder / "days.csv").is_file() and (folder / "config.json").is_file()
    side = json.loads((folder / "config.json").read_text())
    assert side["key"] == runstore.run_key(c)
    assert side["payload"]["arx_sha256"] == files.file_sha256(arx_file)

    def boom(_cfg, **_kw):
        raise AssertionError("a cached run must not be recomputed")

    monkeypatch.setattr(tuning, "simulate", boom)
    again = tuning.run(c, cache_dir=tmp_path)
    pd.testing.assert_frame_equal(first.days, again.days, check_dtype=False)
    pd.testing.assert_frame_equal(first.mapping, again.mapping, check_dtype=False)


def test_keys_follow_the_configuration(arx_file, tmp_path):
    base = cfg(arx_file)
    k = runstore.run_key(base)
    assert runstore.run_key(cfg(arx_file)) == k  # a pure function of the configuration
    changed = [
        cfg(arx_file, seed=2),
        cfg(arx_file, method="pbo"),
        cfg(arx_file, occupant="energy"),
        cfg(arx_file, n_days=3),
        cfg(arx_file, pbo=PBOSettings(grid_size=7)),
        cfg(arx_file, noise_scale=0.5),
        dataclasses.replace(base, pmv=dataclasses.replace(base.pmv, clo=0.9)),
    ]
    keys = {runstore.run_key(c) for c in changed}
    assert k not in keys and len(keys) == len(changed)
    # the ARX model's content is part of the key, its path is not
    other = tmp_path / "arx_copy.json"
    other.write_text(arx_file.read_text())
    assert runstore.run_key(cfg(arx_file, arx_path=str(other))) == k
    other.write_text(arx_file.read_text().replace('"ridge": 0.0001', '"ridge": 0.001'))
    assert runstore.run_key(cfg(arx_file, arx_path=str(other))) != k
    # one baseline for every occupant and seed, independent of the ARX model
    b1 = cfg(arx_file, method="baseline", occupant="energy", seed=0)
    b2 = cfg(arx_file, method="baseline", occupant="comfort", seed=7, arx_path=str(other))
    assert runstore.run_key(b1) == runstore.run_key(b2)
    sweep = tuning.sweep_configs(seeds=[0, 1], n_days=2, building=STANDIN, arx_path=str(arx_file))
    assert len(sweep) == 9 and len(tuning.unique_configs(sweep)) == 9


def test_bad_inputs_give_clear_errors(arx_file):
    with pytest.raises(ValueError, match="method must be one of"):
        cfg(arx_file, method="bayes")
    with pytest.raises(ValueError, match="occupant must be one of"):
        cfg(arx_file, occupant="money")
    with pytest.raises(ValueError, match="n_days"):
        cfg(arx_file, n_days=0)
    with pytest.raises(ValueError, match="seed"):
        cfg(arx_file, seed=-1)
    with pytest.raises(ValueError, match="within the year"):
        cfg(arx_file, start_day=340, n_days=60)
    with pytest.raises(ValueError, match="Theta"):
        cfg(arx_file, pbo=PBOSettings(theta0=(0.2, 22.0)))
    with pytest.raises(ValueError, match="n_workers"):
        tuning.run_sweep([], n_workers=0)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        runstore.run_key(cfg(arx_file, arx_path="/nonexistent/arx.json"))


def test_a_tuner_with_other_bounds_runs_its_own_theta(arx_file):
    """Theta has one owner in a run: the tuner's bounds are the MPC's, so a tuner searching
    another Theta is not rejected by a second, fixed check."""
    other = ((0.0889, 0.1019), (17.0, 19.0))  # every theta2 below the paper's 20 C
    c = cfg(arx_file, n_days=2, pbo=PBOSettings(grid_size=4, theta_bounds=other))
    assert c.mpc_settings().theta_bounds == other
    d = tuning.simulate(c).days
    assert d["theta2"].between(17.0, 19.0).all() and (d["mpc_solves"] == 96).all()
    with pytest.raises(ValueError, match="Theta is set once"):
        cfg(arx_file, pbo=PBOSettings(theta_bounds=other),
            mpc=MPCSettings(theta_bounds=((0.09, 0.1), (18.0, 19.0))))  # fmt: skip


def test_baseline_run_serves_both_occupants(arx_file):
    res = tuning.simulate(cfg(arx_file, method="baseline", n_days=2))
    d = res.days
    assert (d["occupant"] == "both").all() and d["J"].isna().all()
    assert (d["cost_eur"] > 0).all() and (d["discomfort"] > 0).all()
    assert res.mapping.empty and (d["mpc_solves"] == 0).all()


# --- analysis -----------------------------------------------------------------------------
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
    m = pd.DataFrame({"z": np.r_[z, z], "theta2": np.r_[21 + 0 * z, 23 + 0 * z]})
    assert analysis.mapping_slope(m) == pytest.approx(0.0, abs=1e-12)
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
    np.testing.assert_array_equal(analysis.theta2_target_c(days["z_c"]), [20, 22, 23, 26] * 2)
    # second half = days 44, 45: |24 - 23|, |26 - 26|, |22 - 23|, |27 - 26| -> mean 0.75
    assert analysis.theta2_tracking_error(days).to_dict() == {"cpbo": 0.75}
    z = np.linspace(-10, 10, 5)
    m = pd.DataFrame({"z": np.r_[z, z], "theta2": np.r_[21 + 0.5 * z, 22 + 0.5 * z]})
    m.loc[m["z"] == 10.0, "theta2"] = 0.0  # outside the range seen: must not count
    assert analysis.slope_over_contexts(m, (-5.0, 5.0)) == pytest.approx(0.5)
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


def test_a_run_whose_result_depended_on_the_clock_is_not_cached(arx_file, tmp_path):
    """A solve stopped by a wall-clock limit depends on the machine's load, not on the
    configuration: the run is returned with a warning, counted, and never cached (a sweep
    that was suspended once cached 7 changed daily costs as if they were valid)."""
    c = cfg(arx_file, mpc=MPCSettings(time_limit_s=1e-9))  # every solve runs out of time
    with pytest.warns(tuning.TimingDependentWarning, match="not cached"):
        res = tuning.run(c, cache_dir=tmp_path)
    assert res.meta["timing_dependent"] and res.meta["mpc_time_limited"] > 0
    assert res.days["mpc_stopped_short"].sum() == res.meta["mpc_stopped_short"] > 0
    assert runstore.load_run(c, tmp_path) is None and not runstore.is_cached(c, tmp_path)
    with pytest.raises(ValueError, match="wall clock"):
        runstore.write_run(res, tmp_path)
    # a sweep returns it too (uncached), in its place
    with pytest.warns(tuning.TimingDependentWarning):
        out = tuning.run_sweep([cfg(arx_file, method="baseline"), c], n_workers=1,
                               cache_dir=tmp_path, progress=False)  # fmt: skip
    assert [r.config.label() for r in out] == ["baseline", c.label()]
    assert out[1].meta["timing_dependent"]


def test_an_iteration_limited_run_is_deterministic_and_cached(arx_file, tmp_path):
    """The iteration limit is deterministic: solves it stops are counted per day, and the run
    is the same every time, so it is cached."""
    c = cfg(arx_file, mpc=MPCSettings(iteration_limit=1))
    a = tuning.run(c, cache_dir=tmp_path)
    assert (a.days["mpc_stopped_short"] > 0).all() and not a.meta["timing_dependent"]
    assert runstore.is_cached(c, tmp_path)
    b = tuning.simulate(c)
    pd.testing.assert_frame_equal(a.days.drop(columns=TIMING), b.days.drop(columns=TIMING),
                                  check_dtype=False)  # fmt: skip
    # the default limit is never reached, and the margin is recorded
    d = tuning.simulate(cfg(arx_file)).days
    assert (d["mpc_stopped_short"] == 0).all()
    assert (d["mpc_iterations_max"] < MPCSettings().iteration_limit / 50).all()


# --- the saved warm-up on the FMU -----------------------------------------------------------
def test_a_saved_warm_up_gives_the_same_runs(emulator_fmu, emulator_arx, tmp_path, monkeypatch):
    """The warm-up's end state is computed once and reused by later runs (tuned or baseline)
    on the same building and days; every run is identical with it, without it, and after
    its file was damaged (then it is recomputed)."""
    fmu, fmu_arx = emulator_fmu, emulator_arx  # our emulator, the ARX model recorded on it
    c = tuning.RunConfig(method="cpbo", occupant="comfort", seed=0, n_days=1,
                         warmup_start_day=39, fmu_path=str(fmu), arx_path=str(fmu_arx),
                         pbo=PBOSettings(grid_size=4), mapping_points=3)  # fmt: skip
    loads = []
    real_load = runstore.load_state
    monkeypatch.setattr(runstore, "load_state",
                        lambda *a, **k: (lambda r: (loads.append(r is not None), r)[1])(
                            real_load(*a, **k)))  # fmt: skip

    def tables(res):
        return res.days.drop(columns=TIMING), res.steps.drop(columns=["solve_ms"])

    ref = tables(tuning.simulate(c))  # no store: computed
    assert loads == []
    for _ in range(2):  # computed and stored, then loaded
        got = tables(tuning.simulate(c, warm_up_store=tmp_path))
        for r, g in zip(ref, got, strict=True):
            pd.testing.assert_frame_equal(r, g, check_exact=True)
    assert loads == [False, True]
    (folder,) = [p for p in tmp_path.iterdir() if p.name.startswith("warmup-d39-d42-")]
    (folder / "state.bin").write_bytes(b"not a state")
    with pytest.warns(runstore.StoredRunWarning, match="stored state warmup-d39-d42"):
        got = tables(tuning.simulate(c, warm_up_store=tmp_path))
    pd.testing.assert_frame_equal(ref[1], got[1], check_exact=True)
    assert loads == [False, True, False]  # damaged: recomputed (and stored again)
    base = dataclasses.replace(c, method="baseline")
    b_ref = tuning.simulate(base).steps
    b_got = tuning.simulate(base, warm_up_store=tmp_path).steps
    pd.testing.assert_frame_equal(b_ref, b_got, check_exact=True)
    assert loads == [False, True, False, True]  # the baseline reuses the tuned run's warm-up
    assert len([p for p in tmp_path.iterdir() if p.name.startswith("warmup-")]) == 1



def test_theta2_acts_from_the_cheapest_daytime_price_on():
    p = cheapest_daytime_price()
    t1 = np.array([0.0889, p - 1e-9, p, 0.1019, np.nan])
    np.testing.assert_array_equal(analysis.theta2_acts(t1), [False, False, True, True, False])
    eff = analysis.effective_daytime_lower_c(t1, np.array([24.0, 25.0, 23.0, 21.0, 22.0]))
    np.testing.assert_array_equal(eff[:4], [20.0, 20.0, 23.0, 21.0])
    assert np.isnan(eff[4])  # no theta, no bound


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
