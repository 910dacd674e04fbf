"""The sweep (``cpbo_lite.tuning.run_sweep``): the same runs, to the last bit, whatever
computes them; the results folder written by the sweep's process only; and every fault ends
in the same numbers or a clear error, never a silent change.

The sweep of ``fault_sweep.py`` (a baseline and two tuned runs on the linear stand-in) is
computed once undisturbed in this process (the reference); each test computes it elsewhere
(the pool, local Dask clusters) or disturbs it: interrupting it (Ctrl-C, a kill of its
process group or of its process only) and resuming, corrupting a stored file, running two
sweeps on one results folder at once, suspending it, killing a Dask worker, naming a bad
scheduler, returning a run computed from other inputs. A short sweep on our FMU checks the
warm-up's end state, which the workers compute and return, or receive from the sweep when its
results folder holds it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from fault_sweep import LOG_VAR, arx, computed, configs, summary

from cpbo_lite import config, dispatch, runstore, tuning
from cpbo_lite.arx import load_model, save_model
from cpbo_lite.building import building_record, ensure_fmu
from cpbo_lite.pbo import PBOSettings

TESTS = Path(__file__).resolve().parent
pytestmark = pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux's /proc")


@pytest.fixture(scope="module")
def arx_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("arx") / "arx_standin.json"
    save_model(arx(), path)  # fitted on the sweep's stand-in
    return path


@pytest.fixture(scope="module")
def reference(arx_file, tmp_path_factory) -> tuple[Path, list]:
    """The undisturbed sweep, computed in this process: its results folder and its numbers."""
    cache = tmp_path_factory.mktemp("reference")
    res = tuning.run_sweep(configs(arx_file), n_workers=1, cache_dir=cache, progress=False,
                           backend="process")  # fmt: skip
    return cache, summary(res)


def entries(cache: Path) -> list[str]:
    """The stored runs and states of a results folder (not its locks and temporary folders)."""
    return sorted(p.name for p in cache.iterdir() if not p.name.startswith("."))


def temps(cache: Path) -> list[str]:
    return [p.name for p in cache.iterdir() if ".tmp-" in p.name]


def start_sweep(cache: Path, arx: Path, out: Path, log: Path, n_workers: int = 2,
                backend: str = "process") -> subprocess.Popen:  # fmt: skip
    """The sweep in a new process (and process group)."""
    path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, LOG_VAR: str(log), "PYTHONPATH": path, config.ENV_DASK: backend}
    return subprocess.Popen(
        [sys.executable, str(TESTS / "fault_sweep.py"), str(cache), str(arx), str(n_workers),
         str(out)],
        cwd=TESTS, env=env, start_new_session=True, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip


def group(pgid: int) -> list[int]:
    """Live processes of a process group (zombies excluded)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2 :].split()
        if int(fields[2]) == pgid and fields[0] != "Z":
            pids.append(int(d.name))
    return pids


def wait_for(cond, timeout_s: float, what: str) -> None:
    t_end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > t_end:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.02)


