"""Where tasks run: this machine's process pool or a Dask cluster, behind one function.

:func:`map_as_completed` applies a function to many items where the *backend* says and yields
the results as the tasks finish. The backend (:func:`cpbo_lite.config.dask_backend`:
``$CPBO_DASK`` or the pipeline's ``--dask``, unless the caller names one) is ``"process"``
(the default: a pool of spawned worker processes, one BLAS thread each, which exit when the
process that started them dies; one worker runs the tasks in this process), ``"local"`` (a
Dask cluster started on this machine for the call) or the address of a running Dask
scheduler. Each is a :class:`concurrent.futures.Executor` (Dask's is
``distributed.Client.get_executor``) driven by one loop, so a dead worker, a failed task and
Ctrl-C end a call the same way on every backend. A task's result is what the function returns
in its worker, pickled back: a task must not rely on a disk shared with this process. Why the
pool stays the default is in DEVELOPING.md ("Running sweeps on a cluster").
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from typing import Any

from . import config

#: Environment variables that set the BLAS/OpenMP threads of a worker: one thread each (the
#: matrices are small and the cores are shared by the workers).
THREAD_VARS: tuple[str, ...] = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: How long to try to reach a Dask scheduler before giving up [s].
CONNECT_TIMEOUT_S: float = 10.0


class DispatchError(RuntimeError):
    """Tasks could not be run where they were sent (the message says where and why)."""


class SchedulerError(DispatchError):
    """The Dask scheduler named by the backend cannot be reached or used."""


class TaskLostError(DispatchError):
    """A task did not finish because the worker process running it died (killed, out of
    memory, crashed), not because the task raised. ``names`` are the names of the tasks that
    were lost."""

    def __init__(self, message: str, names: list[str]):
        super().__init__(message)
        self.names = names


def task_name(item: Any) -> str:
    """The name of a task in progress bars and errors: ``item.label()`` when the item has
    one (e.g. a :class:`cpbo_lite.tuning.RunConfig`), else a short ``repr``."""
    label = getattr(item, "label", None)
    if callable(label):
        return str(label())
    text = repr(item)
    return text if len(text) <= 60 else text[:57] + "..."


def default_workers() -> int:
    """Workers when the caller does not say: the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def map_as_completed(
    fn: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    backend: str | None = None,
    n_workers: int | None = None,
    desc: str | None = None,
    progress: bool = True,
    total: int | None = None,
) -> Iterator[tuple[int, Any]]:
    """``fn(item)`` for every item, run where ``backend`` says, yielded as ``(index, result)``
    in the order the tasks finish (``index`` = the item's position in ``items``).

    Parameters
    ----------
    fn : a module-level function of one argument (or a :func:`functools.partial` of one),
        since it runs in other processes; its argument and result are pickled.
    items : the tasks' arguments (each picklable), taken one by one as workers become free:
        at most one task more than there are workers is handed out at a time, so an item made
        when it is taken (``items`` may be a generator) can use what earlier tasks returned.
    backend : ``"process"``, ``"local"`` or a Dask scheduler's address; None = ``$CPBO_DASK``
        (checked by :func:`cpbo_lite.config.check_backend`).
    n_workers : worker processes of the process pool or the local Dask cluster (>= 1; None =
        the cores of this machine, :func:`default_workers`); with ``"process"``, one worker
        (or a single task) runs the tasks in this process. A running scheduler's cluster keeps
        its own size.
    desc : the progress bar's label.
    progress : show a tqdm progress bar (on stderr; its postfix names the last finished task,
        :func:`task_name`).
    total : the number of tasks (default ``len(items)`` when ``items`` has a length).

    Yields
    ------
    (index, result) for each task, as it finishes, every task exactly once.

    Raises
    ------
    The exception a task raised (with a note naming the task), once that task's turn comes;
    :class:`TaskLostError` when a worker running a task died (a Dask cluster first retries the
    task on other workers, up to ``distributed.scheduler.allowed-failures`` deaths);
    :class:`SchedulerError` (one line) when the scheduler cannot be reached; ValueError for a
    bad ``backend`` or ``n_workers``, when this is called (the tasks start when the first
    result is asked for). Stopping the iteration early (``break``, an exception in the caller,
    Ctrl-C) cancels the tasks not yet finished and stops the workers; on Ctrl-C the results of
    tasks already finished are yielded first, so the caller keeps them.
    """
    where = config.check_backend(backend, "backend") if backend is not None \
        else config.dask_backend()  # fmt: skip
    if n_workers is None:
        n_workers = default_workers()
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    if total is None and isinstance(items, Sized):
        total = len(items)
    if total is not None:
        n_workers = max(1, min(n_workers, total))
    return _results(fn, iter(items), where, n_workers, desc, progress, total)


