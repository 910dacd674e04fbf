"""The pipeline's numbers against their bands (``cpbo_lite.reproduction.BANDS``).

The quick run is the session's quick pipeline (notebooks 00 -> 05, CI-sized); the full run is
the committed ``figures/numbers.json`` of the last ``make reproduce``. A number outside its
band fails with the number, its band and the notebook that made it.
"""

from __future__ import annotations

import pytest
from conftest import finish_quick_run, quick_run_calibration

from cpbo_lite import reproduction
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
