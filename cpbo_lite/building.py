"""The building: a thin wrapper around an FMU with BOPTEST's variable names.

Works with our own emulator (``data/fmu/singlezone_commercial_hydronic.fmu``, built by
:mod:`cpbo_lite.emulator.build`) and with BOPTEST's ``wrapped.fmu`` of the same test case:
both use the ``*_u`` / ``*_activate`` override convention and the ``rea*_y`` outputs. This is
the only module that talks FMI (through fmpy).

History convention: the row at time ``t`` holds the outputs measured at ``t`` and the
overrides applied from ``t`` to the next step (NaN where a signal was not overridden, and in
the newest row until the next step is taken).

Resources: a :class:`Building` extracts its FMU to a temporary folder and holds an FMU
instance. :meth:`Building.close` (or a ``with`` block) frees both; so does garbage collection
and the interpreter's exit, and a constructor that fails frees what it made. A process killed
outright cannot clean up: its folder is deleted by the next :class:`Building` made on the
machine (:func:`remove_stale_folders`).
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib
import math
import os
import shutil
import tempfile
import time
import weakref
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from . import config
from .emulator import build
from .inputs import price_table, read_weather

#: Hourly radiation sums of the weather file are centred on the half hour: the emulator (like
#: the Modelica weather reader BOPTEST uses) reads them 1800 s later than the time stamp.
RADIATION_SHIFT_S: float = 1800.0
#: The forecast a building gives (BOPTEST's names and units): outdoor dry-bulb [K], global
#: horizontal irradiation [W/m2], heating price [EUR/kWh].
FORECAST_COLUMNS: tuple[str, ...] = ("TDryBul", "HGloHor", "PriceDistrictHeatingPower")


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
        """:data:`FORECAST_COLUMNS` at ``n_steps`` sample times from now on."""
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
    p = Path(path) if path is not None else build.fmu_path()
    if p.is_file() and not build.sources_changed(p):
        return p
    return build.build_fmu(p)


#: Prefix of a Building's temporary folder (in :func:`tempfile.gettempdir`).
FOLDER_PREFIX: str = "cpbo_building_"
#: The file a live Building holds locked in its folder.
IN_USE_FILE: str = ".in-use"
#: A folder whose lock is free and older than this [s] belonged to a killed process.
STALE_AFTER_S: float = 60.0


class _Instance:
    """What a :class:`Building` must release: the FMU instance, its saved states and the
    extracted folder. Kept apart from the Building so that a finalizer can release them."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.fmu: FMU2Slave | None = None
        self.instantiated = False
        self.initialized = False
        self.states: list[Any] = []
        # held until the folder is deleted: tells other processes that it is in use
        self.lock_fd = os.open(folder / IN_USE_FILE, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC,
                               0o644)  # fmt: skip
        fcntl.flock(self.lock_fd, fcntl.LOCK_EX)


def _release(inst: _Instance) -> None:
    """Free an FMU instance (its states, terminate, free) and delete its extracted folder."""
    fmu, inst.fmu = inst.fmu, None
    try:
        if fmu is not None and inst.instantiated:
            try:
                for st in inst.states:
                    fmu.freeFMUstate(st)
                if inst.initialized:
                    fmu.terminate()
            finally:
                fmu.freeInstance()
    finally:
        shutil.rmtree(inst.folder, ignore_errors=True)
        os.close(inst.lock_fd)


