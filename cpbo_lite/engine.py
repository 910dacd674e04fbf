"""The closed-loop engine: one 900 s step loop, under a policy or the building's own control.

:func:`run_steps` drives a building with the interface of :class:`cpbo_lite.building.Building`
(:class:`cpbo_lite.building.BuildingLike`) under a *policy* (:func:`mpc_policy`,
:func:`excitation_policy`, or None for the building's baseline controller) and returns a
*step table*, one row per 900 s step ``k`` from ``t_k`` to ``t_{k+1} = t_k + 900 s``:

==========================  ==========================================================
``time_s``                  start of the step t_k [s of the year]
``y_c``                     zone temperature at t_k [degC] (the previous step's output)
``valve``                   radiator valve over the step [-]: the override when one was
                            set, else the valve the building's baseline controller applied,
                            BOPTEST's ``oveValRad_y``, after the step
``TDryBul_c``, ``HGloHor``  weather at t_k from the building's forecast [degC, W/m2]
``price``                   heating price during the step [EUR/kWh]
``reaQHea_y``               district-heating power sampled at t_{k+1} [W]
``q_mean_w``                mean district-heating power over the step [W]
                            (:class:`EnergyMeter`)
``y_next_c``                zone temperature at t_{k+1} [degC]
``t_out_next_c``            outdoor dry-bulb measured by the building's weather station
                            (``weaSta_reaWeaTDryBul_y``) at t_{k+1} [degC]; NaN when the
                            building has no such output
``controller``              "baseline", "excitation" or "mpc"
==========================  ==========================================================

This is the convention of every step table the project stores: one row per step,
``time_s`` the *start* of the step, temperatures in degC (converted from BOPTEST's kelvin
once, here), and a quantity sampled at the end of the step named ``*_next_*`` (or, for
BOPTEST's power ``reaQHea_y``, said so above).

MPC rows also hold ``lower_c`` (the MPC's active lower bound on y(1)), ``solve_ms``,
``status``, ``success``, ``fallback`` and ``max_slack``. Rows of the ARX data are (``y_c``;
``valve``, ``TDryBul_c``, ``HGloHor``), exactly the convention of :mod:`cpbo_lite.arx`. The
metrics of a table (cost, bounds, violations) are at the end of this module.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from . import config
from .building import BuildingLike
from .excitation import ExcitationSettings, RandomBangBang
from .inputs import Forecast
from .mpc import MPCController, MPCSettings, lower_bounds
from .occupants import energy_cost_eur

ARX_COLUMNS: tuple[str, ...] = ("valve", "TDryBul_c", "HGloHor")
#: ``policy(time_s, y_c, forecast) -> (valve or None, extra columns)``: the forecast
#: (:class:`cpbo_lite.inputs.Forecast`) starts at ``time_s`` and has
#: ``policy.forecast_steps`` sample times (1 when unset); the extra columns are the same
#: names at every step.
Policy = Callable[[float, float, Forecast], tuple[float | None, dict[str, Any]]]


class ForecastReader:
    """Forecast arrays from the *current* time t_0 on, checked against the building's clock.

    BOPTEST's forecast, and :meth:`cpbo_lite.building.Building.forecast`, start at the current
    time; a building whose forecast starts elsewhere is an error rather than a silent shift of
    prices and weather by a step. A building with ``forecast_arrays`` (our
    :class:`cpbo_lite.building.Building`) serves slices of arrays computed once; any other
    building's ``forecast`` table is converted here.
    """

    def __init__(self, building: BuildingLike) -> None:
        self.building = building
        self._arrays = getattr(building, "forecast_arrays", None)

    def __call__(self, n_steps: int, time_s: float) -> Forecast:
        """``n_steps`` sample times t_0 .. t_{n-1} with t_0 = ``time_s``."""
        if self._arrays is not None:
            fc = self._arrays(n_steps)
        else:
            frame = self.building.forecast(n_steps)
            fc = Forecast.from_frame(frame, time_s, config.STEP_S).head(n_steps)
        t0 = fc.time[0]
        if abs(t0 - time_s) > 1e-6:
            raise ValueError(
                f"the building's forecast starts at {t0} s, not now ({time_s} s); "
                "forecasts must start at the current time, as BOPTEST's do"
            )
        return fc

    def day_context_c(self, day: int) -> float:
        """The context z_t of ``day`` [degC] (paper, Sec. 4.2): the mean forecast outdoor
        temperature over its 96 steps, read at the day's start 00:00 (the building's time)."""
        fc = self(config.STEPS_PER_DAY, day * config.DAY_S)
        return float(fc["TDryBul"].mean() - config.T0_K)

    def day_context_ahead_c(self, day: int, time_s: float) -> float:
        """The context z_t of a later ``day`` [degC] read now, at ``time_s``: the same 96
        forecast values as :meth:`day_context_c` reads at that day's start (a perfect
        forecast), for a tuner that proposes a day's theta before the day begins."""
        first = round((day * config.DAY_S - time_s) / config.STEP_S)
        if first < 0:
            raise ValueError(f"day {day} starts before now ({time_s} s)")
        fc = self(first + config.STEPS_PER_DAY, time_s)
        return float(fc["TDryBul"][first:].mean() - config.T0_K)


