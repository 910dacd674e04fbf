"""The building: a thin wrapper around an FMU with BOPTEST's variable names.

Works with our own emulator (``data/fmu/singlezone_commercial_hydronic.fmu``, built by
:mod:`cpbo_lite.emulator.build`) and with BOPTEST's ``wrapped.fmu`` of the same test case:
both use the ``*_u`` / ``*_activate`` override convention and the ``rea*_y`` outputs. This is
the only module that talks FMI (through fmpy).

History convention: the row at time ``t`` holds the outputs measured at ``t`` and the
overrides applied from ``t`` to the next step (NaN where a signal was not overridden, and in
the newest row until the next step is taken).
"""

from __future__ import annotations

import importlib
import math
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Boolean, fmi2Real, fmi2ValueReference

from . import config
from .inputs import price_table, read_weather

#: Hourly radiation sums of the weather file are centred on the half hour: the emulator (like
#: the Modelica weather reader BOPTEST uses) reads them 1800 s later than the time stamp.
RADIATION_SHIFT_S: float = 1800.0
#: The forecast a building gives (BOPTEST's names and units): outdoor dry-bulb [K], global
#: horizontal irradiation [W/m2], heating price [EUR/kWh].
FORECAST_COLUMNS: tuple[str, ...] = ("TDryBul", "HGloHor", "PriceDistrictHeatingPower")
#: Steps past the end of the year that a building's precomputed forecast grid covers (a
#: forecast may look beyond the year's last step; its prices and weather wrap as BOPTEST's).
FORECAST_GRID_EXTRA_STEPS: int = 2 * config.STEPS_PER_DAY


class Forecast(Mapping[str, np.ndarray]):
    """A forecast window: read-only arrays by BOPTEST column name (:data:`FORECAST_COLUMNS`),
    one entry per sample time ``time`` [s of the year], t_0 = now, t_0 + step, ...

    This is the form the closed loop passes around (no DataFrame per step);
    :meth:`to_frame` gives BOPTEST's table (indexed by ``time``) where a reader wants one.
    As a mapping its keys are the columns; ``n_steps`` is the number of sample times.
    """

    __slots__ = ("_columns", "time")

    def __init__(self, time: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
        self.time = time
        self._columns = dict(columns)

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, time_s: float, step_s: float) -> Forecast:
        """The arrays of a forecast table (a ``time`` column or index, else times from
        ``time_s`` on at ``step_s``); a ValueError names the missing columns."""
        missing = set(FORECAST_COLUMNS) - set(frame.columns)
        if missing:
            raise ValueError(f"the building's forecast lacks columns {sorted(missing)}")
        if "time" in frame.columns:
            times = frame["time"].to_numpy(float)
        elif frame.index.name == "time":
            times = frame.index.to_numpy(float)
        else:
            times = time_s + step_s * np.arange(len(frame))
        return cls(times, {c: frame[c].to_numpy(float) for c in FORECAST_COLUMNS})

    @property
    def n_steps(self) -> int:
        """Number of sample times."""
        return int(self.time.shape[0])

    def head(self, n_steps: int) -> Forecast:
        """The first ``n_steps`` sample times (views, no copy)."""
        return Forecast(self.time[:n_steps], {k: v[:n_steps] for k, v in self._columns.items()})

    def to_frame(self) -> pd.DataFrame:
        """BOPTEST's forecast table: the columns by ``time`` [s]."""
        return pd.DataFrame(
            {c: np.array(v) for c, v in self._columns.items()},
            index=pd.Index(np.array(self.time), name="time"),
        )

    def __getitem__(self, name: str) -> np.ndarray:
        return self._columns[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._columns)

    def __len__(self) -> int:
        return len(self._columns)

    def __repr__(self) -> str:
        t = self.time
        span = f"{t[0]:.0f} .. {t[-1]:.0f} s" if t.size else "empty"
        return f"Forecast({self.n_steps} steps, {span}, columns {list(self._columns)})"


