"""Run the notebook pipeline 00 -> 05 with papermill: ``python -m cpbo_lite.pipeline``.
``--study`` runs the artifact's own study (notebook 06) instead, which is not part of it.

Executed copies go to ``build/notebooks/`` (full) or ``build/notebooks-quick/`` (quick); they
are build products and never committed. The run stops at the first failing notebook and says
which notebook, which cell and what error. ``--quick`` runs the CI-sized version (figures and
numbers to ``figures/quick/``); ``--only 03`` reruns one notebook from cached upstream results;
``--check`` checks the FMU (building our emulator first when it is the one used) and says what
a run would do, running nothing else.

The FMU is ``$CPBO_FMU`` (only ever read) or our emulator (built when missing, stale, damaged
or built from other weather or occupancy files than those asked for); it is checked before
anything runs, and an FMU that cannot be used (or ``$CPBO_FMU``, ours, built from other input
files) stops the run with one line saying which FMU and what is wrong. Every section of
``numbers.json`` records the hashes of the FMU, the ARX model and the input files that
produced it (:func:`cpbo_lite.numbers.provenance`). Every figure is made by a notebook (Fig. 1 by notebook 00,
the calibration of our emulator against BOPTEST's reference trajectories by notebook 01,
which skips it on another FMU and says so).
``--dask local`` (or a Dask scheduler's address) runs the sweeps of notebooks 03-05 on Dask
(it sets ``$CPBO_DASK`` for the notebook kernels, :mod:`cpbo_lite.dispatch`).
``--report`` only rewrites ``REPRODUCTION.md`` (and, for a full run, the README's results
table) from the recorded ``numbers.json``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import math
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass
from datetime import datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import papermill as pm
from nbclient.exceptions import DeadKernelError

from . import calibration, choices, config, executed, report, reproduction, site, tuning
from .building import FMUInfo, check_fmu, run_fmu
from .config import figures_dir, fmu_path, repo_root
from .dispatch import DispatchError, check_reachable
from .emulator import build as emulator_build
from .numbers import read_numbers, record_in_section, record_numbers, source_commit
from .report import NOTEBOOKS, STUDY_NOTEBOOK
from .site import SiteError

#: Packages whose versions are recorded with every run.
RECORDED_PACKAGES: tuple[str, ...] = (
    "numpy", "scipy", "pandas", "matplotlib", "cvxpy", "highspy", "clarabel", "casadi", "fmpy",
    "pythermalcomfort", "papermill",
)  # fmt: skip

@dataclass(frozen=True, kw_only=True)
class NotebookRun:
    """Outcome of one notebook: its name, wall time [s] and the executed copy's path."""

    name: str
    seconds: float
    output: Path


class PipelineError(RuntimeError):
    """A notebook failed; the message names the notebook, the cell and the error."""


def select(only: list[str] | None) -> list[str]:
    """Notebook names to run: all, or those whose name starts with one of ``only``."""
    if not only:
        return list(NOTEBOOKS)
    chosen = [nb for nb in NOTEBOOKS if any(nb.startswith(o) for o in only)]
    unknown = [o for o in only if not any(nb.startswith(o) for nb in NOTEBOOKS)]
    if unknown:
        raise ValueError(f"--only {unknown}: not a notebook; choose from {list(NOTEBOOKS)}")
    return chosen


def check_notebook(path: Path) -> None:
    """Raise a ValueError naming ``path`` when it exists but is not a notebook's JSON (a
    missing notebook is skipped by :func:`run`)."""
    if not path.exists():
        return
    try:
        nb = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"notebook {path} is not valid JSON ({e})") from None
    if not isinstance(nb, dict) or not isinstance(nb.get("cells"), list):
        raise ValueError(f"notebook {path} is not a Jupyter notebook (no list of cells)")


