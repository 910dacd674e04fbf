"""Benchmark of the emulator FMU: 60 days at 900 s steps with the valve overridden every step.

Run: ``.venv/bin/python benchmarks/bench_fmu.py`` (target: <= 2 s wall time on the project
machine). Printed alongside, measured in the same run: the same 60 days through raw fmpy calls
(no wrapper, no history), so the ratio shows the cost of :class:`cpbo_lite.building.Building`,
and the same days under the FMU's own baseline control (no overrides).
"""

from __future__ import annotations

import tempfile
import time

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cpbo_lite import config
from cpbo_lite.building import Building, ensure_fmu

DAYS = 60
START_S = 42 * config.DAY_S
N = DAYS * config.STEPS_PER_DAY
TARGET_S = 2.0


def valves(seed: int = 0) -> np.ndarray:
    """The override sequence: random valve positions, one per step."""
    return np.random.default_rng(seed).uniform(size=N)


def wrapper_run(overrides: bool) -> float:
    """Wall time [s] of 60 days through the Building wrapper (with its history)."""
    v = valves()
    with Building(ensure_fmu()) as b:
        b.reset(START_S)
        tic = time.perf_counter()
        for k in range(N):
            b.step({"oveValRad_u": float(v[k])} if overrides else None)
        _ = b.history
        return time.perf_counter() - tic


def raw_run() -> float:
    """Wall time [s] of the same 60 days with overrides through raw fmpy calls."""
    path = ensure_fmu()
    md = read_model_description(str(path))
    vr = {x.name: x.valueReference for x in md.modelVariables}
    outs = [x.valueReference for x in md.modelVariables if x.causality == "output"]
    tmp = tempfile.TemporaryDirectory(prefix="bench_fmu_")
    d = extract(str(path), tmp.name)
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="raw")  # fmt: skip
    s.instantiate()
    s.setupExperiment(startTime=START_S)
    s.enterInitializationMode()
    s.exitInitializationMode()
    v = valves()
    t = float(START_S)
    tic = time.perf_counter()
    s.setBoolean([vr["oveValRad_activate"]], [True])
    for k in range(N):
        s.setReal([vr["oveValRad_u"]], [float(v[k])])
        s.doStep(t, float(config.STEP_S))
        t += config.STEP_S
        s.getReal(outs)
    dt = time.perf_counter() - tic
    s.terminate()
    s.freeInstance()
    tmp.cleanup()
    return dt


def main() -> None:
    wrapper_run(True)  # warm caches (extraction, library loading)
    t_wrap = min(wrapper_run(True) for _ in range(3))
    t_raw = min(raw_run() for _ in range(3))
    t_base = min(wrapper_run(False) for _ in range(3))
    print(f"60 days at 900 s, valve override every step, Building wrapper: {t_wrap:.3f} s "
          f"(target <= {TARGET_S} s: {'met' if t_wrap <= TARGET_S else 'MISSED'})")  # fmt: skip
    print(f"  same through raw fmpy calls (reference):   {t_raw:.3f} s; "
          f"wrapper / raw = {t_wrap / t_raw:.2f}")  # fmt: skip
    print(f"  wrapper without overrides (baseline PI):   {t_base:.3f} s; "
          f"with / without = {t_wrap / t_base:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