class BuildingLike(Protocol):
    """What the experiments need of a building: :class:`Building`, or a stand-in with the same
    interface (the tests use a small linear one). Names and units are BOPTEST's."""

    def reset(self, start_time_s: float) -> Any:
        """Start (or restart) at ``start_time_s`` [s of the year] under baseline control."""
        ...

    def step(self, overrides: dict[str, float] | None = None) -> Mapping[str, float]:
        """Advance one 900 s step with ``overrides``; the outputs at the end of the step."""
        ...

    def forecast(self, n_steps: int) -> pd.DataFrame:
        """:data:`FORECAST_COLUMNS` at ``n_steps`` sample times from now on (a building may
        also offer ``forecast_arrays(n_steps) -> Forecast``, which the closed loop prefers)."""
        ...

    def get_state(self) -> Any:
        """A saved state for :meth:`set_state`."""
        ...

    def set_state(self, state: Any) -> None:
        """Restore a state from :meth:`get_state`."""
        ...


def ensure_fmu(path: str | Path | None = None) -> Path:
    """Path of our emulator FMU (default :func:`cpbo_lite.config.emulator_fmu_path`),
    building it when it is missing or its C sources changed.

    A changed weather file or schedule is picked up by ``make fmu`` (``python -m
    cpbo_lite.emulator.build``), which also checks the resources.
    """
    from .emulator import build  # the build tools, only when an FMU may need building

    p = Path(path) if path is not None else build.fmu_path()
    if p.is_file() and not build.sources_changed(p):
        return p
    return build.build_fmu(p)


@dataclass(frozen=True)
class BuildingState:
    """A saved state of a :class:`Building` (FMU state, time, history length)."""

    fmu_state: Any
    time: float
    n_history: int


