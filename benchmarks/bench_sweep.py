"""Wall time of the paper's full tuning sweep (target: <= 15 minutes on this 2-core machine).

The sweep is one baseline run plus N seeds x {static, contextual PBO} x {energy, comfort}
occupants, 60 days each (``cpbo_lite.tuning.sweep_configs``), run by ``run_sweep`` in worker
processes. As a reference measured in the same run, one contextual-PBO run is first timed on
its own in this process; the printed ratio ``sweep / (runs x single run / workers)`` is the
parallel efficiency's inverse (1.0 = perfect scaling).

Usage::

    .venv/bin/python benchmarks/bench_sweep.py                     # fresh temporary cache
    .venv/bin/python benchmarks/bench_sweep.py --cache-dir data/results   # fill the real cache
    .venv/bin/python benchmarks/bench_sweep.py --days 5 --seeds 2  # a small check

With ``--cache-dir`` pointing at an existing cache, finished runs are loaded, not timed.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cpbo_lite import config, tuning
from cpbo_lite.pbo import PBOSettings

TARGET_S = 15 * 60.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", type=int, default=config.FULL.n_seeds)
    ap.add_argument("--days", type=int, default=config.FULL.n_days)
    ap.add_argument("--grid", type=int, default=config.FULL.grid_size)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--arx", default=config.FULL.arx_model)
    ap.add_argument("--cache-dir", default=None, help="results folder (default: a temporary one)")
    args = ap.parse_args()

    common = dict(n_days=args.days, arx_path=args.arx, pbo=PBOSettings(grid_size=args.grid))
    configs = tuning.sweep_configs(seeds=range(args.seeds), **common)
    with tempfile.TemporaryDirectory(prefix="cpbo_sweep_") as tmp:
        cache = Path(args.cache_dir) if args.cache_dir else Path(tmp)
        todo = tuning.pending(configs, cache)
        print(f"{len(tuning.unique_configs(configs))} runs, {len(todo)} to compute, "
              f"{args.days} days, {args.workers} workers, cache {cache}")

        ref_cfg = tuning.RunConfig(method="cpbo", occupant="comfort", seed=10_000, **common)
        t0 = time.perf_counter()
        tuning.simulate(ref_cfg)
        single_s = time.perf_counter() - t0
        print(f"reference: one contextual-PBO run in this process: {single_s:.1f} s")

        t0 = time.perf_counter()
        results = tuning.run_sweep(configs, n_workers=args.workers, cache_dir=cache)
        sweep_s = time.perf_counter() - t0

    walls = sorted(((r.meta.get("wall_s", float("nan")), r.config.label()) for r in results
                    if r.config in todo), reverse=True)
    if walls:
        print("slowest runs:", ", ".join(f"{lab} {w:.1f} s" for w, lab in walls[:3]))
    ideal = len(todo) * single_s / args.workers
    print(f"sweep: {sweep_s:.1f} s for {len(todo)} computed runs "
          f"(target {TARGET_S:.0f} s for the full sweep: {sweep_s / TARGET_S:.2f} of it)")
    if todo:
        print(f"ratio sweep / ideal parallel time of the reference: {sweep_s / ideal:.2f}")


if __name__ == "__main__":
    main()
