"""A stand-in for BOPTEST's ``wrapped.fmu`` of ``singlezone_commercial_hydronic``, built by the
tests (fixture ``standin_fmu`` in ``tests/conftest.py``).

:func:`build_standin` writes an FMI 2.0 co-simulation FMU with exactly BOPTEST's interface for
this test case: the inputs of its ``/inputs`` list (each ``<name>_u`` a Real input with
BOPTEST's unit and range, each ``<name>_activate`` a Boolean input), for every input an output
``<name>_y`` with the signal applied, and the measurements of its ``/measurements`` list. None of
our emulator's additions (no energy meter, no ``reaValRad_y``, no parameters). Its crude physics
(``standin.c``) is driven by its own resources, laid out as BOPTEST's FMU has them
(:mod:`standin_fmu.resources`). The C code is compiled with the system compiler by the
emulator's build helpers (:mod:`cpbo_lite.emulator.build`).
"""

from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path

from cpbo_lite.emulator import build
from cpbo_lite.emulator import variables as V

from . import resources

HERE = Path(__file__).resolve().parent
#: BOPTEST's FMUs are all called ``wrapped``.
MODEL_IDENTIFIER = "wrapped"

# name, unit, min, max, start (the baseline signal's typical value), description
_INPUTS = (
    ("ahu_oveFanRet_u", "1", 0.0, 1.0, 0.22, "AHU return fan speed control signal"),
    ("ahu_oveFanSup_u", "1", 0.0, 1.0, 0.3, "AHU supply fan speed control signal"),
    ("dh_oveTSupSetHea_u", "K", 283.15, 333.15, 313.15,
     "Supply temperature set point for hydronic heating system"),
    ("oveCO2ZonSet_u", "ppm", 400.0, 1000.0, 970.0, "Zone CO2 concentration setpoint"),
    ("ovePum_u", "Pa", 0.0, 50000.0, 50000.0,
     "Pump dP control signal for heating distribution system"),
    ("oveTSupSetAir_u", "K", 288.15, 313.15, 293.15,
     "AHU supply air temperature set point for heating"),
    ("oveTZonSet_u", "K", 283.15, 303.15, 292.15, "Zone temperature set point for heating"),
    ("oveValCoi_u", "1", 0.0, 1.0, 0.0, "AHU heating coil valve control signal"),
    ("oveValRad_u", "1", 0.0, 1.0, 0.0, "Radiator valve control signal"),
)  # fmt: skip
# name, unit, description
_MEASUREMENTS = (
    ("ahu_reaFloExtAir_y", "m3/s", "AHU extract air volume flowrate"),
    ("ahu_reaFloSupAir_y", "m3/s", "AHU supply air volume flowrate"),
    ("ahu_reaPFanExt_y", "W", "Electrical power consumption of AHU extract fan"),
    ("ahu_reaPFanSup_y", "W", "Electrical power consumption of AHU supply fan"),
    ("ahu_reaTCoiSup_y", "K", "AHU heating coil supply water temperature"),
    ("ahu_reaTHeaRec_y", "K", "AHU air temperature exiting heat recovery in supply air stream"),
    ("ahu_reaTRetAir_y", "K", "AHU return air temperature"),
    ("ahu_reaTSupAir_y", "K", "AHU supply air temperature"),
    ("dh_reaTRetHyd_y", "K", "Hydronic heating system return temperature"),
    ("dh_reaTSupHyd_y", "K", "Hydronic heating system supply temperature"),
    ("reaCO2Zon_y", "ppm", "Zone CO2 concentration"),
    ("reaPPum_y", "W", "Electrical power consumption of pump"),
    ("reaQHea_y", "W", "District heating thermal power consumption"),
    ("reaTCoiRet_y", "K", "AHU heating coil return water temperature"),
    ("reaTZon_y", "K", "Zone air temperature"),
    ("weaSta_reaWeaCeiHei_y", "m", "Cloud cover ceiling height measurement"),
    ("weaSta_reaWeaCloTim_y", "s", "Day number with units of seconds"),
    ("weaSta_reaWeaHDifHor_y", "W/m2", "Horizontal diffuse solar radiation measurement"),
    ("weaSta_reaWeaHDirNor_y", "W/m2", "Direct normal radiation measurement"),
    ("weaSta_reaWeaHGloHor_y", "W/m2", "Global horizontal solar irradiation measurement"),
    ("weaSta_reaWeaHHorIR_y", "W/m2", "Horizontal infrared irradiation measurement"),
    ("weaSta_reaWeaLat_y", "rad", "Latitude of the location"),
    ("weaSta_reaWeaLon_y", "rad", "Longitude of the location"),
    ("weaSta_reaWeaNOpa_y", "1", "Opaque sky cover measurement"),
    ("weaSta_reaWeaNTot_y", "1", "Sky cover measurement"),
    ("weaSta_reaWeaPAtm_y", "Pa", "Atmospheric pressure measurement"),
    ("weaSta_reaWeaRelHum_y", "1", "Outside relative humidity measurement"),
    ("weaSta_reaWeaSolAlt_y", "rad", "Solar altitude angle measurement"),
    ("weaSta_reaWeaSolDec_y", "rad", "Solar declination angle measurement"),
    ("weaSta_reaWeaSolHouAng_y", "rad", "Solar hour angle measurement"),
    ("weaSta_reaWeaSolTim_y", "s", "Solar time"),
    ("weaSta_reaWeaSolZen_y", "rad", "Solar zenith angle measurement"),
    ("weaSta_reaWeaTBlaSky_y", "K", "Black-body sky temperature measurement"),
    ("weaSta_reaWeaTDewPoi_y", "K", "Dew point temperature measurement"),
    ("weaSta_reaWeaTDryBul_y", "K", "Outside drybulb temperature measurement"),
    ("weaSta_reaWeaTWetBul_y", "K", "Wet bulb temperature measurement"),
    ("weaSta_reaWeaWinDir_y", "rad", "Wind direction measurement"),
    ("weaSta_reaWeaWinSpe_y", "m/s", "Wind speed measurement"),
)  # fmt: skip

