"""Why the energy and comfort results hold or fail: the tuners beside the reference policies,
the days that drive the scores, and what hides theta2 from the tuner.

All functions read the tidy per-day frames of :mod:`cpbo_lite.tuning` (``Sweep.days``: the
baseline and the tuners; ``Sweep.reference_days``: the fixed thetas and the rule, occupant
"both", seed -1; ``Sweep.setback_days``: the baseline with BOPTEST's weekend setback under the
every-day protocol) and return plain numbers, which notebooks 03 and 04 record:

* :func:`learning_share`: how much of the gap from the best constant theta to a reference
  (the rule that knows the comfort utility, or a clairvoyant tuner) a tuner closes;
* :func:`reference_numbers`: each constant theta2's loss and improvement, the best constant,
  the rule, and the tuners' learning shares;
* :func:`weekday_numbers`, :func:`setback_numbers`: the scores on weekdays alone, and against
  the setback baseline (what a study scoring weekends against BOPTEST's schedule reports);
* :func:`monday_effect`: how far Monday's daytime mean sits below the Tuesday-Friday trend,
  and how much the previous occupied day's bound still moves it;
* :func:`masking_numbers`: the share of Theta1 (and of the tuners' days) below the cheapest
  daytime price, where theta2 has no effect at all.

Losses are -R_T^sum (:func:`cpbo_lite.analysis.total_loss`: the cost [EUR] of every day for
the energy occupant, the discomfort of the occupied days for the comfort occupant).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from . import config
from .analysis import (
    improvement_table,
    relative_improvement_pct,
    scored_days,
    total_loss,
)
from .schedule import cheapest_daytime_price, day_of_week, effective_daytime_lower_c

TUNERS: tuple[str, ...] = ("pbo", "cpbo")
#: The columns that name one run in a days table.
RUN_COLUMNS: list[str] = ["policy", "occupant", "seed"]


def learning_share(tuner_loss: Any, constant_loss: float, reference_loss: float) -> np.ndarray:
    """The share of the best constant theta's gap to a reference that a tuner closes:
    (tuner - constant) / (reference - constant), on losses -R_T^sum.

    1 = as good as the reference (the rule or a clairvoyant tuner), 0 = as good as the best
    constant theta in hindsight (learning bought nothing), < 0 = worse than it.

    Parameters
    ----------
    tuner_loss : the tuner's loss, one per seed (or a scalar).
    constant_loss : the best constant theta's loss.
    reference_loss : the reference's loss.

    Raises
    ------
    ValueError when ``reference_loss`` equals ``constant_loss`` (nothing to learn: the share
    is undefined) or a loss is not finite.
    """
    t, c, r = np.asarray(tuner_loss, dtype=float), float(constant_loss), float(reference_loss)
    if not (math.isfinite(c) and math.isfinite(r)):
        raise ValueError(f"constant_loss and reference_loss must be finite, got {c} and {r}")
    if not np.all(np.isfinite(t)):
        raise ValueError(f"tuner_loss must be finite, got {tuner_loss}")
    if r == c:
        raise ValueError(f"reference_loss equals constant_loss ({r}): the reference gains "
                         "nothing over the best constant theta, so the learning share is "
                         "undefined")  # fmt: skip
    return (t - c) / (r - c)


def _baseline_total(days: pd.DataFrame, occupant: str) -> tuple[float, set[int]]:
    """The baseline's loss in ``days`` and the days that count for ``occupant``."""
    base = days[days["method"] == "baseline"]
    if base.empty:
        raise ValueError("days has no baseline run (method 'baseline')")
    tot = total_loss(base, occupant)
    if len(tot) != 1:
        raise ValueError(f"expected one baseline run, got {len(tot)}")
    return float(tot.iloc[0]), set(scored_days(base, occupant)["day"])


