"""Calibration of our FMU against BOPTEST's own trajectories (the calibration bands of
``cpbo_lite.report``)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest
from conftest import shared_path

from cpbo_lite import calibration
from cpbo_lite.building import check_fmu, ensure_fmu
from cpbo_lite.plotting import save_figure


@pytest.fixture(scope="module")
def report(weather_file: Path) -> dict[str, float]:
    shared_path("reference/boptest_baseline_days28-37.csv")
    os.environ.setdefault("CPBO_WEATHER_FILE", str(weather_file))
    return calibration.calibration_report(fmu_path=ensure_fmu())


@pytest.mark.shared
def test_baseline_matches_boptest_within_the_bands(report: dict[str, float]) -> None:
    """The calibration bands: zone RMSE <= 0.6 K (days 29-37), weekday occupied minimum >= 20.5 C
    (days 35-37), mean heat within 20 % (days 28-35 and 35-37), max within 25 %, February and
    March energy within 25 % of BOPTEST's 52.6 and 37.4 MWh."""
    print("\ncalibration of our FMU against BOPTEST (baseline from 20 C at day 28):")
    for k, v in report.items():
        print(f"  {k:34s} {v:10.3f}")
    assert calibration.check_report(report) == []


@pytest.mark.shared
def test_check_report_flags_a_miss(report: dict[str, float]) -> None:
    bad = dict(report, mean_q_35_37_kw=1.3 * report["mean_q_35_37_kw_boptest"])
    assert any("mean_q_35_37_kw" in m for m in calibration.check_report(bad))


@pytest.mark.slow
@pytest.mark.shared
def test_calibration_figure(report: dict[str, float], tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path))
    paths = save_figure(calibration.plot_calibration(fmu_path=ensure_fmu(), report=report),
                        "calibration")
    assert sorted(p.name for p in paths) == ["calibration.pdf", "calibration.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_calibration_is_skipped_on_another_building(weather_file: Path) -> None:
    """Notebook 01 records the calibration of our emulator only: a stand-in or another FMU
    gives a section saying why it was skipped."""
    stand_in = {"stand_in": "standin_building:StandInBuilding"}
    assert calibration.calibrate(stand_in) == {
        "skipped": "the stand-in standin_building:StandInBuilding is not this project's emulator",
        "fmu": stand_in}  # fmt: skip
    other = dataclasses.replace(check_fmu(ensure_fmu()), ours=False)
    assert "is not this project's emulator" in calibration.skip_reason(other)
