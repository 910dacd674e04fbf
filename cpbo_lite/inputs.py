"""Input data of the test case: weather, heating price, occupancy and internal gains, and the
forecasts served from them (:class:`ForecastServer`).

Everything is indexed by ``time`` in seconds of the year (day 0 is Monday 00:00, as in
BOPTEST's ``singlezone_commercial_hydronic``) and uses BOPTEST's column names and SI units.
The weather file and BOPTEST's measured occupancy and internal gains are never committed:
:func:`resolve_input` finds each (:data:`cpbo_lite.config.WEATHER`,
:data:`cpbo_lite.config.OCCUPANCY`) by path, environment variable, cache or pinned download.
"""

from __future__ import annotations

import os
import re
import tempfile
import urllib.request
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from . import config
from .files import file_sha256

#: Every weather column we read, by its BOPTEST name: its column in the Modelica weather table
#: (1-based column of the ``.mos`` file; source: the ``#C..`` header lines of the IWEC file)
#: and its physical range (lower, upper, unit, what) in the units of the file (the same in
#: ``.mos`` and ``.epw`` files; :func:`_to_si` converts them to BOPTEST's). Every column the
#: FMU or a forecast reads is checked; the limits follow the EPW data dictionary (pressure,
#: temperatures, wind speed) and physics (irradiation cannot exceed the solar constant,
#: ~1361 W/m2, over an hour; a sky at 70 degC radiates under 800 W/m2 of infrared), so the
#: files' missing-value codes (99.9, 999999, 9999, a ceiling height of 88888 or 99999, ...)
#: are rejected as well. Radiation is an hour's sum [Wh/m2], i.e. its mean [W/m2].
WEATHER_FIELDS: dict[str, tuple[int, float, float, str, str]] = {
    "TDryBul": (2, -70.0, 70.0, "degC", "dry-bulb temperature"),
    "TDewPoi": (3, -70.0, 70.0, "degC", "dew-point temperature"),
    "relHum": (4, 0.0, 100.0, "%", "relative humidity"),
    "pAtm": (5, 31_000.0, 120_000.0, "Pa", "station pressure"),
    "HHorIR": (8, 0.0, 1000.0, "Wh/m2", "horizontal infrared radiation"),
    "HGloHor": (9, 0.0, 1500.0, "Wh/m2", "global horizontal radiation"),
    "HDirNor": (10, 0.0, 1500.0, "Wh/m2", "direct normal radiation"),
    "HDifHor": (11, 0.0, 1500.0, "Wh/m2", "diffuse horizontal radiation"),
    "winDir": (16, 0.0, 360.0, "deg", "wind direction"),
    "winSpe": (17, 0.0, 40.0, "m/s", "wind speed"),
    "nTot": (18, 0.0, 10.0, "tenths", "total sky cover"),
    "nOpa": (19, 0.0, 10.0, "tenths", "opaque sky cover"),
    "ceiHei": (21, 0.0, 77_777.0, "m", "ceiling height (77777: unlimited)"),
}
_MOS_COLUMNS: dict[str, int] = {name: f[0] for name, f in WEATHER_FIELDS.items()}
#: EPW data columns (0-based) of the same quantities (EnergyPlus weather file format): the
#: ``.mos`` table holds the EPW's data fields from the dry bulb on after one time column, so
#: 1-based ``.mos`` column c is 0-based EPW field c + 4.
_EPW_COLUMNS: dict[str, int] = {name: col + 4 for name, col in _MOS_COLUMNS.items()}
WEATHER_COLUMNS: tuple[str, ...] = tuple(WEATHER_FIELDS)
HOURS_PER_YEAR: int = 8760
#: Fields of every data line of an EPW file (EnergyPlus weather file format).
EPW_FIELDS: int = 35

#: BOPTEST's occupancy and internal-gain columns (count [1]; convective, radiant, latent [W]),
#: in the order the FMU's ``resources/occupancy.csv`` holds them.
OCCUPANCY_COLUMNS: tuple[str, ...] = (
    "Occupancy[1]", "InternalGainsCon[1]", "InternalGainsRad[1]", "InternalGainsLat[1]",
)  # fmt: skip
#: Plausibility limits of the occupancy file (emulator facts: at most 1204 occupants in the
#: year, 96 W each, peak gains about 116 kW): generous, to catch a garbled file only.
OCCUPANCY_MAX_COUNT: float = 10_000.0
INTERNAL_GAINS_MAX_W: float = 2.0e6
#: Days past the end of the year that the FMU's resource tables and a precomputed forecast
#: grid cover (a forecast may look beyond the year's last step; prices, weather and
#: occupancy wrap as BOPTEST's).
EXTRA_DAYS: int = 2


