"""A toy problem for contextual preferential BO that a reader can see whole (notebook 00).

One tuning parameter ``theta`` and one context ``z``, both in [0, 1] (the scaled units the
kernels work in), and a known utility whose optimum moves with the context,

    J(theta, z) = -CURVATURE (theta - theta*(z))^2,   theta*(z) = 0.2 + 0.6 z,

so the best value is 0 at every context and the regret of a day is ``-J``. The occupant's
answers are noiseless, ``q_t = 1`` iff ``J(theta_t, z_t) >= J(theta_{t-1}, z_{t-1})``.

Everything the paper's Sec. 3 computes is computed here by the package's own solvers
(:func:`cpbo_lite.pbo.mle`, :func:`cpbo_lite.pbo.optimistic_improvement`) on kernel matrices
from :func:`cpbo_lite.kernels.kernel_matrix`: the maximum-likelihood utility, the optimistic
and pessimistic improvements over the confidence set, and Algorithm 1 itself, for contextual
PBO (inputs ``x = (theta, z)``) and static PBO (``x = theta``). The building's tuner
(:class:`cpbo_lite.pbo.PreferenceTuner`) runs the same steps with a two-dimensional theta.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from . import dispatch
from .kernels import kernel_matrix
from .pbo import PBOSettings, mle, optimistic_improvement

#: The toy utility: curvature in theta and the optimum's line theta*(z).
CURVATURE: float = 4.0
OPTIMUM_AT_Z0: float = 0.2
OPTIMUM_SLOPE: float = 0.6

_PBO_DEFAULTS = PBOSettings()


def best_theta(z: np.ndarray | float) -> np.ndarray:
    """theta*(z), the maximiser of the toy utility at context z."""
    return OPTIMUM_AT_Z0 + OPTIMUM_SLOPE * np.asarray(z, dtype=float)


def utility(theta: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
    """J(theta, z) of the toy problem (unitless; broadcasts theta against z)."""
    theta, z = np.asarray(theta, dtype=float), np.asarray(z, dtype=float)
    return -CURVATURE * (theta - best_theta(z)) ** 2


def regret(theta: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
    """max over theta of J(., z) minus J(theta, z): what a day at theta loses at context z."""
    return utility(best_theta(z), z) - utility(theta, z)


def best_fixed_theta(z: np.ndarray) -> float:
    """The best constant theta in hindsight over the days' contexts ``z``: the theta in
    [0, 1] that minimises the summed regret ``sum_t CURVATURE (theta - theta*(z_t))^2``,
    i.e. the mean of ``theta*(z_t)`` (clipped to [0, 1]). No tuner that keeps one theta for
    every day can lose less over these days."""
    z = np.asarray(z, dtype=float).reshape(-1)
    if z.size == 0:
        raise ValueError("z must hold the contexts of at least one day")
    return float(np.clip(best_theta(z).mean(), 0.0, 1.0))


def answers(theta: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Noiseless answers of the chain: q_i = 1 iff day i is at least as good as day i - 1."""
    u = utility(theta, z)
    return (u[1:] >= u[:-1]).astype(float)


def contexts(n_days: int, seed: int) -> np.ndarray:
    """The days' contexts: uniform on [0, 1], drawn from ``default_rng([seed, 1])``."""
    if not (isinstance(n_days, int | np.integer) and n_days >= 1):
        raise ValueError(f"n_days must be an integer >= 1, got {n_days!r}")
    return np.random.default_rng([int(seed), 1]).random(int(n_days))