def policy_totals(days: pd.DataFrame, occupant: str, scored: set[int]) -> pd.DataFrame:
    """Per policy of a reference days table: its theta2 (NaN for the rule) and its loss
    -R_T^sum for ``occupant``, over the days ``scored`` (a ValueError when a policy covers
    others)."""
    rows = []
    for policy, sel in days.groupby("policy", sort=False):
        if set(scored_days(sel, occupant)["day"]) != scored:
            raise ValueError(f"policy {policy!r} covers other days than the baseline")
        fixed = (sel["method"] == "fixed").all()
        rows.append({"policy": policy, "method": sel["method"].iloc[0],
                     "theta2_c": float(sel["theta2"].dropna().iloc[0]) if fixed else math.nan,
                     "loss": float(total_loss(sel, occupant).iloc[0])})  # fmt: skip
    return pd.DataFrame(rows)


def reference_numbers(
    days: pd.DataFrame, reference_days: pd.DataFrame, occupant: str,
    methods: Sequence[str] = TUNERS,
) -> dict[str, Any]:  # fmt: skip
    """The references beside the tuners for ``occupant`` on one protocol's runs.

    Parameters
    ----------
    days : the baseline and the tuners (``Sweep.days``).
    reference_days : the fixed thetas at max Theta1 and the rule (``Sweep.reference_days``).
    occupant : "energy" or "comfort": whose loss scores every run.
    methods : the tuners.

    Returns
    -------
    ``reference_loss`` and ``reference_improvement_pct`` (by theta2 [degC], as text), the
    ``best_constant_theta2_c`` (the fixed theta2 of least loss), its ``_loss`` and
    ``_improvement_pct``; ``rule_loss``, ``rule_improvement_pct``; per tuner
    ``learning_share_{m}_{median,min,max}`` over seeds (:func:`learning_share` with the
    rule as the reference; None, with ``learning_share_note``, when the rule is no better
    than the best constant for this occupant).
    """
    if reference_days.empty:
        raise ValueError("reference_days is empty: run the sweep with its reference policies "
                         "(tuning.notebook_sweeps(..., references=True))")  # fmt: skip
    base_total, scored = _baseline_total(days, occupant)
    pol = policy_totals(reference_days, occupant, scored)
    fixed = pol[pol["method"] == "fixed"].sort_values("theta2_c")
    rule = pol[pol["method"] == "rule"]
    if fixed.empty or len(rule) != 1:
        raise ValueError(f"reference_days needs fixed thetas and one rule, got {list(pol['policy'])}")
    imp = relative_improvement_pct(base_total, fixed["loss"])
    best = fixed.iloc[int(np.argmin(fixed["loss"].to_numpy()))]
    rule_loss = float(rule["loss"].iloc[0])
    out: dict[str, Any] = {
        "reference_loss": {f"{t:g}": v for t, v in zip(fixed["theta2_c"], fixed["loss"],
                                                       strict=True)},
        "reference_improvement_pct": {f"{t:g}": float(v) for t, v in zip(fixed["theta2_c"], imp,
                                                                         strict=True)},
        "best_constant_theta2_c": float(best["theta2_c"]),
        "best_constant_loss": float(best["loss"]),
        "best_constant_improvement_pct": float(relative_improvement_pct(base_total, best["loss"])),
        "rule_loss": rule_loss,
        "rule_improvement_pct": float(relative_improvement_pct(base_total, rule_loss)),
    }  # fmt: skip
    tuned = days[(days["method"] == "baseline") | (days["occupant"] == occupant)]
    totals = improvement_table(tuned, occupant, tuple(methods))
    useful = rule_loss < float(best["loss"])
    if not useful:
        out["learning_share_note"] = (f"the rule is no better than the best constant theta for "
                                      f"the {occupant} occupant: nothing to learn beyond it")
    for m in methods:
        loss = totals.loc[totals["method"] == m, "total"].to_numpy()
        share = learning_share(loss, best["loss"], rule_loss) if useful else None
        for k, f in (("median", np.median), ("min", np.min), ("max", np.max)):
            out[f"learning_share_{m}_{k}"] = None if share is None else float(f(share))
    return out


def _weekday_rows(days: pd.DataFrame) -> pd.DataFrame:
    return days[day_of_week(days["day"].to_numpy()) < 5]