class WeatherFileError(ValueError):
    """A weather file is missing, truncated, garbled or fails its checksum."""


class OccupancyFileError(ValueError):
    """An occupancy file is missing, truncated, garbled or fails its checksum."""


class InputFileWarning(UserWarning):
    """An input file in use is not the pinned one (its sha256 differs)."""


#: The error of each kind of input file (:attr:`cpbo_lite.config.InputFile.kind`).
_ERRORS: dict[str, type[ValueError]] = {"weather": WeatherFileError,
                                        "occupancy": OccupancyFileError}  # fmt: skip


# --------------------------------------------------------------------------------------
# input files: found, downloaded and verified
# --------------------------------------------------------------------------------------
def _is_pinned(path: Path, spec: config.InputFile) -> bool:
    return path.is_file() and file_sha256(path) == spec.sha256


def download_input(
    spec: config.InputFile,
    url: str | None = None,
    dest: str | Path | None = None,
    *,
    timeout_s: float = 60.0,
) -> Path:
    """Download the pinned input file ``spec`` (:data:`cpbo_lite.config.WEATHER` or
    :data:`cpbo_lite.config.OCCUPANCY`) from ``url`` (default BOPTEST's, ``spec.url``) to
    ``dest`` (default its cache, ``spec.cache_path()``) and verify its sha256.

    The file is written to a temporary name and moved into place only when its checksum
    matches, so a failed or corrupted download leaves nothing in the cache. A file already at
    ``dest`` with the right checksum is kept and nothing is downloaded. Errors (the kind's
    error, e.g. :class:`WeatherFileError`) say how to provide the file instead.
    """
    url = spec.url if url is None else url
    dest = spec.cache_path() if dest is None else Path(dest)
    error = _ERRORS[spec.kind]
    if _is_pinned(dest, spec):
        return dest
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, suffix=".part")
    try:
        with os.fdopen(fd, "wb") as out, urllib.request.urlopen(url, timeout=timeout_s) as r:
            while chunk := r.read(1 << 20):
                out.write(chunk)
        got = file_sha256(tmp)
        if got != spec.sha256:
            raise error(
                f"downloaded {spec.kind} file from {url} has sha256 {got}, expected "
                f"{spec.sha256}; nothing was cached"
            )
        os.replace(tmp, dest)
    except OSError as e:
        raise error(
            f"could not download the {spec.kind} file from {url}: {e}. Provide it with "
            f"{spec.env}=/path/to/{dest.name} or copy it to {dest}"
        ) from e
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return dest


def input_info(path: str | Path, spec: config.InputFile) -> dict[str, object]:
    """What a run records of an input file: path, sha256, and whether it is the pinned file
    ``spec``."""
    sha = file_sha256(path)
    return {"path": str(path), "sha256": sha, "pinned": sha == spec.sha256}


def resolve_input(
    spec: config.InputFile, path: str | Path | None = None, *, download: bool = True
) -> Path:
    """Find the input file ``spec``: ``path``, else the file its environment variable names
    (``spec.env``, e.g. ``CPBO_WEATHER_FILE``), else its cache when that holds the pinned file,
    else the pinned download (:func:`download_input`, unless ``download`` is False); else the
    kind's error saying how to provide one.

    A file given by path or by the variable must be a file; one whose sha256 is not the
    pinned one is used with an :class:`InputFileWarning` (the pipeline records its hash,
    :func:`input_info`).
    """
    error = _ERRORS[spec.kind]
    if path is not None:
        p, label = Path(path), f"{spec.kind} file {path}"
    elif (env := config.env_path(spec.env)) is not None:
        p, label = env, f"{spec.env}={env}"
    else:
        cached = spec.cache_path()
        if download:
            return download_input(spec, dest=cached)  # the cache, when it is the pinned file
        if _is_pinned(cached, spec):
            return cached
        raise error(
            f"no {spec.kind} file: pass a path, set {spec.env}, or place {spec.file_name} in "
            f"{cached.parent}"
        )
    if p.is_dir():
        raise error(f"{label} is a folder, not a {spec.kind} file")
    if not p.is_file():
        raise error(f"{label} does not exist")
    sha = file_sha256(p)
    if sha != spec.sha256:
        warnings.warn(
            f"{label} has sha256 {sha}, not the pinned {spec.sha256} ({spec.file_name}); it is "
            "used, and results will differ from the paper's",
            InputFileWarning,
            stacklevel=2,
        )
    return p


