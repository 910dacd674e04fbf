"""Benchmark of the closed loop: one tuning run of notebook 04's configuration, per day.

Run:  .venv/bin/python benchmarks/bench_closed_loop.py [--days 60] [--method cpbo]

One contextual-PBO run for the comfort occupant (seed 0, 20 x 20 grid, the ARX model of
notebook 01, our FMU) is simulated and stored in a temporary results folder, exactly as a
sweep does (:func:`cpbo_lite.tuning.run`), with timers wrapped around the parts of a day.
Printed:

* the median closed-loop day [ms] of the same run repeated without the timers, target
  <= 50 ms. A day is a calendar day from the first proposal on: 96 MPC steps on the FMU, the
  day's metrics and, on an occupied day, the tuner's proposal and update; the weekends'
  days have no proposal, so the median is an occupied day's;
* the time of every part per calendar day and its share of the run (the breakdown of the
  profile that motivated this benchmark); the timers add about 1 us per wrapped call;
* as the reference measured in the same run, the floor of an occupied day without any glue:
  96 bare FMU steps (fmpy calls only) + 96 bare HiGHS re-solves (cost, bounds, run,
  solution) of the LPs this run solved, replayed on one warm-started model + the tuner's
  mean time per occupied day, and the ratio of the median day to it;
* per MPC step, the MPC's Python side and the FMU wrapper's time over the bare FMU step
  (Building.step with the timers, less the bare step measured after the run), against
  their targets.

The warm-up (baseline control before the first tuning day), storing the run and the first
PPD of the process (which imports pythermalcomfort) are reported on their own lines and not
counted in the days.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as make and the sweep's workers set it

import highspy  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_mpc import bare_highspy  # noqa: E402 (this folder: the same replay)

from cpbo_lite import config, engine, runstore, tuning  # noqa: E402
from cpbo_lite.arx import load_model  # noqa: E402
from cpbo_lite.building import Building  # noqa: E402
from cpbo_lite.mpc import MPCController, MPCSettings  # noqa: E402
from cpbo_lite.occupants import ppd_percent  # noqa: E402
from cpbo_lite.pbo import PBOSettings, PreferenceTuner  # noqa: E402
from cpbo_lite.schedule import occupied_day  # noqa: E402

TARGET_DAY_MS = 50.0
#: Targets per MPC step [us]: the MPC's Python side (free response, bounds, controller,
#: without HiGHS's calls) and the FMU wrapper over the raw fmpy step.
TARGET_MPC_GLUE_US = 40.0
TARGET_WRAPPER_US = 15.0
#: highspy calls of a solve other than run() (wrapped on the class, timed together).
HIGHSPY_CALLS = ("changeColsCost", "changeRowsBounds", "setOptionValue", "getRunTime",
                 "getModelStatus", "getInfoValue", "getSolution", "getObjectiveValue")  # fmt: skip


class Timers:
    """Accumulated wall time [s] and calls per part; wraps methods on their classes."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._saved: list[tuple[object, str, object]] = []

    def wrap(self, owner: object, name: str, part: str) -> None:
        fn = getattr(owner, name)
        total, calls = self.total, self.calls

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                total[part] += time.perf_counter() - t0
                calls[part] += 1

        self._saved.append((owner, name, owner.__dict__.get(name, fn)))
        setattr(owner, name, timed)

    def restore(self) -> None:
        for owner, name, fn in reversed(self._saved):
            setattr(owner, name, fn)
        self._saved.clear()


class DayMarks:
    """The calendar days of a run's tuning: day 1 starts at the first proposal (the warm-up
    is over) and every day ends when its metrics are computed (:func:`tuning.day_metrics`,
    once per calendar day, occupied or not), so that a run of ``n_days`` gives ``n_days``
    days of 96 steps each (weekends too, whose days have no proposal). Installed on top of
    any timers, whose totals are snapshotted at each mark."""

    def __init__(self, timers: Timers | None = None) -> None:
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self.parts: list[dict[str, float]] = []
        self._timers = timers
        self._saved: list[tuple[object, str, object]] = []

    def _mark(self) -> None:
        self.wall.append(time.perf_counter())
        self.cpu.append(time.process_time())
        if self._timers is not None:
            self.parts.append(dict(self._timers.total))

    def install(self) -> None:
        propose, metrics = PreferenceTuner.propose, tuning.day_metrics

        def first_propose(tuner, z):
            if not self.wall:
                self._mark()
            return propose(tuner, z)

        def day_metrics(*args, **kwargs):
            out = metrics(*args, **kwargs)
            if self.wall:  # (not the warm-up's)
                self._mark()
            return out

        self._saved = [(PreferenceTuner, "propose", propose), (tuning, "day_metrics", metrics)]
        PreferenceTuner.propose, tuning.day_metrics = first_propose, day_metrics

    def remove(self) -> None:
        for owner, name, fn in self._saved:
            setattr(owner, name, fn)
        self._saved.clear()


