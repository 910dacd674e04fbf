"""The toy problem of notebook 00 (cpbo_lite.toy): Sec. 3's objects on one theta and one z.

The confidence band is checked against an independent cvxpy formulation of the paper's
finite-dimensional problems, the MLE against the representer theorem, and Algorithm 1 on
the toy against static PBO.
"""

from __future__ import annotations

import numpy as np
import pytest

from cpbo_lite import toy
from cpbo_lite.kernels import kernel_matrix


def first_days(n: int, seed: int):
    rng = np.random.default_rng([seed, 2])
    theta = rng.random(n)
    z = toy.contexts(n, seed)
    return theta, z, toy.answers(theta, z)


def test_utility_optimum_and_answers():
    z = np.linspace(0, 1, 11)
    np.testing.assert_allclose(toy.utility(toy.best_theta(z), z), 0.0)
    assert np.all(toy.regret(toy.best_theta(z) + 0.1, z) > 0)
    theta = np.array([0.5, 0.2, 0.8])
    zz = np.array([0.5, 0.0, 0.2])
    u = toy.utility(theta, zz)
    np.testing.assert_array_equal(toy.answers(theta, zz), (u[1:] >= u[:-1]).astype(float))


@pytest.mark.parametrize("contextual", [True, False])
def test_mle_on_the_ball_and_representer(contextual):
    theta, z, q = first_days(9, 3)
    s = toy.ToySettings()
    f = toy.fit(theta, z, q, s, contextual=contextual)
    # the model's values at the visited points are the MLE's, up to the jitter's effect:
    # K (K + jitter I)^-1 J = J - jitter (K + jitter I)^-1 J
    np.testing.assert_allclose(f.utility(theta, z), f.J, atol=1e-4)
    if contextual:  # consistent noiseless answers: the norm bound is active
        assert f.rkhs_norm_squared() == pytest.approx(s.B**2, rel=1e-6)
    else:
        assert f.rkhs_norm_squared() <= s.B**2 * (1 + 1e-9)


def _cvx_extreme(f: toy.Fit, theta_c: float, z_c: float, sense: str) -> float:
    """min or max of J_c - J_{n-1} over the confidence set, written as in the paper."""
    import cvxpy as cp

    X = np.column_stack([f.theta, f.z]) if f.contextual else f.theta[:, None]
    c = np.array([[theta_c, z_c]]) if f.contextual else np.array([[theta_c]])
    pts = np.vstack([X, c])
    ls = f.settings.lengthscales[: X.shape[1]]
    Kaug = kernel_matrix(pts, pts, ls) + f.settings.jitter * np.eye(len(pts))
    Linv = np.linalg.inv(np.linalg.cholesky(Kaug))
    n = len(X)
    x = cp.Variable(n + 1)
    J = x[:n]
    pair = cp.vstack([J[1:], J[:-1]])
    ll = f.q @ J[1:] + (1 - f.q) @ J[:-1] - cp.sum(cp.log_sum_exp(pair, axis=0))
    obj = x[n] - x[n - 1]
    cons = [cp.norm(Linv @ x, 2) <= f.settings.B, ll >= f.loglik - f.beta]
    prob = cp.Problem(cp.Maximize(obj) if sense == "max" else cp.Minimize(obj), cons)
    prob.solve(solver="CLARABEL")
    assert prob.status == "optimal"
    return float(prob.value)


@pytest.mark.parametrize("contextual", [True, False])
def test_band_matches_an_independent_cvxpy_formulation(contextual):
    theta, z, q = first_days(7, 1)
    f = toy.fit(theta, z, q, toy.ToySettings(), contextual=contextual)
    cands = np.array([0.0, 0.35, 0.9])
    lo, mid, hi = f.band(cands, 0.6)
    for i, c in enumerate(cands):
        assert hi[i] == pytest.approx(_cvx_extreme(f, c, 0.6, "max"), abs=1e-4)
        assert lo[i] == pytest.approx(_cvx_extreme(f, c, 0.6, "min"), abs=1e-4)
    # the MLE lies in its own confidence set
    assert np.all(lo <= mid + 1e-6) and np.all(mid <= hi + 1e-6)
    np.testing.assert_allclose(f.optimistic(cands, 0.6), hi)


def test_wider_confidence_set_wider_band():
    theta, z, q = first_days(8, 2)
    grid = toy.ToySettings().grid()
    bands = [toy.fit(theta, z, q, toy.ToySettings(beta0=b), contextual=True).band(grid, 0.4)
             for b in (0.1, 1.0)]  # fmt: skip
    assert np.all(bands[1][2] >= bands[0][2] - 1e-7)
    assert np.all(bands[1][0] <= bands[0][0] + 1e-7)


def test_run_is_deterministic_and_starts_alike():
    s = toy.ToySettings()
    a = toy.run(s, contextual=True, seed=4, n_days=8)
    b = toy.run(s, contextual=True, seed=4, n_days=8)
    c = toy.run(s, contextual=False, seed=4, n_days=8)
    np.testing.assert_array_equal(a.theta, b.theta)
    assert a.theta[0] == c.theta[0]
    np.testing.assert_array_equal(a.z, c.z)
    np.testing.assert_allclose(a.regret, -toy.utility(a.theta, a.z))
    assert np.all(np.isin(a.theta[1:], s.grid()))


