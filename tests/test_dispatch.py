"""Where tasks run (``cpbo_lite.dispatch``): every backend runs every task once and returns
what the task returned; a task's error, a dead worker and an unreachable scheduler end in a
clear error, and a bad backend is refused before anything runs."""

from __future__ import annotations

import json
import multiprocessing
import os
import tempfile
import time

import dask
import pytest

from cpbo_lite import config, dispatch

#: Every backend that needs no scheduler; the local Dask clusters take seconds to start.
BACKENDS = [("process", 1), ("process", 2), pytest.param("local", 1, marks=pytest.mark.slow),
            pytest.param("local", 2, marks=pytest.mark.slow)]  # fmt: skip


def square(x: int) -> tuple[int, str | None]:
    """The task of these tests: x^2 and the BLAS threads its worker was given."""
    return x * x, os.environ.get("OPENBLAS_NUM_THREADS")


def fail_on_three(x: int) -> int:
    if x == 3:
        raise ArithmeticError("three is refused")
    return x


def die_on_one(x: int) -> int:
    """Kill the worker process running it (a crash, the OOM killer), for x == 1."""
    if x == 1:
        os._exit(3)
    return x


@pytest.mark.parametrize("backend, n", BACKENDS)
def test_every_task_runs_once_and_returns_its_result(backend, n, monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "7")
    out = list(dispatch.map_as_completed(square, range(5), backend=backend, n_workers=n,
                                         progress=False))  # fmt: skip
    assert sorted(i for i, _ in out) == list(range(5))
    assert {i: r[0] for i, r in out} == {i: i * i for i in range(5)}
    threads = {r[1] for _, r in out}
    # workers get one BLAS thread each; one worker of the pool is this process
    assert threads == ({"7"} if (backend, n) == ("process", 1) else {"1"})


@pytest.mark.parametrize("n", [1, 2])
def test_each_call_is_logged_in_the_named_file_and_only_then(n, tmp_path, monkeypatch):
    log = tmp_path / "calls.jsonl"
    monkeypatch.delenv(config.ENV_SWEEP_LOG, raising=False)
    list(dispatch.map_as_completed(square, range(3), backend="process", n_workers=n,
                                   progress=False))  # fmt: skip
    assert not log.exists()
    monkeypatch.setenv(config.ENV_SWEEP_LOG, str(log))
    t0 = time.time()
    for desc, items in (("first", range(3)), ("second", range(5))):
        list(dispatch.map_as_completed(square, items, backend="process", n_workers=n,
                                       desc=desc, progress=False))  # fmt: skip
    lines = [json.loads(line) for line in log.read_text().splitlines()]
    assert [(c["desc"], c["tasks"], c["workers"], c["backend"]) for c in lines] == [
        ("first", 3, n, "process"), ("second", 5, n, "process")]
    assert t0 <= lines[0]["start"] <= lines[0]["end"] <= lines[1]["start"] <= lines[1]["end"]


@pytest.mark.parametrize("n", [1, 2])
def test_items_are_taken_as_workers_become_free(n):
    """An item is made when it is handed out, at most one more than there are workers ahead
    of the results, so it can use what earlier tasks returned (the sweep sends stored warm-up
    states this way)."""
    taken: list[int] = []

    def items():
        for x in range(6):
            taken.append(x)
            yield x

    seen = []
    for _, (value, _) in dispatch.map_as_completed(square, items(), backend="process",
                                                   n_workers=n, progress=False, total=6):  # fmt: skip
        seen.append(value)
        assert len(taken) <= len(seen) + n  # the finished ones, one per worker and one more
    assert sorted(seen) == [x * x for x in range(6)] and taken == list(range(6))


@pytest.mark.slow
def test_the_environment_variable_chooses_the_backend(monkeypatch):
    monkeypatch.setenv(config.ENV_DASK, "local")
    assert config.dask_backend() == "local"
    out = dict(dispatch.map_as_completed(square, [2], n_workers=1,
                                         progress=False))  # fmt: skip
    assert out == {0: (4, "1")}
    monkeypatch.setenv(config.ENV_DASK, "scheduler.example:8786")
    assert config.dask_backend() == "tcp://scheduler.example:8786"
    monkeypatch.delenv(config.ENV_DASK)
    assert config.dask_backend() == "process"


