"""The paper's constants, the run sizes and every path and environment variable, in one place.

Every notebook parameter and every settings dataclass defaults from here: Theta and its check
(:func:`check_theta`), the MPC's and the timeline's constants, the sizes of a full and a quick
run (:class:`RunSizes`, :func:`run_sizes`), and every path the artifact reads or writes, each
resolved when asked for (:func:`fmu_path`, :func:`emulator_fmu_path`, :func:`results_dir`,
:func:`figures_dir`, ...; a folder that cannot be used is one :class:`FolderError` naming
its variable); this module alone reads the ``CPBO_*`` environment variables. Every command
reports a user error in one line and Ctrl-C with exit code 130 (:func:`run_command`).
Units are in the names or the comments; temperatures are in degrees Celsius unless a name
ends in ``_k``. Sources: the paper (``cpbo_building_mpc.tex``, Sections 4-5) and BOPTEST's
test case facts (``../shared/docs/emulator-facts.md``).
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

#: Seconds per day and per control step.
DAY_S: int = 86_400
WEEK_S: int = 7 * DAY_S  # day 0 of the year is a Monday in this test case
STEP_S: int = 900  # paper, Sec. 4.1.2: "we sample measurements every 900 seconds"
STEPS_PER_DAY: int = DAY_S // STEP_S  # 96
YEAR_S: int = 365 * DAY_S

#: Kelvin offset.
T0_K: float = 273.15
#: Sampling of reaQHea_y when an FMU has no energy meter [s]: BOPTEST's KPIs integrate it
#: from 30 s samples (``cpbo_lite.building.Building.heat_energy_j``).
ENERGY_SAMPLE_S: float = 30.0

# --- Tuning parameter space Theta (paper, Sec. 4.2) -------------------------------------
# The paper's Theta. A run may be given other bounds: its tuner's ``PBOSettings.theta_bounds``
# is the run's one Theta, which the run hands to its MPC (:class:`cpbo_lite.mpc.EconomicMPC`'s
# ``theta_bounds``); both check theta with :func:`check_theta`.
THETA1_BOUNDS_EUR_PER_KWH: tuple[float, float] = (0.0889, 0.1019)  # price threshold
THETA2_BOUNDS_C: tuple[float, float] = (20.0, 26.0)  # daytime lower temperature bound
ThetaBounds = tuple[tuple[float, float], tuple[float, float]]
THETA_BOUNDS: ThetaBounds = (THETA1_BOUNDS_EUR_PER_KWH, THETA2_BOUNDS_C)
#: Tolerance of :func:`check_theta` at the bounds (absolute, in each parameter's unit).
THETA_TOLERANCE: float = 1e-12
#: Context z = the day's mean outdoor temperature (paper, Sec. 4.2).
CONTEXT_BOUNDS_C: tuple[float, float] = (-10.0, 10.0)


def check_theta_bounds(bounds: Any, name: str = "theta_bounds") -> ThetaBounds:
    """``bounds`` as ((theta1_lo, theta1_hi), (theta2_lo, theta2_hi)) floats, finite with
    lower < upper, else a ValueError naming ``name``."""
    try:
        (lo1, hi1), (lo2, hi2) = ((float(a), float(b)) for a, b in bounds)
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"{name} must be ((theta1_lo, theta1_hi), (theta2_lo, theta2_hi)), got {bounds!r}"
        ) from e
    for i, (lo, hi) in enumerate(((lo1, hi1), (lo2, hi2)), start=1):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"{name}[{i - 1}] (theta{i}) must be finite with lower < upper, "
                             f"got {(lo, hi)}")  # fmt: skip
    return (lo1, hi1), (lo2, hi2)


def check_theta(
    theta: Sequence[float], bounds: ThetaBounds | None = THETA_BOUNDS, *, name: str = "theta"
) -> tuple[float, float]:
    """theta = (theta1 [EUR/kWh], theta2 [degC]) as floats if it lies in ``bounds`` (Theta,
    within :data:`THETA_TOLERANCE`), else a ValueError naming ``name`` and the bounds.

    ``bounds=None`` checks only that theta is two finite numbers: the lower-bound rule
    (:mod:`cpbo_lite.schedule`) holds for any theta; Theta, the range a tuner proposes from
    and the MPC accepts, is theirs to check."""
    try:
        t1, t2 = (float(v) for v in theta)
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"{name} must be two numbers (theta1 [EUR/kWh], theta2 [degC]), got {theta!r}"
        ) from e
    if bounds is None:
        if not (math.isfinite(t1) and math.isfinite(t2)):
            raise ValueError(f"{name} must be finite, got {(t1, t2)}")
        return t1, t2
    (lo1, hi1), (lo2, hi2) = bounds
    tol = THETA_TOLERANCE
    if not (math.isfinite(t1) and lo1 - tol <= t1 <= hi1 + tol):
        raise ValueError(f"{name}: theta1 (price threshold) must be in Theta's [{lo1}, {hi1}] "
                         f"EUR/kWh, got {t1}")  # fmt: skip
    if not (math.isfinite(t2) and lo2 - tol <= t2 <= hi2 + tol):
        raise ValueError(f"{name}: theta2 (daytime lower bound) must be in Theta's [{lo2}, "
                         f"{hi2}] degC, got {t2}")  # fmt: skip
    return t1, t2


# --- Economic MPC (paper, Sec. 4.1.2) ---------------------------------------------------
MPC_HORIZON: int = 64  # N, 16 h at 900 s
SLACK_WEIGHT: float = 1000.0  # weight of the soft-constraint slack
UPPER_BOUND_C: float = 26.0  # y <= 26 + eps, always
NIGHT_LOWER_BOUND_C: float = 15.0  # y >= 15 - eps at night
HIGH_PRICE_LOWER_BOUND_C: float = 20.0  # daytime lower bound when p > theta1
DAYTIME_START_H: float = 7.0  # daytime 07:00-19:00 (the occupied hours of a day;
DAYTIME_END_H: float = 19.0  # cpbo_lite.schedule)

# --- Protocol: on which days the occupant is present ------------------------------------
# The paper scores "daytime hours when the occupant is present" and applies theta's bounds
# "during daytime" without saying which days. BOPTEST's comfort bounds for this test case
# answer it: occupied on weekdays 07:00-19:00 only (emulator facts; day 0 is a Monday).
#   "occupied" (default): the MPC applies theta's daytime bounds in those hours only and the
#       unoccupied 15 C bound at all other times, weekends included; the occupant answers on
#       occupied days only, comparing each with the previous occupied day (Monday with
#       Friday), and the tuner proposes for occupied days only.
#   "everyday": daytime 07:00-19:00 on every day, weekends included (the former protocol).
# The building runs and costs count on every calendar day under both. A run holds it once
# (``RunConfig.protocol``) and hands it to its MPC; the one rule that reads it is
# :func:`cpbo_lite.schedule.occupied_mask`.
PROTOCOLS: tuple[str, ...] = ("occupied", "everyday")
DEFAULT_PROTOCOL: str = "occupied"

# --- The baseline's zone setpoint (emulator facts: BOPTEST's own schedule) ----------------
# BOPTEST's baseline controller heats to 22 C on Monday 03:00-19:00 and Tuesday-Friday
# 05:00-19:00 (a 2 h pre-heat before the 07:00 occupancy, 4 h after a weekend) and sets back
# to 19 C at all other times, weekends included. Under the "everyday" protocol a fair
# baseline heats the weekends the occupant is now scored on: its setpoint override
# (oveTZonSet_u) follows the Tuesday-Friday schedule on Saturdays and Sundays too
# (:func:`cpbo_lite.schedule.baseline_setpoint_c`).
BASELINE_OCCUPIED_SETPOINT_C: float = 22.0
BASELINE_SETBACK_SETPOINT_C: float = 19.0
BASELINE_PREHEAT_START_H: float = 5.0  # Tuesday-Friday: 2 h before the 07:00 occupancy


def check_protocol(protocol: Any, name: str = "protocol") -> str:
    """``protocol`` if it is one of :data:`PROTOCOLS`, else a ValueError naming ``name``."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"{name} must be one of {PROTOCOLS}, got {protocol!r}")
    return str(protocol)