def run_notebook(name: str, *, quick: bool, root: Path | None = None) -> NotebookRun:
    """Execute ``notebooks/NAME.ipynb`` with papermill, passing ``QUICK``.

    Executed as every notebook is (:func:`cpbo_lite.executed.execute`): the kernel's stderr
    (progress bars, warnings) goes to this process's stderr as it comes, and is dropped from
    the executed copy (``executed.clean``), which keeps what a reader should see.

    Raises
    ------
    PipelineError with the notebook, the failing cell's number and the error.
    """
    root = root or repo_root()
    src = root / "notebooks" / f"{name}.ipynb"
    out_dir = config.executed_dir(quick, root)
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{name}.ipynb"
    t0 = time.perf_counter()
    try:
        executed.execute(src, out, parameters={"QUICK": quick}, cwd=root / "notebooks")
    except pm.PapermillExecutionError as e:
        raise PipelineError(
            f"notebook {name} failed in cell {e.exec_count} with {e.ename}: {e.evalue} "
            f"(executed copy: {out})"
        ) from e
    except DeadKernelError as e:
        raise PipelineError(f"notebook {name}: its kernel died (killed, e.g. out of memory); "
                            f"the executed copy up to there: {out}") from e  # fmt: skip
    return NotebookRun(name=name, seconds=time.perf_counter() - t0, output=out)


class PreflightError(ValueError):
    """Something a run needs is missing: one line saying what and how to get it."""


def preflight(names: list[str], *, quick: bool) -> None:
    """Check what a run of the notebooks ``names`` needs before the first one starts, so that
    no run fails after its work is done: a C compiler when our emulator must be (re)built
    (resolving the weather and occupancy files it is built from, whose own errors say what is
    wrong with them), notebook 01's ARX model when 01 is not run, the site's TeX-to-MathML
    converter (``latex2mathml``), and writable figures and build folders.

    Raises
    ------
    PreflightError (or the input file's error, e.g. :class:`cpbo_lite.inputs.WeatherFileError`),
    one line.
    """
    if not config.fmu_named():
        why = emulator_build.stale(config.emulator_fmu_path())
        if why and shutil.which(os.environ.get("CC", "cc")) is None:
            raise PreflightError(f"our FMU must be built ({why}) and there is no C compiler: "
                                 "install one providing cc (Debian: apt-get install gcc) or set "
                                 "CC")  # fmt: skip
    arx = config.resolve(config.run_sizes(quick).arx_model)
    readers = [n for n in names if n not in NOTEBOOKS[:2]]  # 00 needs none, 01 writes it
    if readers and NOTEBOOKS[1] not in names and not arx.is_file():
        raise PreflightError(f"{', '.join(readers)} read notebook 01's ARX model "
                             f"{executed.shown_path(arx)}, which is not there: run "
                             f"{'make quick' if quick else 'make reproduce'} first")  # fmt: skip
    if importlib.util.find_spec("latex2mathml") is None:
        raise PreflightError("the site's equations need the Python package latex2mathml "
                             "(environment.lock): run make venv")  # fmt: skip
    for folder in (figures_dir(quick, create=True), config.executed_dir(quick),
                   config.site_dir(quick).parent):  # fmt: skip
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise PreflightError(f"{executed.shown_path(folder)} is not writable: the run "
                                 "writes its figures, executed notebooks and site there")  # fmt: skip


def prepare_fmu() -> FMUInfo:
    """The FMU the run uses, checked (:func:`cpbo_lite.building.check_fmu`) and instantiated
    once (its binary loads): the one ``$CPBO_FMU`` names, only read; else our emulator, built
    first when missing or stale (:func:`cpbo_lite.building.run_fmu`).

    Raises
    ------
    FMUError naming the FMU (and ``CPBO_FMU`` when it named it) and what is wrong; the input
    file's error (e.g. :class:`cpbo_lite.inputs.WeatherFileError`) when one cannot be used.
    """
    named_by = config.ENV_FMU if config.fmu_named() else None
    return check_fmu(run_fmu(), named_by=named_by, instantiate=True)


