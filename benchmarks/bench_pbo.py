"""Time per proposal of contextual PBO at n = 61 visited points on a 20 x 20 grid of Theta.

    python benchmarks/bench_pbo.py            # fast path vs cvxpy reference vs CasADi/IPOPT
    python benchmarks/bench_pbo.py --defaults # the regret sweep behind PBOSettings' defaults

Three solvers of Algorithm 1's line 2, measured in one run on the same instance:
  * fast path: ``PreferenceTuner.propose`` (batched Newton with duality pruning), and
    ``optimistic_improvement`` on all 400 grid points (batched Newton, no pruning);
  * reference: ``optimistic_improvement_reference`` (cvxpy + CLARABEL, one problem per
    candidate) on a subset of candidates, extrapolated linearly to 400 (said in the output);
  * a per-candidate CasADi/IPOPT loop in the style of the principled-PBO code (one NLP in
    J = [J_visited; J_c], built once with the inverse augmented kernel matrix as a
    parameter, solved per candidate), on a subset, extrapolated likewise.
The instance: 61 days of contextual PBO on the synthetic utility of the tests. BLAS runs
single-threaded (set before numpy is imported) as small matrices are slower threaded.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from pbo_utilities import HI, LO, context_utility, rkhs_utility, run_days  # noqa: E402

from cpbo_lite.config import CONTEXT_BOUNDS_C  # noqa: E402
from cpbo_lite.pbo import (  # noqa: E402
    SQRT_BETA0,
    PBOSettings,
    PreferenceTuner,
    log_likelihood,
    mle,
    optimistic_improvement,
    optimistic_improvement_reference,
)


def ipopt_loop(K, k_cand, k_cc, q, B, beta, ll_mle, jitter) -> np.ndarray:
    """Per-candidate IPOPT solves of the paper's finite-dimensional problem."""
    import casadi as ca

    n = K.shape[0]
    x = ca.SX.sym("x", n + 1)
    Pinv = ca.SX.sym("Pinv", n + 1, n + 1)  # inverse Cholesky factor of K_aug
    target = ca.SX.sym("target")
    J = x[:n]
    d = J[1:] - J[:-1]
    sgn = 2.0 * q - 1.0
    ll = -ca.sum1(ca.log1p(ca.exp(-sgn * d)))
    w = Pinv @ x
    g = ca.vertcat(ll - target, ca.dot(w, w) - B**2)
    nlp = {"x": x, "p": ca.vertcat(ca.vec(Pinv), target), "f": -(x[n] - x[n - 1]), "g": g}
    solver = ca.nlpsol(
        "oi", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": 0, "ipopt.tol": 1e-9}
    )
    out = np.empty(len(k_cand))
    for i in range(len(k_cand)):
        Ka = np.block([[K, k_cand[i][:, None]], [k_cand[i][None, :], np.array([[k_cc[i]]])]])
        La = np.linalg.cholesky(Ka + jitter * np.eye(n + 1))
        Pi = np.linalg.solve(La, np.eye(n + 1))
        sol = solver(
            x0=np.zeros(n + 1), p=np.concatenate([Pi.ravel(order="F"), [ll_mle - beta]]),
            lbg=[0.0, -np.inf], ubg=[np.inf, 0.0],
        )
        xs = np.asarray(sol["x"]).ravel()
        out[i] = xs[n] - xs[n - 1]
    return out


