"""The paper's claims (:data:`cpbo_lite.report.CLAIMS`) decided from ``numbers.json``.

:data:`CRITERIA` computes each claim's criterion from the recorded numbers and
:func:`evaluate` applies them, the one place a verdict is made; the reports
(:mod:`cpbo_lite.reproduction`) read its verdicts.

A verdict is one of :data:`HOLDS`, :data:`FAILS` (with the measured reason),
:data:`UNDECIDED` (the run cannot decide it: the tolerance its reason gives is as wide as the
claimed number itself, so that no improvement at all would hold too) or
:data:`NOT_EVALUATED` (a number it needs is not recorded, or was recorded as undefined). A
claim's verdict is reported, not asserted: CI holds numbers to the bands of
:mod:`cpbo_lite.report`, not claims to "holds". Tolerances are fixed by the reasons
given with them, read from the run where the reason names a measured quantity (a seed
spread, our FMU's calibration error), and never chosen to make a claim hold.
``evaluate(numbers, protocol="everyday")`` reads the every-day twins of the sections of
:data:`cpbo_lite.report.TWINNED_SECTIONS`; a claim that reads none is the same under both
protocols (:data:`SAME`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from . import config
from .numbers import section_name
from .report import (
    CLAIMS,
    COMFORT_DAYS_SECTION,
    DAY_H,
    ENERGY_DAYS_SECTION,
    SEVERAL,
    SLOPE_FRACTION,
    TWINNED_SECTIONS,
    Claim,
    paper_value,
    with_sign,
)

HOLDS = "holds"
FAILS = "does not hold"
NOT_EVALUATED = "not evaluated"
UNDECIDED = "undecided"
#: Verdict of a claim under the every-day protocol when it reads no protocol-specific number.
SAME = "same under both"


class Missing(LookupError):
    """A number a criterion needs is not recorded (or was recorded as undefined)."""


class Reader:
    """Reads numbers for the criteria: ``get(section, key, ...)`` raises :class:`Missing`.

    Sections of :data:`TWINNED_SECTIONS` are read from the protocol's twin; ``twinned``
    records whether a criterion read one.
    """

    def __init__(self, numbers: dict[str, Any], protocol: str = config.DEFAULT_PROTOCOL) -> None:
        self.numbers, self.twinned = numbers, False
        self.protocol = config.check_protocol(protocol)

    def section_name(self, section: str) -> str:
        if section in TWINNED_SECTIONS:
            self.twinned = True
            return section_name(section, self.protocol)
        return section

    def raw(self, section: str, *path: str) -> Any:
        name = self.section_name(section)
        where = ".".join((name, *path))
        v: Any = self.numbers.get(name)
        if not isinstance(v, dict):
            raise Missing(f"section {name} is not recorded")
        recorded = v.get("protocol")
        if section in TWINNED_SECTIONS and recorded is not None and recorded != self.protocol:
            raise Missing(f"section {name} records protocol {recorded!r}, not {self.protocol!r}")
        for i, p in enumerate(path):
            if not isinstance(v, dict) or p not in v:
                raise Missing(f"{where} is not recorded")
            parent, v = v, v[p]
            if v is None:
                reason = parent.get(f"{p}_reason") if i == len(path) - 1 else None
                raise Missing(f"{where} is undefined" + (f" ({reason})" if reason else ""))
        return v

    def get(self, section: str, *path: str) -> float:
        v = self.raw(section, *path)
        try:
            x = float(v)
        except (TypeError, ValueError) as e:
            raise Missing(f"{'.'.join((self.section_name(section), *path))} is not a "
                          f"number ({v!r})") from e  # fmt: skip
        if not math.isfinite(x):
            raise Missing(f"{'.'.join((self.section_name(section), *path))} is undefined")
        return x

    def optional(self, section: str, *path: str) -> float | None:
        try:
            return self.get(section, *path)
        except Missing:
            return None


#: A criterion: reads numbers, returns (holds: True, False or None for undecided, what was
#: measured in words).
Criterion = Callable[[Reader], tuple[bool | None, str]]


@dataclass(frozen=True)
class Verdict:
    """A claim's verdict on one protocol's numbers and what was measured."""

    claim: Claim
    verdict: str  #: HOLDS, FAILS, UNDECIDED, NOT_EVALUATED or SAME
    measured: str


def _pct(v: float) -> str:
    return f"{v:.1f} %"


def _seed_spread(r: Reader, section: str, prefix: str) -> tuple[float, float, float]:
    """(max, min, max - min) of a per-seed percentage over the seeds."""
    hi, lo = r.get(section, f"{prefix}_max_pct"), r.get(section, f"{prefix}_min_pct")
    return hi, lo, hi - lo


def _worse(r: Reader, method: str) -> int:
    """Seeds of ``method`` ("pbo" or "cpbo") worse than the baseline (comfort occupant)."""
    key = "seeds_worse_than_baseline" + ("_cpbo" if method == "cpbo" else "")
    return int(r.get("comfort_occupant", key))


# --- criteria ----------------------------------------------------------------------------
def _arx_mae(key: str) -> Criterion:
    def decide(r: Reader) -> tuple[bool, str]:
        ours = r.get("system_identification", key)
        paper = paper_value("system_identification", key)
        tol = r.get("calibration", "rmse_tzon_29_37_k")
        diff = ours - paper
        return abs(diff) <= tol, (f"ours {ours:.2f} °C, paper {paper:.2f} °C: {with_sign(diff, 2)} °C "
                                  f"against a tolerance of ±{tol:.2f} °C")  # fmt: skip

    return decide


def _mpc_cheaper(r: Reader) -> tuple[bool, str]:
    s = r.get("mpc_validation", "cost_saving_pct")
    cost, base = r.optional("mpc_validation", "week_cost_eur"), r.optional(
        "mpc_validation", "baseline_week_cost_eur")
    money = f" ({cost:,.0f} against {base:,.0f} EUR)" if cost is not None and base else ""
    return s > 0, f"the MPC's week costs {_pct(s)} less than the baseline's{money}"


def _violation_text(r: Reader, section: str, tol: float) -> tuple[bool, str]:
    """One occupant's tuned days: whether they hold ``mpc_constraints`` and in words."""
    n_days = r.get(section, "violations", "n_days")
    pct, above = r.get(section, "violations", "percentile"), r.get(section, "violations",
                                                                   "above_kh")  # fmt: skip
    s = {k: {x: r.get(section, "violations", k, x)
             for x in ("median_kh", "high_kh", "max_kh", "share_above_kh")}
         for k in ("all", "own")}  # fmt: skip
    failed = int(r.get(section, "violations", "failed_solves"))
    cap = r.optional(section, "violations", "capacity_share")
    days_above, own_above = (int(r.get(section, "violations", k))
                             for k in ("days_above", "days_above_own"))  # fmt: skip
    ok = failed == 0 and s["own"]["high_kh"] <= tol
    a, o = s["all"], s["own"]
    text = (f"{n_days:g} tuned days: violation per day median {a['median_kh']:.2f}, "
            f"{pct:g}th percentile {a['high_kh']:.2f}, max {a['max_kh']:.1f} K·h; "
            f"{100 * a['share_above_kh']:.1f} % of days above {above:g} K·h ({days_above} days, "
            f"{own_above} of them with the MPC's own part alone above it)")
    if cap is not None:
        text += (f", {100 * cap:.0f} % of the K·h with the valve saturated over the 2.5 h "
                 "before (at most what the heating capacity explains)")
    text += (f"; the MPC's own: {pct:g}th percentile {o['high_kh']:.2f}, max "
             f"{o['max_kh']:.2f} K·h against {tol:.2f} K·h; {failed} failed solves")
    try:
        w = r.raw(section, "violations", "worst")
        text += (f"; worst day {w['day']} ({w['method']} seed {w['seed']}, bound "
                 f"{w['max_lower_c']:.1f} °C): {w['violation_kh']:.1f} K·h, "
                 f"{w['capacity_kh']:.1f} at capacity")
    except (Missing, KeyError, TypeError):
        pass
    return ok, text


