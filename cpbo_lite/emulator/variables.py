"""The FMU's variables: one list from which both ``modelDescription.xml`` and the C header
``variables.h`` are generated, so that names, value references, units and ranges agree.

Names, units, input ranges and the ``_u`` / ``_activate`` / ``_y`` convention are BOPTEST's
(emulator facts and ``../shared/reference/boptest_interface/``): every input ``<name>_u`` has a
Boolean ``<name>_activate`` and a Real output ``<name>_y``, the signal actually applied (the
override while activated, else the baseline controller's value); both are generated from
:data:`INPUTS`. Additions of ours are marked in their description. ``par_*`` are physical
parameters (defaults: the facts and the calibration, see ``cpbo_lite/emulator/README.md``);
``dbg_*`` exist for tests only.

BOPTEST's forecast points are not FMU variables: they are columns of the CSV files in the FMU's
``resources/`` folder (``time`` in seconds of the year, BOPTEST's column names and units), from
which BOPTEST serves forecasts (see ``cpbo_lite/emulator/README.md``, "Interface notes").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Var:
    """One FMU variable.

    ``kind`` is ``"input"`` (a BOPTEST ``_u`` signal; its ``_activate`` Boolean and its
    ``_y`` output are implied), ``"output"``, ``"parameter"`` (Real), ``"bool_parameter"`` or
    ``"activate"`` (generated).
    ``name`` is also its C identifier (``R_<name>``, ``B_<name>`` in ``variables.h``).
    """

    name: str
    kind: str
    unit: str = "1"
    start: float = 0.0
    min: float | None = None
    max: float | None = None
    description: str = ""


#: Overridable inputs (BOPTEST's names, units and ranges). The start value is the baseline
#: signal's typical value.
INPUTS: tuple[Var, ...] = (
    Var(name="oveValRad_u", kind="input", unit="1", start=0.0, min=0.0, max=1.0,
        description="Radiator valve position command (0 closed, 1 open; the valve follows "
        "it with a first-order actuator lag, see reaValRad_y)"),
    Var(name="oveTZonSet_u", kind="input", unit="K", start=294.15, min=283.15, max=303.15,
        description="Zone air temperature setpoint of the radiator-valve PI"),
    Var(name="oveTSupSetAir_u", kind="input", unit="K", start=293.15, min=288.15, max=313.15,
        description="AHU supply air temperature setpoint"),
    Var(name="dh_oveTSupSetHea_u", kind="input", unit="K", start=313.15, min=283.15,
        max=333.15, description="Heating water supply temperature setpoint (capped at the "
        "district-heating primary temperature minus the exchanger approach)"),
    Var(name="ahu_oveFanSup_u", kind="input", unit="1", start=0.3, min=0.0, max=1.0,
        description="AHU supply fan speed"),
    Var(name="ahu_oveFanRet_u", kind="input", unit="1", start=0.22, min=0.0, max=1.0,
        description="AHU extract (return) fan speed"),
    Var(name="oveCO2ZonSet_u", kind="input", unit="ppm", start=970.0, min=400.0, max=1000.0,
        description="Zone CO2 setpoint of the supply fan control"),
    Var(name="ovePum_u", kind="input", unit="Pa", start=50000.0, min=0.0, max=50000.0,
        description="Heating pump pressure head setpoint"),
    Var(name="oveValCoi_u", kind="input", unit="1", start=0.0, min=0.0, max=1.0,
        description="AHU heating coil valve position"),
)  # fmt: skip

OUTPUTS: tuple[Var, ...] = (
    Var(name="reaTZon_y", kind="output", unit="K", start=293.15, description="Zone air temperature"),
    Var(name="reaQHea_y", kind="output", unit="W",
        description="Thermal power drawn from district heating (radiator, coil, pipe losses)"),
    Var(name="reaPPum_y", kind="output", unit="W", description="Heating pump electric power"),
    Var(name="reaCO2Zon_y", kind="output", unit="ppm", start=419.0, description="Zone CO2"),
    Var(name="ahu_reaTSupAir_y", kind="output", unit="K", start=293.15,
        description="AHU supply air temperature"),
    Var(name="ahu_reaTRetAir_y", kind="output", unit="K", start=293.15,
        description="AHU return (extract) air temperature"),
    Var(name="ahu_reaTHeaRec_y", kind="output", unit="K", start=293.15,
        description="Air temperature after the heat recovery wheel"),
    Var(name="ahu_reaTCoiSup_y", kind="output", unit="K", start=293.15,
        description="Heating coil water inlet temperature"),
    Var(name="reaTCoiRet_y", kind="output", unit="K", start=293.15,
        description="Heating coil water outlet temperature"),
    Var(name="ahu_reaFloSupAir_y", kind="output", unit="m3/s", description="Supply air flow"),
    Var(name="ahu_reaFloExtAir_y", kind="output", unit="m3/s", description="Extract air flow"),
    Var(name="ahu_reaPFanSup_y", kind="output", unit="W", description="Supply fan power"),
    Var(name="ahu_reaPFanExt_y", kind="output", unit="W", description="Extract fan power"),
    Var(name="dh_reaTSupHyd_y", kind="output", unit="K", start=293.15,
        description="Heating water supply temperature"),
    Var(name="dh_reaTRetHyd_y", kind="output", unit="K", start=293.15,
        description="Heating water return temperature (mixed)"),
    Var(name="weaSta_reaWeaTDryBul_y", kind="output", unit="K", start=273.15,
        description="Outdoor dry bulb temperature"),
    Var(name="weaSta_reaWeaHGloHor_y", kind="output", unit="W/m2",
        description="Global horizontal irradiation"),
    Var(name="weaSta_reaWeaHDifHor_y", kind="output", unit="W/m2",
        description="Diffuse horizontal irradiation"),
    Var(name="weaSta_reaWeaHDirNor_y", kind="output", unit="W/m2",
        description="Direct normal irradiation"),
    Var(name="weaSta_reaWeaRelHum_y", kind="output", unit="1",
        description="Outdoor relative humidity"),
    Var(name="weaSta_reaWeaSolAlt_y", kind="output", unit="rad", description="Solar altitude"),
    Var(name="weaSta_reaWeaSolZen_y", kind="output", unit="rad", description="Solar zenith angle"),
    Var(name="weaSta_reaWeaSolDec_y", kind="output", unit="rad",
        description="Solar declination angle"),
    Var(name="weaSta_reaWeaSolTim_y", kind="output", unit="s",
        description="Solar time: clock time plus equation of time and longitude correction"),
    Var(name="weaSta_reaWeaSolHouAng_y", kind="output", unit="rad",
        description="Solar hour angle (2 pi solar time / 1 day - pi, not wrapped, as BOPTEST)"),
    Var(name="weaSta_reaWeaCloTim_y", kind="output", unit="s",
        description="Clock time, seconds of the year"),
    Var(name="weaSta_reaWeaLat_y", kind="output", unit="rad", description="Latitude"),
    Var(name="weaSta_reaWeaLon_y", kind="output", unit="rad", description="Longitude"),
    Var(name="weaSta_reaWeaTDewPoi_y", kind="output", unit="K", start=273.15,
        description="Outdoor dew point temperature"),
    Var(name="weaSta_reaWeaTWetBul_y", kind="output", unit="K", start=273.15,
        description="Outdoor wet bulb temperature (psychrometric, over water)"),
    Var(name="weaSta_reaWeaTBlaSky_y", kind="output", unit="K", start=273.15,
        description="Black-body sky temperature from dry bulb, dew point and opaque sky cover"),
    Var(name="weaSta_reaWeaHHorIR_y", kind="output", unit="W/m2",
        description="Horizontal infrared irradiation"),
    Var(name="weaSta_reaWeaPAtm_y", kind="output", unit="Pa", start=101325.0,
        description="Atmospheric pressure"),
    Var(name="weaSta_reaWeaNTot_y", kind="output", unit="1", description="Total sky cover"),
    Var(name="weaSta_reaWeaNOpa_y", kind="output", unit="1", description="Opaque sky cover"),
    Var(name="weaSta_reaWeaCeiHei_y", kind="output", unit="m",
        description="Cloud ceiling height"),
    Var(name="weaSta_reaWeaWinSpe_y", kind="output", unit="m/s", description="Wind speed"),
    Var(name="weaSta_reaWeaWinDir_y", kind="output", unit="rad",
        description="Wind direction (0 north, pi/2 east)"),
    Var(name="reaValRad_y", kind="output", unit="1",
        description="Radiator valve position after the actuator lag (addition; oveValRad_y is "
        "the command)"),
    Var(name="reaValCoi_y", kind="output", unit="1",
        description="Applied heating coil valve position (addition)"),
    Var(name="reaTZonSet_y", kind="output", unit="K", start=292.15,
        description="Applied zone setpoint (schedule or override) (addition)"),
    Var(name="reaQRad_y", kind="output", unit="W",
        description="Heat emitted by the radiator into the zone (addition)"),
    Var(name="reaQCoi_y", kind="output", unit="W", description="Heating coil power (addition)"),
    Var(name="reaQPip_y", kind="output", unit="W",
        description="Distribution pipe heat loss (addition)"),
    Var(name="reaEHea_y", kind="output", unit="J",
        description="District heating energy since the start time (addition)"),
    Var(name="reaOcc_y", kind="output", unit="1", description="Occupant count (addition)"),
    Var(name="dbg_QLos_y", kind="output", unit="W",
        description="Test only: modelled heat losses of building, AHU and pipes minus solar "
        "and internal gains; equals reaQHea_y at steady state"),
)  # fmt: skip

PARAMETERS: tuple[Var, ...] = (
    # --- zone ------------------------------------------------------------------------------
    Var(name="par_VZon", kind="parameter", unit="m3", start=27200.0, min=1.0, max=1e6,
        description="Zone air volume (facts)"),
    Var(name="par_furFac", kind="parameter", unit="1", start=5.0, min=1.0, max=20.0,
        description="Zone air heat capacity multiplier for furniture (facts: 5)"),
    Var(name="par_mInf", kind="parameter", unit="kg/s", start=1.26, min=0.0, max=20.0,
        description="Infiltration of outdoor air (facts)"),
    Var(name="par_hCon", kind="parameter", unit="W/(m2.K)", start=1.5, min=0.5, max=10.0,
        description="Interior convective heat transfer coefficient of walls and partitions "
        "(ceilings x2, floors x0.28)"),
    Var(name="par_hRad", kind="parameter", unit="W/(m2.K)", start=5.0, min=0.5, max=10.0,
        description="Interior long-wave radiative heat transfer coefficient"),
    Var(name="par_TGro", kind="parameter", unit="K", start=283.15, min=263.15, max=303.15,
        description="Ground temperature (facts)"),
    # --- windows and sun ---------------------------------------------------------------------
    Var(name="par_UGla", kind="parameter", unit="W/(m2.K)", start=1.85, min=0.3, max=6.0,
        description="Centre-of-glass U-value (facts)"),
    Var(name="par_UFra", kind="parameter", unit="W/(m2.K)", start=1.4, min=0.3, max=6.0,
        description="Window frame U-value (facts)"),
    Var(name="par_fraFra", kind="parameter", unit="1", start=0.1, min=0.0, max=0.5,
        description="Window frame fraction (facts)"),
    Var(name="par_SHGC", kind="parameter", unit="1", start=0.65, min=0.0, max=0.9,
        description="Solar heat gain coefficient of the glazing at normal incidence (facts)"),
    Var(name="par_shaFac", kind="parameter", unit="1", start=1.0, min=0.0, max=1.0,
        description="Fraction of the facade irradiation not blocked by surroundings"),
    Var(name="par_solFraAir", kind="parameter", unit="1", start=0.1, min=0.0, max=1.0,
        description="Fraction of transmitted solar absorbed by furniture (zone air node)"),
    Var(name="par_albedo", kind="parameter", unit="1", start=0.2, min=0.0, max=1.0,
        description="Ground reflectance"),
    Var(name="par_absOpa", kind="parameter", unit="1", start=0.6, min=0.0, max=1.0,
        description="Solar absorptance of opaque outside surfaces"),
    Var(name="par_lat", kind="parameter", unit="deg", start=55.63, min=-90.0, max=90.0,
        description="Latitude (weather file)"),
    Var(name="par_lon", kind="parameter", unit="deg", start=12.67, min=-180.0, max=180.0,
        description="Longitude (weather file)"),
    Var(name="par_timZon", kind="parameter", unit="h", start=1.0, min=-12.0, max=14.0,
        description="Time zone of the weather file's time stamps"),
    # --- radiator and plant ----------------------------------------------------------------
    Var(name="par_QRadNom", kind="parameter", unit="W", start=340e3, min=1e3, max=2e6,
        description="Radiator nominal power at 55/35 C water and 20 C room (facts)"),
    Var(name="par_nRad", kind="parameter", unit="1", start=1.24, min=1.0, max=1.5,
        description="Radiator exponent (facts)"),
    Var(name="par_fraRadRad", kind="parameter", unit="1", start=0.35, min=0.0, max=1.0,
        description="Radiant fraction of the radiator output (facts)"),
    Var(name="par_VWatRad", kind="parameter", unit="m3", start=2.0, min=0.01, max=50.0,
        description="Radiator water volume (facts)"),
    Var(name="par_mDryRad", kind="parameter", unit="kg", start=9000.0, min=0.0, max=1e5,
        description="Radiator metal mass (facts)"),
    Var(name="par_valAut", kind="parameter", unit="1", start=0.153, min=0.01, max=1.0,
        description="Radiator valve authority in its circuit (fitted to BOPTEST's pump power "
        "against valve position)"),
    Var(name="par_tauVal", kind="parameter", unit="s", start=120.0, min=1.0, max=3600.0,
        description="Valve actuator time constant (facts)"),
    Var(name="par_UAPip", kind="parameter", unit="W/K", start=260.0, min=0.0, max=1e4,
        description="Distribution pipe heat loss coefficient to 20 C (facts)"),
    Var(name="par_CPip", kind="parameter", unit="J/K", start=4.0e6, min=1e4, max=1e8,
        description="Heat capacity of the distribution pipe water and steel"),
    Var(name="par_QHexMax", kind="parameter", unit="W", start=590e3, min=1e3, max=5e6,
        description="District heating exchanger capacity (facts)"),
    Var(name="par_TPriDis", kind="parameter", unit="K", start=338.15, min=293.15, max=393.15,
        description="District heating primary supply temperature (facts)"),
    # --- air handling unit -------------------------------------------------------------------
    Var(name="par_epsHeaRec", kind="parameter", unit="1", start=0.8, min=0.0, max=0.99,
        description="Heat recovery effectiveness at nominal air flow (facts; rises linearly "
        "towards 1 at lower flow, as BOPTEST's reference shows)"),
    Var(name="par_VAirNom", kind="parameter", unit="m3/s", start=26.0, min=1.0, max=200.0,
        description="Nominal supply air flow (facts)"),
    Var(name="par_QCoiNom", kind="parameter", unit="W", start=250e3, min=0.0, max=2e6,
        description="Heating coil nominal power (facts)"),
    Var(name="par_CO2Gen", kind="parameter", unit="m3/s", start=1.42e-5, min=0.0, max=1e-4,
        description="CO2 generation per occupant (fitted to BOPTEST's CO2 and occupancy)"),
    Var(name="par_CO2Out", kind="parameter", unit="ppm", start=419.0, min=0.0, max=2000.0,
        description="Outdoor CO2 (facts)"),
    # --- baseline controllers ----------------------------------------------------------------
    Var(name="par_kPI", kind="parameter", unit="1/K", start=0.04, min=0.0, max=10.0,
        description="Radiator valve PI gain (facts)"),
    Var(name="par_TiPI", kind="parameter", unit="s", start=300.0, min=1.0, max=1e5,
        description="Radiator valve PI integral time (facts)"),
    Var(name="par_kFan", kind="parameter", unit="1", start=10.0, min=0.0, max=1000.0,
        description="Supply fan PI gain on the relative CO2 error"),
    Var(name="par_TiFan", kind="parameter", unit="s", start=600.0, min=1.0, max=1e5,
        description="Supply fan PI integral time"),
    Var(name="par_yFanMin", kind="parameter", unit="1", start=0.3, min=0.0, max=1.0,
        description="Supply fan minimum speed (facts)"),
    # --- numerics and tests ------------------------------------------------------------------
    Var(name="par_dtMax", kind="parameter", unit="s", start=60.0, min=1.0, max=600.0,
        description="Largest internal integration step"),
    Var(name="dbg_TDryBul", kind="parameter", unit="K", start=273.15, min=200.0, max=340.0,
        description="Test only: outdoor temperature used when dbg_constWea is true"),
    Var(name="dbg_solSca", kind="parameter", unit="1", start=1.0, min=0.0, max=1.0,
        description="Test only: multiplier on solar irradiation"),
    Var(name="dbg_occSca", kind="parameter", unit="1", start=1.0, min=0.0, max=10.0,
        description="Test only: multiplier on occupancy and internal gains"),
)  # fmt: skip

BOOL_PARAMETERS: tuple[Var, ...] = (
    Var(name="dbg_constWea", kind="bool_parameter", start=0.0,
        description="Test only: constant outdoor temperature dbg_TDryBul instead of the weather"),
)  # fmt: skip


def activate_name(u_name: str) -> str:
    """Name of the Boolean that activates input ``u_name``: ``"oveValRad_u"`` ->
    ``"oveValRad_activate"``."""
    return _stem(u_name) + "_activate"


def applied_name(u_name: str) -> str:
    """Name of the output reporting the signal applied in place of input ``u_name``:
    ``"oveValRad_u"`` -> ``"oveValRad_y"``."""
    return _stem(u_name) + "_y"


def _stem(u_name: str) -> str:
    if not u_name.endswith("_u"):
        raise ValueError(f"input names end with _u, got {u_name!r}")
    return u_name[:-2]


def applied_outputs(inputs: tuple[Var, ...] = INPUTS) -> list[Var]:
    """The ``<name>_y`` output of every input ``<name>_u``, with the input's unit."""
    return [
        Var(name=applied_name(v.name), kind="output", unit=v.unit, start=v.start,
            description=f"Applied {v.description[0].lower()}{v.description[1:]}: the override "
            "while activated, else the baseline controller's value")
        for v in inputs
    ]  # fmt: skip


def real_variables(
    inputs: tuple[Var, ...] = INPUTS,
    outputs: tuple[Var, ...] = OUTPUTS,
    parameters: tuple[Var, ...] = PARAMETERS,
) -> list[Var]:
    """Real variables in value-reference order: inputs, outputs, applied-signal outputs,
    parameters (default: this FMU's)."""
    return [*inputs, *outputs, *applied_outputs(inputs), *parameters]


def bool_variables(
    inputs: tuple[Var, ...] = INPUTS, bool_parameters: tuple[Var, ...] = BOOL_PARAMETERS
) -> list[Var]:
    """Boolean variables in value-reference order: the activations, then parameters."""
    acts = [
        Var(name=activate_name(v.name), kind="activate", start=0.0,
            description=f"Activation of {v.name}")
        for v in inputs
    ]  # fmt: skip
    return [*acts, *bool_parameters]
