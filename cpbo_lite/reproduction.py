"""The paper's numbers, ours, and the bands we hold ours to; ``figures/REPRODUCTION.md``.

This module is the one table of targets: each :class:`Band` names a number in
``figures/numbers.json`` (section and key), the paper's value (or ``None`` where the paper
states none), the interval our full run must fall in, the interval a quick (CI-sized) run
must fall in, why the band is what it is, and the notebook (or pipeline step) that computes
the number. A band can be relative to another recorded number (``relative_to``): the
calibration against BOPTEST holds our value within a fraction of BOPTEST's. :func:`check`
lists every number outside its band with all of that; the calibration
(:func:`cpbo_lite.calibration.check_report`), the pipeline and the tests use it, and the
notebooks read the paper's values from here (:func:`paper_value`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

INF = math.inf

#: BOPTEST's own FMU of the test case, baseline controller over a year, by month [MWh]
#: (``../shared/docs/emulator-facts.md``): the references of the calibration's energy bands.
BOPTEST_FEB_MWH: float = 52.6
BOPTEST_MAR_MWH: float = 37.4


@dataclass(frozen=True, kw_only=True)
class Band:
    """A number, the paper's value, and the bands (full run, quick run) it must fall in.

    With ``relative_to`` (a key of the same section) the bands hold the relative deviation
    ``value / reference - 1`` instead of the value itself.
    """

    section: str
    key: str
    paper: float | None
    full: tuple[float, float]
    quick: tuple[float, float] | None  # None: not checked in quick runs
    why: str
    notebook: str
    unit: str = ""
    relative_to: str | None = None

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


_CALIBRATION = "calibration (pipeline)"
_SANITY = ("the upper end is a sanity limit far from any result (a broken meter or price "
           "would show there), not a claim")
_CAL_WHY = "our FMU against BOPTEST's own, baseline control from 20 °C on day 28"
_REL = dict(section="calibration", paper=None, notebook=_CALIBRATION)


def _relative(key: str, rel: float, what: str, unit: str) -> Band:
    return Band(key=key, relative_to=f"{key}_boptest", full=(-rel, rel), quick=(-rel, rel),
                unit=unit, why=f"{_CAL_WHY}: {what} within ±{100 * rel:.0f} % of BOPTEST's",
                **_REL)  # fmt: skip


BANDS: tuple[Band, ...] = (
    Band(section="contextual_pbo_toy", key="regret_ratio", paper=None, full=(0.0, 1.0),
         quick=(0.0, 1.0), notebook="00_contextual_pbo",
         why="Sec. 3 on a toy whose optimum moves with z: contextual PBO's cumulative regret "
             "(mean over seeds) is below static PBO's, ratio < 1"),
    Band(key="rmse_tzon_29_37_k", full=(0.0, 0.6), quick=(0.0, 0.6), unit="K",
         why=f"{_CAL_WHY}: zone air within 0.6 K RMSE of BOPTEST's, days 29-37", **_REL),
    Band(key="min_occupied_35_37_c", full=(20.5, INF), quick=(20.5, INF), unit="°C",
         why=f"{_CAL_WHY}: weekday occupied-hour minimum, days 35-37 (BOPTEST 20.9 °C)",
         **_REL),
    _relative("mean_q_28_35_kw", 0.20, "mean district heating, days 28-35", "kW"),
    _relative("mean_q_35_37_kw", 0.20, "mean district heating, days 35-37", "kW"),
    _relative("max_q_28_35_kw", 0.25, "peak district heating, days 28-35", "kW"),
    _relative("max_q_35_37_kw", 0.25, "peak district heating, days 35-37", "kW"),
    _relative("feb_mwh", 0.25, "February district heating", "MWh"),
    _relative("mar_mwh", 0.25, "March district heating", "MWh"),
    Band(section="system_identification", key="mae_train_c", paper=0.21, full=(0.0, 0.30),
         quick=(0.0, 0.5), unit="°C", notebook="01_system_identification",
         why="<= 0.30 °C on the full run; quick runs fit on fewer days"),
    Band(section="system_identification", key="mae_test_c", paper=0.30, full=(0.0, 0.45),
         quick=(0.0, 0.8), unit="°C", notebook="01_system_identification",
         why="<= 0.45 °C on the full run (paper 0.30 on BOPTEST's own FMU)"),
    Band(section="mpc_validation", key="fallbacks", paper=None, full=(0, 0), quick=(0, 0),
         notebook="02_mpc_validation", why="every MPC solve of the week must succeed"),
    Band(section="mpc_validation", key="cost_saving_pct", paper=None, full=(5.0, 60.0),
         quick=None, unit="%", notebook="02_mpc_validation",
         why=f"Fig. 3: the economic MPC at theta2 = 20 °C heats clearly (> 5 %) for less than "
             f"the 22 °C baseline; {_SANITY}"),
    Band(section="mpc_validation", key="violation_kh", paper=None, full=(0.0, 7.0),
         quick=(0.0, 7.0), unit="K·h", notebook="02_mpc_validation",
         why="soft bounds with weight 1000: at most 1 K·h a day of model-mismatch violation"),
    Band(section="energy_occupant", key="cost_reduction_cpbo_pct", paper=None, full=(5.0, 60.0),
         quick=None, unit="%", notebook="03_energy_occupant",
         why=f"Fig. 4: contextual PBO's cumulative cost is clearly (> 5 %, beyond the seed "
             f"spread of a few points) below the baseline's, on average over the seeds; "
             f"{_SANITY}"),
    Band(section="energy_occupant", key="cost_reduction_pbo_pct", paper=None, full=(5.0, 60.0),
         quick=None, unit="%", notebook="03_energy_occupant",
         why=f"Fig. 4: static PBO's cumulative cost is clearly (> 5 %) below the baseline's, "
             f"on average over the seeds; {_SANITY}"),
    Band(section="energy_occupant", key="cost_reduction_cpbo_max_pct", paper=18.6,
         full=(5.0, 60.0), quick=None, unit="%", notebook="03_energy_occupant",
         why="paper: up to 18.6 % on BOPTEST's FMU; on ours we hold the claim of a clear "
             "saving (> 5 %), not the value"),
    Band(section="energy_occupant", key="cost_reduction_pbo_max_pct", paper=18.6,
         full=(5.0, 60.0), quick=None, unit="%", notebook="03_energy_occupant",
         why="paper: both tuners up to 18.6 %; as for contextual PBO, the claim held is a "
             "clear saving (> 5 %)"),
    Band(section="comfort_occupant", key="improvement_cpbo_max_pct", paper=23.0,
         full=(5.0, 100.0), quick=None, unit="%", notebook="04_comfort_occupant",
         why="paper: up to 23 %; the band holds a clear improvement on the baseline (> 5 %); "
             "the discomfort is >= 0, so 100 % is its ceiling. Whether ours matches the "
             "paper's value is the claim comfort_up_to_23 (REPRODUCTION.md)"),
    Band(section="context_mapping", key="theta2_slope_comfort", paper=None, full=(0.0, INF),
         quick=None, unit="°C/°C", notebook="05_context_theta_mapping",
         why="Fig. 6: for the comfort occupant theta2* rises with the outdoor temperature"),
    Band(section="context_mapping", key="theta2_slope_energy", paper=0.0, full=(-0.15, 0.15),
         quick=None, unit="°C/°C", notebook="05_context_theta_mapping",
         why="Fig. 6: for the energy occupant theta2* is nearly constant in z"),
)  # fmt: skip


def band(section: str, key: str) -> Band:
    """The band of ``section.key`` (a KeyError naming it when there is none)."""
    for b in BANDS:
        if b.section == section and b.key == key:
            return b
    raise KeyError(f"no band for {section}.{key}; the bands are in cpbo_lite.reproduction.BANDS")


def paper_value(section: str, key: str) -> float:
    """The paper's value of ``section.key`` (from its band)."""
    p = band(section, key).paper
    if p is None:
        raise KeyError(f"the paper states no value for {section}.{key}")
    return p


