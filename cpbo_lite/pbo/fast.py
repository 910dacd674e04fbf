"""The fast solver path: the MLE and the optimistic improvement in whitened coordinates.

With ``J = L alpha`` (:class:`.algebra.Whitened`) the norm bound ``J' K^-1 J <= B^2`` becomes
``||alpha|| <= B``, and the maximum-likelihood model (:func:`mle`) is found by Newton steps
whose quadratic model is maximised exactly over the ball. A candidate's augmented factor adds
one row ``[l_c', s_c]``, so ``J_c = l_c' alpha + s_c gamma`` with ``||alpha||^2 + gamma^2 <=
B^2``. The maximum over ``gamma`` is analytic, which leaves, per candidate,

    max_alpha  a_c' alpha + s_c sqrt(B^2 - ||alpha||^2)   s.t.  l(M alpha) >= l_MLE - beta,

with ``a_c = l_c - L[n-1]`` and ``M = D L`` (``D`` the day-to-day difference matrix). This is
a smooth concave problem with one constraint; it is solved for all candidates at once by a
batched primal-dual Newton method on its KKT system (numpy), warm-started from the same
problem with the log-likelihood replaced by its quadratic model at the MLE (whose Hessian all
candidates share, so that warm start is O(n) per candidate in its eigenbasis). The tuner only
needs the argmax: with ``prune`` it also drops candidates whose Lagrangian-duality upper bound
is below the best value already certified, so only a few candidates are iterated to
convergence. Candidates on which Newton fails are solved by the cvxpy reference
(:func:`solve_candidates`, the one fallback), with a warning.

Small dense matrices are much slower with multithreaded BLAS on a busy machine; run with
``OPENBLAS_NUM_THREADS=1`` (the benchmark sets it).
"""

from __future__ import annotations

import warnings

import numpy as np

from .algebra import (
    DEFAULT_JITTER,
    Whitened,
    candidate_rows,
    check_candidates,
    check_problem,
)
from .reference import optimistic_improvement_reference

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


def mle_alpha(wp: Whitened, B: float, tol: float = 1e-13) -> tuple[np.ndarray, float]:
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
    K, q = check_problem(K, q, B)
    wp = Whitened(K, q, jitter)
    alpha, ll = mle_alpha(wp, B)
    return wp.L @ alpha, ll


# --- optimistic improvement -------------------------------------------------------------


def _interior_mle(wp: Whitened, alpha_mle: np.ndarray, B: float, target: float) -> np.ndarray:
    """The MLE pulled just inside the ball (strictly feasible for both constraints)."""
    nm = np.linalg.norm(alpha_mle)
    for shrink in (1e-3, 1e-6, 1e-9):
        am = alpha_mle * (min(1.0, B * np.sqrt(1.0 - shrink) / nm) if nm > 0 else 1.0)
        if wp.loglik(am[None])[0] > target:
            return am
    raise RuntimeError("no strictly feasible point for the optimistic improvement")


def _feasible_value(
    wp: Whitened, A: np.ndarray, s: np.ndarray, B: float, target: float,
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
    wp: Whitened, A: np.ndarray, s: np.ndarray, B: float, target: float, alpha_mle: np.ndarray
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
    wp: Whitened,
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



def solve_candidates(
    wp: Whitened,
    K: np.ndarray,
    k_cand: np.ndarray,
    k_cc: np.ndarray,
    q: np.ndarray,
    B: float,
    beta: float,
    alpha_mle: np.ndarray,
    loglik_mle: float,
    *,
    jitter: float,
    prune: bool = False,
    caller: str = "optimistic_improvement",
    stacklevel: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """Optimistic improvement of every candidate by batched Newton, with the one fallback.

    Candidates on which Newton fails are solved by
    :func:`.reference.optimistic_improvement_reference` on the same problem, with a
    ``RuntimeWarning`` naming ``caller`` (``stacklevel`` as in :func:`warnings.warn`, counted
    from this function: 3 points at the caller of the function that calls this one).

    Parameters
    ----------
    wp : the whitened problem of the visited points (kernel matrix ``K``, preferences ``q``).
    k_cand, k_cc : kernel between the candidates and the visited points (m, n), and the
        candidates' own kernel values (m,).
    B, beta : RKHS norm bound and confidence-set width [nats].
    alpha_mle, loglik_mle : the MLE in whitened coordinates and its log-likelihood [nats].
    jitter : kernel-diagonal jitter (the same as ``wp``'s).
    prune : drop candidates whose duality bound is below the best certified value.

    Returns
    -------
    values : (m,) optimal values; with ``prune`` an upper bound below the maximum for the
        pruned candidates.
    solved : (m,) bool, True where the value is exact.
    """
    A, s = candidate_rows(wp, k_cand, k_cc, jitter)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):  # failures are caught
        values, status = _oi_solve(wp, A, s, B, loglik_mle - beta, alpha_mle, prune=prune)
    if np.any(status == 2):
        bad = np.flatnonzero(status == 2)
        warnings.warn(
            f"{caller}: Newton did not converge for {bad.size} of {len(status)} candidates; "
            "solving those with the cvxpy reference",
            RuntimeWarning,
            stacklevel=stacklevel,
        )
        values[bad] = optimistic_improvement_reference(
            K, k_cand[bad], k_cc[bad], q, B, beta, jitter=jitter, loglik_mle=loglik_mle
        )
        status[bad] = 0
    return values, status == 0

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
    K, q = check_problem(K, q, B)
    k_cand, k_cc = check_candidates(K, k_cand, k_cc, beta)
    wp = Whitened(K, q, jitter)
    alpha_mle, ll = mle_alpha(wp, B)
    values, _ = solve_candidates(wp, K, k_cand, k_cc, q, B, beta, alpha_mle, ll, jitter=jitter)
    if not np.all(np.isfinite(values)):
        raise RuntimeError("optimistic_improvement produced non-finite values")
    return values