# --- ARX model (paper, Sec. 4.1.1) ------------------------------------------------------
N_ARX: int = 10  # model order
ARX_INPUTS: tuple[str, ...] = ("oveValRad_u", "TDryBul", "HGloHor")  # valve, T_out, GHI

# --- Timeline, in days of the year (day 0 is Monday 00:00) ------------------------------
WARMUP_START_DAY: int = 28  # BOPTEST reference runs start here, 20 C everywhere
EXCITATION_START_DAY: int = 35  # one week of randomised bang-bang (training data)
EXCITATION_END_DAY: int = 42  # then two weeks under the baseline controller (test data)
TEST_END_DAY: int = 56
TUNING_START_DAY: int = 42  # 60 days of daily tuning
TUNING_DAYS: int = 60
FIG3_START_DAY: int = 43  # the week shown in Fig. 3
FIG3_DAYS: int = 7

# --- The sweep of Sec. 5 --------------------------------------------------------------------
N_SEEDS: int = 8  # seeds per tuner and occupant (paper, Sec. 5.2: eight)
PBO_GRID_SIZE: int = 20  # grid points per theta axis of Algorithm 1's search (20 x 20)
#: The reference policies' scan of a constant theta2 at theta1 = max Theta1 [degC]: the best
#: constant theta in hindsight is the best of these (:func:`cpbo_lite.tuning.reference_configs`).
REFERENCE_THETA2_C: tuple[float, ...] = (20.0, 21.0, 22.0, 23.0, 24.0, 25.0, 26.0)
#: Ridge weights notebook 01 selects the ARX's lambda from (:func:`cpbo_lite.arx.fit_arx`).
ARX_RIDGE_GRID: tuple[float, ...] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1, 3e-1, 1.0)