def lookup(numbers: dict[str, Any], section: str, key: str) -> float | None:
    """``numbers[section][key]`` or None when it was not recorded."""
    v = numbers.get(section, {}).get(key)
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
        elif not lo <= v <= hi:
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


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "–"
    return f"{v:.3g} {unit}".strip()


def _weather_line(weather: dict[str, Any] | None, what: str = "weather file") -> str:
    if not weather:
        return f"- {what}: not recorded"
    pinned = "the pinned file" if weather.get("pinned") else "**not the pinned file**"
    return f"- {what} sha256 `{str(weather.get('sha256'))[:16]}…` ({pinned})"


#: Sections computed without any building (notebook 00's toy problem): they record no FMU
#: and need none.
NO_FMU_SECTIONS: frozenset[str] = frozenset({"contextual_pbo_toy"})


def fmu_lines(numbers: dict[str, Any]) -> list[str]:
    """REPRODUCTION.md's account of the FMU each section ran on (its ``fmu`` record,
    :func:`cpbo_lite.building.building_record`), flagging sections that ran on different FMUs
    or did not record theirs, and saying why a skipped calibration was skipped."""
    from .building import record_key, record_label  # the rule of which records agree

    sections = {s: d for s, d in numbers.items() if isinstance(d, dict) and s != "run"}
    lines = ["", "| section | ran on |", "|---|---|"]
    keys: dict[str, list[str]] = {}
    unrecorded = []
    for s, d in sections.items():
        rec = d.get("fmu")
        key = record_key(rec) if isinstance(rec, dict) else None
        if key is None and s in NO_FMU_SECTIONS:
            lines.append(f"| {s} | no FMU (a toy problem, no building) |")
        elif key is None:
            unrecorded.append(s)
            lines.append(f"| {s} | not recorded |")
        else:
            keys.setdefault(key, []).append(s)
            lines.append(f"| {s} | {record_label(rec)} |")
        if d.get("skipped"):
            lines.append(f"| | skipped: {d['skipped']} |")
    if len(keys) > 1:
        groups = "; ".join(", ".join(v) for v in keys.values())
        lines += ["", f"**Mixed FMUs: these sections ran on different FMUs ({groups}), so their "
                  "numbers do not come from one run; rerun the pipeline on one FMU.**"]  # fmt: skip
    if unrecorded and keys:
        lines += ["", f"**FMU not recorded for {', '.join(unrecorded)}** (written before sections "
                  "named their FMU): they may come from another FMU."]  # fmt: skip
    return lines


