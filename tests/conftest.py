"""Shared fixtures: where ``../shared`` is, and skipping cleanly when it is not there."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# Small dense linear algebra (PBO's kernel matrices, the MPC's LP) runs ~15x slower with
# multithreaded OpenBLAS on a shared 2-core machine; set before numpy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from cpbo_lite import config  # noqa: E402 (after the BLAS threads are set)

ROOT = config.repo_root()
SHARED = config.shared_dir()
WEATHER_REL = Path("weather/DNK_Copenhagen.061800_IWEC.mos")
INTERFACE_REL = Path("reference/boptest_interface")
OCCUPANCY_REL = Path("reference/boptest_occupancy_internalgains.csv")


def shared_path(rel: str | Path) -> Path:
    """Path of a file in ``../shared``; skips the test with a message when it is missing."""
    p = SHARED / rel
    if not p.exists():
        pytest.skip(
            f"needs {p} (the project's ../shared folder, which CI provides); it is absent here"
        )
    return p


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """``../shared``, or skip with a message saying what is missing."""
    if not SHARED.is_dir():
        pytest.skip(f"needs the ../shared folder at {SHARED} (CI provides it); it is absent here")
    return SHARED


def _named_or_shared(env: Path | None, rel: Path) -> Path:
    """The file an environment variable names (``env``, when it is a file), else ``rel`` in
    ``../shared`` (skipping the test when it is missing)."""
    return env if env is not None and env.is_file() else shared_path(rel)


@pytest.fixture(scope="session")
def weather_file() -> Path:
    """The Copenhagen IWEC ``.mos`` weather file from ``../shared`` (or ``CPBO_WEATHER_FILE``)."""
    return _named_or_shared(config.env_path(config.ENV_WEATHER_FILE), WEATHER_REL)


@pytest.fixture(scope="session")
def boptest_interface() -> Path:
    """``../shared/reference/boptest_interface/`` with BOPTEST's inputs, measurements and
    forecast points (skips, naming the missing file, when one is absent)."""
    from boptest_contract import INTERFACE_FILES

    for name in INTERFACE_FILES:
        shared_path(INTERFACE_REL / name)
    return SHARED / INTERFACE_REL


@pytest.fixture(scope="session")
def standin_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A stand-in for BOPTEST's ``wrapped.fmu`` (``tests/standin_fmu/``: exactly BOPTEST's
    interface, crude physics, BOPTEST's resources layout), compiled once per session with the
    system C compiler into a temporary folder. Point ``CPBO_FMU`` at it to run the pipeline on
    an FMU that is not ours."""
    from standin_fmu import build_standin

    return build_standin(tmp_path_factory.mktemp("standin_fmu") / "wrapped.fmu")


@pytest.fixture(scope="session")
def occupancy_file() -> Path:
    """BOPTEST's occupancy series from ``../shared`` (or ``CPBO_OCCUPANCY_FILE``)."""
    return _named_or_shared(config.env_path(config.ENV_OCCUPANCY_FILE), OCCUPANCY_REL)


_QUICK_RUNS: dict[str, object] = {}


def run_quick_notebooks(upto: str) -> dict:
    """Execute the quick pipeline's notebooks up to and including ``upto`` (each once per test
    session, in order) and return the quick run's numbers."""
    from cpbo_lite import pipeline
    from cpbo_lite.numbers import read_numbers

    for name in pipeline.NOTEBOOKS:
        if name not in _QUICK_RUNS:
            _QUICK_RUNS[name] = pipeline.run_notebook(name, quick=True)
        if name.startswith(upto):
            break
    return read_numbers(quick=True)


def full_run_section(section: str) -> dict:
    """One section of the committed full run's ``figures/numbers.json`` (from
    ``make reproduce``); fails, naming what is missing, when it is not there."""
    from cpbo_lite.numbers import numbers_path, read_numbers

    numbers = read_numbers(quick=False)
    assert section in numbers, f"{numbers_path()} has no {section!r} section: run make reproduce"
    return numbers[section]


def quick_notebook_section(notebook: str, figure: str, section: str) -> dict:
    """Run the quick pipeline up to ``notebook``, check that it wrote ``figure`` (PDF and
    PNG, not empty) to figures/quick/, and return its ``section`` of the quick numbers."""
    numbers = run_quick_notebooks(notebook)
    for ext in ("pdf", "png"):
        f = config.figures_dir(quick=True) / f"{figure}.{ext}"
        assert f.is_file() and f.stat().st_size > 5_000, f
    assert section in numbers, f"notebook {notebook} recorded no {section!r} numbers"
    return numbers[section]


_QUICK_FINISH: dict[str, object] = {}


def finish_quick_run() -> list[str]:
    """The quick run as ``make quick`` ends it (once per session): the notebooks (notebook 01
    calibrates when ../shared is there), run metadata and REPRODUCTION.md. Returns the
    numbers outside their bands."""
    from cpbo_lite import pipeline

    if not _QUICK_FINISH:
        run_quick_notebooks(pipeline.NOTEBOOKS[-1])
        _QUICK_FINISH["problems"] = pipeline.finish(config.repo_root(), quick=True, seconds={})
    return _QUICK_FINISH["problems"]  # type: ignore[return-value]


def quick_run_calibration() -> dict | None:
    """The calibration section of the session's quick run (:func:`finish_quick_run`), None
    when the calibration was skipped."""
    from cpbo_lite.numbers import read_numbers

    finish_quick_run()
    section = read_numbers(quick=True)["calibration"]
    return None if "skipped" in section else section


@pytest.fixture(scope="session")
def emulator_fmu(weather_file: Path, occupancy_file: Path) -> Path:
    """Our emulator FMU, built from ``../shared``'s weather file and BOPTEST's occupancy series
    when missing or stale."""
    from cpbo_lite.building import ensure_fmu

    os.environ.setdefault("CPBO_WEATHER_FILE", str(weather_file))
    os.environ.setdefault("CPBO_OCCUPANCY_FILE", str(occupancy_file))
    return ensure_fmu()


@pytest.fixture(scope="session")
def emulator_arx(emulator_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The committed ARX model (fitted on our emulator), recorded as fitted on the FMU built
    here: a tuned run refuses a model that does not record the FMU it runs on, and the
    committed file may record none or another build."""
    import dataclasses

    from cpbo_lite.arx import load_model, save_model
    from cpbo_lite.building import building_record

    model = load_model(config.resolve(config.FULL.arx_model))
    recorded = dataclasses.replace(model, fitted_on=building_record(fmu_path=emulator_fmu))
    return save_model(recorded, tmp_path_factory.mktemp("emulator_arx") / "arx.json")


#: Test modules that make or read the session's quick pipeline run (``figures/quick/``,
#: ``build/``, the quick runs in ``data/results/``). ``make test`` runs pytest on two worker
#: processes (pytest-xdist, ``--dist loadgroup``): these share one worker, so that the quick
#: run is made once, in order, and never by two processes at a time; every other test works
#: in folders of its own and runs on either worker.
QUICK_RUN_MODULES: frozenset[str] = frozenset({
    "test_sqrt_beta", "test_executed", "test_notebook_00", "test_notebook_01",
    "test_notebook_02", "test_notebook_06", "test_notebooks_03_05", "test_pipeline",
    "test_site", "test_site_build",
})  # fmt: skip


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.module is not None and item.module.__name__ in QUICK_RUN_MODULES:
            item.add_marker(pytest.mark.xdist_group("quick_run"))