class Building:
    """One FMU instance, stepped at a fixed communication step.

    Parameters
    ----------
    fmu_path : FMU file (default: our emulator, see :func:`ensure_fmu`).
    step_s : communication step [s] (default ``config.STEP_S`` = 900 s).
    parameters : FMU parameter values applied at every :meth:`reset` (e.g. ``par_*`` of our
        emulator); unknown names raise ``ValueError``.
    """

    def __init__(
        self,
        fmu_path: str | Path | None = None,
        *,
        step_s: float = config.STEP_S,
        parameters: dict[str, float | bool] | None = None,
    ) -> None:
        if not (math.isfinite(step_s) and 1.0 <= step_s <= 86_400.0):
            raise ValueError(f"step_s must be in [1, 86400] s, got {step_s}")
        self.path = Path(fmu_path) if fmu_path is not None else ensure_fmu()
        self.step_s = float(step_s)
        self.model_description = md = read_model_description(str(self.path))
        if md.coSimulation is None:
            raise ValueError(f"{self.path} is not a co-simulation FMU")
        self._vars = {v.name: v for v in md.modelVariables}
        self.inputs: dict[str, Any] = {
            n: v for n, v in self._vars.items()
            if v.causality == "input" and n.endswith("_u") and v.type == "Real"
        }  # fmt: skip
        self.outputs: list[str] = [v.name for v in md.modelVariables if v.causality == "output"
                                   and v.type == "Real"]  # fmt: skip
        self._act: dict[str, int] = {}
        for n in self.inputs:
            a = self._vars.get(n[:-2] + "_activate")
            if a is None:
                raise ValueError(f"{self.path}: input {n} has no {n[:-2]}_activate")
            self._act[n] = a.valueReference
        self._act_is_bool = all(self._vars[n[:-2] + "_activate"].type == "Boolean"
                                for n in self.inputs)  # fmt: skip
        self._in_vr = {n: v.valueReference for n, v in self.inputs.items()}
        self._out_vr = [self._vars[n].valueReference for n in self.outputs]
        # the step's FMI calls reuse these ctypes arrays (fmpy's getReal builds new ones)
        self._out_vr_c = (fmi2ValueReference * len(self._out_vr))(*self._out_vr)
        self._out_buf = (fmi2Real * len(self._out_vr))()
        self._act_vr_c = (fmi2ValueReference * len(self._act))(*self._act.values())
        self._act_flags: dict[frozenset[str], Any] = {}
        self._in_range = {
            n: (-math.inf if v.min is None else float(v.min),
                math.inf if v.max is None else float(v.max))
            for n, v in self.inputs.items()
        }  # fmt: skip
        self._in_pos = {n: i for i, n in enumerate(self.inputs)}
        self._no_overrides = (math.nan,) * len(self.inputs)
        self.parameters = dict(parameters or {})
        for n in self.parameters:
            v = self._vars.get(n)
            if v is None or v.causality != "parameter":
                raise ValueError(f"{n!r} is not a parameter of {self.path.name}")
        self._dir = Path(tempfile.mkdtemp(prefix="cpbo_building_"))
        extract(str(self.path), str(self._dir))
        self._fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(self._dir),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="building",
        )
        self._fmu.instantiate()
        self._initialized = False
        self._time = float("nan")
        # history: sample times, the outputs at each, the overrides applied from each on (one
        # fewer: the newest row's are not known until the next step)
        self._t_hist: list[float] = []
        self._out_hist: list[list[float]] = []
        self._in_hist: list[tuple[float, ...]] = []
        self._history_cache: pd.DataFrame | None = None
        self._states: list[Any] = []
        self._tables: dict[str, pd.DataFrame] = {}
        self._grid: Forecast | None = None
        self._closed = False

    # ------------------------------------------------------------------------------------
    @classmethod
    def default(cls, **kwargs: Any) -> Building:
        """Our emulator FMU (built if missing), with ``kwargs`` passed to the constructor."""
        return cls(ensure_fmu(), **kwargs)

    @property
    def time(self) -> float:
        """Current simulation time [s of the year] (NaN before :meth:`reset`)."""
        return self._time

    @property
    def resources(self) -> Path:
        """The FMU's extracted ``resources/`` folder."""
        return self._dir / "resources"

    # ------------------------------------------------------------------------------------
    def reset(self, start_time_s: float, *, warmup_s: float = 0.0) -> dict[str, float]:
        """Initialise at ``start_time_s`` [s of the year] and run ``warmup_s`` under the
        FMU's baseline control; the history starts at the end of the warm-up.

        Returns the outputs at the end of the warm-up.
        """
        self._check_open()
        if not (math.isfinite(start_time_s) and 0.0 <= start_time_s < config.YEAR_S):
            raise ValueError(f"start_time_s must be in [0, {config.YEAR_S}) s, got {start_time_s}")
        if not (math.isfinite(warmup_s) and 0.0 <= warmup_s):
            raise ValueError(f"warmup_s must be >= 0 s, got {warmup_s}")
        if start_time_s + warmup_s > config.YEAR_S:
            raise ValueError(
                f"start_time_s + warmup_s = {start_time_s + warmup_s} s is beyond the year "
                f"[0, {config.YEAR_S}] s"
            )
        if self._initialized:
            self._fmu.reset()
        self._apply_parameters()
        self._fmu.setupExperiment(startTime=float(start_time_s))
        self._fmu.enterInitializationMode()
        self._fmu.exitInitializationMode()
        self._initialized = True
        self._time = float(start_time_s)
        self._set_activations({})
        end = start_time_s + warmup_s
        while self._time < end - 1e-9:
            h = min(self.step_s, end - self._time)
            self._fmu.doStep(currentCommunicationPoint=self._time, communicationStepSize=h)
            self._time += h
        values = self._read_values()
        self._t_hist, self._out_hist, self._in_hist = [self._time], [values], []
        self._history_cache = None
        return dict(zip(self.outputs, values, strict=True))

    def step(self, overrides: dict[str, float] | None = None) -> dict[str, float]:
        """Advance one communication step with ``overrides`` (``{"oveValRad_u": 0.3}``).

        Each overridden input has its ``_activate`` set for this step only; every other input
        follows the FMU's baseline control. Returns the outputs at the end of the step.
        """
        self._check_ready()
        values = self._validate(overrides) if overrides else {}
        if self._time + self.step_s > config.YEAR_S + 1e-6:
            raise ValueError(
                f"a step from t = {self._time} s would end beyond the year [0, {config.YEAR_S}] s"
            )
        applied = self._no_overrides
        if values:
            self._fmu.setReal([self._in_vr[n] for n in values], list(values.values()))
            row = list(applied)
            for n, v in values.items():
                row[self._in_pos[n]] = v
            applied = tuple(row)
        self._set_activations(values)
        self._fmu.doStep(currentCommunicationPoint=self._time, communicationStepSize=self.step_s)
        self._time += self.step_s
        out = self._read_values()
        self._in_hist.append(applied)
        self._t_hist.append(self._time)
        self._out_hist.append(out)
        self._history_cache = None
        return dict(zip(self.outputs, out, strict=True))

    @property
    def history(self) -> pd.DataFrame:
        """Outputs (BOPTEST units) and applied overrides by ``time`` [s] since the reset."""
        if self._history_cache is None:
            n = len(self._t_hist)
            applied = np.full((n, len(self.inputs)), np.nan)
            if self._in_hist:
                applied[: len(self._in_hist)] = self._in_hist
            values = np.hstack([np.array(self._out_hist, float).reshape(n, -1), applied])
            self._history_cache = pd.DataFrame(
                values,
                index=pd.Index(np.array(self._t_hist, float), name="time"),
                columns=[*self.outputs, *self.inputs],
            )
        return self._history_cache.copy()

    # ------------------------------------------------------------------------------------
    def forecast(self, n_steps: int) -> pd.DataFrame:
        """Outdoor temperature [K], global horizontal irradiation [W/m2] and heating price
        [EUR/kWh] at ``n_steps`` sample times from now on (rows t, t + step, ...), as BOPTEST's
        forecast, from the FMU's resources (falling back to :mod:`cpbo_lite.inputs` when the
        FMU has no such tables). Row k's price holds during step k, from t + k·step on.

        The table of :meth:`forecast_arrays`, which the closed loop reads instead.
        """
        return self.forecast_arrays(n_steps).to_frame()

    def forecast_arrays(self, n_steps: int) -> Forecast:
        """The forecast of :meth:`forecast` as read-only arrays (:class:`Forecast`).

        On the step grid (now a whole number of steps into the year, whole-second steps) the
        window is a slice of a table computed once per building for every step of the year
        (and :data:`FORECAST_GRID_EXTRA_STEPS` beyond); elsewhere it is computed afresh. Both
        evaluate the same interpolation at the same times, so the values are identical.
        """
        self._check_ready()
        if not (isinstance(n_steps, int | np.integer) and 1 <= n_steps <= 10_000):
            raise ValueError(f"n_steps must be an integer in [1, 10000], got {n_steps}")
        step = self.step_s
        i = int(self._time // step)
        if step == int(step) and i * step == self._time and i >= 0:
            grid = self._forecast_grid()
            if i + n_steps <= grid.n_steps:
                return Forecast(
                    grid.time[i : i + n_steps],
                    {c: grid[c][i : i + n_steps] for c in FORECAST_COLUMNS},
                )
        return self._forecast_at(self._time + step * np.arange(n_steps, dtype=float))

    def _forecast_grid(self) -> Forecast:
        """The forecast at every step t_i = i·step of the year (and a little beyond)."""
        if self._grid is None:
            n = int(config.YEAR_S // self.step_s) + FORECAST_GRID_EXTRA_STEPS + 1
            self._grid = self._forecast_at(self.step_s * np.arange(n, dtype=float))
        return self._grid

    def _forecast_at(self, t: np.ndarray) -> Forecast:
        """:data:`FORECAST_COLUMNS` at the sample times ``t`` [s], as read-only arrays."""
        wea, price = self._table("weather"), self._table("prices")
        ty = np.mod(t, config.YEAR_S)
        tr = np.mod(t + RADIATION_SHIFT_S, config.YEAR_S)
        tw = wea.index.to_numpy(dtype=float)
        cols = {
            "TDryBul": np.interp(ty, tw, wea["TDryBul"].to_numpy(dtype=float)),
            "HGloHor": np.interp(tr, tw, wea["HGloHor"].to_numpy(dtype=float)),
            "PriceDistrictHeatingPower": _hold(price, "PriceDistrictHeatingPower", t),
        }
        t = np.array(t, dtype=float)
        for v in (t, *cols.values()):
            v.setflags(write=False)
        return Forecast(t, cols)

    def _table(self, name: str) -> pd.DataFrame:
        if name not in self._tables:
            p = self.resources / f"{name}.csv"
            if p.is_file():
                df = pd.read_csv(p).set_index("time")
            else:
                df = read_weather() if name == "weather" else price_table(3600)
            self._tables[name] = df
        return self._tables[name]

    # ------------------------------------------------------------------------------------
    def get_state(self) -> BuildingState:
        """Save the FMU state (``canGetAndSetFMUstate``), the time and the history length."""
        self._check_ready()
        if not self.model_description.coSimulation.canGetAndSetFMUstate:
            raise RuntimeError(f"{self.path.name} cannot save its state")
        st = self._fmu.getFMUstate()
        self._states.append(st)
        return BuildingState(fmu_state=st, time=self._time, n_history=len(self._t_hist))

    def set_state(self, state: BuildingState) -> None:
        """Restore a state from :meth:`get_state`; the history is cut back to that time."""
        self._check_ready()
        if not isinstance(state, BuildingState) or state.fmu_state not in self._states:
            raise ValueError("state must come from get_state() of this Building")
        if state.n_history > len(self._t_hist):
            raise ValueError("state is newer than this history (saved before a reset?)")
        self._fmu.setFMUstate(state.fmu_state)
        self._time = state.time
        k = state.n_history
        self._t_hist, self._out_hist = self._t_hist[:k], self._out_hist[:k]
        self._in_hist = self._in_hist[: k - 1]
        self._history_cache = None

    @property
    def can_serialize_state(self) -> bool:
        """Whether the FMU can save its state as bytes (``canSerializeFMUstate``)."""
        cs = self.model_description.coSimulation
        return bool(cs.canGetAndSetFMUstate and cs.canSerializeFMUstate)

    def serialize_state(self) -> bytes:
        """The FMU's current state as bytes (FMI 2.0 state serialisation), for
        :meth:`deserialize_state` in this or another instance of the same FMU."""
        self._check_ready()
        if not self.can_serialize_state:
            raise RuntimeError(f"{self.path.name} cannot serialise its state")
        st = self._fmu.getFMUstate()
        try:
            return bytes(self._fmu.serializeFMUstate(st))
        finally:
            self._fmu.freeFMUstate(st)

    def deserialize_state(self, data: bytes, time_s: float) -> dict[str, float]:
        """Continue from a state of :meth:`serialize_state` taken at ``time_s`` [s of the
        year]: as after :meth:`reset` with a warm-up ending there, the history starts anew
        with the outputs at ``time_s``, which are returned.

        The FMU checks that the bytes are a state of this FMU (size and tag); a state of
        another FMU or a damaged one raises ValueError.
        """
        self._check_open()
        if not self.can_serialize_state:
            raise RuntimeError(f"{self.path.name} cannot serialise its state")
        if not (math.isfinite(time_s) and 0.0 <= time_s <= config.YEAR_S):
            raise ValueError(f"time_s must be in [0, {config.YEAR_S}] s, got {time_s}")
        if not self._initialized:
            self.reset(time_s)
        try:
            st = self._fmu.deSerializeFMUstate(bytes(data))
        except FMICallException as e:
            raise ValueError(f"{self.path.name} rejected the serialised state: {e}") from e
        try:
            self._fmu.setFMUstate(st)
        except FMICallException as e:
            raise ValueError(f"{self.path.name} could not set the serialised state: {e}") from e
        finally:
            self._fmu.freeFMUstate(st)
        self._time = float(time_s)
        values = self._read_values()
        self._t_hist, self._out_hist, self._in_hist = [self._time], [values], []
        self._history_cache = None
        return dict(zip(self.outputs, values, strict=True))

    # ------------------------------------------------------------------------------------
    def close(self) -> None:
        """Free the FMU instance and delete its extracted files."""
        if self._closed:
            return
        self._closed = True
        try:
            for st in self._states:
                self._fmu.freeFMUstate(st)
            if self._initialized:
                self._fmu.terminate()
            self._fmu.freeInstance()
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> Building:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("the Building is closed")

    def _check_ready(self) -> None:
        self._check_open()
        if not self._initialized:
            raise RuntimeError("call reset(start_time_s) first")

    def _validate(self, overrides: Mapping[str, float]) -> dict[str, float]:
        values: dict[str, float] = {}
        for name, value in overrides.items():
            bounds = self._in_range.get(name)
            if bounds is None:
                raise ValueError(
                    f"unknown input {name!r}; overridable inputs are {sorted(self.inputs)}"
                )
            lo, hi = bounds
            try:
                v = float(value)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}") from e
            if not (math.isfinite(v) and lo <= v <= hi):
                unit = self.inputs[name].unit
                unit = f" {unit}" if unit else ""
                raise ValueError(f"{name} must be in [{lo}, {hi}]{unit}, got {value!r}")
            values[name] = v
        return values

    def _set_activations(self, values: Mapping[str, float]) -> None:
        """Set every input's ``_activate``: on for the overridden ones, off for the rest."""
        key = frozenset(values)
        flags = self._act_flags.get(key)
        if flags is None:
            on = [n in key for n in self._act]
            flags = (fmi2Boolean * len(on))(*on) if self._act_is_bool else \
                (fmi2Real * len(on))(*(1.0 if f else 0.0 for f in on))  # fmt: skip
            self._act_flags[key] = flags
        set_values = self._fmu.fmi2SetBoolean if self._act_is_bool else self._fmu.fmi2SetReal
        set_values(self._fmu.component, self._act_vr_c, len(flags), flags)

    def _apply_parameters(self) -> None:
        for name, value in self.parameters.items():
            v = self._vars[name]
            if v.type == "Boolean":
                self._fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self._fmu.setReal([v.valueReference], [float(value)])

    def _read_values(self) -> list[float]:
        """The outputs' values, in the order of ``outputs``."""
        self._fmu.fmi2GetReal(self._fmu.component, self._out_vr_c, len(self._out_buf),
                              self._out_buf)  # fmt: skip
        return self._out_buf[:]


def _hold(df: pd.DataFrame, column: str, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of ``df[column]`` (indexed by time) at times ``t`` (clamped)."""
    tt = df.index.to_numpy(dtype=float)
    i = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 1)
    return df[column].to_numpy(dtype=float)[i]


def open_building(spec: str = "fmu", fmu_path: str | Path | None = None) -> BuildingLike:
    """The building to simulate.

    Parameters
    ----------
    spec : ``"fmu"`` opens a :class:`Building` on ``fmu_path``, by default the FMU the
        project's runs use (:func:`cpbo_lite.config.fmu_path`); ``"module:callable"`` calls
        a factory of a stand-in with the same interface (tests use a small linear one).
    fmu_path : the FMU file for ``spec="fmu"`` (relative to the repository root unless
        absolute).
    """
    if spec == "fmu":
        return Building(config.resolve(fmu_path) if fmu_path is not None else config.fmu_path())
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"building spec must be 'fmu' or 'module:callable', got {spec!r}")
    return getattr(importlib.import_module(module), attr)()
