"""Benchmark of the economic MPC solve: production path vs rebuilding the problem every step.

Run:  .venv/bin/python benchmarks/bench_mpc.py [--model data/arx_model.json] [--steps 192]

All paths solve the same receding-horizon sequence of problems (a closed loop of ``--steps``
steps of 900 s), in one run:

* ``production``: :class:`cpbo_lite.mpc.EconomicMPC`, one persistent HiGHS LP, only bounds and
  costs updated, warm-started from the previous basis;
* ``highs_rebuild``: a new EconomicMPC (matrices and HiGHS model) built for every step;
* ``cvxpy_param``: a cvxpy problem built once with parameters (DPP), HiGHS, re-solved;
* ``cvxpy_rebuild``: the LP formulated from scratch in cvxpy every step (non-condensed, the ARX
  as equality constraints) and solved with HiGHS: the rebuild-every-step reference.

Prints the median and 95th percentile solve time of each and the ratios to production, and the
largest relative difference of the optimal costs. Targets (the MPC's speed targets): production median <= 3 ms
and >= 10x faster than ``cvxpy_rebuild``. Without a model file it identifies one on the tests'
stand-in building (and says so).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cvxpy as cp
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cpbo_lite.arx import ARXModel, load_model, prediction_matrices  # noqa: E402
from cpbo_lite.config import DAY_S, STEP_S, T0_K  # noqa: E402
from cpbo_lite.mpc import (  # noqa: E402
    EconomicMPC,
    MPCController,
    MPCSettings,
    forecast_arrays,
    lower_bounds,
)


def standin_model() -> tuple[ARXModel, object]:
    """ARX identified on a week of excitation of the tests' stand-in building."""
    sys.path.insert(0, str(ROOT / "tests"))
    from standin_building import StandInBuilding, standin_arx  # noqa: PLC0415

    return standin_arx(), StandInBuilding


def problem_sequence(model: ARXModel, steps: int, theta: tuple[float, float]) -> list[tuple]:
    """Receding-horizon problems from a closed loop of the MPC on the stand-in building."""
    sys.path.insert(0, str(ROOT / "tests"))
    from standin_building import StandInBuilding, baseline_history  # noqa: PLC0415

    n, N = model.n, MPCSettings().horizon
    b = StandInBuilding()
    b.reset(43 * DAY_S - (n + 1) * STEP_S, 3 * DAY_S)
    ctrl = MPCController(model, theta)
    ctrl.initialise(*baseline_history(43 * DAY_S, n, warmup_s=3 * DAY_S))
    b.reset(43 * DAY_S, 3 * DAY_S + (n + 1) * STEP_S)  # the same state, at the start
    seq = []
    for _ in range(steps):
        fc = b.forecast(N + 1)
        y_hist, u_hist = np.array(ctrl._y), np.array(ctrl._u)
        seq.append((y_hist, u_hist, {k: fc[k].to_numpy() for k in fc.columns}, theta, b.time_s))
        u = ctrl.act(fc, b.time_s)
        row = b.step({"oveValRad_u": u})
        exo = [fc["TDryBul"].iloc[0] - T0_K, fc["HGloHor"].iloc[0]]
        ctrl.observe(row["reaTZon_y"] - T0_K, [u, *exo])
    return seq


def cvxpy_rebuild_solve(model: ARXModel, case: tuple, settings: MPCSettings) -> float:
    """The LP from scratch in cvxpy (ARX equalities, y as variables), HiGHS; optimal cost."""
    y_hist, u_hist, fc, theta, time_s = case
    a, B, c = model.physical()
    n, N = model.n, settings.horizon
    exo, price = forecast_arrays(model, fc, settings)
    lo = lower_bounds(time_s, price, theta, settings)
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
        self.G = prediction_matrices(
            model, np.zeros(model.n), np.zeros((model.n - 1, 3)), np.zeros((N, 2))
        )[1]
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
        exo, price = forecast_arrays(self.model, fc, self.s)
        y_free, _ = prediction_matrices(self.model, y_hist, u_hist, exo)
        lo = lower_bounds(time_s, price, theta, self.s)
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
    ap.add_argument("--model", default=str(ROOT / "data" / "arx_model.json"))
    ap.add_argument("--steps", type=int, default=192, help="closed-loop steps (problems)")
    ap.add_argument("--rebuild-steps", type=int, default=60, help="problems for the slow paths")
    ap.add_argument("--theta1", type=float, default=0.1)
    ap.add_argument("--theta2", type=float, default=22.0)
    args = ap.parse_args()
    if Path(args.model).is_file():
        model = load_model(args.model)
        source = args.model
    else:
        model, _ = standin_model()
        source = "ARX identified on the tests' stand-in building (no model file found)"
    settings = MPCSettings()
    theta = (args.theta1, args.theta2)
    cases = problem_sequence(model, args.steps, theta)
    slow = cases[: args.rebuild_steps]

    prod = EconomicMPC(model, settings)
    results = {}
    results["production"] = timed(lambda c: prod.solve(*c).cost, cases)
    results["highs_rebuild"] = timed(lambda c: EconomicMPC(model, settings).solve(*c).cost, slow)
    par = CvxpyParam(model, settings)
    par.solve(cases[0])  # first call compiles the DPP problem; not a per-step cost
    results["cvxpy_param"] = timed(par.solve, slow)
    results["cvxpy_rebuild"] = timed(lambda c: cvxpy_rebuild_solve(model, c, settings), slow)

    print(f"model: {source}")
    print(
        f"problems: {len(cases)} (slow paths: {len(slow)}), N = {settings.horizon}, theta = {theta}"
    )
    med_prod = np.median(results["production"][0])
    print(
        f"{'path':<15}{'median ms':>11}{'p95 ms':>9}{'x production':>14}{'max rel cost diff':>19}"
    )
    ref_cost = results["production"][1]
    for name, (t, c) in results.items():
        ref = ref_cost[: len(c)]
        diff = np.max(np.abs(c - ref) / np.maximum(np.abs(ref), 1e-9))
        print(
            f"{name:<15}{1e3 * np.median(t):>11.3f}{1e3 * np.percentile(t, 95):>9.3f}"
            f"{np.median(t) / med_prod:>14.1f}{diff:>19.2e}"
        )
    ratio = np.median(results["cvxpy_rebuild"][0]) / med_prod
    ok_abs = med_prod <= 3e-3
    ok_ratio = ratio >= 10.0
    print(
        f"production median {1e3 * med_prod:.3f} ms (target <= 3 ms: {'met' if ok_abs else 'MISSED'}); "
        f"{ratio:.1f}x faster than cvxpy_rebuild (target >= 10x: {'met' if ok_ratio else 'MISSED'})"
    )


if __name__ == "__main__":
    main()
