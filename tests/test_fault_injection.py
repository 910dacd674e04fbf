"""Fault injection on sweeps: each fault ends with numbers identical to an undisturbed sweep,
or a clear error, never a silent change.

A sweep of four short runs on the linear stand-in building (``fault_sweep.py``) is computed
once undisturbed (the reference); each test then disturbs a sweep, by killing it (its whole
process group, or the parent only), corrupting a stored file, running two sweeps on one
results folder at once or suspending it, and compares what the figures would read with the
reference, exactly.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fault_sweep import LOG_VAR, arx, computed, configs, summary

from cpbo_lite import runstore, tuning
from cpbo_lite.arx import save_model

TESTS = Path(__file__).resolve().parent
pytestmark = pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux's /proc")


@pytest.fixture(scope="module")
def arx_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("arx") / "arx_standin.json"
    save_model(arx(), path)  # fitted on the sweep's stand-in
    return path


@pytest.fixture(scope="module")
def reference(arx_file, tmp_path_factory) -> tuple[Path, list]:
    """The undisturbed sweep: its results folder and its summary."""
    cache = tmp_path_factory.mktemp("reference")
    res = tuning.run_sweep(configs(arx_file), n_workers=1, cache_dir=cache, progress=False)
    return cache, summary(res)


def start_sweep(cache: Path, arx: Path, out: Path, log: Path, n_workers: int = 2):
    """The sweep in a new process (and process group)."""
    path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, LOG_VAR: str(log), "PYTHONPATH": path}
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
        time.sleep(0.05)


def finish(proc: subprocess.Popen, timeout_s: float = 120.0) -> str:
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    finally:
        kill_group(proc.pid)
    assert proc.returncode == 0, out
    return out


def kill_group(pgid: int) -> None:
    """Leave nothing running: SIGKILL whatever is left of a group."""
    try:
        os.killpg(pgid, signal.SIGCONT)
        os.killpg(pgid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def temps(cache: Path) -> list[str]:
    return [p.name for p in cache.iterdir() if ".tmp-" in p.name]


def resume_and_compare(cache, arx, reference, monkeypatch, log) -> int:
    """Sweep again, undisturbed (in this process): the numbers must be the reference's.
    Returns how many runs the resumed sweep computed."""
    monkeypatch.setenv(LOG_VAR, str(log))
    res = tuning.run_sweep(configs(arx), n_workers=1, cache_dir=cache, progress=False)
    assert summary(res) == reference
    assert temps(cache) == []  # the killed writers' temporary folders are gone
    return computed(log)


def test_kill_the_sweeps_process_group_mid_run(arx_file, reference, tmp_path, monkeypatch):
    cache, log = tmp_path / "cache", tmp_path / "build.log"
    proc = start_sweep(cache, arx_file, tmp_path / "out.json", log)
    try:
        # kill while runs are being computed: the second run has started
        wait_for(lambda: computed(log) >= 2, 180, "the sweep's second run")
        time.sleep(0.3)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        kill_group(proc.pid)
    n = resume_and_compare(cache, arx_file, reference[1], monkeypatch, tmp_path / "resume.log")
    assert n <= len(configs(arx_file))


def test_kill_the_sweeps_parent_only_stops_its_workers(arx_file, reference, tmp_path,
                                                       monkeypatch):
    cache, log = tmp_path / "cache", tmp_path / "build.log"
    proc = start_sweep(cache, arx_file, tmp_path / "out.json", log)
    try:
        wait_for(lambda: computed(log) >= 2, 180, "the sweep's workers at work")
        assert len(group(proc.pid)) >= 3  # the sweep and its two workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        # the orphaned workers notice and exit, instead of running on and hanging
        wait_for(lambda: group(proc.pid) == [], 20, "the workers of the killed sweep to exit")
    finally:
        kill_group(proc.pid)
    resume_and_compare(cache, arx_file, reference[1], monkeypatch, tmp_path / "resume.log")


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
    ref_cache, ref_summary = reference
    cache = tmp_path / "cache"
    shutil.copytree(ref_cache, cache)
    cfg = configs(arx_file)[1]  # a tuned run: it has a mapping
    corrupt(runstore.run_path(cfg, cache) / name)
    log = tmp_path / "build.log"
    monkeypatch.setenv(LOG_VAR, str(log))
    with pytest.warns(runstore.StoredRunWarning, match=rf"{cfg.label()}.*failed verification"):
        res = tuning.run_sweep(configs(arx_file), n_workers=1, cache_dir=cache, progress=False)
    assert summary(res) == ref_summary
    assert computed(log) == 1  # only the corrupted run was recomputed
    assert runstore.load_run(cfg, cache) is not None  # and stored again, whole


def test_two_sweeps_at_once_compute_each_run_once(arx_file, reference, tmp_path):
    cache, log = tmp_path / "cache", tmp_path / "build.log"
    outs = [tmp_path / "a.json", tmp_path / "b.json"]
    procs = [start_sweep(cache, arx_file, out, log, n_workers=1) for out in outs]
    for p in procs:
        finish(p)
    assert [json.loads(o.read_text()) for o in outs] == [reference[1]] * 2
    assert computed(log) == len(configs(arx_file))
    assert temps(cache) == []


def test_a_suspended_sweep_gives_the_same_numbers(arx_file, reference, tmp_path):
    """SIGSTOP/SIGCONT (a laptop lid, a starved machine) must not change a result: nothing
    the runs compute depends on the wall clock."""
    cache, log = tmp_path / "cache", tmp_path / "build.log"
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
    assert json.loads(out.read_text()) == reference[1]
