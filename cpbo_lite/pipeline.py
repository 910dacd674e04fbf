"""Run the notebook pipeline 01 -> 05 with papermill: ``python -m cpbo_lite.pipeline``.

Executed copies go to ``build/notebooks/`` (full) or ``build/notebooks-quick/`` (quick); they
are build products and never committed. The run stops at the first failing notebook and says
which notebook, which cell and what error. ``--quick`` runs the CI-sized version (figures and
numbers to ``figures/quick/``); ``--only 03`` reruns one notebook from cached upstream results.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .plotting import repo_root

#: The pipeline's notebooks, in order.
NOTEBOOKS: tuple[str, ...] = (
    "01_system_identification",
    "02_mpc_validation",
    "03_energy_occupant",
    "04_comfort_occupant",
    "05_context_theta_mapping",
)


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


def run_notebook(name: str, *, quick: bool, root: Path | None = None) -> NotebookRun:
    """Execute ``notebooks/NAME.ipynb`` with papermill, passing ``QUICK``.

    Raises
    ------
    PipelineError with the notebook, the failing cell's number and the error.
    """
    import papermill as pm

    root = root or repo_root()
    src = root / "notebooks" / f"{name}.ipynb"
    out_dir = root / "build" / ("notebooks-quick" if quick else "notebooks")
    out_dir.mkdir(parents=True, exist_ok=True)
    out = out_dir / f"{name}.ipynb"
    t0 = time.perf_counter()
    try:
        pm.execute_notebook(
            str(src),
            str(out),
            parameters={"QUICK": quick},
            cwd=str(root / "notebooks"),
            kernel_name="python3",
            progress_bar=False,
        )
    except pm.PapermillExecutionError as e:
        raise PipelineError(
            f"notebook {name} failed in cell {e.exec_count} with {e.ename}: {e.evalue} "
            f"(executed copy: {out})"
        ) from e
    return NotebookRun(name=name, seconds=time.perf_counter() - t0, output=out)


def run(*, quick: bool = False, only: list[str] | None = None) -> list[NotebookRun]:
    """Run the selected notebooks in order; print each one's wall time."""
    root = repo_root()
    runs: list[NotebookRun] = []
    for name in select(only):
        if not (root / "notebooks" / f"{name}.ipynb").exists():
            print(f"[pipeline] {name}: not there yet, skipped", flush=True)
            continue
        print(f"[pipeline] {name} ({'quick' if quick else 'full'}) ...", flush=True)
        r = run_notebook(name, quick=quick, root=root)
        print(f"[pipeline] {name}: {r.seconds:.1f} s", flush=True)
        runs.append(r)
    timing = {r.name: round(r.seconds, 1) for r in runs}
    (root / "build").mkdir(exist_ok=True)
    (root / "build" / f"timing{'-quick' if quick else ''}.json").write_text(
        json.dumps(timing, indent=2) + "\n"
    )
    return runs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cpbo_lite.pipeline", description=__doc__)
    ap.add_argument("--quick", action="store_true", help="CI-sized run (figures/quick/)")
    ap.add_argument("--only", nargs="+", metavar="NN", help="run only these notebooks, e.g. 03")
    args = ap.parse_args(argv)
    try:
        run(quick=args.quick, only=args.only)
    except (PipelineError, ValueError) as e:
        print(f"[pipeline] error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
