"""The small sweep of the sweep's tests (``test_sweep.py``), importable and runnable as a
script.

``python fault_sweep.py CACHE ARX N_WORKERS OUT`` runs :func:`configs` with
:func:`cpbo_lite.tuning.sweep` (on the backend ``$CPBO_DASK`` names) on the results
folder ``CACHE`` and writes :func:`summary` of the results (``runs``) and how many runs it
computed itself (``computed``) to the JSON file ``OUT``; Ctrl-C ends it with one line and
exit code 130. The runs
simulate the linear stand-in building (:func:`standin`), which appends a line to ``$CPBO_TEST_BUILD_LOG`` (when
set) each time a run creates it, so a test can count how often runs were computed, in any
process.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))

from standin_building import StandInBuilding, standin_arx  # noqa: E402

from cpbo_lite import config, tuning  # noqa: E402
from cpbo_lite.arx import ARXModel  # noqa: E402
from cpbo_lite.pbo import PBOSettings  # noqa: E402

#: Environment variable naming the file that :func:`standin` logs to.
LOG_VAR = "CPBO_TEST_BUILD_LOG"
#: The building spec of the sweep's runs (what their ARX model must be recorded as fitted on).
SPEC = "fault_sweep:standin"
#: Columns that hold wall-clock times, which differ between identical runs.
TIMING_DAYS = ("mpc_solve_ms_median", "mpc_solve_ms_p95", "mpc_solve_ms_max", "propose_s")
TIMING_STEPS = ("solve_ms",)


def standin() -> StandInBuilding:
    """The stand-in building; logs ``<pid>`` to ``$CPBO_TEST_BUILD_LOG`` when it is set."""
    log = os.environ.get(LOG_VAR)
    if log:
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
    return StandInBuilding()


def configs(arx_path: str | Path) -> list[tuning.RunConfig]:
    """A baseline and two short tuned runs on the stand-in (a second or two each)."""
    common: dict[str, Any] = dict(
        n_days=2, warmup_start_day=41, arx_path=str(arx_path),
        building=SPEC, pbo=PBOSettings(grid_size=4), mapping_points=3,
    )  # fmt: skip
    return [
        tuning.RunConfig(method="baseline", **common),
        tuning.RunConfig(method="cpbo", occupant="comfort", seed=1, **common),
        tuning.RunConfig(method="pbo", occupant="energy", seed=1, **common),
    ]


def arx() -> ARXModel:
    """The stand-in's ARX model, recorded as fitted on the sweep's building (:data:`SPEC`: the
    same linear stand-in, made by :func:`standin`)."""
    return dataclasses.replace(standin_arx(), fitted_on={"stand_in": SPEC})


def summary(results: list[tuning.RunResult]) -> list[dict[str, Any]]:
    """Every number and theta a run stores but the wall-clock times, exactly (NaN as None,
    so that equal runs compare equal, also after a trip through JSON)."""

    def exact(df: pd.DataFrame, drop: tuple[str, ...]) -> dict[str, list]:
        df = df.drop(columns=[c for c in drop if c in df.columns])
        return {c: [None if (isinstance(v, float) and np.isnan(v)) else v
                    for v in df[c].tolist()] for c in df.columns}  # fmt: skip

    return [{"label": r.config.label(), "key": r.key, "days": exact(r.days, TIMING_DAYS),
             "mapping": exact(r.mapping, ()), "steps": exact(r.steps, TIMING_STEPS)}
            for r in results]  # fmt: skip


def computed(log: Path) -> int:
    """How many runs were computed (stand-in buildings created) since ``log`` was made."""
    return len(log.read_text().splitlines()) if log.exists() else 0


def main(argv: list[str]) -> int:
    cache, arx, n_workers, out = argv
    os.environ[config.ENV_RESULTS_DIR] = cache  # the results folder of tuning.sweep

    def command() -> None:
        s = tuning.sweep(configs(arx), n_workers=int(n_workers))
        Path(out).write_text(json.dumps({"runs": summary(s.runs), "computed": s.computed}))

    return config.run_command("fault_sweep", command)  # as the package's commands do


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