def _results(fn: Callable[[Any], Any], items: Iterator[Any], where: str, n_workers: int,
             desc: str | None, progress: bool, total: int | None
             ) -> Iterator[tuple[int, Any]]:  # fmt: skip
    """:func:`map_as_completed` once its arguments are checked (a generator: the tasks start
    when the caller asks for the first result)."""
    if total == 0:
        return
    from tqdm import tqdm  # imported when tasks run (a worker never shows a bar)

    taken: list[Any] = []  # the items handed out, by index
    running: dict[Future[Any], int] = {}
    bar = tqdm(total=total, desc=desc, disable=not progress)
    started = time.time()
    try:
        with _executor(where, n_workers) as (pool, window, lost_types):
            try:
                while True:
                    while len(running) < window and (item := next(items, _END)) is not _END:
                        taken.append(item)
                        running[pool.submit(fn, item)] = len(taken) - 1
                    if not running:
                        return
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for fut in sorted(finished, key=running.__getitem__):
                        i = running.pop(fut)
                        try:
                            result = fut.result()
                        except lost_types as e:
                            raise _lost(e, [i, *running.values()], taken, where) from e
                        except Exception as e:
                            raise _failed(e, i, taken, total, where) from None
                        bar.set_postfix_str(task_name(taken[i]), refresh=False)
                        bar.update()
                        yield i, result
            except KeyboardInterrupt:
                # keep what finished: yield it, then stop
                for fut in [f for f in running if f.done() and not f.cancelled()
                            and f.exception() is None]:  # fmt: skip
                    yield running.pop(fut), fut.result()
                raise
            finally:
                for fut in running:
                    fut.cancel()
    finally:
        bar.close()
        _log_call(desc, len(taken), n_workers, where, started)


def _log_call(desc: str | None, tasks: int, n_workers: int, where: str, started: float) -> None:
    """Append a call's line (JSON: its label, tasks, workers, backend, start and end [s since
    the epoch]) to the file ``$CPBO_SWEEP_LOG`` names (:data:`cpbo_lite.config.ENV_SWEEP_LOG`;
    nothing when unset)."""
    path = config.env_path(config.ENV_SWEEP_LOG)
    if path is not None:
        line = {"desc": desc or "", "tasks": tasks, "workers": n_workers, "backend": where,
                "start": started, "end": time.time()}  # fmt: skip
        with open(path, "a", encoding="utf-8") as f:
            f.write(json.dumps(line) + "\n")


_END = object()


def _failed(e: BaseException, i: int, taken: list[Any], total: int | None,
            where: str) -> BaseException:  # fmt: skip
    """The exception task ``i`` raised, with a note naming the task and where it ran."""
    of = f" of {total}" if total is not None else ""
    e.add_note(f"raised by task {i + 1}{of} ({task_name(taken[i])}) on the {where} backend")
    return e


def _lost(e: BaseException, lost: list[int], taken: list[Any], where: str) -> TaskLostError:
    """The error of tasks whose worker died: ``lost[0]`` the task whose turn it was, the
    others those unfinished with it (the pool cannot tell which of them killed its worker;
    Dask names the task, once it has retried it on other workers)."""
    names = [task_name(taken[j]) for j in sorted(lost)]
    if where == config.BACKEND_PROCESS:
        what = "a worker process of the pool died (killed, out of memory or crashed)"
    else:
        what = (f"task {task_name(taken[lost[0]])} was lost: the Dask workers running it died "
                f"again and again ({e})")  # fmt: skip
    return TaskLostError(f"{what} while these tasks were unfinished: {', '.join(names)}; the "
                         "tasks that finished are kept; run again to finish the others",
                         names)  # fmt: skip