#: Numbers reported for both protocols side by side: (section, key, what, unit). The
#: every-day protocol's twin of a section carries the suffix ``_everyday``.
HEADLINE: tuple[tuple[str, str, str, str], ...] = (
    ("energy_occupant", "cost_reduction_pbo_pct", "energy: static PBO's cost reduction, mean", "%"),
    ("energy_occupant", "cost_reduction_cpbo_pct", "energy: contextual PBO's cost reduction, mean",
     "%"),
    ("energy_occupant", "cost_reduction_pbo_max_pct", "energy: static PBO, best seed", "%"),
    ("energy_occupant", "cost_reduction_cpbo_max_pct", "energy: contextual PBO, best seed", "%"),
    ("energy_occupant", "cost_reduction_weekdays_cpbo_pct",
     "energy: contextual PBO's reduction on weekdays", "%"),
    ("energy_occupant", "cost_reduction_weekends_cpbo_pct",
     "energy: contextual PBO's reduction on weekends", "%"),
    ("comfort_occupant", "improvement_pbo_median_pct", "comfort: static PBO's improvement, median",
     "%"),
    ("comfort_occupant", "improvement_pbo_min_pct", "comfort: static PBO, worst seed", "%"),
    ("comfort_occupant", "improvement_cpbo_median_pct",
     "comfort: contextual PBO's improvement, median", "%"),
    ("comfort_occupant", "improvement_cpbo_max_pct", "comfort: contextual PBO, best seed", "%"),
    ("context_mapping", "theta2_slope_comfort", "dθ2*/dz, comfort occupant", "°C/°C"),
    ("context_mapping", "theta2_slope_energy", "dθ2*/dz, energy occupant", "°C/°C"),
    ("context_mapping", "theta2_active_share_comfort", "share of θ* where θ2 acts, comfort", ""),
    ("context_mapping", "theta2_active_share_energy", "share of θ* where θ2 acts, energy", ""),
)  # fmt: skip