def _mpc_constraints(r: Reader) -> tuple[bool, str]:
    err = r.get("system_identification", "mae_one_step_test_c")
    tol = DAY_H * err
    fallbacks = int(r.get("mpc_validation", "fallbacks"))
    v = r.get("mpc_validation", "violation_kh")
    days = r.get("mpc_validation", "settings", "days")
    week_ok = fallbacks == 0 and v / (days * DAY_H) <= err
    oks, parts = [week_ok], []
    for occ, section in (("energy", ENERGY_DAYS_SECTION), ("comfort", COMFORT_DAYS_SECTION)):
        ok, text = _violation_text(r, section, tol)
        oks.append(ok)
        parts.append(f"{occ} occupant, {text}")
    parts.append(f"fixed-20 °C week: {v:.2f} K·h over {days:g} days (a time-mean of "
                 f"{v / (days * DAY_H):.3f} K against the one-step error {err:.3f} K), "
                 f"{fallbacks} failed solves")
    return all(oks), "; ".join(parts)


def _below_baseline(r: Reader) -> tuple[bool, str]:
    lows = {m: r.get("energy_occupant", f"cost_reduction_{m}_min_pct") for m in ("pbo", "cpbo")}
    return all(v > 0 for v in lows.values()), (
        f"smallest reduction over the seeds: static PBO {_pct(lows['pbo'])}, contextual PBO "
        f"{_pct(lows['cpbo'])} (every seed's cumulative cost is compared at the end of the run)")


