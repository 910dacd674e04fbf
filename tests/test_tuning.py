"""The daily tuning loop: caching, determinism, keys, bad inputs.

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

from cpbo_lite import analysis, config, files, runstore, tuning
from cpbo_lite.arx import load_model, save_model
from cpbo_lite.config import DAY_S, STEP_S
from cpbo_lite.mpc import MPCSettings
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


def test_the_protocols_give_the_same_run_on_weekdays(arx_file):
    """Monday to Wednesday, whose MPC horizons never reach a weekend, the two protocols give
    the same run: they differ on weekends only (the rule: test_schedule.py)."""
    runs = {pr: tuning.simulate(cfg(arx_file, n_days=3, protocol=pr)) for pr in config.PROTOCOLS}
    a, b = runs["occupied"], runs["everyday"]
    drop = [*TIMING, "protocol"]
    pd.testing.assert_frame_equal(a.days.drop(columns=drop), b.days.drop(columns=drop))
    pd.testing.assert_frame_equal(a.steps.drop(columns=["solve_ms"]),
                                  b.steps.drop(columns=["solve_ms"]))  # fmt: skip
    pd.testing.assert_frame_equal(a.mapping, b.mapping)


def test_protocol_is_one_setting_of_the_run(arx_file):
    """The run holds its protocol once and hands it to its MPC."""
    c = cfg(arx_file, protocol="everyday")
    model = load_model(arx_file)
    assert c.controller(model, (0.095, 22.0)).mpc.protocol == "everyday"
    assert c.label().endswith("-everyday")
    assert cfg(arx_file).controller(model, (0.095, 22.0)).mpc.protocol == "occupied"
    assert runstore.run_key(c) != runstore.run_key(cfg(arx_file))
    b = [cfg(arx_file, method="baseline", protocol=p) for p in ("occupied", "everyday")]
    assert runstore.run_key(b[0]) != runstore.run_key(b[1])  # scored on other hours
    with pytest.raises(ValueError, match="RunConfig.protocol must be one of"):
        cfg(arx_file, protocol="weekends")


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
    assert c.controller(load_model(arx_file), (0.09, 18.0)).mpc.theta_bounds == other
    d = tuning.simulate(c).days
    assert d["theta2"].between(17.0, 19.0).all() and (d["mpc_solves"] == 96).all()
    # the MPC's check of Theta, when the run is configured (not in its sweep's worker)
    with pytest.raises(ValueError, match=r"theta2 .* may reach 26.0 degC, above upper_c = 24.0"):
        cfg(arx_file, mpc=MPCSettings(upper_c=24.0))


def test_baseline_run_serves_both_occupants(arx_file):
    res = tuning.simulate(cfg(arx_file, method="baseline", n_days=2))
    d = res.days
    assert (d["occupant"] == "both").all() and d["J"].isna().all()
    assert (d["cost_eur"] > 0).all() and (d["discomfort"] > 0).all()
    assert res.mapping.empty and (d["mpc_solves"] == 0).all()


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


def test_notebook_sweeps_run_each_protocol_once_and_then_load_it(arx_file, tmp_path, monkeypatch):
    monkeypatch.setenv(config.ENV_RESULTS_DIR, str(tmp_path))
    kw = dict(quick=True, n_seeds=1, n_days=1, grid_size=4, arx_path=str(arx_file),
              building=STANDIN, n_workers=1)  # fmt: skip
    sweeps = tuning.notebook_sweeps(("energy",), **kw)
    assert list(sweeps) == list(config.PROTOCOLS)
    n_scan = len(config.QUICK.reference_theta2_c)
    for p, s in sweeps.items():
        # the baseline, 2 tuners, the scan of fixed theta2, the rule (and the setback baseline)
        n_runs = 3 + n_scan + 1 + (p == "everyday")
        assert s.protocol == p and s.computed == n_runs and s.wall_s > 0
        assert (s.n_seeds, s.n_days, s.pbo.grid_size) == (1, 1, 4)
        assert [c.label() for c in s.configs] == [r.config.label() for r in s.runs]
        assert s.run("cpbo", 0).config.label() == f"cpbo-energy-s0{'-everyday' * (p == 'everyday')}"
        assert set(s.days["method"]) == {"baseline", *tuning.TUNED_METHODS}
        assert set(s.days["policy"]) == {"baseline", *tuning.TUNED_METHODS}  # never the setback
        assert set(s.mapping["method"]) == {"pbo", "cpbo"}
        assert set(s.reference_days["method"]) == set(tuning.REFERENCE_METHODS)
        assert s.reference_days["policy"].nunique() == n_scan + 1
        setback = s.setback_days
        assert set(setback["policy"]) == {"baseline-setback"} if p == "everyday" else setback.empty
        assert s.record() == {"runs_computed": n_runs, "fmu": {"stand_in": STANDIN}}
    again = tuning.notebook_sweeps(("energy",), protocols=("everyday",), **kw)["everyday"]
    assert again.computed == 0
    pd.testing.assert_frame_equal(again.days, sweeps["everyday"].days)
    pbo = PBOSettings(grid_size=3)  # a tuner's settings of its own replace the grid size
    assert tuning.notebook_sweeps(("energy",), pbo=pbo, protocols=("occupied",), **kw)[
        "occupied"].pbo == pbo  # fmt: skip