# --------------------------------------------------------------------------------------
# weather
# --------------------------------------------------------------------------------------
def _to_si(raw: pd.DataFrame) -> pd.DataFrame:
    """Convert weather columns from file units (C, %, Wh/m2, tenths) to BOPTEST's SI units."""
    df = raw.astype(float).copy()
    df["TDryBul"] += config.T0_K
    df["TDewPoi"] += config.T0_K
    df["relHum"] /= 100.0
    df["nTot"] /= 10.0
    df["nOpa"] /= 10.0
    df["winDir"] = np.deg2rad(df["winDir"])
    return df[list(WEATHER_COLUMNS)]


def _weather_frame(
    text: pd.DataFrame, columns: dict[str, int], lines: list[int], time_s: np.ndarray, path: Path
) -> pd.DataFrame:
    """The weather of a table of strings (``columns``: the 0-based column in ``text`` of each
    name; ``lines``: each row's line in the file) in BOPTEST's SI units (:func:`_to_si`),
    indexed by ``time_s`` [s], checked: a value that is not a number or out of its physical
    range (:data:`WEATHER_FIELDS`) raises :class:`WeatherFileError` with the file, line,
    1-based column and range; so does a table that is not a full hourly year."""
    out = {}
    for name, col in columns.items():
        _, lo, hi, unit, what = WEATHER_FIELDS[name]
        v = pd.to_numeric(text[col], errors="coerce").to_numpy(dtype=float)
        bad = ~((v >= lo) & (v <= hi))  # NaN (not a number) is bad too
        if bad.any():
            k = int(np.argmax(bad))
            where = f"weather file {path}, line {lines[k]}, column {col + 1} ({name}, {what})"
            if np.isnan(v[k]):
                raise WeatherFileError(f"{where}: non-numeric value {text[col].iloc[k]!r}")
            raise WeatherFileError(
                f"{where}: {text[col].iloc[k]} {unit} is outside the physical range "
                f"[{lo:g}, {hi:g}] {unit}"
            )
        out[name] = v
    df = _to_si(pd.DataFrame(out, index=pd.Index(time_s, name="time")))
    if len(df) != HOURS_PER_YEAR:
        raise WeatherFileError(
            f"weather file {path} has {len(df)} data rows, expected {HOURS_PER_YEAR} "
            "(one year, hourly): truncated?"
        )
    if not np.all(np.diff(df.index.to_numpy()) > 0):
        raise WeatherFileError(f"weather file {path}: time is not strictly increasing")
    return df


_MOS_HEADER = re.compile(r"^double\s+\w+\s*\(\s*(\d+)\s*,\s*(\d+)\s*\)")


def read_mos(path: str | Path) -> pd.DataFrame:
    """Read a Modelica weather table (``.mos``) to SI units, indexed by ``time`` [s].

    The table's header (``double tab1(rows, columns)``) fixes the number of rows and of
    columns of every data line; a line with fewer or more columns is an error naming its line
    number (a truncated line), and every value is checked (:data:`WEATHER_FIELDS`).
    """
    path = Path(path)
    rows: list[list[str]] = []
    lines: list[int] = []
    shape: tuple[int, int] | None = None
    try:
        with open(path, encoding="latin-1") as f:
            for n, line in enumerate(f, start=1):
                if line.startswith("#") or not line.strip():
                    continue
                if shape is None:
                    m = _MOS_HEADER.match(line)
                    if m is None:
                        raise WeatherFileError(
                            f"weather file {path}, line {n}: expected the table header "
                            "'double tab1(rows, columns)': not a Modelica weather table"
                        )
                    shape = (int(m.group(1)), int(m.group(2)))
                    continue
                rows.append(line.split())
                lines.append(n)
    except OSError as e:
        raise WeatherFileError(f"cannot read weather file {path}: {e}") from e
    if shape is None:
        raise WeatherFileError(f"weather file {path} has no table: not a Modelica weather table")
    n_rows, n_cols = shape
    if n_cols < max(_MOS_COLUMNS.values()):
        raise WeatherFileError(f"weather file {path}: its table has {n_cols} columns, expected "
                               f">= {max(_MOS_COLUMNS.values())}")  # fmt: skip
    for r, n in zip(rows, lines, strict=True):
        if len(r) != n_cols:
            raise WeatherFileError(
                f"weather file {path}, line {n}: {len(r)} columns, expected {n_cols} (the "
                f"table header's): {'a truncated line' if len(r) < n_cols else 'extra values'}"
            )
    if len(rows) != n_rows:
        raise WeatherFileError(f"weather file {path} has {len(rows)} data rows, its table "
                               f"header says {n_rows}: truncated?")  # fmt: skip
    table = pd.DataFrame(rows)
    time_s = pd.to_numeric(table[0], errors="coerce").to_numpy(dtype=float)
    if np.isnan(time_s).any():
        k = int(np.argmax(np.isnan(time_s)))
        raise WeatherFileError(f"weather file {path}, line {lines[k]}, column 1 (time): "
                               f"non-numeric value {table[0].iloc[k]!r}")  # fmt: skip
    return _weather_frame(table, {k: c - 1 for k, c in _MOS_COLUMNS.items()}, lines, time_s, path)


