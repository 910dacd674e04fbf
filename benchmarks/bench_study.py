"""Cost of the study of notebook 06 (target: the full study <= 45 minutes on this 2-core
machine), measured on its parts and extrapolated.

Measured in this run, on a fresh temporary cache:

1. the clairvoyant's candidate day: ``--candidates`` distinct controllers of one occupied
   day simulated from the same saved state in this process (core-seconds per candidate day),
   and the same candidates through ``cpbo_lite.dispatch`` (wall per day, so the per-day cost
   of starting the workers is in it);
2. tuning runs of 1 and ``--days`` days in this process (the marginal closed-loop day, and
   the run's fixed cost), and the tuner's proposals over a whole run, timed directly.

The full study's cost is then: the clairvoyant and regret runs' occupied days x distinct
controllers x (1) / cores + their per-day dispatch overhead, plus the tuning runs the study
adds to the paper's x 60 days x (2) / cores. Printed: each part, the total against the
target, and the ratio dispatch / in-process of the candidates (the parallel speed-up).

Usage::

    .venv/bin/python benchmarks/bench_study.py              # defaults: 12 candidates, 6 days
    .venv/bin/python benchmarks/bench_study.py --candidates 24 --days 5
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time

import numpy as np

from cpbo_lite import clairvoyant, config, dispatch, schedule, study, tuning
from cpbo_lite.pbo import PBOSettings, PreferenceTuner

TARGET_S = 45 * 60.0


def occupied_days(run: tuning.RunConfig) -> int:
    """The occupied days of a run's tuning period."""
    return sum(schedule.occupied_day(run.start_day + d, run.protocol) for d in range(run.n_days))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--candidates", type=int, default=12, help="candidate controllers timed")
    ap.add_argument("--days", type=int, default=6, help="days of the longer timed tuning run")
    ap.add_argument("--cores", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--arx", default=config.FULL.arx_model, help="ARX model file")
    args = ap.parse_args()
    sizes = study.FULL
    full = config.run_sizes(False)
    run = tuning.RunConfig(method="cpbo", occupant="energy", seed=0, n_days=full.n_days,
                           arx_path=args.arx, pbo=PBOSettings(grid_size=full.grid_size))  # fmt: skip

    with tempfile.TemporaryDirectory(prefix="cpbo_study_bench_") as cache:
        # 1. candidate days from one saved state
        chain = clairvoyant._Chain(clairvoyant.ClairvoyantConfig(run=run, occupant="energy"), cache)
        try:
            start = chain.start(run.start_day)
            thetas, groups = chain.candidates(start)
            reps = [tuple(float(v) for v in thetas[g[0]]) for g in groups]
            n_groups = len(groups)
            tasks = [(start, th, config.STEPS_PER_DAY) for th in reps[: args.candidates]]
            # the first opens this process's building and loads the PMV model: not timed
            clairvoyant.candidate_scores(clairvoyant.candidate_day(tasks[0]), start)
            t0 = time.perf_counter()
            for t in tasks:
                clairvoyant.candidate_scores(clairvoyant.candidate_day(t), start)
            serial_s = (time.perf_counter() - t0) / len(tasks)
            t0 = time.perf_counter()
            list(dispatch.map_as_completed(clairvoyant.candidate_day, tasks))
            dispatched_s = time.perf_counter() - t0
        finally:
            chain.close()
        # 2. tuning runs of 1 and --days days: the marginal closed-loop day without the
        # tuner, and the run's fixed cost (opening the FMU, loading the warm-up)
        short = dataclasses.replace(run, n_days=1, seed=10_000)
        tuning.run(short, cache_dir=cache)  # stores the warm-up state the next ones load
        walls, proposes = [], []
        for n, seed in ((1, 10_001), (args.days, 10_002)):
            t0 = time.perf_counter()
            res = tuning.simulate(dataclasses.replace(run, n_days=n, seed=seed),
                                  warm_up_store=cache)  # fmt: skip
            walls.append(time.perf_counter() - t0)
            proposes.append(float(res.days["propose_s"].sum()))
        day_s = (walls[1] - proposes[1] - walls[0] + proposes[0]) / max(args.days - 1, 1)
        fixed_s = walls[0] - proposes[0] - day_s
    # the tuner's cost over a whole run: its proposals on the occupied days, timed directly
    tuner = PreferenceTuner(run.pbo, contextual=True, seed=0)
    rng = np.random.default_rng(0)
    n_prop = occupied_days(run)
    t0 = time.perf_counter()
    for t in range(n_prop):
        tuner.propose(float(rng.uniform(-5.0, 10.0)))
        if t:
            tuner.observe(int(rng.random() < 0.5))
    tuner_s = time.perf_counter() - t0
    run_s = fixed_s + full.n_days * day_s + tuner_s

    occ_days = occupied_days(run)
    chains = 2 + (len(sizes.regret_occupants) * 2 if sizes.regret_seed is not None else 0)
    per_day_overhead = max(dispatched_s - len(tasks) * serial_s / args.cores, 0.0)
    clair_s = chains * occ_days * n_groups * serial_s / args.cores + occ_days * per_day_overhead
    n_new = (
        (sizes.n_seeds - sizes.paper_seeds) * 4
        + len(sizes.noise_factors) * 2 * 2 * sizes.noise_seeds
        + len(study.VARIED_SETTINGS) * len(sizes.setting_factors) * 2 * sizes.setting_seeds
    )
    runs_s = n_new * run_s / args.cores
    total = clair_s + runs_s
    print(f"distinct controllers per occupied day: {n_groups} (of {len(chain.grid)} grid points)")
    print(f"candidate day in process: {serial_s:.3f} core-s; {len(tasks)} through dispatch: "
          f"{dispatched_s:.1f} s wall (speed-up {len(tasks) * serial_s / dispatched_s:.2f}x on "
          f"{args.cores} cores, per-call overhead {per_day_overhead:.1f} s)")
    print(f"tuning run of {full.n_days} days: {run_s:.1f} core-s = fixed {fixed_s:.1f} s + "
          f"{full.n_days} x {day_s:.3f} s per closed-loop day + the tuner's {n_prop} "
          f"proposals {tuner_s:.1f} s")
    print(f"full study: {chains} clairvoyant/regret runs x {occ_days} occupied days x {n_groups} "
          f"candidates -> {clair_s / 60:.1f} min; {n_new} new tuning runs "
          f"-> {runs_s / 60:.1f} min")
    print(f"full study estimate: {total / 60:.1f} min on {args.cores} cores "
          f"(target {TARGET_S / 60:.0f} min; ratio {total / TARGET_S:.2f})")
    if not np.isfinite(total):
        raise SystemExit("the estimate is not finite")


if __name__ == "__main__":
    main()