def _near(value: float, paper: float, tol: float) -> bool | None:
    """Whether ``value`` is within ``tol`` of the paper's ``paper``; None (undecided) when the
    tolerance is as wide as the claimed number itself (``tol >= |paper|``): then a value of 0,
    no effect at all, would be "within" too, and the run cannot decide the claim."""
    if tol >= abs(paper):
        return None
    return abs(value - paper) <= tol


def _all(oks: list[bool | None]) -> bool | None:
    """False if any part fails, else None if any is undecided, else True."""
    if any(ok is False for ok in oks):
        return False
    return None if any(ok is None for ok in oks) else True


def _undecided_note(ok: bool | None, tol: float, paper: float) -> str:
    return (f" (undecided: the seeds spread over {tol:.1f} points, more than the claimed "
            f"{paper:g} % itself)") if ok is None else ""  # fmt: skip


def _up_to_18_6(r: Reader) -> tuple[bool | None, str]:
    paper = paper_value("energy_occupant", "cost_reduction_cpbo_max_pct")
    oks, parts = [], []
    for m, name in (("pbo", "static PBO"), ("cpbo", "contextual PBO")):
        hi, lo, spread = _seed_spread(r, "energy_occupant", f"cost_reduction_{m}")
        oks.append(_near(hi, paper, spread))
        parts.append(f"{name} up to {_pct(hi)} ({with_sign(hi - paper, 1)} points; seed spread "
                     f"{spread:.1f}){_undecided_note(oks[-1], spread, paper)}")  # fmt: skip
    return _all(oks), "; ".join(parts) + f"; paper {paper:g} %"


def _close(r: Reader) -> tuple[bool, str]:
    mean = {m: r.get("energy_occupant", f"cost_reduction_{m}_pct") for m in ("pbo", "cpbo")}
    spreads = {m: _seed_spread(r, "energy_occupant", f"cost_reduction_{m}")[2]
               for m in ("pbo", "cpbo")}  # fmt: skip
    diff, tol = mean["pbo"] - mean["cpbo"], min(spreads.values())
    return abs(diff) <= tol, (f"mean reduction static {_pct(mean['pbo'])}, contextual "
                              f"{_pct(mean['cpbo'])}: {with_sign(diff, 1)} points against the smaller "
                              f"seed spread {tol:.1f}")  # fmt: skip


def _lowest_threshold(r: Reader) -> tuple[bool, str]:
    p_min = r.get("context_mapping", "cheapest_daytime_price_eur_per_kwh")
    t1 = {m: r.get("energy_occupant", "theta_last_week_mean", "theta1", m) for m in ("pbo", "cpbo")}
    text = (f"last-week mean θ1: static {t1['pbo']:.4f}, contextual {t1['cpbo']:.4f} EUR/kWh; "
            f"cheapest daytime price {p_min:.4f}")
    share = r.optional("context_mapping", "theta2_active_share_energy")
    if share is not None:
        text += f"; θ2 acts at {100 * share:.0f} % of the learned optimum's contexts"
    return all(v < p_min for v in t1.values()), text


def _running_average(r: Reader) -> tuple[bool, str]:
    flags = {m: int(r.get("energy_occupant", f"running_average_decreases_{m}"))
             for m in ("baseline", "pbo", "cpbo")}  # fmt: skip
    names = {"baseline": "baseline", "pbo": "static PBO", "cpbo": "contextual PBO"}
    return all(flags.values()), ", ".join(
        f"{names[m]} {'decreases' if f else 'does not decrease'}" for m, f in flags.items())


def _up_to_23(r: Reader) -> tuple[bool | None, str]:
    paper = paper_value("comfort_occupant", "improvement_cpbo_max_pct")
    hi, lo, spread = _seed_spread(r, "comfort_occupant", "improvement_cpbo")
    ok = _near(hi, paper, spread)
    against = _undecided_note(ok, spread, paper) or f" against the seed spread {spread:.1f}"
    return ok, (f"contextual PBO up to {_pct(hi)} (seeds {_pct(lo)} to {_pct(hi)}): "
                f"{with_sign(hi - paper, 1)} points{against}")


#: How many standard errors of the mean over the seeds separate an improvement from zero
#: (about a 95 % interval): within them, the seeds cannot tell better from worse.
SEM_MARGIN: float = 2.0