INPUTS: tuple[V.Var, ...] = tuple(
    V.Var(name=n, kind="input", unit=u, min=lo, max=hi, start=s, description=d)
    for n, u, lo, hi, s, d in _INPUTS
)
MEASUREMENTS: tuple[V.Var, ...] = tuple(
    V.Var(name=n, kind="output", unit=u, description=d) for n, u, d in _MEASUREMENTS
)


def variables() -> tuple[list[V.Var], list[V.Var]]:
    """(Real, Boolean) variables of the stand-in in value-reference order."""
    return V.real_variables(INPUTS, MEASUREMENTS, ()), V.bool_variables(INPUTS, ())


def build_standin(out: str | Path) -> Path:
    """Build the stand-in FMU at ``out`` (a ``.fmu`` zip) and return its path.

    Needs a C compiler (``cc`` or ``$CC``) and fmpy's FMI headers, like our emulator's build.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    reals, bools = variables()
    source = HERE / "standin.c"
    with tempfile.TemporaryDirectory(prefix="standin_fmu_") as d:
        tmp = Path(d)
        res = resources.write_resources(tmp / "resources")
        h = hashlib.sha256(source.read_bytes())
        h.update(repr([(v.name, v.kind, v.unit, v.min, v.max) for v in reals + bools]).encode())
        guid = build.guid_from_digest(h.hexdigest())
        (tmp / "variables.h").write_text(build.variables_header(guid, reals, bools))
        (tmp / "modelDescription.xml").write_text(
            build.model_description(
                guid, reals, bools, model_identifier=MODEL_IDENTIFIER, can_serialize=False,
                description="Test stand-in with BOPTEST's interface of "
                "singlezone_commercial_hydronic (crude two-node physics)",
            )
        )  # fmt: skip
        so = tmp / f"{MODEL_IDENTIFIER}.so"
        build.compile_library(
            so, tmp, sources=(source, build.HERE / "tables.c"),
            extra_flags=("-Wno-unused-parameter",),
        )  # fmt: skip
        files = {
            "modelDescription.xml": tmp / "modelDescription.xml",
            f"binaries/linux64/{MODEL_IDENTIFIER}.so": so,
            **{f"resources/{p.name}": p for p in res},
        }
        build.write_zip(out, files)
    return out
