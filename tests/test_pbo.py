"""Preferential BO (cpbo_lite.pbo): fast path against the cvxpy reference, the tuner's
protocol and reproducibility, and regret on synthetic utilities with noiseless preferences."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from pbo_utilities import HI, LO, context_utility, rkhs_utility, run_days

from cpbo_lite.config import CONTEXT_BOUNDS_C
from cpbo_lite.kernels import kernel_matrix
from cpbo_lite.pbo import (
    SQRT_BETA0,
    Day,
    PBOSettings,
    PreferenceTuner,
    fast,
    log_likelihood,
    mle,
    mle_reference,
    optimistic_improvement,
    optimistic_improvement_reference,
)


def random_instance(seed: int):
    """A small random problem: chain of n points (some repeated), m candidates."""
    rng = np.random.default_rng(seed)
    n, m, d = int(rng.integers(1, 13)), int(rng.integers(1, 11)), int(rng.integers(1, 4))
    X = rng.random((n, d))
    if n > 2 and rng.random() < 0.3:
        X[-1] = X[0]  # a repeated point (same theta, same z)
    C = rng.random((m, d))
    if m > 1:
        C[0] = X[-1]  # a candidate on the last visited point
    ls = rng.uniform(0.2, 0.6, d)
    kind = ("se", "matern52")[seed % 2]
    K, kc = kernel_matrix(X, X, ls, kind), kernel_matrix(C, X, ls, kind)
    q = rng.integers(0, 2, n - 1).astype(float)
    return K, kc, np.ones(m), q, float(rng.uniform(0.5, 5.0)), float(rng.uniform(0.1, 3.0))


def test_fast_path_matches_reference_on_100_random_instances() -> None:
    for seed in range(100):
        K, kc, kcc, q, B, beta = random_instance(seed)
        J, ll = mle(K, q, B)
        Jr, llr = mle_reference(K, q, B)
        # the same optimum: CLARABEL's default tolerances are ~1e-8
        assert abs(ll - llr) < 1e-6, seed
        assert abs(log_likelihood(J, q) - ll) < 1e-12
        v = optimistic_improvement(K, kc, kcc, q, B, beta)
        vr = optimistic_improvement_reference(K, kc, kcc, q, B, beta)
        assert np.all(np.isfinite(v))
        np.testing.assert_allclose(v, vr, rtol=0, atol=1e-4, err_msg=f"seed {seed}")
        # same argmax up to ties within 1e-6
        assert vr[np.argmax(v)] >= vr.max() - 1e-6, seed


def test_mle_norm_bound_active_for_consistent_preferences() -> None:
    # preferences from a utility (a chain with no contradiction) are separable: the
    # likelihood grows with the scale of J, so the maximiser sits on ||J||_H = B
    rng = np.random.default_rng(3)
    X = rng.random((10, 2))
    u = -np.sum((X - 0.4) ** 2, axis=1)
    q = (u[1:] >= u[:-1]).astype(float)
    K = kernel_matrix(X, X, (0.3, 0.3))
    for B in (0.5, 2.0, 6.0):
        J, ll = mle(K, q, B)
        L = np.linalg.cholesky(K + 1e-6 * np.eye(10))
        norm = np.linalg.norm(np.linalg.solve(L, J))
        assert norm == pytest.approx(B, rel=1e-8)
        assert ll == pytest.approx(mle_reference(K, q, B)[1], abs=1e-6)
    # the MLE orders the visited points as the preferences do
    assert np.all(np.sign(np.diff(J)) == 2 * q - 1)


def test_mle_of_contradicting_preferences_is_the_flat_utility() -> None:
    # day 1 beats day 0 and day 2 (= day 0's point) beats day 1: a contradiction. Without
    # jitter the likelihood peaks at J_0 = J_1 = J_2, log-likelihood 2 log(1/2). The jitter
    # (1e-6) lets the repeated point's two values differ: raising J_2 - J_0 raises the
    # likelihood and costs norm (J_2 - J_0)^2 / (2 jitter), so the maximiser may sit on the
    # ball ||J||_H = B with |J_2 - J_0| <= B sqrt(2 jitter) ~ 4e-3. Whether the bound is
    # active there is decided by round-off (it was on one machine and not on another), so
    # the test asserts what holds either way: the flat optimum to that O(B sqrt(jitter))
    # scale, a norm within the ball to the solver's 1e-8 relative tolerance, and the
    # cvxpy reference's log-likelihood (CLARABEL's tolerances ~1e-8, hence 1e-6).
    X = np.array([[0.2], [0.8], [0.2]])
    K = kernel_matrix(X, X, (0.3,))
    q = np.array([1.0, 1.0])
    B, jitter = 3.0, 1e-6
    J, ll = mle(K, q, B)
    spread = B * np.sqrt(2 * jitter)
    assert ll == pytest.approx(2 * np.log(0.5), abs=spread)
    assert ll == pytest.approx(mle_reference(K, q, B)[1], abs=1e-6)
    assert np.ptp(J) <= 2 * spread
    L = np.linalg.cholesky(K + jitter * np.eye(3))
    assert np.linalg.norm(np.linalg.solve(L, J)) <= B * (1 + 1e-8)


def test_optimistic_improvement_limits() -> None:
    # no comparison yet: the confidence set is the whole ball, and the improvement is
    # B * ||k(c, .) - k(x0, .)||_H = B sqrt(2 - 2 k(c, x0)) (with jitter on the diagonals)
    X = np.array([[0.5, 0.5]])
    C = np.array([[0.5, 0.5], [0.0, 0.0], [1.0, 0.3]])
    k = kernel_matrix(C, X, (0.3, 0.3))[:, 0]
    v = optimistic_improvement(np.ones((1, 1)), k[:, None], np.ones(3), np.zeros(0), 2.0, 1.0)
    np.testing.assert_allclose(v, 2.0 * np.sqrt(2.0 - 2.0 * k + 2e-6), atol=1e-9)
    # a wider confidence set can only raise the optimistic improvement
    K, kc, kcc, q, B, _ = random_instance(7)
    v1, v2 = (optimistic_improvement(K, kc, kcc, q, B, b) for b in (0.2, 2.0))
    assert np.all(v2 >= v1 - 1e-9)


def _newton_fails_on(monkeypatch, failing):
    """Make the fast path's batched Newton report a failure (status 2) for the candidates
    whose index is in ``failing`` (a set filled with every batch size seen)."""
    real = fast._oi_solve

    def broken(*args, **kwargs):
        values, status = real(*args, **kwargs)
        bad = [i for i in sorted(failing) if i < len(status)]
        values[bad], status[bad] = np.nan, 2
        return values, status

    monkeypatch.setattr(fast, "_oi_solve", broken)


def test_a_newton_failure_falls_back_to_the_reference(monkeypatch) -> None:
    """The one fallback: candidates Newton fails on are solved by the cvxpy reference, with a
    warning naming the caller, in optimistic_improvement and in the tuner's proposal."""
    K, kc, kcc, q, B, beta = random_instance(1)  # 6 visited points, 6 candidates
    good = optimistic_improvement(K, kc, kcc, q, B, beta)
    _newton_fails_on(monkeypatch, {0, 2})
    with pytest.warns(RuntimeWarning, match="optimistic_improvement: Newton did not converge "
                      "for 2 of"):  # fmt: skip
        v = optimistic_improvement(K, kc, kcc, q, B, beta)
    np.testing.assert_allclose(v, good, atol=1e-4)
    ref = optimistic_improvement_reference(K, kc[[0, 2]], kcc[[0, 2]], q, B, beta)
    np.testing.assert_allclose(v[[0, 2]], ref, atol=1e-9)
    # the tuner's pruned grid search takes the same fallback and still proposes in Theta
    tuner = PreferenceTuner(PBOSettings(grid_size=4), contextual=True, seed=0)
    tuner.propose(0.0)
    with pytest.warns(RuntimeWarning, match="propose: Newton did not converge") as caught:
        tuner.propose(1.0)
        tuner.observe(1)
        th = tuner.propose(2.0)
    assert np.all((LO <= th) & (th <= HI))
    assert {w.filename for w in caught} == {__file__}  # the warning points at the caller


