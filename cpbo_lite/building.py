"""The building: a thin wrapper around an FMU with BOPTEST's variable names.

Works with our own emulator (``data/fmu/singlezone_commercial_hydronic.fmu``, built by
:mod:`cpbo_lite.emulator.build`) and with BOPTEST's ``wrapped.fmu`` of the same test case.
BOPTEST's interface is the contract (``../shared/reference/boptest_interface/``): the
pipeline reads only the names of :data:`REQUIRED_VARIABLES` and :data:`FORECAST_POINTS`, and
uses our emulator's extras (its energy meter ``reaEHea_y``) when an FMU has them, never
requiring them. Opening an FMU checks it (:func:`check_fmu`); the FMU file is only ever read.
This is the only module that talks FMI (through fmpy).

Forecasts (:meth:`Building.forecast`) are served as BOPTEST serves them: weather points from
the CSV files of the FMU's ``resources/`` folder, interpolated linearly; the irradiation of our
emulator is read 1800 s late (a correction that belongs to our reading of the hourly weather
file, see :data:`RADIATION_SHIFT_S`). The heating price is always the project's
(:func:`cpbo_lite.inputs.heating_price`), whatever the FMU's resources say: BOPTEST prices this
test case's district heating at a constant 0.0828 EUR/kWh, which would leave the paper's price
threshold nothing to decide (``../shared/docs/emulator-facts.md``).

History convention: the row at time ``t`` holds the outputs measured at ``t`` and the
overrides applied from ``t`` to the next step (NaN where a signal was not overridden, and in
the newest row until the next step is taken).

Resources: a :class:`Building` (and :func:`check_fmu` when it instantiates) extracts its FMU
to a temporary folder and holds an FMU instance. :meth:`Building.close` (or a ``with`` block)
frees both; so does garbage collection and the interpreter's exit, and a constructor that
fails frees what it made. A process killed outright cannot clean up: its folder is deleted by
the next FMU extracted on the machine (:func:`remove_stale_folders`).
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib
import io
import math
import os
import shutil
import tempfile
import time
import weakref
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import fmpy
import numpy as np
import pandas as pd
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Boolean, fmi2Real, fmi2ValueReference

from . import config
from .emulator import build
from .files import file_sha256
from .inputs import heating_price

#: Hourly radiation sums of our weather file are centred on the half hour: our emulator (like
#: the Modelica weather reader BOPTEST uses) reads them 1800 s later than the time stamp, and so
#: does the forecast of our emulator. BOPTEST's resources hold the weather reader's output, so
#: another FMU's irradiation is served as its resources have it.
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


@dataclass(frozen=True)
class Need:
    """A variable the pipeline reads of an FMU: causality, FMI type, what it is for."""

    causality: str
    type: str
    purpose: str


#: The variables of BOPTEST's interface the pipeline reads, and what each is for.
REQUIRED_VARIABLES: dict[str, Need] = {
    "oveValRad_u": Need("input", "Real", "the radiator valve the MPC and the excitation set"),
    "oveValRad_activate": Need("input", "Boolean", "switches the valve override on"),
    "oveValRad_y": Need("output", "Real", "the valve position applied, the ARX model's valve "
                        "input under the baseline controller"),  # fmt: skip
    "reaTZon_y": Need("output", "Real", "zone air temperature, the controlled output"),
    "reaQHea_y": Need("output", "Real", "district-heating power, the energy and cost of a run"),
}
#: Forecast points the pipeline reads from the FMU's resources, and what each is for (the
#: price is the project's, never the FMU's).
FORECAST_POINTS: dict[str, str] = {
    "TDryBul": "outdoor temperature: ARX input, MPC forecast and the day's context",
    "HGloHor": "global horizontal irradiation: ARX input and MPC forecast",
}
#: Plausible ranges of the forecast points in BOPTEST's units (a table in C or in % is refused).
FORECAST_RANGES: dict[str, tuple[float, float, str]] = {
    "TDryBul": (180.0, 350.0, "K"),
    "HGloHor": (0.0, 1500.0, "W/m2"),
}
#: Our emulator's cumulative district-heating energy meter [J] (an extra: used when present).
ENERGY_METER: str = "reaEHea_y"


class FMUError(ValueError):
    """An FMU the pipeline cannot use; the message (one line) names the FMU and what is wrong."""


@dataclass(frozen=True)
class FMUInfo:
    """What :func:`check_fmu` found in an FMU.

    Attributes
    ----------
    path : the FMU file.
    sha256 : its sha256 [hex].
    model_description : fmpy's model description.
    ours : whether it is this project's emulator (generated by :mod:`cpbo_lite.emulator.build`).
    has_meter : whether it has our energy meter output :data:`ENERGY_METER`.
    forecast_files : for each of :data:`FORECAST_POINTS`, the resource file holding it.
    can_save_state : whether it saves and restores its state (``canGetAndSetFMUstate``).
    can_serialize_state : whether it also serialises a state to bytes (``canSerializeFMUstate``).
    """

    path: Path
    sha256: str
    model_description: Any = field(repr=False)
    ours: bool
    has_meter: bool
    forecast_files: dict[str, str]
    can_save_state: bool = False
    can_serialize_state: bool = False

    def record(self) -> dict[str, Any]:
        """What records (ARX model files, sections of ``numbers.json``) say of this FMU: its
        path (relative to the repository when inside it), sha256 and whether it is ours."""
        try:
            shown = str(self.path.resolve().relative_to(config.repo_root()))
        except ValueError:
            shown = str(self.path)
        return {"path": shown, "sha256": self.sha256, "ours": self.ours}

    def label(self) -> str:
        """``path (our emulator | another FMU, sha256 0123456789ab…)``, for messages."""
        kind = "our emulator" if self.ours else "not our emulator"
        return f"{self.path} ({kind}, sha256 {self.sha256[:12]}…)"

    def capabilities(self) -> list[str]:
        """What the run will do with the optional parts of this FMU, one line each (for
        ``pipeline --check``): where the heat energy comes from, and its state handling."""
        energy = (f"heat energy from its meter {ENERGY_METER}" if self.has_meter else
                  f"heat energy from reaQHea_y sampled every {config.ENERGY_SAMPLE_S:g} s "
                  f"(it has no meter {ENERGY_METER})")  # fmt: skip
        if self.can_serialize_state:
            state = "state saved, restored and serialised (the warm-up is computed once and reused)"
        elif self.can_save_state:
            state = ("state saved and restored, not serialised (each run recomputes its "
                     "warm-up)")  # fmt: skip
        else:
            state = ("state neither saved nor restored (canGetAndSetFMUstate is false): the "
                     "MPC week's baseline replays the warm-up, each run recomputes its warm-up, "
                     "and what needs a saved state of the day (the clairvoyant tuner) is skipped")  # fmt: skip
        return [energy, state]


def _first_line(e: BaseException) -> str:
    text = str(e).strip() or type(e).__name__
    line = text.splitlines()[0].strip("[]'\" ")
    return line if len(line) <= 200 else line[:200] + "…"


def _csv_columns(z: zipfile.ZipFile, name: str) -> list[str]:
    """The header of a CSV file in the zip (after any ``#`` comment lines)."""
    with z.open(name) as f:
        for raw in io.TextIOWrapper(f, encoding="utf-8-sig", errors="replace"):
            line = raw.strip()
            if line and not line.startswith("#"):
                return [c.strip().strip('"') for c in line.split(",")]
    return []


def check_fmu(
    path: str | Path, *, named_by: str | None = None, instantiate: bool = False
) -> FMUInfo:
    """Check that ``path`` is an FMU the pipeline can run on, and say what it is.

    An FMI 2.0 co-simulation FMU with a binary for this platform, every variable of
    :data:`REQUIRED_VARIABLES` with its causality and type, and every forecast point of
    :data:`FORECAST_POINTS` in a CSV file (with a ``time`` column) of its ``resources/``. (Other
    inputs ``<name>_u`` are overridable when they have a Boolean ``<name>_activate``.) The file is only read. ``named_by`` (e.g.
    ``"CPBO_FMU"``) says in a message where the path came from; ``instantiate`` also loads its
    binary and instantiates it once (in a temporary folder).

    Raises
    ------
    FMUError, one line naming the FMU and everything that is wrong (for missing variables,
    what each is for).
    """
    p = Path(path)

    def fail(what: str) -> FMUError:
        return FMUError(f"FMU {p}{f' (named by {named_by})' if named_by else ''}: {what}")

    if not p.exists():
        raise fail("no such file")
    if p.is_dir():
        raise fail("is a folder, not an FMU file (an FMU is a zip archive ending in .fmu)")
    try:
        if not zipfile.is_zipfile(p):
            raise fail("not an FMU: not a zip archive")
        with zipfile.ZipFile(p) as z:
            names = set(z.namelist())
            if "modelDescription.xml" not in names:
                raise fail("not an FMU: the zip archive has no modelDescription.xml")
            try:
                root = ET.fromstring(z.read("modelDescription.xml"))
            except ET.ParseError as e:
                raise fail(f"modelDescription.xml is not valid XML ({_first_line(e)})") from e
            version = root.get("fmiVersion")
            if root.tag != "fmiModelDescription" or version is None:
                raise fail("modelDescription.xml is not an FMI model description")
            if version != "2.0":
                raise fail(f"FMI version {version}; the pipeline needs FMI 2.0 (co-simulation)")
            csvs = {n: _csv_columns(z, n) for n in sorted(names)
                    if n.startswith("resources/") and n.endswith(".csv")}  # fmt: skip
        try:
            md = read_model_description(str(p))
        except Exception as e:  # fmpy's schema validation, a broken archive member
            raise fail(f"unreadable modelDescription.xml ({_first_line(e)})") from e
        sha = file_sha256(p)
    except (OSError, zipfile.BadZipFile, zipfile.LargeZipFile, RuntimeError) as e:
        raise fail(f"cannot be read ({_first_line(e)})") from e
    if md.coSimulation is None:
        raise fail("a model-exchange FMU; the pipeline needs a co-simulation FMU")
    ident = md.coSimulation.modelIdentifier
    binary = f"binaries/{fmpy.platform}/{ident}{fmpy.sharedLibraryExtension}"
    if binary not in names:
        have = sorted({n.split("/")[1] for n in names
                       if n.startswith("binaries/") and n.count("/") > 1})  # fmt: skip
        raise fail(f"has no binary for this platform ({binary}; it has {have or 'none'})")
    problems = _variable_problems(md)
    files: dict[str, str] = {}
    for point, purpose in FORECAST_POINTS.items():
        holders = [n for n, cols in csvs.items() if "time" in cols and point in cols]
        if holders:
            files[point] = holders[0]
        else:
            problems.append(f"forecast point {point} in no resources/*.csv with a time column "
                            f"({purpose})")  # fmt: skip
    if problems:
        raise fail("lacks what the pipeline needs: " + "; ".join(problems))
    if instantiate:
        _instantiate(p, md, fail).close()
    have = {v.name: v for v in md.modelVariables}
    meter = have.get(ENERGY_METER)
    ours = md.generationTool == build.GENERATION_TOOL and ident == build.MODEL_IDENTIFIER
    return FMUInfo(
        path=p, sha256=sha, model_description=md, ours=ours,
        has_meter=meter is not None and meter.causality == "output" and meter.type == "Real",
        forecast_files=files,
        can_save_state=bool(md.coSimulation.canGetAndSetFMUstate),
        can_serialize_state=bool(md.coSimulation.canGetAndSetFMUstate
                                 and md.coSimulation.canSerializeFMUstate),
    )  # fmt: skip


#: Prefix of an extracted FMU's temporary folder (in :func:`tempfile.gettempdir`).
FOLDER_PREFIX: str = "cpbo_building_"
#: The file a live instance holds locked in its folder.
IN_USE_FILE: str = ".in-use"
#: A folder whose lock is free and older than this [s] belonged to a killed process.
STALE_AFTER_S: float = 60.0


class _Instance:
    """An FMU extracted to its own temporary folder and (once :attr:`instantiated`) an
    instance of it, with everything to release with it: the states saved of it, whether it
    was initialised (to terminate it) and the folder's in-use lock. Kept apart from a
    :class:`Building` so that a finalizer can release it (:meth:`close`, idempotent).

    While the lock is held, other processes leave the folder alone
    (:func:`remove_stale_folders`)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.fmu: FMU2Slave | None = None
        self.instantiated = False
        self.initialized = False
        self.states: list[Any] = []
        self._lock_fd: int | None = os.open(folder / IN_USE_FILE,
                                            os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)  # fmt: skip
        fcntl.flock(self._lock_fd, fcntl.LOCK_EX)

    def close(self) -> None:
        """Free the saved states, terminate an initialised instance, free it, delete the
        folder and release its lock (a second call does nothing)."""
        fmu, self.fmu = self.fmu, None
        try:
            if fmu is not None and self.instantiated:
                try:
                    for st in self.states:
                        fmu.freeFMUstate(st)
                    if self.initialized:
                        fmu.terminate()
                finally:
                    fmu.freeInstance()
        finally:
            self.states.clear()
            shutil.rmtree(self.folder, ignore_errors=True)
            fd, self._lock_fd = self._lock_fd, None
            if fd is not None:
                os.close(fd)


def remove_stale_folders(root: str | Path | None = None) -> list[Path]:
    """Delete the extracted FMU folders of processes that died without cleaning up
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
            continue  # a live instance
        try:
            shutil.rmtree(d, ignore_errors=True)
            gone.append(d)
        finally:
            os.close(fd)
    return gone


def _instantiate(
    path: Path, md: Any, fail: Callable[[str], FMUError] | None = None
) -> _Instance:
    """Extract the FMU to a temporary folder, load its binary and instantiate it; an
    :class:`FMUError` (made by ``fail`` from what is wrong) when that fails: a binary that does
    not load, an instantiation refused. Whatever fails (an interrupt too), nothing is left:
    the instance, if made, is freed and the folder deleted. The folders of killed processes
    are removed first (:func:`remove_stale_folders`)."""
    with contextlib.suppress(OSError):
        remove_stale_folders()
    folder = Path(tempfile.mkdtemp(prefix=FOLDER_PREFIX))
    try:
        inst = _Instance(folder)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    cwd = os.getcwd()
    try:
        extract(str(path), str(folder))
        inst.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(folder),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="building")  # fmt: skip
        inst.fmu.instantiate()
        inst.instantiated = True
    except BaseException as e:
        os.chdir(cwd)  # fmpy leaves the working directory in the folder when a binary fails
        inst.close()
        if not isinstance(e, Exception):
            raise
        what = f"cannot be instantiated ({_first_line(e)})"
        raise (fail(what) if fail else FMUError(f"FMU {path}: {what}")) from e
    return inst


