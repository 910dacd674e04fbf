"""BOPTEST's interface of ``singlezone_commercial_hydronic`` as a contract to check an FMU against.

``../shared/reference/boptest_interface/`` holds BOPTEST's own lists for this test case, as its
web API returns them: ``get_inputs.json`` (each ``<name>_u`` is a Real input with that unit and
range, each ``<name>_activate`` a Boolean input), ``get_measurements.json`` (Real outputs with
those units) and ``get_forecast_points.json``. BOPTEST's FMU also has, for every input
``<name>_u``, a Real output ``<name>_y`` in the input's unit with the signal actually applied
(emulator facts). Forecast points are not FMU variables: BOPTEST serves them from the CSV files
of the FMU's ``resources/`` folder (a ``time`` column in seconds of the year, one column per
point, each point in one file only), so they are checked there.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from fmpy import read_model_description

INTERFACE_FILES: tuple[str, ...] = (
    "get_inputs.json",
    "get_measurements.json",
    "get_forecast_points.json",
)

#: Overrides of every input within BOPTEST's ranges, each different from the baseline's value.
OVERRIDES: dict[str, float] = {
    "oveValRad_u": 0.37, "oveTZonSet_u": 296.0, "oveTSupSetAir_u": 291.0,
    "dh_oveTSupSetHea_u": 318.0, "ahu_oveFanSup_u": 0.6, "ahu_oveFanRet_u": 0.5,
    "oveCO2ZonSet_u": 800.0, "ovePum_u": 40000.0, "oveValCoi_u": 0.2,
}  # fmt: skip

#: Plausible values of a forecast point by unit, to catch a wrong unit (degrees for radians,
#: C for K, percent for a fraction). Points whose value grows without bound are exempt.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "K": (180.0, 350.0),
    "W/m2": (0.0, 1500.0),
    "Pa": (5.0e4, 1.2e5),
    "m/s": (0.0, 80.0),
    "m": (0.0, 1.0e5),
    "rad": (-2 * math.pi, 2 * math.pi),
    "1": (0.0, 1.0),
    "ppm": (0.0, 5000.0),
    "W": (0.0, 1.0e7),
    "($/Euro)/kWh": (0.0, 10.0),
    "kgCO2/kWh": (0.0, 5.0),
    "number of people": (0.0, 1.0e5),
}
UNBOUNDED_POINTS: frozenset[str] = frozenset({"solHouAng", "solTim", "cloTim"})


@dataclass(frozen=True)
class Expected:
    """What BOPTEST's interface says of one FMU variable."""

    causality: str
    type: str
    unit: str | None
    min: float | None = None
    max: float | None = None
    source: str = ""


def load_variables(folder: Path) -> dict[str, Expected]:
    """Every FMU variable of BOPTEST's interface by name: inputs, activations, measurements and
    the applied-signal output ``<name>_y`` of every input."""
    inputs = json.loads((folder / "get_inputs.json").read_text())
    measurements = json.loads((folder / "get_measurements.json").read_text())
    out: dict[str, Expected] = {}
    for name, d in inputs.items():
        if name.endswith("_activate"):
            out[name] = Expected("input", "Boolean", None, source="get_inputs.json")
        elif name.endswith("_u"):
            out[name] = Expected(
                "input", "Real", d["Unit"], d["Minimum"], d["Maximum"], "get_inputs.json"
            )
            out[name[:-2] + "_y"] = Expected(
                "output", "Real", d["Unit"], source=f"get_inputs.json ({name}'s applied signal)"
            )
        else:
            raise ValueError(
                f"{folder / 'get_inputs.json'}: {name!r} ends neither in _u nor _activate"
            )
    for name, d in measurements.items():
        out[name] = Expected("output", "Real", d["Unit"], source="get_measurements.json")
    return out


def load_forecast_points(folder: Path) -> dict[str, str | None]:
    """BOPTEST's forecast points with their units."""
    return {
        k: v["Unit"]
        for k, v in json.loads((folder / "get_forecast_points.json").read_text()).items()
    }


def _float(x: object) -> float | None:
    return None if x is None else float(x)


def variable_mismatches(
    fmu: str | Path, expected: dict[str, Expected], *, extras_allowed: bool
) -> list[str]:
    """One message per difference between the FMU's ``modelDescription.xml`` (an ``.fmu`` or the
    XML file itself) and ``expected``: a missing variable, a wrong causality, type, unit or input
    range, and (unless ``extras_allowed``) a variable BOPTEST's interface does not have."""
    md = read_model_description(str(fmu))
    have = {v.name: v for v in md.modelVariables}
    problems = []
    for name, exp in sorted(expected.items()):
        v = have.get(name)
        what = f"{exp.type} {exp.causality}" + (f" in {exp.unit}" if exp.unit else "")
        if v is None:
            problems.append(f"{name}: missing ({exp.source}: {what})")
            continue
        unit = v.unit if v.type == "Real" else None
        for field, got, want in (
            ("causality", v.causality, exp.causality),
            ("type", v.type, exp.type),
            ("unit", unit, exp.unit),
        ):
            if got != want:
                problems.append(f"{name}: {field} is {got!r}, {exp.source} says {want!r}")
        if exp.causality == "input" and exp.type == "Real":
            for field, got, want in (("min", v.min, exp.min), ("max", v.max, exp.max)):
                if _float(got) != _float(want):
                    problems.append(f"{name}: {field} is {got!r}, {exp.source} says {want!r}")
    if not extras_allowed:
        for name in sorted(set(have) - set(expected)):
            problems.append(f"{name}: not in BOPTEST's interface ({have[name].causality})")
    return problems


def resource_tables(fmu: str | Path) -> dict[str, pd.DataFrame]:
    """The CSV files of the FMU's ``resources/`` folder that have a ``time`` column."""
    out = {}
    with zipfile.ZipFile(fmu) as z:
        for name in sorted(z.namelist()):
            if name.startswith("resources/") and name.endswith(".csv"):
                df = pd.read_csv(io.BytesIO(z.read(name)), comment="#")
                if "time" in df.columns:
                    out[name] = df
    return out


def forecast_point_problems(
    fmu: str | Path, points: dict[str, str | None], *, required: Iterable[str]
) -> tuple[list[str], list[str]]:
    """(problems, absent points) of the forecast points in the FMU's resources: a point in more
    than one file, a ``required`` point missing, a value implausible for the point's unit.
    ``absent`` lists the points no resource file carries."""
    found: dict[str, list[str]] = {}
    tables = resource_tables(fmu)
    problems = []
    for file, df in tables.items():
        for col in df.columns.drop("time"):
            found.setdefault(col, []).append(file)
    for name, unit in sorted(points.items()):
        files = found.get(name, [])
        if len(files) > 1:
            problems.append(f"{name}: in several resource files {files} (BOPTEST allows one)")
        if not files or name in UNBOUNDED_POINTS or unit not in PLAUSIBLE:
            continue
        lo, hi = PLAUSIBLE[unit]
        values = tables[files[0]][name]
        if not values.between(lo, hi).all():
            problems.append(
                f"{name}: {files[0]} has values in [{values.min():.4g}, {values.max():.4g}], "
                f"implausible for BOPTEST's unit {unit} (expected within [{lo:g}, {hi:g}])"
            )
    absent = sorted(set(points) - set(found))
    problems += [f"{name}: no resource file has this forecast point" for name in required
                 if name in absent]  # fmt: skip
    return problems, absent
