"""Input data: weather parsing and resolution, the heating price, the occupancy schedule."""

from __future__ import annotations

import functools
import http.server
import shutil
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import shared_path

from cpbo_lite import config, inputs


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
    # emulator facts: daily means over days 35-95 range -5.5 C to 8.5 C, mean 2.1 C;
    # the 0.1 K band covers the rounding of the facts' numbers.
    daily = inputs.daily_mean(weather).loc[35:95] - config.T0_K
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


def test_truncated_file_is_named_in_the_error(weather_file: Path, tmp_path: Path) -> None:
    bad = tmp_path / "short.mos"
    bad.write_text("".join(weather_file.read_text(encoding="latin-1").splitlines(True)[:500]))
    with pytest.raises(inputs.WeatherFileError, match=r"short\.mos.*rows.*truncated"):
        inputs.read_weather(bad)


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
        inputs.resolve_weather_path()
    monkeypatch.delenv("CPBO_WEATHER_FILE")
    monkeypatch.setenv("CPBO_DATA_DIR", str(tmp_path))
    with pytest.raises(inputs.WeatherFileError, match="CPBO_WEATHER_FILE"):
        inputs.resolve_weather_path(download=False)


def test_environment_variable_and_cache_are_used(weather_file, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("CPBO_WEATHER_FILE", str(weather_file))
    assert inputs.resolve_weather_path() == weather_file
    monkeypatch.delenv("CPBO_WEATHER_FILE")
    monkeypatch.setenv("CPBO_DATA_DIR", str(tmp_path))
    cached = tmp_path / "weather" / config.WEATHER_FILE_NAME
    cached.parent.mkdir()
    shutil.copy(weather_file, cached)
    assert inputs.resolve_weather_path(download=False) == cached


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
    shutil.copy(weather_file, www / config.WEATHER_FILE_NAME)
    dest = tmp_path / "cache" / config.WEATHER_FILE_NAME
    got = inputs.download_weather(f"{url}/{config.WEATHER_FILE_NAME}", dest)
    assert got == dest and inputs.sha256_of(dest) == config.WEATHER_SHA256
    # a matching file is kept: a dead URL is not even contacted
    assert inputs.download_weather(f"{url}/gone.mos", dest) == dest


def test_bad_download_caches_nothing(weather_file, local_server, tmp_path) -> None:
    www, url = local_server
    (www / "bad.mos").write_bytes(weather_file.read_bytes()[:-100])
    dest = tmp_path / "cache" / config.WEATHER_FILE_NAME
    with pytest.raises(inputs.WeatherFileError, match="sha256.*nothing was cached"):
        inputs.download_weather(f"{url}/bad.mos", dest)
    assert not dest.exists() and list(dest.parent.iterdir()) == []
    with pytest.raises(inputs.WeatherFileError, match="could not download"):
        inputs.download_weather(f"{url}/missing.mos", dest)
    assert list(dest.parent.iterdir()) == []


def test_download_from_file_url(weather_file, tmp_path) -> None:
    dest = tmp_path / config.WEATHER_FILE_NAME
    assert inputs.download_weather(weather_file.resolve().as_uri(), dest) == dest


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


def test_occupancy_schedule_period_and_gains() -> None:
    tab = inputs.occupancy_table(900)
    week = 7 * config.STEPS_PER_DAY
    occ = tab["Occupancy[1]"].to_numpy()
    np.testing.assert_array_equal(occ[:week], occ[week : 2 * week])  # weekly period
    assert occ.min() >= 0 and occ.max() <= 1204  # the highest count in the year
    gains = tab[["InternalGainsCon[1]", "InternalGainsRad[1]", "InternalGainsLat[1]"]].sum(axis=1)
    np.testing.assert_allclose(gains, 96.0 * occ)
    np.testing.assert_allclose(tab["InternalGainsRad[1]"], tab["InternalGainsCon[1]"])
    with pytest.raises(ValueError, match="step_s"):
        inputs.occupancy_table(7)


def test_occupancy_schedule_matches_boptest_measured_series() -> None:
    ref = pd.read_csv(shared_path("reference/boptest_occupancy_internalgains.csv"))
    t = ref["time"].to_numpy()
    day, hour = t // config.DAY_S, (t % config.DAY_S) // 3600
    sel = (day >= 28) & (day < 49)
    ours = inputs.occupancy(t[sel])
    theirs = ref["Occupancy[1]"].to_numpy()[sel]
    # weekday hourly means of days 28-48: the schedule is those means, rounded to a person
    wd = (day[sel] % 7) < 5
    for h in (9, 12, 16):
        m = (hour[sel] == h) & wd
        assert ours[m].mean() == pytest.approx(theirs[m].mean(), rel=0.02)
    # the three weeks' occupant-hours (and so internal-gain energy) within 2 %
    assert ours.sum() == pytest.approx(theirs.sum(), rel=0.02)
    # BOPTEST's gains are 96 W per occupant, split 40/40/20 (emulator facts)
    occ = ref["Occupancy[1]"].to_numpy()
    tot = ref[["InternalGainsCon[1]", "InternalGainsRad[1]", "InternalGainsLat[1]"]].sum(axis=1)
    ok = occ > 100
    assert np.median(tot[ok] / occ[ok]) == pytest.approx(96.0, rel=0.2)


def test_daytime_and_comfort_bounds() -> None:
    t = np.array([6.99, 7.0, 12.0, 18.99, 19.0]) * 3600.0
    np.testing.assert_array_equal(inputs.daytime_mask(t), [False, True, True, True, False])
    lo, hi = inputs.boptest_comfort_bounds(t + 5 * config.DAY_S)  # Saturday
    np.testing.assert_array_equal(lo, 15.0)
    lo, hi = inputs.boptest_comfort_bounds(t)  # Monday
    np.testing.assert_array_equal(lo, [15, 21, 21, 21, 15])
    np.testing.assert_array_equal(hi, 26.0)


def test_occupied_mask_weekdays_edges_and_protocols() -> None:
    h = np.array([0.0, 6.99, 7.0, 12.0, 18.99, 19.0, 23.99]) * 3600.0
    inside = [False, False, True, True, True, False, False]  # 07:00 in, 19:00 out
    for day in range(14):  # two weeks from Monday day 0
        weekday = day % 7 < 5
        got = inputs.occupied_mask(day * config.DAY_S + h)
        np.testing.assert_array_equal(got, np.array(inside) & weekday)
        np.testing.assert_array_equal(inputs.occupied_mask(day * config.DAY_S + h, "everyday"),
                                      inside)  # fmt: skip
        assert inputs.occupied_day(day) == weekday and inputs.occupied_day(day, "everyday")
    np.testing.assert_array_equal(inputs.occupied_day(np.arange(42, 49)),
                                  [True] * 5 + [False] * 2)  # fmt: skip
    # Friday 19:00 to Monday 07:00 is one unoccupied stretch
    t = np.arange(46 * config.DAY_S + 19 * 3600, 49 * config.DAY_S + 7 * 3600, 900.0)
    assert not inputs.occupied_mask(t).any()
    assert inputs.occupied_mask(49 * config.DAY_S + 7 * 3600.0)
    # the day's sample times are the ends of its 96 steps
    ts = inputs.day_sample_times_s(43)
    assert ts[0] == 43 * config.DAY_S + 900 and ts[-1] == 44 * config.DAY_S and ts.size == 96
    with pytest.raises(ValueError, match="protocol"):
        inputs.occupied_mask(0.0, "sometimes")


def test_fmu_resources_are_written_byte_identically(weather_file, tmp_path) -> None:
    a = inputs.write_fmu_resources(tmp_path / "a", weather_file)
    b = inputs.write_fmu_resources(tmp_path / "b", weather_file)
    assert [p.name for p in a] == ["weather.csv", "prices.csv", "occupancy.csv"]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes()
    w = pd.read_csv(a[0])
    assert w.columns[0] == "time" and "TDryBul" in w.columns and len(w) == 8760
