"""The reference solver path: the paper's two problems written as they stand, in cvxpy.

The maximum-likelihood model (:func:`mle_reference`) and the optimistic improvement of each
candidate (:func:`optimistic_improvement_reference`) are exponential-cone programs, solved by
CLARABEL (else SCS). They share only the input checks, the Cholesky factorisation and the
likelihood with the fast path (:mod:`.algebra`), so the tests can hold the fast path to them;
the fast path also falls back on them where its Newton method fails. cvxpy is imported when a
reference solve runs: it takes about a second to import, and a tuning run needs it only on
such a failure.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from .algebra import DEFAULT_JITTER, check_candidates, check_problem, cholesky, log_likelihood


def _cvx_loglik(J: Any, q: np.ndarray) -> Any:
    """The paper's log-likelihood of the cvxpy variable ``J`` (a concave expression)."""
    import cvxpy as cp

    # the paper's form: sum q_i J_i + (1 - q_i) J_{i-1} - log(exp J_i + exp J_{i-1})
    pair = cp.vstack([J[1:], J[:-1]])
    return q @ J[1:] + (1.0 - q) @ J[:-1] - cp.sum(cp.log_sum_exp(pair, axis=0))


def _cvx_solve(problem: Any, what: str) -> None:
    """Solve ``problem`` with CLARABEL, else SCS; a RuntimeError when neither succeeds."""
    import cvxpy as cp

    for solver in ("CLARABEL", "SCS"):
        if solver not in cp.installed_solvers():
            continue
        try:
            kw = {"eps": 1e-9, "max_iters": 200_000} if solver == "SCS" else {}
            problem.solve(solver=solver, **kw)
        except cp.SolverError:
            continue
        if problem.status in ("optimal", "optimal_inaccurate"):
            if problem.status == "optimal_inaccurate":
                warnings.warn(f"{what}: {solver} inaccurate", RuntimeWarning, stacklevel=3)
            return
    raise RuntimeError(f"{what}: no exponential-cone solver succeeded (status {problem.status})")


def mle_reference(
    K: np.ndarray, q: np.ndarray, B: float, *, jitter: float = DEFAULT_JITTER
) -> tuple[np.ndarray, float]:
    """:func:`.fast.mle` written as in the paper and solved by cvxpy (CLARABEL, else SCS)."""
    import cvxpy as cp

    K, q = check_problem(K, q, B)
    n = K.shape[0]
    if n == 1:
        return np.zeros(1), 0.0
    Linv = solve_triangular(cholesky(K, jitter), np.eye(n), lower=True)
    J = cp.Variable(n)
    prob = cp.Problem(cp.Maximize(_cvx_loglik(J, q)), [cp.norm(Linv @ J, 2) <= B])
    _cvx_solve(prob, "mle_reference")
    return np.asarray(J.value), float(log_likelihood(J.value, q))


def optimistic_improvement_reference(
    K: np.ndarray,
    k_cand: np.ndarray,
    k_cc: np.ndarray,
    q: np.ndarray,
    B: float,
    beta: float,
    *,
    jitter: float = DEFAULT_JITTER,
    loglik_mle: float | None = None,
) -> np.ndarray:
    """:func:`.fast.optimistic_improvement` as in the paper, one cvxpy problem per candidate.

    The augmented kernel matrix of each candidate is factorised directly (no whitening
    algebra shared with the fast path). ``loglik_mle`` defaults to :func:`mle_reference`'s.
    """
    import cvxpy as cp

    K, q = check_problem(K, q, B)
    k_cand, k_cc = check_candidates(K, k_cand, k_cc, beta)
    n = K.shape[0]
    if loglik_mle is None:
        loglik_mle = mle_reference(K, q, B, jitter=jitter)[1]
    x = cp.Variable(n + 1)  # [J_0 .. J_{n-1}, J_c]
    Pinv = cp.Parameter((n + 1, n + 1))
    target = cp.Parameter()
    cons = [cp.norm(Pinv @ x, 2) <= B]
    if n > 1:
        cons.append(_cvx_loglik(x[:n], q) >= target)
    prob = cp.Problem(cp.Maximize(x[n] - x[n - 1]), cons)
    target.value = loglik_mle - beta
    out = np.empty(k_cand.shape[0])
    for i in range(k_cand.shape[0]):
        Kaug = np.block([[K, k_cand[i][:, None]], [k_cand[i][None, :], np.array([[k_cc[i]]])]])
        La = cholesky(Kaug, jitter)
        Pinv.value = solve_triangular(La, np.eye(n + 1), lower=True)
        _cvx_solve(prob, "optimistic_improvement_reference")
        out[i] = x.value[n] - x.value[n - 1]
    return out
