"""Benchmark of the economic MPC solve on LPs captured from a tuning run on the FMU.

Run:  .venv/bin/python benchmarks/bench_mpc.py [--days 10] [--rebuild-steps 60]

A contextual-PBO run for the comfort occupant (``--days`` days, our FMU, notebook 01's ARX
model) is simulated once and every call of the MPC's solve is captured (history, forecast,
theta, time). The captured sequence, with theta changing from day to day as in a run, is
then replayed in this process by:

* ``production``: :meth:`cpbo_lite.mpc.EconomicMPC.solve` on one persistent, warm-started
  HiGHS model (the call a run makes: forecast checks, free response, bounds, HiGHS, result);
* ``bare highspy``: the same LPs (the costs and row bounds ``production`` gave HiGHS) on
  one warm-started model of the same LP with nothing but ``changeColsCost``,
  ``changeRowsBounds``, ``run`` and ``getSolution``: the floor of any wrapper;
* ``bare, 2 rows``: bare highspy on the same problems with one row per temperature bound
  and one slack per step, the LP the MPC's ranged rows (two slacks, one row a step) replace;
* ``highs_rebuild``: a new EconomicMPC (matrices and HiGHS model) for every problem;
* ``cvxpy_param``: the condensed LP as a cvxpy problem with parameters (DPP), built once;
* ``cvxpy_rebuild``: the LP formulated from scratch in cvxpy every step (the ARX as equality
  constraints), solved with HiGHS: the rebuild-every-step reference.

Prints the median and 95th percentile per call of each, the ratios to ``production`` and the
largest relative difference of the optimal costs. Targets: ``production`` median <= 350 us,
and >= 10x faster than ``cvxpy_rebuild``.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as make and the sweep's workers set it

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cvxpy as cp  # noqa: E402
import highspy  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cpbo_lite import config, tuning  # noqa: E402
from cpbo_lite.arx import ARXModel, free_response_map, load_model, valve_response_matrix  # noqa: E402
from cpbo_lite.mpc import (  # noqa: E402
    EconomicMPC,
    MPCSettings,
    _quiet_highs,
    horizon_inputs,
    lower_bounds,
    set_matrix,
)
from cpbo_lite.pbo import PBOSettings  # noqa: E402

TARGET_US = 350.0


def capture(days: int, arx_path: str) -> tuple[ARXModel, list[tuple]]:
    """Every solve call of a ``days``-day contextual-PBO run on the FMU (copied arguments),
    with the ARX model at ``arx_path``."""
    cfg = tuning.RunConfig(method="cpbo", occupant="comfort", seed=0, n_days=days,
                           pbo=PBOSettings(grid_size=8), arx_path=arx_path)  # fmt: skip
    cases: list[tuple] = []
    solve = EconomicMPC.solve

    def recording(self, y_hist, u_hist, forecast, theta, time_s):
        fc = {k: np.array(forecast[k]) for k in forecast}
        cases.append((np.array(y_hist), np.array(u_hist), fc, tuple(theta), float(time_s)))
        return solve(self, y_hist, u_hist, forecast, theta, time_s)

    EconomicMPC.solve = recording
    try:
        tuning.simulate(cfg)
    finally:
        EconomicMPC.solve = solve
    return load_model(cfg.resolved("arx_path")), cases


def lp_data(model: ARXModel, cases: list[tuple], settings: MPCSettings) -> list[tuple]:
    """The (costs, row lower, row upper) that ``production`` passes to HiGHS for each case."""
    mpc = EconomicMPC(model, settings)
    h, out = mpc._h, []
    cost_fn, bounds_fn = h.changeColsCost, h.changeRowsBounds
    rec: dict[str, np.ndarray] = {}
    h.changeColsCost = lambda n, i, c: (rec.__setitem__("c", np.array(c)), cost_fn(n, i, c))[1]
    h.changeRowsBounds = lambda n, i, lo, up: (
        rec.update(lo=np.array(lo), up=np.array(up)), bounds_fn(n, i, lo, up))[1]  # fmt: skip
    for case in cases:
        mpc.solve(*case)
        out.append((rec["c"], rec["lo"], rec["up"]))
    return out


def bare_highspy(model: ARXModel, lps: list[tuple], settings: MPCSettings) -> tuple:
    """Per-call times [s] and optimal costs of bare highspy on the captured LPs."""
    h = EconomicMPC(model, settings)._h  # the same LP, passed once, nothing else used
    return _replay(h, settings.horizon, lps, "bare highspy")


def _replay(h: highspy.Highs, n_costs: int, lps: list[tuple], path: str) -> tuple:
    """Per-call times [s] and optimal costs of ``h`` re-solving ``lps`` (the first
    ``n_costs`` column costs and all the row bounds of each) from the previous basis: cost,
    bounds, run and the solution, nothing else."""
    cols = np.arange(n_costs, dtype=np.int32)
    n_rows = h.getNumRow()
    rows = np.arange(n_rows, dtype=np.int32)
    times, costs = [], []
    for c, lo, up in lps:
        t0 = time.perf_counter()
        h.changeColsCost(n_costs, cols, c)
        h.changeRowsBounds(n_rows, rows, lo, up)
        h.run()
        h.getSolution()
        times.append(time.perf_counter() - t0)
        _check_optimal(h, path)
        costs.append(h.getObjectiveValue())
    return np.array(times), np.array(costs)


def _check_optimal(h: highspy.Highs, path: str) -> None:
    """A RuntimeError unless ``h``'s last run was optimal: a refused or failed run would time
    nothing and pass for a fast floor."""
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        raise RuntimeError(f"{path}: a replayed LP was not solved ({h.getModelStatus()})")


def bare_two_rows(model: ARXModel, lps: list[tuple], settings: MPCSettings) -> tuple:
    """Per-call times [s] and optimal costs of bare highspy on the same problems written with
    one row per bound (``y - eps <= 26``, ``y + eps >= L``, one slack eps per step): the form
    the MPC's ranged rows replace, as the reference of that choice."""
    N = settings.horizon
    G = EconomicMPC(model, settings).G
    eye, inf = np.eye(N), highspy.kHighsInf
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = 2 * N, 2 * N
    lp.col_cost_ = np.concatenate([np.zeros(N), np.full(N, settings.slack_weight)])
    lp.col_lower_ = np.zeros(2 * N)
    lp.col_upper_ = np.concatenate([np.ones(N), np.full(N, inf)])
    lp.row_lower_, lp.row_upper_ = np.full(2 * N, -inf), np.full(2 * N, inf)
    set_matrix(lp, np.vstack([np.hstack([G, -eye]), np.hstack([G, eye])]))
    h = _quiet_highs()
    h.setOptionValue("presolve", "off")
    h.setOptionValue("threads", 1)  # as the MPC's model
    h.passModel(lp)
    two_row = []  # the same bounds on two rows a step, written before the timing
    for c, lo, up in lps:
        row_lo, row_up = np.full(2 * N, -inf), np.full(2 * N, inf)
        row_up[:N] = up  # y_free + G u - eps <= 26
        row_lo[N:] = lo  # y_free + G u + eps >= L
        two_row.append((c, row_lo, row_up))
    return _replay(h, N, two_row, "bare, 2 rows")