def _variable_problems(md: Any) -> list[str]:
    have = {v.name: v for v in md.modelVariables}
    problems = []
    for name, need in REQUIRED_VARIABLES.items():
        v = have.get(name)
        if v is None:
            problems.append(f"{name} missing ({need.purpose})")
        elif (v.causality, v.type) != (need.causality, need.type):
            problems.append(f"{name} is a {v.type} {v.causality}, need a {need.type} "
                            f"{need.causality} ({need.purpose})")  # fmt: skip
    return problems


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
    """A saved state of a :class:`Building` (FMU state, time, history length, and the heat
    energy integrated so far when the FMU has no meter)."""

    fmu_state: Any
    time: float
    n_history: int
    energy_j: float = 0.0


class Building:
    """One FMU instance, stepped at a fixed communication step.

    Parameters
    ----------
    fmu_path : FMU file (default: our emulator, see :func:`ensure_fmu`); checked by
        :func:`check_fmu` (an :class:`FMUError` when it cannot be used) and only read.
    step_s : communication step [s] (default ``config.STEP_S`` = 900 s).
    parameters : FMU parameter values applied at every :meth:`reset` (e.g. ``par_*`` of our
        emulator); unknown names raise ``ValueError``.
    use_energy_meter : read the heat energy from the FMU's meter ``reaEHea_y`` when it has
        one (our emulator); False integrates ``reaQHea_y`` sampled every
        ``config.ENERGY_SAMPLE_S`` as for an FMU without a meter (:attr:`heat_energy_j`).
    """

    def __init__(
        self,
        fmu_path: str | Path | None = None,
        *,
        step_s: float = config.STEP_S,
        parameters: dict[str, float | bool] | None = None,
        use_energy_meter: bool = True,
    ) -> None:
        if not (math.isfinite(step_s) and 1.0 <= step_s <= 86_400.0):
            raise ValueError(f"step_s must be in [1, 86400] s, got {step_s}")
        self.path = Path(fmu_path) if fmu_path is not None else ensure_fmu()
        self.step_s = float(step_s)
        self.info = check_fmu(self.path)
        self.model_description = md = self.info.model_description
        self._vars = {v.name: v for v in md.modelVariables}

        def overridable(n: str, v: Any) -> bool:
            a = self._vars.get(n[:-2] + "_activate")
            return (v.causality == "input" and n.endswith("_u") and v.type == "Real"
                    and a is not None and a.type == "Boolean")  # fmt: skip

        self.inputs: dict[str, Any] = {n: v for n, v in self._vars.items() if overridable(n, v)}
        self.outputs: list[str] = [v.name for v in md.modelVariables if v.causality == "output"
                                   and v.type == "Real"]  # fmt: skip
        self._act = {n: self._vars[n[:-2] + "_activate"].valueReference for n in self.inputs}
        self._in_vr = {n: v.valueReference for n, v in self.inputs.items()}
        self._out_vr = [self._vars[n].valueReference for n in self.outputs]
        #: where :attr:`heat_energy_j` comes from: the FMU's meter, or sampled reaQHea_y
        self.energy_source = ENERGY_METER if self.info.has_meter and use_energy_meter else (
            f"reaQHea_y every {config.ENERGY_SAMPLE_S:g} s")  # fmt: skip
        self._q_vr = self._vars["reaQHea_y"].valueReference
        self._q_pos = self.outputs.index("reaQHea_y")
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
        self._closed = True  # until the instance is made (a failed constructor frees it)
        self._inst = _instantiate(self.path, md)
        # frees the instance and deletes its folder on close(), garbage collection or exit
        self._finalizer = weakref.finalize(self, self._inst.close)
        self._closed = False
        self._dir, self._fmu = self._inst.folder, self._inst.fmu
        self._initialized = False
        self._time = float("nan")
        # history: sample times, the outputs at each, the overrides applied from each on (one
        # fewer: the newest row's are not known until the next step)
        self._t_hist: list[float] = []
        self._out_hist: list[list[float]] = []
        self._in_hist: list[tuple[float, ...]] = []
        self._history_cache: pd.DataFrame | None = None
        self._states: list[Any] = self._inst.states  # freed with the instance
        self._series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._energy_j = 0.0
        self._grid: Forecast | None = None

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

    @property
    def heat_energy_j(self) -> float:
        """District-heating energy [J] up to now, from :attr:`energy_source`: the FMU's meter
        ``reaEHea_y`` when it has one (counted from the FMU's start time), else the trapezoidal
        integral of ``reaQHea_y`` sampled every ``config.ENERGY_SAMPLE_S`` since the reset, as
        BOPTEST's KPIs integrate it. NaN before :meth:`reset`. Differences are what count."""
        if not self._t_hist:
            return math.nan
        if self.energy_source == ENERGY_METER:
            return float(self._out_hist[-1][self.outputs.index(ENERGY_METER)])
        return self._energy_j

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
        values = self._read_values()
        self._t_hist, self._out_hist, self._in_hist = [self._time], [values], []
        self._history_cache = None
        self._energy_j = 0.0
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
        if self.energy_source == ENERGY_METER:
            self._fmu.doStep(currentCommunicationPoint=self._time,
                             communicationStepSize=self.step_s)  # fmt: skip
        else:
            self._energy_j += self._step_sampling_heat(float(self._out_hist[-1][self._q_pos]))
        self._time += self.step_s
        out = self._read_values()
        self._in_hist.append(applied)
        self._t_hist.append(self._time)
        self._out_hist.append(out)
        self._history_cache = None
        return dict(zip(self.outputs, out, strict=True))

    def _step_sampling_heat(self, q_start_w: float) -> float:
        """One communication step in sub-steps of at most ``config.ENERGY_SAMPLE_S``; returns
        the trapezoidal integral of ``reaQHea_y`` over them [J]."""
        n = max(1, math.ceil(self.step_s / config.ENERGY_SAMPLE_S - 1e-9))
        h = self.step_s / n
        q0, energy = q_start_w, 0.0
        for i in range(n):
            self._fmu.doStep(currentCommunicationPoint=self._time + i * h, communicationStepSize=h)
            q1 = float(self._fmu.getReal([self._q_vr])[0])
            energy += 0.5 * (q0 + q1) * h
            q0 = q1
        return energy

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
        forecast: the weather from the FMU's resources, interpolated linearly (our emulator's
        irradiation read :data:`RADIATION_SHIFT_S` late, as it simulates it), and the project's
        heating price (:func:`cpbo_lite.inputs.heating_price`; row k's price holds during
        step k, from t + k·step on).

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
        shift = RADIATION_SHIFT_S if self.info.ours else 0.0
        cols = {
            "TDryBul": np.interp(np.mod(t, config.YEAR_S), *self._point("TDryBul")),
            "HGloHor": np.interp(np.mod(t + shift, config.YEAR_S), *self._point("HGloHor")),
            "PriceDistrictHeatingPower": np.asarray(heating_price(t), dtype=float),
        }
        t = np.array(t, dtype=float)
        for v in (t, *cols.values()):
            v.setflags(write=False)
        return Forecast(t, cols)

    def _point(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(times [s], values) of forecast point ``name`` from the FMU's resource file holding
        it (:attr:`FMUInfo.forecast_files`), checked: increasing times, finite values in the
        point's plausible range (:data:`FORECAST_RANGES`)."""
        if name not in self._series:
            file = self.info.forecast_files[name]
            where = f"FMU {self.path}: forecast point {name} in {file}"
            try:
                df = pd.read_csv(self._dir / file, comment="#", usecols=["time", name])
                t, v = df["time"].to_numpy(float), df[name].to_numpy(float)
            except (OSError, ValueError) as e:
                raise FMUError(f"{where} cannot be read ({_first_line(e)})") from e
            lo, hi, unit = FORECAST_RANGES[name]
            if len(t) < 2 or not (np.isfinite(t).all() and np.all(np.diff(t) > 0)):
                raise FMUError(f"{where}: time must be finite and strictly increasing")
            if not (np.isfinite(v).all() and ((v >= lo) & (v <= hi)).all()):
                raise FMUError(
                    f"{where}: values in [{np.nanmin(v):.4g}, {np.nanmax(v):.4g}] outside "
                    f"[{lo:g}, {hi:g}] {unit} (BOPTEST's unit is {unit})"
                )
            self._series[name] = (t, v)
        return self._series[name]

    # ------------------------------------------------------------------------------------
    @property
    def can_save_state(self) -> bool:
        """Whether the FMU saves and restores its state (``canGetAndSetFMUstate``)."""
        return self.info.can_save_state

    def get_state(self) -> BuildingState:
        """Save the FMU state (``canGetAndSetFMUstate``), the time and the history length."""
        self._check_ready()
        if not self.can_save_state:
            raise FMUError(f"FMU {self.path}: cannot save its state (canGetAndSetFMUstate is "
                           "not true in its modelDescription.xml)")  # fmt: skip
        st = self._fmu.getFMUstate()
        self._states.append(st)
        return BuildingState(fmu_state=st, time=self._time, n_history=len(self._t_hist),
                             energy_j=self._energy_j)  # fmt: skip

    def set_state(self, state: BuildingState) -> None:
        """Restore a state from :meth:`get_state`; the history is cut back to that time."""
        self._check_ready()
        if not isinstance(state, BuildingState) or state.fmu_state not in self._states:
            raise ValueError("state must come from get_state() of this Building")
        if state.n_history > len(self._t_hist):
            raise ValueError("state is newer than this history (saved before a reset?)")
        self._fmu.setFMUstate(state.fmu_state)
        self._time = state.time
        self._energy_j = state.energy_j
        k = state.n_history
        self._t_hist, self._out_hist = self._t_hist[:k], self._out_hist[:k]
        self._in_hist = self._in_hist[: k - 1]
        self._history_cache = None

    @property
    def can_serialize_state(self) -> bool:
        """Whether the FMU can save its state as bytes (``canSerializeFMUstate``)."""
        return self.info.can_serialize_state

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
        self._energy_j = 0.0
        self._history_cache = None
        return dict(zip(self.outputs, values, strict=True))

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
            flags = (fmi2Boolean * len(on))(*on)
            self._act_flags[key] = flags
        self._fmu.fmi2SetBoolean(self._fmu.component, self._act_vr_c, len(flags), flags)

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


def open_building(spec: str = "fmu", fmu_path: str | Path | None = None) -> BuildingLike:
    """The building to simulate.

    Parameters
    ----------
    spec : ``"fmu"`` opens a :class:`Building` on ``fmu_path``, by default the FMU the
        project's runs use (:func:`cpbo_lite.config.fmu_path`: the one ``CPBO_FMU`` names,
        only read, else our emulator, built when missing); ``"module:callable"`` calls a
        factory of a stand-in with the same interface (tests use a small linear one).
    fmu_path : the FMU file for ``spec="fmu"`` (relative to the repository root unless
        absolute).
    """
    if spec == "fmu":
        if fmu_path is not None:
            return Building(config.resolve(fmu_path))
        return Building(config.fmu_path() if config.fmu_named() else ensure_fmu())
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


def building_record(
    spec: str = "fmu", building: Any = None, fmu_path: str | Path | None = None
) -> dict[str, Any]:
    """What a record (an ARX model file, a section of ``numbers.json``) says of the building a
    result came from: :meth:`FMUInfo.record` of the FMU (that of ``building`` when it is a
    :class:`Building`, else of ``fmu_path`` or :func:`cpbo_lite.config.fmu_path`, checked), or
    ``{"stand_in": spec}`` for a stand-in ``"module:callable"``."""
    if spec != "fmu":
        return {"stand_in": spec}
    info = getattr(building, "info", None)
    if not isinstance(info, FMUInfo):
        info = check_fmu(config.resolve(fmu_path) if fmu_path is not None else config.fmu_path())
    return info.record()


def record_key(record: Mapping[str, Any]) -> str | None:
    """What identifies the building of a :func:`building_record` record: the FMU's sha256 (its
    content, wherever the file is) or the stand-in's spec; None for an empty record."""
    if record.get("sha256"):
        return f"sha256:{record['sha256']}"
    return f"stand-in:{record['stand_in']}" if record.get("stand_in") else None


def same_building(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Whether two :func:`building_record` records name the same building."""
    return record_key(a) is not None and record_key(a) == record_key(b)


def record_label(record: Mapping[str, Any]) -> str:
    """A :func:`building_record` record for messages: ``FMU path (sha256 0123456789ab…)``."""
    if record.get("sha256"):
        kind = "our emulator, " if record.get("ours") else ""
        return f"FMU {record.get('path', '?')} ({kind}sha256 {str(record['sha256'])[:12]}…)"
    if record.get("stand_in"):
        return f"the stand-in {record['stand_in']}"
    return "an unrecorded building"
