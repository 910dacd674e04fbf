"""Sweeps on Dask: the same runs, to the last bit, whatever computes them; the results folder
is written by the sweep's process only; a killed worker, Ctrl-C and a bad scheduler end in
the same numbers or a clear error.

The sweep of ``fault_sweep.py`` (a baseline and two tuned runs on the linear stand-in) runs in
this process, on a 1-worker and on a 2-worker local Dask cluster; a short sweep on our FMU
checks the warm-up's end state, which the workers compute and return, or receive from the
sweep when its results folder holds it.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fault_sweep import LOG_VAR, arx, computed, configs

from cpbo_lite import config, dispatch, runstore, tuning
from cpbo_lite.arx import load_model, save_model
from cpbo_lite.building import building_record, ensure_fmu
from cpbo_lite.pbo import PBOSettings

TESTS = Path(__file__).resolve().parent
#: Columns that hold wall-clock times, which differ between identical runs.
TIMING_DAYS = ("mpc_solve_ms_median", "mpc_solve_ms_p95", "mpc_solve_ms_max", "propose_s")
TIMING_STEPS = ("solve_ms",)


def stored_numbers(results: list[tuning.RunResult]) -> list[dict]:
    """Every number and theta a run stores but the wall-clock times, as exact floats."""

    def exact(df: pd.DataFrame, drop: tuple[str, ...]) -> dict:
        df = df.drop(columns=[c for c in drop if c in df.columns])
        return {c: [None if (isinstance(v, float) and np.isnan(v)) else v
                    for v in df[c].tolist()] for c in df.columns}  # fmt: skip

    return [{"label": r.config.label(), "key": r.key, "days": exact(r.days, TIMING_DAYS),
             "mapping": exact(r.mapping, ()), "steps": exact(r.steps, TIMING_STEPS)}
            for r in results]  # fmt: skip


def entries(cache: Path) -> list[str]:
    return sorted(p.name for p in cache.iterdir() if not p.name.startswith("."))


@pytest.fixture(scope="module")
def arx_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("arx") / "arx_standin.json"
    save_model(arx(), path)
    return path


@pytest.fixture(scope="module")
def in_process(arx_file, tmp_path_factory) -> list[dict]:
    """The stand-in sweep computed in this process (the reference)."""
    cache = tmp_path_factory.mktemp("in_process")
    res = tuning.run_sweep(configs(arx_file), n_workers=1, cache_dir=cache, progress=False,
                           backend="process")  # fmt: skip
    return stored_numbers(res)


@pytest.mark.parametrize("n_workers", [1, 2])
def test_a_sweep_on_a_local_cluster_gives_the_same_numbers(n_workers, arx_file, in_process,
                                                           tmp_path, monkeypatch):  # fmt: skip
    cache = tmp_path / "cache"
    # the workers must not write the results folder: they write it only if they see it
    writes: list[str] = []
    real = runstore.write_run
    monkeypatch.setattr(runstore, "write_run",
                        lambda res, d=None: (writes.append(res.config.label()), real(res, d))[1])
    res = tuning.run_sweep(configs(arx_file), n_workers=n_workers, cache_dir=cache,
                           progress=False, backend="local")  # fmt: skip
    assert stored_numbers(res) == in_process
    # written by this process (the patched writer), every run once, and read back the same
    assert sorted(writes) == sorted(c.label() for c in configs(arx_file))
    again = [runstore.load_run(c, cache) for c in configs(arx_file)]
    assert stored_numbers(again) == in_process


def test_the_process_pool_gives_the_same_numbers(arx_file, in_process, tmp_path):
    res = tuning.run_sweep(configs(arx_file), n_workers=2, cache_dir=tmp_path,
                           progress=False, backend="process")  # fmt: skip
    assert stored_numbers(res) == in_process


def test_a_killed_dask_worker_changes_nothing(arx_file, in_process, tmp_path, monkeypatch):
    """Kill the worker computing the first run: the cluster computes it again elsewhere."""
    log = tmp_path / "build.log"
    monkeypatch.setenv(LOG_VAR, str(log))  # the workers inherit it: each run logs its pid
    out: dict = {}

    def sweep() -> None:
        try:
            out["res"] = tuning.run_sweep(configs(arx_file), n_workers=2,
                                          cache_dir=tmp_path / "cache", progress=False,
                                          backend="local")  # fmt: skip
        except BaseException as e:  # noqa: BLE001 - reported below
            out["error"] = e

    th = threading.Thread(target=sweep)
    th.start()
    try:
        t_end = time.monotonic() + 120
        while computed(log) < 1 and th.is_alive() and time.monotonic() < t_end:
            time.sleep(0.02)
        victim = int(log.read_text().split()[0])
        assert victim != os.getpid()
        os.kill(victim, signal.SIGKILL)
    finally:
        th.join(180)
    assert "error" not in out, out.get("error")
    assert stored_numbers(out["res"]) == in_process
    assert computed(log) > len(configs(arx_file))  # the killed worker's run was computed again


def test_ctrl_c_keeps_the_finished_runs(arx_file, in_process, tmp_path):
    """SIGINT to the sweep's process group (Ctrl-C at a terminal) during a sweep on a local
    cluster: the sweep stops with KeyboardInterrupt, every run that finished is stored, whole,
    nothing keeps running, and the resumed sweep gives the same numbers."""
    cache, log = tmp_path / "cache", tmp_path / "build.log"
    path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, LOG_VAR: str(log), "PYTHONPATH": path, config.ENV_DASK: "local"}
    proc = subprocess.Popen(
        [sys.executable, str(TESTS / "fault_sweep.py"), str(cache), str(arx_file), "1",
         str(tmp_path / "out.json")],
        cwd=TESTS, env=env, start_new_session=True, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        t_end = time.monotonic() + 120
        # interrupt once a run is stored and another one has started
        while time.monotonic() < t_end and proc.poll() is None and not (
            computed(log) >= 2 and cache.is_dir() and entries(cache)
        ):
            time.sleep(0.02)
        stored_before = entries(cache)
        os.killpg(proc.pid, signal.SIGINT)
        text, _ = proc.communicate(timeout=60)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert proc.returncode != 0 and "KeyboardInterrupt" in text, text
    assert set(stored_before) <= set(entries(cache))
    cfgs = configs(arx_file)
    kept = [c for c in cfgs if runstore.load_run(c, cache) is not None]
    assert kept, "no finished run was kept"
    res = tuning.run_sweep(cfgs, n_workers=1, cache_dir=cache, progress=False,
                           backend="process")  # fmt: skip
    assert stored_numbers(res) == in_process


def test_a_bad_scheduler_is_a_one_line_error(arx_file, tmp_path, monkeypatch):
    monkeypatch.setattr(dispatch, "CONNECT_TIMEOUT_S", 2.0)
    monkeypatch.setenv(config.ENV_DASK, "tcp://127.0.0.1:9")
    with pytest.raises(dispatch.SchedulerError, match=r"^cannot reach the Dask scheduler at "
                                                      r"tcp://127\.0\.0\.1:9[^\n]*$"):  # fmt: skip
        tuning.run_sweep(configs(arx_file), cache_dir=tmp_path, progress=False)
    monkeypatch.setenv(config.ENV_DASK, "my-laptop")
    with pytest.raises(ValueError, match="CPBO_DASK must be"):
        tuning.run_sweep(configs(arx_file), cache_dir=tmp_path, progress=False)
    assert not tmp_path.exists() or entries(tmp_path) == []


def test_a_worker_with_other_inputs_is_refused(arx_file, tmp_path, monkeypatch):
    """A worker that computes another key (another FMU, ARX model or code) is not stored."""
    cfg = configs(arx_file)[1]
    res = tuning.simulate(cfg)
    payload = {**cfg.key_payload(), "code_sha256": "0" * 64}
    other = dataclasses.replace(res, key="f" * 64)
    with pytest.raises(tuning.InputsChangedError, match=r"cpbo-comfort-s1.*code_sha256 differ"):
        tuning._store_returned(cfg, cfg.key_payload(), other, payload, tmp_path)
    assert runstore.load_run(cfg, tmp_path) is None


# --- our FMU: the warm-up's end state travels with the runs ---------------------------------
@pytest.fixture(scope="module")
def fmu(weather_file) -> Path:
    os.environ.setdefault("CPBO_WEATHER_FILE", str(weather_file))
    return ensure_fmu()


@pytest.fixture(scope="module")
def fmu_configs(fmu, tmp_path_factory) -> list[tuning.RunConfig]:
    """A baseline and two one-day tuned runs on our FMU after a three-day warm-up, with the
    committed ARX model recorded as fitted on the FMU built here."""
    model = load_model(config.resolve(config.FULL.arx_model))
    path = save_model(dataclasses.replace(model, fitted_on=building_record(fmu_path=fmu)),
                      tmp_path_factory.mktemp("arx_fmu") / "arx.json")  # fmt: skip
    common = dict(n_days=1, warmup_start_day=39, fmu_path=str(fmu), arx_path=str(path),
                  pbo=PBOSettings(grid_size=4), mapping_points=3)  # fmt: skip
    return [tuning.RunConfig(method="baseline", **common),
            tuning.RunConfig(method="cpbo", occupant="comfort", seed=0, **common),
            tuning.RunConfig(method="pbo", occupant="energy", seed=0, **common)]  # fmt: skip


def test_runs_on_our_fmu_are_the_same_on_a_cluster(fmu_configs, tmp_path):
    ref = stored_numbers(tuning.run_sweep(fmu_configs, n_workers=1, cache_dir=tmp_path / "a",
                                          progress=False, backend="process"))  # fmt: skip
    # the workers compute the warm-up and return it; the sweep stores it
    b = tmp_path / "b"
    got = tuning.run_sweep(fmu_configs, n_workers=2, cache_dir=b, progress=False,
                           backend="local")  # fmt: skip
    assert stored_numbers(got) == ref
    warm = [n for n in entries(b) if n.startswith("warmup-d39-d42-")]
    assert warm and entries(b) == entries(tmp_path / "a")
    # the warm-up is in the results folder: it is sent to the worker with each run
    for c in fmu_configs:
        shutil.rmtree(runstore.run_path(c, b))
    got = tuning.run_sweep(fmu_configs, n_workers=1, cache_dir=b, progress=False,
                           backend="local")  # fmt: skip
    assert stored_numbers(got) == ref
