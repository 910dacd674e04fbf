"""Summaries of tuning runs for Figs. 4-6: cumulative sums, relative improvements, slopes.

All functions take the tidy per-day frames that :mod:`cpbo_lite.tuning` writes (one row per
run and day, with columns ``method``, ``occupant``, ``seed``, ``day``, ``cost_eur``,
``discomfort``, ...) and return plain numbers or frames, so notebooks only plot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from .config import THETA2_BOUNDS_C
from .occupants import ADAPTIVE_OFFSET_C

#: The per-day loss each occupant type minimises (-J): column of the per-day frame.
LOSS_COLUMN: dict[str, str] = {"energy": "cost_eur", "comfort": "discomfort"}


def _loss_column(occupant: str) -> str:
    if occupant not in LOSS_COLUMN:
        raise ValueError(f"occupant must be one of {tuple(LOSS_COLUMN)}, got {occupant!r}")
    return LOSS_COLUMN[occupant]


def loss_matrix(days: pd.DataFrame, occupant: str) -> pd.DataFrame:
    """Per-day loss -J_t as a (day x seed) table for one method's runs.

    Parameters
    ----------
    days : per-day rows of the runs of one method (columns ``day``, ``seed`` and the loss).
    occupant : "energy" (loss = cost [EUR]) or "comfort" (loss = discomfort d_t).
    """
    col = _loss_column(occupant)
    missing = {"day", "seed", col} - set(days.columns)
    if missing:
        raise ValueError(f"days lacks columns {sorted(missing)}")
    table = days.pivot_table(index="day", columns="seed", values=col, aggfunc="first")
    if table.isna().any().any():
        raise ValueError("runs cover different days; cannot stack them by day")
    return table.sort_index()


def cumulative_loss(days: pd.DataFrame, occupant: str) -> pd.DataFrame:
    """-R_t^sum = sum_{s<=t} -J_s per seed (day x seed) [EUR or discomfort units]."""
    return loss_matrix(days, occupant).cumsum()


def running_average_loss(days: pd.DataFrame, occupant: str) -> pd.DataFrame:
    """-R_t^ave = -R_t^sum / t per seed (day x seed)."""
    cum = cumulative_loss(days, occupant)
    t = np.arange(1, len(cum) + 1, dtype=float)
    return cum.div(t, axis=0)


def total_loss(days: pd.DataFrame, occupant: str) -> pd.Series:
    """-R_T^sum per seed (index: seed)."""
    return loss_matrix(days, occupant).sum(axis=0)


def relative_improvement_pct(baseline_total: float, totals: pd.Series | np.ndarray) -> np.ndarray:
    """Relative improvement of -R_T^sum over the baseline [%]: 100 (L_base - L) / L_base.

    Positive means the method's cumulative loss (cost or discomfort) is below the baseline's.
    """
    base = float(baseline_total)
    if not np.isfinite(base) or base <= 0:
        raise ValueError(f"baseline_total must be a positive finite loss, got {baseline_total}")
    vals = np.asarray(totals, dtype=float)
    return 100.0 * (base - vals) / base


def summarize_improvement(pct: np.ndarray) -> dict[str, float]:
    """Mean, median, min and max of per-seed improvements [%]."""
    v = np.asarray(pct, dtype=float)
    if v.size == 0:
        raise ValueError("no runs to summarise")
    return {
        "mean": float(np.mean(v)),
        "median": float(np.median(v)),
        "min": float(np.min(v)),
        "max": float(np.max(v)),
    }


def fitted_slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope dy/dx of a straight line through (x, y)."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape or x.size < 2:
        raise ValueError(f"need >= 2 paired points, got shapes {x.shape} and {y.shape}")
    if np.ptp(x) == 0:
        raise ValueError("x has no spread; the slope is undefined")
    return float(np.polyfit(x, y, 1)[0])


def mapping_slope(mapping: pd.DataFrame, *, column: str = "theta2") -> float:
    """Slope d theta2*/dz [C per C] fitted through every seed's predicted mapping.

    ``mapping`` has columns ``z`` and ``column`` (one row per seed and grid context).
    """
    return fitted_slope(mapping["z"].to_numpy(), mapping[column].to_numpy())


def contexts_seen(days: pd.DataFrame, method: str = "cpbo") -> tuple[float, float]:
    """(lowest, highest) day context z_t [C] over the runs of ``method``: where the learned
    model has data (outside it, it extrapolates)."""
    z = days.loc[days["method"] == method, "z_c"]
    if z.empty:
        raise ValueError(f"no runs of method {method!r}")
    return float(z.min()), float(z.max())


def narrow_contexts(z: np.ndarray | pd.Series, z_range: tuple[float, float]) -> bool:
    """Whether fewer than two distinct grid contexts ``z`` lie inside ``z_range`` (both ends
    included): the contexts seen span less than one step of the grid, so no slope can be
    fitted over the grid contexts inside them alone."""
    zz = np.asarray(z, dtype=float)
    lo, hi = z_range
    return np.unique(zz[(zz >= lo) & (zz <= hi)]).size < 2


def context_window(z: np.ndarray | pd.Series, z_range: tuple[float, float]) -> np.ndarray:
    """Mask of the grid contexts ``z`` over which quantities over the contexts seen
    ``z_range`` (e.g. :func:`contexts_seen`) are taken: those inside it, both ends included;
    when that is fewer than two distinct grid contexts (:func:`narrow_contexts`), the
    consecutive grid contexts that bracket it (at least two, where the grid has two)."""
    zz = np.asarray(z, dtype=float)
    lo, hi = z_range
    inside = (zz >= lo) & (zz <= hi)
    grid = np.unique(zz)
    if not narrow_contexts(zz, z_range) or grid.size < 2:
        return inside
    i = int(np.clip(np.searchsorted(grid, lo, side="right") - 1, 0, grid.size - 2))
    j = int(min(max(np.searchsorted(grid, hi, side="left"), i + 1), grid.size - 1))
    return (zz >= grid[i]) & (zz <= grid[j])


def slope_over_contexts(
    mapping: pd.DataFrame, z_range: tuple[float, float], *, column: str = "theta2"
) -> float:
    """Slope d theta*/dz [C per C] through every seed's predicted mapping at the grid contexts
    of :func:`context_window` over ``z_range``, e.g. :func:`contexts_seen`: those inside it
    (both ends included), or the two that bracket a range narrower than the grid's step."""
    return mapping_slope(mapping[context_window(mapping["z"], z_range)], column=column)