def instrumented_run(
    cfg: tuning.RunConfig, cache: Path
) -> tuple[dict[str, float], DayMarks, dict[str, list[np.ndarray]]]:
    """Run ``cfg`` through :func:`tuning.run` with timers; returns the time of each part
    over the tuning days [s] (and of the warm-up and the storing), the days' marks and the
    LPs HiGHS was given."""
    t = Timers()
    captured: dict[str, list[np.ndarray]] = {"cost": [], "row_lo": [], "row_up": []}
    t.wrap(highspy.Highs, "run", "highs_run")
    for name in HIGHSPY_CALLS:
        t.wrap(highspy.Highs, name, "highspy_calls")
    t.wrap(MPCController, "act", "controller_act")
    t.wrap(MPCController, "observe", "controller_observe")
    t.wrap(engine.ForecastReader, "__call__", "forecast")
    t.wrap(FMU2Slave, "doStep", "fmu_dostep")
    t.wrap(Building, "step", "building_step")
    t.wrap(engine, "run_steps", "run_steps")
    t.wrap(tuning, "_warm_up", "warm_up")
    t.wrap(PreferenceTuner, "propose", "pbo")
    t.wrap(PreferenceTuner, "observe", "pbo")
    t.wrap(tuning, "day_metrics", "metrics")
    t.wrap(runstore, "write_run", "store")
    marks = DayMarks(t)
    marks.install()  # on top of the timers: a day's mark comes after its metrics' timer
    # capture the LPs as HiGHS receives them (copies: the MPC reuses its buffers; the
    # copying, ~1 us a solve, counts as the MPC's Python side)
    change_cost, change_bounds = highspy.Highs.changeColsCost, highspy.Highs.changeRowsBounds

    def cap_cost(self, n, idx, cost):
        captured["cost"].append(np.array(cost, float))
        return change_cost(self, n, idx, cost)

    def cap_bounds(self, n, idx, lo, up):
        captured["row_lo"].append(np.array(lo, float))
        captured["row_up"].append(np.array(up, float))
        return change_bounds(self, n, idx, lo, up)

    highspy.Highs.changeColsCost, highspy.Highs.changeRowsBounds = cap_cost, cap_bounds
    t0 = time.perf_counter()
    try:
        tuning.run(cfg, cache_dir=cache, force=True)
    finally:
        marks.remove()
        t.restore()  # (also drops the capturing wrappers, which sit on the timed ones)
    t.total["wall"] = time.perf_counter() - t0
    before, after = marks.parts[0], marks.parts[-1]
    days = {k: after.get(k, 0.0) - before.get(k, 0.0) for k in after}
    days["store"] = t.total["store"]
    days["warm_up"] = t.total["warm_up"]
    return days, marks, captured


def plain_days(cfg: tuning.RunConfig, cache: Path) -> DayMarks:
    """The days of ``cfg`` run again without the timers (only the days are marked): the
    days as a sweep runs them."""
    marks = DayMarks()
    marks.install()
    try:
        tuning.run(cfg, cache_dir=cache, force=True)
    finally:
        marks.remove()
    return marks


def bare_highs_us(captured: dict[str, list[np.ndarray]], settings: MPCSettings, model) -> np.ndarray:
    """Per-solve wall time [us] of bare highspy on the captured LPs (cost, bounds, run and
    the solution, on one warm-started model built as the MPC builds it): the replay of
    ``bench_mpc.py``."""
    lps = list(zip(captured["cost"], captured["row_lo"], captured["row_up"], strict=True))
    times, _ = bare_highspy(model, lps, settings)
    return 1e6 * times


