"""Input data: weather parsing and resolution, the heating price, the occupancy schedule."""

from __future__ import annotations

import functools
import http.server
import shutil
import threading
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import OCCUPANCY_REL, shared_path

from cpbo_lite import config, inputs
from cpbo_lite.files import file_sha256


@pytest.fixture(scope="module")
def weather(weather_file: Path) -> pd.DataFrame:
    return inputs.read_weather(weather_file)


def test_copenhagen_parses_to_a_full_hourly_year(weather: pd.DataFrame) -> None:
    assert len(weather) == 8760
    assert list(weather.columns) == list(inputs.WEATHER_COLUMNS)
    assert weather.index[-1] == config.YEAR_S
    # hourly after the first row (the .mos file stamps its first row at t = 0)
    assert np.all(np.diff(weather.index.to_numpy())[1:] == 3600)


def test_daily_mean_dry_bulb_matches_the_facts(weather: pd.DataFrame) -> None:
    # emulator facts: daily means over days 35-95 range -5.5 C to 8.5 C, mean 2.1 C (of the
    # dry-bulb temperature interpolated every 900 s); the 0.1 K band covers the rounding of
    # the facts' numbers.
    t = np.arange(0, config.YEAR_S, 900, dtype=float)
    by_day = np.interp(t, weather.index, weather["TDryBul"]).reshape(365, -1).mean(axis=1)
    daily = by_day[35:96] - config.T0_K
    assert daily.mean() == pytest.approx(2.1, abs=0.1)
    assert daily.min() == pytest.approx(-5.5, abs=0.1)
    assert daily.max() == pytest.approx(8.5, abs=0.1)


def test_units_are_si(weather: pd.DataFrame) -> None:
    assert weather["TDryBul"].between(250, 310).all()  # kelvin
    assert weather["relHum"].between(0, 1).all()
    assert weather["HGloHor"].max() > 500  # W/m2 in summer


def _write_epw_like(mos: Path, dest: Path) -> None:
    """An EPW file holding the same data as the ``.mos`` file (for the round trip test)."""
    rows = [
        ln.split()
        for ln in mos.read_text(encoding="latin-1").splitlines()
        if ln.strip() and not ln.startswith(("#", "double"))
    ]
    out = ["HEADER"] * 8
    for i, r in enumerate(rows):
        day, hour = divmod(i, 24)
        f = ["1999", "1", str(day + 1), str(hour + 1), "60", "x"] + ["0"] * 29
        for k, col in inputs._EPW_COLUMNS.items():
            f[col] = r[inputs._MOS_COLUMNS[k] - 1]
        out.append(",".join(f))
    dest.write_text("\n".join(out) + "\n")


def test_epw_and_mos_of_the_same_data_agree(weather_file: Path, tmp_path: Path) -> None:
    epw = tmp_path / "copenhagen.epw"
    _write_epw_like(weather_file, epw)
    a = inputs.read_mos(weather_file)
    b = inputs.read_epw(epw)
    # the .mos file stamps its first two rows 0 and 7200 s; the EPW convention 0 and 7200 too
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy())
    np.testing.assert_array_equal(a.index.to_numpy()[1:], b.index.to_numpy()[1:])


@pytest.mark.filterwarnings("ignore::cpbo_lite.inputs.InputFileWarning")
def test_truncated_file_is_named_in_the_error(weather_file: Path, tmp_path: Path) -> None:
    bad = tmp_path / "short.mos"
    bad.write_text("".join(weather_file.read_text(encoding="latin-1").splitlines(True)[:500]))
    with pytest.raises(inputs.WeatherFileError, match=r"short\.mos.*rows.*truncated"):
        inputs.read_weather(bad)


@pytest.mark.filterwarnings("ignore::cpbo_lite.inputs.InputFileWarning")
def test_garbled_file_is_named_in_the_error(weather_file: Path, tmp_path: Path) -> None:
    lines = weather_file.read_text(encoding="latin-1").splitlines(True)
    lines[100] = lines[100].replace("\t", "\tXX", 1)
    bad = tmp_path / "garbled.mos"
    bad.write_text("".join(lines))
    with pytest.raises(inputs.WeatherFileError, match=r"garbled\.mos.*non-numeric"):
        inputs.read_weather(bad)
    bad.write_bytes(b"\x00\x01 not a weather file\n")
    with pytest.raises(inputs.WeatherFileError, match="garbled.mos"):
        inputs.read_weather(bad)


