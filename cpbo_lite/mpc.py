"""The paper's economic MPC (Sec. 4.1.2) on the ARX model, built once and re-solved each step.

Problem, for the N = 64 steps of 900 s ahead of the current time t_0::

    min   sum_k  p_k u_k + 1000 eps_k                      k = 0 .. N-1
    s.t.  y(k+1) = ARX(y(k..k-n+1), u(k..k-n+1))           (10-step history)
          y(k+1) <= 26 + eps_k
          y(k+1) >= L_k - eps_k
          0 <= u_k <= 1,  eps_k >= 0

with the lower bound ``L_k`` at time ``t_{k+1} = t_0 + (k+1) 900 s`` given by the schedule's
rule with the next-step price ``p_{k+1}`` (:mod:`cpbo_lite.schedule`: theta2 or 20 C in the
occupied hours of the MPC's protocol, 15 C at other times). The MPC is given its protocol
and Theta (the theta it accepts) by its caller: a tuning run hands it its own.
``p_k`` is the heating price [EUR/kWh] over step k and the cost uses ``p_k u_k`` as the paper
writes it (valve position times price, not energy).

Condensed form: the ARX is linear, so ``y(1..N) = y_free + G u`` with ``G`` the constant
lower-triangular valve-response matrix (:func:`cpbo_lite.arx.valve_response_matrix`) and the
free response ``y_free`` one matrix product of the measured history and the forecast
(:class:`cpbo_lite.arx.FreeResponseMap`, built once). Both temperature bounds of a step then
share one ranged row: with eps_k = e+_k + e-_k (e+, e- >= 0, each weighted 1000),

    L_k - y_free_k  <=  (G u)_k + e+_k - e-_k  <=  26 - y_free_k,

an LP equivalent to the paper's (at an optimum at most one of e+_k, e-_k is positive and their
sum is the violation max(0, L_k - y_k, y_k - 26)) with half its rows and nonzeros. Its
constraint matrix ``[G, I, -I]`` is *constant*; each step only the row bounds and the costs
(``p``) change. The HiGHS model is passed once and re-solved from the previous optimal basis
(dual simplex warm start); this was the fastest robust option we measured
(``benchmarks/bench_mpc.py``: the ranged rows take a quarter off each solve against one row per
bound).

Forecast units: ``TDryBul`` in kelvin (BOPTEST's), converted to degC for the ARX; ``HGloHor``
in W/m2; ``PriceDistrictHeatingPower`` in EUR/kWh. Zone temperatures are in degC.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import highspy
import numpy as np

from .arx import ARXModel, free_response_map, valve_response_matrix
from .config import (
    DEFAULT_PROTOCOL,
    HIGH_PRICE_LOWER_BOUND_C,
    MPC_HORIZON,
    NIGHT_LOWER_BOUND_C,
    SLACK_WEIGHT,
    STEP_S,
    T0_K,
    THETA_BOUNDS,
    UPPER_BOUND_C,
    WEEK_S,
    ThetaBounds,
    check_protocol,
    check_theta,
    check_theta_bounds,
)
from .schedule import bounds_ahead, occupied_mask

PRICE_COLUMN: str = "PriceDistrictHeatingPower"
#: The model input the MPC manipulates: the radiator valve.
CONTROL_INPUT: str = "oveValRad_u"
#: Forecast columns given in kelvin, converted to degC for the model.
KELVIN_COLUMNS: tuple[str, ...] = ("TDryBul",)
#: The lowest value [K] a kelvin column may hold: below it the values look like degC.
KELVIN_MIN: float = 150.0


def _quiet_highs() -> highspy.Highs:
    """A HiGHS instance that prints nothing.

    HiGHS prints its banner on stdout when the first instance of a process is made, before
    any option can turn output off, and from C, so below Python's ``sys.stdout``: the
    banner is sent to ``os.devnull`` at the file-descriptor level.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
    return h


