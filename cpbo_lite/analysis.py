"""Summaries of tuning runs for Figs. 4-6: cumulative sums, relative improvements, slopes.

All functions take the tidy per-day frames that :mod:`cpbo_lite.tuning` writes (one row per
run and day, with columns ``method``, ``occupant``, ``seed``, ``protocol``, ``day``,
``occupied``, ``cost_eur``, ``discomfort``, ...) and return plain numbers or frames, so
notebooks only plot. The numbers each notebook records are assembled here too
(:func:`energy_numbers`, :func:`comfort_numbers`, :func:`mapping_numbers`,
:func:`online_week_numbers`, :func:`exploration_numbers`).

Which days count: the energy occupant's cost counts every calendar day (the building runs
and is paid for every day); the comfort occupant's discomfort only the occupied days of the
run's protocol (it is not defined on a day nobody is present). Spread over seeds, in every
figure of Secs. 5.1-5.2 (:data:`SPREAD_TEXT`): the median over seeds and the interquartile
range (25-75 %), the box of Fig. 5's box plot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from . import config
from .occupants import theta2_target_c
from .schedule import (
    cheapest_daytime_price,
    effective_daytime_lower_c,
    high_price_mask,
    occupied_day,
    theta2_acts,
    weekday_mask,
)

#: The per-day loss each occupant type minimises (-J): column of the per-day frame.
LOSS_COLUMN: dict[str, str] = {"energy": "cost_eur", "comfort": "discomfort"}
#: The spread over seeds every figure of Secs. 5.1-5.2 shows: the centre line and the band
#: (columns of :func:`spread`), and the words a caption uses for them.
SPREAD_CENTRE: str = "median"
SPREAD_BAND: tuple[str, str] = ("q25", "q75")
SPREAD_TEXT: str = "line: median over seeds; band: interquartile range (25-75 %) over seeds"


def _loss_column(occupant: str) -> str:
    if occupant not in LOSS_COLUMN:
        raise ValueError(f"occupant must be one of {tuple(LOSS_COLUMN)}, got {occupant!r}")
    return LOSS_COLUMN[occupant]


def scored_days(days: pd.DataFrame, occupant: str) -> pd.DataFrame:
    """The rows whose loss counts for ``occupant``: every day for "energy" (costs count
    every calendar day), the occupied days (column ``occupied``) for "comfort"."""
    _loss_column(occupant)
    if occupant == "comfort" and "occupied" in days.columns:
        return days[days["occupied"].astype(bool)]
    return days


def loss_matrix(days: pd.DataFrame, occupant: str) -> pd.DataFrame:
    """Per-day loss -J_t as a (day x seed) table for one method's runs, over the days that
    count for the occupant (:func:`scored_days`).

    Parameters
    ----------
    days : per-day rows of the runs of one method (columns ``day``, ``seed`` and the loss).
    occupant : "energy" (loss = cost [EUR]) or "comfort" (loss = discomfort d_t).
    """
    col = _loss_column(occupant)
    missing = {"day", "seed", col} - set(days.columns)
    if missing:
        raise ValueError(f"days lacks columns {sorted(missing)}")
    days = scored_days(days, occupant)
    table = days.pivot_table(index="day", columns="seed", values=col, aggfunc="first",
                             dropna=False)  # fmt: skip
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
    """Mean, median, min and max of per-seed improvements [%], and the standard error of the
    mean over the seeds (``sem``: sample standard deviation / sqrt(n); NaN for one seed)."""
    v = np.asarray(pct, dtype=float)
    if v.size == 0:
        raise ValueError("no runs to summarise")
    return {
        "mean": float(np.mean(v)),
        "median": float(np.median(v)),
        "min": float(np.min(v)),
        "max": float(np.max(v)),
        "sem": float(np.std(v, ddof=1) / np.sqrt(v.size)) if v.size > 1 else math.nan,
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


def contexts_seen(days: pd.DataFrame, method: str = "cpbo") -> tuple[float, float]:
    """(lowest, highest) day context z_t [C] over the days the tuners of ``method`` proposed
    for (a theta is recorded): where the learned model has data (outside it, it
    extrapolates)."""
    sel = days["method"] == method
    if "theta1" in days.columns:
        sel &= days["theta1"].notna()
    z = days.loc[sel, "z_c"]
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


def theta2_tracking_error(days: pd.DataFrame, occupant: str = "comfort") -> pd.Series:
    """Mean |theta2_t - target(z_t)| [C] per tuned method over the second half of the days
    (:func:`cpbo_lite.occupants.theta2_target_c`; the first half is left out as the tuners' exploration)."""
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
    base_days = set(scored_days(_select(days, "baseline", occupant), occupant)["day"])
    rows = []
    for m in methods:
        sel = _select(days, m, occupant)
        if set(scored_days(sel, occupant)["day"]) != base_days:
            raise ValueError(f"method {m!r} covers other days than the baseline")
        tot = total_loss(sel, occupant)
        imp = relative_improvement_pct(base_total, tot)
        for seed, t, i in zip(tot.index, tot.to_numpy(), imp, strict=True):
            rows.append({"method": m, "seed": int(seed), "total": float(t),
                         "baseline_total": base_total, "improvement_pct": float(i)})
    return pd.DataFrame(rows)


def spread(table: pd.DataFrame) -> pd.DataFrame:
    """Mean, median, min, max and quartiles across the columns (seeds) of a (row x seed)
    table (the figures draw :data:`SPREAD_CENTRE` and :data:`SPREAD_BAND`)."""
    return pd.DataFrame({"mean": table.mean(axis=1), "median": table.median(axis=1),
                         "min": table.min(axis=1), "max": table.max(axis=1),
                         "q25": table.quantile(0.25, axis=1),
                         "q75": table.quantile(0.75, axis=1)})  # fmt: skip


# --------------------------------------------------------------------------------------
# where theta2 acts (Fig. 6, Fig. 3b): cpbo_lite.schedule.theta2_acts
# --------------------------------------------------------------------------------------
def active_mapping(
    mapping: pd.DataFrame, cheapest_eur_per_kwh: float | None = None
) -> pd.DataFrame:
    """``mapping`` (columns ``z``, ``theta1``, ``theta2``, ...) with ``active`` (theta2* acts:
    theta1* at least the cheapest daytime price), ``effective_lower_c``
    (:func:`cpbo_lite.schedule.effective_daytime_lower_c`) and ``theta2_active`` (theta2*
    where it acts, NaN where it is inert)."""
    m = mapping.copy()
    m["active"] = theta2_acts(m["theta1"], cheapest_eur_per_kwh)
    m["effective_lower_c"] = effective_daytime_lower_c(m["theta1"], m["theta2"],
                                                       cheapest_eur_per_kwh)  # fmt: skip
    m["theta2_active"] = m["theta2"].where(m["active"])
    return m


def _active_window(
    mapping: pd.DataFrame, z_range: tuple[float, float] | None, cheapest_eur_per_kwh: float | None
) -> pd.DataFrame:
    """:func:`active_mapping` at the grid contexts of :func:`context_window` over ``z_range``
    (None: all): the points :func:`active_slope`, :func:`active_line` and
    :func:`active_share` take."""
    m = active_mapping(mapping, cheapest_eur_per_kwh)
    return m if z_range is None else m[context_window(m["z"], z_range)]


def active_slope(
    mapping: pd.DataFrame,
    z_range: tuple[float, float] | None = None,
    cheapest_eur_per_kwh: float | None = None,
) -> tuple[float, str]:
    """(slope d theta2*/dz [C per C], reason) fitted through the mapping points where theta2*
    acts (:func:`cpbo_lite.schedule.theta2_acts`), every seed pooled, at the grid contexts of
    :func:`context_window` over ``z_range`` (None: all). NaN with the reason when fewer than
    two active points or no spread in z; the reason is "" when the slope is defined."""
    m = _active_window(mapping, z_range, cheapest_eur_per_kwh)
    act = m[m["active"]]
    if len(act) < 2:
        return math.nan, (f"{len(act)} of {len(m)} mapping points have theta2 acting "
                          "(theta1* >= the cheapest daytime price); a slope needs 2")  # fmt: skip
    if np.ptp(act["z"].to_numpy(float)) == 0:
        return math.nan, "the active mapping points share one context z; no slope"
    return fitted_slope(act["z"].to_numpy(), act["theta2"].to_numpy()), ""


def active_share(
    mapping: pd.DataFrame,
    z_range: tuple[float, float] | None = None,
    cheapest_eur_per_kwh: float | None = None,
) -> float:
    """Share of mapping points (every seed, the grid contexts of :func:`context_window` over
    ``z_range``; None: all) where theta2* acts, in [0, 1] (NaN without points)."""
    m = _active_window(mapping, z_range, cheapest_eur_per_kwh)
    return float(m["active"].mean()) if len(m) else math.nan


def mapping_curves(
    mapping: pd.DataFrame, cheapest_eur_per_kwh: float | None = None
) -> pd.DataFrame:
    """Per context z of one occupant's mapping (every seed): the spread over seeds of the
    effective daytime lower bound (:func:`spread` columns) and ``active_share``, the share of
    seeds whose theta2* acts there."""
    m = active_mapping(mapping, cheapest_eur_per_kwh)
    curves = spread(m.pivot_table(index="z", columns="seed", values="effective_lower_c"))
    curves["active_share"] = m.groupby("z")["active"].mean()
    return curves


# --------------------------------------------------------------------------------------
# the numbers each notebook records
# --------------------------------------------------------------------------------------
def _protocol(days: pd.DataFrame) -> str:
    """The one protocol of the runs in ``days`` (a ValueError when they mix protocols)."""
    if "protocol" not in days.columns:
        return config.DEFAULT_PROTOCOL
    found = sorted(set(days["protocol"]))
    if len(found) != 1:
        raise ValueError(f"the runs mix protocols {found}; summarise one protocol at a time")
    return str(found[0])


def running_average_trend(
    days: pd.DataFrame, occupant: str, method: str, *, skip_days: int = 7
) -> float:
    """Least-squares slope of the running-average loss -R_t^ave (mean over seeds) against
    the day [loss units per day], over the days after the first ``skip_days`` (the first
    days' average is a handful of days; all days when the run is that short). Negative: the
    running average decreases."""
    ave = running_average_loss(_select(days, method, occupant), occupant).mean(axis=1)
    if len(ave) > skip_days + 1:
        ave = ave.iloc[skip_days:]
    return fitted_slope(ave.index.to_numpy(float), ave.to_numpy(float))


def energy_numbers(days: pd.DataFrame, methods: tuple[str, ...] = ("pbo", "cpbo")) -> dict:
    """The energy occupant's headline numbers (Fig. 4, notebook 03) from the per-day rows of
    one protocol's baseline and tuned energy runs.

    Keys: ``cost_reduction_{m}_pct`` (mean over seeds of the reduction of the cumulative
    cost against the baseline [%]), ``_max_pct``, ``_min_pct``; ``cost_reduction_weekdays_
    {m}_pct`` / ``_weekends_`` (the same over the weekdays' or the weekends' costs only);
    ``running_average_decreases_{baseline,m}`` (1 when :func:`running_average_trend` < 0)
    and ``running_average_slope_{...}_eur_per_day``; ``theta_last_week_mean`` (theta over
    the last 7 days, days without a proposal left out); ``baseline_cost_eur``,
    ``mpc_solve_ms_median``, ``mpc_fallbacks``, ``n_seeds``, ``n_days``, ``protocol``.
    """
    days = days[(days["method"] == "baseline") | (days["occupant"] == "energy")]
    imp = improvement_table(days, "energy", methods)
    out: dict[str, Any] = {"protocol": _protocol(days)}
    for m in methods:
        s = summarize_improvement(imp.loc[imp["method"] == m, "improvement_pct"])
        out[f"cost_reduction_{m}_pct"] = s["mean"]
        out[f"cost_reduction_{m}_max_pct"] = s["max"]
        out[f"cost_reduction_{m}_min_pct"] = s["min"]
    weekday = weekday_mask(days["day"].to_numpy(float) * config.DAY_S)  # whatever the protocol
    for kind, sub in (("weekdays", days[weekday]), ("weekends", days[~weekday])):
        for m in methods:
            key = f"cost_reduction_{kind}_{m}_pct"
            if sub.empty:
                out[key] = math.nan
                continue
            part = improvement_table(sub, "energy", (m,))
            out[key] = float(part["improvement_pct"].mean())
    for m in ("baseline", *methods):
        slope = running_average_trend(days, "energy", m)
        out[f"running_average_slope_{m}_eur_per_day"] = slope
        out[f"running_average_decreases_{m}"] = int(slope < 0)
    tuned = days[days["method"] != "baseline"]
    last_week = tuned[tuned["day"] >= tuned["day"].max() - 6]
    out["theta_last_week_mean"] = last_week.groupby("method")[["theta1", "theta2"]].mean().to_dict()
    out["baseline_cost_eur"] = float(imp["baseline_total"].iloc[0])
    out["mpc_solve_ms_median"] = float(tuned["mpc_solve_ms_median"].median())
    out["mpc_fallbacks"] = int(tuned["mpc_fallbacks"].sum())
    out["n_seeds"] = int(tuned["seed"].nunique())
    out["n_days"] = int(tuned["day"].nunique())
    return out


def comfort_numbers(days: pd.DataFrame, methods: tuple[str, ...] = ("pbo", "cpbo")) -> dict:
    """The comfort occupant's headline numbers (Fig. 5, notebook 04) from the per-day rows
    of one protocol's baseline and tuned comfort runs; -R_T^sum sums the occupied days.

    Keys: ``improvement_{m}_{mean,median,min,max,sem}_pct``, ``seeds_worse_than_baseline``
    (static PBO's seeds with a negative improvement), ``seeds_worse_than_baseline_cpbo``,
    ``theta2_target_error_c`` (:func:`theta2_tracking_error`), ``baseline_discomfort_sum``,
    ``n_seeds``, ``n_days`` (calendar days), ``n_occupied_days``, ``protocol``.
    """
    days = days[(days["method"] == "baseline") | (days["occupant"] == "comfort")]
    imp = improvement_table(days, "comfort", methods)
    out: dict[str, Any] = {"protocol": _protocol(days)}
    for m in methods:
        s = summarize_improvement(imp.loc[imp["method"] == m, "improvement_pct"])
        out.update({f"improvement_{m}_{k}_pct": s[k]
                    for k in ("mean", "median", "min", "max", "sem")})  # fmt: skip
    worse = seeds_worse_than_baseline(imp, methods)
    out["seeds_worse_than_baseline"] = worse.get("pbo")
    out.update({f"seeds_worse_than_baseline_{m}": n for m, n in worse.items() if m != "pbo"})
    out["theta2_target_error_c"] = theta2_tracking_error(days, "comfort").to_dict()
    out["baseline_discomfort_sum"] = float(imp["baseline_total"].iloc[0])
    tuned = days[days["method"] != "baseline"]
    out["n_seeds"] = int(tuned["seed"].nunique())
    out["n_days"] = int(tuned["day"].nunique())
    out["n_occupied_days"] = int(scored_days(_select(days, "baseline", "comfort"),
                                             "comfort")["day"].nunique())  # fmt: skip
    return out


def mapping_numbers(days: pd.DataFrame, mapping: pd.DataFrame, method: str = "cpbo") -> dict:
    """Fig. 6's numbers (notebook 05) from one protocol's per-day rows and learned mappings
    theta*(z) (:func:`cpbo_lite.tuning.mapping_table`) of ``method``'s runs.

    Keys: ``theta2_slope_{occ}`` (:func:`active_slope` over the contexts seen, NaN with
    ``theta2_slope_{occ}_note`` saying why), ``theta2_slope_{occ}_full_range`` (over all of
    Z), ``theta2_active_share_{occ}`` (:func:`active_share` over the contexts seen) and its
    ``_full_range``, ``theta1_star_mean`` and ``theta1_star_active_share`` (per occupant,
    over the contexts seen), ``adaptive_target_slope`` (of z + 20 clipped to Theta over the
    contexts seen), ``z_seen_c``, ``cheapest_daytime_price_eur_per_kwh``, ``n_seeds``,
    ``n_days``, ``protocol``.
    """
    p_min = cheapest_daytime_price()
    seen = contexts_seen(days, method)
    maps = mapping[mapping["method"] == method]
    out: dict[str, Any] = {"protocol": _protocol(days), "z_seen_c": list(seen),
                           "cheapest_daytime_price_eur_per_kwh": p_min}  # fmt: skip
    t1_mean, t1_share = {}, {}
    for occ, g in maps.groupby("occupant"):
        slope, why = active_slope(g, seen, p_min)
        out[f"theta2_slope_{occ}"] = slope
        if why:
            out[f"theta2_slope_{occ}_note"] = why
        out[f"theta2_slope_{occ}_full_range"] = active_slope(g, None, p_min)[0]
        out[f"theta2_active_share_{occ}"] = active_share(g, seen, p_min)
        out[f"theta2_active_share_{occ}_full_range"] = active_share(g, None, p_min)
        in_seen = g[context_window(g["z"], seen)]
        t1_mean[occ] = float(in_seen["theta1"].mean())
        t1_share[occ] = float(theta2_acts(in_seen["theta1"], p_min).mean())
    out["theta1_star_mean"] = t1_mean
    out["theta1_star_active_share"] = t1_share
    zz = np.linspace(*config.CONTEXT_BOUNDS_C, 101)
    inside = context_window(zz, seen)
    out["adaptive_target_slope"] = (fitted_slope(zz[inside], theta2_target_c(zz)[inside])
                                    if inside.sum() >= 2 else math.nan)  # fmt: skip
    tuned = days[days["method"] == method]
    out["n_seeds"] = int(tuned["seed"].nunique())
    out["n_days"] = int(tuned["day"].nunique())
    return out


def week_threshold(
    steps: pd.DataFrame, theta1: float | pd.Series, protocol: str = config.DEFAULT_PROTOCOL
) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 3's price threshold per step of a step table and where it bites.

    Parameters
    ----------
    steps : step table (``time_s``, ``price``).
    theta1 : the threshold [EUR/kWh], one for the whole table or per day of the year (a
        Series; NaN on days without a proposal).
    protocol : the run's protocol; theta1 has no effect on a day without occupied hours.

    Returns
    -------
    (theta1 in force during each step, NaN on days it has no effect; whether the step's
    price is above it in the occupied hours, where the lower bound is then 20 C instead of
    theta2: :func:`cpbo_lite.schedule.high_price_mask`).
    """
    t = steps["time_s"].to_numpy(float)
    day = (t // config.DAY_S).astype(int)
    if isinstance(theta1, pd.Series):
        th = theta1.reindex(day).to_numpy(float)
    else:
        th = np.full(t.shape, float(theta1))
    th = np.where(occupied_day(day, protocol), th, np.nan)
    return th, high_price_mask(t, steps["price"].to_numpy(float), th, protocol)


def online_week(run_days: pd.DataFrame, start_day: int, n_days: int) -> pd.DataFrame:
    """Fig. 3b's days: one tuned run's rows from ``start_day`` for ``n_days`` days (those the
    run has), with theta, the day's cost, the answer q_t (NaN: none), ``occupied`` and the
    effective daytime lower bound (:func:`cpbo_lite.schedule.effective_daytime_lower_c`),
    indexed by day."""
    if run_days["seed"].nunique() != 1 or run_days["method"].nunique() != 1:
        raise ValueError("online_week takes the rows of one run")
    sel = run_days[run_days["day"].between(start_day, start_day + n_days - 1)]
    if sel.empty:
        raise ValueError(f"the run has no day in {start_day} .. {start_day + n_days - 1}")
    week = sel.set_index("day")[["theta1", "theta2", "cost_eur", "q", "occupied", "z_c"]].copy()
    week["effective_lower_c"] = effective_daytime_lower_c(week["theta1"], week["theta2"])
    return week


def online_week_numbers(week: pd.DataFrame, *, seed: int, start_day: int, protocol: str) -> dict:
    """The ``online_week`` section: ``seed``, ``start_day``, ``protocol`` and per day d
    ``theta1_d{d}``, ``theta2_d{d}``, ``cost_d{d}_eur``, ``q_d{d}`` (None: no answer),
    ``effective_lower_d{d}_c`` (None: no proposal) and ``occupied_d{d}`` (0/1)."""
    out: dict[str, Any] = {"seed": int(seed), "start_day": int(start_day), "protocol": protocol,
                           "days": [int(d) for d in week.index]}  # fmt: skip
    for d, r in week.iterrows():
        out[f"theta1_d{d}"] = float(r["theta1"])
        out[f"theta2_d{d}"] = float(r["theta2"])
        out[f"cost_d{d}_eur"] = float(r["cost_eur"])
        out[f"q_d{d}"] = None if not np.isfinite(r["q"]) else int(r["q"])
        out[f"effective_lower_d{d}_c"] = float(r["effective_lower_c"])
        out[f"occupied_d{d}"] = int(bool(r["occupied"]))
    return out


def active_line(
    mapping: pd.DataFrame, z_range: tuple[float, float], cheapest_eur_per_kwh: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 6's fitted line: the least-squares line through the points :func:`active_slope`
    fits over ``z_range`` (where theta2* acts, at the grid contexts of
    :func:`context_window`), evaluated at the range's two ends.

    Returns
    -------
    (z at the ends of ``z_range`` [C], theta2* on the line there [C]); defined where
    :func:`active_slope` gives a slope.
    """
    m = _active_window(mapping, z_range, cheapest_eur_per_kwh)
    act = m[m["active"]]
    z = np.asarray(z_range, dtype=float)
    return z, np.polyval(np.polyfit(act["z"], act["theta2"], 1), z)


#: The day of the paper's example of the answer (Sec. 5.1): q_45 = 1 after day 44 explored a
#: larger lower bound and cost more.
EXAMPLE_DAY: int = 45


def exploration_answers(days: pd.DataFrame) -> pd.DataFrame:
    """Each answer q_t of tuned runs beside the day it compared with, and whether it shows
    the paper's day-45 mechanism (Sec. 5.1).

    Parameters
    ----------
    days : per-day rows of tuned runs (``method``, ``seed``, ``day``, ``occupied``, ``q``,
        ``theta1``, ``theta2``, ``cost_eur``).

    Returns
    -------
    One row per answered day t (``q`` defined) of each run: ``method``, ``seed``, ``day``,
    ``previous_day`` (the previous occupied day, the one the occupant compared with: Friday
    for a Monday under the default protocol), ``q``, ``lower_c``/``previous_lower_c`` (the
    effective daytime lower bounds, :func:`cpbo_lite.schedule.effective_daytime_lower_c`)
    [degC], ``cost_eur``/``previous_cost_eur`` [EUR] and ``mechanism``: q_t = 1, the previous
    day's effective bound above day t's and its cost above day t's.
    """
    frames = []
    for _, run in days.groupby(["method", "seed"], sort=True):
        occ = run[run["occupied"].astype(bool)].sort_values("day")
        prev = occ.shift(1)
        out = pd.DataFrame({
            "method": occ["method"], "seed": occ["seed"], "day": occ["day"],
            "previous_day": prev["day"], "q": occ["q"],
            "lower_c": effective_daytime_lower_c(occ["theta1"], occ["theta2"]),
            "previous_lower_c": effective_daytime_lower_c(prev["theta1"], prev["theta2"]),
            "cost_eur": occ["cost_eur"], "previous_cost_eur": prev["cost_eur"],
        })  # fmt: skip
        frames.append(out[np.isfinite(out["q"].to_numpy(float))])
    if not frames:
        raise ValueError("days holds no run")
    out = pd.concat(frames, ignore_index=True)
    out["previous_day"] = out["previous_day"].astype(int)
    out["mechanism"] = ((out["q"] == 1) & (out["previous_lower_c"] > out["lower_c"])
                        & (out["previous_cost_eur"] > out["cost_eur"]))  # fmt: skip
    return out


def exploration_numbers(answers: pd.DataFrame, day: int = EXAMPLE_DAY) -> dict[str, Any]:
    """What notebook 03 records of :func:`exploration_answers` (one method's runs): how
    often the day-45 mechanism occurs over the seeds, and on ``day`` itself.

    Returns
    -------
    ``n_seeds``, ``answered_days`` (answers over all seeds), ``prefer_today_days`` (q = 1),
    ``mechanism_days``, ``seeds_with_mechanism`` (list), ``example_day``, and on that day:
    ``example_day_answered`` (seeds that answered it), ``example_day_prefer_today`` (seeds
    with q = 1) and ``example_day_seeds`` (seeds where it shows the mechanism).
    """
    if answers["method"].nunique() != 1:
        raise ValueError("exploration_numbers takes the answers of one method's runs")
    mech = answers[answers["mechanism"]]
    on_day = answers[answers["day"] == day]
    return {
        "n_seeds": int(answers["seed"].nunique()),
        "answered_days": len(answers),
        "prefer_today_days": int((answers["q"] == 1).sum()),
        "mechanism_days": len(mech),
        "seeds_with_mechanism": sorted(int(s) for s in mech["seed"].unique()),
        "example_day": int(day),
        "example_day_answered": int(on_day["seed"].nunique()),
        "example_day_prefer_today": int((on_day["q"] == 1).sum()),
        "example_day_seeds": sorted(int(s) for s in on_day.loc[on_day["mechanism"], "seed"]),
    }