def theta2_target_c(z_c: float | np.ndarray | pd.Series) -> np.ndarray | pd.Series:
    """The comfort occupant's preferred daytime mean indoor temperature z + 20 C, clipped to
    Theta's theta2 range [C]: the theta2 that tracks the adaptive term's target."""
    return np.clip(z_c + ADAPTIVE_OFFSET_C, *THETA2_BOUNDS_C)


def theta2_tracking_error(days: pd.DataFrame, occupant: str = "comfort") -> pd.Series:
    """Mean |theta2_t - target(z_t)| [C] per tuned method over the second half of the days
    (:func:`theta2_target_c`; the first half is left out as the tuners' exploration)."""
    tuned = days[(days["method"] != "baseline") & (days["occupant"] == occupant)]
    if tuned.empty:
        raise ValueError(f"no tuned runs for occupant {occupant!r}")
    late = tuned[tuned["day"] >= tuned["day"].min() + tuned["day"].nunique() // 2]
    err = (late["theta2"] - theta2_target_c(late["z_c"])).abs()
    return late.assign(err=err).groupby("method")["err"].mean()


def seeds_worse_than_baseline(
    improvement: pd.DataFrame, methods: Sequence[str] = ("pbo", "cpbo")
) -> dict[str, int]:
    """Per method, the number of seeds whose improvement over the baseline is negative
    (``improvement`` from :func:`improvement_table`)."""
    return {m: int((improvement.loc[improvement["method"] == m, "improvement_pct"] < 0).sum())
            for m in methods}  # fmt: skip


def _select(days: pd.DataFrame, method: str, occupant: str) -> pd.DataFrame:
    """Rows of one method; the baseline's rows serve every occupant."""
    if method == "baseline":
        sel = days[days["method"] == "baseline"]
    else:
        sel = days[(days["method"] == method) & (days["occupant"] == occupant)]
    if sel.empty:
        raise ValueError(f"no runs of method {method!r} for occupant {occupant!r}")
    return sel


def improvement_table(
    days: pd.DataFrame, occupant: str, methods: tuple[str, ...] = ("pbo", "cpbo")
) -> pd.DataFrame:
    """Per method and seed: -R_T^sum and its improvement over the baseline [%].

    ``days`` holds the stacked per-day rows of the baseline run and the tuned runs (one
    baseline run; the tuned runs must cover the same days).
    """
    base = total_loss(_select(days, "baseline", occupant), occupant)
    if len(base) != 1:
        raise ValueError(f"expected one baseline run, got {len(base)}")
    base_total = float(base.iloc[0])
    base_days = set(_select(days, "baseline", occupant)["day"])
    rows = []
    for m in methods:
        sel = _select(days, m, occupant)
        if set(sel["day"]) != base_days:
            raise ValueError(f"method {m!r} covers other days than the baseline")
        tot = total_loss(sel, occupant)
        imp = relative_improvement_pct(base_total, tot)
        for seed, t, i in zip(tot.index, tot.to_numpy(), imp, strict=True):
            rows.append({"method": m, "seed": int(seed), "total": float(t),
                         "baseline_total": base_total, "improvement_pct": float(i)})
    return pd.DataFrame(rows)


def spread(table: pd.DataFrame) -> pd.DataFrame:
    """Mean, min, max and quartiles across the columns (seeds) of a (row x seed) table."""
    return pd.DataFrame({"mean": table.mean(axis=1), "min": table.min(axis=1),
                         "max": table.max(axis=1), "q25": table.quantile(0.25, axis=1),
                         "q75": table.quantile(0.75, axis=1)})  # fmt: skip
