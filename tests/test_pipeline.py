"""The pipeline (cpbo_lite.pipeline): the quick run's numbers against their bands
(``cpbo_lite.report.BANDS``; the committed full run's are checked by tests/test_report.py),
its command line, the reports it writes, and the refusals before any work.

The quick run is the session's quick pipeline (notebooks 00 -> 05, CI-sized). A number outside
its band fails with the number, its band and the notebook that made it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import nbformat
import pytest
from conftest import finish_quick_run, quick_run_calibration
from test_report import all_in_band

from cpbo_lite import config, pipeline, tuning
from cpbo_lite.config import figures_dir

TESTS = Path(__file__).resolve().parent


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


def test_what_a_run_needs_is_one_line_before_any_notebook(no_work, tmp_path, monkeypatch,
                                                            capsys):
    """Preflight: no C compiler for an FMU that must be built, no ARX model for notebooks that
    read it, no latex2mathml for the site: each stops the run in one line before any work."""
    import importlib.util

    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figures"))
    monkeypatch.delenv(config.ENV_FMU, raising=False)
    monkeypatch.setattr(pipeline.emulator_build, "stale", lambda path: "missing")
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert pipeline.main(["--quick"]) == 1
    err = capsys.readouterr().err.strip()
    assert err == ("[pipeline] error: our FMU must be built (missing) and there is no C "
                   "compiler: install one providing cc (Debian: apt-get install gcc) or set CC")
    monkeypatch.setattr(pipeline.emulator_build, "stale", lambda path: None)  # built and current
    assert pipeline.main(["--quick", "--only", "03", "05"]) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith(
        "[pipeline] error: 03_energy_occupant, 05_context_theta_mapping read notebook 01's ARX "
        "model") and err.endswith("which is not there: run make quick first")
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "latex2mathml" else find_spec(name, *a))
    assert pipeline.main(["--quick", "--only", "00"]) == 1
    assert capsys.readouterr().err.strip() == (
        "[pipeline] error: the site's equations need the Python package latex2mathml "
        "(environment.lock): run make venv")
    assert no_work == []


def test_only_selects_and_rejects_unknown_notebooks() -> None:
    assert pipeline.select(["03"]) == ["03_energy_occupant"]
    assert pipeline.select(None) == list(pipeline.NOTEBOOKS)
    with pytest.raises(ValueError, match="--only.*'07'.*choose from"):
        pipeline.select(["07"])


def test_a_failing_notebook_is_named_with_its_cell_and_error(tmp_path) -> None:
    """The pipeline stops at the first failing notebook and says which cell raised what."""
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


def test_the_timeline_splits_each_notebook_into_cells_sweeps_and_kernel(tmp_path, capsys):
    """A notebook's time is its cells' (papermill's record) plus its kernel's (the rest); a
    sweep belongs to the notebook that ran while it started."""
    import json

    def executed(name: str, start: str, end: str, durations: list[float]) -> pipeline.NotebookRun:
        nb = nbformat.v4.new_notebook()
        nb.metadata["papermill"] = {"start_time": start, "end_time": end}
        for d in durations:
            cell = nbformat.v4.new_code_cell("pass")
            cell.metadata["papermill"] = {"duration": d}
            nb.cells.append(cell)
        out = tmp_path / f"{name}.ipynb"
        nbformat.write(nb, out)
        return pipeline.NotebookRun(name=name, seconds=12.0, output=out)

    runs = [executed("03_a", "2026-01-01T00:00:00+00:00", "2026-01-01T00:00:12+00:00",
                     [1.0, 8.0, 0.5]),
            executed("04_b", "2026-01-01T00:00:12+00:00", "2026-01-01T00:00:24+00:00", [9.0])]
    t0 = 1767225600.0  # 2026-01-01T00:00:00 UTC
    log = tmp_path / "sweeps.jsonl"
    log.write_text("".join(json.dumps(c) + "\n" for c in (
        {"desc": "tuning runs", "tasks": 4, "workers": 2, "backend": "process",
         "start": t0 + 1.5, "end": t0 + 9.0},
        {"desc": "tuning runs", "tasks": 6, "workers": 2, "backend": "process",
         "start": t0 + 14.0, "end": t0 + 22.0})))  # fmt: skip
    times = pipeline.timeline(runs, log, site_s=3.0, total_s=30.0)
    a, b = times["notebooks"]["03_a"], times["notebooks"]["04_b"]
    assert (a["cells_s"], a["kernel_s"], b["cells_s"], b["kernel_s"]) == (9.5, 2.5, 9.0, 3.0)
    assert [(c["tasks"], c["seconds"]) for c in a["sweeps"]] == [(4, 7.5)]
    assert [(c["tasks"], c["seconds"]) for c in b["sweeps"]] == [(6, 8.0)]
    assert (times["site_s"], times["rest_s"], times["total_s"]) == (3.0, 3.0, 30.0)
    out = capsys.readouterr().out
    assert "03_a 12.0 s = cells 9.5 s" in out and "site 3.0 s" in out
    assert pipeline.timeline(runs, tmp_path / "none.jsonl", site_s=0, total_s=24)["notebooks"][
        "03_a"]["sweeps"] == []


# --- one line for every user error, and a clean Ctrl-C -----------------------------------------
def one_line(err: str) -> str:
    """The one line a command printed on stderr (failing when it printed more)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_a_figures_folder_that_is_a_file_is_one_line_before_any_work(no_work, tmp_path,
                                                                    monkeypatch, capsys):  # fmt: skip
    (tmp_path / "figs").write_text("a file")
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    assert pipeline.main(["--quick", "--only", "03"]) == 1
    assert one_line(capsys.readouterr().err) == (
        f"[pipeline] error: {tmp_path / 'figs'} ($CPBO_FIGURES_DIR) is a file, not a folder: "
        "name a folder in $CPBO_FIGURES_DIR")
    assert no_work == []


def test_a_numbers_file_that_is_a_folder_is_one_line_before_any_work(no_work, tmp_path,
                                                                    monkeypatch, capsys):  # fmt: skip
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path))
    (tmp_path / "quick" / "numbers.json").mkdir(parents=True)
    assert pipeline.main(["--quick", "--only", "03"]) == 1
    line = one_line(capsys.readouterr().err)
    assert f"{tmp_path / 'quick' / 'numbers.json'} (in $CPBO_FIGURES_DIR) cannot be read" in line
    assert no_work == []


