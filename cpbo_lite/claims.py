"""The paper's claims (Sections 4-5), each with a criterion computed from ``numbers.json``.

Every quantitative statement and every qualitative finding of the paper's simulation setup
and results is one :class:`Claim`: what the paper says, the criterion that decides it from
the recorded numbers, the tolerance of a number and why that tolerance, and the notebook that
records the numbers. :func:`evaluate` is the one function that applies the criteria; the
notebooks' generated sentences (:func:`notebook_markdown`), the README's results table
(:func:`readme_block`) and ``figures/REPRODUCTION.md``
(:func:`cpbo_lite.reproduction.write_markdown`) all read its verdicts.

A verdict is one of :data:`HOLDS`, :data:`FAILS` (with the measured reason),
:data:`UNDECIDED` (the run cannot decide it: the tolerance its reason gives is as wide as the
claimed number itself, so that no improvement at all would hold too) or
:data:`NOT_EVALUATED` (a number it needs is not recorded, or was recorded as undefined). A
claim's verdict is reported, not asserted: CI holds numbers to the bands of
:mod:`cpbo_lite.reproduction`, not claims to "holds". Tolerances are fixed by the reasons
given with them, read from the run where the reason names a measured quantity (a seed
spread, our FMU's calibration error), and never chosen to make a claim hold.

The default protocol's numbers are in the sections ``energy_occupant``, ``comfort_occupant``
and ``context_mapping``; the every-day protocol's twins carry the suffix ``_everyday``
(:data:`PROTOCOLS`). ``evaluate(numbers, protocol="everyday")`` reads the twins; a claim
that reads no twinned section is the same under both protocols (:data:`SAME`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .config import PROTOCOLS as PROTOCOL_NAMES
from .numbers import section_name
from .reproduction import paper_value

HOLDS = "holds"
FAILS = "does not hold"
NOT_EVALUATED = "not evaluated"
UNDECIDED = "undecided"
#: Verdict of a claim under the every-day protocol when it reads no protocol-specific number.
SAME = "same under both"

#: Protocols and the suffix of their sections in numbers.json.
PROTOCOLS: dict[str, str] = {p: section_name("", p) for p in PROTOCOL_NAMES}
#: What each protocol means, for the reports.
PROTOCOL_TEXT: dict[str, str] = {
    "occupied": "occupied = weekdays 07-19 (BOPTEST's occupied hours); the occupant answers "
    "on occupied days only",
    "everyday": "daytime 07-19 on every day, weekends included; the occupant answers daily",
}
#: Short names of the protocols, for table heads and sentences.
PROTOCOL_LABEL: dict[str, str] = {"occupied": "default (occupied hours)", "everyday": "every-day"}
#: Sections that exist once per protocol.
TWINNED_SECTIONS: tuple[str, ...] = ("energy_occupant", "comfort_occupant", "context_mapping")

#: Fraction of the comfort occupant's target slope that separates "rises with z" from "nearly
#: constant" (claims ``theta2_rises_comfort`` and ``theta2_flat_energy``).
SLOPE_FRACTION: float = 0.25
#: "Several" runs: at least this many seeds.
SEVERAL: int = 2


class Missing(LookupError):
    """A number a criterion needs is not recorded (or was recorded as undefined)."""


class Reader:
    """Reads numbers for the criteria: ``get(section, key, ...)`` raises :class:`Missing`.

    Sections of :data:`TWINNED_SECTIONS` are read from the protocol's twin; ``twinned``
    records whether a criterion read one.
    """

    def __init__(self, numbers: dict[str, Any], protocol: str = "occupied") -> None:
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {tuple(PROTOCOLS)}, got {protocol!r}")
        self.numbers, self.protocol, self.twinned = numbers, protocol, False

    def section_name(self, section: str) -> str:
        if section in TWINNED_SECTIONS:
            self.twinned = True
            return section + PROTOCOLS[self.protocol]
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


@dataclass(frozen=True, kw_only=True)
class Claim:
    """One claim of the paper and how it is decided."""

    key: str  #: short name
    where: str  #: where the paper says it
    paper: str  #: what the paper says
    criterion: str  #: the criterion, in words
    tolerance: str  #: the tolerance of a number and why ("none: ..." for orderings, counts)
    notebook: str  #: the notebook that records the numbers
    decide: Criterion = field(repr=False)


@dataclass(frozen=True)
class Verdict:
    """A claim's verdict on one protocol's numbers and what was measured."""

    claim: Claim
    protocol: str
    verdict: str  #: HOLDS, FAILS, UNDECIDED, NOT_EVALUATED or SAME
    measured: str


def _pct(v: float) -> str:
    return f"{v:.1f} %"


def _seed_spread(r: Reader, section: str, prefix: str) -> tuple[float, float, float]:
    """(max, min, max - min) of a per-seed percentage over the seeds."""
    hi, lo = r.get(section, f"{prefix}_max_pct"), r.get(section, f"{prefix}_min_pct")
    return hi, lo, hi - lo


def _worse(r: Reader, method: str) -> int:
    """Seeds of ``method`` worse than the baseline (comfort occupant); reads either record
    (a dict by method, or ``seeds_worse_than_baseline`` for static PBO plus
    ``seeds_worse_than_baseline_cpbo``)."""
    sec = "comfort_occupant"
    if method == "cpbo":
        v = r.optional(sec, "seeds_worse_than_baseline_cpbo")
        if v is not None:
            return int(v)
    rec = r.raw(sec, "seeds_worse_than_baseline")
    if isinstance(rec, dict):
        return int(r.get(sec, "seeds_worse_than_baseline", method))
    if method == "pbo":
        return int(r.get(sec, "seeds_worse_than_baseline"))
    raise Missing(f"{r.section_name(sec)}.seeds_worse_than_baseline_cpbo is not recorded")


# --- criteria ----------------------------------------------------------------------------
def _arx_mae(key: str) -> Criterion:
    def decide(r: Reader) -> tuple[bool, str]:
        ours = r.get("system_identification", key)
        paper = paper_value("system_identification", key)
        tol = r.get("calibration", "rmse_tzon_29_37_k")
        diff = ours - paper
        return abs(diff) <= tol, (f"ours {ours:.2f} °C, paper {paper:.2f} °C: {diff:+.2f} °C "
                                  f"against a tolerance of ±{tol:.2f} °C")  # fmt: skip

    return decide


def _mpc_cheaper(r: Reader) -> tuple[bool, str]:
    s = r.get("mpc_validation", "cost_saving_pct")
    cost, base = r.optional("mpc_validation", "week_cost_eur"), r.optional(
        "mpc_validation", "baseline_week_cost_eur")
    money = f" ({cost:,.0f} against {base:,.0f} EUR)" if cost is not None and base else ""
    return s > 0, f"the MPC's week costs {_pct(s)} less than the baseline's{money}"


def _mpc_constraints(r: Reader) -> tuple[bool, str]:
    fallbacks = int(r.get("mpc_validation", "fallbacks"))
    v = r.get("mpc_validation", "violation_kh")
    days = r.get("mpc_validation", "settings", "days")
    tol = r.get("system_identification", "mae_one_step_test_c")
    mean_k = v / (days * 24.0)
    ok = fallbacks == 0 and mean_k <= tol
    return ok, (f"{v:.2f} K·h of violations over {days:g} days, a time-mean of {mean_k:.3f} K "
                f"against the ARX's one-step error {tol:.3f} K; {fallbacks} failed solves")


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
        parts.append(f"{name} up to {_pct(hi)} ({hi - paper:+.1f} points; seed spread "
                     f"{spread:.1f}){_undecided_note(oks[-1], spread, paper)}")  # fmt: skip
    return _all(oks), "; ".join(parts) + f"; paper {paper:g} %"


def _close(r: Reader) -> tuple[bool, str]:
    mean = {m: r.get("energy_occupant", f"cost_reduction_{m}_pct") for m in ("pbo", "cpbo")}
    spreads = {m: _seed_spread(r, "energy_occupant", f"cost_reduction_{m}")[2]
               for m in ("pbo", "cpbo")}  # fmt: skip
    diff, tol = mean["pbo"] - mean["cpbo"], min(spreads.values())
    return abs(diff) <= tol, (f"mean reduction static {_pct(mean['pbo'])}, contextual "
                              f"{_pct(mean['cpbo'])}: {diff:+.1f} points against the smaller "
                              f"seed spread {tol:.1f}")  # fmt: skip


def _lowest_threshold(r: Reader) -> tuple[bool, str]:
    key = "cheapest_daytime_price_eur_per_kwh"  # a property of the price: either section's
    p_min = r.optional("energy_occupant", key)
    p_min = r.get("context_mapping", key) if p_min is None else p_min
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
                f"{hi - paper:+.1f} points{against}")


def _beats_baseline(r: Reader) -> tuple[bool, str]:
    e = r.get("energy_occupant", "cost_reduction_cpbo_pct")
    c = r.get("comfort_occupant", "improvement_cpbo_mean_pct")
    return e > 0 and c > 0, (f"mean over seeds: cost {_pct(e)} below the baseline's (energy "
                             f"occupant), discomfort {_pct(c)} below (comfort occupant)")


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
    text = f"dθ2*/dz = {slope:+.2f} °C/°C against {threshold:.2f}"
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
    w = "online_week"
    q45 = r.get(w, "q_d45")
    c44, c45 = r.get(w, "cost_d44_eur"), r.get(w, "cost_d45_eur")
    b44, b45 = r.get(w, "effective_lower_d44_c"), r.get(w, "effective_lower_d45_c")
    b43 = r.optional(w, "effective_lower_d43_c")
    seed = r.optional(w, "seed")
    ok = q45 == 1 and c45 < c44 and b44 > b45
    return ok, (f"{f'seed {seed:g}: ' if seed is not None else ''}q45 = {q45:g}; cost day 44 "
                f"{c44:.0f}, day 45 {c45:.0f} EUR; daytime lower bound that acts: day 44 "
                f"{b44:.1f}, day 45 {b45:.1f}" + (f", day 43 {b43:.1f} °C" if b43 is not None
                                                   else " °C"))  # fmt: skip


def _context_range(r: Reader) -> tuple[bool, str]:
    lo, hi = (float(v) for v in r.raw("context_mapping", "z_seen_c"))
    return -10.0 <= lo and hi <= 10.0, f"z from {lo:.1f} to {hi:.1f} °C over the tuning days"


def _paper_size(r: Reader) -> tuple[bool, str]:
    sizes = {s: (r.get(s, "n_seeds"), r.get(s, "n_days")) for s in ("energy_occupant",
                                                                    "comfort_occupant")}
    ok = all(n == 8 and d == 60 for n, d in sizes.values())
    return ok, "; ".join(f"{s.split('_')[0]}: {n:g} seeds × {d:g} days"
                         for s, (n, d) in sizes.items())  # fmt: skip


_SEED_WHY = ("the seed spread (max − min over the seeds) of the same number: a claim about "
             "the best of a handful of runs moves by about that much when the seeds change")
_ORDER = "none: an ordering of two recorded numbers"

CLAIMS: tuple[Claim, ...] = (
    Claim(key="arx_train_mae", where="Sec. 4.1.1, Fig. 2", notebook="01_system_identification",
          paper="The ARX model's open-loop MAE on the training data is 0.21 °C.",
          criterion="|ours − 0.21 °C| ≤ tolerance",
          tolerance="our FMU's zone-temperature RMSE against BOPTEST's own FMU (calibration, "
                    "baseline control, days 29-37): one model fed the same inputs errs on the "
                    "two buildings by amounts that differ by at most the buildings' mean "
                    "distance, which the RMSE bounds",
          decide=_arx_mae("mae_train_c")),
    Claim(key="arx_test_mae", where="Sec. 4.1.1, Fig. 2", notebook="01_system_identification",
          paper="Its open-loop MAE over two weeks of test data under the baseline controller "
                "is 0.30 °C.",
          criterion="|ours − 0.30 °C| ≤ tolerance",
          tolerance="as for the training error: our FMU's calibration RMSE",
          decide=_arx_mae("mae_test_c")),
    Claim(key="mpc_cheaper", where="Sec. 4.1.2, Fig. 3 (caption)", notebook="02_mpc_validation",
          paper="The economic MPC at a lower bound of 20 °C heats the week from day 43 for "
                "less than the baseline controller.",
          criterion="cost saving of the week > 0",
          tolerance="none: the paper gives no number, the sign is the claim",
          decide=_mpc_cheaper),
    Claim(key="mpc_constraints", where="Sec. 4.1.2", notebook="02_mpc_validation",
          paper="Soft bounds with weight 1000 strongly discourage violations: the MPC keeps "
                "the temperature within its bounds.",
          criterion="no failed solve, and the violations' time-mean over the week ≤ tolerance",
          tolerance="the ARX's one-step prediction error on the test data: the MPC re-plans "
                    "every 900 s, so the realised temperature misses a bound it plans to hold "
                    "by about that error; more than that is not model mismatch",
          decide=_mpc_constraints),
    Claim(key="tuners_below_baseline", where="Sec. 5.1, Fig. 4", notebook="03_energy_occupant",
          paper="The baseline has the highest cumulative cost; both PBO and contextual PBO "
                "achieve the lowest.",
          criterion="every seed of both tuners ends the run with a lower cumulative cost than "
                    "the baseline",
          tolerance="none: a sign on every seed (the recorded numbers are the run's end, not "
                    "every day of it)",
          decide=_below_baseline),
    Claim(key="energy_up_to_18_6", where="Sec. 5.1, Fig. 4", notebook="03_energy_occupant",
          paper="Both tuners reduce the cost by up to 18.6 % against the baseline.",
          criterion="for each tuner, |best seed's reduction − 18.6 %| ≤ tolerance",
          tolerance=_SEED_WHY, decide=_up_to_18_6),
    Claim(key="energy_tuners_close", where="Sec. 5.1, Fig. 4", notebook="03_energy_occupant",
          paper="The performance of static and contextual PBO is close.",
          criterion="|mean reduction of static − of contextual PBO| ≤ tolerance",
          tolerance="the smaller of the two tuners' seed spreads: a difference within it is "
                    "within what reseeding one tuner moves",
          decide=_close),
    Claim(key="energy_lowest_threshold", where="Sec. 5.1", notebook="03_energy_occupant",
          paper="The optimal strategy is always the lowest price threshold with a small "
                "lower bound.",
          criterion="both tuners' last-week mean θ1 lies below the cheapest daytime price, so "
                    "every daytime price exceeds θ1 and the bound is 20 °C whatever θ2: the "
                    "controller of the lowest threshold with the smallest bound",
          tolerance="none: a comparison with a property of the price profile",
          decide=_lowest_threshold),
    Claim(key="running_average_decreases", where="Sec. 5.1, Fig. 4",
          notebook="03_energy_occupant",
          paper="All methods' running-average cost decreases over time (winter to spring).",
          criterion="the running average decreases for the baseline, static and contextual "
                    "PBO (the package's test of a decreasing trend, recorded as 0/1)",
          tolerance="none: a recorded yes/no", decide=_running_average),
    Claim(key="comfort_up_to_23", where="Abstract, Sec. 5.2, Fig. 5",
          notebook="04_comfort_occupant",
          paper="Contextual PBO improves the comfort occupant's utility by up to 23 % over "
                "the baseline.",
          criterion="|best seed's improvement − 23 %| ≤ tolerance",
          tolerance=_SEED_WHY, decide=_up_to_23),
    Claim(key="cpbo_beats_baseline", where="Abstract, Secs. 1, 6",
          notebook="04_comfort_occupant",
          paper="Contextual PBO outperforms the baseline controller.",
          criterion="mean over seeds: contextual PBO's cumulative loss below the baseline's "
                    "for both occupants",
          tolerance="none: a sign", decide=_beats_baseline),
    Claim(key="pbo_worse_in_several", where="Sec. 5.2, Fig. 5", notebook="04_comfort_occupant",
          paper="Static PBO has a higher cost than the baseline in several simulations.",
          criterion=f"static PBO worse than the baseline in at least {SEVERAL} seeds",
          tolerance="none: a count ('several' read as at least two)", decide=_pbo_worse),
    Claim(key="pbo_more_variable", where="Sec. 5.2, Fig. 5", notebook="04_comfort_occupant",
          paper="Static PBO averages over the contexts, which results in high variability.",
          criterion="static PBO's seed spread of the improvement exceeds contextual PBO's",
          tolerance=_ORDER, decide=_pbo_variable),
    Claim(key="cpbo_beats_pbo", where="Sec. 1, Sec. 5.2, Fig. 5", notebook="04_comfort_occupant",
          paper="Contextual PBO outperforms its static counterpart.",
          criterion="contextual PBO's median improvement over the seeds exceeds static PBO's "
                    "(comfort occupant; for the energy occupant the paper calls them close)",
          tolerance=_ORDER, decide=_beats_pbo),
    Claim(key="theta2_flat_energy", where="Sec. 5.2, Fig. 6",
          notebook="05_context_theta_mapping",
          paper="For the energy occupant θ2* does not depend on z (a nearly constant line).",
          criterion="|dθ2*/dz over the contexts seen| ≤ threshold",
          tolerance=f"threshold = {SLOPE_FRACTION:g} × the slope of the comfort occupant's "
                    "target z + 20 °C clipped to Θ over the same contexts: one threshold "
                    "separates 'rises' from 'nearly constant', a line rising less than a "
                    "quarter as fast as the target it is contrasted with",
          decide=_flat_energy),
    Claim(key="theta2_rises_comfort", where="Sec. 5.2, Fig. 6",
          notebook="05_context_theta_mapping",
          paper="For the comfort occupant θ2* increases with the outdoor temperature.",
          criterion="dθ2*/dz over the contexts seen ≥ threshold",
          tolerance="the same threshold as for the energy occupant",
          decide=_rises_comfort),
    Claim(key="day45_example", where="Sec. 5.1, Fig. 3 (text)", notebook="03_energy_occupant",
          paper="At the end of day 45 the occupant prefers today (q45 = 1), day 45 being "
                "cheaper than day 44, which cost more because the tuner explored a higher "
                "lower bound.",
          criterion="in the recorded week of online tuning: q45 = 1, cost45 < cost44, and the "
                    "daytime lower bound that acts is higher on day 44 than on day 45",
          tolerance="none: comparisons within one recorded run (seed stated)",
          decide=_day45),
    Claim(key="context_range", where="Sec. 4.2", notebook="05_context_theta_mapping",
          paper="The context z varies within [−10 °C, 10 °C].",
          criterion="every tuning day's z lies in [−10, 10] °C",
          tolerance="none: an interval check", decide=_context_range),
    Claim(key="eight_runs_two_months", where="Secs. 5.1-5.2",
          notebook="03_energy_occupant, 04_comfort_occupant",
          paper="Each method is simulated eight times over two months.",
          criterion="8 seeds × 60 days for both occupants",
          tolerance="none: the run's size (a quick run does not hold it)",
          decide=_paper_size),
)  # fmt: skip


def claim(key: str) -> Claim:
    """The claim named ``key`` (a KeyError listing the names when there is none)."""
    for c in CLAIMS:
        if c.key == key:
            return c
    raise KeyError(f"no claim {key!r}; the claims are {[c.key for c in CLAIMS]}")


def evaluate(numbers: dict[str, Any], protocol: str = "occupied") -> list[Verdict]:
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
            ok, measured = c.decide(r)
            verdict = UNDECIDED if ok is None else HOLDS if ok else FAILS
        except Missing as e:
            verdict, measured = NOT_EVALUATED, f"{e}"
        if protocol != "occupied" and not r.twinned:
            verdict, measured = SAME, ""
        out.append(Verdict(c, protocol, verdict, measured))
    return out


def counts(verdicts: list[Verdict]) -> dict[str, int]:
    """How many verdicts hold, do not hold, are undecided, are not evaluated."""
    return {v: sum(x.verdict == v for x in verdicts)
            for v in (HOLDS, FAILS, UNDECIDED, NOT_EVALUATED)}  # fmt: skip


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _verdict_text(v: Verdict) -> str:
    return {HOLDS: "holds", FAILS: "**does not hold**", UNDECIDED: "*undecided*",
            NOT_EVALUATED: "not evaluated", SAME: "same"}[v.verdict]  # fmt: skip


def markdown_table(numbers: dict[str, Any], *, full: bool = True,
                   keys: tuple[str, ...] | None = None) -> str:
    """The claims as a Markdown table: the paper, the criterion (with tolerance when
    ``full``), what we measured and the verdict under both protocols."""
    occ = evaluate(numbers, "occupied")
    every = {v.claim.key: v for v in evaluate(numbers, "everyday")}
    if full:
        head = ["| claim | paper | criterion | tolerance and why | measured (default protocol) "
                "| verdict | every-day protocol |", "|---|---|---|---|---|---|---|"]
    else:
        head = ["| paper | measured (default protocol) | verdict | every-day protocol |",
                "|---|---|---|---|"]
    rows = []
    for v in occ:
        c = v.claim
        if keys is not None and c.key not in keys:
            continue
        e = every[c.key]
        e_text = _verdict_text(e) + (f": {e.measured}" if e.verdict in (FAILS, UNDECIDED) else "")
        if full:
            rows.append(f"| `{c.key}` ({c.where}) | {_cell(c.paper)} | {_cell(c.criterion)} | "
                        f"{_cell(c.tolerance)} | {_cell(v.measured)} | {_verdict_text(v)} | "
                        f"{_cell(e_text)} |")
        else:
            rows.append(f"| {_cell(c.paper)} ({c.where}) | {_cell(v.measured)} | "
                        f"{_verdict_text(v)} | {_cell(e_text)} |")
    return "\n".join(head + rows)


def _verb(n: int, one: str, many: str) -> str:
    return one if n == 1 else many


def summary_sentence(numbers: dict[str, Any], protocol: str = "occupied") -> str:
    """One sentence: how many claims hold, which do not and why (measured)."""
    vs = evaluate(numbers, protocol)
    n = counts(vs)
    text = (f"Of the paper's {len(vs)} claims, {n[HOLDS]} {_verb(n[HOLDS], 'holds', 'hold')} "
            f"on our building under the {PROTOCOL_LABEL[protocol]} protocol, {n[FAILS]} "
            f"{_verb(n[FAILS], 'does', 'do')} not, {n[UNDECIDED]} "
            f"{_verb(n[UNDECIDED], 'is', 'are')} undecided (the seeds spread more than the "
            f"claimed number) and {n[NOT_EVALUATED]} "
            f"{_verb(n[NOT_EVALUATED], 'is', 'are')} not evaluated (a number it needs is not "
            "recorded)")
    failing = [v for v in vs if v.verdict == FAILS]
    if failing:
        text += ". Not holding: " + "; ".join(f"`{v.claim.key}` ({v.measured})" for v in failing)
    undecided = [v for v in vs if v.verdict == UNDECIDED]
    if undecided:
        text += ". Undecided: " + "; ".join(f"`{v.claim.key}` ({v.measured})"
                                            for v in undecided)  # fmt: skip
    return text + "."


def notebook_markdown(numbers: dict[str, Any], notebook: str) -> str:
    """The claims whose numbers ``notebook`` records, judged on ``numbers``: the generated
    text a notebook displays at its end."""
    mine = tuple(c.key for c in CLAIMS if notebook in c.notebook)
    if not mine:
        raise ValueError(f"no claim reads numbers of notebook {notebook!r}")
    lines = ["**The paper's claims, judged on this run** (criteria and tolerances: "
             "`cpbo_lite.claims`, and `figures/REPRODUCTION.md`):", ""]
    every = {v.claim.key: v for v in evaluate(numbers, "everyday")}
    for v in evaluate(numbers, "occupied"):
        if v.claim.key not in mine:
            continue
        e = every[v.claim.key]
        line = (f"* *{v.claim.paper}* — {v.verdict}: {v.measured}. Criterion: "
                f"{v.claim.criterion}; tolerance: {v.claim.tolerance}.")
        if e.verdict != SAME:
            line += f" Every-day protocol: {e.verdict}" + (f" ({e.measured})." if e.measured
                                                           else ".")  # fmt: skip
        lines.append(line)
    return "\n".join(lines)


#: The README's generated results block lies between these two lines.
README_BEGIN = "<!-- results table: generated from figures/numbers.json by cpbo_lite.claims -->"
README_END = "<!-- end of the generated results table -->"


def readme_block(numbers: dict[str, Any]) -> str:
    """The README's results: the claims (short form) and the summary sentence."""
    return "\n".join([README_BEGIN, "", markdown_table(numbers, full=False), "",
                      summary_sentence(numbers), "", README_END])  # fmt: skip


def replace_block(text: str, block: str, begin: str, end: str, *, what: str) -> str:
    """``text`` with the lines from ``begin`` to ``end`` replaced by ``block`` (which starts
    with ``begin`` and ends with ``end``); a ValueError naming ``what`` if the markers are
    not there once each."""
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"{what} must hold the markers {begin!r} and {end!r} once each, in "
                         "that order")
    head, rest = text.split(begin, 1)
    return head + block + rest.split(end, 1)[1]

