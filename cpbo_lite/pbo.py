"""Contextual and static preferential Bayesian optimisation (paper, Sec. 3, Algorithm 1).

Days form a chain: point ``x_i`` on day ``i`` and ``q_i = 1`` when day ``i`` was preferred
over day ``i - 1`` (``i = 1 .. n-1``), with the Bradley-Terry (logistic) likelihood

    l(J) = sum_i q_i J_i + (1 - q_i) J_{i-1} - log(exp J_i + exp J_{i-1}).

The utility lies in an RKHS ball ``||J||_H <= B``. By the representer theorem the two problems
of the paper become finite-dimensional (``K`` is the kernel matrix of the visited points):

* the maximum-likelihood model, ``mle``: max l(J) s.t. ``J' K^-1 J <= B^2``;
* the optimistic improvement of a candidate ``c``, ``optimistic_improvement``:
  max ``J_c - J_{n-1}`` s.t. ``l(J) >= l_MLE - beta`` and ``[J; J_c]' K_aug^-1 [J; J_c] <= B^2``.

Two solver paths are provided. The reference path (``*_reference``) writes the problems as in
the paper in cvxpy and solves them with an exponential-cone solver (CLARABEL). The fast path
whitens the problem with a Cholesky factor (with jitter): ``J = L alpha`` turns the norm bound
into ``||alpha|| <= B``; a candidate's augmented factor adds one row ``[l_c', s_c]``, so
``J_c = l_c' alpha + s_c gamma`` with ``||alpha||^2 + gamma^2 <= B^2``. The maximum over
``gamma`` is analytic, which leaves, per candidate,

    max_alpha  a_c' alpha + s_c sqrt(B^2 - ||alpha||^2)   s.t.  l(M alpha) >= l_MLE - beta,

with ``a_c = l_c - L[n-1]`` and ``M = D L`` (``D`` the day-to-day difference matrix). This is
a smooth concave problem with one constraint; it is solved for all candidates at once by a
batched primal-dual Newton method on its KKT system (numpy), warm-started from the same
problem with the log-likelihood replaced by its quadratic model at the MLE (whose Hessian all
candidates share, so that warm start is O(n) per candidate in its eigenbasis). Candidates that
do not converge fall back to the reference solver with a warning. The tuner only needs the
argmax: it also drops candidates whose Lagrangian-duality upper bound is below the best
value already certified, so only a few candidates are iterated to convergence.

Small dense matrices are much slower with multithreaded BLAS on a busy machine; run with
``OPENBLAS_NUM_THREADS=1`` (the benchmark sets it).

The tuner :class:`PreferenceTuner` runs Algorithm 1 on top: grid search of the optimistic
improvement over Theta at the day's context (contextual PBO, ``x = (theta1, theta2, z)``) or
on ``x = theta`` only (static PBO, the principled PBO of Xu et al., 2024).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import expit

from .config import CONTEXT_BOUNDS_C, THETA_BOUNDS
from .kernels import KERNELS, kernel_matrix

#: Jitter added to the kernel diagonal before every Cholesky factorisation (dimensionless, on
#: kernel values <= 1). Keeps repeated points (same theta, same z) factorisable; both solver
#: paths add the same jitter, so they solve the same problem.
DEFAULT_JITTER: float = 1e-6


# --- input checks and shared algebra ------------------------------------------------------


def _check_problem(K: np.ndarray, q: np.ndarray, B: float) -> tuple[np.ndarray, np.ndarray]:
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


def _cholesky(K: np.ndarray, jitter: float) -> np.ndarray:
    """Lower Cholesky factor of ``K + jitter I``; a clear error when it is not positive definite."""
    if not (np.isfinite(jitter) and jitter >= 0):
        raise ValueError(f"jitter must be finite and >= 0, got {jitter}")
    try:
        return np.linalg.cholesky(K + jitter * np.eye(K.shape[0]))
    except np.linalg.LinAlgError as err:
        raise np.linalg.LinAlgError(
            f"K + {jitter:g} I is not positive definite; increase jitter (allowed: >= 0)"
        ) from err


def _difference_matrix(n: int) -> np.ndarray:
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


class _Whitened:
    """The problems in whitened coordinates ``J = L alpha``; ``d = M alpha`` are the differences."""

    def __init__(self, K: np.ndarray, q: np.ndarray, jitter: float) -> None:
        self.n = K.shape[0]
        self.L = _cholesky(K, jitter)
        self.M = _difference_matrix(self.n) @ self.L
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


# --- maximum likelihood -------------------------------------------------------------------


def _ball_model_step(P: np.ndarray, b: np.ndarray, B: float) -> np.ndarray:
    """argmax_y b'y - y'Py/2 s.t. ||y|| <= B for P >= 0 (eigen-decomposition, secular equation)."""
    p, V = np.linalg.eigh(P)
    p = np.maximum(p, 0.0)
    bt = V.T @ b
    floor = 1e-14 * max(p.max(), 1.0)
    flat = p <= floor
    if np.sum((bt[~flat] / p[~flat]) ** 2) <= B**2 and np.all(
        np.abs(bt[flat]) <= 1e-12 * (1.0 + np.abs(bt).max())
    ):
        lam = 0.0  # the unconstrained model maximiser lies in the ball
    else:
        # Newton on 1/||y(lam)|| = 1/B (concave, increasing in lam: converges monotonically)
        # start left of the root: ||y(lam)|| >= |bt_k| / (p_k + 2 lam) for every k
        lam = max(float(np.max(np.abs(bt) / B - p)) / 2.0, 1e-12 * max(1.0, p.max()))
        for _ in range(100):
            den = p + 2.0 * lam
            y2 = np.sum((bt / den) ** 2)
            dy2 = -4.0 * np.sum(bt**2 / den**3)
            ny = np.sqrt(y2)
            f = 1.0 / ny - 1.0 / B
            if f >= -1e-15 / B:
                break
            df = -0.5 * dy2 / y2**1.5
            lam = lam - f / df
    den = p + 2.0 * lam
    yt = np.where(den > floor, bt / np.where(den > floor, den, 1.0), 0.0)
    y = V @ yt
    ny = np.linalg.norm(y)
    return y * min(1.0, B / ny) if ny > 0 else y


def _mle_alpha(wp: _Whitened, B: float, tol: float = 1e-13) -> tuple[np.ndarray, float]:
    """max l(M alpha) s.t. ||alpha|| <= B: Newton steps whose quadratic model is maximised
    exactly over the ball, with an Armijo line search on the log-likelihood."""
    n = wp.n
    if n == 1:
        return np.zeros(1), 0.0
    alpha = np.zeros(n)
    ll, g, w = wp.derivatives(alpha[None])
    ll, g = ll[0], g[0]
    for _ in range(500):
        P = wp.curvature(w)[0]
        y = _ball_model_step(P, g + P @ alpha, B)
        step = y - alpha
        pred = g @ step - 0.5 * step @ P @ step  # predicted increase, >= 0
        if pred <= tol * max(1.0, abs(ll)):
            break
        t = 1.0
        for _ in range(60):
            a_new = alpha + t * step
            ll_new = wp.loglik(a_new[None])[0]
            if ll_new >= ll + 0.1 * t * pred:
                break
            t *= 0.5
        alpha = a_new
        ll, g, w = wp.derivatives(alpha[None])
        ll, g = ll[0], g[0]
    else:
        raise RuntimeError("MLE Newton iteration did not converge")
    if not np.isfinite(ll):
        raise RuntimeError("MLE produced a non-finite log-likelihood")
    return alpha, float(ll)


def mle(
    K: np.ndarray, q: np.ndarray, B: float, *, jitter: float = DEFAULT_JITTER
) -> tuple[np.ndarray, float]:
    """Maximum-likelihood utility values at the visited points (fast path).

    Parameters
    ----------
    K
        Kernel matrix of the n visited points, (n, n).
    q
        n-1 preferences (1: day i preferred over day i-1).
    B
        RKHS norm bound (utility in logit units).
    jitter
        Added to the diagonal of K.

    Returns
    -------
    J : ndarray (n,)
        The maximiser of the log-likelihood subject to ``J' (K + jitter I)^-1 J <= B^2``.
    loglik : float
        Its log-likelihood (nats). When the norm bound is inactive J is not unique (the
        likelihood only sees differences); the log-likelihood is.
    """
    K, q = _check_problem(K, q, B)
    wp = _Whitened(K, q, jitter)
    alpha, ll = _mle_alpha(wp, B)
    return wp.L @ alpha, ll


# --- optimistic improvement, fast path ----------------------------------------------------


def _interior_mle(wp: _Whitened, alpha_mle: np.ndarray, B: float, target: float) -> np.ndarray:
    """The MLE pulled just inside the ball (strictly feasible for both constraints)."""
    nm = np.linalg.norm(alpha_mle)
    for shrink in (1e-3, 1e-6, 1e-9):
        am = alpha_mle * (min(1.0, B * np.sqrt(1.0 - shrink) / nm) if nm > 0 else 1.0)
        if wp.loglik(am[None])[0] > target:
            return am
    raise RuntimeError("no strictly feasible point for the optimistic improvement")


def _feasible_value(
    wp: _Whitened, A: np.ndarray, s: np.ndarray, B: float, target: float,
    am: np.ndarray, alpha: np.ndarray,
) -> np.ndarray:
    """Objective at a feasible point on the segment from ``am`` towards ``alpha`` (lower bound)."""
    def feasible(x: np.ndarray) -> np.ndarray:
        return (wp.loglik(x) >= target) & (np.einsum("ij,ij->i", x, x) <= B**2)

    # both constraint sets are convex and contain am, so feasibility is an interval [0, t*]
    t_lo, t_hi = np.zeros(len(A)), np.ones(len(A))
    t_lo[feasible(alpha)] = 1.0
    for _ in range(30):
        if np.all(t_hi - t_lo < 1e-9):
            break
        t = 0.5 * (t_lo + t_hi)
        ok = feasible(am + t[:, None] * (alpha - am))
        t_lo, t_hi = np.where(ok, t, t_lo), np.where(ok, t_hi, t)
    x = am + t_lo[:, None] * (alpha - am)
    w = np.sqrt(np.maximum(B**2 - np.einsum("ij,ij->i", x, x), 0.0))
    return np.einsum("ij,ij->i", A, x) + s * w


def _model_dual(
    wp: _Whitened, A: np.ndarray, s: np.ndarray, B: float, target: float, alpha_mle: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Warm start: the candidate problems with the log-likelihood replaced by its quadratic
    model at the MLE. The model's Hessian is shared by all candidates, so in its eigenbasis
    each candidate's dual is a smooth convex function of two multipliers (mu, lam) that
    costs O(n) to evaluate; it is minimised by damped Newton, batched over candidates."""
    ll0, g0, w0 = wp.derivatives(alpha_mle[None])
    H = wp.curvature(w0)[0]
    lam_h, V = np.linalg.eigh(H)
    lam_h = np.maximum(lam_h, 0.0)
    b = V.T @ (g0[0] + H @ alpha_mle)
    c0 = ll0[0] - g0[0] @ alpha_mle - 0.5 * alpha_mle @ H @ alpha_mle - target
    At = A @ V
    m = len(A)

    def parts(mu, lam):
        den = mu[:, None] * lam_h + 2.0 * lam[:, None]
        num = At + mu[:, None] * b
        x = num / den
        phi = 0.5 * np.sum(num * x, axis=1) + mu * c0 + lam * B**2 + s**2 / (4.0 * lam)
        return den, x, phi

    mu = np.ones(m)
    lam = np.sqrt(np.sum(At**2, axis=1) + s**2) / (2.0 * B)
    den, x, phi = parts(mu, lam)
    for _ in range(50):
        v = b - lam_h * x
        g_mu = c0 + x @ b - 0.5 * np.sum(lam_h * x**2, axis=1)
        g_lam = B**2 - np.sum(x**2, axis=1) - s**2 / (4.0 * lam**2)
        h11 = np.sum(v**2 / den, axis=1)
        h12 = -2.0 * np.sum(x * v / den, axis=1)
        h22 = 4.0 * np.sum(x**2 / den, axis=1) + s**2 / (2.0 * lam**3)
        det = h11 * h22 - h12**2
        d_mu = -(h22 * g_mu - h12 * g_lam) / det
        d_lam = -(h11 * g_lam - h12 * g_mu) / det
        dec = -(g_mu * d_mu + g_lam * d_lam)
        busy = ~(dec <= 1e-10 * (1.0 + np.abs(phi)))  # a warm start: no need for more
        if not np.any(busy):
            break
        tau = np.where(busy, 1.0, 0.0)
        for z, dz in ((mu, d_mu), (lam, d_lam)):
            neg = dz < 0
            tau[neg] = np.minimum(tau[neg], 0.9 * z[neg] / -dz[neg])
        for _ in range(30):
            _, _, phi_new = parts(mu + tau * d_mu, lam + tau * d_lam)
            ok = (phi_new <= phi - 0.25 * tau * dec) | (tau < 1e-10)
            if np.all(ok):
                break
            tau = np.where(ok, tau, 0.5 * tau)
        mu, lam = mu + tau * d_mu, lam + tau * d_lam
        den, x, phi = parts(mu, lam)
    return x @ V.T, np.maximum(mu, 1e-8), lam