# --- the step loop ----------------------------------------------------------------------


def run_steps(
    building: BuildingLike,
    start_time_s: float,
    n_steps: int,
    policy: Policy | None = None,
    *,
    y_now_c: float = math.nan,
    controller: str = "baseline",
    meter: EnergyMeter | None = None,
    setpoint_c: Callable[[float], float] | None = None,
) -> pd.DataFrame:
    """Step the building ``n_steps`` times under ``policy`` and return the step table.

    Parameters
    ----------
    building : the building (:class:`cpbo_lite.building.BuildingLike`), at ``start_time_s``.
    start_time_s : the building's current time [s of the year].
    n_steps : number of 900 s steps.
    policy : ``policy(time_s, y_c, forecast) -> (valve or None, extra columns)`` (see
        :data:`Policy`); None means the building's own baseline control (no override).
    y_now_c : zone temperature at the current time [degC] (NaN when unknown, e.g. at reset).
    controller : label written to the ``controller`` column.
    meter : the :class:`EnergyMeter` to continue (default: a new one at the building's
        current reading).
    setpoint_c : with no ``policy``: ``setpoint_c(time_s)`` is the zone setpoint [degC] the
        baseline controller is given over the step from ``time_s`` (BOPTEST's override
        ``oveTZonSet_u``), NaN for its own schedule (e.g.
        :func:`cpbo_lite.schedule.baseline_setpoint_c`).

    A long run may be split into several calls (e.g. one per day): pass the previous
    table's :func:`last_y_c` as ``y_now_c`` and the same ``meter`` (which saves re-reading
    the building's history); :func:`mpc_policy` carries its own memory of the last step.
    """
    if n_steps < 0:
        raise ValueError(f"n_steps must be >= 0, got {n_steps}")
    y = float(y_now_c)
    reader = ForecastReader(building)
    meter = meter or EnergyMeter(building)
    n_fc = int(getattr(policy, "forecast_steps", 1))
    t0_k, step_s, start = config.T0_K, config.STEP_S, float(start_time_s)
    rows: list[tuple[float, ...]] = []  # one per step, in the order of _STEP_COLUMNS
    extra_cols: dict[str, list[Any]] = {}
    for k in range(n_steps):
        t = start + k * step_s
        fc = reader(n_fc, t)
        valve, extra = (None, {}) if policy is None else policy(t, y, fc)
        if valve is not None:
            out = building.step({"oveValRad_u": float(valve)})
        elif setpoint_c is not None and math.isfinite(sp := float(setpoint_c(t))):
            out = building.step({"oveTZonSet_u": sp + t0_k})
        else:
            out = building.step(None)
        y_next = float(out["reaTZon_y"]) - t0_k
        rows.append((
            t, y, float(out["oveValRad_y"]) if valve is None else float(valve),
            float(fc["TDryBul"][0]) - t0_k, float(fc["HGloHor"][0]),
            float(fc["PriceDistrictHeatingPower"][0]), float(out["reaQHea_y"]),
            meter.mean_power_w(out), y_next,
            float(out.get("weaSta_reaWeaTDryBul_y", math.nan)) - t0_k,
        ))  # fmt: skip
        for name, v in extra.items():
            extra_cols.setdefault(name, []).append(v)
        y = y_next
    # the table in one construction (a column added to a frame costs as much as the frame)
    values = np.array(rows, dtype=float).reshape(n_steps, len(_STEP_COLUMNS))
    data: dict[str, Any] = {c: values[:, i] for i, c in enumerate(_STEP_COLUMNS)}
    data["controller"] = [controller] * n_steps
    data.update(extra_cols)
    return pd.DataFrame(data)