def _beats_baseline(r: Reader) -> tuple[bool | None, str]:
    e = r.get("energy_occupant", "cost_reduction_cpbo_pct")
    e_lo = r.optional("energy_occupant", "cost_reduction_cpbo_min_pct")
    c = r.get("comfort_occupant", "improvement_cpbo_mean_pct")
    sem = r.optional("comfort_occupant", "improvement_cpbo_sem_pct")
    # the energy occupant: every seed cheaper than the baseline (or, unrecorded, the mean)
    ok_e = (e_lo if e_lo is not None else e) > 0
    text = (f"mean over seeds: cost {_pct(e)} below the baseline's (energy occupant), "
            f"discomfort {_pct(c)} below (comfort occupant")
    if sem is None or not math.isfinite(sem):
        return ok_e and c > 0, text + ")"
    lo, hi = c - SEM_MARGIN * sem, c + SEM_MARGIN * sem
    ok_c = True if lo > 0 else (False if hi < 0 else None)
    text += (f"; ± {SEM_MARGIN:g} standard errors over the seeds: {_pct(lo)} to {_pct(hi)})"
             + (f" (undecided: the seeds spread over ±{SEM_MARGIN * sem:.1f} points around the "
                "mean, more than its distance from zero)" if ok_c is None else ""))
    return _all([ok_e, ok_c]), text


def _pbo_worse(r: Reader) -> tuple[bool, str]:
    n = _worse(r, "pbo")
    seeds = r.optional("comfort_occupant", "n_seeds")
    of = f" of {seeds:g}" if seeds is not None else ""
    return n >= SEVERAL, f"static PBO worse than the baseline in {n}{of} seeds"


def _pbo_variable(r: Reader) -> tuple[bool, str]:
    s = {m: _seed_spread(r, "comfort_occupant", f"improvement_{m}") for m in ("pbo", "cpbo")}
    return s["pbo"][2] > s["cpbo"][2], (
        f"seed spread of the improvement: static {s['pbo'][2]:.1f} points ({_pct(s['pbo'][1])} "
        f"to {_pct(s['pbo'][0])}), contextual {s['cpbo'][2]:.1f} points ({_pct(s['cpbo'][1])} "
        f"to {_pct(s['cpbo'][0])})")


def _beats_pbo(r: Reader) -> tuple[bool, str]:
    med = {m: r.get("comfort_occupant", f"improvement_{m}_median_pct") for m in ("pbo", "cpbo")}
    text = f"median improvement: contextual {_pct(med['cpbo'])}, static {_pct(med['pbo'])}"
    try:
        text += (f"; worse than the baseline in {_worse(r, 'cpbo')} (contextual) and "
                 f"{_worse(r, 'pbo')} (static) seeds")
    except Missing:
        pass
    return med["cpbo"] > med["pbo"], text


def _slope_text(r: Reader, occ: str, slope: float, threshold: float) -> str:
    text = f"dθ2*/dz = {with_sign(slope, 2)} °C/°C against {threshold:.2f}"
    share = r.optional("context_mapping", f"theta2_active_share_{occ}")
    if share is not None:
        text += f" (θ2 acts at {100 * share:.0f} % of the mapping's points)"
    return text


def _slope_threshold(r: Reader) -> float:
    return SLOPE_FRACTION * r.get("context_mapping", "adaptive_target_slope")


def _flat_energy(r: Reader) -> tuple[bool, str]:
    slope, thr = r.get("context_mapping", "theta2_slope_energy"), _slope_threshold(r)
    return abs(slope) <= thr, _slope_text(r, "energy", slope, thr)


def _rises_comfort(r: Reader) -> tuple[bool, str]:
    slope, thr = r.get("context_mapping", "theta2_slope_comfort"), _slope_threshold(r)
    return slope >= thr, _slope_text(r, "comfort", slope, thr)


