"""The paper's economic MPC (Sec. 4.1.2) on the ARX model, built once and re-solved each step.

Problem, for the N = 64 steps of 900 s ahead of the current time t_0::

    min   sum_k  p_k u_k + 1000 eps_k                      k = 0 .. N-1
    s.t.  y(k+1) = ARX(y(k..k-n+1), u(k..k-n+1))           (10-step history)
          y(k+1) <= 26 + eps_k
          y(k+1) >= L_k - eps_k
          0 <= u_k <= 1,  eps_k >= 0

with the lower bound ``L_k`` at time ``t_{k+1} = t_0 + (k+1) 900 s``: theta2 in the
occupied hours (the paper's "daytime"; 07-19 h on weekdays under the default protocol, every
day under the "everyday" one, :func:`cpbo_lite.inputs.occupied_mask`) when the price
``p_{k+1} <= theta1``, 20 C in them when ``p_{k+1} > theta1``, and 15 C (the paper's night
bound, BOPTEST's unoccupied one) at all other times. ``p_k`` is the heating price [EUR/kWh] over step k and
the cost uses ``p_k u_k`` as the paper writes it (valve position times price, not energy).

Condensed form: the ARX is linear, so ``y(1..N) = y_free + G u`` with ``G`` the constant
lower-triangular valve-response matrix (:func:`cpbo_lite.arx.prediction_matrices`). The LP in
(u, eps) then has a *constant* constraint matrix ``[[G, -I], [G, I]]``; each step only the row
bounds (``26 - y_free``, ``L - y_free``) and the costs (``p``) change. The HiGHS model is
passed once and re-solved from the previous optimal basis (dual simplex warm start); this was
the fastest robust option we measured (``benchmarks/bench_mpc.py``).

Forecast units: ``TDryBul`` in kelvin (BOPTEST's), converted to degC for the ARX; ``HGloHor``
in W/m2; ``PriceDistrictHeatingPower`` in EUR/kWh. Zone temperatures are in degC.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import highspy
import numpy as np

from .arx import ARXModel, free_response, valve_response_matrix
from .config import (
    DAY_S,
    DAYTIME_END_H,
    DAYTIME_START_H,
    DEFAULT_PROTOCOL,
    HIGH_PRICE_LOWER_BOUND_C,
    MPC_HORIZON,
    NIGHT_LOWER_BOUND_C,
    SLACK_WEIGHT,
    STEP_S,
    T0_K,
    THETA_BOUNDS,
    UPPER_BOUND_C,
    ThetaBounds,
    check_protocol,
    check_theta,
    check_theta_bounds,
)
from .inputs import daytime_mask, heating_price, occupied_mask

PRICE_COLUMN: str = "PriceDistrictHeatingPower"
#: Forecast columns given in kelvin, converted to degC for the model.
KELVIN_COLUMNS: tuple[str, ...] = ("TDryBul",)


@dataclass(frozen=True, kw_only=True)
class MPCSettings:
    """Settings of the economic MPC (defaults: the paper, via ``config``).

    Attributes
    ----------
    horizon : N, steps (paper: 64, i.e. 16 h).
    step_s : step length [s] (paper: 900).
    slack_weight : weight of the slack eps_k in the cost (paper: 1000).
    upper_c : upper temperature bound [degC] (paper: 26, always).
    night_lower_c : lower bound outside the occupied hours [degC] (paper: 15 at night;
        BOPTEST's unoccupied bound).
    high_price_lower_c : daytime lower bound when the price exceeds theta1 [degC] (paper: 20).
    day_start_h, day_end_h : daytime is ``day_start_h <= hour < day_end_h`` (config: 07-19 h;
        :func:`cpbo_lite.inputs.daytime_mask`).
    protocol : on which days daytime is occupied, "occupied" (weekdays; default) or
        "everyday" (:data:`cpbo_lite.config.PROTOCOLS`); a tuning run gives it its own.
    control_input : the model input the MPC manipulates (the radiator valve).
    time_limit_s : HiGHS time limit per solve [s]; hitting it counts as a failed solve.
    theta_bounds : Theta, the theta the MPC accepts (config: the paper's); a tuning run
        gives it its tuner's bounds.
    """

    horizon: int = MPC_HORIZON
    step_s: int = STEP_S
    slack_weight: float = SLACK_WEIGHT
    upper_c: float = UPPER_BOUND_C
    night_lower_c: float = NIGHT_LOWER_BOUND_C
    high_price_lower_c: float = HIGH_PRICE_LOWER_BOUND_C
    day_start_h: float = DAYTIME_START_H
    day_end_h: float = DAYTIME_END_H
    control_input: str = "oveValRad_u"
    time_limit_s: float = 1.0
    theta_bounds: ThetaBounds = THETA_BOUNDS
    protocol: str = DEFAULT_PROTOCOL

    def __post_init__(self) -> None:
        if not isinstance(self.horizon, int | np.integer) or self.horizon < 1:
            raise ValueError(f"horizon must be an integer >= 1, got {self.horizon!r}")
        if self.step_s <= 0:
            raise ValueError(f"step_s must be > 0 s, got {self.step_s}")
        if not self.slack_weight > 0:
            raise ValueError(f"slack_weight must be > 0, got {self.slack_weight}")
        if not 0.0 <= self.day_start_h < self.day_end_h <= 24.0:
            raise ValueError(
                f"need 0 <= day_start_h < day_end_h <= 24, got {self.day_start_h}, {self.day_end_h}"
            )
        if not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be > 0, got {self.time_limit_s}")
        object.__setattr__(self, "theta_bounds", check_theta_bounds(self.theta_bounds))
        check_protocol(self.protocol, "MPCSettings.protocol")


@dataclass(frozen=True, eq=False)
class MPCResult:
    """One MPC solve.

    Attributes
    ----------
    u : optimal valve sequence u(0..N-1) [-] (NaN when the solve failed).
    u0 : first move, the valve to apply now [-].
    y : predicted zone temperature y(1..N) [degC].
    slack : eps(0..N-1) [K].
    lower, upper : the bounds on y(1..N) [degC].
    cost : optimal objective [EUR/kWh * valve + 1000 K], the paper's.
    status : solver model status ("optimal" on success).
    success : whether the solve returned an optimal solution.
    solve_time_s : wall time of the solve, bound updates included [s].
    """

    u: np.ndarray
    u0: float
    y: np.ndarray
    slack: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    cost: float
    status: str
    success: bool
    solve_time_s: float


def lower_bound_c(
    times_s: Any, price: Any, theta: Sequence[float], settings: MPCSettings | None = None
) -> np.ndarray:
    """The paper's rule: the lower temperature bound [degC] that applies at ``times_s``.

    In the occupied hours (:func:`cpbo_lite.inputs.occupied_mask` with the settings' hours,
    07-19 h, and protocol) theta2 when the price is at or below theta1, 20 C when it is
    above; 15 C at all other times (nights, and weekends under the default protocol). This
    is the one copy of the rule: the MPC's constraints (:func:`lower_bounds`), the bounds
    drawn in Fig. 3 and the violation counts all use it.

    Parameters
    ----------
    times_s : sample times [s of the year] at which the bound holds.
    price : the price [EUR/kWh] that decides each bound: for the bound on y(k+1) at
        t_{k+1}, the price p_{k+1} of the step that starts there (same shape as times_s).
    theta : (theta1 [EUR/kWh], theta2 [degC]), checked against ``settings.theta_bounds``.
    settings : bounds, daytime hours and protocol (default: the paper's, occupied weekdays).
    """
    s = settings or MPCSettings()
    t1, t2 = check_theta(theta, s.theta_bounds)
    day = occupied_mask(times_s, s.protocol, s.day_start_h, s.day_end_h)
    p = np.asarray(price, float)
    return np.where(day, np.where(p <= t1, t2, s.high_price_lower_c), s.night_lower_c)


def lower_bounds(
    time_s: float,
    price: Any,
    theta: Sequence[float],
    settings: MPCSettings | None = None,
) -> np.ndarray:
    """The paper's lower bounds L_k on y(k+1), k = 0..N-1 [degC] (:func:`lower_bound_c` at
    t_{k+1} = t_0 + (k+1) step).

    Parameters
    ----------
    time_s : current time t_0 [s of the year].
    price : prices p_0..p_{N-1} [EUR/kWh] (length N), or p_0..p_N (length N+1). ``p_{k+1}``
        decides ``L_k``; with length N the last bound uses ``p_{N-1}`` (the price held).
    theta : (theta1 [EUR/kWh], theta2 [degC]).
    """
    s = settings or MPCSettings()
    p = np.asarray(price, float)
    N = s.horizon
    if p.ndim != 1 or p.shape[0] < N:
        raise ValueError(f"price must have at least horizon={N} entries, got shape {p.shape}")
    p_next = p[1 : N + 1] if p.shape[0] >= N + 1 else np.append(p[1:N], p[N - 1])
    t_next = time_s + s.step_s * np.arange(1, N + 1)
    return lower_bound_c(t_next, p_next, theta, s)


def forecast_arrays(
    model: ARXModel, forecast: Mapping[str, Any], settings: MPCSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Exogenous inputs (N, n_u - 1) in model units and the price array from a forecast.

    ``forecast`` maps BOPTEST column names to arrays (a DataFrame works): every model input
    other than the control, with ``TDryBul`` in kelvin, and ``PriceDistrictHeatingPower``.
    """
    N = settings.horizon
    cols = []
    for name in model.input_names:
        if name == settings.control_input:
            continue
        if name not in forecast:
            raise ValueError(f"forecast lacks column {name!r}; it has {list(forecast.keys())}")
        v = np.asarray(forecast[name], float)
        if v.ndim != 1 or v.shape[0] < N:
            raise ValueError(
                f"forecast[{name!r}] must have at least horizon={N} entries, got {v.shape}"
            )
        v = v[:N]
        if name in KELVIN_COLUMNS:
            if np.nanmin(v) < 150.0:
                raise ValueError(
                    f"forecast[{name!r}] must be in kelvin (BOPTEST units); got values down to "
                    f"{np.nanmin(v):.2f}, which look like degC"
                )
            v = v - T0_K
        cols.append(v)
    if PRICE_COLUMN not in forecast:
        raise ValueError(f"forecast lacks column {PRICE_COLUMN!r}")
    price = np.asarray(forecast[PRICE_COLUMN], float)
    if price.ndim != 1 or price.shape[0] < N:
        raise ValueError(f"forecast[{PRICE_COLUMN!r}] must have at least {N} entries")
    price = price[: N + 1]
    exo = np.column_stack(cols) if cols else np.zeros((N, 0))
    if not (np.isfinite(exo).all() and np.isfinite(price).all()):
        raise ValueError("forecast contains NaN/inf")
    return exo, price


class EconomicMPC:
    """The paper's economic MPC as a persistent HiGHS LP.

    Parameters
    ----------
    model : the identified ARX model (degC, valve, degC, W/m2).
    settings : horizon, bounds, weights; defaults to the paper's.
    """

    def __init__(self, model: ARXModel, settings: MPCSettings | None = None):
        self.model = model
        self.settings = settings or MPCSettings()
        s = self.settings
        model.input_index(s.control_input)  # raises when the model has no such input
        N = s.horizon
        self.G = valve_response_matrix(model, N, s.control_input)
        self._N = N
        self._h = highspy.Highs()
        self._h.setOptionValue("output_flag", False)
        self._h.setOptionValue("time_limit", float(s.time_limit_s))
        self._h.setOptionValue("presolve", "off")  # tiny dense LP: presolve only costs time
        self._h.passModel(self._lp())
        self._cols = np.arange(N, dtype=np.int32)
        self._rows = np.arange(2 * N, dtype=np.int32)
        self._inf = highspy.kHighsInf

    def _lp(self) -> highspy.HighsLp:
        N, G = self._N, self.G
        A = np.vstack([np.hstack([G, -np.eye(N)]), np.hstack([G, np.eye(N)])])
        A[np.abs(A) < 1e-14] = 0.0
        lp = highspy.HighsLp()
        lp.num_col_ = 2 * N
        lp.num_row_ = 2 * N
        lp.col_cost_ = np.concatenate([np.zeros(N), np.full(N, self.settings.slack_weight)])
        lp.col_lower_ = np.zeros(2 * N)
        lp.col_upper_ = np.concatenate([np.ones(N), np.full(N, highspy.kHighsInf)])
        lp.row_lower_ = np.full(2 * N, -highspy.kHighsInf)
        lp.row_upper_ = np.full(2 * N, highspy.kHighsInf)
        start, index, value = [0], [], []
        for j in range(2 * N):
            nz = np.flatnonzero(A[:, j])
            index.extend(nz.tolist())
            value.extend(A[nz, j].tolist())
            start.append(len(index))
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.asarray(start, dtype=np.int32)
        lp.a_matrix_.index_ = np.asarray(index, dtype=np.int32)
        lp.a_matrix_.value_ = np.asarray(value, dtype=float)
        return lp

    def solve(
        self,
        y_hist: Any,
        u_hist: Any,
        forecast: Mapping[str, Any],
        theta: Sequence[float],
        time_s: float,
    ) -> MPCResult:
        """Solve the MPC at time ``time_s`` [s of the year].

        Parameters
        ----------
        y_hist : measured zone temperatures [degC], last entry = now; >= n entries.
        u_hist : model inputs of the past steps (m >= n-1, n_u), model units (valve [-],
            outdoor temperature [degC], GHI [W/m2]); last row = the step just finished.
        forecast : BOPTEST columns over the horizon (see :func:`forecast_arrays`).
        theta : (theta1 [EUR/kWh], theta2 [degC]) in Theta.
        time_s : current time.

        Returns
        -------
        MPCResult; on a failed solve ``success`` is False and ``u`` is NaN (the caller picks
        the fallback, see :class:`MPCController`).
        """
        t_start = time.perf_counter()
        s, N = self.settings, self._N
        theta = check_theta(theta, s.theta_bounds)
        exo, price = forecast_arrays(self.model, forecast, s)
        y_free = free_response(self.model, y_hist, u_hist, exo, s.control_input)
        lo = lower_bounds(time_s, price, theta, s)
        up = np.full(N, s.upper_c)
        h = self._h
        h.changeColsCost(N, self._cols, price[:N].astype(float))
        row_lo = np.concatenate([np.full(N, -self._inf), lo - y_free])
        row_up = np.concatenate([up - y_free, np.full(N, self._inf)])
        h.changeRowsBounds(2 * N, self._rows, row_lo, row_up)
        try:
            # HiGHS's time limit counts the object's whole run time, not one solve: move it
            # forward so that every solve gets time_limit_s of its own
            h.setOptionValue("time_limit", h.getRunTime() + float(s.time_limit_s))
            h.run()
            model_status = h.getModelStatus()
            status = h.modelStatusToString(model_status).lower()
            ok = model_status == highspy.HighsModelStatus.kOptimal
        except Exception as exc:  # noqa: BLE001 - a solver crash is a failed solve
            status, ok = f"error: {exc}", False
        if ok:
            x = np.asarray(h.getSolution().col_value, float)
            u = np.clip(x[:N], 0.0, 1.0)
            eps = np.maximum(x[N:], 0.0)
            y = y_free + self.G @ u
            cost = float(h.getInfo().objective_function_value)
        else:
            # start the next solve from scratch rather than from a broken basis
            h.clearSolver()
            u = np.full(N, np.nan)
            eps = np.full(N, np.nan)
            y = np.full(N, np.nan)
            cost = math.nan
        return MPCResult(
            u=u,
            u0=float(u[0]),
            y=y,
            slack=eps,
            lower=lo,
            upper=up,
            cost=cost,
            status=status,
            success=ok,
            solve_time_s=time.perf_counter() - t_start,
        )


@dataclass
class StepRecord:
    """What :class:`MPCController` logs per step."""

    time_s: float
    y_c: float
    u: float
    status: str
    success: bool
    fallback: str
    solve_time_s: float
    cost: float
    max_slack: float
    lower_c: float


@dataclass
class MPCController:
    """Receding-horizon controller: keeps the ARX history, solves, applies the first move.

    Fallback on a failed solve (counted in ``fallbacks``, logged per step): the last successful
    plan shifted by the steps since it was computed, while it lasts; otherwise the valve fully
    open (1) when the measured temperature is below the current lower bound, closed (0) when
    not.

    Parameters
    ----------
    model : ARX model.
    theta : (theta1 [EUR/kWh], theta2 [degC]); may be changed between steps (``set_theta``).
    settings : MPC settings.
    """

    model: ARXModel
    theta: tuple[float, float]
    settings: MPCSettings = field(default_factory=MPCSettings)
    mpc: EconomicMPC = field(init=False)
    records: list[StepRecord] = field(init=False, default_factory=list)
    fallbacks: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.theta = check_theta(self.theta, self.settings.theta_bounds)
        self.mpc = EconomicMPC(self.model, self.settings)
        self._y: list[float] = []
        self._u: list[np.ndarray] = []
        self._plan: np.ndarray | None = None
        self._plan_age = 0

    def set_theta(self, theta: Sequence[float]) -> None:
        """Change theta (checked against ``settings.theta_bounds``)."""
        self.theta = check_theta(theta, self.settings.theta_bounds)

    def initialise(self, y_hist: Any, u_hist: Any) -> None:
        """Seed the history with measured data (e.g. the end of a warm-up).

        Parameters
        ----------
        y_hist : zone temperatures [degC], last = now, >= n entries.
        u_hist : inputs of the past steps (len(y_hist) - 1 rows or more, n_u), model units.
        """
        y = np.asarray(y_hist, float).ravel()
        u = np.asarray(u_hist, float)
        n = self.model.n
        if y.shape[0] < n or u.ndim != 2 or u.shape[0] < n - 1:
            raise ValueError(
                f"need >= {n} outputs and >= {n - 1} input rows, got {y.shape} and {u.shape}"
            )
        self._y = list(y[-n:])
        self._u = [row.copy() for row in u[u.shape[0] - (n - 1) :]] if n > 1 else []
        self._plan = None

    def observe(self, y_c: float, inputs_prev: Any) -> None:
        """Append the step just finished: its inputs (model units) and the new measurement."""
        row = np.asarray(inputs_prev, float).ravel()
        if row.shape != (self.model.n_inputs,):
            raise ValueError(
                f"inputs_prev must have {self.model.n_inputs} entries {self.model.input_names}, "
                f"got {row.shape}"
            )
        n = self.model.n
        self._u.append(row)
        self._y.append(float(y_c))
        self._u = self._u[-(n - 1) :] if n > 1 else []
        self._y = self._y[-n:]

    def act(self, forecast: Mapping[str, Any], time_s: float) -> float:
        """Solve at ``time_s`` and return the valve position to apply over the next step."""
        if len(self._y) < self.model.n:
            raise RuntimeError("MPCController: call initialise() with measured history first")
        y_hist = np.asarray(self._y)
        u_hist = np.asarray(self._u).reshape(-1, self.model.n_inputs)
        res = self.mpc.solve(y_hist, u_hist, forecast, self.theta, time_s)
        fallback = ""
        if res.success:
            u0 = res.u0
            self._plan, self._plan_age = res.u.copy(), 0
        else:
            self.fallbacks += 1
            if self._plan is not None and self._plan_age + 1 < self._plan.shape[0]:
                self._plan_age += 1
                u0 = float(self._plan[self._plan_age])
                fallback = "shifted_plan"
            else:
                u0 = 1.0 if y_hist[-1] < res.lower[0] else 0.0
                fallback = "bang_bang"
        self.records.append(
            StepRecord(
                time_s=float(time_s),
                y_c=float(y_hist[-1]),
                u=u0,
                status=res.status,
                success=res.success,
                fallback=fallback,
                solve_time_s=res.solve_time_s,
                cost=res.cost,
                max_slack=float(np.max(res.slack)) if res.success else math.nan,
                lower_c=float(res.lower[0]),
            )
        )
        return u0

    def solve_times_s(self) -> np.ndarray:
        """Wall time of every solve so far [s]."""
        return np.array([r.solve_time_s for r in self.records])


def cheapest_daytime_price(settings: MPCSettings | None = None) -> float:
    """The lowest price p_{k+1} [EUR/kWh] that decides a daytime bound L_k in a day.

    Below it θ1 never admits θ2: every daytime bound is the high-price 20 °C, so θ2 has no
    effect on the controller. Uses the project's daily price profile
    (:func:`cpbo_lite.inputs.heating_price`) at the sample times t_{k+1} in daytime.
    """
    s = settings or MPCSettings()
    t = np.arange(0.0, DAY_S, s.step_s)
    return float(heating_price(t)[daytime_mask(t, s.day_start_h, s.day_end_h)].min())
