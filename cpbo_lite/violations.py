"""The MPC's temperature-bound violations over every day of the tuning runs, and their cause.

The paper's MPC (Sec. 4.1.2) softens its bounds with a slack weighted 1000 "to strongly
discourage constraint violations". A violation the MPC could avoid costs it 1000 per K and
step against a price of at most 0.1019 EUR/kWh per step of a fully open valve, so it plans
one only where its model sees no valve sequence that meets the bound: where the building
cannot be heated (or, above 26 degC, cooled) fast enough. This module measures, per day of a
run's stored step table (:data:`cpbo_lite.tuning.STORED_STEP_COLUMNS`), the violation of the
lower bound ``lower_c`` (the MPC's bound on each step's outcome ``y_next_c``) and of the upper
bound, in K h, with the one definition :func:`cpbo_lite.engine.violation_kh`, and splits it:

* **capacity**: a lower-bound violation on a step where the valve was fully open on that step
  and on each of the :data:`CAPACITY_LEAD_STEPS` steps before it (the radiators gave all
  they could over the last 2.5 h), and an upper-bound violation where it was fully closed
  over the same steps (the building has no cooling). A valve opened earlier than that would
  still have raised the temperature through the ARX model's past temperatures, so this part
  is an upper bound on what the heating capacity explains (a late pre-heat counts in it),
  and the MPC's own part a lower bound;
* **the MPC's own**: every other violation, which the MPC chose or its model missed.

:func:`day_violations` works on one step table, :func:`run_violations` on a sweep's tuned
runs, :func:`violation_numbers` summarises them for ``numbers.json``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from . import config
from .engine import violation_kh
from .report import RARE_PERCENTILE

#: Steps before a violating step over which the valve must have been at its limit for the
#: violation to count as the building's heating capacity: the ARX model's order (its
#: one-step prediction reads the last 10 valve positions, 2.5 h) - no valve position the
#: one-step prediction reads could have raised that step's temperature (earlier ones could,
#: through the past temperatures: the part is an upper bound on capacity).
CAPACITY_LEAD_STEPS: int = config.N_ARX
#: A valve within this of 1 (0) is fully open (closed): 0.1 % of the radiator's heat is
#: immaterial here, and far above the LP's feasibility tolerance (1e-7) and the 6 significant
#: digits of a stored step table.
VALVE_TOL: float = 1e-3
#: Days whose violation exceeds this are counted apart in the summary [K h].
ABOVE_KH: float = 1.0

#: The columns of :func:`day_violations`, per day [K h unless said].
DAY_COLUMNS: tuple[str, ...] = (
    "violation_kh", "lower_kh", "upper_kh", "capacity_kh", "own_kh", "max_lower_c",
    "failed_solves",
)  # fmt: skip


def _held(flag: np.ndarray, follows: np.ndarray, lead: int) -> np.ndarray:
    """Whether ``flag`` is true on each step and on each of the ``lead`` steps before it, the
    steps being consecutive (``follows[i]``: step i starts where step i - 1 ended); false
    where fewer than ``lead`` such steps precede it."""
    run = np.zeros(flag.shape, dtype=int)  # length of the run of true flags ending here
    for i, f in enumerate(flag):
        run[i] = (run[i - 1] + 1 if i and follows[i] else 1) if f else 0
    return run >= lead + 1


def _check_steps(steps: pd.DataFrame) -> None:
    need = ("time_s", "y_next_c", "lower_c", "valve")
    missing = [c for c in need if c not in steps.columns]
    if missing:
        raise ValueError(f"steps lacks the columns {missing} (a tuned run's stored steps, "
                         "cpbo_lite.tuning.STORED_STEP_COLUMNS, have them)")  # fmt: skip
    for c in ("lower_c", "valve"):
        if not np.isfinite(steps[c].to_numpy(float)).all():
            raise ValueError(f"steps[{c!r}] has NaN/inf: the baseline has no MPC bounds; "
                             "pass a tuned run's steps")  # fmt: skip


def day_violations(
    steps: pd.DataFrame,
    *,
    upper_c: float = config.UPPER_BOUND_C,
    lead_steps: int = CAPACITY_LEAD_STEPS,
    valve_tol: float = VALVE_TOL,
) -> pd.DataFrame:
    """Per day of a step table: the bound violations and how much of them is capacity.

    Parameters
    ----------
    steps : a step table of an MPC run in time order (``time_s`` [s], ``y_next_c`` [degC],
        ``lower_c`` [degC], ``valve`` [-], optionally ``success``), e.g. a tuned run's stored
        steps; the steps before its first are unknown (the first ``lead_steps`` cannot count
        as capacity), and so are those across a gap in time.
    upper_c : the upper bound [degC] (the run's ``MPCSettings.upper_c``).
    lead_steps : :data:`CAPACITY_LEAD_STEPS`.
    valve_tol : :data:`VALVE_TOL`.

    Returns
    -------
    One row per day of the year (index ``day``) with :data:`DAY_COLUMNS`: the violation, its
    lower and upper parts, the capacity part and the MPC's own (``violation_kh -
    capacity_kh``) [K h], the day's highest lower bound [degC] and its failed solves.
    """
    _check_steps(steps)
    if lead_steps < 0 or not 0.0 <= valve_tol < 0.5:
        raise ValueError(f"lead_steps must be >= 0 and valve_tol in [0, 0.5), got "
                         f"{lead_steps}, {valve_tol}")  # fmt: skip
    t = steps["time_s"].to_numpy(float)
    if np.any(np.diff(t) <= 0):
        raise ValueError("steps['time_s'] must increase (one run's steps in time order)")
    y, lo = steps["y_next_c"].to_numpy(float), steps["lower_c"].to_numpy(float)
    valve = steps["valve"].to_numpy(float)
    # a gap in time (another run's or a missing day's steps) breaks the lead
    follows = np.concatenate([[False], np.abs(np.diff(t) - config.STEP_S) < 1e-6])
    full = _held(valve >= 1.0 - valve_tol, follows, lead_steps)
    closed = _held(valve <= valve_tol, follows, lead_steps)
    inf = np.full(y.shape, math.inf)
    up = np.full(y.shape, float(upper_c))
    failed = (~steps["success"].to_numpy(bool) if "success" in steps.columns
              else np.zeros(y.shape, bool))  # fmt: skip
    day = (t // config.DAY_S).astype(int)
    rows = {}
    for d in np.unique(day):
        m = day == d
        lower = violation_kh(y[m], lo[m], inf[m])
        upper = violation_kh(y[m], -inf[m], up[m])
        cap = (violation_kh(y[m & full], lo[m & full], inf[m & full])
               + violation_kh(y[m & closed], -inf[m & closed], up[m & closed]))  # fmt: skip
        total = violation_kh(y[m], lo[m], up[m])
        rows[int(d)] = (total, lower, upper, cap, max(total - cap, 0.0), float(lo[m].max()),
                        int(failed[m].sum()))  # fmt: skip
    out = pd.DataFrame.from_dict(rows, orient="index", columns=list(DAY_COLUMNS))
    out.index.name = "day"
    return out


def run_violations(runs: Iterable[Any], **kwargs: Any) -> pd.DataFrame:
    """:func:`day_violations` of every tuned run of ``runs`` (:class:`cpbo_lite.runstore.
    RunResult` of a :class:`cpbo_lite.tuning.RunConfig` that ``learns``), stacked, with
    ``method``, ``occupant``, ``seed``, ``protocol`` and ``day`` columns; the run's own upper
    bound. ``kwargs`` go to :func:`day_violations`."""
    frames = []
    for r in runs:
        c = r.config
        if not getattr(c, "learns", False):
            continue
        d = day_violations(r.steps, upper_c=c.mpc.upper_c, **kwargs).reset_index()
        d["method"], d["occupant"], d["seed"], d["protocol"] = (c.method, c.occupant, c.seed,
                                                                 c.protocol)  # fmt: skip
        frames.append(d)
    if not frames:
        raise ValueError("runs holds no tuned run")
    return pd.concat(frames, ignore_index=True)


def _stats(v: pd.Series, above_kh: float) -> dict[str, float]:
    x = v.to_numpy(float)
    return {"median_kh": float(np.median(x)),
            "high_kh": float(np.percentile(x, RARE_PERCENTILE)),
            "max_kh": float(x.max()), "share_above_kh": float((x > above_kh).mean())}


def violation_numbers(table: pd.DataFrame, above_kh: float = ABOVE_KH) -> dict[str, Any]:
    """What a notebook records of :func:`run_violations`' days (of one occupant and
    protocol).

    Returns
    -------
    ``n_runs``, ``n_days`` (run-days), ``above_kh``, ``percentile``
    (:data:`cpbo_lite.report.RARE_PERCENTILE`); ``all`` and ``own``: the daily violation and
    the MPC's own part, each with ``median_kh``, ``high_kh`` (that percentile), ``max_kh``
    and ``share_above_kh`` (share of days above ``above_kh``); ``capacity_share``: the share
    of all violation K h that is capacity; ``days_above``: days above ``above_kh``, and
    ``days_above_own`` those whose own part alone is above it; ``failed_solves``; ``worst``:
    the day of the largest violation (``method``, ``seed``, ``day``, ``violation_kh``,
    ``capacity_kh``, ``max_lower_c``).
    """
    if table.empty:
        raise ValueError("no days to summarise")
    total = float(table["violation_kh"].sum())
    w = table.iloc[int(np.argmax(table["violation_kh"].to_numpy(float)))]
    return {
        "n_runs": int(table.groupby(["method", "seed"]).ngroups),
        "n_days": len(table),
        "above_kh": float(above_kh),
        "percentile": float(RARE_PERCENTILE),
        "all": _stats(table["violation_kh"], above_kh),
        "own": _stats(table["own_kh"], above_kh),
        "capacity_share": float(table["capacity_kh"].sum() / total) if total > 0 else math.nan,
        "days_above": int((table["violation_kh"] > above_kh).sum()),
        "days_above_own": int((table["own_kh"] > above_kh).sum()),
        "failed_solves": int(table["failed_solves"].sum()),
        "worst": {"method": str(w["method"]), "seed": int(w["seed"]), "day": int(w["day"]),
                  "violation_kh": float(w["violation_kh"]),
                  "capacity_kh": float(w["capacity_kh"]),
                  "max_lower_c": float(w["max_lower_c"])},
    }