def remove_stale_folders(root: str | Path | None = None) -> list[Path]:
    """Delete the temporary folders of Buildings whose process died without cleaning up
    (``kill -9``): folders under ``root`` (default :func:`tempfile.gettempdir`) whose
    in-use lock is free and older than :data:`STALE_AFTER_S`. Folders without such a lock
    file (not made by this module) are left alone. Returns the deleted folders."""
    gone = []
    for d in Path(root or tempfile.gettempdir()).glob(f"{FOLDER_PREFIX}*"):
        marker = d / IN_USE_FILE
        try:
            if time.time() - marker.stat().st_mtime < STALE_AFTER_S:
                continue
            fd = os.open(marker, os.O_RDWR | os.O_CLOEXEC)
        except OSError:
            continue  # no lock file: not ours, or just deleted
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue  # a live Building
        try:
            shutil.rmtree(d, ignore_errors=True)
            gone.append(d)
        finally:
            os.close(fd)
    return gone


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
        self.parameters = dict(parameters or {})
        for n in self.parameters:
            v = self._vars.get(n)
            if v is None or v.causality != "parameter":
                raise ValueError(f"{n!r} is not a parameter of {self.path.name}")
        with contextlib.suppress(OSError):
            remove_stale_folders()
        self._closed = False
        self._dir = Path(tempfile.mkdtemp(prefix=FOLDER_PREFIX))
        try:
            self._inst = _Instance(self._dir)
        except BaseException:
            shutil.rmtree(self._dir, ignore_errors=True)
            raise
        # frees the instance and deletes the folder on close(), garbage collection or exit
        self._finalizer = weakref.finalize(self, _release, self._inst)
        try:
            extract(str(self.path), str(self._dir))
            self._fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=str(self._dir),
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="building",
            )
            self._inst.fmu = self._fmu
            self._fmu.instantiate()
            self._inst.instantiated = True
        except BaseException:
            self._closed = True
            self._finalizer()
            raise
        self._initialized = False
        self._time = float("nan")
        self._rows: list[dict[str, float]] = []
        self._history_cache: pd.DataFrame | None = None
        self._states: list[Any] = self._inst.states
        self._tables: dict[str, pd.DataFrame] = {}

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
        self._initialized = self._inst.initialized = True
        self._time = float(start_time_s)
        self._set_activations({})
        end = start_time_s + warmup_s
        while self._time < end - 1e-9:
            h = min(self.step_s, end - self._time)
            self._fmu.doStep(currentCommunicationPoint=self._time, communicationStepSize=h)
            self._time += h
        self._rows = []
        self._history_cache = None
        out = self._read_outputs()
        self._rows.append({"time": self._time, **out})
        return out

    def step(self, overrides: dict[str, float] | None = None) -> dict[str, float]:
        """Advance one communication step with ``overrides`` (``{"oveValRad_u": 0.3}``).

        Each overridden input has its ``_activate`` set for this step only; every other input
        follows the FMU's baseline control. Returns the outputs at the end of the step.
        """
        self._check_ready()
        overrides = dict(overrides or {})
        values = self._validate(overrides)
        if self._time + self.step_s > config.YEAR_S + 1e-6:
            raise ValueError(
                f"a step from t = {self._time} s would end beyond the year [0, {config.YEAR_S}] s"
            )
        if values:
            self._fmu.setReal([self._in_vr[n] for n in values], list(values.values()))
        self._set_activations(values)
        last = self._rows[-1]
        for n in self.inputs:
            last[n] = values.get(n, float("nan"))
        self._fmu.doStep(currentCommunicationPoint=self._time, communicationStepSize=self.step_s)
        self._time += self.step_s
        out = self._read_outputs()
        self._rows.append({"time": self._time, **out})
        self._history_cache = None
        return out

    @property
    def history(self) -> pd.DataFrame:
        """Outputs (BOPTEST units) and applied overrides by ``time`` [s] since the reset."""
        if self._history_cache is None:
            cols = ["time", *self.outputs, *self.inputs]
            df = pd.DataFrame(self._rows, columns=cols).set_index("time")
            self._history_cache = df.astype(float)
        return self._history_cache.copy()

    # ------------------------------------------------------------------------------------
    def forecast(self, n_steps: int) -> pd.DataFrame:
        """Outdoor temperature [K], global horizontal irradiation [W/m2] and heating price
        [EUR/kWh] at ``n_steps`` sample times from now on (rows t, t + step, ...), as BOPTEST's
        forecast, from the FMU's resources (falling back to :mod:`cpbo_lite.inputs` when the
        FMU has no such tables). Row k's price holds during step k, from t + k·step on."""
        self._check_ready()
        if not (isinstance(n_steps, int | np.integer) and 1 <= n_steps <= 10_000):
            raise ValueError(f"n_steps must be an integer in [1, 10000], got {n_steps}")
        t = self._time + self.step_s * np.arange(n_steps, dtype=float)
        wea, price = self._table("weather"), self._table("prices")
        ty = np.mod(t, config.YEAR_S)
        tr = np.mod(t + RADIATION_SHIFT_S, config.YEAR_S)
        tw = wea.index.to_numpy(dtype=float)
        out = pd.DataFrame(
            {
                "TDryBul": np.interp(ty, tw, wea["TDryBul"].to_numpy(dtype=float)),
                "HGloHor": np.interp(tr, tw, wea["HGloHor"].to_numpy(dtype=float)),
                "PriceDistrictHeatingPower": _hold(price, "PriceDistrictHeatingPower", t),
            },
            index=pd.Index(t, name="time"),
        )
        return out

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
        return BuildingState(fmu_state=st, time=self._time, n_history=len(self._rows))

    def set_state(self, state: BuildingState) -> None:
        """Restore a state from :meth:`get_state`; the history is cut back to that time."""
        self._check_ready()
        if not isinstance(state, BuildingState) or state.fmu_state not in self._states:
            raise ValueError("state must come from get_state() of this Building")
        if state.n_history > len(self._rows):
            raise ValueError("state is newer than this history (saved before a reset?)")
        self._fmu.setFMUstate(state.fmu_state)
        self._time = state.time
        self._rows = self._rows[: state.n_history]
        last = self._rows[-1]
        for n in self.inputs:
            last.pop(n, None)
        self._history_cache = None

    # ------------------------------------------------------------------------------------
    def close(self) -> None:
        """Free the FMU instance and delete its extracted files (again: nothing happens)."""
        if self._closed:
            return
        self._closed = True
        self._finalizer()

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

    def _validate(self, overrides: dict[str, float]) -> dict[str, float]:
        values: dict[str, float] = {}
        for name, value in overrides.items():
            var = self.inputs.get(name)
            if var is None:
                raise ValueError(
                    f"unknown input {name!r}; overridable inputs are {sorted(self.inputs)}"
                )
            lo = -math.inf if var.min is None else float(var.min)
            hi = math.inf if var.max is None else float(var.max)
            try:
                v = float(value)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {value!r}") from e
            if not (math.isfinite(v) and lo <= v <= hi):
                unit = f" {var.unit}" if var.unit else ""
                raise ValueError(f"{name} must be in [{lo}, {hi}]{unit}, got {value!r}")
            values[name] = v
        return values

    def _set_activations(self, values: dict[str, float]) -> None:
        vrs = list(self._act.values())
        flags = [n in values for n in self._act]
        if self._act_is_bool:
            self._fmu.setBoolean(vrs, flags)
        else:
            self._fmu.setReal(vrs, [1.0 if f else 0.0 for f in flags])

    def _apply_parameters(self) -> None:
        for name, value in self.parameters.items():
            v = self._vars[name]
            if v.type == "Boolean":
                self._fmu.setBoolean([v.valueReference], [bool(value)])
            else:
                self._fmu.setReal([v.valueReference], [float(value)])

    def _read_outputs(self) -> dict[str, float]:
        return dict(zip(self.outputs, self._fmu.getReal(self._out_vr), strict=True))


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


@contextlib.contextmanager
def opened_building(
    spec: str = "fmu", fmu_path: str | Path | None = None
) -> Iterator[BuildingLike]:
    """:func:`open_building` for a ``with`` block, which closes the building at its end (a
    stand-in without ``close()`` is left as it is)."""
    building = open_building(spec, fmu_path)
    try:
        yield building
    finally:
        close = getattr(building, "close", None)
        if close is not None:
            close()
