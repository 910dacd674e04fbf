"""The tuner of the paper's Algorithm 1: contextual and static preferential BO.

Each day the tuner proposes theta_t by a grid search of the optimistic improvement over
Theta at the day's context z_t (contextual PBO, ``x = (theta1, theta2, z)``) or on
``x = theta`` only (static PBO, the principled PBO of Xu et al., 2024), and is then told
whether the day was preferred over the one before. The optimistic improvements come from
the fast path (:mod:`.fast`), with its one fallback to the cvxpy reference.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

from ..config import (
    CONTEXT_BOUNDS_C,
    PBO_GRID_SIZE,
    THETA_BOUNDS,
    ThetaBounds,
    check_theta,
    check_theta_bounds,
)
from ..kernels import KERNELS, kernel_matrix
from .algebra import DEFAULT_JITTER, Whitened
from .fast import mle_alpha, solve_candidates

#: How the confidence-set width grows with the comparisons (:attr:`PBOSettings.beta_growth`).
BETA_GROWTHS: tuple[str, ...] = ("sqrt", "constant")
#: beta0 [nats] of the sqrt(t) variant, beta(t) = SQRT_BETA0 * sqrt(t + 1), chosen by the
#: sqrt(t) sweep of ``benchmarks/bench_pbo.py --defaults`` (see :class:`PBOSettings`).
SQRT_BETA0: float = 0.5


@dataclass(frozen=True, kw_only=True)
class PBOSettings:
    """Settings of (contextual) preferential BO. Inputs are scaled to [0, 1] by the bounds.

    The confidence-set width is, by default, the one constant beta of the paper's Sec. 3 and
    Algorithm 1 (``beta_growth="constant"``, beta = ``beta0`` at every t); the width that
    grows as ``SQRT_BETA0 * sqrt(t + 1)`` (the likelihood-ratio sets of Xu et al., 2024) is
    a variant (:func:`cpbo_lite.choices.sqrt_beta_variant`).

    ``B``, ``beta0``, ``lengthscales`` and :data:`SQRT_BETA0` were chosen by measurement on
    the synthetic problems of ``tests/test_pbo.py`` (RKHS utilities, and a utility whose
    optimum moves with z), with noiseless preferences, never on the building;
    ``python benchmarks/bench_pbo.py --defaults`` reruns both sweeps and prints mean simple
    regret (static PBO, day 40, fraction of the range) and cumulative regret (60 days,
    contextual / static) per setting.

    * The sqrt(t) sweep (3 seeds) chose (B, beta0, lengthscale) = (3, 0.5, 0.3): simple
      regret 0.3 %, cumulative 24.0 / 28.7, against 1.4 % and 28.5 / 34.1 for beta0 = 1 and
      worse for B = 1 or beta0 = 2 at every lengthscale; lengthscale 0.2 was about as good,
      0.5 worse.
    * The constant-beta sweep (20 seeds, B = 3, lengthscale 0.3, ``--part constant``; rule
      fixed before the run: lowest mean contextual cumulative regret, a width within one
      paired standard error of the best tied, ties broken by simple regret) chose beta = 0.5
      nats: cumulative 19.0 (standard error 0.6) / 23.5, simple 0.6 %; beta = 1: 20.7 /
      24.4, 0.3 %; 2: 23.2 / 25.9; 3: 25.3 / 29.4; 4: 27.6 / 31.6; 6: 33.7 / 35.2; 8: 36.2 /
      39.4; the sqrt(t) rule above on the same 20 seeds: 23.8 / 29.9, 0.6 %. As 0.5 was the
      grid's end the grid was extended below it: beta = 0.25 gave 18.4 / 26.6, 0.7 %, tied
      with 0.5 (paired difference -0.63, standard error 0.64, so the two are equal within
      the seeds' noise) and losing the tie on simple regret; 0.125 gave 19.1 / 26.5, 4.0 %.
      At beta = 0.5, B = 1 gave 24.9 / 24.5, 1.2 %; B = 10 gave 18.1 / 26.2, 0.1 % (lower
      contextual, higher static regret than B = 3); lengthscale 0.2 gave 19.9 / 22.4, 0.1 %,
      0.5 gave 21.8 / 26.8, 1.4 %. B and the lengthscale keep the sqrt(t) sweep's values.
    """

    #: RKHS norm bound of the utility, in logit units (the likelihood's scale). Measured
    #: choice; Xu et al. (2024) treat B as a known prior bound.
    B: float = 3.0
    #: Confidence-set width in nats: beta(t) = beta0 at every t with the default constant
    #: growth (the paper's one beta, a measured value), beta(t) = beta0 * sqrt(t + 1) with
    #: ``beta_growth="sqrt"``; t = number of comparisons so far.
    beta0: float = 0.5
    #: "constant": beta(t) = beta0, the one fixed beta of the paper's Algorithm 1 (the
    #: default); "sqrt": beta(t) = beta0 * sqrt(t + 1), the variant reported beside it
    #: (notebook 04).
    beta_growth: str = "constant"
    #: "se" (squared exponential) or "matern52".
    kernel: str = "se"
    #: Lengthscales of (theta1, theta2, z) in scaled [0, 1] units (static PBO uses the first
    #: two). Measured choice.
    lengthscales: tuple[float, float, float] = (0.3, 0.3, 0.3)
    #: Grid points per theta axis for the grid search of Algorithm 1 (20 x 20 = 400).
    grid_size: int = PBO_GRID_SIZE
    #: First parameter theta_0 (EUR/kWh, deg C); None draws it uniformly from Theta with the
    #: tuner's seed (the paper: "different random initializations", Sec. 5.2).
    theta0: tuple[float, float] | None = None
    #: Theta, (theta1 EUR/kWh, theta2 deg C) bounds (paper, Sec. 4.2): a run's one Theta,
    #: which the run hands to its MPC too (:meth:`cpbo_lite.tuning.RunConfig.controller`).
    theta_bounds: ThetaBounds = THETA_BOUNDS
    #: Context range, daily mean outdoor temperature in deg C (paper, Sec. 4.2).
    context_bounds: tuple[float, float] = CONTEXT_BOUNDS_C
    #: Kernel-diagonal jitter (dimensionless).
    jitter: float = DEFAULT_JITTER

    def __post_init__(self) -> None:
        if not (np.isfinite(self.B) and self.B > 0):
            raise ValueError(f"B must be finite and > 0, got {self.B}")
        if not (np.isfinite(self.beta0) and self.beta0 > 0):
            raise ValueError(f"beta0 must be finite and > 0, got {self.beta0}")
        if self.beta_growth not in BETA_GROWTHS:
            raise ValueError(f"beta_growth must be one of {BETA_GROWTHS}, got {self.beta_growth!r}")
        if self.kernel not in KERNELS:
            raise ValueError(f"kernel must be one of {KERNELS}, got {self.kernel!r}")
        ls = np.asarray(self.lengthscales, dtype=float)
        if ls.shape != (3,) or not np.all(np.isfinite(ls) & (ls > 0)):
            raise ValueError(f"lengthscales must be 3 positive numbers, got {self.lengthscales}")
        if not (isinstance(self.grid_size, int) and 2 <= self.grid_size <= 200):
            raise ValueError(f"grid_size must be an integer in [2, 200], got {self.grid_size}")
        object.__setattr__(self, "theta_bounds", check_theta_bounds(self.theta_bounds))
        lo, hi = self.context_bounds
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ValueError(f"context_bounds must be finite with lower < upper, got {(lo, hi)}")
        if self.theta0 is not None:
            check_theta(self.theta0, self.theta_bounds, name="theta0")
        if not (np.isfinite(self.jitter) and self.jitter >= 0):
            raise ValueError(f"jitter must be finite and >= 0, got {self.jitter}")

    def beta(self, t: int) -> float:
        """Confidence-set width (nats) after ``t`` comparisons."""
        if self.beta_growth == "constant":
            return float(self.beta0)
        return self.beta0 * float(np.sqrt(t + 1))


@dataclass(frozen=True)
class Day:
    """One day of the chain: the parameter used, the context, and the comparison with the
    day before (``q = 1``: this day preferred; ``None`` on the first day)."""

    theta: tuple[float, float]
    z: float
    q: int | None


@dataclass(frozen=True, eq=False)
class _Model:
    """The MLE model of the first ``n`` days: scaled points ``X``, preferences ``q``, kernel
    matrix ``K``, its whitened problem, the MLE ``alpha`` and its log-likelihood [nats]."""

    n: int
    X: np.ndarray
    q: np.ndarray
    K: np.ndarray
    wp: Whitened
    alpha: np.ndarray
    loglik: float


class PreferenceTuner:
    """Algorithm 1: propose theta_t at context z_t, observe q_t, repeat.

    Call order: ``propose(z_0)`` (returns theta_0; the first day has no comparison), then
    for every later day ``propose(z_t)`` followed, once the day is over, by ``observe(q_t)``.
    ``contextual=False`` is static PBO (x = theta only; z is recorded but ignored). All
    state is the observation history, so the tuner pickles small; random choices (theta_0
    when not given, ties in the grid search) are drawn from
    ``numpy.random.default_rng([seed, day])``.
    """

    def __init__(self, settings: PBOSettings, *, contextual: bool, seed: int) -> None:
        if not isinstance(settings, PBOSettings):
            raise TypeError("settings must be a PBOSettings")
        self.settings, self.contextual, self.seed = settings, bool(contextual), int(seed)
        self._days: list[Day] = []
        self._model: _Model | None = None

    def __repr__(self) -> str:
        return (f"PreferenceTuner(contextual={self.contextual}, seed={self.seed}, "
                f"days={len(self._days)}, settings={self.settings})")

    # -- history -------------------------------------------------------------------------
    @property
    def history(self) -> tuple[Day, ...]:
        """The days so far: (theta, z, q) with q None on the first day (and on a pending day)."""
        return tuple(self._days)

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
    def _mle(self) -> _Model:
        """The MLE model of the days compared so far (recomputed after each comparison)."""
        n = 1 + self.n_comparisons
        if self._model is None or self._model.n != n:
            X, q = self._visited()
            K = self._k(X, X)
            wp = Whitened(K, q, self.settings.jitter)
            alpha, ll = mle_alpha(wp, self.settings.B)
            self._model = _Model(n=n, X=X, q=q, K=K, wp=wp, alpha=alpha, loglik=ll)
        return self._model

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

    def _optimistic_grid(self, z: float, prune: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Values on the grid (exact where ``solved``, else, with ``prune``, upper bounds below
        the maximum; tests compare with ``prune=False``, every value exact)."""
        m = self._mle()
        C = self._scale(self.theta_grid(), z)
        return solve_candidates(
            m.wp, m.K, self._k(C, m.X), np.ones(len(C)), m.q, self.settings.B,
            self.settings.beta(self.n_comparisons), m.alpha, m.loglik,
            jitter=self.settings.jitter, prune=prune, caller="propose", stacklevel=4,
        )  # fmt: skip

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
        m = self._mle()
        kx = self._k(self._scale(np.atleast_2d(theta), z), m.X)
        return kx @ solve_triangular(m.wp.L.T, m.alpha, lower=False)

    def best(self, z: float) -> np.ndarray:
        """theta* = the grid maximiser of the MLE model at context z (first day: theta_0)."""
        if self.n_comparisons == 0:
            if not self._days:
                raise RuntimeError("no data yet")
            return np.array(self._days[0].theta)
        grid = self.theta_grid()
        return grid[int(np.argmax(self.utility(grid, self._check_z(z))))]
