"""The pipeline's numbers against their bands (``cpbo_lite.reproduction.BANDS``).

The quick run is the session's quick pipeline (notebooks 00 -> 05, CI-sized); the full run is
the committed ``figures/numbers.json`` of the last ``make reproduce``. A number outside its
band fails with the number, its band and the notebook that made it.
"""

from __future__ import annotations

import pytest
from conftest import finish_quick_run, quick_run_calibration

from cpbo_lite import pipeline, reproduction
from cpbo_lite.config import figures_dir
from cpbo_lite.numbers import read_numbers


@pytest.mark.slow
def test_quick_pipeline_numbers_hold_their_bands(weather_file, shared_dir):
    problems = finish_quick_run()
    assert quick_run_calibration() is not None
    assert (figures_dir(quick=True) / "calibration.png").is_file()
    assert problems == [], "\n".join(problems)
    assert (figures_dir(quick=True) / "REPRODUCTION.md").is_file()


def test_committed_full_run_numbers_hold_their_bands():
    numbers = read_numbers(quick=False)
    assert numbers, "figures/numbers.json of the last full run is missing: run make reproduce"
    assert numbers["run"]["quick"] is False
    problems = reproduction.check(numbers, quick=False)
    assert problems == [], "\n".join(problems)


@pytest.fixture()
def no_work(monkeypatch):
    """Records every step of the pipeline that would do work (draw, calibrate, notebooks)."""
    from cpbo_lite import diagram

    calls: list[str] = []
    monkeypatch.setattr(diagram, "draw_problem_setting", lambda: calls.append("fig1"))
    monkeypatch.setattr(pipeline, "calibrate", lambda **k: calls.append("calibrate"))
    monkeypatch.setattr(pipeline, "run_notebook", lambda *a, **k: calls.append("notebook"))
    return calls


def test_an_unknown_notebook_is_refused_before_any_work(no_work, capsys):
    assert pipeline.main(["--quick", "--only", "99"]) == 1
    err = capsys.readouterr().err
    assert "--only ['99']: not a notebook" in err and "01_system_identification" in err
    assert no_work == []


def test_a_broken_numbers_file_is_named_before_any_work(no_work, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path))
    broken = tmp_path / "quick" / "numbers.json"
    broken.parent.mkdir()
    broken.write_text('{"system_identification": {"mae_train_c": 0.2')
    assert pipeline.main(["--quick", "--only", "05"]) == 1
    assert f"{broken} is not valid JSON" in capsys.readouterr().err
    assert no_work == []


def test_a_broken_notebook_is_named_before_any_work(no_work, tmp_path, monkeypatch, capsys):
    (tmp_path / "notebooks").mkdir()
    nb = tmp_path / "notebooks" / "03_energy_occupant.ipynb"
    nb.write_text('{"cells": [{"cell_type": "code", "source": ["x = 1')
    monkeypatch.setattr(pipeline, "repo_root", lambda: tmp_path)
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figures"))
    assert pipeline.main(["--quick", "--only", "03"]) == 1
    assert f"notebook {nb} is not valid JSON" in capsys.readouterr().err
    assert no_work == []