def test_missing_file_says_how_to_provide_one(tmp_path: Path, monkeypatch) -> None:
    with pytest.raises(inputs.WeatherFileError, match="does not exist"):
        inputs.read_weather(tmp_path / "nope.mos")
    monkeypatch.setenv("CPBO_WEATHER_FILE", str(tmp_path / "nope.mos"))
    with pytest.raises(inputs.WeatherFileError, match="CPBO_WEATHER_FILE"):
        inputs.resolve_input(config.WEATHER)
    monkeypatch.delenv("CPBO_WEATHER_FILE")
    monkeypatch.setenv("CPBO_DATA_DIR", str(tmp_path))
    with pytest.raises(inputs.WeatherFileError, match="CPBO_WEATHER_FILE"):
        inputs.resolve_input(config.WEATHER, download=False)


def test_environment_variable_and_cache_are_used(weather_file, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("CPBO_WEATHER_FILE", str(weather_file))
    assert inputs.resolve_input(config.WEATHER) == weather_file
    monkeypatch.delenv("CPBO_WEATHER_FILE")
    monkeypatch.setenv("CPBO_DATA_DIR", str(tmp_path))
    cached = tmp_path / "weather" / config.WEATHER.file_name
    cached.parent.mkdir()
    shutil.copy(weather_file, cached)
    assert inputs.resolve_input(config.WEATHER, download=False) == cached


@pytest.fixture()
def local_server(tmp_path: Path):
    """An HTTP server on 127.0.0.1 serving ``tmp_path/www``."""
    www = tmp_path / "www"
    www.mkdir()
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(www))
    handler.log_message = lambda *a, **k: None  # type: ignore[attr-defined]
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield www, f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def test_download_verifies_checksum_and_caches(weather_file, local_server, tmp_path) -> None:
    www, url = local_server
    shutil.copy(weather_file, www / config.WEATHER.file_name)
    dest = tmp_path / "cache" / config.WEATHER.file_name
    got = inputs.download_input(config.WEATHER, f"{url}/{config.WEATHER.file_name}", dest)
    assert got == dest and file_sha256(dest) == config.WEATHER.sha256
    # a matching file is kept: a dead URL is not even contacted
    assert inputs.download_input(config.WEATHER, f"{url}/gone.mos", dest) == dest


def test_bad_download_caches_nothing(weather_file, local_server, tmp_path) -> None:
    www, url = local_server
    (www / "bad.mos").write_bytes(weather_file.read_bytes()[:-100])
    dest = tmp_path / "cache" / config.WEATHER.file_name
    with pytest.raises(inputs.WeatherFileError, match="sha256.*nothing was cached"):
        inputs.download_input(config.WEATHER, f"{url}/bad.mos", dest)
    assert not dest.exists() and list(dest.parent.iterdir()) == []
    with pytest.raises(inputs.WeatherFileError, match="could not download"):
        inputs.download_input(config.WEATHER, f"{url}/missing.mos", dest)
    assert list(dest.parent.iterdir()) == []


def test_download_from_file_url(weather_file, tmp_path) -> None:
    dest = tmp_path / config.WEATHER.file_name
    assert inputs.download_input(config.WEATHER, weather_file.resolve().as_uri(), dest) == dest


def test_price_has_the_documented_range_and_period() -> None:
    t = np.arange(0, 3 * config.DAY_S, 900.0)
    p = inputs.heating_price(t)
    assert p.min() == pytest.approx(0.0889) and p.max() == pytest.approx(0.1019)
    np.testing.assert_array_equal(p[:96], p[96:192])  # one day repeats
    np.testing.assert_array_equal(p[:4], np.full(4, p[0]))  # constant within the hour
    # cheapest at 02 h and dearest at 18 h (DK1, 12 Feb 2019)
    hourly = inputs.price_shape_mapped()
    assert hourly.argmin() == 2 and hourly.argmax() == 18
    tab = inputs.price_table()
    assert tab.index[-1] >= config.YEAR_S + config.DAY_S
    assert list(tab.columns) == ["PriceDistrictHeatingPower"]


