"""A small linear stand-in for the building FMU, for tests of the ARX / MPC / experiment code.

Two thermal nodes (zone air with furniture, building mass), a radiator whose output falls with
the zone temperature, solar gains through windows, weekday internal gains, and an internal
P controller tracking BOPTEST's baseline schedule when the valve is not overridden. It mimics
the interface of ``cpbo_lite.building.Building`` (``reset``, ``step``, ``history``,
``forecast``, ``get_state``/``set_state``) with BOPTEST's names and units (kelvin, W, s).
Numbers are round values of the building's order of magnitude, not a calibrated model.
"""

from __future__ import annotations

import copy

import numpy as np
import pandas as pd

from cpbo_lite.arx import ARXModel, ARXSettings, fit_arx
from cpbo_lite.config import DAY_S, STEP_S, T0_K
from cpbo_lite.engine import arx_history, run_steps
from cpbo_lite.excitation import ExcitationSettings, RandomBangBang
from cpbo_lite.inputs import heating_price


def weather_at(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic outdoor temperature [K] and GHI [W/m2]."""
    t = np.asarray(time_s, float)
    day = t / DAY_S
    tout = 2.0 + 3.0 * np.sin(2 * np.pi * (day - 0.375)) + 2.5 * np.sin(2 * np.pi * day / 5.3)
    ghi = np.maximum(0.0, 350.0 * np.sin(2 * np.pi * (day % 1.0 - 0.3) / 0.8))
    ghi = ghi * (0.6 + 0.4 * np.cos(2 * np.pi * day / 3.1) ** 2)
    return tout + T0_K, ghi


def baseline_setpoint_c(time_s: float) -> float:
    """22 C Mon 03-19 and Tue-Fri 05-19, 19 C otherwise (day 0 = Monday)."""
    day = int(time_s // DAY_S)
    hour = (time_s % DAY_S) / 3600
    dow = day % 7
    if dow == 0 and 3 <= hour < 19:
        return 22.0
    if 1 <= dow <= 4 and 5 <= hour < 19:
        return 22.0
    return 19.0


class StandInBuilding:
    """Linear two-node zone with BOPTEST-style names; 900 s steps, 60 s internal steps."""

    CA, CM = 0.6e9, 3.5e9  # J/K: zone air + furniture + partitions, building mass
    UAM, UAO, UMO = 1.5e5, 4.5e3, 1.5e3  # W/K
    Q_NOM = 3.4e5  # W, radiator at valve 1 and 30 K over-temperature
    T_SUP_C = 45.0

    def __init__(self, step_s: int = STEP_S):
        self.step_s = step_s
        self.time_s = 0.0
        self._x = np.array([20.0, 20.0])
        self._valve = 0.0
        self._rows: list[dict] = []

    # --- state -----------------------------------------------------------------------
    def get_state(self) -> dict:
        return {"t": self.time_s, "x": self._x.copy(), "v": self._valve, "rows": len(self._rows)}

    def set_state(self, state: dict) -> None:
        self.time_s, self._x, self._valve = state["t"], state["x"].copy(), state["v"]
        self._rows = self._rows[: state["rows"]]

    def copy(self) -> StandInBuilding:
        return copy.deepcopy(self)

    def reset(self, start_time_s: float, warmup_s: float = 0.0) -> None:
        """Start at 20 C everywhere at ``start_time_s - warmup_s``, run the baseline to start."""
        self.time_s = float(start_time_s - warmup_s)
        self._x = np.array([20.0, 20.0])
        self._rows = []
        while self.time_s < start_time_s - 1e-9:
            self.step({})
        self._rows = []

    # --- physics ---------------------------------------------------------------------
    def _q_rad(self, valve: float, ta: float) -> float:
        return self.Q_NOM * valve * max(0.0, self.T_SUP_C - ta) / 30.0

    def step(self, overrides: dict | None = None) -> dict:
        overrides = overrides or {}
        t0 = self.time_s
        tout_k, ghi = weather_at(np.array([t0]))
        tout = float(tout_k[0] - T0_K)
        gains = 8e4 if (int(t0 // DAY_S) % 7 < 5 and 8 <= (t0 % DAY_S) / 3600 < 17) else 5e3
        manual = "oveValRad_u" in overrides
        sub, dt = 15, self.step_s / 15
        q_sum, v_sum = 0.0, 0.0
        for _ in range(sub):
            ta, tm = self._x
            if manual:
                valve = float(np.clip(overrides["oveValRad_u"], 0.0, 1.0))
            else:
                valve = float(np.clip(0.5 * (baseline_setpoint_c(t0) - ta) + 0.3, 0.0, 1.0))
            q = self._q_rad(valve, ta)
            dta = q + 0.4 * 300.0 * ghi[0] + gains + self.UAM * (tm - ta) + self.UAO * (tout - ta)
            dtm = self.UAM * (ta - tm) + self.UMO * (tout - tm)
            self._x = self._x + dt * np.array([dta / self.CA, dtm / self.CM])
            q_sum += q
            v_sum += valve
        self.time_s = t0 + self.step_s
        self._valve = v_sum / sub
        row = {
            "time": self.time_s,
            "reaTZon_y": self._x[0] + T0_K,
            "reaQHea_y": q_sum / sub,
            "oveValRad_y": self._valve,
            "oveValRad_u": float(overrides.get("oveValRad_u", np.nan)),
            "weaSta_reaWeaTDryBul_y": float(weather_at(np.array([self.time_s]))[0][0]),
            "weaSta_reaWeaHGloHor_y": float(weather_at(np.array([self.time_s]))[1][0]),
            "PriceDistrictHeatingPower": float(heating_price(np.array([t0]))[0]),
        }
        self._rows.append(row)
        return dict(row)

    @property
    def history(self) -> pd.DataFrame:
        return pd.DataFrame(self._rows)

    def measurements(self) -> dict:
        return {"reaTZon_y": self._x[0] + T0_K, "time": self.time_s}

    def forecast(self, n_steps: int) -> pd.DataFrame:
        t = self.time_s + self.step_s * np.arange(n_steps)
        tout, ghi = weather_at(t)
        return pd.DataFrame(
            {"time": t, "TDryBul": tout, "HGloHor": ghi, "PriceDistrictHeatingPower": heating_price(t)}
        )


def excitation_data(
    *, start_day: int = 35, warmup_days: int = 2, n_steps: int = 672, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Randomised bang-bang on the stand-in (default: a week from day 35 after two days of
    baseline): zone temperatures at the step starts [degC] and the ARX input rows (valve [-],
    outdoor temperature [degC], GHI [W/m2])."""
    b = StandInBuilding()
    b.reset(start_day * DAY_S, warmup_days * DAY_S)
    ctrl = RandomBangBang(ExcitationSettings(seed=seed))
    ys, us = [], []
    for _ in range(n_steps):
        y = b.measurements()["reaTZon_y"] - T0_K
        fc = b.forecast(1)
        v = ctrl(y)
        b.step({"oveValRad_u": v})
        ys.append(y)
        us.append([v, fc["TDryBul"].iloc[0] - T0_K, fc["HGloHor"].iloc[0]])
    return np.array(ys), np.array(us)


def baseline_history(
    time_s: float, n: int, *, warmup_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """The ARX history at ``time_s`` [s] of the stand-in under its own (baseline) control,
    for :meth:`cpbo_lite.mpc.MPCController.initialise`: ``n + 1`` zone temperatures [degC]
    (the last at ``time_s``) and the ``n`` input rows before it. The stand-in starts
    ``warmup_s`` before the first of the ``n + 1`` steps the closed-loop engine records."""
    start = time_s - (n + 1) * STEP_S
    b = StandInBuilding()
    b.reset(start, warmup_s)
    return arx_history(run_steps(b, start, n + 1), n)


#: The spec of :class:`StandInBuilding` for ``RunConfig.building`` / the notebooks' ``BUILDING``.
SPEC = "standin_building:StandInBuilding"


def standin_arx(settings: ARXSettings | None = None) -> ARXModel:
    """The ARX (default settings: ARX(10)) fitted on :func:`excitation_data`, recorded as
    fitted on the stand-in (:data:`SPEC`)."""
    ys, us = excitation_data()
    return fit_arx(ys, us, settings or ARXSettings(), fitted_on={"stand_in": SPEC})