@dataclass(frozen=True, kw_only=True)
class RunSizes:
    """The sizes of a pipeline run: the paper's (full) or the CI-sized quick one.

    Every notebook's ``parameters`` cell defaults to these (``run_sizes(QUICK)``), and so do
    the tests of the quick notebooks.

    Attributes
    ----------
    quick : whether this is the quick run.
    sysid_warmup_start_day, excitation_start_day, excitation_end_day, sysid_test_end_day :
        notebook 01's baseline warm-up from, excitation week (training data), and baseline
        test data up to [day of year].
    week_start_day, week_days, week_warmup_start_day : notebook 02's closed-loop span and
        the start of its baseline warm-up [day of year, days, day of year].
    tuning_start_day, n_days, n_seeds, grid_size : notebooks 03-05's sweep: first tuning
        day, tuning days T, seeds per tuner and occupant, grid points per theta axis.
    reference_theta2_c : the constant theta2 values [degC] the reference policies scan.
    arx_model : notebook 01's ARX model file that notebooks 02-05 read.
    toy_n_seeds, toy_n_days : notebook 00's comparison of contextual and static PBO on the
        toy problem: seeds per tuner, days T per run (full run: 150, enough for contextual
        PBO's last quarter to fall below the best fixed theta's regret; a run's cost grows
        about as T^2.5).
    toy_settings_n_seeds, toy_settings_n_days : notebook 00's runs per setting of B, beta0
        and the lengthscale: seeds, days per run.
    """

    quick: bool
    sysid_warmup_start_day: int
    excitation_start_day: int = EXCITATION_START_DAY
    excitation_end_day: int = EXCITATION_END_DAY
    sysid_test_end_day: int
    week_start_day: int = FIG3_START_DAY
    week_days: int
    week_warmup_start_day: int
    tuning_start_day: int = TUNING_START_DAY
    n_days: int
    n_seeds: int
    grid_size: int
    reference_theta2_c: tuple[float, ...] = REFERENCE_THETA2_C
    arx_model: str
    toy_n_seeds: int
    toy_n_days: int
    toy_settings_n_seeds: int
    toy_settings_n_days: int