@pytest.mark.parametrize("value", ["lcoal", "http://host:8786", "host:99999", "tcp://"])
def test_a_bad_backend_is_refused_naming_the_variable(value, monkeypatch):
    monkeypatch.setenv(config.ENV_DASK, value)
    with pytest.raises(ValueError, match=rf"CPBO_DASK must be .*'local'.*got '{value}'"):
        dispatch.map_as_completed(square, [1])  # refused when called, before any task
    with pytest.raises(ValueError, match=r"backend must be .*tcp://host:8786"):
        dispatch.map_as_completed(square, [1], backend=value)
    with pytest.raises(ValueError, match="n_workers must be an integer >= 1"):
        dispatch.map_as_completed(square, [1], backend="process", n_workers=0)


@pytest.mark.parametrize("backend, n", BACKENDS)
def test_a_failing_task_raises_its_error_naming_the_task(backend, n):
    with pytest.raises(ArithmeticError, match="three is refused") as info:
        list(dispatch.map_as_completed(fail_on_three, range(5), backend=backend, n_workers=n,
                                       progress=False))  # fmt: skip
    assert any("task 4 of 5 (3)" in note for note in info.value.__notes__)


def test_a_dead_pool_worker_is_a_clear_error_naming_the_tasks():
    with pytest.raises(dispatch.TaskLostError, match=r"worker process of the pool died") as e:
        list(dispatch.map_as_completed(die_on_one, range(3), backend="process", n_workers=2,
                                       progress=False))  # fmt: skip
    assert "1" in e.value.names


@pytest.mark.slow
def test_a_task_that_kills_its_dask_workers_is_a_clear_error():
    # the cluster retries a task whose worker died on another worker; allow one retry
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
        with pytest.raises(dispatch.TaskLostError, match=r"task 1 was lost: the Dask workers"):
            list(dispatch.map_as_completed(die_on_one, range(3), backend="local", n_workers=2,
                                           progress=False))  # fmt: skip


def test_an_unreachable_scheduler_is_a_one_line_error(monkeypatch):
    monkeypatch.setattr(dispatch, "CONNECT_TIMEOUT_S", 2.0)
    with pytest.raises(dispatch.SchedulerError) as e:
        list(dispatch.map_as_completed(square, [1], backend="tcp://127.0.0.1:9",
                                       progress=False))  # fmt: skip
    msg = str(e.value)
    assert "\n" not in msg and "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in msg
    with pytest.raises(dispatch.SchedulerError, match="cannot reach"):
        dispatch.check_reachable("tcp://127.0.0.1:9")
    dispatch.check_reachable("local")  # nothing to reach


@pytest.mark.slow
def test_stopping_early_stops_the_workers():
    """A caller that stops after the first result leaves no worker running."""
    for backend in ("process", "local"):
        it = dispatch.map_as_completed(square, range(6), backend=backend, n_workers=2,
                                       progress=False)  # fmt: skip
        next(it)
        it.close()
        assert multiprocessing.active_children() == [], backend


def sleep_unless_zero(x: int) -> int:
    """A task that takes a minute, but for x == 0."""
    if x:
        time.sleep(60)
    return x


def test_stopping_early_stops_running_tasks_at_once(tmp_path, monkeypatch):
    """A caller that stops (Ctrl-C, an error, a break) does not wait for the running tasks:
    their workers are stopped, and their temporary folder is gone."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    it = dispatch.map_as_completed(sleep_unless_zero, range(3), backend="process",
                                   n_workers=2, progress=False)  # fmt: skip
    assert next(it) == (0, 0)
    t0 = time.monotonic()
    it.close()
    assert time.monotonic() - t0 < 30
    assert multiprocessing.active_children() == []
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_running_schedulers_address_runs_the_tasks_on_its_cluster(monkeypatch):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:  # fmt: skip
        monkeypatch.setenv(config.ENV_DASK, cluster.scheduler_address)
        dispatch.check_reachable()
        out = dict(dispatch.map_as_completed(square, range(4), progress=False))
        assert {i: r[0] for i, r in out.items()} == {i: i * i for i in range(4)}
        assert cluster.scheduler_info["workers"]  # the cluster is still there: not ours to close
