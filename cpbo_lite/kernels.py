"""Stationary kernels on inputs scaled to the unit box, bounded by one (paper, Sec. 3).

Both kernels satisfy ``k(x, x) = 1``, the uniform bound the paper assumes, and take one
lengthscale per input dimension (in the scaled [0, 1] units).
"""

from __future__ import annotations

import numpy as np

KERNELS: tuple[str, ...] = ("se", "matern52")


def _scaled_distance(x1: np.ndarray, x2: np.ndarray, lengthscales: np.ndarray) -> np.ndarray:
    """Euclidean distance between rows of ``x1`` and ``x2`` after dividing by the lengthscales."""
    d = (x1[:, None, :] - x2[None, :, :]) / lengthscales
    return np.sqrt(np.einsum("ijk,ijk->ij", d, d))


def kernel_matrix(
    x1: np.ndarray, x2: np.ndarray, lengthscales: np.ndarray | tuple[float, ...], kind: str = "se"
) -> np.ndarray:
    """Kernel matrix ``k(x1_i, x2_j)``.

    Parameters
    ----------
    x1, x2
        Points, shapes (n1, d) and (n2, d), in scaled units.
    lengthscales
        One positive lengthscale per input dimension (scaled units), shape (d,).
    kind
        ``"se"`` (squared exponential) or ``"matern52"`` (Matérn, nu = 5/2).

    Returns
    -------
    ndarray, shape (n1, n2), entries in (0, 1].
    """
    x1 = np.atleast_2d(np.asarray(x1, dtype=float))
    x2 = np.atleast_2d(np.asarray(x2, dtype=float))
    ls = np.asarray(lengthscales, dtype=float).reshape(-1)
    if x1.shape[1] != x2.shape[1] or ls.shape[0] != x1.shape[1]:
        raise ValueError(
            f"lengthscales must have one entry per input dimension: got {ls.shape[0]} for "
            f"inputs of dimension {x1.shape[1]} and {x2.shape[1]}"
        )
    if not np.all(np.isfinite(ls) & (ls > 0)):
        raise ValueError(f"lengthscales must be finite and > 0, got {ls}")
    r = _scaled_distance(x1, x2, ls)
    if kind == "se":
        return np.exp(-0.5 * r**2)
    if kind == "matern52":
        s5r = np.sqrt(5.0) * r
        return (1.0 + s5r + s5r**2 / 3.0) * np.exp(-s5r)
    raise ValueError(f"kernel kind must be one of {KERNELS}, got {kind!r}")
