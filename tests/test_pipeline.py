"""The pipeline (cpbo_lite.pipeline): the quick run's numbers against their bands
(``cpbo_lite.report.BANDS``; the committed full run's are checked by tests/test_report.py),
its command line, the reports it writes, and the refusals before any work.

The quick run is the session's quick pipeline (notebooks 00 -> 05, CI-sized). A number outside
its band fails with the number, its band and the notebook that made it.
"""

from __future__ import annotations

import pytest
from conftest import finish_quick_run, quick_run_calibration
from test_report import all_in_band

from cpbo_lite import pipeline
from cpbo_lite.config import figures_dir


@pytest.mark.slow
def test_quick_pipeline_numbers_hold_their_bands(weather_file, shared_dir):
    problems = finish_quick_run()
    assert quick_run_calibration() is not None
    assert (figures_dir(quick=True) / "calibration.png").is_file()
    assert problems == [], "\n".join(problems)
    assert (figures_dir(quick=True) / "REPRODUCTION.md").is_file()


@pytest.fixture()
def no_work(monkeypatch):
    """Records every step of the pipeline that would do work (its notebooks)."""
    calls: list[str] = []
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


def test_only_selects_and_rejects_unknown_notebooks() -> None:
    assert pipeline.select(["03"]) == ["03_energy_occupant"]
    assert pipeline.select(None) == list(pipeline.NOTEBOOKS)
    with pytest.raises(ValueError, match="--only.*'07'.*choose from"):
        pipeline.select(["07"])


def test_a_failing_notebook_is_named_with_its_cell_and_error(tmp_path) -> None:
    """The pipeline stops at the first failing notebook and says which cell raised what."""
    import nbformat

    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell("QUICK = False")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell("x = 1"),
                nbformat.v4.new_code_cell("raise ValueError('theta2 outside [20, 26]')")]  # fmt: skip
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    (tmp_path / "notebooks").mkdir()
    nbformat.write(nb, tmp_path / "notebooks" / "99_broken.ipynb")
    with pytest.raises(pipeline.PipelineError) as e:
        pipeline.run_notebook("99_broken", quick=True, root=tmp_path)
    msg = str(e.value)
    assert "99_broken" in msg and "ValueError" in msg and "theta2 outside [20, 26]" in msg
    assert "cell 4" in msg  # the injected-parameters cell shifts the count by one
    assert (tmp_path / "build" / "notebooks-quick" / "99_broken.ipynb").is_file()


def test_a_skipped_calibration_is_not_held_to_its_bands(tmp_path, monkeypatch) -> None:
    """On another FMU the calibration (our emulator's) is skipped: the pipeline's check leaves
    its bands out, and holds every other section to its own."""
    from cpbo_lite import numbers as nums
    from cpbo_lite.config import ENV_FIGURES_DIR, repo_root

    monkeypatch.setenv(ENV_FIGURES_DIR, str(tmp_path))
    values = all_in_band(False)
    values["calibration"] = {"skipped": "not our emulator"}
    for section, v in values.items():
        nums.record_numbers(section, v)
    assert pipeline.finish(repo_root(), quick=False, seconds={}) == []
    nums.record_numbers("calibration", {})
    assert any("calibration." in p for p in pipeline.finish(repo_root(), quick=False, seconds={}))


def test_reports_from_another_figures_folder_leave_the_readme_alone(tmp_path, monkeypatch) -> None:
    """The README's results table shows the committed full run: numbers recorded under another
    figures folder (a test's, a user's) rewrite that folder's REPRODUCTION.md only."""
    from cpbo_lite import numbers as nums
    from cpbo_lite.config import ENV_FIGURES_DIR, repo_root

    readme = repo_root() / "README.md"
    before = readme.read_bytes()
    monkeypatch.setenv(ENV_FIGURES_DIR, str(tmp_path))
    for section, v in all_in_band(False).items():
        nums.record_numbers(section, v)
    pipeline.write_reports(repo_root(), quick=False)
    assert (tmp_path / "REPRODUCTION.md").is_file()
    assert readme.read_bytes() == before


def test_replace_block_needs_both_markers_once():
    text = "a\n<b>\nold\n</b>\nc\n"
    assert pipeline.replace_block(text, "<b>\nnew\n</b>", "<b>", "</b>", what="t") == (
        "a\n<b>\nnew\n</b>\nc\n")
    with pytest.raises(ValueError, match="README.md must hold the markers"):
        pipeline.replace_block("a\n<b>\n", "x", "<b>", "</b>", what="README.md")