def test_occupancy_is_boptests_measured_series(monkeypatch) -> None:
    ref = pd.read_csv(shared_occupancy()).set_index("time")
    monkeypatch.setenv("CPBO_OCCUPANCY_FILE", str(shared_occupancy()))
    tab = inputs.occupancy_table()
    assert list(tab.columns) == list(inputs.OCCUPANCY_COLUMNS)
    # the year is BOPTEST's series sample for sample; the two extra days repeat its start
    year = tab.loc[: config.YEAR_S]
    np.testing.assert_allclose(year.to_numpy(), ref.loc[year.index, list(tab.columns)])
    np.testing.assert_allclose(tab.loc[config.YEAR_S + 900 :].to_numpy(),
                               tab.iloc[1 : 1 + len(tab.loc[config.YEAR_S + 900 :])])  # fmt: skip
    # emulator facts: peak internal gains about 116 kW, at most 1204 occupants in the year,
    # 96 W per occupant split 40/40/20
    gains = tab[list(inputs.OCCUPANCY_COLUMNS[1:])].sum(axis=1)
    assert gains.max() == pytest.approx(116e3, rel=0.05)
    assert tab["Occupancy[1]"].max() <= 1204
    ok = tab["Occupancy[1]"] > 100
    assert np.median(gains[ok] / tab["Occupancy[1]"][ok]) == pytest.approx(96.0, rel=0.2)


def shared_occupancy() -> Path:
    """The shared copy of BOPTEST's occupancy series (the test skips without it)."""
    return shared_path(OCCUPANCY_REL)


def test_occupancy_resolution_order(tmp_path, monkeypatch) -> None:
    src = shared_occupancy()
    monkeypatch.delenv("CPBO_OCCUPANCY_FILE", raising=False)
    monkeypatch.setenv("CPBO_DATA_DIR", str(tmp_path / "data"))
    # nothing anywhere: a clear error naming the variable and the cache folder
    with pytest.raises(inputs.OccupancyFileError, match="CPBO_OCCUPANCY_FILE.*occupancy"):
        inputs.resolve_input(config.OCCUPANCY, download=False)
    # the cache, if its checksum is the pinned one
    cached = tmp_path / "data" / "occupancy" / config.OCCUPANCY.file_name
    cached.parent.mkdir(parents=True)
    cached.write_bytes(src.read_bytes()[:-50])  # a damaged copy is not used
    with pytest.raises(inputs.OccupancyFileError, match="no occupancy file"):
        inputs.resolve_input(config.OCCUPANCY, download=False)
    shutil.copy(src, cached)
    assert inputs.resolve_input(config.OCCUPANCY, download=False) == cached
    # the variable before the cache, an explicit path before both
    other = tmp_path / "other.csv"
    shutil.copy(src, other)
    monkeypatch.setenv("CPBO_OCCUPANCY_FILE", str(other))
    assert inputs.resolve_input(config.OCCUPANCY) == other
    assert inputs.resolve_input(config.OCCUPANCY, src) == src
    # a variable or a path naming nothing is an error, never a silent fallback
    monkeypatch.setenv("CPBO_OCCUPANCY_FILE", str(tmp_path / "nope.csv"))
    with pytest.raises(inputs.OccupancyFileError, match="CPBO_OCCUPANCY_FILE=.*does not exist"):
        inputs.resolve_input(config.OCCUPANCY)
    with pytest.raises(inputs.OccupancyFileError, match="does not exist"):
        inputs.resolve_input(config.OCCUPANCY, tmp_path / "gone.csv")


def test_a_run_records_the_occupancy_file_its_fmu_was_built_from(emulator_fmu, tmp_path,
                                                                 monkeypatch) -> None:  # fmt: skip
    """What was used, never what was asked: the file our FMU records it was built from, even
    when CPBO_OCCUPANCY_FILE now names another (the pipeline rebuilds the FMU before a run)."""
    from cpbo_lite import pipeline

    src = shared_occupancy()
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figures"))
    meta = pipeline.run_metadata(tmp_path, quick=True, seconds={})
    assert meta["occupancy"] == {"sha256": config.OCCUPANCY.sha256, "pinned": True}
    other = tmp_path / "other.csv"
    other.write_bytes(src.read_bytes().replace(b"\n", b"\r\n", 1))  # same values, other bytes
    monkeypatch.setenv("CPBO_OCCUPANCY_FILE", str(other))
    meta = pipeline.run_metadata(tmp_path, quick=True, seconds={})
    assert meta["occupancy"] == {"sha256": config.OCCUPANCY.sha256, "pinned": True}