#: The paper's run (``make reproduce``).
FULL: RunSizes = RunSizes(
    quick=False, sysid_warmup_start_day=WARMUP_START_DAY, sysid_test_end_day=TEST_END_DAY,
    week_days=FIG3_DAYS, week_warmup_start_day=WARMUP_START_DAY, n_days=TUNING_DAYS,
    n_seeds=N_SEEDS, grid_size=PBO_GRID_SIZE, arx_model="data/arx_model.json",
    toy_n_seeds=5, toy_n_days=150, toy_settings_n_seeds=2, toy_settings_n_days=40,
)  # fmt: skip
#: The CI-sized run (``make quick``): the same excitation week after a shorter warm-up, a
#: three-day test span, one closed-loop day, seven tuning days (Monday to Sunday, so that a
#: weekend's unoccupied days are in it), two seeds, an 8 x 8 grid, three constant theta2 of
#: the reference policies; the toy problem's
#: comparison on three seeds of 30 days, its settings on one seed of 20 days.
QUICK: RunSizes = RunSizes(
    quick=True, sysid_warmup_start_day=33, sysid_test_end_day=45, week_days=1,
    week_warmup_start_day=FIG3_START_DAY - 2, n_days=7, n_seeds=2, grid_size=8,
    reference_theta2_c=(20.0, 23.0, 26.0), arx_model="data/arx_model_quick.json",
    toy_n_seeds=3, toy_n_days=30, toy_settings_n_seeds=1, toy_settings_n_days=20,
)  # fmt: skip


def run_sizes(quick: bool) -> RunSizes:
    """:data:`QUICK` or :data:`FULL`. With ``$CPBO_FIGURES_DIR`` set, the quick run's ARX
    model is in its figures folder (:func:`figures_dir`), so that quick runs into different
    folders share no model (the full run's, ``data/arx_model.json``, is committed)."""
    if quick and env_path(ENV_FIGURES_DIR) is not None:
        return replace(QUICK, arx_model=str(figures_dir(True) / Path(QUICK.arx_model).name))
    return QUICK if quick else FULL


# --- Heating price (emulator facts): Nord Pool DK1, 12 Feb 2019, hours 00-23 ------------
DK1_PRICE_SHAPE_EUR_PER_KWH: tuple[float, ...] = (
    0.03729, 0.03280, 0.02971, 0.03100, 0.03608, 0.04002, 0.04644, 0.05519,
    0.05491, 0.05733, 0.05566, 0.05093, 0.05002, 0.04959, 0.04998, 0.04998,
    0.05031, 0.05408, 0.05761, 0.04998, 0.04596, 0.04160, 0.04396, 0.04151,
)  # fmt: skip


# --- Paths and environment variables ----------------------------------------------------
# Every CPBO_* environment variable the artifact reads is read here, when a path is asked
# for (never frozen at import). Relative paths, in the settings below or in a variable,
# resolve against the repository root, never the working directory (a notebook's is
# notebooks/).

#: The FMU the runs use (default: our emulator at ``Paths.emulator_fmu``), e.g. BOPTEST's own
#: ``wrapped.fmu`` of this test case.
ENV_FMU: str = "CPBO_FMU"
#: The weather file (``.mos`` or ``.epw``) and BOPTEST's occupancy and internal-gains series
#: (:data:`WEATHER`, :data:`OCCUPANCY`).
ENV_WEATHER_FILE: str = "CPBO_WEATHER_FILE"
ENV_OCCUPANCY_FILE: str = "CPBO_OCCUPANCY_FILE"
#: The folder whose ``weather/`` and ``occupancy/`` cache downloaded input files (default
#: ``data/``).
ENV_DATA_DIR: str = "CPBO_DATA_DIR"
#: The results folder of the closed-loop runs (default ``data/results/``).
ENV_RESULTS_DIR: str = "CPBO_RESULTS_DIR"
#: The folder full runs write figures and numbers to (default ``figures/``; quick runs use
#: its ``quick/`` subfolder).
ENV_FIGURES_DIR: str = "CPBO_FIGURES_DIR"
#: The project's shared folder: paper, BOPTEST reference trajectories (default ``../shared``).
ENV_SHARED_DIR: str = "CPBO_SHARED_DIR"
#: Where sweeps run (:mod:`cpbo_lite.dispatch`): unset (or ``process``) = this machine's
#: process pool, ``local`` = a Dask cluster started on this machine for each sweep, else the
#: address of a running Dask scheduler (``tcp://host:8786``); see :func:`dask_backend`.
ENV_DASK: str = "CPBO_DASK"
#: When set, the file to which every sweep (:func:`cpbo_lite.dispatch.map_as_completed`)
#: appends a line as it ends; the pipeline names one for each notebook's kernel
#: (:func:`sweep_log_named`) to time the sweeps inside it.
ENV_SWEEP_LOG: str = "CPBO_SWEEP_LOG"