#: The columns of every step table, in order (then ``controller`` and a policy's extras).
_STEP_COLUMNS: tuple[str, ...] = (
    "time_s", "y_c", "valve", "TDryBul_c", "HGloHor", "price", "reaQHea_y", "q_mean_w",
    "y_next_c", "t_out_next_c",
)  # fmt: skip


class EnergyMeter:
    """Mean district-heating power of each step [W] from the building's cumulative heat energy
    [J], :attr:`cpbo_lite.building.Building.heat_energy_j` (our FMU's meter ``reaEHea_y``, the
    exact integral of ``reaQHea_y``, or for an FMU without one ``reaQHea_y`` integrated from
    30 s samples as BOPTEST's KPIs do); for a building without it, the end-of-step sample of
    ``reaQHea_y``."""

    def __init__(self, building: BuildingLike) -> None:
        self._building = building
        self._e_prev = self._energy_now()

    def _energy_now(self) -> float:
        """The building's cumulative heat energy now [J] (NaN when it has none)."""
        return float(getattr(self._building, "heat_energy_j", math.nan))

    def mean_power_w(self, out: Mapping[str, float]) -> float:
        e_now = self._energy_now()
        dq = (e_now - self._e_prev) / config.STEP_S
        self._e_prev = e_now
        return float(dq) if math.isfinite(dq) else float(out["reaQHea_y"])


def last_y_c(steps: pd.DataFrame, default: float = math.nan) -> float:
    """Zone temperature at the end of a step table [degC]."""
    return float(steps["y_next_c"].iloc[-1]) if len(steps) else default