def bare_fmu_us(n_steps: int, start_s: float) -> np.ndarray:
    """Per-step wall time [us] of the FMU through raw fmpy calls (set the valve and its
    activation, doStep, read the outputs), as the floor of :class:`Building.step`."""
    path = config.fmu_path()
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    with tempfile.TemporaryDirectory(prefix="bench_cl_fmu_") as tmp:
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path), tmp),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="raw")  # fmt: skip
        s.instantiate()
        s.setupExperiment(startTime=start_s)
        s.enterInitializationMode()
        s.exitInitializationMode()
        v = np.random.default_rng(0).uniform(size=n_steps)
        t, dt = float(start_s), float(config.STEP_S)
        times = []
        for k in range(n_steps):
            t0 = time.perf_counter()
            s.setReal([vr["oveValRad_u"]], [float(v[k])])
            s.setBoolean([vr["oveValRad_activate"]], [True])
            s.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            s.getReal(outs)
            times.append(time.perf_counter() - t0)
            t += dt
        s.terminate()
        s.freeInstance()
    return 1e6 * np.array(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--days", type=int, default=config.TUNING_DAYS)
    ap.add_argument("--method", default="cpbo", choices=tuning.TUNED_METHODS)
    ap.add_argument("--occupant", default="comfort")
    ap.add_argument("--grid", type=int, default=config.FULL.grid_size)
    ap.add_argument("--arx", default=config.FULL.arx_model)
    args = ap.parse_args()
    cfg = tuning.RunConfig(method=args.method, occupant=args.occupant, seed=0,
                           n_days=args.days, arx_path=args.arx,
                           pbo=PBOSettings(grid_size=args.grid))  # fmt: skip
    print(f"run: {cfg.label()}, {args.days} days from day {cfg.start_day}, "
          f"{args.grid}x{args.grid} grid, FMU {config.fmu_path().name}, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    t0 = time.perf_counter()
    ppd_percent(22.0)  # a worker pays this once, in its first run: not a part of each day
    print(f"first PPD of the process (imports pythermalcomfort): "
          f"{time.perf_counter() - t0:.2f} s, once")
    with tempfile.TemporaryDirectory(prefix="bench_cl_") as tmp:
        T, timed_marks, captured = instrumented_run(cfg, Path(tmp))
        plain = plain_days(cfg, Path(tmp))
        model = load_model(cfg.resolved("arx_path"))
        building = tuning.make_building(cfg)
        t0 = time.perf_counter()
        tuning._warm_up(building, cfg, model.n, tmp)  # the saved end state, as later runs
        reused_s = time.perf_counter() - t0
        building.close()
    days_s = np.diff(timed_marks.wall)
    D = len(days_s)
    steps = D * config.STEPS_PER_DAY
    day_total = float(days_s.sum())
    mpc_glue = T["controller_act"] + T["controller_observe"] - T["highs_run"] - T["highspy_calls"]
    loop = T["run_steps"] - T["forecast"] - T["building_step"] - T["controller_act"] \
        - T["controller_observe"]  # fmt: skip
    parts = {
        "HiGHS run() itself": T["highs_run"],
        "highspy calls (cost, bounds, time limit, status, solution)": T["highspy_calls"],
        "MPC Python side (free response, bounds, controller)": mpc_glue,
        "forecast reader": T["forecast"],
        "FMU doStep": T["fmu_dostep"],
        "FMU wrapper (Building.step without doStep)": T["building_step"] - T["fmu_dostep"],
        "step loop (columns, policy glue, day's table)": loop,
        "PBO proposal and update": T["pbo"],
        "day metrics (PPD, cost)": T["metrics"],
    }
    parts["rest of the day (stored rows, occupant, bookkeeping)"] = day_total - sum(parts.values())
    print(f"warm-up: {1e3 * T['warm_up']:.0f} ms computed and saved (the first run of a "
          f"sweep), {1e3 * reused_s:.0f} ms reused (every later run); storing the run: "
          f"{1e3 * T['store']:.0f} ms")
    print(f"{'part':<60}{'share':>7}{'ms/day':>9}")
    for name, v in parts.items():
        print(f"{name:<60}{100 * v / day_total:>6.0f}%{1e3 * v / D:>9.1f}")
    print(f"{'total (with the timers)':<60}{'':>7}{1e3 * day_total / D:>9.1f}")
    timed_med = 1e3 * float(np.median(days_s))
    plain_wall = np.diff(plain.wall)
    med = 1e3 * float(np.median(plain_wall))
    cpu = 1e3 * float(np.median(np.diff(plain.cpu)))
    print(f"closed-loop day: median {med:.1f} ms wall over {len(plain_wall)} calendar days "
          f"({steps} MPC steps), the run repeated without the timers (with them: "
          f"{timed_med:.1f} ms); target <= {TARGET_DAY_MS:.0f} ms: "
          f"{'met' if med <= TARGET_DAY_MS else 'MISSED'}")
    print(f"  (median CPU time of this process per day: {cpu:.1f} ms, with the timers "
          f"{1e3 * float(np.median(np.diff(timed_marks.cpu))):.1f} ms; a wall time well above it "
          f"means the cores were shared: load average now "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())})")

    hs = bare_highs_us(captured, cfg.mpc, model)
    fm = bare_fmu_us(min(steps, 20 * config.STEPS_PER_DAY), cfg.start_day * config.DAY_S)
    n_occupied = sum(occupied_day(cfg.start_day + d, cfg.protocol) for d in range(D))
    pbo_day = 1e3 * T["pbo"] / max(n_occupied, 1)
    floor = config.STEPS_PER_DAY * (np.median(hs) + np.median(fm)) / 1e3 + pbo_day
    glue_us = 1e6 * mpc_glue / steps
    wrapper_us = 1e6 * T["building_step"] / steps - float(np.median(fm))
    print(f"per MPC step: the MPC's Python side {glue_us:.0f} us (target <= "
          f"{TARGET_MPC_GLUE_US:.0f} us: {'met' if glue_us <= TARGET_MPC_GLUE_US else 'MISSED'}),"
          f" the FMU wrapper {wrapper_us:.0f} us over the bare step (target <= "
          f"{TARGET_WRAPPER_US:.0f} us: {'met' if wrapper_us <= TARGET_WRAPPER_US else 'MISSED'});"
          " both with the timers' own ~1 us a wrapped call")
    print(f"reference (same run): bare HiGHS {np.median(hs):.0f} us/solve on the {hs.size} "
          f"captured LPs, bare FMU {np.median(fm):.0f} us/step, PBO {pbo_day:.1f} ms per "
          f"occupied day: floor {floor:.1f} ms/day; measured day / floor = {med / floor:.2f}")


if __name__ == "__main__":
    main()