def weekday_numbers(
    days: pd.DataFrame, reference_days: pd.DataFrame, occupant: str,
    methods: Sequence[str] = TUNERS,
) -> dict[str, Any]:  # fmt: skip
    """The improvement over the baseline on the weekdays alone [%] (the days both
    protocols score alike): per tuner ``weekday_improvement_{m}_{median,min,max}_pct`` over
    seeds, the rule's ``weekday_improvement_rule_pct`` and the best constant theta2 on
    weekdays (``weekday_best_constant_theta2_c``, ``weekday_improvement_best_constant_pct``).
    ``days`` and ``reference_days`` as :func:`reference_numbers`'."""
    week = _weekday_rows(days)
    tuned = week[(week["method"] == "baseline") | (week["occupant"] == occupant)]
    imp = improvement_table(tuned, occupant, tuple(methods))
    out: dict[str, Any] = {}
    for m in methods:
        v = imp.loc[imp["method"] == m, "improvement_pct"].to_numpy()
        for k, f in (("median", np.median), ("min", np.min), ("max", np.max)):
            out[f"weekday_improvement_{m}_{k}_pct"] = float(f(v))
    if not reference_days.empty:
        base_total, scored = _baseline_total(week, occupant)
        pol = policy_totals(_weekday_rows(reference_days), occupant, scored)
        pol["pct"] = relative_improvement_pct(base_total, pol["loss"])
        fixed = pol[pol["method"] == "fixed"]
        best = fixed.iloc[int(np.argmin(fixed["loss"].to_numpy()))]
        out["weekday_best_constant_theta2_c"] = float(best["theta2_c"])
        out["weekday_improvement_best_constant_pct"] = float(best["pct"])
        out["weekday_improvement_rule_pct"] = float(pol.loc[pol["method"] == "rule", "pct"].iloc[0])
    return out


def weekend_share(days: pd.DataFrame, occupant: str) -> float:
    """The share of one run's loss -R_T^sum (``days`` holds one run) that falls on Saturdays
    and Sundays, in [0, 1]."""
    scored = scored_days(days, occupant)
    total = float(total_loss(scored, occupant).sum())
    if not (math.isfinite(total) and total > 0):
        raise ValueError(f"the run's loss must be positive to take a share of it, got {total}")
    weekend = scored[day_of_week(scored["day"].to_numpy()) >= 5]
    return float(total_loss(weekend, occupant).sum()) / total if len(weekend) else 0.0


def setback_numbers(
    days: pd.DataFrame, setback_days: pd.DataFrame, occupant: str,
    methods: Sequence[str] = TUNERS,
) -> dict[str, Any]:  # fmt: skip
    """The tuners scored against the baseline with BOPTEST's weekend setback (every-day
    protocol): what a study scoring the weekends against BOPTEST's own schedule reports, not
    the paper's comparison. Keys ``setback_improvement_{m}_{median,min,max}_pct`` and the
    share of the setback baseline's and of the fair baseline's loss on weekends
    (``setback_weekend_share``, ``baseline_weekend_share``)."""
    if setback_days.empty:
        raise ValueError("setback_days is empty: it exists under the every-day protocol's "
                         "sweep with its reference policies")  # fmt: skip
    tuned = days[(days["method"] != "baseline") & (days["occupant"] == occupant)]
    imp = improvement_table(pd.concat([setback_days, tuned], ignore_index=True), occupant,
                            tuple(methods))  # fmt: skip
    out: dict[str, Any] = {}
    for m in methods:
        v = imp.loc[imp["method"] == m, "improvement_pct"].to_numpy()
        for k, f in (("median", np.median), ("min", np.min), ("max", np.max)):
            out[f"setback_improvement_{m}_{k}_pct"] = float(f(v))
    out["setback_weekend_share"] = weekend_share(setback_days, occupant)
    out["baseline_weekend_share"] = weekend_share(days[days["method"] == "baseline"], occupant)
    return out