def _oi_solve(
    wp: _Whitened,
    A: np.ndarray,
    s: np.ndarray,
    B: float,
    target: float,
    alpha_mle: np.ndarray,
    *,
    prune: bool = False,
    max_iter: int = 50,
    tol: float = 1e-10,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve the whitened candidate problems, batched.

    Returns ``(values, status)``; status 0: solved (value exact to ~1e-9), 1: pruned (only
    with ``prune``; the value is an upper bound below the best solved value), 2: failed.
    """
    m, n = A.shape
    norm_as = np.sqrt(np.einsum("ij,ij->i", A, A) + s**2)
    values = B * norm_as  # the norm bound alone (mu = 0) when that is likelihood-feasible
    status = np.zeros(m, dtype=int)
    if n == 1:
        return values, status
    act = np.flatnonzero(wp.loglik(B * A / norm_as[:, None]) < target)
    if act.size == 0:
        return values, status
    Aa, sa = A[act], s[act]
    alpha, mu, lam = _model_dual(wp, Aa, sa, B, target, alpha_mle)

    # KKT of  max a'alpha + s gamma  s.t.  l(M alpha) >= target, ||alpha||^2 + gamma^2 <= B^2
    # with multipliers mu (likelihood) and lam (ball); gamma = s / (2 lam) is eliminated:
    #   r = a + mu grad l - 2 lam alpha = 0,  e = l - target = 0,
    #   h = ||alpha||^2 + s^2 / (4 lam^2) - B^2 = 0.
    def residual(alpha, mu, lam, ak, sk):
        ll, g, cw = wp.derivatives(alpha)
        r = ak + mu[:, None] * g - 2.0 * lam[:, None] * alpha
        a2 = np.einsum("ij,ij->i", alpha, alpha)
        h = a2 + sk**2 / (4.0 * lam**2) - B**2
        # weak duality and 2 lam-strong concavity of the Lagrangian in alpha: an upper bound
        ub = (np.einsum("ij,ij->i", ak, alpha) + mu * (ll - target) - lam * (a2 - B**2)
              + (sk**2 + np.einsum("ij,ij->i", r, r)) / (4.0 * lam))
        return r, ll - target, h, g, cw, ub

    r, e, h, g, cw, ub = residual(alpha, mu, lam, Aa, sa)
    best = -np.inf
    if prune:
        stage0 = np.setdiff1d(np.arange(m), act)
        if stage0.size:
            best = values[stage0].max()
        top = np.argsort(-ub)[: min(8, act.size)]
        am = _interior_mle(wp, alpha_mle, B, target)
        best = max(best, _feasible_value(wp, Aa[top], sa[top], B, target, am, alpha[top]).max())

    idx = np.arange(act.size)  # positions (within act) still iterating
    alpha_out, lam_out = alpha.copy(), lam.copy()
    st = np.full(act.size, 2)
    eye = np.eye(n)
    for _ in range(max_iter + 1):
        scale = 1.0 + np.max(np.abs(Aa[idx]), axis=1)
        fin = (np.max(np.abs(r), axis=1) <= tol * scale) & (np.abs(e) <= tol)
        fin &= np.abs(h) <= tol * B**2
        drop = fin.copy()
        if np.any(fin):
            alpha_out[idx[fin]], lam_out[idx[fin]] = alpha[fin], lam[fin]
            st[idx[fin]] = 0
            vf = np.einsum("ij,ij->i", Aa[idx[fin]], alpha[fin]) + sa[idx[fin]] ** 2 / (
                2.0 * lam[fin]
            )
            best = max(best, vf.max()) if prune else best
        if prune:
            pr = ~fin & (ub < best - 1e-9 * (1.0 + abs(best)))
            st[idx[pr]] = 1
            values[act[idx[pr]]] = ub[pr]
            drop |= pr
        # a diverged iterate is a failure (status 2: the caller falls back to the reference)
        drop |= ~(np.all(np.isfinite(r), axis=1) & np.isfinite(e) & np.isfinite(h)
                  & (lam > 1e-200) & (lam < 1e200) & (mu < 1e200))
        if np.any(drop):
            keep = ~drop
            idx, alpha, mu, lam = idx[keep], alpha[keep], mu[keep], lam[keep]
            r, e, h, g, cw = r[keep], e[keep], h[keep], g[keep], cw[keep]
        if idx.size == 0:
            break
        sk, ak = sa[idx], Aa[idx]
        P = mu[:, None, None] * wp.curvature(cw) + (2.0 * lam)[:, None, None] * eye
        rhs = np.stack([r, g, alpha], axis=2)
        try:
            X = np.linalg.solve(P, rhs)
        except np.linalg.LinAlgError:  # rare: solve one by one, drop the singular ones
            X = np.full_like(rhs, np.nan)
            for j in range(len(P)):
                try:
                    X[j] = np.linalg.solve(P[j], rhs[j])
                except np.linalg.LinAlgError:
                    pass
        Xr, Xg, Xa = X[:, :, 0], X[:, :, 1], X[:, :, 2]
        gXg, gXa, gXr = (np.einsum("ij,ij->i", g, Y) for Y in (Xg, Xa, Xr))
        aXa, aXr = np.einsum("ij,ij->i", alpha, Xa), np.einsum("ij,ij->i", alpha, Xr)
        # the 2 x 2 system for (dmu, dlam) after eliminating dalpha (a'Xg = g'Xa, P symmetric)
        m11, m12, b1 = gXg, -2.0 * gXa, -e - gXr
        m21, m22, b2 = 2.0 * gXa, -(4.0 * aXa + sk**2 / (2.0 * lam**3)), -h - 2.0 * aXr
        det = m11 * m22 - m12 * m21
        dmu = (b1 * m22 - m12 * b2) / det
        dlam = (m11 * b2 - m21 * b1) / det
        da = Xr + Xg * dmu[:, None] - 2.0 * Xa * dlam[:, None]
        # full Newton steps in alpha; each multiplier's step is shortened only to keep it
        # positive (separate primal and dual step lengths, as in interior-point methods)
        alpha = alpha + da
        mu = np.where(dmu < 0, np.maximum(mu + dmu, 0.1 * mu), mu + dmu)
        lam = np.where(dlam < 0, np.maximum(lam + dlam, 0.1 * lam), lam + dlam)
        r, e, h, g, cw, ub = residual(alpha, mu, lam, ak, sk)
    status[act] = st
    good = act[st == 0]
    values[good] = np.einsum("ij,ij->i", A[good], alpha_out[st == 0]) + s[good] ** 2 / (
        2.0 * lam_out[st == 0]
    )
    values[act[st == 2]] = np.nan
    return values, status


def _candidate_rows(
    wp: _Whitened, k_cand: np.ndarray, k_cc: np.ndarray, jitter: float
) -> tuple[np.ndarray, np.ndarray]:
    """Whitened candidate rows: ``a_c = l_c - L[n-1]`` and ``s_c`` (last row of the augmented factor)."""
    lc = solve_triangular(wp.L, k_cand.T, lower=True).T
    s2 = k_cc + jitter - np.einsum("ij,ij->i", lc, lc)
    if np.any(s2 <= 0):
        raise np.linalg.LinAlgError(
            "augmented kernel matrix not positive definite for some candidate; increase jitter"
        )
    return lc - wp.L[-1], np.sqrt(s2)


def _check_candidates(K, k_cand, k_cc, beta):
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


def optimistic_improvement(
    K: np.ndarray,
    k_cand: np.ndarray,
    k_cc: np.ndarray,
    q: np.ndarray,
    B: float,
    beta: float,
    *,
    jitter: float = DEFAULT_JITTER,
) -> np.ndarray:
    """Largest improvement ``J_c - J_{n-1}`` over the confidence set, per candidate (fast path).

    Parameters
    ----------
    K
        Kernel matrix of the n visited points, (n, n).
    k_cand
        Kernel between the m candidates and the visited points, (m, n).
    k_cc
        The candidates' own kernel values k(c, c), (m,).
    q
        n-1 preferences (1: day i preferred over day i-1).
    B
        RKHS norm bound.
    beta
        Width of the likelihood-ratio confidence set (nats), > 0.
    jitter
        Added to the diagonal of K and of each augmented kernel matrix.

    Returns
    -------
    ndarray (m,)
        The optimal values. Candidates the Newton method fails on are solved by the reference
        path, with a ``RuntimeWarning``.
    """
    K, q = _check_problem(K, q, B)
    k_cand, k_cc = _check_candidates(K, k_cand, k_cc, beta)
    wp = _Whitened(K, q, jitter)
    alpha_mle, ll = _mle_alpha(wp, B)
    A, s = _candidate_rows(wp, k_cand, k_cc, jitter)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # failures are caught
        values, status = _oi_solve(wp, A, s, B, ll - beta, alpha_mle)
    if np.any(status == 2):
        bad = np.flatnonzero(status == 2)
        warnings.warn(
            f"optimistic_improvement: Newton did not converge for {bad.size} of {len(status)} "
            "candidates; solving those with the cvxpy reference",
            RuntimeWarning,
            stacklevel=2,
        )
        values[bad] = optimistic_improvement_reference(
            K, k_cand[bad], k_cc[bad], q, B, beta, jitter=jitter, loglik_mle=ll
        )
    if not np.all(np.isfinite(values)):
        raise RuntimeError("optimistic_improvement produced non-finite values")
    return values


# --- reference path (cvxpy, exponential cone) ---------------------------------------------


def _cvx_loglik(J, q: np.ndarray):
    import cvxpy as cp

    # the paper's form: sum q_i J_i + (1 - q_i) J_{i-1} - log(exp J_i + exp J_{i-1})
    pair = cp.vstack([J[1:], J[:-1]])
    return q @ J[1:] + (1.0 - q) @ J[:-1] - cp.sum(cp.log_sum_exp(pair, axis=0))


def _cvx_solve(problem, what: str) -> None:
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
    """:func:`mle` written as in the paper and solved by cvxpy (CLARABEL, else SCS)."""
    import cvxpy as cp

    K, q = _check_problem(K, q, B)
    n = K.shape[0]
    if n == 1:
        return np.zeros(1), 0.0
    Linv = solve_triangular(_cholesky(K, jitter), np.eye(n), lower=True)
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
    """:func:`optimistic_improvement` as in the paper, one cvxpy problem per candidate.

    The augmented kernel matrix of each candidate is factorised directly (no whitening
    algebra shared with the fast path). ``loglik_mle`` defaults to :func:`mle_reference`'s.
    """
    import cvxpy as cp

    K, q = _check_problem(K, q, B)
    k_cand, k_cc = _check_candidates(K, k_cand, k_cc, beta)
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
        La = _cholesky(Kaug, jitter)
        Pinv.value = solve_triangular(La, np.eye(n + 1), lower=True)
        _cvx_solve(prob, "optimistic_improvement_reference")
        out[i] = x.value[n] - x.value[n - 1]
    return out


# --- the tuner (Algorithm 1) --------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class PBOSettings:
    """Settings of (contextual) preferential BO. Inputs are scaled to [0, 1] by the bounds.

    The defaults of ``B``, ``beta0`` and ``lengthscales`` were chosen by measurement on the
    synthetic problems of ``tests/test_pbo.py`` (RKHS utilities, and a utility whose optimum
    moves with z), with noiseless preferences; ``python benchmarks/bench_pbo.py --defaults``
    reruns that sweep and prints mean simple and cumulative regret per setting. With 3 seeds
    (B, beta0, lengthscale) = (3, 0.5, 0.3) gave mean simple regret 0.3 % of the range at
    day 40 and cumulative regrets 24.0 (contextual) / 28.7 (static) over 60 days, against
    1.4 % and 28.5 / 34.1 for beta0 = 1 and worse for B = 1 or beta0 = 2 at every
    lengthscale; lengthscale 0.2 was about as good, 0.5 worse.
    """

    #: RKHS norm bound of the utility, in logit units (the likelihood's scale). Measured
    #: choice; Xu et al. (2024) treat B as a known prior bound.
    B: float = 3.0
    #: Confidence-set width beta(t) = beta0 * sqrt(t + 1) nats, t = number of comparisons
    #: so far; the sqrt(t) growth follows the likelihood-ratio confidence sets of Xu et al.
    #: (2024), the constant beta0 is a measured choice.
    beta0: float = 0.5
    #: "se" (squared exponential) or "matern52".
    kernel: str = "se"
    #: Lengthscales of (theta1, theta2, z) in scaled [0, 1] units (static PBO uses the first
    #: two). Measured choice.
    lengthscales: tuple[float, float, float] = (0.3, 0.3, 0.3)
    #: Grid points per theta axis for the grid search of Algorithm 1 (20 x 20 = 400).
    grid_size: int = 20
    #: First parameter theta_0 (EUR/kWh, deg C); None draws it uniformly from Theta with the
    #: tuner's seed (the paper: "different random initializations", Sec. 5.2).
    theta0: tuple[float, float] | None = None
    #: Theta, (theta1 EUR/kWh, theta2 deg C) bounds (paper, Sec. 4.2).
    theta_bounds: tuple[tuple[float, float], tuple[float, float]] = THETA_BOUNDS
    #: Context range, daily mean outdoor temperature in deg C (paper, Sec. 4.2).
    context_bounds: tuple[float, float] = CONTEXT_BOUNDS_C
    #: Kernel-diagonal jitter (dimensionless).
    jitter: float = DEFAULT_JITTER

    def __post_init__(self) -> None:
        if not (np.isfinite(self.B) and self.B > 0):
            raise ValueError(f"B must be finite and > 0, got {self.B}")
        if not (np.isfinite(self.beta0) and self.beta0 > 0):
            raise ValueError(f"beta0 must be finite and > 0, got {self.beta0}")
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {self.kernel!r}")
        ls = np.asarray(self.lengthscales, dtype=float)
        if ls.shape != (3,) or not np.all(np.isfinite(ls) & (ls > 0)):
            raise ValueError(f"lengthscales must be 3 positive numbers, got {self.lengthscales}")
        if not (isinstance(self.grid_size, int) and 2 <= self.grid_size <= 200):
            raise ValueError(f"grid_size must be an integer in [2, 200], got {self.grid_size}")
        for name, (lo, hi) in (("theta_bounds[0]", self.theta_bounds[0]),
                               ("theta_bounds[1]", self.theta_bounds[1]),
                               ("context_bounds", self.context_bounds)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"{name} must be finite with lower < upper, got {(lo, hi)}")
        if self.theta0 is not None:
            _check_theta(np.asarray(self.theta0, dtype=float), self.theta_bounds, "theta0")
        if not (np.isfinite(self.jitter) and self.jitter >= 0):
            raise ValueError(f"jitter must be finite and >= 0, got {self.jitter}")

    def beta(self, t: int) -> float:
        """Confidence-set width (nats) after ``t`` comparisons."""
        return self.beta0 * float(np.sqrt(t + 1))


def _check_theta(theta: np.ndarray, bounds, name: str) -> None:
    lo, hi = np.array(bounds, dtype=float).T
    if theta.shape != (2,) or not np.all(np.isfinite(theta)):
        raise ValueError(f"{name} must be two finite numbers (theta1, theta2), got {theta}")
    if np.any(theta < lo - 1e-12) or np.any(theta > hi + 1e-12):
        raise ValueError(f"{name} = {theta} outside Theta = {bounds}")


@dataclass(frozen=True)
class Day:
    """One day of the chain: the parameter used, the context, and the comparison with the
    day before (``q = 1``: this day preferred; ``None`` on the first day)."""

    theta: tuple[float, float]
    z: float
    q: int | None


class PreferenceTuner:
    """Algorithm 1: propose theta_t at context z_t, observe q_t, repeat.

    Call order: ``propose(z_0)`` (returns theta_0; the first day has no comparison), then
    for every later day ``propose(z_t)`` followed, once the day is over, by ``observe(q_t)``.
    ``contextual=False`` is static PBO (x = theta only; z is recorded but ignored). All
    state is the observation history, so the tuner pickles small and
    :meth:`from_history` rebuilds it exactly; random choices (theta_0 when not given, ties
    in the grid search) are drawn from ``numpy.random.default_rng([seed, day])``.
    """

    def __init__(self, settings: PBOSettings, *, contextual: bool, seed: int) -> None:
        if not isinstance(settings, PBOSettings):
            raise TypeError("settings must be a PBOSettings")
        self.settings, self.contextual, self.seed = settings, bool(contextual), int(seed)
        self._days: list[Day] = []
        self._mle_cache: tuple | None = None

    def __repr__(self) -> str:
        return (f"PreferenceTuner(contextual={self.contextual}, seed={self.seed}, "
                f"days={len(self._days)}, settings={self.settings})")

    # -- history -------------------------------------------------------------------------
    @property
    def history(self) -> tuple[Day, ...]:
        """The days so far: (theta, z, q) with q None on the first day (and on a pending day)."""
        return tuple(self._days)

    @classmethod
    def from_history(
        cls, settings: PBOSettings, *, contextual: bool, seed: int, history
    ) -> PreferenceTuner:
        """Rebuild a tuner from its history (Day records or (theta, z, q) tuples)."""
        tuner = cls(settings, contextual=contextual, seed=seed)
        for i, rec in enumerate(history):
            theta, z, q = (rec.theta, rec.z, rec.q) if isinstance(rec, Day) else rec
            theta = np.asarray(theta, dtype=float)
            _check_theta(theta, settings.theta_bounds, f"history[{i}].theta")
            if q is None and 0 < i < len(history) - 1:
                raise ValueError(f"history[{i}].q is None; only the first and a pending last "
                                 "day may lack a comparison")
            tuner._days.append(Day(tuple(map(float, theta)), float(z), None))
            if q is not None:
                tuner.observe(q)
        return tuner

    @property
    def n_comparisons(self) -> int:
        return sum(d.q is not None for d in self._days)

    # -- scaling and kernels -------------------------------------------------------------
    def _scale(self, theta: np.ndarray, z: np.ndarray | float) -> np.ndarray:
        theta = np.atleast_2d(theta)
        lo, hi = np.array(self.settings.theta_bounds, dtype=float).T
        x = (theta - lo) / (hi - lo)
        if not self.contextual:
            return x
        zlo, zhi = self.settings.context_bounds
        zs = (np.broadcast_to(np.asarray(z, dtype=float), (len(x),)) - zlo) / (zhi - zlo)
        return np.column_stack([x, zs])

    def _k(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        ls = self.settings.lengthscales[: x1.shape[1]]
        return kernel_matrix(x1, x2, ls, self.settings.kernel)

    def _visited(self) -> tuple[np.ndarray, np.ndarray]:
        """Scaled points and preferences of the days with a known comparison (and day 0)."""
        days = self._days[: 1 + self.n_comparisons]
        th = np.array([d.theta for d in days])
        z = np.array([d.z for d in days])
        q = np.array([d.q for d in days[1:]], dtype=float)
        return self._scale(th, z), q

    def theta_grid(self) -> np.ndarray:
        """The grid of Theta searched by :meth:`propose`, (grid_size**2, 2) in physical units."""
        g = np.linspace(0.0, 1.0, self.settings.grid_size)
        t1, t2 = np.meshgrid(g, g, indexing="ij")
        lo, hi = np.array(self.settings.theta_bounds, dtype=float).T
        return lo + np.column_stack([t1.ravel(), t2.ravel()]) * (hi - lo)

    def _check_z(self, z: float) -> float:
        z = float(z)
        if not np.isfinite(z):
            raise ValueError(f"context z must be finite, got {z}")
        lo, hi = self.settings.context_bounds
        if self.contextual and not lo <= z <= hi:
            warnings.warn(
                f"context z = {z} outside context_bounds {self.settings.context_bounds}; "
                "the kernel extrapolates",
                RuntimeWarning,
                stacklevel=3,
            )
        return z

    # -- Algorithm 1 ---------------------------------------------------------------------
    def _mle(self) -> tuple[_Whitened, np.ndarray, float]:
        n = 1 + self.n_comparisons
        if self._mle_cache is None or self._mle_cache[0] != n:
            X, q = self._visited()
            wp = _Whitened(self._k(X, X), q, self.settings.jitter)
            alpha, ll = _mle_alpha(wp, self.settings.B)
            self._mle_cache = (n, X, wp, alpha, ll)
        return self._mle_cache[2:]

    def propose(self, z: float) -> np.ndarray:
        """theta_t = argmax over the grid of the optimistic improvement at context z.

        Returns ``np.array([theta1 EUR/kWh, theta2 deg C])`` and records the pending day.
        """
        z = self._check_z(z)
        days = self._days
        if days and days[-1].q is None and len(days) > 1:
            raise RuntimeError("observe(q) the previous day's preference before proposing")
        rng = np.random.default_rng([self.seed, len(days)])
        if not days:
            if self.settings.theta0 is not None:
                theta = np.asarray(self.settings.theta0, dtype=float)
            else:
                lo, hi = np.array(self.settings.theta_bounds, dtype=float).T
                theta = lo + rng.random(2) * (hi - lo)
        else:
            values, solved = self._optimistic_grid(z)
            vmax = values[solved].max()
            ties = np.flatnonzero(solved & (values >= vmax - 1e-9 * (1.0 + abs(vmax))))
            theta = self.theta_grid()[rng.choice(ties)]
        days.append(Day((float(theta[0]), float(theta[1])), z, None))
        return theta.copy()

    def _optimistic_grid(self, z: float) -> tuple[np.ndarray, np.ndarray]:
        """Values on the grid (exact where ``solved``, else upper bounds below the maximum)."""
        wp, alpha, ll = self._mle()
        X = self._mle_cache[1]
        C = self._scale(self.theta_grid(), z)
        A, s = _candidate_rows(wp, self._k(C, X), np.ones(len(C)), self.settings.jitter)
        beta = self.settings.beta(self.n_comparisons)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # caught below
            values, status = _oi_solve(wp, A, s, self.settings.B, ll - beta, alpha, prune=True)
        if np.any(status == 2):
            bad = np.flatnonzero(status == 2)
            warnings.warn(
                f"propose: Newton did not converge for {bad.size} grid points; solving those "
                "with the cvxpy reference",
                RuntimeWarning,
                stacklevel=3,
            )
            K = self._k(X, X)
            q = self._visited()[1]
            values[bad] = optimistic_improvement_reference(
                K, self._k(C[bad], X), np.ones(bad.size), q, self.settings.B, beta,
                jitter=self.settings.jitter, loglik_mle=ll,
            )
            status[bad] = 0
        return values, status == 0

    def optimistic_grid(self, z: float) -> np.ndarray:
        """All grid values of the optimistic improvement at z (no pruning; diagnostics)."""
        X, q = self._visited()
        C = self._scale(self.theta_grid(), z)
        return optimistic_improvement(
            self._k(X, X), self._k(C, X), np.ones(len(C)), q, self.settings.B,
            self.settings.beta(self.n_comparisons), jitter=self.settings.jitter,
        )

    def observe(self, q: int | bool) -> None:
        """Record today's preference: 1 (True) when today was preferred over yesterday."""
        if len(self._days) < 2 or self._days[-1].q is not None:
            raise RuntimeError("observe(q) follows propose(z) on every day after the first")
        if q not in (0, 1) or isinstance(q, float) and not float(q).is_integer():
            raise ValueError(f"q must be 0 or 1, got {q!r}")
        last = self._days[-1]
        self._days[-1] = Day(last.theta, last.z, int(q))

    def utility(self, theta: np.ndarray, z: float) -> np.ndarray:
        """The MLE model J(theta, z) (logit units) at parameters theta, shape (k, 2)."""
        if not self._days:
            raise RuntimeError("no data yet")
        wp, alpha, _ = self._mle()
        X = self._mle_cache[1]
        kx = self._k(self._scale(np.atleast_2d(theta), z), X)
        return kx @ solve_triangular(wp.L.T, alpha, lower=False)

    def best(self, z: float) -> np.ndarray:
        """theta* = the grid maximiser of the MLE model at context z (first day: theta_0)."""
        if self.n_comparisons == 0:
            if not self._days:
                raise RuntimeError("no data yet")
            return np.array(self._days[0].theta)
        grid = self.theta_grid()
        return grid[int(np.argmax(self.utility(grid, self._check_z(z))))]