#: The paper's Fig. 3 reads two ways; ``REPRODUCTION.md`` says so.
FIG3_NOTE = (
    "The paper's Fig. 3 reads two ways. Its caption describes a closed-loop week from day 43 "
    "with the lower setpoint set to 20 °C; Sec. 5.1 describes the same figure as a week of "
    "online tuning for the energy-focused occupant, with θ chosen daily by contextual PBO "
    "and the day-45 example (q45 = 1 because day 44 explored a higher bound). The artifact "
    "draws both: Fig. 3a is the caption's reading (notebook 02, section `mpc_validation`), "
    "Fig. 3b the text's (section `online_week`, one cached contextual-PBO run of the energy "
    "occupant, its seed stated)."
)


def _claims():  # noqa: ANN202
    """:mod:`cpbo_lite.claims`, which reads the paper's values from this module (so it is
    imported when a report is written, not when this module is)."""
    from . import claims

    return claims


#: The notebooks of the sections no band reads.
UNBANDED_SECTIONS: dict[str, str] = {
    "online_week": "03_energy_occupant",
    "comfort_occupant_constant_beta": "04_comfort_occupant",
}


def _section_notebook() -> dict[str, str]:
    return {**UNBANDED_SECTIONS, **{b.section: b.notebook for b in BANDS}}


def _sections_table(numbers: dict[str, Any]) -> list[str]:
    """For each recorded section: the notebook, the protocol and the FMU it ran on."""
    run = numbers.get("run", {})
    run_fmu = run.get("fmu_sha256")
    nb, claims = _section_notebook(), _claims()
    lines = ["| section | notebook | protocol | FMU sha256 |", "|---|---|---|---|"]
    for name, sec in numbers.items():
        if name == "run" or not isinstance(sec, dict):
            continue
        base = name.removesuffix("_everyday")
        settings = sec.get("settings")
        rec = sec.get("fmu")
        fmu = (rec.get("sha256") if isinstance(rec, dict) else None) or sec.get("fmu_sha256") or (
            settings.get("fmu_sha256") if isinstance(settings, dict) else None)
        fmu_text = f"`{str(fmu)[:16]}…`" if fmu else (
            f"`{str(run_fmu)[:16]}…` (the run's)" if run_fmu else "not recorded")
        if name == "calibration" and not fmu:
            fmu_text = "our emulator (the calibration always runs on it)"
        protocol = sec.get("protocol") or ("not recorded" if base in claims.TWINNED_SECTIONS
                                           else "–")  # fmt: skip
        lines.append(f"| `{name}` | {nb.get(base, '–')} | {protocol} | {fmu_text} |")
    return lines


def _headline_table(numbers: dict[str, Any]) -> list[str]:
    """The headline numbers of both protocols side by side."""
    claims = _claims()
    head = "| number | " + " | ".join(f"{claims.PROTOCOL_LABEL[p]} protocol"
                                     for p in claims.PROTOCOLS) + " |"  # fmt: skip
    lines = [head, "|---|" + "---|" * len(claims.PROTOCOLS)]
    for section, key, what, unit in HEADLINE:
        cells = [_fmt(lookup(numbers, section + suffix, key), unit)
                 for suffix in claims.PROTOCOLS.values()]  # fmt: skip
        lines.append(f"| {what} (`{key}`) | " + " | ".join(cells) + " |")
    return lines


#: The section of the paper's constant-beta variant (notebook 04).
CONSTANT_BETA_SECTION = "comfort_occupant_constant_beta"


def _variant_table(numbers: dict[str, Any]) -> list[str]:
    """Ours against the paper's constant beta (comfort occupant), when it was run."""
    var = numbers.get(CONSTANT_BETA_SECTION)
    if not isinstance(var, dict):
        return ["Not run (notebook 04 records it)."]
    beta = lookup(numbers, CONSTANT_BETA_SECTION, "beta")
    lines = [f"Comfort occupant, improvement over the baseline [%]; constant β = {_fmt(beta, '')} "
             "(the mean of our schedule over the run).", "",
             "| | ours, β(t) = β0 √(t + 1) | the paper's constant β |", "|---|---|---|"]
    for m, name in (("pbo", "static PBO"), ("cpbo", "contextual PBO")):
        for k in ("median", "min", "max"):
            key = f"improvement_{m}_{k}_pct"
            ours = _fmt(lookup(numbers, "comfort_occupant", key), "%")
            lines.append(f"| {name}, {k} over seeds | {ours} | "
                         f"{_fmt(lookup(numbers, CONSTANT_BETA_SECTION, key), '%')} |")
    return lines


