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
_CAL_WHY = "our FMU against BOPTEST's own, baseline control from 20 °C on day 28"
_REL = dict(section="calibration", paper=None, notebook=_CALIBRATION)


def _relative(key: str, rel: float, what: str, unit: str) -> Band:
    return Band(key=key, relative_to=f"{key}_boptest", full=(-rel, rel), quick=(-rel, rel),
                unit=unit, why=f"{_CAL_WHY}: {what} within ±{100 * rel:.0f} % of BOPTEST's",
                **_REL)  # fmt: skip


BANDS: tuple[Band, ...] = (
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
    Band(section="mpc_validation", key="cost_saving_pct", paper=None, full=(0.0, 100.0),
         quick=None, unit="%", notebook="02_mpc_validation",
         why="Fig. 3: the economic MPC at theta2 = 20 °C heats for less than the 22 °C baseline"),
    Band(section="mpc_validation", key="violation_kh", paper=None, full=(0.0, 7.0),
         quick=(0.0, 7.0), unit="K·h", notebook="02_mpc_validation",
         why="soft bounds with weight 1000: at most 1 K·h a day of model-mismatch violation"),
    Band(section="energy_occupant", key="cost_reduction_cpbo_pct", paper=None, full=(0.0, 100.0),
         quick=None, unit="%", notebook="03_energy_occupant",
         why="Fig. 4: contextual PBO's cumulative cost is below the baseline's"),
    Band(section="energy_occupant", key="cost_reduction_pbo_pct", paper=None, full=(0.0, 100.0),
         quick=None, unit="%", notebook="03_energy_occupant",
         why="Fig. 4: static PBO's cumulative cost is below the baseline's"),
    Band(section="energy_occupant", key="cost_reduction_cpbo_max_pct", paper=18.6,
         full=(5.0, 60.0), quick=None, unit="%", notebook="03_energy_occupant",
         why="paper: up to 18.6 % on BOPTEST's FMU; on ours we hold the claim of a clear "
             "saving (> 5 %), not the value"),
    Band(section="energy_occupant", key="cost_reduction_pbo_max_pct", paper=18.6,
         full=(5.0, 60.0), quick=None, unit="%", notebook="03_energy_occupant",
         why="paper: both tuners up to 18.6 %; as for contextual PBO, the claim held is a "
             "clear saving (> 5 %)"),
    Band(section="comfort_occupant", key="improvement_cpbo_max_pct", paper=23.0,
         full=(0.0, 100.0), quick=None, unit="%", notebook="04_comfort_occupant",
         why="paper: up to 23 %; the claim held is that contextual PBO improves on the "
             "baseline. Ours is larger: the adaptive term 100 (T_ave - (z + 20))^2 dominates "
             "the discomfort (notebook 04 prints both parts)"),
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


def write_markdown(numbers: dict[str, Any], path: str | Path, *, quick: bool = False) -> Path:
    """Write the reviewer's table: for each number, the paper's value, ours and our band."""
    run = numbers.get("run", {})
    lines = [
        "# Reproduction report",
        "",
        "Generated by `python -m cpbo_lite.pipeline` from `numbers.json`; do not edit by hand.",
        "",
        f"- run: {'quick (CI-sized)' if quick else 'full'}; git commit `{run.get('git_commit', '?')}`",
        f"- FMU sha256 `{str(run.get('fmu_sha256', '?'))[:16]}…`; seeds {run.get('seeds', '?')}",
        "",
        "| figure / notebook | number | paper | ours | band | holds | why this band |",
        "|---|---|---|---|---|---|---|",
    ]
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
    extra = [(s, k, v) for s, d in numbers.items() if isinstance(d, dict) for k, v in d.items()
             if isinstance(v, int | float) and not isinstance(v, bool)
             and not any(b.section == s and b.key == k for b in BANDS) and s != "run"]  # fmt: skip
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