def test_contextual_pbo_has_less_regret_than_static_on_the_toy():
    res = toy.compare(toy.ToySettings(), seeds=range(4), n_days=30)
    assert res["cumulative_regret_cpbo"] < res["cumulative_regret_pbo"]
    assert res["regret_ratio"] < 1.0


def test_best_fixed_theta_is_the_best_constant_in_hindsight():
    """Against a brute-force search over 10,001 constants: none loses less over the days'
    contexts (the grid's step 1e-4 leaves a gap of at most CURVATURE * 1e-8 per day)."""
    z = toy.contexts(50, 3)
    best = toy.best_fixed_theta(z)
    thetas = np.linspace(0.0, 1.0, 10_001)
    summed = toy.regret(thetas[:, None], z[None, :]).sum(axis=1)
    assert toy.regret(best, z).sum() <= summed.min() + 1e-12
    assert best == pytest.approx(thetas[np.argmin(summed)], abs=1e-4)
    # an optimum that leaves [0, 1] is clipped: contexts far above 1 want theta* > 1
    assert toy.best_fixed_theta(np.full(3, 5.0)) == 1.0
    with pytest.raises(ValueError, match="z"):
        toy.best_fixed_theta(np.array([]))


def test_compare_holds_the_best_fixed_theta_of_each_seeds_contexts():
    res = toy.compare(toy.ToySettings(), seeds=[2, 5], n_days=12)
    tail = toy.late_days(12)
    for i, s in enumerate((2, 5)):
        z = toy.contexts(12, s)
        np.testing.assert_array_equal(res["runs"]["cpbo"][i].z, z)
        r = toy.regret(toy.best_fixed_theta(z), z)
        assert res["fixed_theta_per_seed"][i] == toy.best_fixed_theta(z)
        assert res["cumulative_regret_fixed_per_seed"][i] == pytest.approx(r.sum(), rel=1e-12)
        assert res["late_regret_fixed_per_seed"][i] == pytest.approx(r[-tail:].mean(), rel=1e-12)
        for m in ("cpbo", "pbo"):
            assert res[f"late_regret_{m}_per_seed"][i] == pytest.approx(
                res["runs"][m][i].regret[-tail:].mean(), rel=1e-12)


@pytest.mark.slow
def test_compare_on_two_workers_gives_the_same_numbers():
    a = toy.compare(toy.ToySettings(), seeds=[0, 1], n_days=10)
    b = toy.compare(toy.ToySettings(), seeds=[0, 1], n_days=10, n_workers=2)
    for m in ("cpbo", "pbo"):
        for ra, rb in zip(a["runs"][m], b["runs"][m], strict=True):
            np.testing.assert_array_equal(ra.theta, rb.theta)
    assert a["cumulative_regret_cpbo"] == b["cumulative_regret_cpbo"]


def _comparison(cum: dict[str, float], late: dict[str, float]) -> dict:
    c: dict = {"n_days": 40, "seeds": [0, 1]}
    for m in ("cpbo", "pbo", "fixed"):
        c[f"cumulative_regret_{m}"], c[f"late_regret_{m}"] = cum[m], late[m]
        c[f"cumulative_regret_{m}_per_seed"] = [cum[m]] * 2
        c[f"late_regret_{m}_per_seed"] = [late[m]] * 2
    return c


def test_findings_say_only_what_the_numbers_show():
    learned = toy.findings(_comparison({"cpbo": 3.0, "pbo": 9.0, "fixed": 4.0},
                                       {"cpbo": 0.02, "pbo": 0.2, "fixed": 0.1}))
    assert "ends below the best fixed" in learned[1] and "lost less than the best" in learned[1]
    assert "20 %" in learned[1] and "2 of 2 seeds" in learned[1]
    assert "Static PBO stays above" in learned[2]
    early = toy.findings(_comparison({"cpbo": 5.0, "pbo": 9.0, "fixed": 4.0},
                                     {"cpbo": 0.05, "pbo": 0.2, "fixed": 0.1}))
    assert "has not yet lost less" in early[1]
    short = toy.findings(_comparison({"cpbo": 5.0, "pbo": 3.0, "fixed": 4.0},
                                     {"cpbo": 0.15, "pbo": 0.05, "fixed": 0.1}))
    assert "too short" in short[1] and "by chance" in short[2]
    assert "5.00 for contextual PBO, 3.00 for static PBO and 4.00" in short[0]


def test_bad_settings_name_the_parameter():
    with pytest.raises(ValueError, match="lengthscales"):
        toy.ToySettings(lengthscales=(0.3,))
    with pytest.raises(ValueError, match="grid_size"):
        toy.ToySettings(grid_size=1)
    with pytest.raises(ValueError, match="B"):
        toy.ToySettings(B=-1.0)
    with pytest.raises(ValueError, match="n_days"):
        toy.contexts(0, 1)
