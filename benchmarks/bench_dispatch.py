"""Throughput of one small sweep on each backend: closed-loop days per core-second.

The same sweep (a baseline and seeds x {static, contextual PBO} x {energy, comfort} runs of a
few days on our FMU, ``cpbo_lite.tuning.sweep_configs``) is computed from scratch by
``run_sweep`` on

- the process pool with 2 workers (the default backend; the reference of the ratios),
- this process alone (``n_workers=1``),
- a local Dask cluster of 1 worker and of 2 workers (``backend="local"``, started per sweep),

each into a fresh results folder that already holds the warm-up's end state (as after a first
sweep, so every backend computes the same runs). A backend's core-seconds are its wall time
times its workers; its throughput is the closed-loop days computed (tuning days and baseline
days, not the warm-up) per core-second, printed also per CPU-second actually used (this
process and its workers, ``getrusage``), which stays fair when other work shares the cores;
the ratios are against the process pool, measured in the same run (which is measured again
last, to show how much the machine's load drifted). The start-up cost is measured apart: the wall time of one trivial
task per worker on each backend (a local cluster's start and shutdown against the pool's).
The runs' numbers are compared across backends too (they must be identical).

Printed last: the core-seconds per run of the process pool's sweep against the same runs in
this process (target: at most :data:`TARGET_SWEEP_RATIO` times), by wall time x workers
and by CPU time, with what a worker pays once per sweep apart from its runs: its start-up
(spawn, imports) and the first PPD of its process (pythermalcomfort's import).

Usage::

    make bench                                                 # all benchmarks
    OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_dispatch.py
    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_dispatch.py --days 20

One BLAS thread, as ``make`` sets it (the workers get one whatever it is; "this process
alone" runs with this process's setting, which the first line prints).

The ARX model is the committed one, recorded as fitted on the FMU built here (the numbers
measure throughput, not the paper's results).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import shutil
import tempfile
import time
from pathlib import Path

from cpbo_lite import config, dispatch, runstore, tuning
from cpbo_lite.arx import load_model, save_model
from cpbo_lite.building import building_record, ensure_fmu
from cpbo_lite.pbo import PBOSettings

#: (name, backend, workers) of the measured sweeps; the first is the ratios' reference.
BACKENDS: tuple[tuple[str, str, int], ...] = (
    ("process pool, 2 workers", "process", 2),
    ("this process alone", "process", 1),
    ("local Dask cluster, 1 worker", "local", 1),
    ("local Dask cluster, 2 workers", "local", 2),
    ("process pool, 2 workers (again)", "process", 2),  # the load's drift during the run
)
#: Core-seconds per run in a sweep over those of the same run in this process, at most.
TARGET_SWEEP_RATIO = 1.15
TIMING = ("mpc_solve_ms_median", "mpc_solve_ms_p95", "mpc_solve_ms_max", "propose_s")


def nothing(x: int) -> int:
    """The trivial task of the start-up measurement."""
    return x


def cpu_s() -> float:
    """CPU time of this process and of its finished children (the workers) [s]."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def first_ppd(x: int) -> int:
    """The task that measures a worker's first PPD (which imports pythermalcomfort)."""
    from cpbo_lite.occupants import ppd_percent

    ppd_percent(22.0)
    return x


def startup(backend: str, n_workers: int, task=nothing) -> tuple[float, float]:
    """Wall and CPU time of one trivial ``task`` per worker: the backend's start and shutdown
    [s]."""
    t0, c0 = time.perf_counter(), cpu_s()
    list(dispatch.map_as_completed(task, range(n_workers), backend=backend,
                                   n_workers=n_workers, progress=False))  # fmt: skip
    return time.perf_counter() - t0, cpu_s() - c0