def read_epw(path: str | Path) -> pd.DataFrame:
    """Read an EnergyPlus weather file (``.epw``) to the same frame as :func:`read_mos`.

    EPW row ``h`` (hour ending ``h``) is stamped at ``time = 3600·h`` seconds of the year, as
    the Modelica conversion does; the first row is stamped at 0 like the ``.mos`` file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="latin-1").splitlines()
    except OSError as e:
        raise WeatherFileError(f"cannot read weather file {path}: {e}") from e
    data: list[list[str]] = []
    lines: list[int] = []
    for n, ln in enumerate(text[8:], start=9):
        if not ln.strip():
            continue
        fields = ln.split(",")
        if len(fields) != EPW_FIELDS:
            what = "a truncated line" if len(fields) < EPW_FIELDS else "extra fields"
            raise WeatherFileError(f"weather file {path}, line {n}: {len(fields)} fields, "
                                   f"expected {EPW_FIELDS} (EPW data line): {what}")  # fmt: skip
        data.append(fields)
        lines.append(n)
    if not data:
        raise WeatherFileError(f"weather file {path} is not an EPW file (8 header lines + data)")
    t = 3600.0 * np.arange(1, len(data) + 1, dtype=float)
    t[0] = 0.0
    return _weather_frame(pd.DataFrame(data), _EPW_COLUMNS, lines, t, path)


def read_weather(path: str | Path | None = None) -> pd.DataFrame:
    """Read the weather (``.mos`` or ``.epw``, found by :func:`resolve_input`).

    Returns
    -------
    DataFrame indexed by ``time`` [s of the year], hourly, columns ``TDryBul`` [K], ``TDewPoi``
    [K], ``relHum`` [1], ``pAtm`` [Pa], ``HHorIR``, ``HGloHor``, ``HDirNor``, ``HDifHor``
    [W/m2], ``winDir`` [rad], ``winSpe`` [m/s], ``nTot``, ``nOpa`` [1], ``ceiHei`` [m]
    (BOPTEST's names and units).
    """
    p = resolve_input(config.WEATHER, path)
    return read_epw(p) if p.suffix.lower() == ".epw" else read_mos(p)


# --------------------------------------------------------------------------------------
# price
# --------------------------------------------------------------------------------------
def price_shape_mapped(
    shape: tuple[float, ...] = config.DK1_PRICE_SHAPE_EUR_PER_KWH,
    bounds: tuple[float, float] = config.THETA1_BOUNDS_EUR_PER_KWH,
) -> np.ndarray:
    """The 24 hourly prices [EUR/kWh]: the DK1 shape mapped affinely onto ``bounds``."""
    s = np.asarray(shape, dtype=float)
    lo, hi = bounds
    return lo + (s - s.min()) * (hi - lo) / (s.max() - s.min())


def heating_price(times_s: np.ndarray | float) -> np.ndarray:
    """District-heating price [EUR/kWh] at ``times_s`` [s]: the mapped profile, constant per hour."""
    hour = np.floor(np.mod(np.asarray(times_s, dtype=float), config.DAY_S) / 3600.0).astype(int)
    return price_shape_mapped()[hour]


def _resource_times(step_s: int) -> np.ndarray:
    """The times [s] of a resource table: every ``step_s`` from 0 to :data:`EXTRA_DAYS` past
    the end of the year."""
    return np.arange(0, config.YEAR_S + EXTRA_DAYS * config.DAY_S + 1, step_s, dtype=float)


def price_table() -> pd.DataFrame:
    """BOPTEST-style price table for the FMU's ``resources/``: ``PriceDistrictHeatingPower``
    [EUR/kWh] by ``time`` [s], hourly (:func:`_resource_times`)."""
    t = _resource_times(3600)
    return pd.DataFrame(
        {"PriceDistrictHeatingPower": heating_price(t)}, index=pd.Index(t, name="time")
    )


# --------------------------------------------------------------------------------------
# forecasts
# --------------------------------------------------------------------------------------
#: Hourly radiation sums of our weather file are centred on the half hour: our emulator (like
#: the Modelica weather reader BOPTEST uses) reads them 1800 s later than the time stamp, and so
#: does the forecast of our emulator. BOPTEST's resources hold the weather reader's output, so
#: another FMU's irradiation is served as its resources have it.
RADIATION_SHIFT_S: float = 1800.0
#: The forecast a building gives (BOPTEST's names and units): outdoor dry-bulb [K], global
#: horizontal irradiation [W/m2], heating price [EUR/kWh].
FORECAST_COLUMNS: tuple[str, ...] = ("TDryBul", "HGloHor", "PriceDistrictHeatingPower")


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


class ForecastServer:
    """BOPTEST's forecast served from weather series: the outdoor temperature [K] and global
    horizontal irradiation [W/m2] interpolated linearly (periodic over the year), and the
    project's heating price (:func:`heating_price`, whatever a building's resources say: row
    k's price holds during step k, from t + k·step on).

    Parameters
    ----------
    points : (times [s], values) of ``TDryBul`` [K] and ``HGloHor`` [W/m2], e.g. the columns
        of an FMU's resource files.
    step_s : the step between sample times [s].
    radiation_shift_s : the irradiation is read this much later than the time stamp [s]
        (:data:`RADIATION_SHIFT_S` for our emulator, 0 for an FMU whose resources hold the
        weather reader's output).
    """

    def __init__(
        self,
        points: Mapping[str, tuple[np.ndarray, np.ndarray]],
        step_s: float,
        *,
        radiation_shift_s: float = 0.0,
    ) -> None:
        self.points = dict(points)
        self.step_s = float(step_s)
        self.radiation_shift_s = float(radiation_shift_s)
        self._grid: Forecast | None = None
        self._grid_columns: tuple[tuple[str, np.ndarray], ...] = ()

    def window(self, time_s: float, n_steps: int) -> Forecast:
        """The forecast at ``n_steps`` sample times from ``time_s`` [s] on (t, t + step, ...).

        On the step grid (``time_s`` a whole number of steps into the year, whole-second steps)
        the window is a slice of a table computed once for every step of the year (and
        :data:`EXTRA_DAYS` beyond); elsewhere it is computed afresh. Both
        evaluate the same interpolation at the same times, so the values are identical.
        """
        if not (isinstance(n_steps, int | np.integer) and 1 <= n_steps <= 10_000):
            raise ValueError(f"n_steps must be an integer in [1, 10000], got {n_steps}")
        step = self.step_s
        i = int(time_s // step)
        if step == int(step) and i * step == time_s and i >= 0:
            grid = self._forecast_grid()
            j = i + n_steps
            if j <= grid.n_steps:
                return Forecast(grid.time[i:j], {c: v[i:j] for c, v in self._grid_columns})
        return self.at(time_s + step * np.arange(n_steps, dtype=float))

    def _forecast_grid(self) -> Forecast:
        """The forecast at every step t_i = i·step of the year (and a little beyond)."""
        if self._grid is None:
            n = int(config.YEAR_S // self.step_s) + EXTRA_DAYS * config.STEPS_PER_DAY + 1
            self._grid = self.at(self.step_s * np.arange(n, dtype=float))
            self._grid_columns = tuple((c, self._grid[c]) for c in FORECAST_COLUMNS)
        return self._grid

    def at(self, t: np.ndarray) -> Forecast:
        """:data:`FORECAST_COLUMNS` at the sample times ``t`` [s], as read-only arrays."""
        cols = {
            "TDryBul": np.interp(np.mod(t, config.YEAR_S), *self.points["TDryBul"]),
            "HGloHor": np.interp(np.mod(t + self.radiation_shift_s, config.YEAR_S),
                                 *self.points["HGloHor"]),  # fmt: skip
            "PriceDistrictHeatingPower": np.asarray(heating_price(t), dtype=float),
        }
        t = np.array(t, dtype=float)
        for v in (t, *cols.values()):
            v.setflags(write=False)
        return Forecast(t, cols)


# --------------------------------------------------------------------------------------
# occupancy and internal gains
# --------------------------------------------------------------------------------------
def read_occupancy(path: str | Path | None = None) -> pd.DataFrame:
    """BOPTEST's measured occupancy and internal gains (found by :func:`resolve_input`),
    checked.

    Returns
    -------
    DataFrame indexed by ``time`` [s of the year], from 0 to the end of the year, with the
    columns :data:`OCCUPANCY_COLUMNS` (occupant count [1]; gains [W]). A time listed twice
    (BOPTEST's files repeat a time at some steps) keeps its first row.
    """
    p = resolve_input(config.OCCUPANCY, path)
    try:
        raw = pd.read_csv(p)
    except (OSError, ValueError, UnicodeDecodeError) as e:
        raise OccupancyFileError(f"cannot read occupancy file {p}: {e}") from e
    missing = [c for c in ("time", *OCCUPANCY_COLUMNS) if c not in raw.columns]
    if missing:
        raise OccupancyFileError(
            f"occupancy file {p} lacks columns {missing}; it needs time and "
            f"{list(OCCUPANCY_COLUMNS)} (BOPTEST's occupancy_internalgains.csv)"
        )
    num = raw[["time", *OCCUPANCY_COLUMNS]].apply(pd.to_numeric, errors="coerce")
    if num.isna().any().any():
        bad = num.columns[num.isna().any()].tolist()
        raise OccupancyFileError(f"occupancy file {p} has missing or non-numeric values in {bad}")
    num = num[~num["time"].duplicated(keep="first")]
    t = num["time"].to_numpy(float)
    if not np.all(np.diff(t) > 0):
        raise OccupancyFileError(f"occupancy file {p}: time is not increasing")
    if t[0] > 0.0 or t[-1] < config.YEAR_S:
        raise OccupancyFileError(
            f"occupancy file {p} covers {t[0]:.0f} to {t[-1]:.0f} s, not the year 0 to "
            f"{config.YEAR_S} s: truncated?"
        )
    limits = {"Occupancy[1]": OCCUPANCY_MAX_COUNT}
    limits.update({c: INTERNAL_GAINS_MAX_W for c in OCCUPANCY_COLUMNS[1:]})
    for col, hi in limits.items():
        if not num[col].between(0.0, hi).all():
            raise OccupancyFileError(
                f"occupancy file {p}: column {col} outside [0, {hi:g}] (garbled file?)"
            )
    return num.set_index("time")[list(OCCUPANCY_COLUMNS)].astype(float)


def occupancy_table(path: str | Path | None = None) -> pd.DataFrame:
    """BOPTEST's measured occupancy and internal gains for the FMU's ``resources/``: the
    columns :data:`OCCUPANCY_COLUMNS` by ``time`` [s], every 900 s
    (:func:`_resource_times`), interpolated linearly in :func:`read_occupancy`'s series,
    periodic over the year."""
    src = read_occupancy(path)
    t = _resource_times(900)
    ty = np.where(t > config.YEAR_S, t - config.YEAR_S, t)
    ts = src.index.to_numpy(float)
    cols = {c: np.interp(ty, ts, src[c].to_numpy(float)) for c in OCCUPANCY_COLUMNS}
    return pd.DataFrame(cols, index=pd.Index(t, name="time"))[list(OCCUPANCY_COLUMNS)]


# --------------------------------------------------------------------------------------
# FMU resources
# --------------------------------------------------------------------------------------
def write_fmu_resources(
    folder: str | Path,
    weather_path: str | Path | None = None,
    occupancy_path: str | Path | None = None,
) -> list[Path]:
    """Write ``weather.csv``, ``prices.csv`` and ``occupancy.csv`` for the FMU's ``resources/``.

    Each has a first column ``time`` [s] followed by BOPTEST column names in SI units: the
    weather file, the project's heating price and BOPTEST's measured occupancy and internal
    gains (:func:`read_occupancy`). Values are written with fixed precision so that the same
    inputs give byte-identical files.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tables = {
        "weather.csv": read_weather(weather_path),
        "prices.csv": price_table(),
        "occupancy.csv": occupancy_table(occupancy_path),
    }
    paths = []
    for name, df in tables.items():
        p = folder / name
        df.to_csv(p, float_format="%.6f", lineterminator="\n")
        paths.append(p)
    return paths