def _mpc_occupied_rows(days: pd.DataFrame) -> pd.DataFrame:
    """The MPC runs' occupied days with a theta, with their effective daytime bound ``b``
    [degC], their day of the week and the previous occupied day's ``b`` in the same run
    (``b_previous``, NaN on a run's first occupied day)."""
    need = {"method", "day", "occupied", "theta1", "theta2", "z_c", "t_ave_c", *RUN_COLUMNS}
    if missing := need - set(days.columns):
        raise ValueError(f"days lacks columns {sorted(missing)}")
    rows = days[(days["method"] != "baseline") & days["occupied"].astype(bool)
                & np.isfinite(days["theta1"]) & np.isfinite(days["t_ave_c"])]  # fmt: skip
    rows = rows.sort_values([*RUN_COLUMNS, "day"]).copy()
    rows["b"] = effective_daytime_lower_c(rows["theta1"], rows["theta2"])
    rows = rows[np.isfinite(rows["b"]) & np.isfinite(rows["z_c"])].copy()
    rows["weekday"] = day_of_week(rows["day"].to_numpy())
    rows["b_previous"] = rows.groupby(RUN_COLUMNS, sort=False)["b"].shift(1)
    return rows


def _lstsq(columns: Sequence[np.ndarray], y: np.ndarray) -> np.ndarray | None:
    """Least-squares coefficients of y on an intercept and ``columns`` (None when there are
    fewer rows than coefficients or the columns are collinear)."""
    x = np.column_stack([np.ones(len(y)), *columns])
    if len(y) < x.shape[1] or np.linalg.matrix_rank(x) < x.shape[1]:
        return None
    return np.linalg.lstsq(x, y, rcond=None)[0]


def weekday_trend_residuals(days: pd.DataFrame) -> pd.DataFrame:
    """The MPC runs' occupied days (as :func:`_mpc_occupied_rows`) with ``residual`` [K]:
    their daytime mean ``t_ave_c`` minus the least-squares plane in (b, z) fitted on the
    Tuesday-Friday days (NaN for all when those do not determine the plane)."""
    rows = _mpc_occupied_rows(days)
    fit_on = rows[rows["weekday"].between(1, 4)]
    coef = _lstsq([fit_on["b"].to_numpy(), fit_on["z_c"].to_numpy()], fit_on["t_ave_c"].to_numpy())
    if coef is None:
        rows["residual"] = math.nan
    else:
        rows["residual"] = rows["t_ave_c"] - (coef[0] + coef[1] * rows["b"] + coef[2] * rows["z_c"])
    return rows


def monday_effect(days: pd.DataFrame) -> dict[str, Any]:
    """Monday's daytime mean against the Tuesday-Friday trend, over the MPC runs' occupied
    days of ``days`` (tuners and reference policies; the baseline is left out).

    The trend is the least-squares plane t_ave = a + c_b b + c_z z on Tuesday-Friday, with
    b the effective daytime bound (:func:`cpbo_lite.schedule.effective_daytime_lower_c`) and
    z the day's context [degC]; ``offset_k`` is the mean residual of the Mondays [K] (after
    a weekend of setback it is negative: the building starts the day cold). A regression
    t_ave = a + own b + previous b_prev + c z over the Mondays whose previous occupied day
    (Friday under the occupied protocol) is in the run gives ``own_k_per_k`` and
    ``previous_k_per_k`` [K per K]: how much Monday's own bound and the previous day's,
    which the MPC's look-ahead over the weekend uses under the morning timing, move it.

    Returns
    -------
    ``offset_k``, ``own_k_per_k``, ``previous_k_per_k`` (NaN where the rows do not determine
    them), ``n_mondays`` (Mondays in the offset) and ``n_mondays_with_previous`` (in the
    regression).
    """
    rows = weekday_trend_residuals(days)
    mondays = rows[rows["weekday"] == 0]
    offset = float(mondays["residual"].mean()) if len(mondays) else math.nan
    reg = mondays[np.isfinite(mondays["b_previous"])]
    coef = _lstsq([reg["b"].to_numpy(), reg["b_previous"].to_numpy(), reg["z_c"].to_numpy()],
                  reg["t_ave_c"].to_numpy())  # fmt: skip
    own, prev = (math.nan, math.nan) if coef is None else (float(coef[1]), float(coef[2]))
    return {"offset_k": offset, "own_k_per_k": own, "previous_k_per_k": prev,
            "n_mondays": int(len(mondays)), "n_mondays_with_previous": int(len(reg))}  # fmt: skip