def cvxpy_rebuild_solve(model: ARXModel, case: tuple, settings: MPCSettings) -> float:
    """The LP from scratch in cvxpy (ARX equalities, y as variables), HiGHS; optimal cost."""
    y_hist, u_hist, fc, theta, time_s = case
    a, B, c = model.physical()
    n, N = model.n, settings.horizon
    cols, price = horizon_inputs(model, fc, settings)
    exo = np.column_stack([v for _, v in cols])
    lo = lower_bounds(time_s + config.STEP_S * np.arange(1, N + 1), price, theta, settings)
    u = cp.Variable(N)
    eps = cp.Variable(N, nonneg=True)
    y = cp.Variable(N)
    y_all = cp.hstack([y_hist[-n:], y])
    valve = cp.hstack([u_hist[-(n - 1) :, 0], u])
    ex_all = np.vstack([u_hist[-(n - 1) :, 1:], exo])
    rhs = c
    for j in range(n):
        sl = slice(n - 1 - j, n - 1 - j + N)
        rhs = rhs + a[j] * y_all[sl] + B[0, j] * valve[sl] + ex_all[sl] @ B[1:, j]
    cons = [y == rhs, u >= 0, u <= 1, y <= settings.upper_c + eps, y >= lo - eps]
    prob = cp.Problem(cp.Minimize(price[:N] @ u + settings.slack_weight * cp.sum(eps)), cons)
    prob.solve(solver=cp.HIGHS)
    return float(prob.value)