def test_bad_inputs_raise_clear_errors() -> None:
    K, kc, kcc, q, B, beta = random_instance(5)
    with pytest.raises(ValueError, match="q must have"):
        mle(K, q[:-1], B)
    with pytest.raises(ValueError, match="B"):
        mle(K, q, -1.0)
    with pytest.raises(ValueError, match="beta"):
        optimistic_improvement(K, kc, kcc, q, B, 0.0)
    with pytest.raises(ValueError, match="k_cand"):
        optimistic_improvement(K, kc[:, :-1], kcc, q, B, beta)
    with pytest.raises(ValueError, match="lengthscales"):
        PBOSettings(lengthscales=(0.3, -1.0, 0.3))
    with pytest.raises(ValueError, match="theta0"):
        PBOSettings(theta0=(0.5, 21.0))
    with pytest.raises(ValueError, match="kernel"):
        PBOSettings(kernel="rbf")


# --- the tuner --------------------------------------------------------------------------


def test_the_default_width_is_one_constant_beta_and_sqrt_growth_is_a_choice() -> None:
    # the paper's Algorithm 1: one beta for every t; "sqrt" widens as beta0 sqrt(t + 1)
    s = PBOSettings()
    assert s.beta_growth == "constant" and s.beta(0) == s.beta(59) == s.beta0
    sq = PBOSettings(beta_growth="sqrt", beta0=SQRT_BETA0)
    assert sq.beta(0) == SQRT_BETA0 and sq.beta(3) == pytest.approx(2.0 * SQRT_BETA0)
    with pytest.raises(ValueError, match="beta_growth"):
        PBOSettings(beta_growth="linear")
    with pytest.raises(ValueError, match="beta0"):
        PBOSettings(beta0=0.0)
    # the tuner searches with the width of its settings: the two widths part ways
    zs = np.random.default_rng(2).uniform(*CONTEXT_BOUNDS_C, 20)
    paths = []
    for settings in (PBOSettings(grid_size=10), PBOSettings(grid_size=10, beta_growth="sqrt",
                                                           beta0=SQRT_BETA0)):
        tuner = PreferenceTuner(settings, contextual=True, seed=4)
        run_days(tuner, context_utility, zs)
        paths.append(np.array([d.theta for d in tuner.history]))
    assert not np.array_equal(*paths)