def masking_numbers(
    days: pd.DataFrame, methods: Sequence[str] = TUNERS,
    theta1_bounds: tuple[float, float] = config.THETA1_BOUNDS_EUR_PER_KWH,
) -> dict[str, Any]:  # fmt: skip
    """Where theta1 hides theta2: below the cheapest daytime price
    (:func:`cpbo_lite.schedule.cheapest_daytime_price`) every daytime bound is the
    high-price 20 degC, so theta2 has no effect.

    Returns ``cheapest_daytime_price_eur_per_kwh``, ``theta1_masked_range_share`` (the share
    of Theta1 = ``theta1_bounds`` [EUR/kWh] below it) and per tuner
    ``theta1_masked_days_share_{m}`` (the share of its occupied days, all seeds, proposed
    with theta1 below it).
    """
    lo, hi = (float(v) for v in theta1_bounds)
    if not hi > lo:
        raise ValueError(f"theta1_bounds must be (low, high) with high > low, got {theta1_bounds}")
    p = cheapest_daytime_price()
    out: dict[str, Any] = {"cheapest_daytime_price_eur_per_kwh": p,
                           "theta1_masked_range_share": float(np.clip((p - lo) / (hi - lo), 0, 1))}
    for m in methods:
        sel = days[(days["method"] == m) & days["occupied"].astype(bool)]
        t1 = sel["theta1"].to_numpy(float)
        t1 = t1[np.isfinite(t1)]
        out[f"theta1_masked_days_share_{m}"] = float(np.mean(t1 < p)) if t1.size else math.nan
    return out


def reference_runs(reference_days: pd.DataFrame, theta2_c: float) -> dict[str, pd.DataFrame]:
    """The day rows of the fixed theta with ``theta2_c`` [degC] (``"best_constant"``, e.g.
    :func:`reference_numbers`' ``best_constant_theta2_c``) and of the rule (``"rule"``), the
    keys of :data:`cpbo_lite.plotting.REFERENCE_STYLE`."""
    chosen = reference_days[(reference_days["method"] == "fixed")
                            & np.isclose(reference_days["theta2"], theta2_c)]  # fmt: skip
    # every day of that run, also those without a proposal (weekends: theta NaN)
    fixed = reference_days[reference_days["policy"].isin(set(chosen["policy"]))]
    rule = reference_days[reference_days["method"] == "rule"]
    if fixed.empty or rule.empty:
        raise ValueError(f"reference_days has no fixed theta2 = {theta2_c} degC or no rule")
    return {"best_constant": fixed, "rule": rule}


def mechanism_numbers(
    days: pd.DataFrame, reference_days: pd.DataFrame, setback_days: pd.DataFrame,
    occupant: str, methods: Sequence[str] = TUNERS,
) -> dict[str, Any]:  # fmt: skip
    """What notebooks 03 and 04 record beside their headline numbers, for ``occupant`` on one
    protocol's sweep (``Sweep.days``, ``reference_days``, ``setback_days``):
    :func:`reference_numbers`, :func:`weekday_numbers`, :func:`setback_numbers` (when there
    is a setback baseline), :func:`masking_numbers` of the occupant's tuners and
    :func:`monday_effect` over the MPC runs (the occupant's tuners and the references), its
    keys prefixed ``monday_``."""
    own = days[(days["method"] == "baseline") | (days["occupant"] == occupant)]
    out = {**reference_numbers(own, reference_days, occupant, methods),
           **weekday_numbers(own, reference_days, occupant, methods)}  # fmt: skip
    if not setback_days.empty:
        out.update(setback_numbers(own, setback_days, occupant, methods))
    out.update(masking_numbers(own, methods))
    monday = monday_effect(pd.concat([own, reference_days], ignore_index=True))
    out.update({f"monday_{k}": v for k, v in monday.items()})
    return out