def arx_data(steps: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(y [degC], U (T, 3), time_s) of a step table, in the ARX's convention.

    The first row's ``y_c`` may be unknown (right after a reset); it is then dropped.
    """
    df = steps
    if len(df) and not np.isfinite(df["y_c"].iloc[0]):
        df = df.iloc[1:]
    return (
        df["y_c"].to_numpy(float),
        df[list(ARX_COLUMNS)].to_numpy(float),
        df["time_s"].to_numpy(float),
    )


def arx_history(steps: pd.DataFrame, n: int) -> tuple[np.ndarray, np.ndarray]:
    """History for :meth:`MPCController.initialise` from the last ``n`` steps of a table.

    Returns ``n + 1`` zone temperatures (the last = now) and the ``n`` input rows.
    """
    if len(steps) < n + 1:
        raise ValueError(f"need at least {n + 1} steps of history, got {len(steps)}")
    tail = steps.iloc[-n:]
    ys = np.append(tail["y_c"].to_numpy(float), float(tail["y_next_c"].iloc[-1]))
    return ys, tail[list(ARX_COLUMNS)].to_numpy(float)


# --- policies ---------------------------------------------------------------------------


def excitation_policy(settings: ExcitationSettings) -> Policy:
    """Randomised bang-bang on the valve (:class:`cpbo_lite.excitation.RandomBangBang`)."""
    ctrl = RandomBangBang(settings)

    def policy(time_s: float, y_c: float, fc: Forecast) -> tuple[float, dict]:
        # before the first measurement keep the valve closed
        return (ctrl(y_c) if np.isfinite(y_c) else 0.0), {}

    return policy


def mpc_policy(controller: MPCController) -> Policy:
    """Receding-horizon MPC: observe the finished step, solve, apply the first move.

    The policy remembers the ARX inputs of the step it last decided (valve, outdoor
    temperature [degC] and GHI [W/m2] at the step's start), so one policy can drive several
    :func:`run_steps` calls in a row (e.g. day by day). Its first call only solves: the
    controller's history must already end with the step just finished (``initialise``).
    """
    last_inputs: list[float] | None = None

    def policy(time_s: float, y_c: float, fc: Forecast) -> tuple[float, dict]:
        nonlocal last_inputs
        if last_inputs is not None:
            controller.observe(y_c, last_inputs)
        u = controller.act(fc, time_s)
        last_inputs = [float(u), float(fc["TDryBul"][0]) - config.T0_K, float(fc["HGloHor"][0])]
        rec = controller.records[-1]
        extra = {
            "lower_c": rec.lower_c,
            "solve_ms": 1e3 * rec.solve_time_s,
            "status": rec.status,
            "success": rec.success,
            "fallback": rec.fallback,
            "max_slack": rec.max_slack,
        }
        return u, extra

    policy.forecast_steps = controller.settings.horizon + 1  # type: ignore[attr-defined]
    return policy


# --- metrics ----------------------------------------------------------------------------


def total_cost_eur(steps: pd.DataFrame) -> float:
    """Heating cost over the table [EUR]: the integral of the steps' mean power ``q_mean_w``
    (the energy meter's) times the price, constant over each step."""
    return energy_cost_eur(steps["q_mean_w"].to_numpy(float), steps["price"].to_numpy(float))


def total_energy_kwh(steps: pd.DataFrame) -> float:
    """District-heating energy over the table [kWh] (from the steps' mean power)."""
    return float(steps["q_mean_w"].to_numpy(float).sum() * config.STEP_S / 3.6e6)


def daily_cost_eur(steps: pd.DataFrame) -> pd.Series:
    """Heating cost per day of the year [EUR] (the sum of each step's cost)."""
    q, p = steps["q_mean_w"].to_numpy(float), steps["price"].to_numpy(float)
    step_cost = [energy_cost_eur(q[i : i + 1], p[i : i + 1]) for i in range(len(q))]
    day = (steps["time_s"].to_numpy(float) // config.DAY_S).astype(int)
    return pd.Series(step_cost, index=day).groupby(level=0).sum()


def sample_bounds(
    steps: pd.DataFrame,
    theta: Sequence[float],
    protocol: str = config.DEFAULT_PROTOCOL,
    settings: MPCSettings | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times t_{k+1}, lower, upper) [s, degC, degC] at the end of each step of a table: the
    bounds an MPC with ``theta``, ``protocol`` and ``settings`` put on each step's outcome
    y_next_c (:func:`cpbo_lite.mpc.lower_bounds` at t_{k+1} with the next step's price; the
    last step holds its own)."""
    s = settings or MPCSettings()
    t_end = steps["time_s"].to_numpy(float) + config.STEP_S
    lower = lower_bounds(t_end, steps["price"].to_numpy(float), theta, s, protocol)
    return t_end, lower, np.full_like(lower, s.upper_c)


def violation_kh(y_c: Any, lower_c: Any, upper_c: Any) -> float:
    """Temperature violation sum_k (max(0, lower - y) + max(0, y - upper)) 900 s [K h]."""
    y, lo, up = (np.asarray(v, float) for v in (y_c, lower_c, upper_c))
    if not (y.shape == lo.shape == up.shape):
        raise ValueError(f"shapes differ: y {y.shape}, lower {lo.shape}, upper {up.shape}")
    if not np.isfinite(y).all():
        raise ValueError("y_c contains NaN/inf")
    dev = np.maximum(0.0, lo - y) + np.maximum(0.0, y - up)
    return float(dev.sum() * config.STEP_S / 3600.0)
