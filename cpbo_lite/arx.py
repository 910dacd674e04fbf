"""The ARX building model of the paper (Sec. 4.1.1): fit, free-run simulation, save/load.

Model (one step is 900 s)::

    y(k+1) = sum_j a_j y(k-j) + sum_i sum_j b_ij u_i(k-j) + c,    j = 0 .. n-1

with ``n = n_ARX = 10`` lags of the zone temperature ``y`` [degC] and of each input ``u_i``
(``config.ARX_INPUTS``: radiator valve [-], outdoor dry-bulb temperature [degC], global
horizontal irradiance [W/m2]). Index ``j = 0`` is the most recent sample (the paper writes the
same vectors oldest first). Row ``k`` of the data holds ``y(k)`` measured at time ``t_k`` and the
inputs ``u(k)`` acting over the step ``[t_k, t_k + 900 s)``; the valve of row ``k`` therefore
first shows in ``y(k+1)``.

The fit is ridge least squares in normalised coordinates (every signal minus its mean over the
fit data, divided by its standard deviation), as the paper says. A constant ``c`` is fitted too
(unpenalised): in normalised coordinates a model without it would force a particular constant
in physical units, and the building has genuine constant drivers (the 10 C ground, the base
internal gains). Temperatures inside the model are in degC; convert kelvin at the boundary.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .building import record_label, same_building
from .config import ARX_INPUTS, N_ARX
from .files import atomic_write_bytes

#: Units of the model's signals (temperatures in degC inside the model).
SIGNAL_UNITS: dict[str, str] = {
    "reaTZon_y": "degC",
    "oveValRad_u": "1",
    "TDryBul": "degC",
    "HGloHor": "W/m2",
}
OUTPUT_NAME: str = "reaTZon_y"
FORMAT_NAME: str = "cpbo-lite-arx"
FORMAT_VERSION: int = 1


@dataclass(frozen=True, kw_only=True)
class ARXSettings:
    """How an ARX model is fitted.

    Attributes
    ----------
    n : model order, lags of the output and of each input (paper: n_ARX = 10).
    input_names : the exogenous inputs, in order (paper: valve, outdoor temperature, GHI).
    ridge : ridge weight lambda on the normalised coefficients, per sample: the fit minimises
        ``mean(residual**2) + lambda * ||theta||**2`` (intercept not penalised). Used as is
        when ``ridge_grid`` is None. Default 1e-4: our choice, small enough to leave a
        well-excited fit essentially unbiased, large enough to tame collinear lags.
    ridge_grid : if given, lambda is selected from these values by the rule of
        :func:`fit_arx` (lowest open-loop MAE on the chronologically last
        ``validation_fraction`` of the data, model fitted on the rest; ties go to the larger
        lambda), and the final model is refitted on all the data with that lambda.
    validation_fraction : share of the data held out for the selection (last part in time).
    """

    n: int = N_ARX
    input_names: tuple[str, ...] = ARX_INPUTS
    ridge: float = 1e-4
    ridge_grid: tuple[float, ...] | None = None
    validation_fraction: float = 0.25

    def __post_init__(self) -> None:
        if not isinstance(self.n, int | np.integer) or self.n < 1:
            raise ValueError(f"n must be an integer >= 1, got {self.n!r}")
        if len(self.input_names) < 1:
            raise ValueError("input_names must name at least one input")
        if len(set(self.input_names)) != len(self.input_names):
            raise ValueError(f"input_names must be distinct, got {self.input_names}")
        if not (math.isfinite(self.ridge) and self.ridge >= 0.0):
            raise ValueError(f"ridge must be finite and >= 0, got {self.ridge}")
        if self.ridge_grid is not None:
            if len(self.ridge_grid) == 0:
                raise ValueError("ridge_grid must be None or a non-empty tuple of lambdas >= 0")
            if any(not (math.isfinite(r) and r >= 0.0) for r in self.ridge_grid):
                raise ValueError(
                    f"ridge_grid values must be finite and >= 0, got {self.ridge_grid}"
                )
        if not 0.0 < self.validation_fraction < 1.0:
            raise ValueError(
                f"validation_fraction must be in (0, 1), got {self.validation_fraction}"
            )


@dataclass(frozen=True, eq=False)
class ARXModel:
    """A fitted ARX model (normalised coefficients plus the normalisation).

    Attributes
    ----------
    n : order.
    input_names : the inputs, in column order of ``U``.
    y_mean, y_std : normalisation of the output [degC].
    u_mean, u_std : normalisation of the inputs, shape (n_u,), in the inputs' units.
    a : normalised output coefficients, shape (n,), ``a[j]`` multiplies ``y(k-j)``.
    b : normalised input coefficients, shape (n_u, n), ``b[i, j]`` multiplies ``u_i(k-j)``.
    c : normalised constant.
    ridge : the lambda the model was fitted with.
    settings : the ARXSettings used, as a dict.
    span : the data the model was fitted on (start/end time [s of the year], samples, step).
    info : free-form metadata (selection table, metrics, ...), JSON-able.
    fitted_on : the building the data came from (:func:`cpbo_lite.building.building_record`:
        the FMU's path, sha256 and whether it is ours, or the stand-in); {} when unknown.
        :func:`load_model` refuses a model fitted on another building.
    """

    n: int
    input_names: tuple[str, ...]
    y_mean: float
    y_std: float
    u_mean: np.ndarray
    u_std: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: float
    ridge: float
    settings: dict[str, Any] = field(default_factory=dict)
    span: dict[str, Any] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)
    fitted_on: dict[str, Any] = field(default_factory=dict)

    @property
    def n_inputs(self) -> int:
        """Number of exogenous inputs n_u."""
        return len(self.input_names)

    def physical(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Coefficients in physical units: ``(a, B, c)`` with ``a`` (n,), ``B`` (n_u, n).

        ``y(k+1) = a @ [y(k), ..., y(k-n+1)] + sum_i B[i] @ [u_i(k), ..., u_i(k-n+1)] + c``.
        """
        a = np.asarray(self.a, float)
        scale = self.y_std / np.asarray(self.u_std, float)
        B = np.asarray(self.b, float) * scale[:, None]
        c = (
            self.y_mean
            + self.y_std * self.c
            - self.y_mean * a.sum()
            - float(np.sum(B.sum(axis=1) * np.asarray(self.u_mean, float)))
        )
        return a, B, float(c)

    def input_index(self, name: str) -> int:
        """Column of input ``name``; ValueError naming the inputs when it is not one."""
        if name not in self.input_names:
            raise ValueError(f"{name!r} is not an input of this model; inputs: {self.input_names}")
        return self.input_names.index(name)


# --- data checks ------------------------------------------------------------------------


def _check_data(y: Any, U: Any, n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
    """``y`` (T,) and ``U`` (T, n_inputs) as float arrays; a ValueError on a wrong shape or on
    NaN/inf."""
    y = np.asarray(y, dtype=float)
    U = np.asarray(U, dtype=float)
    if y.ndim != 1:
        raise ValueError(f"y must be 1-D (one zone temperature per step), got shape {y.shape}")
    if U.ndim != 2 or U.shape[1] != n_inputs:
        raise ValueError(
            f"U must have shape (T, {n_inputs}) (one column per input), got shape {U.shape}"
        )
    if U.shape[0] != y.shape[0]:
        raise ValueError(
            f"y and U must have the same length (rows are time steps), got len(y)={y.shape[0]} "
            f"and len(U)={U.shape[0]}"
        )
    for name, arr in (("y", y), ("U", U)):
        bad = ~np.isfinite(arr)
        if bad.any():
            first = int(np.argwhere(bad)[0][0])
            raise ValueError(
                f"{name} contains {int(bad.sum())} NaN/inf value(s), first at row {first}"
            )
    return y, U


def regressors(y: np.ndarray, U: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Regression matrix and targets of an order-``n`` ARX.

    Row ``r`` (time ``k = n-1+r``) is ``[y(k..k-n+1), u_1(k..k-n+1), ..., u_nu(k..k-n+1)]``
    and its target is ``y(k+1)``; ``T - n`` rows in all.
    """
    y = np.asarray(y, float)
    U = np.asarray(U, float)
    T = y.shape[0]
    ks = np.arange(n - 1, T - 1)
    lags = ks[:, None] - np.arange(n)[None, :]  # (rows, n), most recent first
    blocks = [y[lags]] + [U[lags, i] for i in range(U.shape[1])]
    return np.hstack(blocks), y[ks + 1]


def _solve_ridge(Phi: np.ndarray, t: np.ndarray, ridge: float) -> tuple[np.ndarray, float]:
    """Ridge least squares: min mean((Phi w + c - t)^2) + ridge ||w||^2, via augmented lstsq."""
    m, p = Phi.shape
    A = np.hstack([Phi, np.ones((m, 1))])
    rhs = t
    if ridge > 0.0:
        reg = np.zeros((p, A.shape[1]))
        reg[:, :p] = math.sqrt(ridge * m) * np.eye(p)
        A = np.vstack([A, reg])
        rhs = np.concatenate([t, np.zeros(p)])
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    return sol[:p], float(sol[p])


def _fit_fixed(y: np.ndarray, U: np.ndarray, settings: ARXSettings, ridge: float) -> ARXModel:
    n, nu = settings.n, len(settings.input_names)
    need = n * (1 + nu) + 1 + n  # the parameters (a, b, c) and the n first samples
    if y.shape[0] < need + 1:
        raise ValueError(
            f"too little data for an order-{n} ARX with {nu} input(s): "
            f"{y.shape[0]} samples, need at least {need + 1} "
            f"(n + number of parameters + 1)"
        )
    y_mean, y_std = float(y.mean()), float(y.std())
    u_mean, u_std = U.mean(axis=0), U.std(axis=0)
    if y_std == 0.0:
        raise ValueError("y is constant over the fit data; it cannot be normalised or identified")
    const = np.flatnonzero(u_std == 0.0)
    if const.size:
        names = [settings.input_names[i] for i in const]
        raise ValueError(f"input(s) {names} are constant over the fit data; cannot normalise")
    yn = (y - y_mean) / y_std
    Un = (U - u_mean) / u_std
    Phi, t = regressors(yn, Un, n)
    w, c = _solve_ridge(Phi, t, ridge)
    return ARXModel(
        n=n,
        input_names=tuple(settings.input_names),
        y_mean=y_mean,
        y_std=y_std,
        u_mean=np.asarray(u_mean, float),
        u_std=np.asarray(u_std, float),
        a=w[:n].copy(),
        b=w[n:].reshape(nu, n).copy(),
        c=c,
        ridge=float(ridge),
        settings=_settings_dict(settings),
    )


def _settings_dict(settings: ARXSettings) -> dict[str, Any]:
    d = asdict(settings)
    d["input_names"] = list(settings.input_names)
    d["ridge_grid"] = None if settings.ridge_grid is None else list(settings.ridge_grid)
    return d


def _span(time_s: Any, T: int) -> dict[str, Any]:
    if time_s is None:
        return {"n_samples": int(T)}
    t = np.asarray(time_s, float)
    if t.shape != (T,):
        raise ValueError(f"time_s must have one entry per sample ({T}), got shape {t.shape}")
    return {
        "start_s": float(t[0]),
        "end_s": float(t[-1]),
        "n_samples": int(T),
        "step_s": float(np.median(np.diff(t))),
    }


def mae(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute error between two equally long arrays (NaNs are an error)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.shape != b.shape:
        raise ValueError(f"mae: shapes differ, {a.shape} vs {b.shape}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("mae: inputs contain NaN/inf")
    return float(np.mean(np.abs(a - b)))


def _select_ridge(
    y: np.ndarray, U: np.ndarray, settings: ARXSettings, grid: tuple[float, ...]
) -> tuple[float, dict[float, float]]:
    """Pick lambda from ``grid`` by open-loop MAE on a chronological validation split of the
    fit data ``y`` [degC], ``U`` (checked by :func:`fit_arx`).

    The model is fitted on the first ``1 - validation_fraction`` of the samples and simulated
    in free run over the rest (started from that part's first ``n`` measured outputs). The
    lambda with the lowest validation MAE [degC] wins; ties (within 1e-12) go to the larger
    lambda. Unstable free runs (non-finite) count as infinite MAE.

    Returns
    -------
    (best lambda, {lambda: validation MAE [degC]})
    """
    split = int(round(y.shape[0] * (1.0 - settings.validation_fraction)))
    if y.shape[0] - split < 2 * settings.n:
        raise ValueError(
            f"validation split too short: {y.shape[0] - split} samples, need >= {2 * settings.n}"
        )
    table: dict[float, float] = {}
    for lam in grid:
        model = _fit_fixed(y[:split], U[:split], settings, float(lam))
        with np.errstate(all="ignore"):
            yv = predict_free_run(model, y[split : split + settings.n], U[split:])
        table[float(lam)] = mae(yv, y[split:]) if np.isfinite(yv).all() else math.inf
    best = min(table, key=lambda lam: (round(table[lam], 12), -lam))
    return best, table


def fit_arx(
    y: Any,
    U: Any,
    settings: ARXSettings | None = None,
    *,
    time_s: Any = None,
    info: dict[str, Any] | None = None,
    fitted_on: dict[str, Any] | None = None,
) -> ARXModel:
    """Fit the ARX model to measured data.

    Parameters
    ----------
    y : zone temperature [degC], shape (T,).
    U : inputs, shape (T, n_u), columns in ``settings.input_names`` order (valve [-],
        outdoor temperature [degC], GHI [W/m2] by default).
    settings : order, inputs, ridge weight or grid; defaults to ``ARXSettings()``.
    time_s : optional sample times [s of the year], stored as the model's data span.
    info : optional metadata to store with the model.
    fitted_on : the record of the building the data came from (see :class:`ARXModel`).

    Returns
    -------
    ARXModel fitted on all T samples (after the optional lambda selection).
    """
    settings = settings or ARXSettings()
    y, U = _check_data(y, U, len(settings.input_names))
    meta: dict[str, Any] = dict(info or {})
    if settings.ridge_grid is not None:
        lam, table = _select_ridge(y, U, settings, settings.ridge_grid)
        meta["ridge_selection"] = {
            "rule": "min open-loop MAE on the last validation_fraction of the data",
            "validation_mae_c": {repr(k): v for k, v in table.items()},
            "chosen": lam,
        }
    else:
        lam = settings.ridge
    return replace(_fit_fixed(y, U, settings, lam), span=_span(time_s, y.shape[0]), info=meta,
                   fitted_on=dict(fitted_on or {}))  # fmt: skip


# --- simulation -------------------------------------------------------------------------


def predict_free_run(model: ARXModel, y_init: Any, U: Any) -> np.ndarray:
    """Open-loop (free-run) simulation from measured inputs.

    Parameters
    ----------
    model : the ARX model.
    y_init : the first ``n`` measured outputs y(0..n-1) [degC].
    U : inputs u(0..T-1), shape (T, n_u), T >= n, model units.

    Returns
    -------
    y_hat, shape (T,): ``y_hat[:n] = y_init``, then the model's own predictions fed back,
    aligned with the rows of ``U`` (so it compares directly with the measured y).
    """
    n = model.n
    y0 = np.asarray(y_init, float).ravel()
    U = np.asarray(U, float)
    if y0.shape != (n,):
        raise ValueError(f"y_init must hold the first n={n} outputs, got shape {y0.shape}")
    if U.ndim != 2 or U.shape[1] != model.n_inputs:
        raise ValueError(f"U must have shape (T, {model.n_inputs}), got {U.shape}")
    if U.shape[0] < n:
        raise ValueError(f"U must have at least n={n} rows, got {U.shape[0]}")
    if not (np.isfinite(y0).all() and np.isfinite(U).all()):
        raise ValueError("y_init and U must be finite (no NaN/inf)")
    a, B, c = model.physical()
    T = U.shape[0]
    lags = np.arange(n - 1, T)[:, None] - np.arange(n)[None, :]  # rows k = n-1 .. T-1
    x = np.einsum("kji,ij->k", U[lags, :], B) + c  # x[k-n+1] = sum_i B_i @ u_i(k..k-n+1) + c
    y = np.empty(T)
    y[:n] = y0
    for k in range(n - 1, T - 1):
        y[k + 1] = a @ y[k - n + 1 : k + 1][::-1] + x[k - n + 1]
    return y


def predict_one_step(model: ARXModel, y: Any, U: Any) -> np.ndarray:
    """One-step-ahead predictions of y(n..T-1) from measured y and U (shape (T - n,))."""
    y, U = _check_data(y, U, model.n_inputs)
    a, B, c = model.physical()
    Phi, _ = regressors(y, U, model.n)
    return Phi @ np.concatenate([a, B.ravel()]) + c


# --- what the MPC needs -----------------------------------------------------------------


def valve_response_matrix(
    model: ARXModel, horizon: int, control: str = "oveValRad_u"
) -> np.ndarray:
    """Lower-triangular Toeplitz G with ``G[t, s] = dy(t+1)/du_control(s)``, shape (N, N).

    ``y(1..N) = y_free + G @ u_control(0..N-1)``; G depends on the model only.
    """
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    a, B, _ = model.physical()
    bv = B[model.input_index(control)]
    n = model.n
    h = np.zeros(horizon)  # h[m] = y(m+1) after a unit impulse at time 0
    for m in range(horizon):
        acc = bv[m] if m < n else 0.0
        for j in range(min(n, m)):
            acc += a[j] * h[m - 1 - j]
        h[m] = acc
    idx = np.arange(horizon)
    diff = idx[:, None] - idx[None, :]
    return np.where(diff >= 0, h[np.clip(diff, 0, None)], 0.0)


@dataclass(frozen=True, eq=False)
class FreeResponseMap:
    """The free response (the temperatures with the control held at 0 over the horizon) as one
    matrix product, for a fixed model and horizon N.

    The free response is affine in the measured history and the exogenous forecast, so
    ``y_free(1..N) = M @ z`` with ``z`` = [y(-n+1..0) (n), the past inputs u(-n+1..-1) row
    by row ((n-1) n_u), each exogenous input over steps 0..N-1 (N per input, in model input
    order without the control), 1]. :meth:`__call__` lays ``z`` out and multiplies; the MPC
    fills the :meth:`slices` of its own buffer instead. ``M`` is built once, propagating the
    ARX recursion in extended precision; the product differs from the step-by-step
    recursion of :func:`predict_free_run` only by rounding (about 1e-15 relative for the
    project's ARX(10)), at a fraction of its cost.

    Attributes
    ----------
    matrix : M, shape (N, len(z)).
    n, n_inputs, horizon : the model's order and inputs, N.
    exo_names : the exogenous inputs, in the order of their blocks of ``z``.
    """

    matrix: np.ndarray
    n: int
    n_inputs: int
    horizon: int
    exo_names: tuple[str, ...]

    @property
    def size(self) -> int:
        """len(z)."""
        return int(self.matrix.shape[1])

    def slices(self) -> dict[str, slice]:
        """Where each part of ``z`` lies: "y", "u", each exogenous input's name, "one"."""
        n, nu, N = self.n, self.n_inputs, self.horizon
        out = {"y": slice(0, n), "u": slice(n, n + (n - 1) * nu)}
        off = n + (n - 1) * nu
        for name in self.exo_names:
            out[name] = slice(off, off + N)
            off += N
        out["one"] = slice(off, off + 1)
        return out

    def __call__(self, y_hist: Any, u_hist: Any, exo_forecast: Any) -> np.ndarray:
        """y_free(1..N) [degC] with the control held at 0 over the horizon.

        Parameters
        ----------
        y_hist : measured outputs up to now, last entry is y(0); at least n entries.
        u_hist : all inputs of the past steps, shape (m >= n - 1, n_u), last row = step -1.
        exo_forecast : the other inputs over the horizon, shape (N, n_u - 1), rows are steps
            0..N-1, columns in model input order without the control.
        """
        n, N = self.n, self.horizon
        yh = np.asarray(y_hist, float).ravel()[-n:]
        uh = np.asarray(u_hist, float)
        ex = np.asarray(exo_forecast, float).reshape(N, -1)
        z = np.concatenate([yh, uh[uh.shape[0] - (n - 1) :].ravel(), ex.T.ravel(), [1.0]])
        return self.matrix @ z


def free_response_map(
    model: ARXModel, horizon: int, control: str = "oveValRad_u"
) -> FreeResponseMap:
    """The :class:`FreeResponseMap` of ``model`` over ``horizon`` steps (control held at 0)."""
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    n, nu, N = model.n, model.n_inputs, int(horizon)
    ci = model.input_index(control)
    exo = [i for i in range(nu) if i != ci]
    a, B, c = model.physical()
    ld = np.longdouble
    a, B = a.astype(ld), B.astype(ld)
    size = n + (n - 1) * nu + N * len(exo) + 1
    # coefficient rows of y(k) for k = -n+1 .. N and of u_i(k) for k = -n+1 .. N-1 over z
    Y = np.zeros((n + N, size), dtype=ld)
    Y[np.arange(n), np.arange(n)] = 1.0
    U = np.zeros((n - 1 + N, nu, size), dtype=ld)
    for k in range(n - 1):
        for i in range(nu):
            U[k, i, n + k * nu + i] = 1.0
    off = n + (n - 1) * nu
    for b, i in enumerate(exo):
        U[n - 1 + np.arange(N), i, off + b * N + np.arange(N)] = 1.0
    const = np.zeros(size, dtype=ld)
    const[-1] = ld(c)
    for k in range(N):  # y(k+1) = sum_j a_j y(k-j) + sum_ij B_ij u_i(k-j) + c
        rows = n - 1 + k - np.arange(n)  # y(k - j) and u(k - j), j = 0 .. n-1
        Y[n + k] = a @ Y[rows] + np.einsum("ij,jis->s", B, U[rows]) + const
    return FreeResponseMap(
        matrix=np.ascontiguousarray(Y[n:].astype(float)),
        n=n,
        n_inputs=nu,
        horizon=N,
        exo_names=tuple(model.input_names[i] for i in exo),
    )


# --- save / load ------------------------------------------------------------------------


#: The key of a model file that holds the sha256 of the rest of its content
#: (:func:`content_sha256`), so that a model edited by hand is refused.
CONTENT_KEY: str = "content_sha256"
#: How a model file is regenerated, for messages.
REGENERATE: str = ("rerun notebooks/01_system_identification (python -m cpbo_lite.pipeline "
                   "--only 01, with --quick for the quick model) to regenerate it")  # fmt: skip


def content_sha256(d: dict[str, Any]) -> str:
    """sha256 of a model file's content without :data:`CONTENT_KEY`: its canonical JSON
    (sorted keys, no spaces, after a JSON round trip), so that neither the layout of the
    file nor the order of its keys matters, and any changed value does."""
    body = json.loads(json.dumps({k: v for k, v in d.items() if k != CONTENT_KEY}))
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode()).hexdigest()


def save_model(model: ARXModel, path: str | Path) -> Path:
    """Write the model as JSON, floats kept exactly, with the sha256 of its content
    (:data:`CONTENT_KEY`), atomically (:func:`cpbo_lite.files.atomic_write_bytes`; the folder
    is created); returns the path."""
    d = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "n": int(model.n),
        "output": OUTPUT_NAME,
        "input_names": list(model.input_names),
        "units": {k: SIGNAL_UNITS.get(k, "?") for k in (OUTPUT_NAME, *model.input_names)},
        "lag_order": "index 0 is the most recent sample (k), index n-1 is k-n+1",
        "normalisation": {
            "y_mean": float(model.y_mean),
            "y_std": float(model.y_std),
            "u_mean": [float(v) for v in model.u_mean],
            "u_std": [float(v) for v in model.u_std],
        },
        "coefficients_normalised": {
            "a": [float(v) for v in model.a],
            "b": [[float(v) for v in row] for row in model.b],
            "c": float(model.c),
        },
        "ridge": float(model.ridge),
        "settings": model.settings,
        "span": model.span,
        "info": model.info,
        "fitted_on": model.fitted_on,
    }
    d[CONTENT_KEY] = content_sha256(d)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(p, (json.dumps(d, indent=2) + "\n").encode())


def _model_from_dict(d: dict[str, Any]) -> ARXModel:
    """The model of a dict written by :func:`save_model`."""
    if d.get("format") != FORMAT_NAME:
        raise ValueError(f"not a {FORMAT_NAME} model file (format={d.get('format')!r})")
    if d.get("version") != FORMAT_VERSION:
        raise ValueError(f"unsupported model version {d.get('version')!r}, need {FORMAT_VERSION}")
    norm, coef = d["normalisation"], d["coefficients_normalised"]
    n, names = int(d["n"]), tuple(d["input_names"])
    b = np.asarray(coef["b"], float).reshape(len(names), n)
    return ARXModel(
        n=n,
        input_names=names,
        y_mean=float(norm["y_mean"]),
        y_std=float(norm["y_std"]),
        u_mean=np.asarray(norm["u_mean"], float),
        u_std=np.asarray(norm["u_std"], float),
        a=np.asarray(coef["a"], float),
        b=b,
        c=float(coef["c"]),
        ridge=float(d["ridge"]),
        settings=dict(d.get("settings", {})),
        span=dict(d.get("span", {})),
        info=dict(d.get("info", {})),
        fitted_on=dict(d.get("fitted_on") or {}),
    )


def load_model(path: str | Path, *, fitted_on: dict[str, Any] | None = None) -> ARXModel:
    """Read a model written by :func:`save_model`, verified: a file whose content does not
    match the sha256 it records (edited by hand, or damaged), or that records none, is refused
    with a ValueError naming it and how to regenerate it.

    With ``fitted_on`` (the record of the building a run uses,
    :func:`cpbo_lite.building.building_record`), a model fitted on another building (another
    FMU's content, or unrecorded) is refused with a ValueError naming both and the remedy.
    """
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(f"ARX model path {p} is a folder, not a model file")
    if not p.is_file():
        raise FileNotFoundError(
            f"no ARX model at {p}; run notebooks/01_system_identification first"
        )
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"ARX model file {p} is not valid JSON ({e}); rerun "
                         "notebooks/01_system_identification to rewrite it") from None  # fmt: skip
    try:
        model = _model_from_dict(data)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as e:
        raise ValueError(f"ARX model file {p} is not a model written by save_model "
                         f"({type(e).__name__}: {e})") from e  # fmt: skip
    if CONTENT_KEY not in data:
        raise ValueError(f"ARX model file {p} records no sha256 of its content (an older file); "
                         f"{REGENERATE}")  # fmt: skip
    if data[CONTENT_KEY] != content_sha256(data):
        raise ValueError(f"ARX model file {p} was changed after it was written (its content "
                         f"does not match the sha256 it records); {REGENERATE}")  # fmt: skip
    if fitted_on is not None:
        if not model.fitted_on:
            raise ValueError(
                f"ARX model {p} does not record the building it was fitted on (an older file); "
                f"this run uses {record_label(fitted_on)}: rerun notebook 01 on it"
            )
        if not same_building(model.fitted_on, fitted_on):
            raise ValueError(
                f"ARX model {p} was fitted on {record_label(model.fitted_on)}, not on "
                f"{record_label(fitted_on)}, which this run uses: rerun notebook 01 on it "
                "(make reproduce does), or point CPBO_FMU at the FMU the model was fitted on"
            )
    return model