# --------------------------------------------------------------------------------------
# the text notebooks 03 and 04 show, built from the recorded numbers
# --------------------------------------------------------------------------------------
TUNER_NAMES: dict[str, str] = {"pbo": "static PBO", "cpbo": "contextual PBO"}


def _missing(v: Any) -> bool:
    """Whether a recorded number is missing (None in numbers.json, NaN before)."""
    return v is None or (isinstance(v, float) and not math.isfinite(v))


def _f(v: Any, fmt: str = ".1f", unit: str = " %") -> str:
    """``v`` formatted with ``unit``, or "not recorded" (None or NaN)."""
    return "not recorded" if _missing(v) else f"{v:{fmt}}{unit}"


def _share(v: Any) -> str:
    """A share in [0, 1] as a whole percentage."""
    return _f(None if _missing(v) else 100 * v, ".0f")


def _reference_lines(n: dict[str, Any], occupant: str, improvement: str) -> list[str]:
    """The references and the learning share of one protocol's numbers ``n``."""
    scan = ", ".join(f"{t} °C: {_f(v)}" for t, v in n["reference_improvement_pct"].items())
    lines = [
        f"the best constant θ in hindsight, θ2 = {_f(n['best_constant_theta2_c'], 'g', ' °C')} "
        f"at max Θ1, improves on the baseline by {_f(n['best_constant_improvement_pct'])} "
        f"(constant θ2 {scan}); the rule θ2 = clip(z + 20 °C) by "
        f"{_f(n['rule_improvement_pct'])}; {improvement}",
    ]
    if _missing(n.get("learning_share_cpbo_median")):
        lines.append(f"no learning share: {n.get('learning_share_note', 'not recorded')}")
    else:
        lines.append(
            "learning share (tuner − best constant) / (rule − best constant) on −R_T^sum, 1 = "
            "as good as the rule, 0 = no better than the best constant: "
            + "; ".join(f"{TUNER_NAMES[m]} median {_f(n[f'learning_share_{m}_median'], '.2f', '')}"
                        f" (seeds {_f(n[f'learning_share_{m}_min'], '.2f', '')} to "
                        f"{_f(n[f'learning_share_{m}_max'], '.2f', '')})" for m in TUNERS))
    return lines


def _masking_line(n: dict[str, Any]) -> str:
    return (f"θ1 below the cheapest daytime price "
            f"({_f(n['cheapest_daytime_price_eur_per_kwh'], '.4f', ' EUR/kWh')}, the lower "
            f"{_share(n['theta1_masked_range_share'])} of Θ1) switches θ2 off: the daytime bound "
            f"is 20 °C whatever θ2. The tuners proposed such a θ1 on "
            + " and ".join(f"{_share(n[f'theta1_masked_days_share_{m}'])} ({TUNER_NAMES[m]})"
                           for m in TUNERS) + " of their occupied days")  # fmt: skip


def _monday_line(n: dict[str, Any], protocol: str) -> str:
    after = ("a weekend of setback (15 °C)" if protocol == "occupied"
             else "a weekend heated like any day")  # fmt: skip
    line = (f"Mondays after {after}: the daytime mean sits {_f(n['monday_offset_k'], '+.2f', ' K')}"
            f" from the Tuesday-Friday trend in (bound that acts, z) "
            f"({n['monday_n_mondays']} Mondays of the MPC runs)")
    if _missing(n["monday_own_k_per_k"]):
        return line + (f"; {n['monday_n_mondays_with_previous']} Mondays follow an occupied day "
                       "of the run, too few to separate Monday's own bound from the previous "
                       "day's")  # fmt: skip
    return line + (f"; Monday's daytime mean moves {_f(n['monday_own_k_per_k'], '.2f', ' K')} per "
                   f"K of its own bound and {_f(n['monday_previous_k_per_k'], '.2f', ' K')} per K"
                   f" of the previous occupied day's ({n['monday_n_mondays_with_previous']} "
                   "Mondays)")  # fmt: skip