def _day45(r: Reader) -> tuple[bool, str]:
    m = ENERGY_DAYS_SECTION
    n_days, n_seeds = int(r.get(m, "mechanism", "mechanism_days")), r.get(m, "mechanism",
                                                                          "n_seeds")  # fmt: skip
    seeds = r.raw(m, "mechanism", "seeds_with_mechanism")
    ex = int(r.get(m, "mechanism", "example_day"))
    on_day = r.raw(m, "mechanism", "example_day_seeds")
    text = (f"the mechanism on {n_days} of {r.get(m, 'mechanism', 'answered_days'):g} answers "
            f"({r.get(m, 'mechanism', 'prefer_today_days'):g} with q = 1), in "
            f"{len(seeds)} of {n_seeds:g} seeds; on day {ex} in {len(on_day)} of "
            f"{r.get(m, 'mechanism', 'example_day_answered'):g} answering seeds"
            + (f" (seed{'s' if len(on_day) > 1 else ''} {', '.join(str(s) for s in on_day)})"
               if on_day else ""))  # fmt: skip
    w = "online_week"
    seed = r.get(w, "seed")  # Fig. 3b's fixed seed, what it shows on the example day
    q45 = r.optional(w, f"q_d{ex}")
    c44, c45 = r.optional(w, f"cost_d{ex - 1}_eur"), r.optional(w, f"cost_d{ex}_eur")
    b44, b45 = (r.optional(w, f"effective_lower_d{d}_c") for d in (ex - 1, ex))
    if None not in (q45, c44, c45, b44, b45):
        text += (f"; Fig. 3b's seed {seed:g}: q{ex} = {q45:g}, cost day {ex - 1} {c44:.0f}, "
                 f"day {ex} {c45:.0f} EUR, effective lower bound {b44:.1f} and {b45:.1f} °C")
    return n_days >= 1, text


def _context_range(r: Reader) -> tuple[bool, str]:
    lo, hi = (float(v) for v in r.raw("context_mapping", "z_seen_c"))
    z_lo, z_hi = config.CONTEXT_BOUNDS_C
    return z_lo <= lo and hi <= z_hi, f"z from {lo:.1f} to {hi:.1f} °C over the tuning days"


def _paper_size(r: Reader) -> tuple[bool, str]:
    sizes = {s: (r.get(s, "n_seeds"), r.get(s, "n_days")) for s in ("energy_occupant",
                                                                    "comfort_occupant")}
    ok = all(n == config.N_SEEDS and d == config.TUNING_DAYS for n, d in sizes.values())
    return ok, "; ".join(f"{s.split('_')[0]}: {n:g} seeds × {d:g} days"
                         for s, (n, d) in sizes.items())  # fmt: skip


#: The criterion of each claim of :data:`cpbo_lite.report.CLAIMS`, by its key.
CRITERIA: dict[str, Criterion] = {
    "arx_train_mae": _arx_mae("mae_train_c"),
    "arx_test_mae": _arx_mae("mae_test_c"),
    "mpc_cheaper": _mpc_cheaper,
    "mpc_constraints": _mpc_constraints,
    "tuners_below_baseline": _below_baseline,
    "energy_up_to_18_6": _up_to_18_6,
    "energy_tuners_close": _close,
    "energy_lowest_threshold": _lowest_threshold,
    "running_average_decreases": _running_average,
    "comfort_up_to_23": _up_to_23,
    "cpbo_beats_baseline": _beats_baseline,
    "pbo_worse_in_several": _pbo_worse,
    "pbo_more_variable": _pbo_variable,
    "cpbo_beats_pbo": _beats_pbo,
    "theta2_flat_energy": _flat_energy,
    "theta2_rises_comfort": _rises_comfort,
    "day45_example": _day45,
    "context_range": _context_range,
    "eight_runs_two_months": _paper_size,
}
if set(CRITERIA) != {c.key for c in CLAIMS}:
    raise KeyError("cpbo_lite.claims.CRITERIA and cpbo_lite.report.CLAIMS name different claims: "
                   f"{sorted(set(CRITERIA) ^ {c.key for c in CLAIMS})}")


def evaluate(numbers: dict[str, Any], protocol: str = config.DEFAULT_PROTOCOL) -> list[Verdict]:
    """Every claim's verdict on one protocol's numbers: the one place criteria are applied.

    Parameters
    ----------
    numbers : the contents of ``numbers.json`` (sections of dicts).
    protocol : "occupied" (the default protocol's sections) or "everyday" (their
        ``_everyday`` twins); a claim that reads no twinned section gets :data:`SAME`
        under "everyday".
    """
    out = []
    for c in CLAIMS:
        r = Reader(numbers, protocol)
        try:
            ok, measured = CRITERIA[c.key](r)
            verdict = UNDECIDED if ok is None else HOLDS if ok else FAILS
        except Missing as e:
            verdict, measured = NOT_EVALUATED, f"{e}"
        if protocol != config.DEFAULT_PROTOCOL and not r.twinned:
            verdict, measured = SAME, ""
        out.append(Verdict(c, verdict, measured))
    return out


def counts(verdicts: list[Verdict]) -> dict[str, int]:
    """How many verdicts hold, do not hold, are undecided, are not evaluated."""
    return {v: sum(x.verdict == v for x in verdicts)
            for v in (HOLDS, FAILS, UNDECIDED, NOT_EVALUATED)}  # fmt: skip