def kill_group(pgid: int) -> None:
    """Leave nothing running: SIGKILL whatever is left of a group."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, signal.SIGCONT)
        os.killpg(pgid, signal.SIGKILL)


def finish(proc: subprocess.Popen, timeout_s: float = 120.0) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    finally:
        kill_group(proc.pid)
    assert proc.returncode == 0, out
    return out


# --- the same numbers whatever computes them --------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("backend, n_workers", [("process", 2), ("local", 1), ("local", 2)])
def test_every_backend_gives_the_same_numbers(backend, n_workers, arx_file, reference,
                                              tmp_path, monkeypatch):  # fmt: skip
    cache = tmp_path / "cache"
    # the workers must not write the results folder: they would write it only if they saw it
    writes: list[str] = []
    real = runstore.write_run
    monkeypatch.setattr(runstore, "write_run",
                        lambda res, d=None: (writes.append(res.config.label()), real(res, d))[1])
    scratch = tmp_path / "tmp"  # the temporary folder of this process and its workers
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    res = tuning.run_sweep(configs(arx_file), n_workers=n_workers, cache_dir=cache,
                           progress=False, backend=backend)  # fmt: skip
    assert summary(res) == reference[1]
    assert list(scratch.iterdir()) == []  # no leftovers (e.g. Dask's dask-scratch-space)
    # written by this process (the patched writer), every run once, and read back the same
    assert sorted(writes) == sorted(c.label() for c in configs(arx_file))
    again = [runstore.load_run(c, cache) for c in configs(arx_file)]
    assert summary(again) == reference[1]


# --- resuming ---------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize(
    "fault, backend",
    [("ctrl-c", "process"), ("ctrl-c", "local"), ("kill-group", "process"),
     ("kill-parent", "process")],
)
def test_an_interrupted_sweep_keeps_its_finished_runs_and_resumes_to_the_same_numbers(
    fault, backend, arx_file, reference, tmp_path, monkeypatch
):
    """Interrupt a sweep of two workers once a run is stored and another one has started:
    Ctrl-C at a terminal (SIGINT to the process group, on the pool and on a local Dask
    cluster), SIGKILL to
    its whole process group, or SIGKILL to its process only (its pool's workers must notice
    and exit). Then nothing of it keeps running, every run it stored is kept whole, and the
    sweep resumed in this process computes only the missing runs, leaves no temporary folder
    and gives the reference's numbers."""
    cache, log = tmp_path / "cache", tmp_path / "sweep.log"
    proc = start_sweep(cache, arx_file, tmp_path / "out.json", log, backend=backend)
    try:
        wait_for(lambda: proc.poll() is not None or (computed(log) >= 2 and cache.is_dir()
                                                     and entries(cache) != []),
                 180, "a stored run and another one started")  # fmt: skip
        assert proc.poll() is None, proc.communicate()[0]
        stored_before = entries(cache)
        if fault == "ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
            text, _ = proc.communicate(timeout=60)
            # one line, how many runs it stored, and no worker's traceback
            n = len(tuning.stored_runs(cache))
            assert proc.returncode == config.EXIT_INTERRUPTED, text
            assert text.splitlines()[-1] == (f"[fault_sweep] interrupted after {n} runs; "
                                             "rerun to resume"), text  # fmt: skip
            assert "Traceback" not in text and "KeyboardInterrupt" not in text, text
        elif fault == "kill-group":
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        else:
            assert len(group(proc.pid)) >= 3  # the sweep and its two workers
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
        # the orphaned workers exit, instead of running on and hanging
        wait_for(lambda: group(proc.pid) == [], 30, "the interrupted sweep's workers to exit")
    finally:
        kill_group(proc.pid)
    assert set(stored_before) <= set(entries(cache))
    cfgs = configs(arx_file)
    kept = [c for c in cfgs if runstore.load_run(c, cache) is not None]
    assert kept, "no finished run was kept"
    resumed = tmp_path / "resume.log"
    monkeypatch.setenv(LOG_VAR, str(resumed))
    res = tuning.run_sweep(cfgs, n_workers=1, cache_dir=cache, progress=False,
                           backend="process")  # fmt: skip
    assert summary(res) == reference[1]
    assert computed(resumed) == len(cfgs) - len(kept)  # only the missing runs
    assert temps(cache) == []  # the killed writers' temporary folders are gone


# --- faults that must not change a number -----------------------------------------------------
@pytest.mark.parametrize(
    "name, corrupt",
    [
        ("days.csv", lambda p: p.write_bytes(b"".join(p.read_bytes().splitlines(True)[:-1]))),
        ("days.csv", lambda p: p.write_bytes(p.read_bytes().replace(b",0.", b",1.", 1))),
        ("mapping.csv", lambda p: p.write_bytes(b"")),
        ("steps.csv.gz", lambda p: p.write_bytes(p.read_bytes()[:200] + b"\0" * 64
                                                 + p.read_bytes()[264:])),  # fmt: skip
        ("config.json", lambda p: p.write_text(p.read_text()[:-40])),
        ("manifest.json", lambda p: p.unlink()),
        ("manifest.json", lambda p: p.write_text(p.read_text().replace('"rows": 2', '"rows": 3'))),
    ],
    ids=["days-truncated", "days-value-changed", "mapping-emptied", "steps-garbled",
         "config-broken-json", "manifest-deleted", "manifest-edited"],  # fmt: skip
)
def test_a_corrupted_stored_file_is_reported_and_recomputed(
    name, corrupt, arx_file, reference, tmp_path, monkeypatch
):
    ref_cache, ref_numbers = reference
    cache = tmp_path / "cache"
    shutil.copytree(ref_cache, cache)
    cfg = configs(arx_file)[1]  # a tuned run: it has a mapping
    corrupt(runstore.run_path(cfg, cache) / name)
    log = tmp_path / "sweep.log"
    monkeypatch.setenv(LOG_VAR, str(log))
    with pytest.warns(runstore.StoredRunWarning, match=rf"{cfg.label()}.*failed verification"):
        res = tuning.run_sweep(configs(arx_file), n_workers=1, cache_dir=cache, progress=False)
    assert summary(res) == ref_numbers
    assert computed(log) == 1  # only the corrupted run was recomputed
    assert runstore.load_run(cfg, cache) is not None  # and stored again, whole