@dataclass(frozen=True, kw_only=True)
class Paths:
    """Where the artifact reads and writes, relative to the repository root (the ARX model
    files of the full and quick runs are :attr:`RunSizes.arx_model`)."""

    #: Where the project builds its own emulator FMU (``make fmu``).
    emulator_fmu: str = "data/fmu/singlezone_commercial_hydronic.fmu"
    results: str = "data/results"
    inputs_cache: str = "data"
    figures: str = "figures"
    #: Build products of a run: executed notebooks, the site.
    build: str = "build"


PATHS: Paths = Paths()


def repo_root() -> Path:
    """The repository root (the folder holding ``pyproject.toml``)."""
    return Path(__file__).resolve().parent.parent


def resolve(path: str | Path) -> Path:
    """``path`` as an absolute path: relative paths resolve against the repository root."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else repo_root() / p


def env_path(name: str) -> Path | None:
    """The path in environment variable ``name`` (resolved), or None when it is unset or
    empty. ``name`` is one of the ``ENV_*`` names above."""
    value = os.environ.get(name, "")
    return resolve(value) if value else None


def emulator_fmu_path() -> Path:
    """Where the project builds its own emulator FMU (never the FMU named by ``CPBO_FMU``)."""
    return resolve(PATHS.emulator_fmu)


def fmu_path() -> Path:
    """The FMU the runs use: ``$CPBO_FMU`` if set, else our emulator."""
    return env_path(ENV_FMU) or emulator_fmu_path()


def fmu_named() -> bool:
    """Whether the user named the FMU (``$CPBO_FMU`` is set): that file is only ever read, and
    our emulator is built only when it is the FMU used (this is False)."""
    return env_path(ENV_FMU) is not None


class FolderError(ValueError):
    """A folder the artifact writes to cannot be used: the message names the folder, the
    variable that named it (or that it is the default) and what to do."""


def named_by(env: str) -> str:
    """How an error names where a path came from: ``$ENV`` when set, else the default, with
    the variable that chooses another."""
    return f"${env}" if env_path(env) is not None else f"the default (set ${env} for another)"


def checked_folder(path: Path, env: str, *, create: bool = False) -> Path:
    """``path``, the folder ``$env`` (or its default) names, when it is usable: not a file
    and, with ``create``, made (with its parents) and writable. Else a :class:`FolderError`
    naming the path, the variable and what to do."""
    what = f"{path} ({named_by(env)})"
    if path.exists() and not path.is_dir():
        raise FolderError(f"{what} is a file, not a folder: name a folder in ${env}")
    if create:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise FolderError(f"{what} cannot be created ({e.strerror or e}): name a "
                              f"folder you may write in ${env}") from None  # fmt: skip
        if not os.access(path, os.W_OK | os.X_OK):
            raise FolderError(f"{what} is not writable: make it writable or name another "
                              f"folder in ${env}")  # fmt: skip
    return path


def results_dir() -> Path:
    """The results folder of the closed-loop runs: ``$CPBO_RESULTS_DIR``, else
    ``data/results/``; a :class:`FolderError` naming the variable when it is a file."""
    return checked_folder(env_path(ENV_RESULTS_DIR) or resolve(PATHS.results), ENV_RESULTS_DIR)


def figures_dir(quick: bool = False, *, create: bool = False) -> Path:
    """Where figures and numbers go: ``$CPBO_FIGURES_DIR`` (else ``figures/``) for full runs,
    its ``quick/`` subfolder for quick runs (which never overwrite the full run's). With
    ``create`` it is made, for writing. A :class:`FolderError` naming the variable when it
    (or ``quick/`` in it) is a file, cannot be made or is not writable."""
    base = checked_folder(env_path(ENV_FIGURES_DIR) or resolve(PATHS.figures), ENV_FIGURES_DIR,
                          create=create)  # fmt: skip
    return checked_folder(base / "quick", ENV_FIGURES_DIR, create=create) if quick else base


#: The exit code of a command stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED: int = 130


def error_line(e: BaseException) -> str:
    """An error as the one line a command prints for it: its message (an ``OSError``'s names
    its path) on one line, without the traceback."""
    return " ".join(str(e).split()) or type(e).__name__


def run_command(prog: str, body: Callable[[], int | None],
                errors: tuple[type[BaseException], ...] = ()) -> int:  # fmt: skip
    """Run a command's ``body`` as every entry point does: a user error (a ``ValueError``:
    a bad setting, input file or folder, an ``OSError`` on a path, or one of ``errors``)
    is one line ``[prog] error: ...`` on stderr and exit code 1, never a traceback; Ctrl-C
    is ``[prog] interrupted`` (the message of the ``KeyboardInterrupt``, e.g. how many runs
    a sweep stored) and :data:`EXIT_INTERRUPTED`. Returns the exit code (``body``'s, 0 for
    None)."""
    try:
        return body() or 0
    except KeyboardInterrupt as e:
        print(f"[{prog}] {error_line(e) if str(e) else 'interrupted'}", file=sys.stderr,
              flush=True)  # fmt: skip
        return EXIT_INTERRUPTED
    except (ValueError, OSError, *errors) as e:
        print(f"[{prog}] error: {error_line(e)}", file=sys.stderr, flush=True)
        return 1


def build_dir(root: Path | None = None) -> Path:
    """Where build products go (``build/`` of the repository, or of ``root``): a run's
    products (:func:`run_build_dir`)."""
    return (root or repo_root()) / PATHS.build


def run_build_dir(root: Path | None = None) -> Path:
    """Where a run's executed notebooks and site go: :func:`build_dir`, or, with
    ``$CPBO_FIGURES_DIR`` set, its ``build/`` subfolder, so that runs into different figures
    folders share none of them."""
    base = env_path(ENV_FIGURES_DIR)
    return build_dir(root) if base is None else base / PATHS.build


def executed_dir(quick: bool, root: Path | None = None) -> Path:
    """Where the pipeline writes the executed notebooks of a full (``build/notebooks``) or
    quick (``build/notebooks-quick``) run (in :func:`run_build_dir`)."""
    return run_build_dir(root) / ("notebooks-quick" if quick else "notebooks")


def site_dir(quick: bool) -> Path:
    """Where the site of a full (``build/site``) or quick (``build/site-quick``) run goes (in
    :func:`run_build_dir`)."""
    return run_build_dir() / ("site-quick" if quick else "site")


def shared_dir() -> Path:
    """The project's shared folder (paper, BOPTEST's reference trajectories, weather):
    ``$CPBO_SHARED_DIR``, else ``../shared`` next to the repository."""
    return env_path(ENV_SHARED_DIR) or repo_root().parent / "shared"


# --- Input files (emulator facts): BOPTEST's, pinned by sha256, never committed -----------
BOPTEST_COMMIT: str = "c7c7f8187afa595215a5eb4f69f00799c5e848e0"


@dataclass(frozen=True, kw_only=True)
class InputFile:
    """An input file the artifact reads but never commits: BOPTEST's copy of this test case at
    :data:`BOPTEST_COMMIT`, pinned by its sha256, found by
    :func:`cpbo_lite.inputs.resolve_input` (a path, the variable ``env``, the cache, the
    download from :attr:`url`)."""

    #: "weather" or "occupancy": the cache's subfolder and the word messages use.
    kind: str
    file_name: str
    sha256: str
    #: The environment variable naming a copy to use instead.
    env: str

    @property
    def url(self) -> str:
        """BOPTEST's copy at :data:`BOPTEST_COMMIT`."""
        return ("https://raw.githubusercontent.com/ibpsa/project1-boptest/"
                f"{BOPTEST_COMMIT}/testcases/singlezone_commercial_hydronic/models/Resources/"
                f"{self.file_name}")  # fmt: skip

    def cache_path(self) -> Path:
        """Where a downloaded copy is cached: ``$CPBO_DATA_DIR/<kind>/``, else
        ``data/<kind>/``."""
        return (env_path(ENV_DATA_DIR) or resolve(PATHS.inputs_cache)) / self.kind / self.file_name


