"""The paper's numbers, ours, and the bands we hold ours to; ``figures/REPRODUCTION.md``.

Each :class:`Band` names a number in ``figures/numbers.json`` (section and key), the paper's
value (or ``None`` where the paper states none), the interval our full run must fall in, the
interval a quick (CI-sized) run must fall in, why the band is what it is, and the notebook
that computes the number. :func:`check` lists every number outside its band with all of that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

INF = math.inf


@dataclass(frozen=True, kw_only=True)
class Band:
    """A number, the paper's value, and the bands (full run, quick run) it must fall in."""

    section: str
    key: str
    paper: float | None
    full: tuple[float, float]
    quick: tuple[float, float] | None  # None: not checked in quick runs
    why: str
    notebook: str
    unit: str = ""

    def bounds(self, quick: bool) -> tuple[float, float] | None:
        return self.quick if quick else self.full


BANDS: tuple[Band, ...] = (
    Band(section="calibration", key="rmse_tzon_29_37_k", paper=None, full=(0.0, 0.6),
         quick=(0.0, 0.6), unit="K", notebook="calibration (pipeline)",
         why="issue 3: our FMU's zone air within 0.6 K RMSE of BOPTEST's, days 29-37"),
    Band(section="calibration", key="min_occupied_35_37_c", paper=None, full=(20.5, INF),
         quick=(20.5, INF), unit="°C", notebook="calibration (pipeline)",
         why="issue 3: weekday occupied-hour minimum, days 35-37 (BOPTEST 20.9 °C)"),
    Band(section="calibration", key="feb_mwh", paper=None, full=(52.6 * 0.75, 52.6 * 1.25),
         quick=(52.6 * 0.75, 52.6 * 1.25), unit="MWh", notebook="calibration (pipeline)",
         why="issue 3: February district heating within ±25 % of BOPTEST's 52.6 MWh"),
    Band(section="calibration", key="mar_mwh", paper=None, full=(37.4 * 0.75, 37.4 * 1.25),
         quick=(37.4 * 0.75, 37.4 * 1.25), unit="MWh", notebook="calibration (pipeline)",
         why="issue 3: March district heating within ±25 % of BOPTEST's 37.4 MWh"),
    Band(section="system_identification", key="mae_train_c", paper=0.21, full=(0.0, 0.30),
         quick=(0.0, 0.5), unit="°C", notebook="01_system_identification",
         why="issue 4: <= 0.30 °C on the full run; quick runs fit on fewer days"),
    Band(section="system_identification", key="mae_test_c", paper=0.30, full=(0.0, 0.45),
         quick=(0.0, 0.8), unit="°C", notebook="01_system_identification",
         why="issue 4: <= 0.45 °C on the full run (paper 0.30 on BOPTEST's own FMU)"),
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


def lookup(numbers: dict[str, Any], section: str, key: str) -> float | None:
    """``numbers[section][key]`` or None when it was not recorded."""
    v = numbers.get(section, {}).get(key)
    return None if v is None else float(v)


def check(numbers: dict[str, Any], *, quick: bool) -> list[str]:
    """Messages for every number outside its band (or missing); [] when all hold.

    A section that is absent (its notebook has not run) is reported as missing.
    """
    problems = []
    for b in BANDS:
        bounds = b.bounds(quick)
        if bounds is None:
            continue
        v = lookup(numbers, b.section, b.key)
        lo, hi = bounds
        if v is None:
            problems.append(f"{b.section}.{b.key} missing (notebook {b.notebook} did not record it)")
        elif not lo <= v <= hi:
            problems.append(
                f"{b.section}.{b.key} = {v:.4g} {b.unit} outside its band [{lo}, {hi}] "
                f"(notebook {b.notebook}; {b.why})"
            )
    return problems


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "–"
    return f"{v:.3g} {unit}".strip()


def _weather_line(weather: dict[str, Any] | None) -> str:
    if not weather:
        return "- weather file: not recorded"
    pinned = "the pinned file" if weather.get("pinned") else "**not the pinned file**"
    return f"- weather file sha256 `{str(weather.get('sha256'))[:16]}…` ({pinned})"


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
        _weather_line(run.get("weather")),
        "",
        "| figure / notebook | number | paper | ours | band | holds | why this band |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in BANDS:
        bounds = b.bounds(quick)
        v = lookup(numbers, b.section, b.key)
        if bounds is None:
            band, ok = "not checked", ""
        else:
            band = f"[{bounds[0]:g}, {bounds[1]:g}]"
            ok = "–" if v is None else ("yes" if bounds[0] <= v <= bounds[1] else "**no**")
        lines.append(
            f"| {b.notebook} | `{b.section}.{b.key}` | {_fmt(b.paper, b.unit)} | "
            f"{_fmt(v, b.unit)} | {band} | {ok} | {b.why} |"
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