@pytest.mark.slow
def test_two_sweeps_at_once_compute_each_run_once(arx_file, reference, tmp_path):
    """One sweep in its process, one on a pool of two: the runs' locks, which a sweep holds
    from handing a run out to storing it, share the work whatever the backend."""
    cache, log = tmp_path / "cache", tmp_path / "sweep.log"
    outs = [tmp_path / "a.json", tmp_path / "b.json"]
    procs = [start_sweep(cache, arx_file, out, log, n_workers=n)
             for out, n in zip(outs, (1, 2), strict=True)]  # fmt: skip
    for p in procs:
        finish(p)
    got = [json.loads(o.read_text()) for o in outs]
    assert [g["runs"] for g in got] == [reference[1]] * 2
    assert computed(log) == len(configs(arx_file))
    # each counts the runs it computed itself, not those it waited for and loaded
    assert sum(g["computed"] for g in got) == len(configs(arx_file))
    assert temps(cache) == []


@pytest.mark.slow
def test_a_suspended_sweep_gives_the_same_numbers(arx_file, reference, tmp_path):
    """SIGSTOP/SIGCONT (a laptop lid, a starved machine) must not change a result: nothing
    the runs compute depends on the wall clock."""
    cache, log = tmp_path / "cache", tmp_path / "sweep.log"
    out = tmp_path / "out.json"
    proc = start_sweep(cache, arx_file, out, log, n_workers=1)
    try:
        # suspend it again and again during its tuned runs (after the baseline)
        wait_for(lambda: computed(log) >= 2, 180, "the sweep's first tuned run")
        for _ in range(8):
            if proc.poll() is not None:
                break
            time.sleep(0.15)
            os.killpg(proc.pid, signal.SIGSTOP)
            time.sleep(1.1)  # longer than the solver's old wall-clock limit (1 s)
            os.killpg(proc.pid, signal.SIGCONT)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGCONT)
    finish(proc)
    assert json.loads(out.read_text())["runs"] == reference[1]


@pytest.mark.slow
def test_a_killed_dask_worker_changes_nothing(arx_file, reference, tmp_path, monkeypatch):
    """Kill the worker computing the first run: the cluster computes it again elsewhere."""
    log = tmp_path / "sweep.log"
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
        wait_for(lambda: computed(log) >= 1 or not th.is_alive(), 120, "the first run")
        victim = int(log.read_text().split()[0])
        assert victim != os.getpid()
        os.kill(victim, signal.SIGKILL)
    finally:
        th.join(180)
    assert "error" not in out, out.get("error")
    assert summary(out["res"]) == reference[1]
    assert computed(log) > len(configs(arx_file))  # the killed worker's run was computed again


# --- clear errors -----------------------------------------------------------------------------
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


def test_a_run_computed_from_other_inputs_is_refused(arx_file, tmp_path):
    """A worker that computed another key (another FMU, ARX model or code, or an input file
    that changed while it ran) is not stored."""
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


@pytest.mark.slow
def test_runs_on_our_fmu_are_the_same_on_a_cluster(fmu_configs, tmp_path):
    ref = summary(tuning.run_sweep(fmu_configs, n_workers=1, cache_dir=tmp_path / "a",
                                   progress=False, backend="process"))  # fmt: skip
    # the workers compute the warm-up and return it; the sweep stores it
    b = tmp_path / "b"
    got = tuning.run_sweep(fmu_configs, n_workers=2, cache_dir=b, progress=False,
                           backend="local")  # fmt: skip
    assert summary(got) == ref
    warm = [n for n in entries(b) if n.startswith("warmup-d39-d42-")]
    assert warm and entries(b) == entries(tmp_path / "a")
    # the warm-up is in the results folder: it is sent to the worker with each run
    for c in fmu_configs:
        shutil.rmtree(runstore.run_path(c, b))
    got = tuning.run_sweep(fmu_configs, n_workers=1, cache_dir=b, progress=False,
                           backend="local")  # fmt: skip
    assert summary(got) == ref
