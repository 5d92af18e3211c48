"""Where a grid's independent tasks run: local worker processes (the default) or a Dask cluster.

A task is a module-level function and its arguments; it must depend on nothing but them (each
run of a study depends only on its configuration and seed), so where it ran never changes what
it returns. ``run_tasks`` hands every task to the executor, calls ``on_done`` as each result
comes back and ``on_tick`` about once a second, and raises ``TaskFailed`` (one line) when a task
raises, after stopping the rest.

* ``local``: ``jobs`` spawned worker processes (one task at a time in-process when ``jobs`` is 1).
  A worker asks the kernel to kill it when its parent dies (Linux ``PR_SET_PDEATHSIG``) and also
  watches its parent, so no worker outlives a killed study. A worker that dies mid-task breaks
  the pool; the unfinished tasks are handed to a new pool, at most ``retries`` times.
* ``dask``: a Dask ``distributed`` client of the cluster at ``scheduler``, or of an ephemeral
  ``LocalCluster`` of ``jobs`` single-threaded worker processes bound to 127.0.0.1. A task whose
  worker dies is run again from scratch on another worker (Dask's ``allowed-failures``, set to
  ``retries`` on the ephemeral cluster; past that, ``KilledWorker`` is resubmitted by this client
  at most ``retries`` times). Results are gathered as soon as they finish, so a worker dying
  later loses nothing.
"""

from __future__ import annotations

import os
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

EXECUTORS = ("local", "dask")
RETRIES = 2  # re-runs of a task whose worker died (a task that raises is not retried: it would raise again)
TICK_S = 1.0


class ExecutorError(ValueError):
    """The executor cannot be used as asked (Dask missing, the scheduler unreachable)."""


class TaskFailed(RuntimeError):
    """A task raised, or its worker died more often than the retries allow."""


@dataclass(frozen=True)
class Task:
    key: str  # unique within the grid: the run's name
    fn: Callable
    args: tuple


def dask_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def check_executor(executor: str, scheduler: str | None) -> None:
    """Fails (ExecutorError, one line) before anything is written when the choice cannot work."""
    if executor not in EXECUTORS:
        raise ExecutorError(f"unknown executor {executor!r}; use one of {', '.join(EXECUTORS)}")
    if scheduler is not None and executor != "dask":
        raise ExecutorError("--scheduler needs --executor dask")
    if executor == "dask" and not dask_available():
        raise ExecutorError("--executor dask needs Dask's distributed package: pip install -e \".[dask]\"")
    if scheduler is not None:
        _check_scheduler(scheduler)


def _check_scheduler(address: str) -> None:
    """A well-formed address whose scheduler answers a connection, checked in seconds."""
    import socket

    from distributed.comm import parse_address, parse_host_port

    try:
        scheme, location = parse_address(address)
        host, port = parse_host_port(location) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as error:
        raise ExecutorError(f"--scheduler {address!r}: not a Dask address, e.g. tcp://10.0.0.5:8786 ({error})") from None
    if host is not None:
        try:
            socket.create_connection((host, int(port)), timeout=5).close()
        except OSError as error:
            raise ExecutorError(f"--scheduler {address}: nothing answers there ({error.strerror or error})") from None
    import asyncio

    try:  # something answers: is it a scheduler? (a dashboard port, say, would hang the client)
        reply = asyncio.run(_identity(address))
    except RuntimeError as error:
        if "running event loop" in str(error):
            return  # called from inside an event loop (a notebook): the client's own connect decides
        raise ExecutorError(f"--scheduler {address}: no Dask scheduler answers there ({_one_line(error)})") from None
    except Exception as error:  # what a stranger's reply decodes to is open-ended (MemoryError included)
        raise ExecutorError(f"--scheduler {address}: no Dask scheduler answers there ({_one_line(error)})") from None
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ExecutorError(f"--scheduler {address}: it answers, but not as a Dask scheduler")


async def _identity(address: str):
    import asyncio

    from distributed.comm import connect

    comm = await asyncio.wait_for(connect(address, timeout=5), 8)
    try:
        await asyncio.wait_for(comm.write({"op": "identity", "reply": True}), 5)
        return await asyncio.wait_for(comm.read(), 5)
    finally:
        comm.abort()