def _bands_table(numbers: dict[str, Any], quick: bool) -> list[str]:
    lines = ["| figure / notebook | number | paper | ours | band | holds | why this band |",
             "|---|---|---|---|---|---|---|"]
    for b in BANDS:
        bounds = b.bounds(quick)
        v = lookup(numbers, b.section, b.key)
        c = b.checked(numbers)
        if bounds is None:
            band_text, ok = "not checked", ""
        else:
            band_text = f"[{bounds[0]:g}, {bounds[1]:g}]"
            if b.relative_to is not None:
                ref = lookup(numbers, b.section, b.relative_to)
                band_text = (f"{100 * bounds[0]:+g} to {100 * bounds[1]:+g} % of "
                             f"`{b.relative_to}` ({_fmt(ref, b.unit)})")  # fmt: skip
            ok = "–" if c is None else ("yes" if bounds[0] <= c <= bounds[1] else "**no**")
        lines.append(
            f"| {b.notebook} | `{b.section}.{b.key}` | {_fmt(b.paper, b.unit)} | "
            f"{_fmt(v, b.unit)} | {band_text} | {ok} | {b.why} |"
        )
    return lines


def _ci(d: dict[str, Any], unit: str = "") -> str:
    """``mean [lo, hi]`` of a :func:`cpbo_lite.study.summary`."""
    return f"{d['mean']:.3g}{unit} [{d['ci_lo']:.3g}, {d['ci_hi']:.3g}]"


def _study_lines(numbers: dict[str, Any]) -> list[str]:
    """The ``study`` section (notebook 06, ``make study``) as the artifact's own findings:
    none of these numbers is the paper's, and no band holds them."""
    st = numbers.get("study")
    if not st:
        return ["Not run: `make study` runs it (notebook 06; not part of `make reproduce`)."]
    lines = [
        "Numbers of the study that goes with the artifact (notebook 06): the paper reports "
        "none of them and no band holds them. Intervals: percentile bootstrap of the mean "
        f"over seeds. {st.get('n_days')} days, {st.get('grid_size')}² grid, "
        f"{st.get('n_seeds')} seeds.",
        "",
        "| number | ours |",
        "|---|---|",
    ]
    names = {"pbo": "static PBO", "cpbo": "contextual PBO"}
    for occ, c in (st.get("captured") or {}).items():
        lines.append(f"| {occ} occupant: clairvoyant's improvement over the baseline | "
                     f"{c['clairvoyant_improvement_pct']:.1f} % |")  # fmt: skip
        for m in ("pbo", "cpbo"):
            lines.append(f"| {occ} occupant: share of it captured by {names[m]} | "
                         f"{_ci(c[m])} |")  # fmt: skip
    if st.get("clairvoyant_skipped"):
        lines.append(f"| clairvoyant | skipped: {st['clairvoyant_skipped']} |")
    for key, n in (("seeds_paper", st.get("paper_seeds")), ("seeds_all", st.get("n_seeds"))):
        for occ, h in (st.get(key) or {}).items():
            for m in ("pbo", "cpbo"):
                lines.append(f"| {occ} occupant, {n} seeds: {names[m]}'s improvement over the "
                             f"baseline | {_ci(h[m], ' %')}; worse in "
                             f"{h[m]['worse_than_baseline']} |")  # fmt: skip
            lines.append(f"| {occ} occupant, {n} seeds: contextual - static | "
                         f"{_ci(h['cpbo_minus_pbo'], ' pp')} |")  # fmt: skip
    for r in st.get("noise") or []:
        noise = f"noise {r['noise_factor']:g} x spread of J" if r["noise_factor"] else "noiseless"
        lines.append(f"| {r['occupant']} occupant, {noise}, {r['n_seeds']} seeds: "
                     f"contextual - static | {r['cpbo_minus_pbo_mean']:.3g} pp "
                     f"[{r['cpbo_minus_pbo_ci_lo']:.3g}, {r['cpbo_minus_pbo_ci_hi']:.3g}] |")
    for r in st.get("settings") or []:
        lines.append(f"| comfort occupant, {r['setting']}, {r['n_seeds']} seeds: contextual - "
                     "static | "
                     f"{r['cpbo_minus_pbo_mean']:.3g} pp [{r['cpbo_minus_pbo_ci_lo']:.3g}, "
                     f"{r['cpbo_minus_pbo_ci_hi']:.3g}] |")  # fmt: skip
    word = {True: "survives", False: "does not survive", None: "not evaluated"}
    verdicts = st.get("findings") or []
    if verdicts:
        lines += ["", "Which of the paper's findings survive (`cpbo_lite.study.findings`):", ""]
        lines += [f"- {v['statement']}: **{word[v['holds']]}** ({v['evidence']})"
                  for v in verdicts]  # fmt: skip
    wall = (st.get("wall_s") or {}).get("total")
    if wall is not None:
        lines += ["", f"Study wall time: {wall:.0f} s."]
    return lines


