"""The bands, the reproduction report and the pipeline's command line."""

from __future__ import annotations

import math
import re

import pytest

from cpbo_lite import pipeline, reproduction


def _all_in_band(quick: bool) -> dict:
    numbers: dict = {}
    for b in reproduction.BANDS:
        bounds = b.bounds(quick)
        if bounds is None:
            continue
        lo, hi = bounds
        v = lo if math.isfinite(lo) else (hi if math.isfinite(hi) else 0.0)
        if b.relative_to is not None:  # a relative band: our value equals the reference
            numbers.setdefault(b.section, {})[b.relative_to] = v = 100.0
        numbers.setdefault(b.section, {})[b.key] = v
    return numbers


@pytest.mark.parametrize("quick", [False, True])
def test_numbers_inside_their_bands_pass(quick: bool) -> None:
    assert reproduction.check(_all_in_band(quick), quick=quick) == []


def test_a_number_outside_its_band_is_named_with_band_and_notebook() -> None:
    numbers = _all_in_band(False)
    numbers["system_identification"]["mae_test_c"] = 0.9
    (msg,) = reproduction.check(numbers, quick=False)
    assert "system_identification.mae_test_c = 0.9" in msg
    assert "[0.0, 0.45]" in msg and "01_system_identification" in msg


def test_a_relative_band_holds_the_deviation_from_its_reference() -> None:
    numbers = _all_in_band(False)
    cal = numbers["calibration"]
    cal["feb_mwh_boptest"] = reproduction.BOPTEST_FEB_MWH
    cal["feb_mwh"] = 0.74 * reproduction.BOPTEST_FEB_MWH  # 26 % below, the band is 25 %
    (msg,) = reproduction.check(numbers, quick=False)
    assert "calibration.feb_mwh" in msg and "-26.0 % of calibration.feb_mwh_boptest" in msg
    cal["feb_mwh"] = 0.76 * reproduction.BOPTEST_FEB_MWH
    assert reproduction.check(numbers, quick=False) == []
    del cal["feb_mwh_boptest"]
    (msg,) = reproduction.check(numbers, quick=False)
    assert "calibration.feb_mwh_boptest missing" in msg


def test_paper_values_come_from_the_bands() -> None:
    assert reproduction.paper_value("system_identification", "mae_train_c") == 0.21
    assert reproduction.paper_value("energy_occupant", "cost_reduction_cpbo_max_pct") == 18.6
    with pytest.raises(KeyError, match="no band"):
        reproduction.band("energy_occupant", "nothing")
    with pytest.raises(KeyError, match="states no value"):
        reproduction.paper_value("mpc_validation", "fallbacks")


def test_a_missing_number_is_reported() -> None:
    numbers = _all_in_band(False)
    del numbers["context_mapping"]
    msgs = reproduction.check(numbers, quick=False)
    assert len(msgs) == 2 and all("missing" in m and "05_context" in m for m in msgs)


def test_report_lists_every_band(tmp_path) -> None:
    numbers = _all_in_band(False)
    numbers["run"] = {"git_commit": "abc", "notebook_seconds": {"01": 3.0}}
    p = reproduction.write_markdown(numbers, tmp_path / "R.md")
    text = p.read_text()
    for b in reproduction.BANDS:
        assert f"`{b.section}.{b.key}`" in text
    assert "abc" in text and "**no**" not in text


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


def test_report_names_each_sections_fmu_and_flags_a_mix(tmp_path) -> None:
    ours = {"path": "data/fmu/ours.fmu", "sha256": "a" * 64, "ours": True}
    theirs = {"path": "/u/wrapped.fmu", "sha256": "b" * 64, "ours": False}
    numbers = _all_in_band(False)
    for sec in numbers.values():
        sec["fmu"] = ours
    text = reproduction.write_markdown(numbers, tmp_path / "R.md").read_text()
    assert "| system_identification | FMU data/fmu/ours.fmu (our emulator, sha256 aaaa" in text
    # no FMU is flagged (the claims table may still say that a number is "not recorded")
    assert "Mixed FMUs" not in text and "FMU not recorded" not in text
    assert not re.search(r"^\| [a-z_]+ \| not recorded \|$", text, re.M)  # no section's FMU
    numbers["energy_occupant"]["fmu"] = theirs
    numbers["calibration"] = {"skipped": "not our emulator", "fmu": theirs}
    del numbers["comfort_occupant"]["fmu"]
    text = reproduction.write_markdown(numbers, tmp_path / "R.md").read_text()
    assert "| energy_occupant | FMU /u/wrapped.fmu (sha256 bbbb" in text
    assert "**Mixed FMUs: these sections ran on different FMUs" in text
    assert "| | skipped: not our emulator |" in text
    assert "| comfort_occupant | not recorded |" in text
    assert "**FMU not recorded for comfort_occupant**" in text


def test_a_skipped_calibration_is_not_held_to_its_bands(tmp_path, monkeypatch) -> None:
    """On another FMU the calibration (our emulator's) is skipped: the pipeline's check leaves
    its bands out, and holds every other section to its own."""
    from cpbo_lite import numbers as nums
    from cpbo_lite.config import ENV_FIGURES_DIR, repo_root

    monkeypatch.setenv(ENV_FIGURES_DIR, str(tmp_path))
    values = _all_in_band(False)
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
    for section, v in _all_in_band(False).items():
        nums.record_numbers(section, v)
    pipeline.write_reports(repo_root(), quick=False)
    assert (tmp_path / "REPRODUCTION.md").is_file()
    assert readme.read_bytes() == before