def test_occupancy_download_is_pinned(local_server, tmp_path) -> None:
    src = shared_occupancy()
    www, url = local_server
    shutil.copy(src, www / config.OCCUPANCY.file_name)
    (www / "bad.csv").write_bytes(src.read_bytes()[:-100])
    dest = tmp_path / "cache" / config.OCCUPANCY.file_name
    with pytest.raises(inputs.OccupancyFileError, match="sha256.*nothing was cached"):
        inputs.download_input(config.OCCUPANCY, f"{url}/bad.csv", dest)
    assert not dest.exists() and list(dest.parent.iterdir()) == []
    with pytest.raises(inputs.OccupancyFileError, match="could not download.*CPBO_OCCUPANCY_FILE"):
        inputs.download_input(config.OCCUPANCY, f"{url}/missing.csv", dest)
    got = inputs.download_input(config.OCCUPANCY, f"{url}/{config.OCCUPANCY.file_name}", dest)
    assert got == dest and file_sha256(dest) == config.OCCUPANCY.sha256
    assert file_sha256(src) == config.OCCUPANCY.sha256  # the pin is the shared copy's


@pytest.mark.filterwarnings("ignore::cpbo_lite.inputs.InputFileWarning")
def test_bad_occupancy_files_are_named_in_the_error(tmp_path) -> None:
    lines = shared_occupancy().read_text().splitlines(True)

    def write(name, rows):
        p = tmp_path / name
        p.write_text("".join(rows))
        return p

    with pytest.raises(inputs.OccupancyFileError, match=r"short\.csv.*truncated"):
        inputs.read_occupancy(write("short.csv", lines[:5000]))
    with pytest.raises(inputs.OccupancyFileError, match=r"cols\.csv.*lacks columns"):
        inputs.read_occupancy(write("cols.csv", [lines[0].replace("Occupancy[1]", "People")]
                                    + lines[1:]))  # fmt: skip
    garbled = list(lines)
    garbled[200] = garbled[200].replace(",", ",x", 1)
    with pytest.raises(inputs.OccupancyFileError, match=r"garbled\.csv.*non-numeric"):
        inputs.read_occupancy(write("garbled.csv", garbled))
    neg = list(lines)
    t, *vals = neg[300].strip().split(",")
    neg[300] = ",".join([t, "-5", *vals[1:]]) + "\n"
    with pytest.raises(inputs.OccupancyFileError, match=r"neg\.csv.*outside"):
        inputs.read_occupancy(write("neg.csv", neg))
    swapped = list(lines)
    swapped[400], swapped[401] = swapped[401], swapped[400]
    with pytest.raises(inputs.OccupancyFileError, match="not increasing"):
        inputs.read_occupancy(write("swapped.csv", swapped))
    # BOPTEST's files repeat a time at some steps: the first row of a time is kept
    dup = lines[:101] + [lines[100].replace(",0.0,0,", ",5.0,1,", 1)] + lines[101:]
    a = inputs.read_occupancy(write("dup.csv", dup))
    pd.testing.assert_frame_equal(a, inputs.read_occupancy(shared_occupancy()))


def test_fmu_resources_are_written_byte_identically(weather_file, occupancy_file,
                                                   tmp_path) -> None:  # fmt: skip
    a = inputs.write_fmu_resources(tmp_path / "a", weather_file, occupancy_file)
    b = inputs.write_fmu_resources(tmp_path / "b", weather_file, occupancy_file)
    assert [p.name for p in a] == ["weather.csv", "prices.csv", "occupancy.csv"]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    w = pd.read_csv(a[0])
    assert w.columns[0] == "time" and "TDryBul" in w.columns and len(w) == 8760
    # the FMU's occupants are BOPTEST's measured series, not a schedule
    occ = pd.read_csv(a[2]).set_index("time")
    ref = inputs.read_occupancy(occupancy_file)
    year = occ.loc[: config.YEAR_S]
    np.testing.assert_allclose(year.to_numpy(), ref.loc[year.index].to_numpy(), atol=1e-6)