def bench(n_ref: int, n_ipopt: int, repeats: int) -> None:
    settings = PBOSettings()
    zs = np.random.default_rng(0).uniform(*CONTEXT_BOUNDS_C, 62)
    tuner = PreferenceTuner(settings, contextual=True, seed=0)
    run_days(tuner, context_utility, zs[:61])  # 61 visited points, 60 comparisons
    z = float(zs[61])
    X, q = tuner._visited()
    C = tuner._scale(tuner.theta_grid(), z)
    K, kc, kcc = tuner._k(X, X), tuner._k(C, X), np.ones(len(C))
    B, beta, jit = settings.B, settings.beta(tuner.n_comparisons), settings.jitter
    print(f"instance: n = {K.shape[0]} visited points, m = {len(C)} grid points, B = {B}, "
          f"beta = {beta:.3f}")

    def timed(fn, reps):
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        return out, float(np.median(ts))

    import pickle

    state = pickle.dumps(tuner)

    def one_proposal():
        t = pickle.loads(state)  # a fresh tuner each time: no cached MLE
        return t.propose(z)

    theta, t_prop = timed(one_proposal, repeats)
    v_fast, t_full = timed(lambda: optimistic_improvement(K, kc, kcc, q, B, beta), repeats)
    ll = mle(K, q, B, jitter=jit)[1]
    sub = np.random.default_rng(1).choice(len(C), size=n_ref, replace=False)
    sub = np.union1d(sub, [int(np.argmax(v_fast))])
    v_ref, t_ref = timed(
        lambda: optimistic_improvement_reference(K, kc[sub], kcc[sub], q, B, beta,
                                                 jitter=jit, loglik_mle=ll), 1)
    t_ref_all = t_ref / len(sub) * len(C)
    sub2 = sub[: min(n_ipopt, len(sub))]
    v_ip, t_ip = timed(lambda: ipopt_loop(K, kc[sub2], kcc[sub2], q, B, beta, ll, jit), 1)
    t_ip_all = t_ip / len(sub2) * len(C)

    grid = tuner.theta_grid()
    chosen = int(np.flatnonzero(np.all(grid == theta, axis=1))[0])
    print(f"agreement: max |fast - reference| = {np.max(np.abs(v_fast[sub] - v_ref)):.2e} on "
          f"{len(sub)} candidates; max |fast - IPOPT| = "
          f"{np.max(np.abs(v_fast[sub2] - v_ip)):.2e} on {len(sub2)}")
    print(f"proposal = grid argmax: {v_fast[chosen] >= v_fast.max() - 1e-6} "
          f"(MLE log-likelihood {ll:.4f}, check {log_likelihood(mle(K, q, B)[0], q):.4f})")
    rows = [
        ("fast path: PreferenceTuner.propose (MLE + pruned grid)", t_prop, ""),
        ("fast path: optimistic_improvement, all 400 (+ MLE)", t_full, ""),
        ("reference: cvxpy/CLARABEL per candidate", t_ref_all,
         f"(measured on {len(sub)}, x{len(C) / len(sub):.1f})"),
        ("CasADi/IPOPT per candidate", t_ip_all,
         f"(measured on {len(sub2)}, x{len(C) / len(sub2):.1f})"),
    ]
    print(f"\n{'solver':58s} {'ms/proposal':>12s} {'x propose':>10s}")
    for name, t, note in rows:
        print(f"{name:58s} {1e3 * t:12.1f} {t / t_prop:10.1f} {note}")
    print(f"\ntarget <= 100 ms per proposal for the fast path: "
          f"{'met' if t_prop <= 0.1 else 'NOT met'} ({1e3 * t_prop:.1f} ms)")


#: The sqrt(t) sweep's grid: B [logit units], beta0 [nats], lengthscale (scaled units).
SQRT_GRID: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]] = (
    (1.0, 3.0, 10.0), (0.5, 1.0, 2.0), (0.2, 0.3, 0.5))