@pytest.fixture()
def own_emulator(emulator_fmu, tmp_path, monkeypatch):
    """A copy of our emulator (with its stamp) where the pipeline builds ours, in ``tmp_path``."""
    import dataclasses

    from test_emulator import copy_fmu

    from cpbo_lite import config

    fmu = copy_fmu(emulator_fmu, tmp_path / "fmu")
    monkeypatch.setattr(config, "PATHS", dataclasses.replace(config.PATHS, emulator_fmu=str(fmu)))
    monkeypatch.setenv(config.ENV_FIGURES_DIR, str(tmp_path / "figures"))
    return fmu


def test_check_rebuilds_our_fmu_from_a_changed_weather_file(
    own_emulator, weather_file, tmp_path, monkeypatch, capsys, no_work
):
    """A weather file with one February day 3 K warmer is used, never just recorded: --check
    rebuilds our emulator from it and says so, and the run's record of the FMU (every
    section's provenance) then holds the new file's sha256, read from the FMU."""
    from test_emulator import warmer_february_day

    from cpbo_lite import config
    from cpbo_lite.building import check_fmu
    from cpbo_lite.files import file_sha256

    warm = warmer_february_day(weather_file, tmp_path / "warm.mos")
    before = file_sha256(own_emulator)
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(warm))
    with pytest.warns(UserWarning):
        assert pipeline.main(["--quick", "--check"]) == 0
    assert file_sha256(own_emulator) != before
    assert f"weather file sha256 {file_sha256(warm)[:12]}… (not the pinned file)" in \
        capsys.readouterr().out  # fmt: skip
    meta = pipeline.run_metadata(config.repo_root(), quick=True, seconds={})
    assert meta["weather"]["sha256"] == file_sha256(warm)
    assert meta["fmu"] == check_fmu(own_emulator).record() and no_work == []


def test_a_missing_input_or_a_stale_named_fmu_is_one_line_before_any_notebook(
    own_emulator, weather_file, occupancy_file, tmp_path, monkeypatch, capsys, no_work
):
    """A missing CPBO_OCCUPANCY_FILE, and CPBO_FMU naming our FMU built from another weather
    file than CPBO_WEATHER_FILE, stop the run in one line before the first notebook."""
    from test_emulator import warmer_february_day

    from cpbo_lite import config

    monkeypatch.setenv(config.ENV_OCCUPANCY_FILE, str(tmp_path / "nowhere.csv"))
    assert pipeline.main(["--quick"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == f"[pipeline] error: CPBO_OCCUPANCY_FILE={tmp_path / 'nowhere.csv'} does not exist"
    monkeypatch.setenv(config.ENV_OCCUPANCY_FILE, str(occupancy_file))
    monkeypatch.setenv(config.ENV_FMU, str(own_emulator))
    monkeypatch.setenv(config.ENV_WEATHER_FILE, str(warmer_february_day(weather_file,
                                                                         tmp_path / "w.mos")))
    before = own_emulator.read_bytes()
    with pytest.warns(UserWarning):
        assert pipeline.main(["--quick", "--check"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "(named by CPBO_FMU): built from a weather file" in err
    assert own_emulator.read_bytes() == before and no_work == []


def test_a_runs_products_follow_its_figures_folder(tmp_path, monkeypatch):
    """With CPBO_FIGURES_DIR set, the quick run's ARX model, the executed notebooks and the
    site go under it, so that two runs into different folders share none of them; unset,
    they are where they always were."""
    from cpbo_lite import config

    monkeypatch.delenv(config.ENV_FIGURES_DIR, raising=False)
    root = config.repo_root()
    assert config.run_sizes(True).arx_model == "data/arx_model_quick.json"
    assert config.executed_dir(True) == root / "build" / "notebooks-quick"
    assert config.site_dir(False) == root / "build" / "site"
    monkeypatch.setenv(config.ENV_FIGURES_DIR, str(tmp_path))
    assert config.run_sizes(True).arx_model == str(tmp_path / "quick" / "arx_model_quick.json")
    assert config.run_sizes(False).arx_model == "data/arx_model.json"  # committed
    assert config.executed_dir(True) == tmp_path / "build" / "notebooks-quick"
    assert config.executed_dir(False) == tmp_path / "build" / "notebooks"
    assert config.site_dir(True) == tmp_path / "build" / "site-quick"