def test_protocol_first_day_has_no_comparison() -> None:
    tuner = PreferenceTuner(PBOSettings(grid_size=6), contextual=True, seed=1)
    with pytest.raises(RuntimeError):
        tuner.observe(1)  # nothing to compare yet
    th0 = tuner.propose(0.0)
    assert np.all((LO <= th0) & (th0 <= HI))
    with pytest.raises(RuntimeError):
        tuner.observe(1)  # the first day has no comparison
    tuner.propose(2.0)
    with pytest.raises(RuntimeError):
        tuner.propose(3.0)  # day 1 not observed yet
    with pytest.raises(ValueError):
        tuner.observe(2)
    tuner.observe(True)
    assert [d.q for d in tuner.history] == [None, 1]
    # a given theta0 is used as is
    t2 = PreferenceTuner(PBOSettings(theta0=(0.09, 21.5)), contextual=False, seed=0)
    np.testing.assert_array_equal(t2.propose(-3.0), [0.09, 21.5])


def test_same_seed_same_proposals_and_pickle() -> None:
    settings = PBOSettings(grid_size=10)
    zs = np.random.default_rng(0).uniform(*CONTEXT_BOUNDS_C, 12)
    runs = []
    for _ in range(2):
        tuner = PreferenceTuner(settings, contextual=True, seed=42)
        run_days(tuner, context_utility, zs)
        runs.append(tuner)
    a, b = (np.array([d.theta for d in t.history]) for t in runs)
    np.testing.assert_array_equal(a, b)
    other = PreferenceTuner(settings, contextual=True, seed=43)
    run_days(other, context_utility, zs)
    assert not np.array_equal(a, np.array([d.theta for d in other.history]))
    # an unpickled tuner continues exactly as the original
    tuner = runs[0]
    clone = pickle.loads(pickle.dumps(tuner))
    nxt = tuner.propose(1.5)
    np.testing.assert_array_equal(clone.propose(1.5), nxt)
    assert isinstance(clone.history[0], Day)


def test_proposal_is_the_argmax_of_the_full_grid() -> None:
    # the tuner prunes grid points by duality bounds; its choice must be the argmax of all
    # grid values, all solved
    settings = PBOSettings(grid_size=12)
    zs = np.random.default_rng(1).uniform(*CONTEXT_BOUNDS_C, 16)
    tuner = PreferenceTuner(settings, contextual=True, seed=3)
    grid = tuner.theta_grid()
    prev = 0.0
    for t, z in enumerate(zs):
        if t > 1:
            full, solved = tuner._optimistic_grid(z, prune=False)
            assert solved.all()
        th = tuner.propose(z)
        if t > 1:
            chosen = full[np.flatnonzero(np.all(grid == th, axis=1))[0]]
            assert chosen >= full.max() - 1e-6
        u = float(context_utility(th, z)[0])
        if t > 0:
            tuner.observe(int(u >= prev))
        prev = u


@pytest.mark.slow
def test_static_pbo_simple_regret_below_5_percent_within_40_days() -> None:
    ok = 0
    g = np.linspace(0.0, 1.0, 60)
    fine = LO + np.array(np.meshgrid(g, g)).reshape(2, -1).T * (HI - LO)
    for seed in range(10):
        f = rkhs_utility(seed)
        fg = f(fine)
        tuner = PreferenceTuner(PBOSettings(), contextual=False, seed=seed)
        u = run_days(tuner, lambda th, z, f=f: f(th), np.zeros(40))
        ok += (fg.max() - max(u)) / (fg.max() - fg.min()) < 0.05
    assert ok >= 8


@pytest.mark.slow
def test_contextual_beats_static_when_the_optimum_moves_with_z() -> None:
    cum = {True: [], False: []}
    best_lo, best_hi = [], []
    for seed in range(10):
        zs = np.random.default_rng(500 + seed).uniform(*CONTEXT_BOUNDS_C, 60)
        zmax = (zs - CONTEXT_BOUNDS_C[0]) / (CONTEXT_BOUNDS_C[1] - CONTEXT_BOUNDS_C[0])
        for contextual in (True, False):
            tuner = PreferenceTuner(PBOSettings(), contextual=contextual, seed=seed)
            u = np.array(run_days(tuner, context_utility, zs))
            cum[contextual].append(np.sum(0.5 * zmax - u))
            if contextual:
                best_lo.append(tuner.best(-8.0)[1])
                best_hi.append(tuner.best(8.0)[1])
    assert np.mean(cum[True]) < np.mean(cum[False])
    # the learned model puts the optimal lower bound higher on warm days (the true optimum
    # moves by 3.4 C between these contexts)
    assert np.mean(best_hi) > np.mean(best_lo) + 1.0


