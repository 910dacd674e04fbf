"""Every benchmark in ``benchmarks/`` still runs: each is started at its smallest size in a
fresh interpreter, the way ``make bench`` starts it, and must exit 0 and print its figures.

The benchmarks are not part of the tests' timing (speed targets live in the benchmarks
themselves); this only keeps them from rotting when the package they measure changes (a
renamed setting made ``make bench`` stop at its first benchmark once, unnoticed by the tests).
A new benchmark must be given its smallest arguments here, or this test fails and says so.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cpbo_lite import config

BENCH_DIR = config.repo_root() / "benchmarks"

#: The smallest run of each benchmark that still goes through all of its code paths.
SMALL_ARGS: dict[str, list[str]] = {
    "bench_closed_loop.py": ["--days", "1", "--grid", "4", "--arx", "{arx}"],
    "bench_dispatch.py": ["--seeds", "1", "--days", "1", "--grid", "4"],
    "bench_fmu.py": [],
    "bench_mpc.py": ["--days", "1", "--rebuild-steps", "3", "--repeat", "1", "--arx", "{arx}"],
    "bench_pbo.py": ["--n-ref", "3", "--n-ipopt", "3", "--repeats", "1"],
    "bench_study.py": ["--candidates", "2", "--days", "2", "--arx", "{arx}"],
    "bench_sweep.py": ["--days", "1", "--seeds", "1", "--grid", "4", "--workers", "1",
                       "--arx", "{arx}"],  # fmt: skip
}


def test_every_benchmark_has_small_arguments() -> None:
    found = sorted(p.name for p in BENCH_DIR.glob("bench_*.py"))
    missing = [name for name in found if name not in SMALL_ARGS]
    assert not missing, f"give these benchmarks their smallest arguments in SMALL_ARGS: {missing}"
    stale = [name for name in SMALL_ARGS if name not in found]
    assert not stale, f"SMALL_ARGS names benchmarks that do not exist: {stale}"


@pytest.mark.parametrize("name", sorted(SMALL_ARGS))
def test_benchmark_runs_at_its_smallest_size(
    name: str, emulator_fmu: Path, emulator_arx: Path, tmp_path: Path
) -> None:
    env = dict(os.environ, CPBO_RESULTS_DIR=str(tmp_path / "results"),
               CPBO_FMU=str(emulator_fmu))  # fmt: skip
    args = [a.format(arx=emulator_arx) for a in SMALL_ARGS[name]]
    proc = subprocess.run(
        [sys.executable, str(BENCH_DIR / name), *args],
        cwd=config.repo_root(), env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    assert proc.stdout.strip(), f"{name} printed nothing"