class CvxpyParam:
    """Condensed LP as a DPP-parametrised cvxpy problem, built once."""

    def __init__(self, model: ARXModel, settings: MPCSettings):
        self.model, self.s = model, settings
        N = settings.horizon
        self.G = valve_response_matrix(model, N)
        self.free = free_response_map(model, N)
        self.p = cp.Parameter(N)
        self.up = cp.Parameter(N)
        self.lo = cp.Parameter(N)
        self.u = cp.Variable(N)
        eps = cp.Variable(N, nonneg=True)
        yy = self.G @ self.u
        cons = [self.u >= 0, self.u <= 1, yy <= self.up + eps, yy >= self.lo - eps]
        obj = cp.Minimize(self.p @ self.u + settings.slack_weight * cp.sum(eps))
        self.prob = cp.Problem(obj, cons)

    def solve(self, case: tuple) -> float:
        y_hist, u_hist, fc, theta, time_s = case
        cols, price = horizon_inputs(self.model, fc, self.s)
        exo = np.column_stack([v for _, v in cols])
        y_free = self.free(y_hist, u_hist, exo)
        lo = lower_bounds(time_s + config.STEP_S * np.arange(1, self.s.horizon + 1), price,
                          theta, self.s)
        self.p.value = price[: self.s.horizon]
        self.up.value = self.s.upper_c - y_free
        self.lo.value = lo - y_free
        self.prob.solve(solver=cp.HIGHS)
        return float(self.prob.value)


def timed(fn, cases) -> tuple[np.ndarray, np.ndarray]:
    times, costs = [], []
    for case in cases:
        t0 = time.perf_counter()
        costs.append(fn(case))
        times.append(time.perf_counter() - t0)
    return np.array(times), np.array(costs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--days", type=int, default=10, help="days of the captured run")
    ap.add_argument("--rebuild-steps", type=int, default=60, help="problems for the slow paths")
    ap.add_argument("--repeat", type=int, default=3, help="replays of the fast paths")
    ap.add_argument("--arx", default=config.FULL.arx_model, help="notebook 01's ARX model file")
    args = ap.parse_args()
    print(f"capturing the MPC's LPs from a {args.days}-day contextual-PBO run on "
          f"{config.fmu_path().name} ...", flush=True)
    model, cases = capture(args.days, args.arx)
    settings = MPCSettings()
    slow = cases[: args.rebuild_steps]
    lps = lp_data(model, cases, settings)
    results: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    prod = EconomicMPC(model, settings)
    prod_runs = [timed(lambda c: prod.solve(*c).cost, cases) for _ in range(args.repeat)]
    bare_runs = [bare_highspy(model, lps, settings) for _ in range(args.repeat)]
    two_runs = [bare_two_rows(model, lps, settings) for _ in range(args.repeat)]
    results["production"] = (np.concatenate([t for t, _ in prod_runs]), prod_runs[0][1])
    results["bare highspy"] = (np.concatenate([t for t, _ in bare_runs]), bare_runs[0][1])
    results["bare, 2 rows"] = (np.concatenate([t for t, _ in two_runs]), two_runs[0][1])
    results["highs_rebuild"] = timed(lambda c: EconomicMPC(model, settings).solve(*c).cost, slow)
    par = CvxpyParam(model, settings)
    par.solve(cases[0])  # the first call compiles the DPP problem; not a per-step cost
    results["cvxpy_param"] = timed(par.solve, slow)
    results["cvxpy_rebuild"] = timed(lambda c: cvxpy_rebuild_solve(model, c, settings), slow)

    thetas = len({c[3] for c in cases})
    print(f"problems: {len(cases)} captured ({thetas} thetas; slow paths: the first "
          f"{len(slow)}), N = {settings.horizon}; fast paths replayed {args.repeat}x; load "
          f"average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    med_prod = np.median(results["production"][0])
    print(f"{'path':<15}{'median us':>11}{'p95 us':>9}{'x production':>14}"
          f"{'max rel cost diff':>19}")  # fmt: skip
    ref_cost = results["production"][1]
    for name, (t, c) in results.items():
        ref = ref_cost[: len(c)]
        diff = np.max(np.abs(c - ref) / np.maximum(np.abs(ref), 1e-9))
        print(f"{name:<15}{1e6 * np.median(t):>11.0f}{1e6 * np.percentile(t, 95):>9.0f}"
              f"{np.median(t) / med_prod:>14.2f}{diff:>19.2e}")  # fmt: skip
    ratio = np.median(results["cvxpy_rebuild"][0]) / med_prod
    bare = np.median(results["bare highspy"][0])
    print(f"production median {1e6 * med_prod:.0f} us (target <= {TARGET_US:.0f} us: "
          f"{'met' if 1e6 * med_prod <= TARGET_US else 'MISSED'}), {med_prod / bare:.2f}x bare "
          f"highspy on the same LPs; {ratio:.0f}x faster than cvxpy_rebuild (target >= 10x: "
          f"{'met' if ratio >= 10.0 else 'MISSED'})")
    two = np.median(results["bare, 2 rows"][0])
    print(f"the MPC's LP (one ranged row a step) solves in {bare / two:.2f}x the time of the "
          f"same problems with one row per bound, bare highspy both")


if __name__ == "__main__":
    main()
