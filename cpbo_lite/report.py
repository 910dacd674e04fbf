"""The one table of targets: the notebooks, their sections and figures, every number a band
or a report reads, the paper's claims and the study's findings.

* :data:`NOTEBOOKS` (and :data:`STUDY_NOTEBOOK`): the pipeline's notebooks, in order;
* :data:`FIGURES`: every figure a notebook makes, its caption and that notebook;
* :data:`SECTIONS`: every section of ``figures/numbers.json``, the notebook that records it,
  its figure, whether it runs on the building's FMU and whether it exists once per protocol;
* :data:`TARGETS`: recorded numbers with the paper's value (typed once, in the ``PAPER_*``
  constants and in :mod:`cpbo_lite.config`), the band a full and a quick run must hold them
  to and why (:func:`check`, CI's band test), their kind, and the label of the headline
  numbers reported for both protocols;
* :data:`CLAIMS`: each claim of the paper's Sections 4-5 in words (what the paper says, the
  criterion, the tolerance and why, its figure and kind); :mod:`cpbo_lite.claims` decides
  each from the numbers;
* :data:`FINDINGS`: the paper's findings the study (:mod:`cpbo_lite.study`) re-tests on more
  seeds.

The reports that read it are written by :mod:`cpbo_lite.reproduction`; the site's index and
captions by :mod:`cpbo_lite.site`. A target, a claim and a finding each have a *kind*:
:data:`FINDING` (a result the paper reports), :data:`SETUP` (a check of the run's setup: its
size, the context range, the calibration of our FMU) or :data:`ILLUSTRATION` (an example the
paper describes, e.g. its day 45).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from . import config
from .numbers import section_name

INF = math.inf

#: The pipeline's notebooks, in order.
NOTEBOOKS: tuple[str, ...] = (
    "00_contextual_pbo",
    "01_system_identification",
    "02_mpc_validation",
    "03_energy_occupant",
    "04_comfort_occupant",
    "05_context_theta_mapping",
)
#: The artifact's own study beyond the paper (clairvoyant tuner, robustness): not part of the
#: default run; ``python -m cpbo_lite.pipeline --study`` (``make study``) runs it.
STUDY_NOTEBOOK: str = "06_study"

#: Kinds of a target, a claim or a finding.
FINDING, SETUP, ILLUSTRATION = "finding", "setup check", "illustration"
KINDS: tuple[str, ...] = (FINDING, SETUP, ILLUSTRATION)


# --- figures -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Figure:
    """A figure of the run: file stem, caption, and the notebook that makes it."""

    stem: str
    caption: str
    notebook: str


#: Every figure a run makes, in the site index's order.
FIGURES: tuple[Figure, ...] = (
    Figure("fig1_problem_setting", "Fig. 1. The problem setting: each day the occupant "
           "compares today with yesterday, and the tuner sets tomorrow's MPC parameters.",
           "00_contextual_pbo"),
    Figure("fig2_system_id", "Fig. 2. Zone temperature, measured and predicted open loop by "
           "the ARX(10) model, on the training and the test data.", "01_system_identification"),
    Figure("fig3_closed_loop_week", "Fig. 3a. The economic MPC against the building's "
           "baseline controller over one week at a fixed lower bound of 20 °C (the paper's "
           "caption).", "02_mpc_validation"),
    Figure("fig3b_online_week", "Fig. 3b. A week of online tuning: contextual PBO for the "
           "energy-focused occupant, θ chosen daily, with each day's cost and answer (the "
           "paper's Sec. 5.1).", "03_energy_occupant"),
    Figure("fig4_energy_occupant", "Fig. 4. Energy-focused occupant: cumulative and "
           "running-average cost of the baseline, PBO and contextual PBO, beside the best "
           "constant θ in hindsight and the rule θ2 = clip(z + 20 °C).", "03_energy_occupant"),
    Figure("fig5_comfort_boxplot", "Fig. 5. Comfort-focused occupant: improvement over the "
           "baseline, per seed, beside the best constant θ in hindsight and the rule θ2 = "
           "clip(z + 20 °C).", "04_comfort_occupant"),
    Figure("comfort_mechanism", "Why the comfort result holds or fails: θ2 chosen per day "
           "against z + 20 °C (hollow where θ1 masks θ2), and the daytime mean's departure "
           "from the Tuesday-Friday trend by day of the week (Mondays after the weekend).",
           "04_comfort_occupant"),
    Figure("fig6_context_theta2", "Fig. 6. What contextual PBO learned: the best daytime lower "
           "bound θ2* against the context z.", "05_context_theta_mapping"),
    Figure("price_day", "One day of the heating price (BOPTEST's DK1 shape mapped onto Θ1), "
           "with the cheapest daytime price marked: θ2 acts only for θ1 at or above it.",
           "02_mpc_validation"),
    Figure("toy_mle", "Toy problem: the true utility and the maximum-likelihood model after "
           "eight days.", "00_contextual_pbo"),
    Figure("toy_confidence", "Toy problem: the confidence set and the optimistic improvement "
           "at today's context.", "00_contextual_pbo"),
    Figure("toy_regret", "Toy problem: Algorithm 1, contextual against static PBO and the best "
           "fixed θ in hindsight, and their cumulative regret.", "00_contextual_pbo"),
    Figure("toy_settings", "Toy problem: what B, β and the lengthscale do.", "00_contextual_pbo"),
    Figure("calibration", "Our building FMU against BOPTEST's reference trajectories "
           "(calibration).", "01_system_identification"),
    Figure("fig7_clairvoyant", "Fig. 7 (the artifact's study, not the paper's): cumulative "
           "utility of the baseline, both tuners and a clairvoyant tuner, and the tuners' "
           "instantaneous regret for one seed.", STUDY_NOTEBOOK),
    Figure("fig8_robustness", "Fig. 8 (the artifact's study, not the paper's): improvement "
           "over the baseline with more seeds and with noisy answers, and contextual minus "
           "static PBO across tuner settings.", STUDY_NOTEBOOK),
)  # fmt: skip


# --- sections ------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Section:
    """A section of ``numbers.json``: the notebook that records it and its main figure."""

    name: str
    notebook: str
    figure: str | None
    fmu: bool = True  #: False: computed without any building (records no FMU, needs none)
    twinned: bool = False  #: True: recorded once per protocol (suffix ``_everyday``)


#: The section of the variant whose beta grows as sqrt(t) (notebook 04), beside the
#: default's constant beta.
SQRT_BETA_SECTION = "comfort_occupant_sqrt_beta"
#: The sections of every tuned day of an occupant's sweep (notebooks 03 and 04): the MPC's
#: bound violations (:func:`cpbo_lite.violations.violation_numbers`) and, for the energy
#: occupant, the day-45 mechanism over the seeds (:func:`cpbo_lite.analysis.exploration_numbers`).
ENERGY_DAYS_SECTION = "energy_occupant_days"
COMFORT_DAYS_SECTION = "comfort_occupant_days"

SECTIONS: tuple[Section, ...] = (
    Section(name="contextual_pbo_toy", notebook="00_contextual_pbo", figure="toy_regret",
            fmu=False),
    Section(name="calibration", notebook="01_system_identification", figure="calibration"),
    Section(name="system_identification", notebook="01_system_identification",
            figure="fig2_system_id"),
    Section(name="mpc_validation", notebook="02_mpc_validation", figure="fig3_closed_loop_week"),
    Section(name="energy_occupant", notebook="03_energy_occupant", figure="fig4_energy_occupant",
            twinned=True),
    Section(name="online_week", notebook="03_energy_occupant", figure="fig3b_online_week"),
    Section(name="comfort_occupant", notebook="04_comfort_occupant",
            figure="fig5_comfort_boxplot", twinned=True),
    Section(name=SQRT_BETA_SECTION, notebook="04_comfort_occupant", figure=None),
    Section(name=ENERGY_DAYS_SECTION, notebook="03_energy_occupant", figure="fig3b_online_week",
            twinned=True),
    Section(name=COMFORT_DAYS_SECTION, notebook="04_comfort_occupant", figure=None,
            twinned=True),
    Section(name="context_mapping", notebook="05_context_theta_mapping",
            figure="fig6_context_theta2", twinned=True),
    Section(name="study", notebook=STUDY_NOTEBOOK, figure="fig7_clairvoyant"),
)  # fmt: skip

#: Sections that exist once per protocol.
TWINNED_SECTIONS: tuple[str, ...] = tuple(s.name for s in SECTIONS if s.twinned)
#: Sections computed without any building: they record no FMU and need none.
NO_FMU_SECTIONS: frozenset[str] = frozenset(s.name for s in SECTIONS if not s.fmu)


def section(name: str) -> Section:
    """The section ``name`` or a protocol's twin of it (a KeyError naming it when there is
    none)."""
    for s in SECTIONS:
        twins = {section_name(s.name, p) for p in config.PROTOCOLS} if s.twinned else {s.name}
        if name in twins:
            return s
    raise KeyError(f"no section {name!r} in cpbo_lite.report.SECTIONS")


# --- the paper's values --------------------------------------------------------------------
#: The paper's values, each typed once: the targets and the claims read them from here.
PAPER_ARX_MAE_TRAIN_C: float = 0.21  # Sec. 4.1.1
PAPER_ARX_MAE_TEST_C: float = 0.30  # Sec. 4.1.1
PAPER_COST_REDUCTION_MAX_PCT: float = 18.6  # Sec. 5.1, both tuners
PAPER_COMFORT_IMPROVEMENT_MAX_PCT: float = 23.0  # Abstract, Sec. 5.2
# The run's size (config.N_SEEDS seeds, config.TUNING_DAYS days) and the context range
# (config.CONTEXT_BOUNDS_C) are the paper's, typed once in cpbo_lite.config.

#: BOPTEST's own FMU of the test case, baseline controller over a year, by month [MWh]
#: (``../shared/docs/emulator-facts.md``): the references of the calibration's energy bands.
BOPTEST_FEB_MWH: float = 52.6
BOPTEST_MAR_MWH: float = 37.4


def literal(text: str) -> str:
    """``text`` as literal Markdown: its ``*`` escaped, so that the stars of θ2* and dθ2*/dz
    print as stars instead of pairing up into emphasis."""
    return text.replace("*", "\\*")


def cell(text: str) -> str:
    """``text`` as one cell of a Markdown table: literal (:func:`literal`), its ``|``
    escaped, on one line."""
    return literal(text).replace("|", "\\|").replace("\n", " ")


def signed(v: float) -> str:
    """``v`` as ``:g`` with a typographic minus (U+2212), as the paper writes it; a zero
    (also ``-0.0``) has no sign."""
    return f"{v + 0.0:g}".replace("-", "−")


def with_sign(v: float, decimals: int) -> str:
    """``v`` with ``decimals`` decimals and its sign, ``+`` or ``-`` (a difference, a slope);
    a value that rounds to zero at those decimals is printed without a sign (``0.00``, never
    ``-0.00`` or ``+0.00``)."""
    if not (isinstance(decimals, int) and 0 <= decimals <= 12):
        raise ValueError(f"decimals must be an integer in [0, 12], got {decimals!r}")
    text = f"{v:+.{decimals}f}"
    return text[1:] if float(text) == 0.0 else text


# --- the recorded numbers and their bands --------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Target:
    """A recorded number: the paper's value, the bands (full run, quick run) it must fall in
    and why, its kind, and its label when it is a headline number of both protocols.

    With ``relative_to`` (a key of the same section) the bands hold the relative deviation
    ``value / reference - 1`` instead of the value itself.
    """

    section: str
    key: str
    paper: float | None = None
    full: tuple[float, float] | None = None  # None: no band
    quick: tuple[float, float] | None = None  # None: not checked in quick runs
    why: str = ""
    kind: str = FINDING
    unit: str = ""
    relative_to: str | None = None
    headline: str | None = None  #: its row in the table of both protocols' numbers

    @property
    def notebook(self) -> str:
        """The notebook that records it (or the pipeline's step)."""
        return section(self.section).notebook

    @property
    def figure(self) -> str | None:
        """The figure of its section."""
        return section(self.section).figure

    def bounds(self, quick: bool) -> tuple[float, float] | None:
        return self.quick if quick else self.full

    def checked(self, numbers: dict[str, Any]) -> float | None:
        """The quantity the band holds: the value, or its deviation from ``relative_to``
        (None when a number is missing)."""
        v = lookup(numbers, self.section, self.key)
        if v is None or self.relative_to is None:
            return v
        ref = lookup(numbers, self.section, self.relative_to)
        return None if ref is None else v / ref - 1.0

    def holds(self, numbers: dict[str, Any], quick: bool) -> bool | None:
        """Whether the band of a full (or quick) run holds the number (None: a number is
        missing)."""
        v, (lo, hi) = self.checked(numbers), self.bounds(quick)
        return None if v is None else lo <= v <= hi


_SANITY = ("the upper end is a sanity limit far from any result (a broken meter or price "
           "would show there), not a claim")
_CAL_WHY = "our FMU against BOPTEST's own, baseline control from 20 °C on day 28"
_CAL = dict(section="calibration", kind=SETUP)


def _relative(key: str, rel: float, what: str, unit: str) -> Target:
    return Target(key=key, relative_to=f"{key}_boptest", full=(-rel, rel), quick=(-rel, rel),
                  unit=unit, why=f"{_CAL_WHY}: {what} within ±{100 * rel:.0f} % of BOPTEST's",
                  **_CAL)  # fmt: skip


_E, _C, _M = "energy_occupant", "comfort_occupant", "context_mapping"

TARGETS: tuple[Target, ...] = (
    Target(section="contextual_pbo_toy", key="regret_ratio", full=(0.0, 1.0), quick=(0.0, 1.0),
           why="Sec. 3 on a toy whose optimum moves with z: contextual PBO's cumulative regret "
               "(mean over seeds) is below static PBO's, ratio < 1"),
    Target(key="rmse_tzon_29_37_k", full=(0.0, 0.6), quick=(0.0, 0.6), unit="K",
           why=f"{_CAL_WHY}: zone air within 0.6 K RMSE of BOPTEST's, days 29-37", **_CAL),
    Target(key="min_occupied_35_37_c", full=(20.5, INF), quick=(20.5, INF), unit="°C",
           why=f"{_CAL_WHY}: weekday occupied-hour minimum, days 35-37 (BOPTEST 20.9 °C)",
           **_CAL),
    _relative("mean_q_28_35_kw", 0.20, "mean district heating, days 28-35", "kW"),
    _relative("mean_q_35_37_kw", 0.20, "mean district heating, days 35-37", "kW"),
    _relative("max_q_28_35_kw", 0.25, "peak district heating, days 28-35", "kW"),
    _relative("max_q_35_37_kw", 0.25, "peak district heating, days 35-37", "kW"),
    _relative("feb_mwh", 0.25, "February district heating", "MWh"),
    _relative("mar_mwh", 0.25, "March district heating", "MWh"),
    Target(section="system_identification", key="mae_train_c", paper=PAPER_ARX_MAE_TRAIN_C,
           full=(0.0, 0.30), quick=(0.0, 0.5), unit="°C",
           why="<= 0.30 °C on the full run; quick runs fit on fewer days"),
    Target(section="system_identification", key="mae_test_c", paper=PAPER_ARX_MAE_TEST_C,
           full=(0.0, 0.45), quick=(0.0, 0.8), unit="°C",
           why=f"<= 0.45 °C on the full run (paper {PAPER_ARX_MAE_TEST_C:.2f} on BOPTEST's own "
               "FMU)"),
    Target(section="mpc_validation", key="fallbacks", full=(0, 0), quick=(0, 0), kind=SETUP,
           why="every MPC solve of the week must succeed"),
    Target(section="mpc_validation", key="cost_saving_pct", full=(5.0, 60.0), unit="%",
           why=f"Fig. 3: the economic MPC at theta2 = 20 °C heats clearly (> 5 %) for less than "
               f"the 22 °C baseline; {_SANITY}"),
    Target(section="mpc_validation", key="violation_kh", full=(0.0, 7.0), quick=(0.0, 7.0),
           unit="K·h",
           why="soft bounds with weight 1000: at most 1 K·h a day of model-mismatch violation"),
    Target(section=_E, key="n_seeds", paper=config.N_SEEDS, kind=SETUP),
    Target(section=_E, key="n_days", paper=config.TUNING_DAYS, kind=SETUP),
    Target(section=_E, key="cost_reduction_pbo_pct", full=(5.0, 60.0), unit="%",
           headline="energy: static PBO's cost reduction, mean",
           why=f"Fig. 4: static PBO's cumulative cost is clearly (> 5 %) below the baseline's, "
               f"on average over the seeds; {_SANITY}"),
    Target(section=_E, key="cost_reduction_cpbo_pct", full=(5.0, 60.0), unit="%",
           headline="energy: contextual PBO's cost reduction, mean",
           why=f"Fig. 4: contextual PBO's cumulative cost is clearly (> 5 %, beyond the seed "
               f"spread of a few points) below the baseline's, on average over the seeds; "
               f"{_SANITY}"),
    Target(section=_E, key="cost_reduction_pbo_max_pct", paper=PAPER_COST_REDUCTION_MAX_PCT,
           full=(5.0, 60.0), unit="%", headline="energy: static PBO, best seed",
           why=f"paper: both tuners up to {PAPER_COST_REDUCTION_MAX_PCT:g} %; as for contextual "
               "PBO, the claim held is a clear saving (> 5 %)"),
    Target(section=_E, key="cost_reduction_cpbo_max_pct", paper=PAPER_COST_REDUCTION_MAX_PCT,
           full=(5.0, 60.0), unit="%", headline="energy: contextual PBO, best seed",
           why=f"paper: up to {PAPER_COST_REDUCTION_MAX_PCT:g} % on BOPTEST's FMU; on ours we "
               "hold the claim of a clear saving (> 5 %), not the value"),
    Target(section=_E, key="cost_reduction_weekdays_cpbo_pct", unit="%",
           headline="energy: contextual PBO's reduction on weekdays"),
    Target(section=_E, key="cost_reduction_weekends_cpbo_pct", unit="%",
           headline="energy: contextual PBO's reduction on weekends"),
    Target(section=_C, key="n_seeds", paper=config.N_SEEDS, kind=SETUP),
    Target(section=_C, key="n_days", paper=config.TUNING_DAYS, kind=SETUP),
    Target(section=_C, key="improvement_pbo_median_pct", unit="%",
           headline="comfort: static PBO's improvement, median"),
    Target(section=_C, key="improvement_pbo_min_pct", unit="%",
           headline="comfort: static PBO, worst seed"),
    Target(section=_C, key="improvement_cpbo_median_pct", unit="%",
           headline="comfort: contextual PBO's improvement, median"),
    Target(section=_C, key="improvement_cpbo_max_pct", paper=PAPER_COMFORT_IMPROVEMENT_MAX_PCT,
           full=(5.0, 100.0), unit="%", headline="comfort: contextual PBO, best seed",
           why=f"paper: up to {PAPER_COMFORT_IMPROVEMENT_MAX_PCT:g} %; the band holds a clear "
               "improvement on the baseline (> 5 %); the discomfort is >= 0, so 100 % is its "
               "ceiling. Whether ours matches the paper's value is the claim comfort_up_to_23 "
               "(REPRODUCTION.md)"),
    # why the results hold or fail (cpbo_lite.mechanism): reported for both protocols, no band
    # (what they explain is judged by the claims above)
    Target(section=_E, key="best_constant_improvement_pct", unit="%",
           headline="energy: best constant θ's cost reduction (hindsight)"),
    Target(section=_E, key="rule_improvement_pct", unit="%",
           headline="energy: the rule θ2 = clip(z + 20 °C)'s cost reduction"),
    Target(section=_E, key="weekday_improvement_cpbo_median_pct", unit="%",
           headline="energy: contextual PBO's reduction on weekdays, median"),
    Target(section=_E, key="setback_improvement_cpbo_median_pct", unit="%",
           headline="energy: contextual PBO against the setback baseline, median"),
    Target(section=_C, key="best_constant_improvement_pct", unit="%",
           headline="comfort: best constant θ's improvement (hindsight)"),
    Target(section=_C, key="rule_improvement_pct", unit="%",
           headline="comfort: the rule θ2 = clip(z + 20 °C)'s improvement"),
    Target(section=_C, key="learning_share_cpbo_median",
           headline="comfort: contextual PBO's learning share, median (1 = the rule)"),
    Target(section=_C, key="weekday_improvement_cpbo_median_pct", unit="%",
           headline="comfort: contextual PBO's improvement on weekdays, median"),
    Target(section=_C, key="setback_improvement_cpbo_median_pct", unit="%",
           headline="comfort: contextual PBO against the setback baseline, median"),
    Target(section=_C, key="setback_weekend_share",
           headline="comfort: weekends' share of the setback baseline's discomfort"),
    Target(section=_C, key="monday_offset_k", unit="K",
           headline="comfort: Monday's daytime mean against the Tue-Fri trend"),
    Target(section=_C, key="theta1_masked_days_share_cpbo",
           headline="comfort: share of contextual PBO's days with θ2 masked by θ1"),
    Target(section=_M, key="theta2_slope_comfort", full=(0.0, INF), unit="°C/°C",
           headline="dθ2*/dz, comfort occupant",
           why="Fig. 6: for the comfort occupant theta2* rises with the outdoor temperature"),
    Target(section=_M, key="theta2_slope_energy", paper=0.0, full=(-0.15, 0.15), unit="°C/°C",
           headline="dθ2*/dz, energy occupant",
           why="Fig. 6: for the energy occupant theta2* is nearly constant in z"),
    Target(section=_M, key="theta2_active_share_comfort",
           headline="share of θ* where θ2 acts, comfort"),
    Target(section=_M, key="theta2_active_share_energy",
           headline="share of θ* where θ2 acts, energy"),
)  # fmt: skip

#: The targets with a band (CI holds a run's numbers to them).
BANDS: tuple[Target, ...] = tuple(t for t in TARGETS if t.full is not None)
#: The numbers reported for both protocols side by side.
HEADLINE: tuple[Target, ...] = tuple(t for t in TARGETS if t.headline is not None)


def target(section_name: str, key: str) -> Target:
    """The target ``section.key`` (a KeyError naming it when there is none)."""
    for t in TARGETS:
        if t.section == section_name and t.key == key:
            return t
    raise KeyError(f"no target {section_name}.{key}; the targets are in "
                   "cpbo_lite.report.TARGETS")  # fmt: skip


def band(section_name: str, key: str) -> Target:
    """The target ``section.key`` with its band (a KeyError naming it when it has none)."""
    t = target(section_name, key)
    if t.full is None:
        raise KeyError(f"no band for {section_name}.{key}")
    return t


def paper_value(section_name: str, key: str) -> float:
    """The paper's value of ``section.key`` (from its target)."""
    p = target(section_name, key).paper
    if p is None:
        raise KeyError(f"the paper states no value for {section_name}.{key}")
    return p


def lookup(numbers: dict[str, Any], section_name: str, key: str) -> float | None:
    """``numbers[section][key]`` or None when it was not recorded."""
    v = numbers.get(section_name, {}).get(key)
    return None if v is None else float(v)


def check(
    numbers: dict[str, Any], *, quick: bool, sections: tuple[str, ...] | None = None
) -> list[str]:
    """Messages for every number outside its band (or missing); [] when all hold.

    A section that is absent (its notebook has not run) is reported as missing. ``sections``
    restricts the check to those sections (default: all).
    """
    problems = []
    for b in BANDS:
        bounds = b.bounds(quick)
        if bounds is None or (sections is not None and b.section not in sections):
            continue
        v = b.checked(numbers)
        lo, hi = bounds
        name = f"{b.section}.{b.key}"
        if v is None:
            missing = name if lookup(numbers, b.section, b.key) is None else (
                f"{b.section}.{b.relative_to}")
            problems.append(f"{missing} missing (notebook {b.notebook} did not record it)")
        elif not b.holds(numbers, quick):
            if b.relative_to is None:
                what = f"{name} = {v:.4g} {b.unit}"
            else:
                value = lookup(numbers, b.section, b.key)
                what = (f"{name} = {value:.4g} {b.unit}, {100 * v:+.1f} % of "
                        f"{b.section}.{b.relative_to}")
            problems.append(
                f"{what} outside its band [{lo}, {hi}] (notebook {b.notebook}; {b.why})"
            )
    return problems


# --- the paper's claims --------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Claim:
    """One claim of the paper in words; :mod:`cpbo_lite.claims` decides it."""

    key: str  #: short name
    where: str  #: where the paper says it
    statement: str  #: what the paper says
    criterion: str  #: the criterion, in words
    tolerance: str  #: the tolerance of a number and why ("none: ..." for orderings, counts)
    notebook: str  #: the notebook(s) that record the numbers
    figure: str | None  #: the figure that shows it
    kind: str = FINDING


#: "Several" runs (the paper's Sec. 5.2; the claims and the study): at least this many seeds.
SEVERAL: int = 2
#: "Rare" (claim ``mpc_constraints``): on at most one day in twenty, i.e. this percentile of
#: the days' violations [%] is within the tolerance. A convention fixed before any run.
RARE_PERCENTILE: float = 95.0
#: Hours of a day over which the MPC can miss its bound by the model's one-step error
#: (claim ``mpc_constraints``: the day's tolerance is this times that error) [h].
DAY_H: float = 24.0
#: Fraction of the comfort occupant's target slope that separates "rises with z" from "nearly
#: constant" (claims ``theta2_rises_comfort`` and ``theta2_flat_energy``).
SLOPE_FRACTION: float = 0.25

_SEED_WHY = ("the seed spread (max − min over the seeds) of the same number: a claim about "
             "the best of a handful of runs moves by about that much when the seeds change")
_ORDER = "none: an ordering of two recorded numbers"
#: The highest price of Θ1 [EUR/kWh] and how many steps of a fully open valve at it cost as
#: much as 1 K·h of slack (3600 / 900 steps of 1 K, each weighted SLACK_WEIGHT).
_P_MAX = config.THETA1_BOUNDS_EUR_PER_KWH[1]
_WORTH_STEPS = 3600.0 / config.STEP_S * config.SLACK_WEIGHT / _P_MAX
_LO_Z, _HI_Z = config.CONTEXT_BOUNDS_C

CLAIMS: tuple[Claim, ...] = (
    Claim(key="arx_train_mae", where="Sec. 4.1.1, Fig. 2", notebook="01_system_identification",
          figure="fig2_system_id",
          statement=f"The ARX model's open-loop MAE on the training data is "
                    f"{PAPER_ARX_MAE_TRAIN_C:.2f} °C.",
          criterion=f"|ours − {PAPER_ARX_MAE_TRAIN_C:.2f} °C| ≤ tolerance",
          tolerance="our FMU's zone-temperature RMSE against BOPTEST's own FMU (calibration, "
                    "baseline control, days 29-37): one model fed the same inputs errs on the "
                    "two buildings by amounts that differ by at most the buildings' mean "
                    "distance, which the RMSE bounds"),
    Claim(key="arx_test_mae", where="Sec. 4.1.1, Fig. 2", notebook="01_system_identification",
          figure="fig2_system_id",
          statement=f"Its open-loop MAE over two weeks of test data under the baseline "
                    f"controller is {PAPER_ARX_MAE_TEST_C:.2f} °C.",
          criterion=f"|ours − {PAPER_ARX_MAE_TEST_C:.2f} °C| ≤ tolerance",
          tolerance="as for the training error: our FMU's calibration RMSE"),
    Claim(key="mpc_cheaper", where="Sec. 4.1.2, Fig. 3 (caption)", notebook="02_mpc_validation",
          figure="fig3_closed_loop_week",
          statement="The economic MPC at a lower bound of 20 °C heats the week from day 43 for "
                    "less than the baseline controller.",
          criterion="cost saving of the week > 0",
          tolerance="none: the paper gives no number, the sign is the claim"),
    Claim(key="mpc_constraints", where="Sec. 4.1.2",
          notebook="02_mpc_validation, 03_energy_occupant, 04_comfort_occupant",
          figure="fig3b_online_week",
          statement="Soft bounds with weight 1000 strongly discourage violations: the MPC "
                    "keeps the temperature within its bounds.",
          criterion="over every day of every tuned run of both occupants (K·h per day, lower "
                    "and upper bound, `cpbo_lite.violations`), and the fixed-20 °C week: no "
                    "failed solve, and the MPC's own violation (what is not the building's "
                    "heating capacity: a lower bound missed with the valve fully open on the "
                    f"step and the {config.N_ARX} steps before it, the ARX model's order, or the "
                    "upper bound with it closed) is "
                    f"within the tolerance on the {RARE_PERCENTILE:g}th percentile of the days "
                    "(rare: at most one day in twenty) and in the week's mean. Violations the "
                    "building's capacity explains are reported apart and do not count",
          tolerance=f"{DAY_H:g} h × the ARX's one-step prediction error on the test data "
                    f"per day. The weight {config.SLACK_WEIGHT:g} per K and step against a "
                    f"price of at most {_P_MAX:g} EUR/kWh per step of a fully open valve means "
                    "that avoiding 1 K·h of violation is worth a fully open valve for "
                    f"~{_WORTH_STEPS:,.0f} steps: the MPC plans "
                    "no violation it can avoid, so what remains beside capacity is the model "
                    "missing its plan by about its one-step error at each re-plan (every 900 s),"
                    " at most every step of the day; more than that is a violation the MPC "
                    "chose"),
    Claim(key="tuners_below_baseline", where="Sec. 5.1, Fig. 4", notebook="03_energy_occupant",
          figure="fig4_energy_occupant",
          statement="The baseline has the highest cumulative cost; both PBO and contextual "
                    "PBO achieve the lowest.",
          criterion="every seed of both tuners ends the run with a lower cumulative cost than "
                    "the baseline",
          tolerance="none: a sign on every seed (the recorded numbers are the run's end, not "
                    "every day of it)"),
    Claim(key="energy_up_to_18_6", where="Sec. 5.1, Fig. 4", notebook="03_energy_occupant",
          figure="fig4_energy_occupant",
          statement=f"Both tuners reduce the cost by up to {PAPER_COST_REDUCTION_MAX_PCT:g} % "
                    "against the baseline.",
          criterion=f"for each tuner, |best seed's reduction − "
                    f"{PAPER_COST_REDUCTION_MAX_PCT:g} %| ≤ tolerance",
          tolerance=_SEED_WHY),
    Claim(key="energy_tuners_close", where="Sec. 5.1, Fig. 4", notebook="03_energy_occupant",
          figure="fig4_energy_occupant",
          statement="The performance of static and contextual PBO is close.",
          criterion="|mean reduction of static − of contextual PBO| ≤ tolerance",
          tolerance="the smaller of the two tuners' seed spreads: a difference within it is "
                    "within what reseeding one tuner moves"),
    Claim(key="energy_lowest_threshold", where="Sec. 5.1", notebook="03_energy_occupant",
          figure="price_day",
          statement="The optimal strategy is always the lowest price threshold with a small "
                    "lower bound.",
          criterion="both tuners' last-week mean θ1 lies below the cheapest daytime price, so "
                    "every daytime price exceeds θ1 and the bound is 20 °C whatever θ2: the "
                    "controller of the lowest threshold with the smallest bound",
          tolerance="none: a comparison with a property of the price profile"),
    Claim(key="running_average_decreases", where="Sec. 5.1, Fig. 4",
          notebook="03_energy_occupant", figure="fig4_energy_occupant",
          statement="All methods' running-average cost decreases over time (winter to "
                    "spring).",
          criterion="the running average decreases for the baseline, static and contextual "
                    "PBO (the package's test of a decreasing trend, recorded as 0/1)",
          tolerance="none: a recorded yes/no"),
    Claim(key="comfort_up_to_23", where="Abstract, Sec. 5.2, Fig. 5",
          notebook="04_comfort_occupant", figure="fig5_comfort_boxplot",
          statement=f"Contextual PBO improves the comfort occupant's utility by up to "
                    f"{PAPER_COMFORT_IMPROVEMENT_MAX_PCT:g} % over the baseline.",
          criterion=f"|best seed's improvement − {PAPER_COMFORT_IMPROVEMENT_MAX_PCT:g} %| ≤ "
                    "tolerance",
          tolerance=_SEED_WHY),
    Claim(key="cpbo_beats_baseline", where="Abstract, Secs. 1, 6",
          notebook="04_comfort_occupant", figure="fig5_comfort_boxplot",
          statement="Contextual PBO outperforms the baseline controller.",
          criterion="contextual PBO's cumulative loss below the baseline's for both "
                    "occupants: every seed's for the energy occupant; for the comfort occupant "
                    "the mean over seeds, by more than two standard errors of that mean",
          tolerance="two standard errors of the mean over the seeds (about a 95 % interval): "
                    "a mean closer to zero than that is undecided: the seeds cannot tell its "
                    "sign"),
    Claim(key="pbo_worse_in_several", where="Sec. 5.2, Fig. 5", notebook="04_comfort_occupant",
          figure="fig5_comfort_boxplot",
          statement="Static PBO has a higher cost than the baseline in several simulations.",
          criterion=f"static PBO worse than the baseline in at least {SEVERAL} seeds",
          tolerance="none: a count ('several' read as at least two)"),
    Claim(key="pbo_more_variable", where="Sec. 5.2, Fig. 5", notebook="04_comfort_occupant",
          figure="fig5_comfort_boxplot",
          statement="Static PBO averages over the contexts, which results in high "
                    "variability.",
          criterion="static PBO's seed spread of the improvement exceeds contextual PBO's",
          tolerance=_ORDER),
    Claim(key="cpbo_beats_pbo", where="Sec. 1, Sec. 5.2, Fig. 5", notebook="04_comfort_occupant",
          figure="fig5_comfort_boxplot",
          statement="Contextual PBO outperforms its static counterpart.",
          criterion="contextual PBO's median improvement over the seeds exceeds static PBO's "
                    "(comfort occupant; for the energy occupant the paper calls them close)",
          tolerance=_ORDER),
    Claim(key="theta2_flat_energy", where="Sec. 5.2, Fig. 6",
          notebook="05_context_theta_mapping", figure="fig6_context_theta2",
          statement="For the energy occupant θ2* does not depend on z (a nearly constant "
                    "line).",
          criterion="|dθ2*/dz over the contexts seen| ≤ threshold",
          tolerance=f"threshold = {SLOPE_FRACTION:g} × the slope of the comfort occupant's "
                    "target z + 20 °C clipped to Θ over the same contexts: one threshold "
                    "separates 'rises' from 'nearly constant', a line rising less than a "
                    "quarter as fast as the target it is contrasted with"),
    Claim(key="theta2_rises_comfort", where="Sec. 5.2, Fig. 6",
          notebook="05_context_theta_mapping", figure="fig6_context_theta2",
          statement="For the comfort occupant θ2* increases with the outdoor temperature.",
          criterion="dθ2*/dz over the contexts seen ≥ threshold",
          tolerance="the same threshold as for the energy occupant"),
    Claim(key="day45_example", where="Sec. 5.1, Fig. 3 (text)", notebook="03_energy_occupant",
          figure="fig3b_online_week", kind=ILLUSTRATION,
          statement="At the end of day 45 the occupant prefers today (q45 = 1), day 45 being "
                    "cheaper than day 44, which cost more because the tuner explored a higher "
                    "lower bound.",
          criterion="the mechanism occurs in the energy occupant's contextual-PBO runs: on at "
                    "least one answered day t of a seed, q_t = 1 with the previous occupied "
                    "day's effective daytime lower bound above day t's and its cost above day "
                    "t's (searched over every seed and day; day 45 and Fig. 3b's fixed seed "
                    "reported beside it)",
          tolerance="none: the paper's day 45 is an example of a mechanism, so its verdict is "
                    "whether the mechanism occurs, not whether one seed shows it on that day"),
    Claim(key="context_range", where="Sec. 4.2", notebook="05_context_theta_mapping",
          figure="fig6_context_theta2", kind=SETUP,
          statement=f"The context z varies within [{signed(_LO_Z)} °C, {signed(_HI_Z)} °C].",
          criterion=f"every tuning day's z lies in [{signed(_LO_Z)}, {signed(_HI_Z)}] °C",
          tolerance="none: an interval check"),
    Claim(key="eight_runs_two_months", where="Secs. 5.1-5.2",
          notebook="03_energy_occupant, 04_comfort_occupant", figure=None, kind=SETUP,
          statement="Each method is simulated eight times over two months.",
          criterion=f"{config.N_SEEDS} seeds × {config.TUNING_DAYS} days for both occupants",
          tolerance="none: the run's size (a quick run does not hold it)"),
)  # fmt: skip


# --- the study's findings ------------------------------------------------------------------
#: The paper's findings the study (notebook 06) re-tests: key -> statement.
FINDINGS: dict[str, str] = {
    "energy_both_beat_baseline": "energy occupant: both tuners cost less than the baseline",
    "energy_tuners_close": "energy occupant: static and contextual PBO perform about the same",
    "comfort_cpbo_beats_baseline": "comfort occupant: contextual PBO improves on the baseline",
    "comfort_pbo_sometimes_worse": "comfort occupant: static PBO is worse than the baseline "
    "in several runs",
    "comfort_cpbo_beats_pbo": "comfort occupant: contextual PBO beats static PBO",
    "comfort_ranking_under_noise": "the ranking contextual > static (comfort) holds with "
    "noisy answers",
    "comfort_ranking_across_settings": "the ranking contextual > static (comfort) holds "
    "across tuner settings",
}
#: What the study's ablations (:mod:`cpbo_lite.ablations`) judge of the comfort result's
#: explanation: key -> statement.
ABLATION_FINDINGS: dict[str, str] = {
    "constant_beta_beats_sqrt": "comfort occupant: contextual PBO with one constant beta (the "
    "paper's Algorithm 1) improves more on the baseline than with beta0 sqrt(t + 1)",
    "evening_removes_carry_over": "proposing theta the evening before reduces the effect of "
    "Friday's theta on Monday's daytime temperature (comfort occupant)",
}
#: "About the same" (the study): the interval of the paired difference within this many
#: percentage points of zero.
CLOSE_PP: float = 2.0