def numbers(results: list[tuning.RunResult]) -> list:
    """The runs' days (but wall-clock columns), mappings and trajectories, for comparison."""
    return [(r.days.drop(columns=list(TIMING)).to_json(), r.mapping.to_json(),
             r.steps.drop(columns=["solve_ms"]).to_json()) for r in results]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--days", type=int, default=8)
    ap.add_argument("--grid", type=int, default=config.QUICK.grid_size)
    args = ap.parse_args()

    fmu = ensure_fmu()
    with tempfile.TemporaryDirectory(prefix="cpbo_bench_dispatch_") as tmp:
        root = Path(tmp)
        model = load_model(config.resolve(config.FULL.arx_model))
        arx = save_model(dataclasses.replace(model, fitted_on=building_record(fmu_path=fmu)),
                         root / "arx.json")  # fmt: skip
        configs = tuning.sweep_configs(seeds=range(args.seeds), n_days=args.days,
                                       fmu_path=str(fmu), arx_path=str(arx),
                                       pbo=PBOSettings(grid_size=args.grid))  # fmt: skip
        days = args.days * len(configs)
        n_runs = len(tuning.unique_configs(configs))  # (while the ARX file is there)
        print(f"sweep: {len(configs)} runs x {args.days} days = {days} closed-loop days on "
              f"{fmu.name}, grid {args.grid}; {dispatch.default_workers()} cores, load "
              f"average {os.getloadavg()[0]:.1f}, OPENBLAS_NUM_THREADS="
              f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")  # fmt: skip

        # the warm-up's end state, stored once and copied into every backend's folder
        seed = root / "warm"
        tuning.run(dataclasses.replace(configs[0], n_days=1), cache_dir=seed, warn=False)
        warm = [p for p in seed.iterdir() if p.name.startswith("warmup-")]

        rows, ref_numbers = [], None
        for k, (name, backend, n) in enumerate(BACKENDS):
            cache = root / f"{k}-{backend}-{n}"
            cache.mkdir()
            for p in warm:
                shutil.copytree(p, cache / p.name)
            t0, c0 = time.perf_counter(), cpu_s()
            res = tuning.run_sweep(configs, n_workers=n, cache_dir=cache, progress=False,
                                   backend=backend)  # fmt: skip
            wall, cpu = time.perf_counter() - t0, cpu_s() - c0
            got = numbers(res)
            ref_numbers = ref_numbers or got
            rows.append((name, n, wall, cpu, got == ref_numbers))
            assert all(runstore.is_cached(c, cache) for c in configs)

    # core-seconds: wall x workers (what the backend holds) and the CPU time it used (fair
    # when other work shares the cores)
    ref_wall, ref_cpu = days / (rows[0][2] * rows[0][1]), days / rows[0][3]
    print(f"{'backend':32s} {'wall s':>7s} {'wall x workers':>14s} {'CPU s':>6s} "
          f"{'days/core-s (ratio)':>20s} {'days/CPU-s (ratio)':>19s}  identical")  # fmt: skip
    for name, n, wall, cpu, same in rows:
        thr_w, thr_c = days / (wall * n), days / cpu
        print(f"{name:32s} {wall:7.1f} {wall * n:14.1f} {cpu:6.1f} {thr_w:12.2f} "
              f"({thr_w / ref_wall:4.2f}) {thr_c:11.2f} ({thr_c / ref_cpu:4.2f})  {same}")

    (pw, pc), (l1w, l1c), (l2w, l2c) = (startup("process", 2), startup("local", 1),
                                        startup("local", 2))  # fmt: skip
    print(f"start-up and shutdown, one trivial task per worker (wall / CPU s): process pool "
          f"(2 workers) {pw:.2f} / {pc:.2f}, local Dask cluster (1 worker) {l1w:.2f} / {l1c:.2f},"
          f" (2 workers) {l2w:.2f} / {l2c:.2f}: a 2-worker local cluster costs {l2w - pw:+.2f} s"
          f" wall and {l2c - pc:+.2f} CPU s more than the pool per sweep")  # fmt: skip
    (_, n_pool, w_pool, c_pool, _), (_, _, w_here, c_here, _) = rows[0], rows[1]
    ppd_w, ppd_c = startup("process", 2, first_ppd)
    core, core_here = w_pool * n_pool / n_runs, w_here / n_runs
    ratio = core / core_here
    print(f"core-seconds per run ({n_runs} runs): sweep on the process pool {core:.2f} "
          f"(wall x {n_pool} workers), CPU {c_pool / n_runs:.2f}; the same runs in this process "
          f"{core_here:.2f}, CPU {c_here / n_runs:.2f}; ratio {ratio:.2f} by wall x workers, "
          f"{c_pool / c_here:.2f} by CPU (target <= {TARGET_SWEEP_RATIO}: "
          f"{'met' if ratio <= TARGET_SWEEP_RATIO else 'MISSED'}); once per sweep and worker: "
          f"start-up {pc / 2:.2f} CPU s, the first PPD {max(ppd_c - pc, 0.0) / 2:.2f} CPU s")
    if not all(r[4] for r in rows):
        raise SystemExit("the backends' numbers differ")


if __name__ == "__main__":
    main()
