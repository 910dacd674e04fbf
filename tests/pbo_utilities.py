"""Synthetic utilities and a noiseless-preference loop for the PBO tests and benchmarks.

Shared by ``tests/test_pbo.py`` and ``benchmarks/bench_pbo.py`` (which puts this folder on
``sys.path``). Utilities are functions of theta = (theta1 [EUR/kWh], theta2 [degC]) rows,
scaled onto [0, 1]^2 over ``config.THETA_BOUNDS`` inside; their values are unitless.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from cpbo_lite.config import CONTEXT_BOUNDS_C, THETA_BOUNDS
from cpbo_lite.kernels import kernel_matrix
from cpbo_lite.pbo import PreferenceTuner

#: Lower and upper corners of Theta (theta1 [EUR/kWh], theta2 [degC]).
LO, HI = np.array(THETA_BOUNDS).T


def rkhs_utility(
    seed: int, ls: float = 0.3, n_centres: int = 8
) -> Callable[[np.ndarray], np.ndarray]:
    """A random element of the SE-kernel RKHS on scaled Theta (``n_centres`` centres with
    standard-normal weights, length scale ``ls`` in scaled units), seeded by ``seed``."""
    rng = np.random.default_rng(1000 + seed)
    centres, w = rng.random((n_centres, 2)), rng.standard_normal(n_centres)
    return lambda th: kernel_matrix((np.atleast_2d(th) - LO) / (HI - LO), centres, (ls, ls)) @ w


def context_utility(theta: np.ndarray, z: float) -> np.ndarray:
    """Optimum theta2 moves from 15 % to 85 % of its range as z [degC] goes over its range;
    the context also shifts the level (as weather shifts the daily cost). Max value 0.5 zs."""
    x = (np.atleast_2d(theta) - LO) / (HI - LO)
    zs = (z - CONTEXT_BOUNDS_C[0]) / (CONTEXT_BOUNDS_C[1] - CONTEXT_BOUNDS_C[0])
    return -4.0 * (x[:, 1] - (0.15 + 0.7 * zs)) ** 2 - (x[:, 0] - 0.3) ** 2 + 0.5 * zs


def run_days(
    tuner: PreferenceTuner, f: Callable[[np.ndarray, float], np.ndarray], zs: Sequence[float]
) -> list[float]:
    """Closed loop with noiseless preferences over the contexts ``zs`` [degC]: each day the
    tuner proposes, ``f(theta, z)`` is its utility, and from the second day on the answer is
    1 iff the utility did not fall. Returns the daily utilities."""
    out: list[float] = []
    for t, z in enumerate(zs):
        u = float(f(tuner.propose(z), z)[0])
        if t > 0:
            tuner.observe(int(u >= out[-1]))
        out.append(u)
    return out