@dataclass(frozen=True, kw_only=True)
class ToySettings:
    """Settings of (contextual) PBO on the toy problem.

    ``B``, ``beta0``, ``kernel`` and ``jitter`` default to the building tuner's
    (:class:`cpbo_lite.pbo.PBOSettings`), whose rule also sets the confidence-set width
    (by default one constant ``beta = beta0`` nats, the paper's Algorithm 1).
    ``lengthscales`` are those of (theta, z), by default the tuner's (theta2, z) ones; static
    PBO uses the first.
    """

    #: RKHS norm bound of the utility model (logit units).
    B: float = _PBO_DEFAULTS.B
    #: Confidence-set width (nats): the constant beta of the default rule.
    beta0: float = _PBO_DEFAULTS.beta0
    #: Lengthscales of (theta, z), in the [0, 1] units of both.
    lengthscales: tuple[float, float] = (
        _PBO_DEFAULTS.lengthscales[1],
        _PBO_DEFAULTS.lengthscales[2],
    )
    #: "se" or "matern52".
    kernel: str = _PBO_DEFAULTS.kernel
    #: Grid points on theta in [0, 1] searched by Algorithm 1's line 2.
    grid_size: int = 21
    #: Kernel-diagonal jitter (dimensionless).
    jitter: float = _PBO_DEFAULTS.jitter

    def __post_init__(self) -> None:
        ls = np.asarray(self.lengthscales, dtype=float)
        if ls.shape != (2,) or not np.all(np.isfinite(ls) & (ls > 0)):
            raise ValueError(
                f"lengthscales must be 2 positive numbers (theta, z), got {self.lengthscales}"
            )
        if not (isinstance(self.grid_size, int) and 3 <= self.grid_size <= 2001):
            raise ValueError(f"grid_size must be an integer in [3, 2001], got {self.grid_size}")
        self.pbo_settings()  # checks B, beta0, kernel and jitter, naming the parameter

    def pbo_settings(self) -> PBOSettings:
        """The same choices as the building tuner's settings (which own the beta rule)."""
        lt, lz = self.lengthscales
        return PBOSettings(B=self.B, beta0=self.beta0, kernel=self.kernel,
                           lengthscales=(lt, lt, lz), jitter=self.jitter)  # fmt: skip

    def grid(self) -> np.ndarray:
        """The theta grid of Algorithm 1's line 2."""
        return np.linspace(0.0, 1.0, self.grid_size)


def _inputs(theta: np.ndarray, z: np.ndarray | float, contextual: bool) -> np.ndarray:
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    if not contextual:
        return theta[:, None]
    return np.column_stack([theta, np.broadcast_to(np.asarray(z, dtype=float), theta.shape)])