# --- every value checked, with its line --------------------------------------------------------
def _data_line(lines: list[str], k: int) -> int:
    """Index in ``lines`` of the k-th data line of a .mos file."""
    data = [i for i, ln in enumerate(lines) if ln.strip() and not ln.startswith(("#", "double"))]
    return data[k]


def _mos_with(weather_file: Path, dest: Path, k: int, column: int, value: str) -> int:
    """A copy of the .mos file with ``value`` in 1-based ``column`` of data line ``k``;
    returns the 1-based line number changed."""
    lines = weather_file.read_text(encoding="latin-1").splitlines(True)
    i = _data_line(lines, k)
    fields = lines[i].split("\t")
    fields[column - 1] = value
    lines[i] = "\t".join(fields)
    dest.write_text("".join(lines), encoding="latin-1")
    return i + 1


@pytest.mark.parametrize(
    "column, value, pattern",
    [
        (3, "300", r"column 3 \(TDewPoi, dew-point temperature\): 300 degC is outside the "
                   r"physical range \[-70, 70\] degC"),
        (5, "-99500", r"column 5 \(pAtm, station pressure\): -99500 Pa is outside .*"
                      r"\[31000, 120000\] Pa"),
        (10, "99999", r"column 10 \(HDirNor, direct normal radiation\).*\[0, 1500\] Wh/m2"),
        (16, "999", r"column 16 \(winDir, wind direction\).*\[0, 360\] deg"),
        (19, "99", r"column 19 \(nOpa, opaque sky cover\).*\[0, 10\] tenths"),
    ],
)
def test_a_value_out_of_its_physical_range_names_file_line_column_and_range(
    weather_file, tmp_path, column, value, pattern
) -> None:
    bad = tmp_path / "odd.mos"
    line = _mos_with(weather_file, bad, 1000, column, value)
    with pytest.warns(inputs.InputFileWarning):
        with pytest.raises(inputs.WeatherFileError, match=rf"odd\.mos, line {line}, {pattern}"):
            inputs.read_weather(bad)


def test_a_truncated_line_says_so_with_its_number(weather_file, tmp_path) -> None:
    lines = weather_file.read_text(encoding="latin-1").splitlines(True)
    i = _data_line(lines, 4000)
    lines[i] = "\t".join(lines[i].split("\t")[:12]) + "\n"  # cut after 12 columns
    bad = tmp_path / "cut.mos"
    bad.write_text("".join(lines), encoding="latin-1")
    with pytest.raises(inputs.WeatherFileError,
                       match=rf"cut\.mos, line {i + 1}: 12 columns, expected 30.*truncated line"):
        inputs.read_mos(bad)  # fmt: skip


def test_an_epw_needs_exactly_its_35_fields(weather_file, tmp_path) -> None:
    """34 fields per line used to be accepted, every column then read from its neighbour."""
    good = tmp_path / "ok.epw"
    _write_epw_like(weather_file, good)
    lines = good.read_text().splitlines(True)
    short = tmp_path / "short.epw"
    short.write_text("".join(ln if i < 8 else ln.split(",", 1)[1] for i, ln in enumerate(lines)))
    with pytest.raises(inputs.WeatherFileError,
                       match=r"short\.epw, line 9: 34 fields, expected 35"):
        inputs.read_epw(short)  # fmt: skip
    lines[5000] = lines[5000].rstrip("\n") + ",0\n"
    long = tmp_path / "long.epw"
    long.write_text("".join(lines))
    with pytest.raises(inputs.WeatherFileError, match=r"long\.epw, line 5001: 36 fields"):
        inputs.read_epw(long)
    # a missing-value code (EPW: 99999 direct normal) is not a value
    fields = lines[3000].split(",")
    fields[14] = "99999"
    lines[3000] = ",".join(fields)
    lines[5000] = lines[5000].replace(",0\n", "\n")
    code = tmp_path / "code.epw"
    code.write_text("".join(lines))
    with pytest.raises(inputs.WeatherFileError,
                       match=r"code\.epw, line 3001, column 15 \(HDirNor.*99999 Wh/m2 is outside"):
        inputs.read_epw(code)  # fmt: skip