#: The constant widths beta [nats] swept at the defaults' B and lengthscale: 0.5-8 as first
#: run, and 0.125, 0.25 added after 0.5 came out at the grid's end.
CONSTANT_BETAS: tuple[float, ...] = (0.125, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
#: B and lengthscale checked around the defaults at the chosen constant beta.
CHECK_B: tuple[float, ...] = (1.0, 10.0)
CHECK_LS: tuple[float, ...] = (0.2, 0.5)


def regrets(s: PBOSettings, seeds: int) -> dict[str, np.ndarray]:
    """Per seed: simple regret of static PBO at day 40 on the RKHS utility ``rkhs_utility(seed)``
    (fraction of the utility's range over a 60 x 60 grid), and the cumulative regret over 60
    days of contextual and static PBO on ``context_utility`` (sum of max - utility, unitless),
    with noiseless preferences."""
    g = np.linspace(0.0, 1.0, 60)
    fine = LO + np.array(np.meshgrid(g, g)).reshape(2, -1).T * (HI - LO)
    simple, cum = [], {True: [], False: []}
    for seed in range(seeds):
        f = rkhs_utility(seed)
        fg = f(fine)
        u = run_days(PreferenceTuner(s, contextual=False, seed=seed),
                     lambda th, z, f=f: f(th), np.zeros(40))
        simple.append((fg.max() - max(u)) / (fg.max() - fg.min()))
        zs = np.random.default_rng(500 + seed).uniform(*CONTEXT_BOUNDS_C, 60)
        zsc = (zs - CONTEXT_BOUNDS_C[0]) / (CONTEXT_BOUNDS_C[1] - CONTEXT_BOUNDS_C[0])
        for ctx in (True, False):
            u = np.array(run_days(PreferenceTuner(s, contextual=ctx, seed=seed),
                                  context_utility, zs))
            cum[ctx].append(np.sum(0.5 * zsc - u))
    return {"simple": np.array(simple), "cum_ctx": np.array(cum[True]),
            "cum_static": np.array(cum[False])}


_HEADER = (f"{'growth':>8s} {'B':>5s} {'beta':>6s} {'ls':>5s} {'simple@40':>10s} "
           f"{'hits<5%':>8s} {'cum ctx':>8s} {'(se)':>6s} {'cum static':>10s}")


def _print_row(s: PBOSettings, r: dict[str, np.ndarray]) -> None:
    se = np.std(r["cum_ctx"], ddof=1) / np.sqrt(len(r["cum_ctx"])) if len(r["cum_ctx"]) > 1 else 0
    print(f"{s.beta_growth:>8s} {s.B:5.1f} {s.beta0:6.2f} {s.lengthscales[0]:5.2f} "
          f"{np.mean(r['simple']):10.4f} {np.sum(r['simple'] < 0.05):8d} "
          f"{np.mean(r['cum_ctx']):8.2f} {se:6.2f} {np.mean(r['cum_static']):10.2f}", flush=True)


def select_constant_beta(results: dict[float, dict[str, np.ndarray]]) -> float:
    """The selection rule of the constant beta, fixed before the sweep was run.

    The lowest mean cumulative regret of contextual PBO over 60 days wins; a width whose
    mean is within one standard error of the best (the standard error over seeds of its
    paired difference from the best, as every width runs the same seeds) is tied with it,
    and among the tied the lowest mean simple regret of static PBO at day 40 wins (then the
    smaller beta).
    """
    if not results:
        raise ValueError("results must hold at least one beta")
    best = min(results, key=lambda b: (np.mean(results[b]["cum_ctx"]), b))
    tied = []
    for b, r in results.items():
        d = r["cum_ctx"] - results[best]["cum_ctx"]
        se = np.std(d, ddof=1) / np.sqrt(len(d)) if len(d) > 1 else 0.0
        if np.mean(d) <= se:
            tied.append(b)
    return min(tied, key=lambda b: (np.mean(results[b]["simple"]), b))


def defaults_sweep(seeds: int, part: str = "all") -> float | None:
    """Mean simple regret (static, RKHS utilities, 40 days) and cumulative regret (contextual
    and static, moving optimum, 60 days) per setting (:func:`regrets`).

    ``part`` "sqrt" or "all": beta(t) = beta0 sqrt(t + 1) over :data:`SQRT_GRID` of
    (B, beta0, lengthscale). ``part`` "constant" or "all": the sqrt(t) defaults' row again,
    then one constant beta over :data:`CONSTANT_BETAS` at the defaults' B and lengthscale,
    the width chosen by :func:`select_constant_beta`, and B (:data:`CHECK_B`) and the
    lengthscale (:data:`CHECK_LS`) varied at that width. Returns the chosen constant beta
    (None for ``part`` "sqrt").
    """
    if part not in ("all", "sqrt", "constant"):
        raise ValueError(f"part must be 'all', 'sqrt' or 'constant', got {part!r}")
    base = PBOSettings()
    ls0 = base.lengthscales[0]
    print(_HEADER)
    if part in ("all", "sqrt"):
        for B in SQRT_GRID[0]:
            for beta0 in SQRT_GRID[1]:
                for ls in SQRT_GRID[2]:
                    s = dataclasses.replace(base, B=B, beta0=beta0, beta_growth="sqrt",
                                            lengthscales=(ls, ls, ls))
                    _print_row(s, regrets(s, seeds))
    if part == "sqrt":
        return None
    sq = dataclasses.replace(base, beta0=SQRT_BETA0, beta_growth="sqrt")
    _print_row(sq, regrets(sq, seeds))
    results = {}
    for b in CONSTANT_BETAS:
        s = dataclasses.replace(base, beta0=b, beta_growth="constant")
        results[b] = regrets(s, seeds)
        _print_row(s, results[b])
    chosen = select_constant_beta(results)
    print(f"chosen constant beta = {chosen:g} nats (B = {base.B:g}, lengthscale {ls0:g})")
    for B in CHECK_B:
        s = dataclasses.replace(base, B=B, beta0=chosen, beta_growth="constant")
        _print_row(s, regrets(s, seeds))
    for ls in CHECK_LS:
        s = dataclasses.replace(base, beta0=chosen, beta_growth="constant",
                                lengthscales=(ls, ls, ls))
        _print_row(s, regrets(s, seeds))
    return chosen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--defaults", action="store_true", help="run the defaults sweep instead")
    ap.add_argument("--part", choices=("all", "sqrt", "constant"), default="all",
                    help="which part of the defaults sweep (sqrt(t) grid, constant beta)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds per setting in the sweep")
    ap.add_argument("--n-ref", type=int, default=20, help="candidates for the cvxpy reference")
    ap.add_argument("--n-ipopt", type=int, default=40, help="candidates for IPOPT")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the fast timings")
    args = ap.parse_args()
    if args.defaults:
        defaults_sweep(args.seeds, args.part)
    else:
        bench(args.n_ref, args.n_ipopt, args.repeats)


if __name__ == "__main__":
    main()