def _weekday_line(n: dict[str, Any], *, with_rule: bool) -> str:
    """The weekday-only scores of one protocol's numbers ``n``: the tuners, the rule (when
    ``with_rule``: it only helps the comfort occupant) and the best constant theta2."""
    rule = f"the rule {_f(n['weekday_improvement_rule_pct'])}, " if with_rule else ""
    return ("* weekdays only: " + ", ".join(
        f"{TUNER_NAMES[m]} median {_f(n[f'weekday_improvement_{m}_median_pct'])}"
        for m in reversed(TUNERS)) + f"; {rule}the best constant θ2 on weekdays "
        f"({_f(n['weekday_best_constant_theta2_c'], 'g', ' °C')}) "
        f"{_f(n['weekday_improvement_best_constant_pct'])}.")  # fmt: skip


def comfort_markdown(by_protocol: dict[str, dict[str, Any]]) -> str:
    """Notebook 04's account of the comfort result from its recorded sections, by protocol
    (``comfort_occupant`` and ``comfort_occupant_everyday``)."""
    lines = []
    for p, n in by_protocol.items():
        lines.append(f"**{p} protocol** (comfort occupant, {n['n_seeds']} seeds, "
                     f"{n['n_occupied_days']} occupied days):")
        tuned = ", ".join(f"{TUNER_NAMES[m]}'s median {_f(n[f'improvement_{m}_median_pct'])}"
                          for m in reversed(TUNERS))  # fmt: skip
        lines += [f"* {s}." for s in _reference_lines(n, "comfort", tuned)]
        lines.append(_weekday_line(n, with_rule=True))
        if "setback_weekend_share" in n:
            lines.append(
                f"* weekends: they carry {_share(n['baseline_weekend_share'])} of the (fair) "
                f"baseline's discomfort, which heats them like weekdays. Against BOPTEST's "
                f"baseline with its weekend setback instead, which carries "
                f"{_share(n['setback_weekend_share'])} of its discomfort on weekends — what a "
                f"study scoring the weekends against BOPTEST's own schedule would report, not "
                f"the comparison above — contextual PBO's median improvement would be "
                f"{_f(n['setback_improvement_cpbo_median_pct'])} (static PBO "
                f"{_f(n['setback_improvement_pbo_median_pct'])}).")  # fmt: skip
        lines.append(f"* {_masking_line(n)}.")
        lines.append(f"* {_monday_line(n, p)}.")
        lines.append("")
    return "\n".join(lines)


def energy_markdown(by_protocol: dict[str, dict[str, Any]]) -> str:
    """Notebook 03's references and weekday scores from its recorded sections, by protocol
    (``energy_occupant`` and ``energy_occupant_everyday``)."""
    lines = []
    for p, n in by_protocol.items():
        lines.append(f"**{p} protocol** (energy occupant, {n['n_seeds']} seeds):")
        tuned = ", ".join(f"{TUNER_NAMES[m]}'s mean {_f(n[f'cost_reduction_{m}_pct'])}"
                          for m in reversed(TUNERS))  # fmt: skip
        lines += [f"* {s}." for s in _reference_lines(n, "energy", tuned)]
        lines.append(_weekday_line(n, with_rule=False))
        if "setback_weekend_share" in n:
            lines.append(
                f"* against BOPTEST's baseline with its weekend setback (what a study scoring "
                f"the weekends against BOPTEST's own schedule would report; it spends "
                f"{_share(n['setback_weekend_share'])} of its cost on weekends, the fair "
                f"baseline {_share(n['baseline_weekend_share'])}): contextual PBO's median "
                f"reduction would be {_f(n['setback_improvement_cpbo_median_pct'])}, static "
                f"PBO's {_f(n['setback_improvement_pbo_median_pct'])}.")  # fmt: skip
        lines.append(f"* {_masking_line(n)}.")
        lines.append("")
    return "\n".join(lines)