def test_a_folder_is_not_a_missing_weather_file(tmp_path, monkeypatch) -> None:
    with pytest.raises(inputs.WeatherFileError, match=r"weather file .* is a folder"):
        inputs.resolve_input(config.WEATHER, tmp_path)
    monkeypatch.setenv("CPBO_WEATHER_FILE", str(tmp_path))
    with pytest.raises(inputs.WeatherFileError, match=r"CPBO_WEATHER_FILE=.* is a folder"):
        inputs.resolve_input(config.WEATHER)


def test_a_weather_file_that_is_not_the_pinned_one_warns_and_is_recorded(
    weather_file, tmp_path, monkeypatch
) -> None:
    from cpbo_lite import pipeline

    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figures"))
    monkeypatch.setenv("CPBO_WEATHER_FILE", str(weather_file))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the pinned file: no warning
        assert inputs.resolve_input(config.WEATHER) == weather_file
    assert pipeline.run_metadata(tmp_path, quick=True, seconds={})["weather"]["pinned"] is True
    other = tmp_path / "other.mos"
    _mos_with(weather_file, other, 10, 2, "-3.33")  # one temperature changed
    monkeypatch.setenv("CPBO_WEATHER_FILE", str(other))
    with pytest.warns(inputs.InputFileWarning, match=r"other\.mos has sha256 [0-9a-f]{64}, "
                                                       r"not the pinned"):  # fmt: skip
        assert len(inputs.read_weather()) == 8760  # used


# --- forecasts ------------------------------------------------------------------------------
def _server(shift_s: float = 0.0) -> inputs.ForecastServer:
    """A server on hourly synthetic weather points over the year."""
    t = np.arange(0.0, config.YEAR_S + 1, 3600.0)
    points = {"TDryBul": (t, 273.15 + 10 * np.sin(t / 1e5)),
              "HGloHor": (t, 400 + 300 * np.cos(t / 7e4))}  # fmt: skip
    return inputs.ForecastServer(points, config.STEP_S, radiation_shift_s=shift_s)


@pytest.mark.parametrize(
    ("start_s", "n"),
    [(36 * config.DAY_S, 65), (36 * config.DAY_S + 450.0, 65), (config.YEAR_S - config.DAY_S, 400)],
    ids=["on the step grid", "between grid points", "past the year's end"],
)
def test_forecast_windows_are_the_interpolation_wherever_they_are_served_from(
    start_s: float, n: int
) -> None:
    """Whether served from the table computed once (on the grid) or computed afresh (off it, or
    beyond the table), a window is exactly the periodic interpolation of the points, with the
    irradiation read ``radiation_shift_s`` late and the project's price; read-only."""
    server = _server(1800.0)
    fc = server.window(start_s, n)
    t = start_s + 900.0 * np.arange(n)
    np.testing.assert_array_equal(fc.time, t)
    (tw, tdb), (_, ghi) = server.points["TDryBul"], server.points["HGloHor"]
    np.testing.assert_array_equal(fc["TDryBul"], np.interp(np.mod(t, config.YEAR_S), tw, tdb))
    np.testing.assert_array_equal(fc["HGloHor"],
                                  np.interp(np.mod(t + 1800.0, config.YEAR_S), tw, ghi))  # fmt: skip
    np.testing.assert_array_equal(fc["PriceDistrictHeatingPower"], inputs.heating_price(t))
    for c in inputs.FORECAST_COLUMNS:
        assert not fc[c].flags.writeable  # a slice of the shared table is read-only
    assert fc.head(3).n_steps == 3 and list(fc) == list(inputs.FORECAST_COLUMNS)
    back = inputs.Forecast.from_frame(fc.to_frame(), start_s, 900.0)
    for c in inputs.FORECAST_COLUMNS:
        np.testing.assert_array_equal(back[c], fc[c])
    np.testing.assert_array_equal(back.time, fc.time)


@pytest.mark.parametrize("n_steps", [0, 10_001, 2.0])
def test_a_forecast_window_needs_a_whole_number_of_steps(n_steps) -> None:
    with pytest.raises(ValueError, match="n_steps must be an integer"):
        _server().window(36 * config.DAY_S, n_steps)