#: The Copenhagen IWEC weather of the test case.
WEATHER: InputFile = InputFile(
    kind="weather", file_name="DNK_Copenhagen.061800_IWEC.mos", env=ENV_WEATHER_FILE,
    sha256="20ad8be854c36438a991f6e75d4bc106a694193b8611787f7fa38f83b44237c8",
)  # fmt: skip
#: BOPTEST's measured full-year occupancy and internal gains of the test case (900 s): the
#: building's occupants. The sha256 is that of the project's shared copy
#: (``../shared/reference/boptest_occupancy_internalgains.csv``).
OCCUPANCY: InputFile = InputFile(
    kind="occupancy", file_name="occupancy_internalgains.csv", env=ENV_OCCUPANCY_FILE,
    sha256="43f6bc316a8e54275378f88fa1f27f840a254a5e7cb342175b9cdd05b21d6c95",
)  # fmt: skip


# --- Where sweeps run (cpbo_lite.dispatch) ----------------------------------------------
#: The backend of today's sweeps: a pool of worker processes on this machine.
BACKEND_PROCESS: str = "process"
#: A Dask cluster started on this machine for one sweep (:class:`distributed.LocalCluster`).
BACKEND_LOCAL: str = "local"
#: The schemes of a Dask scheduler's address that a backend may name.
DASK_SCHEMES: tuple[str, ...] = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_backend(value: str | None, name: str = ENV_DASK) -> str:
    """Where a sweep runs, checked: ``"process"`` (for None, an empty string or
    ``"process"``: the local process pool), ``"local"`` (a local Dask cluster) or the address
    of a Dask scheduler (``scheme://host:port`` with a scheme of :data:`DASK_SCHEMES`, or
    ``host:port``, taken as tcp). Anything else is a ValueError naming ``name`` (the
    variable or option it came from) and what is allowed."""
    v = "" if value is None else str(value).strip()
    if v in ("", BACKEND_PROCESS):
        return BACKEND_PROCESS
    if v == BACKEND_LOCAL:
        return v
    scheme, sep, rest = v.partition("://")
    if sep and scheme in DASK_SCHEMES and rest and not any(c.isspace() for c in rest):
        return v
    host, _, port = v.rpartition(":")
    if host and port.isdigit() and 0 < int(port) < 65536 and "/" not in host and " " not in host:
        return f"tcp://{v}"
    raise ValueError(
        f"{name} must be unset or 'process' (this machine's process pool), 'local' (a Dask "
        f"cluster started on this machine) or a Dask scheduler's address such as "
        f"tcp://host:8786 (schemes {', '.join(DASK_SCHEMES)}), got {value!r}"
    )