# --- local --------------------------------------------------------------------------------------


def _watch_parent(parent: int) -> None:
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.5)


M_MMAP_THRESHOLD = -3  # glibc mallopt parameter


def prepare_worker() -> None:
    """What every grid task runs first, on whichever worker: off-screen GL, one torch thread
    (each run depends only on its configuration and seed), and glibc's memory allocator as in
    a plain process. Dask's nanny starts its workers with MALLOC_TRIM_THRESHOLD_ set, which also
    pins the mmap threshold at 128 KiB: every larger tensor is then mapped and faulted in afresh
    (measured: a TD3 run 1.5x slower). A fixed 64 MiB threshold restores the plain process's speed."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    if "MALLOC_TRIM_THRESHOLD_" in os.environ:
        try:
            import ctypes

            ctypes.CDLL(None).mallopt(M_MMAP_THRESHOLD, 64 << 20)
        except (OSError, AttributeError):  # not glibc
            pass
    import torch

    torch.set_num_threads(1)


def init_local_worker(parent: int) -> None:
    """Runs first in every local worker: die with the parent; off-screen GL before a task's module
    (unpickled before the task runs) can import mujoco."""
    try:  # Linux: the kernel sends SIGKILL when the parent dies, whatever killed it
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before the request above
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="watch-parent").start()
    prepare_worker()


def _stop_pool(pool) -> None:
    """Cancel what is queued and stop the workers now (a failed grid does not wait for them)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() clears the table
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.kill()


def _run_local(tasks: list[Task], jobs: int, on_done, on_tick, retries: int) -> None:
    if jobs == 1:
        for task in tasks:
            on_done(task.key, task.fn(*task.args))
        return
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    left = {task.key: task for task in tasks}
    breaks = 0
    while left:
        pool = ProcessPoolExecutor(max_workers=min(jobs, len(left)), mp_context=mp.get_context("spawn"),
                                   initializer=init_local_worker, initargs=(os.getpid(),))
        broken = False
        try:
            futures = {pool.submit(t.fn, *t.args): key for key, t in left.items()}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=TICK_S, return_when=FIRST_COMPLETED)
                for future in done:
                    key = futures[future]
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    except Exception as error:
                        raise TaskFailed(f"{key} failed: {_one_line(error)}") from None
                    del left[key]
                    on_done(key, result)
                if broken:
                    break
                if on_tick:
                    on_tick()
        except BaseException:
            _stop_pool(pool)
            raise
        if broken:
            _stop_pool(pool)
            breaks += 1
            if breaks > retries:
                raise TaskFailed(f"a worker process died {breaks} times (killed, or out of memory?) while running "
                                 f"{', '.join(sorted(left))}")
        else:
            pool.shutdown(wait=True)


# --- Dask ---------------------------------------------------------------------------------------


