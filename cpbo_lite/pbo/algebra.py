"""The algebra both solver paths share (paper, Sec. 3): checks, kernel factors, likelihood.

The chain of days and its Bradley-Terry likelihood are :mod:`cpbo_lite.pbo`'s. The fast path
(:mod:`.fast`) works in whitened coordinates ``J = L alpha`` with ``L`` the Cholesky factor
of ``K + jitter I`` (:class:`Whitened`); a candidate ``c`` adds one row ``[l_c', s_c]`` to
the factor (:func:`candidate_rows`). The reference path (:mod:`.reference`) uses only the
checks, the factorisation and the likelihood.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import expit

#: Jitter added to the kernel diagonal before every Cholesky factorisation (dimensionless, on
#: kernel values <= 1). Keeps repeated points (same theta, same z) factorisable; both solver
#: paths add the same jitter, so they solve the same problem.
DEFAULT_JITTER: float = 1e-6


def check_problem(K: np.ndarray, q: np.ndarray, B: float) -> tuple[np.ndarray, np.ndarray]:
    """``K`` (n, n) and ``q`` (n-1,) as float arrays, or a ValueError naming what is wrong."""
    K = np.asarray(K, dtype=float)
    q = np.asarray(q, dtype=float).reshape(-1)
    if K.ndim != 2 or K.shape[0] != K.shape[1] or K.shape[0] < 1:
        raise ValueError(f"K must be a square n x n kernel matrix with n >= 1, got {K.shape}")
    if not np.all(np.isfinite(K)) or not np.allclose(K, K.T, atol=1e-12):
        raise ValueError("K must be finite and symmetric")
    if q.shape[0] != K.shape[0] - 1:
        raise ValueError(f"q must have n - 1 = {K.shape[0] - 1} entries, got {q.shape[0]}")
    if not np.all((q == 0) | (q == 1)):
        raise ValueError("q must contain only 0 and 1 (1: day i preferred over day i-1)")
    if not (np.isfinite(B) and B > 0):
        raise ValueError(f"B (RKHS norm bound) must be finite and > 0, got {B}")
    return K, q


def cholesky(K: np.ndarray, jitter: float) -> np.ndarray:
    """Lower Cholesky factor of ``K + jitter I``; a clear error when it is not positive definite."""
    if not (np.isfinite(jitter) and jitter >= 0):
        raise ValueError(f"jitter must be finite and >= 0, got {jitter}")
    try:
        return np.linalg.cholesky(K + jitter * np.eye(K.shape[0]))
    except np.linalg.LinAlgError as err:
        raise np.linalg.LinAlgError(
            f"K + {jitter:g} I is not positive definite; increase jitter (allowed: >= 0)"
        ) from err


def difference_matrix(n: int) -> np.ndarray:
    """(n-1) x n matrix with rows e_{i} - e_{i-1}: day-to-day differences of J."""
    D = np.zeros((max(n - 1, 0), n))
    idx = np.arange(n - 1)
    D[idx, idx + 1] = 1.0
    D[idx, idx] = -1.0
    return D


def log_likelihood(J: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Bradley-Terry log-likelihood of the chain of comparisons.

    Parameters
    ----------
    J
        Utility values at the visited points, shape (n,) or (batch, n).
    q
        Preferences, shape (n-1,): 1 when day i was preferred over day i-1.

    Returns
    -------
    float or ndarray (batch,)
    """
    J = np.asarray(J, dtype=float)
    sgn = 2.0 * np.asarray(q, dtype=float) - 1.0
    u = sgn * (J[..., 1:] - J[..., :-1])
    return -np.sum(np.logaddexp(0.0, -u), axis=-1)


class Whitened:
    """The problems in whitened coordinates ``J = L alpha``; ``d = M alpha`` are the differences."""

    def __init__(self, K: np.ndarray, q: np.ndarray, jitter: float) -> None:
        self.n = K.shape[0]
        self.L = cholesky(K, jitter)
        self.M = difference_matrix(self.n) @ self.L
        self.sgn = 2.0 * q - 1.0

    def loglik(self, alpha: np.ndarray) -> np.ndarray:
        u = self.sgn * (alpha @ self.M.T)
        return -np.sum(np.logaddexp(0.0, -u), axis=-1)

    def derivatives(self, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Log-likelihood, its gradient in alpha and the curvature weights w = sigma(u) sigma(-u)."""
        u = self.sgn * (alpha @ self.M.T)
        ll = -np.sum(np.logaddexp(0.0, -u), axis=-1)
        grad = (self.sgn * expit(-u)) @ self.M
        w = expit(u) * expit(-u)
        return ll, grad, w

    def curvature(self, w: np.ndarray) -> np.ndarray:
        """``M' diag(w) M`` for a batch of weights (batch, n-1) -> (batch, n, n)."""
        # M' W M = L' (D' W D) L with D' W D tridiagonal: two shifted row updates and one GEMM.
        b, n, L = w.shape[0], self.n, self.L
        diag = np.zeros((b, n))
        diag[:, 1:] += w
        diag[:, :-1] += w
        tl = diag[:, :, None] * L[None]
        tl[:, 1:] -= w[:, :, None] * L[None, :-1]
        tl[:, :-1] -= w[:, :, None] * L[None, 1:]
        out = L.T @ tl.transpose(1, 0, 2).reshape(n, b * n)
        return out.reshape(n, b, n).transpose(1, 0, 2)


def candidate_rows(
    wp: Whitened, k_cand: np.ndarray, k_cc: np.ndarray, jitter: float
) -> tuple[np.ndarray, np.ndarray]:
    """Whitened candidate rows: ``a_c = l_c - L[n-1]`` and ``s_c`` (last row of the augmented factor)."""
    lc = solve_triangular(wp.L, k_cand.T, lower=True).T
    s2 = k_cc + jitter - np.einsum("ij,ij->i", lc, lc)
    if np.any(s2 <= 0):
        raise np.linalg.LinAlgError(
            "augmented kernel matrix not positive definite for some candidate; increase jitter"
        )
    return lc - wp.L[-1], np.sqrt(s2)


def check_candidates(
    K: np.ndarray, k_cand: np.ndarray, k_cc: np.ndarray, beta: float
) -> tuple[np.ndarray, np.ndarray]:
    """``k_cand`` (m, n) and ``k_cc`` (m,) as float arrays, or a ValueError; checks ``beta``."""
    k_cand = np.atleast_2d(np.asarray(k_cand, dtype=float))
    k_cc = np.asarray(k_cc, dtype=float).reshape(-1)
    n = K.shape[0]
    if k_cand.shape[1] != n or k_cc.shape[0] != k_cand.shape[0]:
        raise ValueError(
            f"k_cand must be (m, n={n}) and k_cc (m,), got {k_cand.shape} and {k_cc.shape}"
        )
    if not (np.all(np.isfinite(k_cand)) and np.all(np.isfinite(k_cc))):
        raise ValueError("k_cand and k_cc must be finite")
    if not (np.isfinite(beta) and beta > 0):
        raise ValueError(f"beta (confidence-set width, nats) must be finite and > 0, got {beta}")
    return k_cand, k_cc