def run_metadata(root: Path, *, quick: bool, seconds: dict[str, float]) -> dict:
    """Git commit, package versions, the FMU (its record and hash) and the weather and
    occupancy files it was built from (what our FMU records in itself; None for another FMU,
    whose inputs are its own), quick or full, wall time per notebook."""
    versions = {}
    for pkg in RECORDED_PACKAGES:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    fmu = check_fmu(fmu_path())  # the FMU the notebooks ran on, and what it was built from
    numbers = read_numbers(quick)
    # the tuning notebooks run seeds 0 .. n_seeds-1; notebook 01 records its excitation seed
    seeds = {
        name: (list(range(sec["n_seeds"])) if "n_seeds" in sec else sec["settings"]["seed"])
        for name, sec in numbers.items()
        if isinstance(sec, dict) and ("n_seeds" in sec or "seed" in sec.get("settings", {}))
    }
    return {
        "git_commit": source_commit(root),
        "python": platform.python_version(),
        "packages": versions,
        "fmu": fmu.record(),
        "fmu_sha256": fmu.sha256,
        "weather": fmu.built_from.get("weather"),
        "occupancy": fmu.built_from.get("occupancy"),
        "quick": quick,
        "seeds": seeds,
        "notebook_seconds": seconds,
    }


def write_reports(root: Path, *, quick: bool) -> list[str]:
    """Write REPRODUCTION.md from the recorded numbers and, for a full run into the
    repository's own ``figures/``, the README's results table (the README shows the committed
    full run, never numbers recorded elsewhere, e.g. under a test's figures folder); return
    the numbers outside their bands."""
    numbers = read_numbers(quick)
    out = figures_dir(quick)
    reproduction.write_markdown(numbers, out / "REPRODUCTION.md", quick=quick)
    if not quick and out.resolve() == (root / "figures").resolve():
        write_readme(numbers, root / "README.md")
    skipped = {s for s, d in numbers.items() if isinstance(d, dict) and d.get("skipped")}
    sections = tuple(sorted({b.section for b in report.BANDS} - skipped))
    return report.check(numbers, quick=quick, sections=sections)


def readme_blocks(numbers: dict) -> list[tuple[str, str, str]]:
    """The README's generated blocks as (block, first line, last line): the results table
    (:func:`cpbo_lite.reproduction.readme_block`) and the choices
    (:func:`cpbo_lite.choices.readme_block`)."""
    return [(reproduction.readme_block(numbers), reproduction.README_BEGIN,
             reproduction.README_END),
            (choices.readme_block(), choices.README_BEGIN, choices.README_END)]  # fmt: skip


def replace_block(text: str, block: str, begin: str, end: str, *, what: str) -> str:
    """``text`` with the lines from ``begin`` to ``end`` replaced by ``block`` (which starts
    with ``begin`` and ends with ``end``); a ValueError naming ``what`` if the markers are
    not there once each."""
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ValueError(f"{what} must hold the markers {begin!r} and {end!r} once each, in "
                         "that order")
    head, rest = text.split(begin, 1)
    return head + block + rest.split(end, 1)[1]


def write_readme(numbers: dict, path: Path) -> Path:
    """Rewrite the README's generated blocks (:func:`readme_blocks`); the rest is kept."""
    text = new = path.read_text(encoding="utf-8")
    for block, begin, end in readme_blocks(numbers):
        new = replace_block(new, block, begin, end, what=str(path))
    if new != text:
        path.write_text(new, encoding="utf-8")
    return path


def finish(root: Path, *, quick: bool, seconds: dict[str, float]) -> list[str]:
    """Record run metadata, write the reports (:func:`write_reports`), return the numbers
    outside their bands (but the calibration's when it was skipped)."""
    old = read_numbers(quick).get("run", {}).get("notebook_seconds", {})
    arx = config.resolve(config.run_sizes(quick).arx_model)  # notebook 01's, which 02-05 read
    record_numbers("run", run_metadata(root, quick=quick, seconds={**old, **seconds}), quick=quick,
                   arx_model=arx if arx.is_file() else None)  # fmt: skip
    return write_reports(root, quick=quick)


