"""Economic MPC: optimality against an independent cvxpy formulation, bounds, controller."""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import numpy as np
import pytest
from standin_building import StandInBuilding, baseline_history, standin_arx

from cpbo_lite import schedule
from cpbo_lite.config import DAY_S, STEP_S, T0_K, THETA_BOUNDS, check_theta
from cpbo_lite.inputs import heating_price
from cpbo_lite.mpc import (
    EconomicMPC,
    MPCController,
    MPCSettings,
    lower_bounds,
    mpc_theta_bounds,
)

N = 64


@pytest.fixture(scope="module")
def model():
    """An ARX(10) identified on a week of excitation of the stand-in building."""
    return standin_arx()


def random_case(rng: np.random.Generator):
    """A random state, forecast, theta and time (all in realistic ranges; the time on a
    weekday, where theta's daytime bounds apply under the default protocol)."""
    time_s = float(rng.integers(35 * 96, 95 * 96)) * STEP_S
    if (time_s // DAY_S) % 7 >= 5:  # Saturday or Sunday: the same time on the Friday
        time_s -= ((time_s // DAY_S) % 7 - 4) * DAY_S
    base = rng.uniform(16.5, 24.5)
    y_hist = base + np.cumsum(rng.normal(0, 0.15, 12))[::-1] * 0.3
    u_hist = np.column_stack(
        [rng.random(11), rng.uniform(-8, 8, 11), np.maximum(0, rng.normal(100, 150, 11))]
    )
    t = time_s + STEP_S * np.arange(N + 1)
    tout_c = rng.uniform(-8, 8) + 3 * np.sin(2 * np.pi * t / DAY_S + rng.uniform(0, 6))
    ghi = np.maximum(0, rng.uniform(0, 500) * np.sin(2 * np.pi * ((t % DAY_S) / DAY_S - 0.3)))
    forecast = {
        "TDryBul": tout_c[:N] + T0_K,
        "HGloHor": ghi[:N],
        "PriceDistrictHeatingPower": heating_price(t),
    }
    (lo1, hi1), (lo2, hi2) = THETA_BOUNDS
    theta = (rng.uniform(lo1, hi1), rng.uniform(lo2, hi2))
    return y_hist, u_hist, forecast, theta, time_s


def independent_lp(model, y_hist, u_hist, forecast, theta, time_s, *, zero_slack=False):
    """The paper's LP written from scratch: y as variables, ARX equalities, CLARABEL."""
    a, B, c = model.physical()
    n = model.n
    t1, t2 = theta
    price = np.asarray(forecast["PriceDistrictHeatingPower"])
    tout = np.asarray(forecast["TDryBul"])[:N] - 273.15
    ghi = np.asarray(forecast["HGloHor"])[:N]
    u = cp.Variable(N)
    eps = cp.Variable(N, nonneg=True)
    y = cp.Variable(N)
    # full sequences over times -n+1 .. N: measured past, then decision variables
    y_all = cp.hstack([np.asarray(y_hist[-n:], float), y])  # y(-n+1) .. y(N)
    valve = cp.hstack([u_hist[-(n - 1) :, 0], u])  # u(-n+1) .. u(N-1)
    tout_all = np.concatenate([u_hist[-(n - 1) :, 1], tout])
    ghi_all = np.concatenate([u_hist[-(n - 1) :, 2], ghi])
    rhs = c
    for j in range(n):
        sl = slice(n - 1 - j, n - 1 - j + N)  # times k - j for k = 0 .. N-1
        rhs = rhs + a[j] * y_all[sl] + B[0, j] * valve[sl]
        rhs = rhs + B[1, j] * tout_all[sl] + B[2, j] * ghi_all[sl]
    # the bound rule itself is the schedule's one copy, checked by hand in test_schedule.py
    lower = lower_bounds(time_s + STEP_S * np.arange(1, N + 1), price, (t1, t2), MPCSettings())
    cons = [y == rhs, u >= 0, u <= 1, y <= 26 + eps, y >= lower - eps]
    if zero_slack:
        cons.append(eps == 0)
    prob = cp.Problem(cp.Minimize(price[:N] @ u + 1000 * cp.sum(eps)), cons)
    prob.solve(
        solver=cp.CLARABEL,
        tol_gap_abs=1e-11,
        tol_gap_rel=1e-11,
        tol_feas=1e-11,
        max_iter=500,
    )
    return prob


def test_optimal_cost_matches_independent_formulation(model):
    mpc = EconomicMPC(model)
    rng = np.random.default_rng(2024)
    n_heating = n_zero_slack = 0
    for _ in range(50):
        y_hist, u_hist, fc, theta, time_s = random_case(rng)
        res = mpc.solve(y_hist, u_hist, fc, theta, time_s)
        ref = independent_lp(model, y_hist, u_hist, fc, theta, time_s)
        assert res.success and res.status == "optimal"
        assert ref.status == cp.OPTIMAL
        # both are LP optima; HiGHS' simplex vertex is exact to ~1e-9, CLARABEL's to 1e-11
        assert res.cost == pytest.approx(ref.value, rel=1e-6, abs=1e-9)
        n_heating += res.u.sum() > 1e-6
        # soft bounds respected whenever the LP admits zero slack
        feas = independent_lp(model, y_hist, u_hist, fc, theta, time_s, zero_slack=True)
        if feas.status == cp.OPTIMAL:
            n_zero_slack += 1
            assert res.slack.max() < 1e-7
            assert np.all(res.y <= res.upper + 1e-7)
            assert np.all(res.y >= res.lower - 1e-7)
        else:
            assert res.slack.max() > 1e-6
    # the sample must exercise both the energy term and feasible/infeasible-without-slack cases
    assert n_heating >= 30
    assert 10 <= n_zero_slack <= 49


def test_slack_is_the_violation_of_the_bounds(model):
    """The MPC's ranged rows carry two slacks a step (one per direction); their sum is the
    paper's eps: the violation of whichever bound is violated, max(0, L - y, y - 26)."""
    mpc = EconomicMPC(model)
    rng = np.random.default_rng(77)
    n_violated = 0
    for _ in range(40):
        res = mpc.solve(*random_case(rng))
        violation = np.maximum(0.0, np.maximum(res.lower - res.y, res.y - res.upper))
        np.testing.assert_allclose(res.slack, violation, atol=1e-7)
        n_violated += res.slack.max() > 1e-6
    assert n_violated >= 5  # the sample exercises the slacks


def test_theta2_above_the_upper_bound_is_refused(model):
    bad = ((0.09, 0.1), (20.0, 27.0))
    with pytest.raises(ValueError, match=r"theta_bounds: theta2 .* may reach 27.0 degC, above "
                                         r"upper_c = 26.0"):  # fmt: skip
        EconomicMPC(model, theta_bounds=bad)
    with pytest.raises(ValueError, match=r"may reach 25.0 degC, above upper_c = 24.0"):
        mpc_theta_bounds(((0.09, 0.1), (20.0, 25.0)), MPCSettings(upper_c=24.0))
    with pytest.raises(ValueError, match=r"theta_bounds\[1\] \(theta2\) must be finite"):
        MPCController(model, (0.095, 22.0), theta_bounds=((0.09, 0.1), (22.0, 21.0)))
    # a tuning run with such a tuner is refused when configured, not in its sweep's worker
    from cpbo_lite.pbo import PBOSettings
    from cpbo_lite.tuning import RunConfig

    with pytest.raises(ValueError, match=r"theta2 .* may reach 27.0 degC"):
        RunConfig(method="cpbo", pbo=PBOSettings(theta_bounds=((0.09, 0.1), (20.0, 27.0))))


_SOLVES_IN_A_FRESH_PROCESS = """
import json, sys
import highspy
import numpy as np
sys.path.insert(0, {tests!r})
from standin_building import standin_arx
from test_mpc import random_case
if {other_first!r}:  # another HiGHS model of the process starts HiGHS's threads first
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 2)
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = 1, 0
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = np.ones(1), np.zeros(1), np.ones(1)
    h.passModel(lp)
    assert h.run() == highspy.HighsStatus.kOk
from cpbo_lite.mpc import EconomicMPC
mpc = EconomicMPC(standin_arx())
rng = np.random.default_rng(3)
res = [mpc.solve(*random_case(rng)) for _ in range(12)]
print(json.dumps({{"one_thread": mpc._one_thread,
                  "solves": [[r.status, r.cost, r.u.tolist()] for r in res]}}))
"""


@pytest.mark.parametrize("other_first", [False, True])
def test_solves_whichever_model_started_highs_threads(other_first):
    """The MPC solves on one thread; HiGHS refuses that when another model of the process
    already started its threads with more, and the MPC then solves with them: the same
    optimal solves either way (each case in a fresh process: HiGHS's threads are global)."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    def solves(first: bool) -> list:
        code = _SOLVES_IN_A_FRESH_PROCESS.format(tests=str(Path(__file__).parent),
                                                 other_first=first)  # fmt: skip
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             check=True)  # fmt: skip
        return json.loads(out.stdout.strip().splitlines()[-1])

    got = solves(other_first)
    assert {r[0] for r in got["solves"]} == {"optimal"}
    assert got["one_thread"] is not other_first  # the fallback ran exactly when needed
    if other_first:
        assert got["solves"] == solves(False)["solves"]


def test_persistent_model_equals_fresh_model(model):
    """Warm-started re-solves give the same optimum as a newly built LP."""
    mpc = EconomicMPC(model)
    rng = np.random.default_rng(5)
    for _ in range(10):
        case = random_case(rng)
        warm = mpc.solve(*case)
        cold = EconomicMPC(model).solve(*case)
        assert warm.cost == pytest.approx(cold.cost, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(warm.y, cold.y, atol=1e-6)


def test_prediction_is_the_arx_model(model):
    from cpbo_lite.arx import predict_free_run

    rng = np.random.default_rng(9)
    y_hist, u_hist, fc, theta, time_s = random_case(rng)
    res = EconomicMPC(model).solve(y_hist, u_hist, fc, theta, time_s)
    U = np.vstack(
        [
            u_hist[-9:],
            np.column_stack([res.u, fc["TDryBul"] - T0_K, fc["HGloHor"]]),
            np.zeros((1, 3)),
        ]
    )
    y_sim = predict_free_run(model, y_hist[-10:], U)
    np.testing.assert_allclose(res.y, y_sim[10:], atol=1e-9)
    assert res.u0 == res.u[0] and res.solve_time_s > 0


def test_the_constraints_are_the_schedules_bounds_under_the_mpcs_protocol(model):
    """The bounds a solve sets are the schedule's rule at t_{k+1} with p_{k+1}
    (:func:`lower_bounds`), under the protocol the MPC was given, at every time of the week
    (the occupied mask kept per time of the week) and at a time off the whole second."""
    rng = np.random.default_rng(9)
    for protocol in ("occupied", "everyday"):
        mpc = EconomicMPC(model, protocol=protocol)
        assert mpc.protocol == protocol
        for t0 in (46 * DAY_S + 6 * 3600, 47 * DAY_S + 6 * 3600, 48 * DAY_S + 23 * 3600,
                   43 * DAY_S + 18.5 * 3600 + 0.5):  # fmt: skip
            for _ in range(2):  # the second solve at this time of the week reads the cache
                y_hist, u_hist, fc, theta, _ = random_case(rng)
                res = mpc.solve(y_hist, u_hist, fc, theta, t0)
                price = fc["PriceDistrictHeatingPower"]
                t_next = t0 + STEP_S * np.arange(1, N + 1)
                np.testing.assert_array_equal(
                    res.lower, lower_bounds(t_next, price, theta, protocol=protocol))
                occ = schedule.occupied_mask(t_next, protocol)
                np.testing.assert_array_equal(
                    res.lower, schedule.bounds_ahead(occ, np.asarray(price), *theta))
                t0 += 7 * DAY_S
    with pytest.raises(ValueError, match="protocol"):
        EconomicMPC(model, protocol="weekdays")
    with pytest.raises(ValueError, match=r"price must have at least as many entries as times_s \(64\)"):
        lower_bounds(STEP_S * np.arange(1, N + 1), np.full(10, 0.09), (0.095, 22.0))


def test_theta_and_forecast_errors(model):
    mpc = EconomicMPC(model)
    y_hist, u_hist, fc, _, time_s = random_case(np.random.default_rng(1))
    with pytest.raises(ValueError, match=r"theta1.*\[0.0889, 0.1019\]"):
        mpc.solve(y_hist, u_hist, fc, (0.2, 21.0), time_s)
    with pytest.raises(ValueError, match=r"theta2.*\[20.0, 26.0\]"):
        mpc.solve(y_hist, u_hist, fc, (0.095, 19.0), time_s)
    with pytest.raises(ValueError, match="theta"):
        check_theta((0.095,))
    bad = dict(fc, TDryBul=fc["TDryBul"] - T0_K)
    with pytest.raises(ValueError, match="kelvin"):
        mpc.solve(y_hist, u_hist, bad, (0.095, 21.0), time_s)
    with pytest.raises(ValueError, match="HGloHor"):
        mpc.solve(y_hist, u_hist, {k: v for k, v in fc.items() if k != "HGloHor"}, (0.095, 21), 0)
    short = dict(fc, HGloHor=fc["HGloHor"][:10])
    with pytest.raises(ValueError, match="horizon=64"):
        mpc.solve(y_hist, u_hist, short, (0.095, 21.0), time_s)
    nan = dict(fc, HGloHor=np.where(np.arange(N) == 3, np.nan, fc["HGloHor"]))
    with pytest.raises(ValueError, match="NaN"):
        mpc.solve(y_hist, u_hist, nan, (0.095, 21.0), time_s)
    with pytest.raises(ValueError, match="horizon"):
        MPCSettings(horizon=0)


def test_the_inputs_are_laid_out_and_checked_alike_for_any_forecast(model):
    """The MPC checks a forecast of float arrays in one pass and any other mapping column by
    column: both give the same LP (the same optimum, bit for bit), and a non-finite value
    anywhere, an infinity that passes the kelvin check included, is refused by name."""
    y_hist, u_hist, fc, theta, time_s = random_case(np.random.default_rng(4))
    arrays = EconomicMPC(model).solve(y_hist, u_hist, fc, theta, time_s)
    lists = EconomicMPC(model).solve(y_hist, u_hist, {k: list(v) for k, v in fc.items()},
                                     theta, time_s)  # fmt: skip
    assert arrays.success and lists.success
    for name in ("u", "y", "lower", "slack"):
        assert np.array_equal(getattr(arrays, name), getattr(lists, name)), name
    assert arrays.cost == lists.cost
    mpc = EconomicMPC(model)
    hot = dict(fc, TDryBul=np.where(np.arange(N) == 5, np.inf, fc["TDryBul"]))
    with pytest.raises(ValueError, match="NaN/inf.*TDryBul"):
        mpc.solve(y_hist, u_hist, hot, theta, time_s)
    price = dict(fc, PriceDistrictHeatingPower=np.where(np.arange(N + 1) == 7, np.nan,
                                                         fc["PriceDistrictHeatingPower"]))
    with pytest.raises(ValueError, match="NaN/inf.*PriceDistrictHeatingPower"):
        mpc.solve(y_hist, u_hist, price, theta, time_s)
    for y_bad, u_bad in ((np.where(np.arange(12) == 11, np.nan, y_hist), u_hist),
                         (y_hist, np.where(np.arange(33).reshape(11, 3) == 31, np.inf, u_hist))):
        with pytest.raises(ValueError, match="y_hist or u_hist contains NaN/inf"):
            mpc.solve(y_bad, u_bad, fc, theta, time_s)
    # after refusing, the same MPC solves the good problem to the same optimum
    assert np.array_equal(mpc.solve(y_hist, u_hist, fc, theta, time_s).u, arrays.u)


def run_closed_loop(model, theta, steps=96, fail_at=()):
    b = StandInBuilding()
    b.reset(43 * DAY_S, 3 * DAY_S)
    ctrl = MPCController(model, theta)
    # seed the ARX history from the warm-up's last steps (a second stand-in, same warm-up)
    ctrl.initialise(*baseline_history(43 * DAY_S, model.n, warmup_s=3 * DAY_S - 11 * STEP_S))
    real_solve = ctrl.mpc.solve
    calls = {"n": 0}

    def solve(*args, **kwargs):
        res = real_solve(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] - 1 in fail_at:
            res = dataclasses.replace(res, success=False, status="forced failure")
        return res

    ctrl.mpc.solve = solve
    temps, valves = [], []
    for _ in range(steps):
        fc = b.forecast(N + 1)
        u = ctrl.act(fc, b.time_s)
        y_now = b.measurements()["reaTZon_y"] - T0_K
        row = b.step({"oveValRad_u": u})
        temps.append(y_now)
        valves.append(u)
        ctrl.observe(
            row["reaTZon_y"] - T0_K, [u, fc["TDryBul"].iloc[0] - T0_K, fc["HGloHor"].iloc[0]]
        )
    return ctrl, b, np.array(temps), np.array(valves)


def test_controller_closed_loop_on_stand_in(model):
    """A day in closed loop: no fallbacks, bounds roughly kept, higher theta2 costs more.

    theta1 = 0.1019 (top of Theta) puts every daytime price at or below the threshold, so
    theta2 is the daytime bound all day.
    """
    ctrl20, b20, y20, u20 = run_closed_loop(model, (0.1019, 20.0))
    ctrl24, b24, y24, u24 = run_closed_loop(model, (0.1019, 24.0))
    for ctrl in (ctrl20, ctrl24):
        assert ctrl.fallbacks == 0 and len(ctrl.records) == 96
        assert all(r.status == "optimal" for r in ctrl.records)
        assert all(r.solve_time_s > 0 for r in ctrl.records)
    # the stand-in is not the ARX: allow model error, but the upper bound is far
    assert y20.max() < 26.5 and y24.max() < 26.5
    q20 = b20.history["reaQHea_y"].sum()
    q24 = b24.history["reaQHea_y"].sum()
    assert q24 > q20 * 1.05  # a warmer daytime floor needs more heat
    day = schedule.daytime_mask(43 * DAY_S + STEP_S * np.arange(96))
    assert y24[day].mean() > y20[day].mean() + 0.5


def test_fallback_is_counted_and_shifts_the_plan(model):
    ok, _, _, u_ok = run_closed_loop(model, (0.0955, 22.0), steps=8)
    ctrl, _, _, u = run_closed_loop(model, (0.0955, 22.0), steps=8, fail_at={3, 4})
    assert ctrl.fallbacks == 2
    assert [r.fallback for r in ctrl.records[3:5]] == ["shifted_plan", "shifted_plan"]
    assert [r.success for r in ctrl.records[3:5]] == [False, False]
    # step 3 applies move 1 of the plan from step 2, step 4 its move 2
    assert u[:3].tolist() == u_ok[:3].tolist()


def test_fallback_without_plan_is_bang_bang(model):
    ctrl, _, temps, u = run_closed_loop(model, (0.0955, 22.0), steps=3, fail_at={0, 1, 2})
    assert ctrl.fallbacks == 3
    assert all(r.fallback == "bang_bang" for r in ctrl.records)
    for r in ctrl.records:
        assert r.u == (1.0 if r.y_c < r.lower_c else 0.0)


def test_failed_solver_status_is_reported(model):
    """A HiGHS time limit of ~0 returns a non-optimal status, never a silent plan."""
    mpc = EconomicMPC(model, MPCSettings(time_limit_s=1e-12))
    res = mpc.solve(*random_case(np.random.default_rng(3)))
    if res.success:
        pytest.skip("HiGHS solved before checking its time limit; cannot force a failure here")
    assert res.status != "optimal" and np.isnan(res.u0)


def test_time_limit_applies_to_each_solve_not_the_total(model):
    """HiGHS's time limit is cumulative over a Highs object's life; the MPC re-solves the same
    object thousands of times a run, so each solve must get its own limit (a 60-day run once
    lost a third of its solves to 'time limit reached' after ~40 days). With a cumulative
    limit every solve after the first fifth would fail; a loaded machine may make a few
    single solves exceed 20 ms, hence the 10 % allowance."""
    settings = MPCSettings(time_limit_s=0.02)
    mpc = EconomicMPC(model, settings)
    rng = np.random.default_rng(7)
    statuses = []
    total = 0.0
    while total < 5 * settings.time_limit_s:  # well past the limit in total
        y_hist, u_hist, forecast, theta, time_s = random_case(rng)
        r = mpc.solve(y_hist, u_hist, forecast, theta, time_s)
        statuses.append(r.status)
        total += r.solve_time_s
    failed = [st for st in statuses if st != "optimal"]
    assert len(statuses) > 10 and len(failed) <= 0.1 * len(statuses), statuses


def test_iteration_limit_is_per_solve_and_deterministic(model):
    """The simplex iteration limit fails a solve whatever the machine's load, and, unlike
    HiGHS's time limit, it counts each solve on its own."""
    cases = [random_case(np.random.default_rng(s)) for s in range(40)]
    tight = EconomicMPC(model, MPCSettings(iteration_limit=1))
    per_solve = EconomicMPC(model, MPCSettings(iteration_limit=100))
    heating = total = 0
    for c in cases:
        ok = per_solve.solve(*c)
        assert ok.success  # each solve needs fewer than 100 iterations, ...
        total += per_solve._h.getInfo().simplex_iteration_count
        if ok.cost > 0:  # a problem that needs pivots (cost 0: the start basis is optimal)
            heating += 1
            assert not tight.solve(*c).success
    assert heating >= 10 and total > 100  # ... all of them together far more
    with pytest.raises(ValueError, match="iteration_limit"):
        MPCSettings(iteration_limit=0)


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("upper_c", float("nan"), r"upper_c must be a finite number \[0.0, 40.0\] degC"),
        ("night_lower_c", float("inf"), r"night_lower_c must be a finite number \[0.0, 40.0\]"),
        ("high_price_lower_c", 293.15, r"high_price_lower_c .*\[0.0, 40.0\] degC, got 293.15"),
        ("slack_weight", float("inf"), r"slack_weight must be a finite number > 0.0"),
        ("slack_weight", 0.0, r"slack_weight must be a finite number > 0.0"),
        ("night_lower_c", 27.0, r"night_lower_c = 27.0 degC must not exceed upper_c"),
        ("iteration_limit", 0, r"iteration_limit must be an integer >= 1"),
        ("iteration_limit", 2.5, r"iteration_limit must be an integer >= 1"),
        ("time_limit_s", float("nan"), r"time_limit_s must be > 0 s"),
    ],
)
def test_settings_out_of_range_are_refused_by_name(field, value, pattern):
    """A NaN or infinite bound would silently drop a constraint (every comparison with NaN is
    false) and an infinite slack weight makes every solve fail: refused, naming the setting
    and its range."""
    with pytest.raises(ValueError, match=pattern):
        MPCSettings(**{field: value})


def test_the_solver_has_a_deterministic_limit_and_the_clock_only_guards(model):
    """A run must be a pure function of its configuration: HiGHS stops at an iteration limit
    (deterministic); its wall-clock limit, which a suspended or starved process could hit,
    is only a guard against a hung solver, a minute per solve (and none with inf)."""
    mpc = EconomicMPC(model)
    h = mpc._h
    assert h.getOptionValue("simplex_iteration_limit")[1] == MPCSettings().iteration_limit
    assert MPCSettings().time_limit_s == 60.0
    unlimited = EconomicMPC(model, MPCSettings(time_limit_s=float("inf")))
    unlimited.solve(*random_case(np.random.default_rng(5)))
    assert unlimited._h.getOptionValue("time_limit")[1] == float("inf")
    # the limit is far above what a solve needs: none of many solves comes near it
    rng = np.random.default_rng(11)
    res = [mpc.solve(*random_case(rng)) for _ in range(30)]
    assert all(r.success and r.stopped_by == "" for r in res)
    assert 0 < max(r.iterations for r in res) < MPCSettings().iteration_limit / 50


def test_a_solve_stopped_by_the_iteration_limit_is_counted_and_reproducible(model):
    # a case whose solution is not the starting point (some valve opens)
    case = next(c for c in (random_case(np.random.default_rng(s)) for s in range(50))
                if EconomicMPC(model).solve(*c).iterations > 1)  # fmt: skip
    runs = [EconomicMPC(model, MPCSettings(iteration_limit=1)).solve(*case) for _ in range(2)]
    for r in runs:
        assert not r.success and r.stopped_by == "iterations" and np.isnan(r.u0)
    assert runs[0].status == runs[1].status == "iteration limit reached"
    # the controller logs why the solve failed and falls back
    ctrl = MPCController(model, case[3], MPCSettings(iteration_limit=1))
    ctrl.initialise(case[0], case[1])
    ctrl.act(case[2], case[4])
    assert ctrl.records[-1].stopped_by == "iterations" and ctrl.fallbacks == 1


def test_results_without_a_stopped_solve_do_not_depend_on_the_limits(model):
    """The deterministic limit changes nothing while no solve reaches it: the same plans as
    under the former wall-clock limit of 1 s."""
    rng = np.random.default_rng(2)
    old, new = EconomicMPC(model, MPCSettings(time_limit_s=1.0)), EconomicMPC(model)
    for _ in range(20):
        case = random_case(rng)
        a, b = old.solve(*case), new.solve(*case)
        assert a.success and b.success
        np.testing.assert_array_equal(a.u, b.u)
        assert a.cost == b.cost