def test_a_results_folder_that_is_a_file_is_one_line_naming_the_variable(no_work, tmp_path,
                                                                        monkeypatch, capsys):  # fmt: skip
    (tmp_path / "results").write_text("a file")
    monkeypatch.setenv(config.ENV_RESULTS_DIR, str(tmp_path / "results"))
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figs"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "recomputed" before the error
        assert pipeline.main(["--quick", "--only", "03"]) == 1
    assert one_line(capsys.readouterr().err) == (
        f"[pipeline] error: {tmp_path / 'results'} ($CPBO_RESULTS_DIR) is a file, not a "
        "folder: name a folder in $CPBO_RESULTS_DIR")
    assert no_work == []


def write_notebook(root: Path, name: str, code: str) -> Path:
    """``root/notebooks/NAME.ipynb`` with a parameters cell and one cell of ``code``."""
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell("QUICK = False")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell(code)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    (root / "notebooks").mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, root / "notebooks" / f"{name}.ipynb")
    return root / "notebooks" / f"{name}.ipynb"


def test_a_kernel_that_dies_is_one_line_naming_the_notebook(tmp_path, monkeypatch, capfd):
    """A kernel killed (as by the out-of-memory killer) is one line: the notebook, what
    happened and the executed copy; the kernel's start prints no warning about TCP."""
    write_notebook(tmp_path, "03_energy_occupant",
                   "import os, signal\nos.kill(os.getpid(), signal.SIGKILL)")  # fmt: skip
    monkeypatch.setattr(pipeline, "repo_root", lambda: tmp_path)
    monkeypatch.setenv("CPBO_FIGURES_DIR", str(tmp_path / "figures"))
    arx = config.resolve(config.run_sizes(True).arx_model)  # 03 reads 01's (checked first)
    arx.parent.mkdir(parents=True)
    arx.write_text("{}")
    assert pipeline.main(["--quick", "--only", "03"]) == 1
    err = capfd.readouterr().err
    assert "without encryption" not in err
    line = one_line(err)
    assert line.startswith("[pipeline] error: notebook 03_energy_occupant: its kernel died"), line
    # the executed copy is where the run's products go (under the figures folder it names)
    assert str(config.executed_dir(True, tmp_path) / "03_energy_occupant.ipynb") in line


#: The pipeline on one notebook, ``03_energy_occupant`` of the repository ``argv[1]``.
_PIPELINE = """
import sys
from pathlib import Path
from cpbo_lite import pipeline
pipeline.repo_root = lambda: Path(sys.argv[1])
sys.exit(pipeline.main(["--quick", "--only", "03"]))
"""


def processes_in(folder: Path) -> list[int]:
    """Live processes whose working directory is ``folder`` (a notebook's kernel and its
    workers)."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and Path(os.readlink(d / "cwd")) == folder:
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux's /proc")
def test_ctrl_c_during_a_notebooks_sweep_is_one_line_and_exit_code_130(tmp_path):
    """Ctrl-C at a terminal (SIGINT to the pipeline's process group) while a notebook's sweep
    runs on two workers: one line saying how many runs were stored, exit code 130, no
    traceback of any worker, and nothing left running."""
    from fault_sweep import arx

    from cpbo_lite.arx import save_model

    # where the quick run's notebook 03 finds notebook 01's model (checked before it runs)
    (tmp_path / "figures" / "quick").mkdir(parents=True)
    arx_file = save_model(arx(), tmp_path / "figures" / "quick" / "arx_model_quick.json")
    cache = tmp_path / "results"
    write_notebook(tmp_path / "repo", "03_energy_occupant",
                   f"import sys; sys.path.insert(0, {str(TESTS)!r})\n"
                   "from fault_sweep import configs\nfrom cpbo_lite import tuning\n"
                   f"tuning.sweep(configs({str(arx_file)!r}), n_workers=2)")  # fmt: skip
    path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path, config.ENV_RESULTS_DIR: str(cache),
           config.ENV_FIGURES_DIR: str(tmp_path / "figures")}  # fmt: skip
    env.pop(config.ENV_DASK, None)
    proc = subprocess.Popen([sys.executable, "-c", _PIPELINE, str(tmp_path / "repo")], env=env,
                            start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)  # fmt: skip
    try:
        t_end = time.monotonic() + 180
        while proc.poll() is None and not tuning.stored_runs(cache):
            assert time.monotonic() < t_end, "no run was stored"
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()[0]
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        proc.kill()
    n = len(tuning.stored_runs(cache))
    assert proc.returncode == config.EXIT_INTERRUPTED, out
    assert out.splitlines()[-1] == f"[pipeline] interrupted after {n} runs; rerun to resume", out
    assert "Traceback" not in out and "without encryption" not in out, out
    t_end = time.monotonic() + 30
    while processes_in(tmp_path / "repo" / "notebooks"):  # the kernel and its workers end
        assert time.monotonic() < t_end, "the interrupted notebook's kernel or workers run on"
        time.sleep(0.05)