def timeline(runs: list[NotebookRun], sweep_log: Path, *, site_s: float, total_s: float
             ) -> dict[str, Any]:  # fmt: skip
    """Where the run's wall time went [s], printed one line a notebook: each notebook's wall
    time, its cells' (papermill's record in the executed copy), its kernel's (the rest: the
    kernel's start and stop, papermill) and the sweeps inside it (the lines that
    :func:`cpbo_lite.dispatch.map_as_completed` appended to ``sweep_log``, a notebook's being
    those that started while it ran); then the site and the rest (checks, reports)."""
    calls = ([json.loads(line) for line in sweep_log.read_text().splitlines() if line.strip()]
             if sweep_log.is_file() else [])  # fmt: skip
    notebooks = {}
    for r in runs:
        nb = json.loads(r.output.read_text(encoding="utf-8"))
        meta = nb.get("metadata", {}).get("papermill", {})
        t0, t1 = (datetime.fromisoformat(meta[k]).timestamp() if meta.get(k) else math.nan
                  for k in ("start_time", "end_time"))  # fmt: skip
        cells = sum(c.get("metadata", {}).get("papermill", {}).get("duration") or 0.0
                    for c in nb.get("cells", []))  # fmt: skip
        sweeps = [{"desc": c["desc"], "tasks": c["tasks"], "workers": c["workers"],
                   "seconds": round(c["end"] - c["start"], 1)}
                  for c in calls if t0 <= c["start"] <= t1]  # fmt: skip
        notebooks[r.name] = {"seconds": round(r.seconds, 1), "cells_s": round(cells, 1),
                             "kernel_s": round(r.seconds - cells, 1), "sweeps": sweeps}  # fmt: skip
        said = ", ".join(f"{c['desc'] or 'tasks'} {c['tasks']} on {c['workers']} worker(s) "
                         f"{c['seconds']:.1f} s" for c in sweeps) or "no sweep"  # fmt: skip
        print(f"[pipeline] time: {r.name} {r.seconds:.1f} s = cells {cells:.1f} s (sweeps: "
              f"{said}) + kernel {r.seconds - cells:.1f} s", flush=True)
    rest = total_s - site_s - sum(r.seconds for r in runs)
    print(f"[pipeline] time: site {site_s:.1f} s, the rest (checks, reports) {rest:.1f} s",
          flush=True)  # fmt: skip
    return {"notebooks": notebooks, "site_s": round(site_s, 1), "rest_s": round(rest, 1),
            "total_s": round(total_s, 1)}


def _say_problems(problems: list[str]) -> None:
    for msg in problems:
        print(f"[pipeline] outside its band: {msg}", flush=True)