def dask_backend() -> str:
    """Where sweeps run: ``$CPBO_DASK`` checked by :func:`check_backend` (unset =
    ``"process"``, the local process pool)."""
    return check_backend(os.environ.get(ENV_DASK), ENV_DASK)


@contextlib.contextmanager
def sweep_log_named(path: Path) -> Iterator[None]:
    """``$CPBO_SWEEP_LOG`` set to ``path`` meanwhile (the processes started meanwhile, e.g.
    a notebook's kernel, inherit it); restored afterwards."""
    saved = os.environ.get(ENV_SWEEP_LOG)
    os.environ[ENV_SWEEP_LOG] = str(path)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(ENV_SWEEP_LOG, None)
        else:
            os.environ[ENV_SWEEP_LOG] = saved


def set_dask_backend(value: str | None, name: str = ENV_DASK) -> str:
    """Check ``value`` (:func:`check_backend`, errors naming ``name``, e.g. ``--dask``) and
    put it in ``$CPBO_DASK`` of this process, so that the processes it starts (the pipeline's
    notebook kernels) run their sweeps there too; None or ``"process"`` unsets it. Returns
    the checked backend."""
    backend = check_backend(value, name)
    if backend == BACKEND_PROCESS:
        os.environ.pop(ENV_DASK, None)
    else:
        os.environ[ENV_DASK] = backend
    return backend