class DaskCluster:
    """A Dask client: of the cluster at ``scheduler``, or of an ephemeral loopback LocalCluster."""

    def __init__(self, jobs: int, scheduler: str | None = None, retries: int = RETRIES, log=None):
        import logging

        import dask
        from distributed import Client, LocalCluster

        self.cluster = None
        # the nannies of a LocalCluster write their workers' variables into this process's environment
        nanny_keys = set(dask.config.get("distributed.nanny.pre-spawn-environ", {})) | {"PYTHONHASHSEED"}
        self.environ = {k: os.environ.get(k) for k in nanny_keys}
        if scheduler is None:
            # the workers inherit what the tasks read from the environment
            env = {k: v for k, v in os.environ.items() if k in ("MUJOCO_GL", "AMECA_SIM_PHYSICS")}
            env.setdefault("MUJOCO_GL", "egl")
            env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
            # without MALLOC_TRIM_THRESHOLD_ (see prepare_worker: other clusters' workers get the fix there)
            with dask.config.set({"distributed.scheduler.allowed-failures": int(retries),
                                  "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
                # on loopback, any free port (no dashboard_address would bind :8787 on every interface)
                dashboard = "127.0.0.1:0"
                self.cluster = LocalCluster(n_workers=int(jobs), threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=dashboard, env=env,
                                            silence_logs=logging.ERROR)
                self.client = Client(self.cluster, set_as_default=False)
        else:
            try:
                self.client = Client(scheduler, timeout="20s", set_as_default=False)
            except (OSError, TimeoutError, ValueError, TypeError) as error:
                raise ExecutorError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                                    f"({_one_line(error)})") from None
        services = self.client.scheduler_info().get("services", {})
        self.dashboard = self.client.dashboard_link if "dashboard" in services and _has_bokeh() else None
        if log:
            where = "an ephemeral LocalCluster on 127.0.0.1" if scheduler is None else f"the cluster at {scheduler}"
            workers = len(self.client.scheduler_info().get("workers", {}))
            log(f"dask: {where}, {workers} workers" + (f"; dashboard {self.dashboard}" if self.dashboard else ""))

    def close(self) -> None:
        try:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        finally:
            if self.cluster is not None:
                for key, value in self.environ.items():
                    if value is None:
                        os.environ.pop(key, None)
                    else:
                        os.environ[key] = value


def _has_bokeh() -> bool:
    try:
        import bokeh  # noqa: F401  (what the dashboard draws with; without it the page only says so)
    except ImportError:
        return False
    return True


def _run_dask(tasks: list[Task], jobs: int, scheduler: str | None, on_done, on_tick, retries: int, log) -> None:
    from distributed import KilledWorker

    dask = DaskCluster(jobs, scheduler, retries, log)
    futures: dict = {}
    tries = {task.key: 0 for task in tasks}

    def submit(task: Task):
        tries[task.key] += 1
        # a new key per try (and per client: clients sharing a scheduler must not share tasks); a
    # resubmitted task never meets the scheduler's memory of the failed one
        return dask.client.submit(task.fn, *task.args, key=f"{task.key}-try{tries[task.key]}-{uuid.uuid4().hex}",
                                  pure=False, retries=0)

    try:
        by_key = {task.key: task for task in tasks}
        futures = {submit(task): task.key for task in tasks}
        while futures:
            for future in [f for f in futures if f.status != "pending"]:
                key = futures.pop(future)
                if future.status == "finished":
                    result = future.result()
                    future.release()  # held here, not on a worker that may die
                    on_done(key, result)
                    continue
                error = future.exception() if future.status == "error" else None
                future.release()
                # a task lost with its worker (or cancelled by a restarting scheduler) is run again
                lost = isinstance(error, KilledWorker) or future.status in ("lost", "cancelled")
                if lost and tries[key] <= retries:
                    if log:
                        log(f"dask: {key}: lost with its worker ({_one_line(error) if error else future.status}); "
                            "running it again from scratch")
                    futures[submit(by_key[key])] = key
                    continue
                if lost:
                    raise TaskFailed(f"{key} failed: its worker died on every try ({tries[key]} submissions)")
                raise TaskFailed(f"{key} failed: {_one_line(error) if error else future.status}")
            if on_tick:
                on_tick()
            time.sleep(0.2 if futures else 0)
    finally:
        for future in futures:
            future.cancel()
        dask.close()


# --- entry --------------------------------------------------------------------------------------


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


def run_tasks(tasks: list[Task], executor: str = "local", jobs: int = 2, scheduler: str | None = None,
              on_done: Callable[[str, object], None] | None = None, on_tick: Callable[[], None] | None = None,
              retries: int = RETRIES, log: Callable[[str], None] | None = None) -> dict[str, object]:
    """Every task's result by key (see the module text)."""
    check_executor(executor, scheduler)
    keys = [task.key for task in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    results: dict[str, object] = {}

    def done(key: str, result) -> None:
        results[key] = result
        if on_done:
            on_done(key, result)

    if tasks:
        jobs = max(1, min(int(jobs), len(tasks))) if scheduler is None else int(jobs)
        if executor == "local":
            _run_local(tasks, jobs, done, on_tick, retries)
        else:
            _run_dask(tasks, jobs, scheduler, done, on_tick, retries, log)
    return {key: results[key] for key in keys}