# --------------------------------------------------------------------------------------
# the executors: this process, the process pool, Dask
# --------------------------------------------------------------------------------------
class _InProcess(Executor):
    """Runs each task in this process when it is submitted (the pool of one worker)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except Exception as e:  # a KeyboardInterrupt stops the caller at once
            fut.set_exception(e)
        return fut


@contextlib.contextmanager
def _executor(where: str, n_workers: int
              ) -> Iterator[tuple[Executor, int, tuple[type[BaseException], ...]]]:  # fmt: skip
    """A :class:`concurrent.futures.Executor` on the backend ``where``, how many tasks to hand
    it at a time (one more than it has workers, so none waits for the next task) and the
    exceptions that say a task's worker died; closed (its workers stopped) on exit."""
    if where == config.BACKEND_PROCESS and n_workers == 1:
        yield _InProcess(), 1, ()
    elif where == config.BACKEND_PROCESS:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool

        # the workers inherit the environment when they are spawned (at the first submit),
        # with a temporary folder of their own, removed with the pool (also when they were
        # stopped in the middle of a task)
        # (made before TMPDIR is set, so that this process keeps its own temporary folder)
        scratch = tempfile.mkdtemp(prefix=WORKER_TMP_PREFIX)
        saved = {k: os.environ.get(k) for k in (*THREAD_VARS, "TMPDIR")}
        os.environ.update({**{k: "1" for k in THREAD_VARS}, "TMPDIR": scratch})
        pool = ProcessPoolExecutor(
            max_workers=n_workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=init_worker, initargs=(os.getpid(),),
        )  # fmt: skip
        try:
            yield pool, n_workers + 1, (BrokenProcessPool,)
        except BaseException:  # Ctrl-C, a failed task, the caller stopped: stop the tasks
            _stop_workers(pool)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            shutil.rmtree(scratch, ignore_errors=True)
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    else:
        import dask
        from distributed import KilledWorker

        # a local cluster's scheduler and workers keep their scratch space in a folder of
        # their own, removed with the cluster
        with (tempfile.TemporaryDirectory(prefix="cpbo-dask-", ignore_cleanup_errors=True) as tmp,
              dask.config.set({"temporary-directory": tmp})):  # fmt: skip
            client, cluster = _connect(where, n_workers)
            try:
                slots = n_workers if cluster is not None else sum(client.nthreads().values())
                # pure=False: every task runs, even two with equal arguments
                yield client.get_executor(pure=False), max(1, slots) + 1, (KilledWorker,)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()


#: The prefix of the temporary folder of a process pool's workers (their ``TMPDIR``).
WORKER_TMP_PREFIX: str = "cpbo-pool-"


def _stop_workers(pool: Any) -> None:
    """Stop the workers of a process pool now, not once their tasks finish (SIGTERM, which a
    worker does not handle: it ends at once, without a traceback)."""
    procs = list((pool._processes or {}).values())  # no public way before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(OSError):
            p.terminate()
    for p in procs:
        p.join()


def init_worker(parent_pid: int) -> None:
    """Initialiser of a pool's worker. Ctrl-C at a terminal reaches the whole process group:
    the worker ignores SIGINT and leaves it to the process that started the pool, which stops
    its workers (:func:`_stop_workers`), so that no worker prints a traceback; and the worker
    ends when that process dies (:func:`watch_parent`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent_pid)


def watch_parent(parent_pid: int, interval_s: float = 0.25) -> None:
    """End this worker when the process that started it dies.

    A killed parent (``kill -9``) cannot stop its workers; without this they would finish
    their task and then wait forever for more work. The worker polls its parent's pid and
    exits at once when it changes, removing the pool's temporary folder (which that parent
    no longer can); the task it was running is lost.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(interval_s)
        scratch = tempfile.gettempdir()
        if os.path.basename(scratch).startswith(WORKER_TMP_PREFIX):
            shutil.rmtree(scratch, ignore_errors=True)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


# --------------------------------------------------------------------------------------
# Dask
# --------------------------------------------------------------------------------------
def _connect(where: str, n_workers: int) -> tuple[Any, Any]:
    """A Dask client for the backend (and the local cluster it started, or None)."""
    from distributed import Client, LocalCluster

    if where == config.BACKEND_LOCAL:
        # Ctrl-C at a terminal reaches the whole process group: the workers, started with
        # SIGINT ignored (Python keeps an ignored SIGINT), leave it to this process, which
        # closes the cluster
        main = threading.current_thread() is threading.main_thread()
        old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            cluster = LocalCluster(
                n_workers=n_workers, threads_per_worker=1, processes=True,
                env={k: "1" for k in THREAD_VARS},
                # no dashboard; the scheduler's own HTTP routes on a free local port, not
                # on 8787, which another cluster on this machine may hold
                dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            )  # fmt: skip
        finally:
            if main:
                signal.signal(signal.SIGINT, old)
        try:
            return Client(cluster), cluster
        except BaseException:
            cluster.close()
            raise
    try:
        client = Client(where, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as e:
        reason = " ".join(str(e).split()) or type(e).__name__
        raise SchedulerError(
            f"cannot reach the Dask scheduler at {where} (the sweeps' backend, from "
            f"${config.ENV_DASK} or --dask unless a caller names one) within "
            f"{CONNECT_TIMEOUT_S:g} s: {reason}"
        ) from None
    return client, None


def check_reachable(backend: str | None = None) -> None:
    """Raise :class:`SchedulerError` (one line) when ``backend`` (None = ``$CPBO_DASK``) is a
    Dask scheduler's address that cannot be reached; the process pool and a local cluster
    need nothing. For checking before any work is done (the pipeline's ``--dask``)."""
    where = config.check_backend(backend, "backend") if backend is not None \
        else config.dask_backend()  # fmt: skip
    if where in (config.BACKEND_PROCESS, config.BACKEND_LOCAL):
        return
    client, _ = _connect(where, 1)
    client.close()