def write_markdown(numbers: dict[str, Any], path: str | Path, *, quick: bool = False) -> Path:
    """Write ``REPRODUCTION.md``: the paper's claims and their verdicts
    (:func:`cpbo_lite.claims.evaluate`), both protocols' headline numbers side by side, the
    FMU and protocol of each section, the note on the paper's Fig. 3, every band CI holds a
    number to, and the other recorded numbers."""
    run = numbers.get("run", {})
    claims = _claims()
    lines = [
        "# Reproduction report",
        "",
        "Generated by `python -m cpbo_lite.pipeline` from `numbers.json`; do not edit by hand.",
        "",
        f"- run: {'quick (CI-sized)' if quick else 'full'}; git commit `{run.get('git_commit', '?')}`",
        f"- FMU sha256 `{str(run.get('fmu_sha256', '?'))[:16]}…`; seeds {run.get('seeds', '?')}",
        _weather_line(run.get("weather")),
        _weather_line(run.get("occupancy"), "BOPTEST's occupancy series (the FMU's occupants)"),
        "",
        "## The paper's claims",
        "",
        "Each claim of the paper's Sections 4-5 with the criterion that decides it from the "
        "numbers below, the tolerance of a number and why, what this run measured and the "
        "verdict (`cpbo_lite/claims.py`). Verdicts are reported, not asserted: CI holds the "
        "numbers to the bands further down. A claim is *undecided* when the tolerance its "
        "reason gives is as wide as the claimed number itself: a run showing no effect at all "
        "would then hold it too. The default protocol is "
        f"{claims.PROTOCOL_TEXT['occupied']}; the every-day protocol is "
        f"{claims.PROTOCOL_TEXT['everyday']}.",
        "",
        claims.markdown_table(numbers, full=True),
        "",
        claims.summary_sentence(numbers),
        "",
        "## Both protocols side by side",
        "",
        "The paper does not say on which days the occupant is present; the artifact runs both "
        "readings and reports their headline numbers (– : not recorded).",
        "",
        *_headline_table(numbers),
        "",
        "## The FMU and protocol of each section",
        "",
        *_sections_table(numbers),
        *fmu_lines(numbers),
        "",
        "## The paper's constant β, as a variant",
        "",
        *_variant_table(numbers),
        "",
        "## The paper's Fig. 3",
        "",
        FIG3_NOTE,
        "",
        "## The artifact's own study (not the paper's)",
        "",
        *_study_lines(numbers),
        "",
        "## The bands CI holds the numbers to",
        "",
        *_bands_table(numbers, quick),
    ]
    extra = [(s, k, v) for s, d in numbers.items() if isinstance(d, dict) for k, v in d.items()
             if isinstance(v, int | float) and not isinstance(v, bool)
             and not any(b.section == s and b.key == k for b in BANDS)
             and s not in ("run", "study")]  # fmt: skip
    if extra:
        lines += ["", "Other recorded numbers:", "", "| number | ours |", "|---|---|"]
        lines += [f"| `{s}.{k}` | {v:.4g} |" for s, k, v in extra]
    timing = run.get("notebook_seconds", {})
    if timing:
        lines += ["", "Wall time per notebook: " + ", ".join(f"{k} {v:.0f} s" for k, v in
                                                             timing.items())]  # fmt: skip
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(lines) + "\n")
    return p