@dataclass(frozen=True)
class Fit:
    """The data of the first days and what Sec. 3 computes from them.

    ``J`` are the maximum-likelihood utility values at the visited points and ``loglik``
    is ``l_t^MLE``; the methods evaluate the model and the confidence set at new points.
    """

    theta: np.ndarray
    z: np.ndarray
    q: np.ndarray
    settings: ToySettings
    contextual: bool
    K: np.ndarray
    J: np.ndarray
    loglik: float

    @property
    def beta(self) -> float:
        """The confidence-set width for this many comparisons (nats)."""
        return self.settings.pbo_settings().beta(len(self.q))

    def _k(self, theta: np.ndarray, z: np.ndarray | float) -> np.ndarray:
        X = _inputs(self.theta, self.z, self.contextual)
        ls = self.settings.lengthscales[: X.shape[1]]
        return kernel_matrix(_inputs(theta, z, self.contextual), X, ls, self.settings.kernel)

    def rkhs_norm_squared(self) -> float:
        """``J' (K + jitter I)^-1 J``, at most ``B^2``."""
        c = cho_factor(self.K + self.settings.jitter * np.eye(len(self.K)))
        return float(self.J @ cho_solve(c, self.J))

    def utility(self, theta: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
        """The MLE model by the representer theorem: ``k(x, X) (K + jitter I)^-1 J``."""
        c = cho_factor(self.K + self.settings.jitter * np.eye(len(self.K)))
        theta = np.asarray(theta, dtype=float)
        shape = np.broadcast_shapes(theta.shape, np.shape(z))
        t, zz = (np.broadcast_to(a, shape).ravel() for a in (theta, np.asarray(z, dtype=float)))
        out = self._k(t, zz) @ cho_solve(c, self.J)
        return out.reshape(shape)

    def band(self, theta: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Improvement over the last visited day at candidates ``(theta, z)``.

        Returns ``(pessimistic, mle, optimistic)``: the smallest and largest
        ``J(theta, z) - J(theta_{t-1}, z_{t-1})`` over the confidence set, and the MLE
        model's. The pessimistic value uses the set's symmetry: ``l(-J; q) = l(J; 1 - q)``
        and the ball is symmetric, so the minimum with answers ``q`` is minus the maximum
        with answers ``1 - q``.
        """
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        s = self.settings
        upper = self.optimistic(theta, z)
        lower = -optimistic_improvement(self.K, self._k(theta, z), np.ones(len(theta)),
                                        1.0 - self.q, s.B, self.beta, jitter=s.jitter)  # fmt: skip
        mid = self.utility(theta, z) - self.utility(self.theta[-1], self.z[-1])
        return lower, mid, upper

    def optimistic(self, theta: np.ndarray, z: float) -> np.ndarray:
        """Algorithm 1's acquisition at ``(theta, z)``: the optimistic improvement."""
        theta = np.atleast_1d(np.asarray(theta, dtype=float))
        s = self.settings
        return optimistic_improvement(self.K, self._k(theta, z), np.ones(len(theta)), self.q,
                                      s.B, self.beta, jitter=s.jitter)  # fmt: skip


def fit(
    theta: np.ndarray, z: np.ndarray, q: np.ndarray, settings: ToySettings, *, contextual: bool
) -> Fit:
    """The maximum-likelihood model of days ``theta, z`` with answers ``q`` (``len(q) ==
    len(theta) - 1``), with the kernel on ``(theta, z)`` (contextual) or ``theta`` (static)."""
    theta = np.asarray(theta, dtype=float).reshape(-1)
    z = np.asarray(z, dtype=float).reshape(-1)
    q = np.asarray(q, dtype=float).reshape(-1)
    if theta.shape != z.shape or theta.size < 1:
        raise ValueError(f"theta and z must be two equally long 1-d arrays, got {theta.shape}"
                         f" and {z.shape}")  # fmt: skip
    X = _inputs(theta, z, contextual)
    K = kernel_matrix(X, X, settings.lengthscales[: X.shape[1]], settings.kernel)
    J, ll = mle(K, q, settings.B, jitter=settings.jitter)
    return Fit(theta, z, q, settings, bool(contextual), K, J, ll)


def propose(f: Fit, z: float, rng: np.random.Generator) -> float:
    """Algorithm 1's line 2 on the grid: the theta of largest optimistic improvement at
    today's context ``z`` (ties broken by ``rng``)."""
    grid = f.settings.grid()
    v = f.optimistic(grid, z)
    ties = np.flatnonzero(v >= v.max() - 1e-9 * (1.0 + abs(v.max())))
    return float(grid[rng.choice(ties)])


@dataclass(frozen=True)
class Run:
    """One run of Algorithm 1 on the toy problem: per day theta, z, utility and regret."""

    theta: np.ndarray
    z: np.ndarray
    utility: np.ndarray
    regret: np.ndarray
    contextual: bool
    seed: int

    @property
    def cumulative_regret(self) -> np.ndarray:
        return np.cumsum(self.regret)


def run(
    settings: ToySettings,
    *,
    contextual: bool,
    seed: int,
    n_days: int,
) -> Run:
    """Algorithm 1 for ``n_days`` days on the contexts ``contexts(n_days, seed)``.

    Day 0 uses a theta uniform on [0, 1] from ``default_rng([seed, 0])`` (so both methods
    start from the same theta for a seed); day t >= 1 proposes at ``z_t`` from
    the model of days 0 .. t-1, then the noiseless answer ``q_t`` is recorded.
    """
    z = contexts(n_days, seed)
    theta = [float(np.random.default_rng([int(seed), 0]).random())]
    for t in range(1, n_days):
        f = fit(np.array(theta), z[:t], answers(np.array(theta), z[:t]), settings,
                contextual=contextual)  # fmt: skip
        theta.append(propose(f, z[t], np.random.default_rng([int(seed), t])))
    th = np.array(theta)
    return Run(th, z, utility(th, z), regret(th, z), bool(contextual), int(seed))


def _run_task(task: tuple[str, int], settings: ToySettings, n_days: int) -> Run:
    method, seed = task
    return run(settings, contextual=(method == "cpbo"), seed=seed, n_days=n_days)


def late_days(n_days: int) -> int:
    """The days of a run's last quarter (at least one), over which the late regret is taken."""
    return max(1, n_days // 4)


def compare(settings: ToySettings, *, seeds: Iterable[int], n_days: int,
            n_workers: int = 1) -> dict[str, object]:  # fmt: skip
    """Contextual PBO, static PBO and the best fixed theta over ``seeds``.

    The best fixed theta of a seed is :func:`best_fixed_theta` of its contexts (the same for
    both tuners): the best a tuner that ignores the context could do, known only in
    hindsight. The runs are computed by ``n_workers`` worker processes
    (:func:`cpbo_lite.dispatch.map_as_completed`; 1: in this process), with the same result.

    Returns
    -------
    For each of ``cpbo``, ``pbo`` and ``fixed``: ``cumulative_regret_<m>`` (mean over the
    seeds of the regret summed over the ``n_days``), its ``_per_seed`` values, and
    ``late_regret_<m>`` (mean regret per day over the last quarter of the days,
    :func:`late_days`) with its ``_per_seed`` values; ``fixed_theta_per_seed``; the ratio
    ``regret_ratio`` = cpbo / pbo of the cumulative regrets; ``runs`` (the tuners' runs per
    method, in the order of ``seeds``), ``n_days`` and ``seeds``.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must name at least one seed")
    tasks = [(m, s) for m in ("cpbo", "pbo") for s in seeds]
    done: dict[tuple[str, int], Run] = {}
    for i, r in dispatch.map_as_completed(partial(_run_task, settings=settings, n_days=n_days),
                                          tasks, n_workers=n_workers, progress=False):
        done[tasks[i]] = r
    runs = {m: [done[(m, s)] for s in seeds] for m in ("cpbo", "pbo")}
    tail = late_days(n_days)
    z = [r.z for r in runs["cpbo"]]
    fixed = [regret(best_fixed_theta(zs), zs) for zs in z]
    regrets = {**{m: [r.regret for r in rs] for m, rs in runs.items()}, "fixed": fixed}
    out: dict[str, object] = {"runs": runs, "n_days": n_days, "seeds": seeds,
                              "fixed_theta_per_seed": [best_fixed_theta(zs) for zs in z]}
    for m, rs in regrets.items():
        cum = np.array([r.sum() for r in rs])
        late = np.array([r[-tail:].mean() for r in rs])
        out[f"cumulative_regret_{m}"] = float(cum.mean())
        out[f"cumulative_regret_{m}_per_seed"] = cum.tolist()
        out[f"late_regret_{m}"] = float(late.mean())
        out[f"late_regret_{m}_per_seed"] = late.tolist()
    out["regret_ratio"] = out["cumulative_regret_cpbo"] / out["cumulative_regret_pbo"]
    return out


def findings(c: dict[str, object]) -> list[str]:
    """What a comparison (:func:`compare`) shows, in sentences chosen by its numbers: the
    cumulative and the last quarter's regret of contextual PBO, static PBO and the best fixed
    theta, and on how many seeds each comparison holds. Markdown bullets, one per line."""
    n, k = int(c["n_days"]), len(c["seeds"])  # type: ignore[arg-type]
    tail = late_days(n)

    def seeds_below(a: str, b: str, what: str) -> int:
        return sum(x < y for x, y in zip(c[f"{what}_{a}_per_seed"], c[f"{what}_{b}_per_seed"],
                                         strict=True))  # fmt: skip

    cum = {m: float(c[f"cumulative_regret_{m}"]) for m in ("cpbo", "pbo", "fixed")}
    late = {m: float(c[f"late_regret_{m}"]) for m in ("cpbo", "pbo", "fixed")}
    lines = [f"* Over {n} days and {k} seeds (mean over the seeds), the cumulative regret is "
             f"{cum['cpbo']:.2f} for contextual PBO, {cum['pbo']:.2f} for static PBO and "
             f"{cum['fixed']:.2f} for the best fixed θ in hindsight; in the last {tail} days "
             f"they lose {late['cpbo']:.3f}, {late['pbo']:.3f} and {late['fixed']:.3f} a day."]
    below = seeds_below("cpbo", "fixed", "late_regret")
    if late["cpbo"] < late["fixed"]:
        lines.append(f"* Contextual PBO ends below the best fixed θ: in the last {tail} days it "
                     f"loses {100 * late['cpbo'] / late['fixed']:.0f} % of what the best compromise "
                     f"loses a day (less on {below} of {k} seeds), so it proposes closer to "
                     "θ*(z_t) than any single θ can be. "
                     + (f"Over all {n} days it has lost less than the best fixed θ too."
                        if cum["cpbo"] < cum["fixed"] else
                        f"Over all {n} days it has not yet lost less than the best fixed θ: its "
                        "first days' exploration still costs more than it has gained since."))
    else:
        lines.append(f"* After {n} days contextual PBO still loses as much a day as the best "
                     f"fixed θ ({late['cpbo']:.3f} against {late['fixed']:.3f}; less on {below} "
                     f"of {k} seeds): this run is too short to show it learning θ*(z_t).")
    if late["pbo"] >= late["fixed"]:
        lines.append(f"* Static PBO stays above the best fixed θ ({late['pbo']:.3f} against "
                     f"{late['fixed']:.3f} a day in the last {tail} days): a tuner that ignores "
                     "the context cannot do better than the best compromise on average, and "
                     "this one, its answers confused by the moving optimum, does not reach it.")
    else:
        lines.append(f"* In the last {tail} days static PBO lost {late['pbo']:.3f} a day, "
                     f"less than the best fixed θ over the whole run ({late['fixed']:.3f}): "
                     "by chance of those days' contexts, since over the run no single θ does "
                     "better than the best fixed one.")
    return lines