def run(
    *, quick: bool = False, only: list[str] | None = None, check: bool = False,
    study: bool = False,
) -> list[NotebookRun]:  # fmt: skip
    """Check the FMU, run the selected notebooks in order (printing each one's wall time),
    record the run's metadata (:func:`finish`), write ``REPRODUCTION.md`` and build the site
    (``build/site/`` or ``build/site-quick/``, see ``cpbo_lite.site``); prints the whole wall
    time. With ``study`` the study notebook (:data:`STUDY_NOTEBOOK`) runs alone: it rewrites
    the reports (its section of ``REPRODUCTION.md`` lists the study's numbers as the
    artifact's own) and the site but records no run metadata; its figures and its ``study``
    section of ``numbers.json`` go where the run's do. With ``check`` only the FMU is checked
    and what the run would do is printed."""
    t_start = time.perf_counter()
    root = repo_root()
    names = [STUDY_NOTEBOOK] if study else select(only)  # a bad --only is refused before any work
    read_numbers(quick)  # so is a numbers file that cannot be read
    for name in names:  # and a notebook that is not valid JSON
        check_notebook(root / "notebooks" / f"{name}.ipynb")
    if not check:  # and anything else the run needs (compiler, inputs, folders, the site's)
        preflight(names, quick=quick)
    fmu = prepare_fmu()
    print(f"[pipeline] {fmu.label()}", flush=True)
    if check:
        why = calibration.skip_reason(fmu)
        print(f"[pipeline] calibration: {'skipped, ' + why if why else 'runs'}", flush=True)
        for line in fmu.capabilities():
            print(f"[pipeline] {line}", flush=True)
        print(f"[pipeline] notebooks: {', '.join(names)} ({'quick' if quick else 'full'})",
              flush=True)  # fmt: skip
        return []
    runs: list[NotebookRun] = []
    sweep_log = config.executed_dir(quick, root) / "sweeps.jsonl"  # (timeline's record)
    sweep_log.parent.mkdir(parents=True, exist_ok=True)
    sweep_log.write_text("")
    for name in names:
        if not (root / "notebooks" / f"{name}.ipynb").exists():
            print(f"[pipeline] {name}: not there yet, skipped", flush=True)
            continue
        print(f"[pipeline] {name} ({'quick' if quick else 'full'}) ...", flush=True)
        with config.sweep_log_named(sweep_log):
            r = run_notebook(name, quick=quick, root=root)
        print(f"[pipeline] {name}: {r.seconds:.1f} s", flush=True)
        runs.append(r)
    if study:
        _say_problems(write_reports(root, quick=quick))
    else:
        seconds = {r.name: round(r.seconds, 1) for r in runs}
        _say_problems(finish(root, quick=quick, seconds=seconds))
    t_site = time.perf_counter()
    index = site.build(quick=quick)
    print(f"[pipeline] site: {executed.shown_path(index)} (open it in a browser)", flush=True)
    now = time.perf_counter()
    times = timeline(runs, sweep_log, site_s=now - t_site, total_s=now - t_start)
    if not study:
        record_in_section("run", "timeline", times, quick=quick)
    print(f"[pipeline] done in {time.perf_counter() - t_start:.1f} s wall ({len(runs)} "
          "notebooks and the site)", flush=True)
    return runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cpbo_lite.pipeline", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="CI-sized run (figures/quick/)")
    ap.add_argument("--only", nargs="+", metavar="NN", help="run only these notebooks, e.g. 03")
    ap.add_argument("--check", action="store_true",
                    help="check the FMU and print what a run would do; run nothing else")
    ap.add_argument("--dask", metavar="local|ADDRESS",
                    help="run the notebooks' sweeps on Dask: 'local' (a Dask cluster on this "
                         "machine, started per sweep) or a running scheduler's address "
                         f"(tcp://host:8786); sets ${config.ENV_DASK} for the notebooks. "
                         "Default: this machine's process pool")  # fmt: skip
    ap.add_argument("--report", action="store_true",
                    help="only rewrite REPRODUCTION.md (and the README's results table) from "
                         "the recorded numbers.json")  # fmt: skip
    ap.add_argument("--study", action="store_true",
                    help=f"run only the study beyond the paper (notebooks/{STUDY_NOTEBOOK}."
                         "ipynb; needs notebook 01's ARX model)")  # fmt: skip
    args = ap.parse_args(argv)
    return config.run_command("pipeline", lambda: _command(args),
                              errors=(PipelineError, SiteError, DispatchError))  # fmt: skip


#: The errors of a notebook whose kernel was interrupted (the pipeline's Ctrl-C interrupts it).
INTERRUPTED: tuple[str, ...] = ("KeyboardInterrupt", tuning.SweepInterrupted.__name__)


def _command(args: argparse.Namespace) -> None:
    """:func:`main` once its arguments are parsed. A Ctrl-C (in this process, or in a
    notebook's kernel, which the pipeline's Ctrl-C interrupts) becomes one
    :class:`cpbo_lite.tuning.SweepInterrupted`: how many runs the pipeline stored."""
    before = tuning.stored_runs()  # a results folder that is a file is refused here
    try:
        # where the sweeps run, checked (and a scheduler reached) before any work
        backend = (config.dask_backend() if args.dask is None
                   else config.set_dask_backend(args.dask, "--dask"))  # fmt: skip
        check_reachable(backend)
        if backend != config.BACKEND_PROCESS:
            print(f"[pipeline] sweeps run on Dask: {backend}", flush=True)
        figures_dir(args.quick, create=not args.check)  # and a figures folder not to write in
        if args.report:
            _say_problems(write_reports(repo_root(), quick=args.quick))
        else:
            run(quick=args.quick, only=args.only, check=args.check, study=args.study)
    except (KeyboardInterrupt, PipelineError) as e:
        if isinstance(e, PipelineError) and getattr(e.__cause__, "ename", "") not in INTERRUPTED:
            raise
        # the interrupted notebook's cell leaves a task whose error nobody asks for
        logging.getLogger("asyncio").setLevel(logging.CRITICAL)
        raise tuning.SweepInterrupted(len(tuning.stored_runs() - before)) from None


if __name__ == "__main__":
    sys.exit(main())