@dataclass(frozen=True, kw_only=True)
class MPCSettings:
    """Settings of the economic MPC (defaults: the paper, via ``config``).

    Attributes
    ----------
    horizon : N, steps of ``config.STEP_S`` = 900 s (paper: 64, i.e. 16 h).
    slack_weight : weight of the slack eps_k in the cost (paper: 1000).
    upper_c : upper temperature bound [degC] (paper: 26, always).
    night_lower_c : lower bound outside the occupied hours [degC] (paper: 15 at night;
        BOPTEST's unoccupied bound).
    high_price_lower_c : daytime lower bound when the price exceeds theta1 [degC] (paper: 20).
    iteration_limit : simplex iterations HiGHS may take per solve. A solve that reaches it
        stops short and counts as a failed solve (``MPCResult.stopped_by == "iterations"``).
        The limit is deterministic, so a run stays a pure function of its configuration,
        and it is the guard against a solver that does not finish: the default is far above
        what a solve needs (30 iterations on average and at most 85 over 300 random problems
        of the tests, at most 79 in the quick pipeline's runs; 2-6 from the previous basis).
    time_limit_s : wall-clock limit per solve [s] (``math.inf``: none), a last guard against
        a hung solver only, far above any solve (a solve takes about 1 ms; one took 1.45 s on
        this 2-core machine shared by several jobs, which a 1 s limit turned into a failed
        solve and a different run). A solve it stops depends on the machine's load, not on
        the configuration (``MPCResult.stopped_by == "time"``), so a tuning run with such a
        solve is returned with a warning and never cached.
    """

    horizon: int = MPC_HORIZON
    slack_weight: float = SLACK_WEIGHT
    upper_c: float = UPPER_BOUND_C
    night_lower_c: float = NIGHT_LOWER_BOUND_C
    high_price_lower_c: float = HIGH_PRICE_LOWER_BOUND_C
    iteration_limit: int = 10_000
    time_limit_s: float = 60.0

    def __post_init__(self) -> None:
        for name in ("horizon", "iteration_limit"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        _check_number("slack_weight", self.slack_weight, 0.0, math.inf, "", open_lo=True)
        lo_c, hi_c = BOUND_RANGE_C
        for name in ("upper_c", "night_lower_c", "high_price_lower_c"):
            _check_number(name, getattr(self, name), lo_c, hi_c, "degC")
        for name in ("night_lower_c", "high_price_lower_c"):
            if getattr(self, name) > self.upper_c:
                raise ValueError(f"{name} = {getattr(self, name)} degC must not exceed upper_c "
                                 f"= {self.upper_c} degC")  # fmt: skip
        if not (isinstance(self.time_limit_s, int | float) and self.time_limit_s > 0):
            raise ValueError(f"time_limit_s must be > 0 s (inf: no limit), got "
                             f"{self.time_limit_s!r}")  # fmt: skip


def mpc_theta_bounds(bounds: Any, settings: MPCSettings | None = None) -> ThetaBounds:
    """Theta as the MPC accepts it (:func:`cpbo_lite.config.check_theta_bounds`), else a
    ValueError naming ``theta_bounds``; refused too when theta2 may rise above the upper
    bound ``settings.upper_c`` (a lower bound above the upper bound cannot be met)."""
    s = settings or MPCSettings()
    b = check_theta_bounds(bounds)
    if b[1][1] > s.upper_c:
        raise ValueError(f"theta_bounds: theta2 (daytime lower bound) may reach {b[1][1]} degC, "
                         f"above upper_c = {s.upper_c} degC: a lower bound above the upper "
                         "bound cannot be met")  # fmt: skip
    return b


#: The range [degC] an MPC temperature bound must lie in (a zone's bounds, not a typo: NaN,
#: inf or a value in kelvin would silently drop or distort a constraint).
BOUND_RANGE_C: tuple[float, float] = (0.0, 40.0)


def _check_number(
    name: str, value: Any, lo: float, hi: float, unit: str, *, open_lo: bool = False
) -> None:
    """Raise a ValueError naming ``name`` unless ``value`` is a finite number in [lo, hi]
    ((lo, hi] with ``open_lo``)."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not (math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi):
        rng = f"{'(' if open_lo else '['}{lo}, {hi}]" if math.isfinite(hi) else (
            f"> {lo}" if open_lo else f">= {lo}")  # fmt: skip
        raise ValueError(f"{name} must be a finite number {rng}{' ' + unit if unit else ''}, "
                         f"got {value!r}")  # fmt: skip


@dataclass(eq=False, slots=True)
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
    stopped_by : "" when the solver ran to its end, "iterations" or "time" when that limit
        stopped it short (``MPCSettings.iteration_limit``, ``MPCSettings.time_limit_s``).
    iterations : simplex iterations of the solve (-1 when unknown).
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
    stopped_by: str = ""
    iterations: int = -1


def lower_bounds(
    times_s: Any,
    price: Any,
    theta: Sequence[float],
    settings: MPCSettings | None = None,
    protocol: str = DEFAULT_PROTOCOL,
) -> np.ndarray:
    """The paper's lower bounds [degC] on the zone temperatures at the sample times
    ``times_s`` = t_{k+1}, k = 0..n-1 [s of the year]: :func:`cpbo_lite.schedule.bounds_ahead`
    with the settings' bounds and the occupied hours of ``protocol``, as
    :meth:`EconomicMPC.solve` sets them on y(1..N) (at t_0 + (k+1) 900 s) and as a step table's
    outcomes get them (:func:`cpbo_lite.engine.sample_bounds`).

    Parameters
    ----------
    times_s : the sample times t_1..t_n [s of the year].
    price : prices p_0..p_n or p_0..p_{n-1} [EUR/kWh], ``p_{k+1}`` deciding the bound at
        t_{k+1} (:func:`cpbo_lite.schedule.bounds_ahead`).
    theta : (theta1 [EUR/kWh], theta2 [degC]).
    settings : the bounds (default: the paper's).
    protocol : the days with occupied hours (default: weekdays).
    """
    s = settings or MPCSettings()
    t = np.asarray(times_s, float)
    if t.ndim != 1:
        raise ValueError(f"times_s must be the 1-D sample times t_1..t_n, got shape {t.shape}")
    p = np.asarray(price, float)
    if p.ndim != 1 or p.shape[0] < t.shape[0]:
        raise ValueError(f"price must have at least as many entries as times_s ({t.shape[0]}), "
                         f"got shape {p.shape}")  # fmt: skip
    t1, t2 = check_theta(theta, None)
    return bounds_ahead(occupied_mask(t, protocol), p, t1, t2, s.high_price_lower_c,
                        s.night_lower_c)  # fmt: skip


def horizon_inputs(
    model: ARXModel, forecast: Mapping[str, Any], settings: MPCSettings
) -> tuple[list[tuple[str, np.ndarray]], np.ndarray]:
    """Each exogenous model input over steps 0..N-1 in model units (in model input order) and
    the prices p_0..p_N [EUR/kWh], from a forecast.

    ``forecast`` maps BOPTEST column names to arrays (a DataFrame works): every model input
    other than the control, with ``TDryBul`` in kelvin, and ``PriceDistrictHeatingPower``;
    a ValueError names a column that is missing, too short, not finite or not in kelvin.
    """
    N = settings.horizon
    cols = []
    for name in model.input_names:
        if name == CONTROL_INPUT:
            continue
        if name not in forecast:
            raise ValueError(f"forecast lacks column {name!r}; it has {list(forecast.keys())}")
        v = np.asarray(forecast[name], float)
        if v.ndim != 1 or v.shape[0] < N:
            raise ValueError(
                f"forecast[{name!r}] must have at least horizon={N} entries, got {v.shape}"
            )
        v = v[:N]
        if not np.isfinite(v).all():
            raise ValueError(f"forecast contains NaN/inf (in {name!r})")
        if name in KELVIN_COLUMNS:
            if v.min() < KELVIN_MIN:
                raise ValueError(
                    f"forecast[{name!r}] must be in kelvin (BOPTEST units); got values down to "
                    f"{v.min():.2f}, which look like degC"
                )
            v = v - T0_K
        cols.append((name, v))
    if PRICE_COLUMN not in forecast:
        raise ValueError(f"forecast lacks column {PRICE_COLUMN!r}")
    price = np.asarray(forecast[PRICE_COLUMN], float)
    if price.ndim != 1 or price.shape[0] < N:
        raise ValueError(f"forecast[{PRICE_COLUMN!r}] must have at least {N} entries")
    price = price[: N + 1]
    if not np.isfinite(price).all():
        raise ValueError(f"forecast contains NaN/inf (in {PRICE_COLUMN!r})")
    return cols, price


def arx_window(model: ARXModel, y_hist: Any, u_hist: Any) -> tuple[np.ndarray, np.ndarray]:
    """The part of a measured history the ARX reads: the last ``n`` zone temperatures [degC]
    of ``y_hist`` (last = now) and the last ``n - 1`` rows of ``u_hist`` (the inputs of the
    steps before now, model units), or a ValueError."""
    n = model.n
    yh = np.asarray(y_hist, float).ravel()
    uh = np.asarray(u_hist, float)
    if yh.shape[0] < n:
        raise ValueError(f"y_hist needs at least n={n} past outputs, got {yh.shape[0]}")
    if uh.ndim != 2 or uh.shape[1] != model.n_inputs or uh.shape[0] < n - 1:
        raise ValueError(f"u_hist must have shape (m >= {n - 1}, {model.n_inputs}) (past "
                         f"inputs {model.input_names}), got {uh.shape}")  # fmt: skip
    return yh[-n:], uh[uh.shape[0] - (n - 1) :]


def set_matrix(lp: highspy.HighsLp, A: np.ndarray) -> None:
    """Give ``lp`` the dense constraint matrix ``A`` column-wise, entries below 1e-14 in
    magnitude dropped (the round-off of the valve response, not coefficients)."""
    A = np.where(np.abs(A) < 1e-14, 0.0, A)
    start, index, value = [0], [], []
    for j in range(A.shape[1]):
        nz = np.flatnonzero(A[:, j])
        index.extend(nz.tolist())
        value.extend(A[nz, j].tolist())
        start.append(len(index))
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.asarray(start, dtype=np.int32)
    lp.a_matrix_.index_ = np.asarray(index, dtype=np.int32)
    lp.a_matrix_.value_ = np.asarray(value, dtype=float)


class EconomicMPC:
    """The paper's economic MPC as a persistent HiGHS LP.

    Parameters
    ----------
    model : the identified ARX model (degC, valve, degC, W/m2).
    settings : horizon, bounds, weights; defaults to the paper's.
    protocol : the days with occupied hours, where theta's bounds apply
        (:data:`cpbo_lite.config.PROTOCOLS`; default: weekdays).
    theta_bounds : Theta, the theta the MPC accepts (default: the paper's;
        :func:`mpc_theta_bounds`).
    """

    def __init__(
        self,
        model: ARXModel,
        settings: MPCSettings | None = None,
        *,
        protocol: str = DEFAULT_PROTOCOL,
        theta_bounds: ThetaBounds = THETA_BOUNDS,
    ):
        self.model = model
        self.settings = settings or MPCSettings()
        s = self.settings
        self.protocol = check_protocol(protocol)
        self.theta_bounds = mpc_theta_bounds(theta_bounds, s)
        model.input_index(CONTROL_INPUT)  # raises when the model has no such input
        N = s.horizon
        self.G = valve_response_matrix(model, N, CONTROL_INPUT)
        self._N = N
        self._h = _quiet_highs()
        self._h.setOptionValue("simplex_iteration_limit", int(s.iteration_limit))  # per solve
        if not math.isfinite(s.time_limit_s):
            self._h.setOptionValue("time_limit", highspy.kHighsInf)
        self._h.setOptionValue("presolve", "off")  # tiny dense LP: presolve only costs time
        # one thread: the dual simplex of an LP is serial either way, and with HiGHS's default
        # thread count every run() asks the system about its cores again (about a tenth of a
        # solve, measured in paired processes on the LPs of benchmarks/bench_mpc.py; see _run)
        self._one_thread = True
        self._h.setOptionValue("threads", 1)
        self._h.passModel(self._lp())
        self._cols = np.arange(N, dtype=np.int32)
        self._rows = np.arange(N, dtype=np.int32)
        # the free response as one product M @ z, z laid out in a buffer reused every solve
        self._free = free_response_map(model, N, CONTROL_INPUT)
        parts = self._free.slices()
        self._z = np.zeros(self._free.size)
        self._z[parts["one"]] = 1.0
        self._z_y, self._z_u = parts["y"], parts["u"]
        self._z_in = {name: parts[name] for name in self._free.exo_names}
        #: (column, its part of z, whether it is in kelvin) of each exogenous input
        self._exo = tuple((name, parts[name], name in KELVIN_COLUMNS)
                          for name in self._free.exo_names)  # fmt: skip
        # the ranged rows' bounds: lower - y_free <= G u + e+ - e- <= upper - y_free
        self._row_lo = np.empty(N)
        self._row_up = np.empty(N)
        self._upper = np.full(N, s.upper_c)
        self._upper.setflags(write=False)
        self._t_ahead = STEP_S * np.arange(1, N + 1, dtype=float)  # t_{k+1} - t_0 [s]
        self._day_masks: dict[float, np.ndarray] = {}
        self._theta: tuple[float, float] | None = None

    def _occupied_ahead(self, time_s: float) -> np.ndarray:
        """:func:`cpbo_lite.schedule.occupied_mask` (the MPC's protocol) at
        t_{k+1} = ``time_s`` + (k+1) step, k = 0..N-1. At whole seconds the mask depends on
        the time of the week only (the arithmetic is exact; day 0 is a Monday), so it is
        kept per time of the week; other times compute it afresh."""
        if time_s != int(time_s):
            return occupied_mask(time_s + self._t_ahead, self.protocol)
        phase = time_s % WEEK_S
        mask = self._day_masks.get(phase)
        if mask is None:
            mask = occupied_mask(phase + self._t_ahead, self.protocol)
            mask.setflags(write=False)
            self._day_masks[phase] = mask
        return mask

    def check_theta(self, theta: Sequence[float]) -> tuple[float, float]:
        """theta as checked against the MPC's Theta (:func:`cpbo_lite.config.check_theta`);
        :meth:`solve` trusts the very tuple returned by the last call without a new check."""
        self._theta = check_theta(theta, self.theta_bounds)
        return self._theta

    def _lp(self) -> highspy.HighsLp:
        """The LP in (u, e+, e-): costs (p, 1000, 1000), 0 <= u <= 1, e+, e- >= 0, and the
        constant matrix [G, I, -I] (the module's docstring); row bounds are set per solve."""
        N, G = self._N, self.G
        inf = highspy.kHighsInf
        lp = highspy.HighsLp()
        lp.num_col_ = 3 * N
        lp.num_row_ = N
        lp.col_cost_ = np.concatenate([np.zeros(N), np.full(2 * N, self.settings.slack_weight)])
        lp.col_lower_ = np.zeros(3 * N)
        lp.col_upper_ = np.concatenate([np.ones(N), np.full(2 * N, inf)])
        lp.row_lower_ = np.full(N, -inf)
        lp.row_upper_ = np.full(N, inf)
        set_matrix(lp, np.hstack([G, np.eye(N), -np.eye(N)]))
        return lp

    def _run(self) -> Any:
        """HiGHS's ``run()`` on one thread, else on the threads HiGHS already runs with;
        returns the status of the run that was made.

        HiGHS keeps one pool of threads per process, started by the first solve of any of its
        models. When another model of this process started it with more threads, HiGHS
        refuses a one-thread solve, and the solve (the same, the dual simplex being serial)
        is made with the pool's threads, from then on. The other way round, when this MPC
        solves first, the process's pool has one thread: a later model of the process that
        asks HiGHS for more threads explicitly is refused by HiGHS (models with HiGHS's
        default thread count run, serially).

        A refused run leaves the model status unchanged, so it is told by ``kNotset``, which
        the cost and bound changes of :meth:`solve` set before every run.
        """
        h = self._h
        status = h.run()
        if (status == highspy.HighsStatus.kError and self._one_thread
                and h.getModelStatus() == highspy.HighsModelStatus.kNotset):  # fmt: skip
            self._one_thread = False
            h.setOptionValue("threads", 0)
            status = h.run()
        return status

    def _fill_z(self, y_hist: Any, u_hist: Any, forecast: Mapping[str, Any]) -> np.ndarray:
        """Lay the measured history and the forecast out in the free response's input ``z``
        (model units) and return the prices p_0..p_N [EUR/kWh].

        The checks are those of :func:`horizon_inputs` and :func:`arx_window`, made here in
        one pass over the buffer for a forecast of float arrays (the closed loop's
        :class:`cpbo_lite.inputs.Forecast`): the values are finite when the sums of ``z``
        and of the prices are. When any check fails (or a sum overflows), those functions
        lay the inputs out again and raise their own errors (or find none).
        """
        N, z = self._N, self._z
        price = _float_column(forecast.get(PRICE_COLUMN), N)
        ok = price is not None
        for name, part, kelvin in self._exo if ok else ():
            v = _float_column(forecast.get(name), N)
            if v is None:
                ok = False
                break
            v = v[:N]
            if kelvin:
                if not v.min() >= KELVIN_MIN:  # (NaN too)
                    ok = False
                    break
                np.subtract(v, T0_K, out=z[part])
            else:
                z[part] = v
        if ok:
            yh, uh = arx_window(self.model, y_hist, u_hist)
            z[self._z_y] = yh
            z[self._z_u] = uh.ravel()
            price = price[: N + 1]
            if math.isfinite(np.add.reduce(z)) and math.isfinite(np.add.reduce(price)):
                return price
        cols, price = horizon_inputs(self.model, forecast, self.settings)
        yh, uh = arx_window(self.model, y_hist, u_hist)
        z[self._z_y] = yh
        z[self._z_u] = uh.ravel()
        if not np.isfinite(z[: self._z_u.stop]).all():
            raise ValueError("y_hist or u_hist contains NaN/inf")
        for name, v in cols:
            z[self._z_in[name]] = v
        return price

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
        forecast : BOPTEST columns over the horizon (see :func:`horizon_inputs`).
        theta : (theta1 [EUR/kWh], theta2 [degC]) in Theta.
        time_s : current time.

        Returns
        -------
        MPCResult; on a failed solve ``success`` is False and ``u`` is NaN (the caller picks
        the fallback, see :class:`MPCController`).
        """
        t_start = time.perf_counter()
        s, N = self.settings, self._N
        if theta is not self._theta:  # (the controller's theta is checked once, when set)
            theta = self.check_theta(theta)
        t1, t2 = theta
        price = self._fill_z(y_hist, u_hist, forecast)
        y_free = self._free.matrix @ self._z
        lo = bounds_ahead(self._occupied_ahead(time_s), price, t1, t2, s.high_price_lower_c,
                          s.night_lower_c)  # fmt: skip
        h = self._h
        h.changeColsCost(N, self._cols, price[:N])
        np.subtract(lo, y_free, out=self._row_lo)
        np.subtract(s.upper_c, y_free, out=self._row_up)
        h.changeRowsBounds(N, self._rows, self._row_lo, self._row_up)
        stopped_by, iterations = "", -1
        try:
            if math.isfinite(s.time_limit_s):
                # HiGHS's time limit counts the object's whole run time, not one solve: move
                # it forward so that every solve gets time_limit_s of its own
                h.setOptionValue("time_limit", h.getRunTime() + float(s.time_limit_s))
            run_status = self._run()
            model_status = h.getModelStatus()
            ok = (model_status == highspy.HighsModelStatus.kOptimal
                  and run_status != highspy.HighsStatus.kError)  # fmt: skip
            status = "optimal" if ok else h.modelStatusToString(model_status).lower()
            stopped_by = _STOPPED_BY.get(model_status, "")
            info_status, count = h.getInfoValue("simplex_iteration_count")
            iterations = int(count) if info_status == highspy.HighsStatus.kOk else -1
        except Exception as exc:  # noqa: BLE001 - a solver crash is a failed solve
            status, ok = f"error: {exc}", False
        if ok:
            x = np.fromiter(h.getSolution().col_value, float, 3 * N)
            u = np.clip(x[:N], 0.0, 1.0)
            # the violation: at most one of e+, e- is > 0
            eps = np.maximum(x[N : 2 * N], 0.0) + np.maximum(x[2 * N :], 0.0)
            y = y_free + self.G @ u
            cost = float(h.getObjectiveValue())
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
            upper=self._upper,
            cost=cost,
            status=status,
            success=ok,
            solve_time_s=time.perf_counter() - t_start,
            stopped_by=stopped_by,
            iterations=iterations,
        )


def _float_column(v: Any, n: int) -> np.ndarray | None:
    """``v`` when it is a 1-D float64 array of at least ``n`` entries, else None."""
    if isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim == 1 and v.shape[0] >= n:
        return v
    return None


#: HiGHS's statuses of a solve stopped short by a limit.
_STOPPED_BY: dict[Any, str] = {
    highspy.HighsModelStatus.kIterationLimit: "iterations",
    highspy.HighsModelStatus.kTimeLimit: "time",
}


@dataclass(slots=True)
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
    stopped_by: str = ""
    iterations: int = -1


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
    protocol, theta_bounds : the MPC's protocol and Theta (:class:`EconomicMPC`).
    """

    model: ARXModel
    theta: tuple[float, float]
    settings: MPCSettings = field(default_factory=MPCSettings)
    protocol: str = DEFAULT_PROTOCOL
    theta_bounds: ThetaBounds = THETA_BOUNDS
    mpc: EconomicMPC = field(init=False)
    records: list[StepRecord] = field(init=False, default_factory=list)
    fallbacks: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.mpc = EconomicMPC(self.model, self.settings, protocol=self.protocol,
                               theta_bounds=self.theta_bounds)  # fmt: skip
        self.theta_bounds = self.mpc.theta_bounds
        self.theta = self.mpc.check_theta(self.theta)
        n, nu = self.model.n, self.model.n_inputs
        # the ARX history as fixed-size arrays, oldest first: n outputs (last = now) and the
        # inputs of the n - 1 steps before now; None until initialise()
        self._y: np.ndarray | None = None
        self._u = np.zeros((n - 1, nu))
        self._plan: np.ndarray | None = None
        self._plan_age = 0

    def set_theta(self, theta: Sequence[float]) -> None:
        """Change theta (checked against the MPC's Theta, once)."""
        self.theta = self.mpc.check_theta(theta)

    def initialise(self, y_hist: Any, u_hist: Any) -> None:
        """Seed the history with measured data (e.g. the end of a warm-up).

        Parameters
        ----------
        y_hist : zone temperatures [degC], last = now, >= n entries.
        u_hist : inputs of the past steps (len(y_hist) - 1 rows or more, n_u), model units.
        """
        y, u = arx_window(self.model, y_hist, u_hist)
        self._y, self._u = y.copy(), u.copy()
        self._plan = None

    def observe(self, y_c: float, inputs_prev: Any) -> None:
        """Append the step just finished: its inputs (model units) and the new measurement."""
        row = np.asarray(inputs_prev, float).ravel()
        if row.shape != (self.model.n_inputs,):
            raise ValueError(
                f"inputs_prev must have {self.model.n_inputs} entries {self.model.input_names}, "
                f"got {row.shape}"
            )
        if self._y is None:
            raise RuntimeError("MPCController: call initialise() with measured history first")
        if self._u.shape[0]:
            self._u[:-1] = self._u[1:]
            self._u[-1] = row
        self._y[:-1] = self._y[1:]
        self._y[-1] = float(y_c)

    def act(self, forecast: Mapping[str, Any], time_s: float) -> float:
        """Solve at ``time_s`` and return the valve position to apply over the next step."""
        if self._y is None:
            raise RuntimeError("MPCController: call initialise() with measured history first")
        y_hist, u_hist = self._y, self._u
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
                max_slack=float(res.slack.max()) if res.success else math.nan,
                lower_c=float(res.lower[0]),
                stopped_by=res.stopped_by,
                iterations=res.iterations,
            )
        )
        return u0

    def memory(self) -> ControllerMemory:
        """What the controller's next moves depend on besides theta and the forecast: its ARX
        history and the last plan with its age (for the fallback). A copy:
        :meth:`restore` on a new controller of the same model and settings continues exactly
        as this one would (the solver's warm start aside, which changes no optimum)."""
        if self._y is None:
            raise RuntimeError("MPCController: call initialise() with measured history first")
        plan = None if self._plan is None else self._plan.copy()
        return ControllerMemory(y=self._y.copy(), u=self._u.copy(), plan=plan,
                                plan_age=self._plan_age)  # fmt: skip

    def restore(self, memory: ControllerMemory) -> None:
        """Continue from a :meth:`memory` (of a controller of the same model)."""
        self.initialise(memory.y, memory.u)
        self._plan = None if memory.plan is None else np.array(memory.plan, float)
        self._plan_age = int(memory.plan_age)


@dataclass(frozen=True, eq=False)
class ControllerMemory:
    """An :class:`MPCController`'s memory (:meth:`MPCController.memory`): the last ``n``
    zone temperatures [degC] (last = now), the inputs of the ``n - 1`` steps before now
    (model units), and the last successful plan (valve positions) with the steps since."""

    y: np.ndarray
    u: np.ndarray
    plan: np.ndarray | None
    plan_age: int
